//! The naive average of the desired directions (the paper's straw man).

use super::{Policy, StepContext, unit};

/// `normalise(Σ v_i)`; keeps the previous direction when the sum vanishes.
#[derive(Debug, Clone, Copy, Default)]
pub struct Average;

impl<const D: usize> Policy<D> for Average {
    fn name(&self) -> &'static str {
        "average"
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        let mut s = [0.0; D];
        for a in ctx.agents {
            for k in 0..D {
                s[k] += a.desired[k];
            }
        }
        let u = unit(s);
        if u.iter().all(|&x| x == 0.0) {
            ctx.previous.unwrap_or(u)
        } else {
            u
        }
    }
}
