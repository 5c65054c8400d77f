//! DSP, dynamic shortest path (Mahadev, Krupke, Reinhardt, Fekete, Becker, CASE 2016).
//!
//! Pick two occupied cells `a`, `b` (from any cell the farthest `a`, then from `a` the
//! farthest `b`); repeat "move along `a`'s shortest path towards `b`'s *current*
//! cell" until they share a cell; merge and repeat with the next pair. When one cell
//! is left, walk it into the target. `a` always moves and gets one step closer to
//! where `b` was, so the pair's distance shrinks whenever a wall stops `b`.
//!
//! Interpretation: distances are step counts along the actuator's moves (8 king
//! moves by default); ties go to the first move in angle order. When the swarm is not
//! where the last move predicted (slide motion, closed loop), the pair is chosen
//! anew.

use crate::motion::cells::{CellWorld, Occupied};

use super::{CellPolicy, Decider, far_pair, holds, walk_home};
use crate::steer::Policy;

/// The DSP state: the pair being merged and the step counts to `b`'s cell.
#[derive(Debug, Clone, Default)]
pub(super) struct DspDecider {
    pair: Option<(u32, u32)>,
    /// Step counts to the cell they were computed for.
    to_b: Option<(u32, Vec<u32>)>,
}

impl<const D: usize> Decider<D> for DspDecider {
    fn reset(&mut self) {
        self.pair = None;
        self.to_b = None;
    }

    fn decide(&mut self, world: &CellWorld<D>, occ: &Occupied) -> Option<usize> {
        if world.all_in(occ) {
            return None;
        }
        if occ.len() == 1 {
            return walk_home(world, occ.cells[0]);
        }
        let valid = |p: &(u32, u32)| p.0 != p.1 && holds(occ, p.0) && holds(occ, p.1);
        if !self.pair.as_ref().is_some_and(valid) {
            self.pair = far_pair(world, occ);
        }
        let (a, b) = self.pair?;
        if self.to_b.as_ref().is_none_or(|(c, _)| *c != b) {
            self.to_b = Some((b, world.steps_to(&[b])));
        }
        let dist = &self.to_b.as_ref().expect("just set").1;
        let m = world.downhill(a, dist)?;
        self.pair = Some((world.next(a, m), world.next(b, m)));
        Some(m)
    }
}

/// DSP as a steering policy (`--policy dsp`).
pub struct Dsp;

impl Dsp {
    /// The policy.
    #[allow(clippy::new_ret_no_self)]
    pub fn new<const D: usize>() -> Box<dyn Policy<D>> {
        Box::new(CellPolicy::new("dsp", DspDecider::default()))
    }
}
