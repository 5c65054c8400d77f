//! Gathering a dispersed swarm: planners over occupied cells of the grid world.
//!
//! Under one common input, only walls bring two robots closer. The planners here see
//! the map as the automaton of [`CellWorld`]: occupied cells are the state, a move is
//! one table look-up per occupied cell, and the exact step count from every cell to
//! the target gives both the lower bound and the rollouts' guidance. They steer robots
//! under either motion model (under slide motion each robot counts on its nearest
//! cell and the plan is re-made whenever the swarm is not where it predicted; on a
//! lattice maze the cells are the maze's, see [`CellWorld::of_lattice`]).
//!
//! * `dsp` — dynamic shortest path ([`Dsp`], Mahadev et al., CASE 2016);
//! * `mte` — move to extremum ([`Mte`], Becker et al., ICRA 2020);
//! * `min-sum` — greedy descent of the summed step counts with MTE merges when it
//!   stalls ([`MinSum`], the same paper's MSTE);
//! * `gather` — ours, the pilot method over runs of one or two moves with a complete
//!   rollout ([`Gather`]), from a first sequence searched backwards from the target
//!   ([`backward_sequence`]).
//!
//! The first three merge every robot into one cell and then walk it home; they are
//! complete on any connected map and are here as the references every comparison
//! needs.

mod backward;
mod cellmoves;
mod dsp;
mod mte;
mod pilot;
mod polish;

use crate::lattice::Lattice;
use crate::motion::cells::{CellWorld, NONE, Occupied};

use super::{Held, Policy, StepContext, evenly_spaced_nd};
use cellmoves::CellMoves;

pub use backward::backward_sequence;
pub use dsp::Dsp;
pub use mte::{MinSum, Mte};
pub use pilot::{Gather, GatherParams};

/// The moves of a cell planner: the actuator's directions, or 8 evenly spaced ones
/// (the king moves) when it has no limit.
fn moves_of<const D: usize>(ctx: &StepContext<'_, D>) -> Vec<[f64; D]> {
    if ctx.allowed.is_empty() {
        evenly_spaced_nd::<D>(8)
    } else {
        ctx.allowed.to_vec()
    }
}

/// A [`CellWorld`] kept between steps and rebuilt when the target, the actuator or
/// the motion changes.
#[derive(Debug, Clone, Default)]
struct WorldCache<const D: usize> {
    world: Option<(CellWorld<D>, Vec<[f64; D]>)>,
}

impl<const D: usize> WorldCache<D> {
    /// The world for this step; the flag says it was (re)built. Under slide motion on
    /// a lattice maze that is the world of its cells ([`lattice_world`]), else the
    /// world of the nodes.
    fn get(&mut self, ctx: &StepContext<'_, D>) -> (&CellWorld<D>, bool) {
        let rollout = ctx.rollout();
        if let Some(lattice) = lattice_usable(ctx) {
            // Kept while it serves and every robot is on one of its cells.
            let fresh = !matches!(&self.world, Some((w, _)) if w.serves_lattice(&rollout)
                && ctx.agents.iter().all(|a| w.cell_at(a.position).is_some()));
            if !fresh {
                return (&self.world.as_ref().expect("cached").0, false);
            }
            if let Some(world) = CellWorld::of_lattice(&rollout, lattice) {
                // Only the cells within half as far again as the farthest robot (and
                // 16 moves), so that the pair table fits on large mazes.
                let far = ctx
                    .agents
                    .iter()
                    .filter_map(|a| world.cell_at(a.position))
                    .map(|c| world.to_target(c))
                    .max()
                    .unwrap_or(0);
                let world = world.within(far.saturating_add(far / 2).saturating_add(16));
                let moves = (0..world.moves()).map(|m| world.direction(m)).collect();
                self.world = Some((world, moves));
                return (&self.world.as_ref().expect("just built").0, true);
            }
        }
        let moves = moves_of(ctx);
        let fresh = !matches!(&self.world,
            Some((w, _)) if w.serves_rollout(&rollout, &moves));
        if fresh {
            let world = CellWorld::of_rollout(&rollout, &moves);
            self.world = Some((world, moves));
        }
        (&self.world.as_ref().expect("just built").0, fresh)
    }
}

/// The map's lattice when a planner can plan over its cells at this step: slide
/// motion on a lattice maze, an actuator that makes the axis directions, and robots of
/// one speed ([`CellWorld::of_lattice`] checks the rest).
fn lattice_usable<'a, const D: usize>(ctx: &StepContext<'a, D>) -> Option<&'a Lattice<D>> {
    if ctx.motion != crate::motion::Motion::Slide || ctx.factors.iter().any(|&f| f != 1.0) {
        return None;
    }
    let axes_allowed = ctx.allowed.is_empty()
        || (0..2 * D).all(|m| {
            let mut u = [0.0; D];
            u[m % D] = if m < D { 1.0 } else { -1.0 };
            ctx.allowed
                .iter()
                .any(|a| a.iter().zip(&u).all(|(x, y)| (x - y).abs() < 1e-9))
        });
    axes_allowed.then(|| ctx.field.grid().lattice()).flatten()
}

/// Whether the planners here would plan over the cells of a lattice maze at this step
/// (see [`CellWorld::of_lattice`]): what `critical` asks before handing a dispersed
/// swarm to [`Gather`].
pub fn lattice_world<const D: usize>(ctx: &StepContext<'_, D>) -> Option<CellWorld<D>> {
    CellWorld::of_lattice(&ctx.rollout(), lattice_usable(ctx)?)
}

/// The occupied cells of the robots taking part.
fn occupied_of<const D: usize>(world: &CellWorld<D>, ctx: &StepContext<'_, D>) -> Occupied {
    world.occupied(ctx.agents.iter().map(|a| a.position))
}

/// A step-by-step cell planner: the next move for a state, keeping what it tracks
/// (e.g. the pair being merged) in itself.
trait Decider<const D: usize>: Send {
    /// Forget everything tracked (a new world, or the swarm is not where predicted).
    fn reset(&mut self);
    /// The next move from `occ`, or `None` when every robot is in the target. The
    /// decider updates what it tracks as if the move is made.
    fn decide(&mut self, world: &CellWorld<D>, occ: &Occupied) -> Option<usize>;
}

/// Run `decider` from `occ` until every robot is in the target: the moves, or `None`
/// when that takes more than `cap` moves.
fn roll_out<const D: usize>(
    decider: &mut dyn Decider<D>,
    world: &CellWorld<D>,
    occ: &Occupied,
    cap: usize,
) -> Option<Vec<u8>> {
    let mut moves = Vec::new();
    let mut s = occ.clone();
    loop {
        if world.all_in(&s) {
            return Some(moves);
        }
        if moves.len() >= cap {
            return None;
        }
        let m = decider.decide(world, &s)?;
        moves.push(m as u8);
        s = world.step(&s, m);
    }
}

/// A [`Decider`] as a steering policy.
struct CellPolicy<const D: usize, T> {
    name: &'static str,
    cache: WorldCache<D>,
    decider: T,
    /// The state the last move was predicted to lead to.
    predicted: Option<Occupied>,
    /// The steps of the cell moves of a lattice maze.
    cell_moves: CellMoves<D>,
}

impl<const D: usize, T: Decider<D>> CellPolicy<D, T> {
    fn new(name: &'static str, decider: T) -> Self {
        Self {
            name,
            cache: WorldCache::default(),
            decider,
            predicted: None,
            cell_moves: CellMoves::default(),
        }
    }
}

impl<const D: usize, T: Decider<D>> Policy<D> for CellPolicy<D, T> {
    fn name(&self) -> &'static str {
        self.name
    }

    fn replan(&mut self) {
        self.predicted = None;
        self.cell_moves.reset();
    }

    /// The steps of a lattice cell move under way, as [`Policy::direction`] makes
    /// them, without sampling every robot.
    fn held(&mut self, held: &Held<'_, D>) -> Option<[f64; D]> {
        if !held.any_agent {
            return None;
        }
        self.cell_moves.queue.pop_front()
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        if let Some(u) = self.cell_moves.queue.pop_front() {
            return u;
        }
        let (world, fresh) = self.cache.get(ctx);
        if fresh {
            self.cell_moves.reset();
        }
        if let Some(&(lattice, _)) = world.lattice() {
            let target = ctx.field.target().position;
            if let Some(u) = self.cell_moves.align(world, &lattice, ctx.agents, target) {
                self.predicted = None;
                return u;
            }
        }
        let occ = occupied_of(world, ctx);
        if fresh || self.predicted.as_ref() != Some(&occ) {
            self.decider.reset();
        }
        match self.decider.decide(world, &occ) {
            Some(m) if world.lattice().is_some() => {
                self.predicted = Some(world.step(&occ, m));
                self.cell_moves.push(world, m, &occ.cells);
                self.cell_moves.queue.pop_front().expect("a move has steps")
            }
            Some(m) => {
                self.predicted = Some(world.step(&occ, m));
                world.direction(m)
            }
            None => {
                self.predicted = Some(occ);
                [0.0; D]
            }
        }
    }
}

/// The cell of `occ` farthest from `x` under the step counts `dist` (to `x`), the
/// first on ties; cells that cannot reach `x` are skipped.
fn farthest(occ: &Occupied, dist: &[u32]) -> Option<u32> {
    occ.cells
        .iter()
        .copied()
        .filter(|&c| dist[c as usize] != NONE)
        .fold(None, |best: Option<u32>, c| match best {
            Some(b) if dist[b as usize] >= dist[c as usize] => Some(b),
            _ => Some(c),
        })
}

/// The pair to merge next, as DSP chooses it: from the first occupied cell the
/// farthest `a`, then from `a` the farthest `b` (distances along the moves).
fn far_pair<const D: usize>(world: &CellWorld<D>, occ: &Occupied) -> Option<(u32, u32)> {
    let x = *occ.cells.first()?;
    let a = farthest(occ, &world.steps_to(&[x]))?;
    let b = farthest(occ, &world.steps_to(&[a]))?;
    (a != b).then_some((a, b))
}

/// When one cell is left: its way into the target.
fn walk_home<const D: usize>(world: &CellWorld<D>, c: u32) -> Option<usize> {
    (0..world.moves()).find(|&m| {
        let here = world.to_target(c);
        here != 0 && world.to_target(world.next(c, m)) + 1 == here
    })
}

/// Whether cell `c` is occupied in `occ`.
fn holds(occ: &Occupied, c: u32) -> bool {
    occ.cells.binary_search(&c).is_ok()
}
