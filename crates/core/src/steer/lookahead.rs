//! An experimental policy: look-ahead over candidate directions.
//!
//! Why the paper's mean-shift strands robots: it follows the *majority* (weighted to
//! the leaders) of the desired directions, and a robot whose desired direction is
//! outside the 60° window of that majority is simply pushed along with it — into the
//! pocket behind an obstacle, to the far wall of a side branch — where its desired
//! direction may stay out of the window for good. The look-ahead instead asks what
//! each candidate direction actually *does* to the swarm, walls included: it moves a
//! sample of the robots along the candidate for each of the `horizons` with the
//! simulation's own wall sliding and scores the candidate by the mean remaining
//! intrinsic distance δ of the sample (an arrived robot counts 0) at the best of those
//! horizons. Because δ is the geodesic distance, a robot in a pocket gains by leaving
//! it the right way, and robots pinned against a wall lose nothing, so the swarm is
//! gathered against walls and drained towards the target. A small penalty on turning
//! keeps the plan smooth; with a discrete actuator the candidates are exactly the
//! allowed directions.
//!
//! Measured limits (see the README): faster than mean-shift on the branch map and far
//! better on the open map with obstacles, but slower in long serpentine channels (it
//! waits for the tail of the swarm at every bend) and fragile under noise there; hence
//! not the default.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Policy, StepContext, angle, evenly_spaced_nd, unit};
use crate::error::{CoreError, non_negative};

/// Parameters of [`Lookahead`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LookaheadParams {
    /// Evenly spaced candidate directions (besides the previous direction and the
    /// farthest robot's desired direction), when the actuator is unconstrained.
    pub candidates: usize,
    /// Look-ahead durations in steps: each candidate is held for each of these
    /// durations (then the field is switched off) and scored at its end.
    pub horizons: Vec<usize>,
    /// Robots simulated (evenly spread over the robots taking part).
    pub sample: usize,
    /// Steps between two re-plans (the chosen direction is held meanwhile).
    pub replan_every: usize,
    /// Penalty per radian of turn from the previous direction, in units of one
    /// step's travel.
    pub turn_penalty: f64,
}

impl Default for LookaheadParams {
    fn default() -> Self {
        Self {
            candidates: 24,
            horizons: vec![4, 16, 64],
            sample: 128,
            replan_every: 4,
            turn_penalty: 0.05,
        }
    }
}

/// Look-ahead steering; see the module documentation.
#[derive(Debug, Clone)]
pub struct Lookahead {
    params: LookaheadParams,
    /// The direction being held and the step it was chosen at.
    held: Option<(Vec<f64>, usize)>,
}

impl Lookahead {
    /// A look-ahead policy.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] for zero candidates, sample, re-plan interval
    /// or horizons.
    pub fn new(params: LookaheadParams) -> Result<Self, CoreError> {
        for (name, v) in [
            ("candidates", params.candidates),
            ("sample", params.sample),
            ("replan_every", params.replan_every),
            (
                "horizons",
                params.horizons.iter().copied().min().unwrap_or(0),
            ),
        ] {
            if v == 0 {
                return Err(CoreError::InvalidParameter {
                    name,
                    value: 0.0,
                    reason: "must be at least 1 (horizons: a non-empty list of positive step counts)",
                });
            }
        }
        non_negative("turn_penalty", params.turn_penalty)?;
        let mut params = params;
        params.horizons.sort_unstable();
        params.horizons.dedup();
        Ok(Self { params, held: None })
    }
}

impl<const D: usize> Policy<D> for Lookahead {
    fn name(&self) -> &'static str {
        "lookahead"
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        let agents = ctx.agents;
        if agents.is_empty() {
            return ctx.previous.unwrap_or([0.0; D]);
        }
        if let Some((u, at)) = &self.held {
            if ctx.step < at + self.params.replan_every && u.len() == D {
                let mut out = [0.0; D];
                out.copy_from_slice(u);
                return out;
            }
        }
        let p = &self.params;
        // Candidates.
        let mut cands: Vec<[f64; D]> = if ctx.allowed.is_empty() {
            let mut c = evenly_spaced_nd::<D>(p.candidates);
            if let Some(prev) = ctx.previous {
                c.push(prev);
            }
            if let Some(far) = agents
                .iter()
                .max_by(|a, b| a.remaining.total_cmp(&b.remaining))
            {
                c.push(far.desired);
            }
            c
        } else {
            ctx.allowed.to_vec()
        };
        cands.retain(|c| c.iter().any(|&x| x != 0.0));
        let cands: Vec<[f64; D]> = cands.into_iter().map(unit).collect();
        // Sample: evenly spread over the agents, deterministic.
        let n = agents.len().min(p.sample);
        let sample: Vec<([f64; D], f64)> = (0..n)
            .map(|j| &agents[j * agents.len() / n])
            .map(|a| (a.position, ctx.factor(a.index)))
            .collect();
        let field = ctx.field;
        let roll = ctx.rollout();
        let longest = *p.horizons.last().expect("validated non-empty");
        // Best (score, horizon index) of one candidate.
        let score = |u: &[f64; D]| -> f64 {
            let mut totals = vec![0.0; p.horizons.len()];
            for &(start, f) in &sample {
                let mut q = start;
                let mut arrived = field.has_arrived(q);
                let mut h = 0;
                for t in 1..=longest {
                    if !arrived {
                        q = roll.step(q, *u, f);
                        arrived = field.has_arrived(q);
                    }
                    if t == p.horizons[h] {
                        if !arrived {
                            totals[h] += field.distance_at_point(q).unwrap_or(0.0);
                        }
                        h += 1;
                    }
                }
            }
            let turn = ctx.previous.map_or(0.0, |prev| angle(&prev, u));
            let best = totals.iter().fold(f64::INFINITY, |m, &t| m.min(t)) / n as f64;
            best + p.turn_penalty * ctx.speed * turn
        };
        let scores: Vec<f64> = cands.par_iter().map(score).collect();
        let best = scores
            .iter()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |(bi, bs), (i, &s)| if s < bs { (i, s) } else { (bi, bs) },
            )
            .0;
        let u = cands[best];
        self.held = Some((u.to_vec(), ctx.step));
        u
    }
    fn replan(&mut self) {
        self.held = None;
    }
}
