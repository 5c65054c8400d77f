//! Farthest robot first.

use super::{Policy, StepContext};

/// The desired direction of the robot with the largest remaining intrinsic distance
/// (ties: the lowest index).
#[derive(Debug, Clone, Copy, Default)]
pub struct Farthest;

impl<const D: usize> Policy<D> for Farthest {
    fn name(&self) -> &'static str {
        "farthest"
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        ctx.agents
            .iter()
            .fold(None::<&super::Agent<D>>, |best, a| match best {
                Some(b) if b.remaining >= a.remaining => Some(b),
                _ => Some(a),
            })
            .map_or([0.0; D], |a| a.desired)
    }
}
