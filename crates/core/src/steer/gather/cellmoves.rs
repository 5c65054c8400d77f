//! Cell moves of a lattice maze made into steps of slide motion.
//!
//! In the world of a lattice maze's cells ([`CellWorld::of_lattice`]) a move is one
//! pitch along an axis, `pitch / speed` steps. A robot stopped by a wall rests on its
//! face, and a robot that then moves along that face can be caught by the rounded
//! corner where the wall ends (the smooth walls of slide motion). So the cells whose
//! robots rest on a face are tracked, and before a move that would take any of them
//! along the face (or away from it, keeping the offset of the face) the swarm makes
//! one step more towards that wall and one step back: the robots that were free go
//! there and back, and those against the wall stand a step from it, where every
//! cell move is exact again.
//!
//! Before the first plan the swarm is *aligned* with the cells: robots that start in
//! a passage between two cells (out of phase on its axis) are pushed, along each axis
//! in turn, towards the target as far as any robot can go, which leaves each of them
//! against a wall, inside a cell's span.

use std::collections::VecDeque;

use crate::lattice::Lattice;
use crate::motion::cells::CellWorld;
use crate::steer::Agent;

/// The steps still to make and which robots rest against walls.
#[derive(Debug, Clone, Default)]
pub(super) struct CellMoves<const D: usize> {
    /// Steps still to make.
    pub(super) queue: VecDeque<[f64; D]>,
    /// Per axis: the move that last stopped robots against a wall along it, and the
    /// cells (sorted) whose robots may rest on that wall's face.
    faces: Vec<Option<(usize, Vec<u32>)>>,
    /// Whether the swarm has been aligned with the cells in this world.
    aligned: bool,
}

impl<const D: usize> CellMoves<D> {
    /// Forget everything (a new world, or the swarm is not where planned).
    pub(super) fn reset(&mut self) {
        *self = Self::default();
    }

    /// Queue the steps of move `m` from the occupied cells `cells` (sorted). Robots
    /// resting on a wall's face that `m` would move — along the face, or away from
    /// it keeping their offset — first step off it: one step more towards the wall
    /// and one step back, which moves every other robot there and back again.
    pub(super) fn push(&mut self, world: &CellWorld<D>, m: usize, cells: &[u32]) {
        if self.faces.len() != D {
            self.faces = vec![None; D];
        }
        let axis = m % D;
        for k in 0..D {
            let Some((pressed, at)) = &mut self.faces[k] else {
                continue;
            };
            let pressed = *pressed;
            let step_off = if k == axis {
                // Away from the face keeping its offset (the same way, they stay).
                pressed != m && at.iter().any(|&c| world.next(c, m) != c)
            } else {
                // Along the face: safe while the wall goes on, i.e. the cell reached
                // has a wall on that side too (the wall between them always does).
                at.iter().any(|&c| {
                    let n = world.next(c, m);
                    n != c && world.next(n, pressed) != n
                })
            };
            if step_off {
                let v = world.direction(pressed);
                self.queue.push_back(v);
                self.queue.push_back(v.map(|x| -x));
                self.faces[k] = None;
            } else if k != axis {
                at.iter_mut().for_each(|c| *c = world.next(*c, m));
                at.sort_unstable();
                at.dedup();
            }
        }
        let u = world.direction(m);
        self.queue
            .extend(std::iter::repeat_n(u, world.steps_per_move()));
        // The cells after the move; those that did not move now hold robots pressed
        // against the wall ahead, and the other axes' pressed cells did not move.
        let stopped: Vec<u32> = cells
            .iter()
            .copied()
            .filter(|&c| world.next(c, m) == c)
            .collect();
        let kept = match self.faces[axis].take() {
            Some((pressed, at)) if pressed == m => at,
            _ => Vec::new(),
        };
        let mut at: Vec<u32> = kept.into_iter().chain(stopped).collect();
        at.sort_unstable();
        at.dedup();
        self.faces[axis] = (!at.is_empty()).then_some((m, at));
    }

    /// The first step of aligning `agents` with the cells, when some lie in a
    /// passage (all the swarm at the start, or more than one in a hundred later);
    /// `None` when no alignment is needed.
    pub(super) fn align(
        &mut self,
        world: &CellWorld<D>,
        lattice: &Lattice<D>,
        agents: &[Agent<D>],
        target: [f64; D],
    ) -> Option<[f64; D]> {
        let off = agents
            .iter()
            .filter(|a| !(0..D).all(|k| lattice.in_phase(a.position, k)))
            .count();
        if off == 0 || self.aligned {
            return None;
        }
        self.aligned = true;
        let n = agents.len() as f64;
        // Each robot's cell (a robot in a passage belongs to the cell before it) and
        // whether it lies in a passage of each axis, followed through the pushes.
        let mut cells: Vec<(u32, [bool; D])> = agents
            .iter()
            .filter_map(|a| {
                let off = std::array::from_fn(|k| !lattice.in_phase(a.position, k));
                world.cell_at(a.position).map(|c| (c, off))
            })
            .collect();
        for k in 0..D {
            let mean = agents.iter().map(|a| a.position[k]).sum::<f64>() / n;
            let m = if target[k] < mean { k + D } else { k };
            // As far as any robot in a passage of this axis can go.
            let run = cells
                .iter()
                .filter(|(_, off)| off[k])
                .map(|&(c, _)| straight_run(world, c, m))
                .max();
            let Some(run) = run else { continue };
            for _ in 0..=run {
                let mut occ: Vec<u32> = cells.iter().map(|&(c, _)| c).collect();
                occ.sort_unstable();
                occ.dedup();
                self.push(world, m, &occ);
                cells.iter_mut().for_each(|(c, _)| *c = world.next(*c, m));
            }
        }
        self.queue.pop_front()
    }
}

/// Cells a robot on `c` passes under move `m` repeated until it stops.
fn straight_run<const D: usize>(world: &CellWorld<D>, mut c: u32, m: usize) -> usize {
    let mut n = 0;
    loop {
        let next = world.next(c, m);
        if next == c || n > world.cells() {
            return n;
        }
        c = next;
        n += 1;
    }
}

#[cfg(test)]
mod tests {
    use crate::field::Field;
    use crate::maps;
    use crate::sim::{Driver, SimParams, Swarm, simulate};
    use crate::steer::{Critical, CriticalParams, Gather, GatherParams, Policy};

    /// A 120² maze (11 × 11 cells of 8 px on a 10 px pitch) and robots on every
    /// 23rd free pixel of it, passages included.
    fn maze() -> (Field<2>, Vec<[f64; 2]>) {
        let m = maps::maze(120, 4, 8, 0.0).unwrap();
        let start: Vec<[f64; 2]> = (0..120 * 120)
            .map(|i| [(i % 120) as f64, (i / 120) as f64])
            .filter(|&p| m.canvas.is_free_at(p))
            .step_by(23)
            .collect();
        (m.default_field(), start)
    }

    fn run(
        field: &Field<2>,
        start: &[[f64; 2]],
        policy: &mut dyn Policy<2>,
        max_steps: usize,
        noise: f64,
    ) -> (usize, usize, Vec<[f64; 2]>) {
        run_with(field, start, policy, max_steps, noise, None)
    }

    fn run_with(
        field: &Field<2>,
        start: &[[f64; 2]],
        policy: &mut dyn Policy<2>,
        max_steps: usize,
        noise: f64,
        directions: Option<usize>,
    ) -> (usize, usize, Vec<[f64; 2]>) {
        let params = SimParams {
            speed: 2.0,
            max_steps,
            noise,
            seed: 5,
            directions,
            ..SimParams::default()
        };
        let mut swarm = Swarm::new(field, start.to_vec()).unwrap();
        let out = simulate(
            field,
            &mut swarm,
            Driver::Policy(policy),
            &params,
            |_, _, _| {},
        )
        .unwrap();
        let directions = out.steps.iter().map(|s| s.direction).collect();
        (out.reached, out.lower_bound, directions)
    }

    fn quick() -> GatherParams {
        GatherParams {
            polish_first: 100,
            polish_lineages: 1,
            ..GatherParams::default()
        }
    }

    #[test]
    fn a_swarm_spread_over_a_lattice_maze_is_gathered_by_cell_moves() {
        let (field, start) = maze();
        assert!(start.len() > 150, "{}", start.len());
        let mut gather = Gather::new(quick()).unwrap();
        let (reached, bound, directions) = run(&field, &start, &mut gather, 6000, 0.0);
        assert_eq!(reached, start.len(), "every robot home");
        // Every step is along an axis (the cell moves, the alignment and the steps off
        // the walls), and the whole run is a few times the lower bound.
        for u in &directions {
            assert!(
                u.iter().filter(|&&x| x == 0.0).count() == 1 && u.iter().any(|&x| x.abs() == 1.0),
                "{u:?}"
            );
        }
        assert!(
            directions.len() <= 6 * bound,
            "{} steps against a lower bound of {bound}",
            directions.len()
        );
    }

    #[test]
    fn an_actuator_of_eight_directions_makes_the_same_cell_moves() {
        // The actuator's axis directions are computed (cos 90° is not exactly 0), and
        // still count as the axes: the plan is the same as with no limit.
        let (field, start) = maze();
        let mut free = Gather::new(quick()).unwrap();
        let mut eight = Gather::new(quick()).unwrap();
        let (reached, _, a) = run_with(&field, &start, &mut free, 6000, 0.0, None);
        let (reached8, _, b) = run_with(&field, &start, &mut eight, 6000, 0.0, Some(8));
        assert_eq!(reached, start.len());
        assert_eq!(reached8, start.len());
        assert_eq!(a.len(), b.len());
        for (u, v) in a.iter().zip(&b) {
            assert!(
                (u[0] - v[0]).abs() < 1e-9 && (u[1] - v[1]).abs() < 1e-9,
                "{u:?} {v:?}"
            );
        }
    }

    #[test]
    fn critical_hands_a_dispersed_swarm_on_a_lattice_maze_to_cell_plans() {
        let (field, start) = maze();
        // The alignment comes first, before any search: the first steps of `critical`
        // are those of `gather`, a push along x towards the target.
        let mut critical = Critical::new(CriticalParams::default()).unwrap();
        let mut gather = Gather::new(GatherParams::default()).unwrap();
        let (_, _, a) = run(&field, &start, &mut critical, 12, 0.0);
        let (_, _, b) = run(&field, &start, &mut gather, 12, 0.0);
        assert_eq!(a, b);
        assert_eq!(a[0], [-1.0, 0.0]);
        let mut own = Critical::new(CriticalParams {
            relay_below: 0.0,
            ..CriticalParams::default()
        })
        .unwrap();
        let (_, _, c) = run(&field, &start, &mut own, 12, 0.0);
        assert_ne!(a, c);
    }

    #[test]
    fn cell_plans_that_noise_keeps_from_coming_true_are_noticed() {
        let (field, start) = maze();
        let mut quiet = Gather::new(quick()).unwrap();
        let (reached, _, _) = run(&field, &start, &mut quiet, 6000, 0.0);
        assert_eq!(reached, start.len());
        assert!(!quiet.derailed(), "without noise the plans come true");
        let mut noisy = Gather::new(quick()).unwrap();
        run(&field, &start, &mut noisy, 600, 0.5);
        assert!(
            noisy.derailed(),
            "noise moves robots off their cells' plans"
        );
    }
}
