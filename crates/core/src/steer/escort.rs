//! Escorting stragglers home when a policy stops making progress.

use serde::{Deserialize, Serialize};

use super::{Policy, StepContext};

/// When to escort. Part of the `[policy]` section as `escort_patience`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EscortParams {
    /// Steps without progress (no arrival, mean remaining distance not down by 1 %)
    /// after which the robot nearest to the target is escorted home on its own
    /// desired direction, until it has arrived or for at most twice its remaining
    /// distance; then the wrapped policy resumes. 0 disables escorting.
    pub patience: usize,
}

impl Default for EscortParams {
    fn default() -> Self {
        Self { patience: 50 }
    }
}

/// A policy with the escort rule: serving one robot at a time always ends with that
/// robot home, so a swarm that has stalled still drains, robot by robot (robots
/// clumped in the same pocket travel home together).
pub struct Escorted<const D: usize> {
    inner: Box<dyn Policy<D>>,
    params: EscortParams,
    /// (agents, best mean remaining distance, step) at the last sign of progress.
    progress: Option<(usize, f64, usize)>,
    /// The robot being escorted and the step at which escorting gives up.
    escort: Option<(usize, usize)>,
}

impl<const D: usize> Escorted<D> {
    /// Wrap `inner`.
    pub fn new(inner: Box<dyn Policy<D>>, params: EscortParams) -> Self {
        Self {
            inner,
            params,
            progress: None,
            escort: None,
        }
    }
}

impl<const D: usize> Policy<D> for Escorted<D> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        let agents = ctx.agents;
        if agents.is_empty() {
            return ctx.previous.unwrap_or([0.0; D]);
        }
        if let Some((robot, until)) = self.escort {
            match agents.iter().find(|a| a.index == robot) {
                Some(a) if ctx.step < until && a.desired.iter().any(|&x| x != 0.0) => {
                    return a.desired;
                }
                _ => {
                    self.escort = None;
                    self.progress = None;
                }
            }
        }
        let mean = agents.iter().map(|a| a.remaining).sum::<f64>() / agents.len() as f64;
        match self.progress {
            None => self.progress = Some((agents.len(), mean, ctx.step)),
            Some((count, best, _)) if agents.len() < count || mean < 0.99 * best => {
                self.progress = Some((agents.len(), mean, ctx.step));
            }
            Some((_, _, since))
                if self.params.patience > 0 && ctx.step >= since + self.params.patience =>
            {
                let near = agents
                    .iter()
                    .filter(|a| a.desired.iter().any(|&x| x != 0.0))
                    .min_by(|a, b| {
                        a.remaining
                            .total_cmp(&b.remaining)
                            .then(a.index.cmp(&b.index))
                    });
                if let Some(a) = near {
                    let budget = (2.0 * a.remaining / ctx.speed) as usize + 50;
                    self.escort = Some((a.index, ctx.step + budget));
                    return a.desired;
                }
            }
            Some(_) => {}
        }
        self.inner.direction(ctx)
    }
}
