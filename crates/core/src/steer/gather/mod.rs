//! Gathering a dispersed swarm: planners over occupied cells of the grid world.
//!
//! Under one common input, only walls bring two robots closer. The planners here see
//! the map as the automaton of [`CellWorld`]: occupied cells are the state, a move is
//! one table look-up per occupied cell, and the exact step count from every cell to
//! the target gives both the lower bound and the rollouts' guidance. They steer robots
//! under either motion model (under slide motion each robot counts on its nearest
//! cell and the plan is re-made whenever the swarm is not where it predicted).
//!
//! * `dsp` — dynamic shortest path ([`Dsp`], Mahadev et al., CASE 2016);
//! * `mte` — move to extremum ([`Mte`], Becker et al., ICRA 2020);
//! * `min-sum` — greedy descent of the summed step counts with MTE merges when it
//!   stalls ([`MinSum`], the same paper's MSTE);
//! * `gather` — ours, the pilot method over runs of one or two moves with a complete
//!   rollout ([`Gather`]).
//!
//! The first three merge every robot into one cell and then walk it home; they are
//! complete on any connected map and are here as the references every comparison
//! needs.

mod dsp;
mod mte;
mod pilot;
mod polish;

use crate::motion::cells::{CellWorld, NONE, Occupied};

use super::{Policy, StepContext, evenly_spaced_nd};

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
    /// The world for this step; the flag says it was (re)built.
    fn get(&mut self, ctx: &StepContext<'_, D>) -> (&CellWorld<D>, bool) {
        let moves = moves_of(ctx);
        let rollout = ctx.rollout();
        let fresh = !matches!(&self.world,
            Some((w, _)) if w.serves_rollout(&rollout, &moves));
        if fresh {
            let world = CellWorld::of_rollout(&rollout, &moves);
            self.world = Some((world, moves));
        }
        (&self.world.as_ref().expect("just built").0, fresh)
    }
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
}

impl<const D: usize, T: Decider<D>> CellPolicy<D, T> {
    fn new(name: &'static str, decider: T) -> Self {
        Self {
            name,
            cache: WorldCache::default(),
            decider,
            predicted: None,
        }
    }
}

impl<const D: usize, T: Decider<D>> Policy<D> for CellPolicy<D, T> {
    fn name(&self) -> &'static str {
        self.name
    }

    fn replan(&mut self) {
        self.predicted = None;
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        let (world, fresh) = self.cache.get(ctx);
        let occ = occupied_of(world, ctx);
        if fresh || self.predicted.as_ref() != Some(&occ) {
            self.decider.reset();
        }
        match self.decider.decide(world, &occ) {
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
