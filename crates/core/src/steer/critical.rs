//! Critical-path look-ahead (draft).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Agent, Policy, StepContext, angle, evenly_spaced_nd, unit};
use crate::error::{CoreError, non_negative};
use crate::sim::slide;

/// Parameters of [`Critical`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CriticalParams {
    /// Evenly spaced candidate directions (besides the previous direction and the
    /// desired directions of the farthest robots), when the actuator is unconstrained.
    pub candidates: usize,
    /// Look-ahead durations in steps.
    pub horizons: Vec<usize>,
    /// Robots simulated, evenly spread over the robots taking part.
    pub sample: usize,
    /// The farthest robots, always simulated besides the sample.
    pub tail: usize,
    /// Steps between two re-plans.
    pub replan_every: usize,
    /// Weight of the largest remaining distance against the mean.
    pub max_weight: f64,
    /// Penalty per radian of turn, in units of one step's travel.
    pub turn_penalty: f64,
}

impl Default for CriticalParams {
    fn default() -> Self {
        Self {
            candidates: 24,
            horizons: vec![16, 64, 160],
            sample: 128,
            tail: 16,
            replan_every: 8,
            max_weight: 1.0,
            turn_penalty: 0.05,
        }
    }
}

/// Critical-path look-ahead; see the module documentation.
#[derive(Debug, Clone)]
pub struct Critical<const D: usize> {
    params: CriticalParams,
    held: Option<(Cand<D>, usize)>,
}

impl<const D: usize> Critical<D> {
    /// A critical-path look-ahead policy.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] for zero candidates, sample, re-plan interval
    /// or horizons, or a negative weight.
    pub fn new(params: CriticalParams) -> Result<Self, CoreError> {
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
        non_negative("max_weight", params.max_weight)?;
        non_negative("turn_penalty", params.turn_penalty)?;
        let mut params = params;
        params.horizons.sort_unstable();
        params.horizons.dedup();
        Ok(Self { params, held: None })
    }
}

fn env(name: &str, d: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(d)
}

/// A plan candidate: a fixed direction, or following one robot's desired direction.
#[derive(Debug, Clone, Copy)]
enum Cand<const D: usize> {
    Fixed([f64; D]),
    Follow(usize),
}

impl<const D: usize> Policy<D> for Critical<D> {
    fn name(&self) -> &'static str {
        "critical"
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        let agents = ctx.agents;
        if agents.is_empty() {
            return ctx.previous.unwrap_or([0.0; D]);
        }
        let replan = env("CR_REPLAN", self.params.replan_every as f64) as usize;
        if let Some((c, at)) = self.held {
            if ctx.step < at + replan {
                match c {
                    Cand::Fixed(u) => return u,
                    Cand::Follow(i) => {
                        if let Some(a) = agents.iter().find(|a| a.index == i) {
                            if a.desired.iter().any(|&x| x != 0.0) {
                                return a.desired;
                            }
                        }
                    }
                }
            }
        }
        let p = &self.params;
        let max_weight = env("CR_MAXW", p.max_weight);
        let bins = env("CR_BINS", 8.0) as usize;
        let fixed = env("CR_FIXED", 1.0) > 0.0;
        let horizons: Vec<usize> = std::env::var("CR_H")
            .ok()
            .map(|s| s.split(',').filter_map(|x| x.parse().ok()).collect())
            .unwrap_or_else(|| p.horizons.clone());
        // The robots by remaining distance, farthest first (ties: lowest index).
        let mut order: Vec<usize> = (0..agents.len()).collect();
        order.sort_by(|&a, &b| {
            agents[b]
                .remaining
                .total_cmp(&agents[a].remaining)
                .then(agents[a].index.cmp(&agents[b].index))
        });
        let mut cands: Vec<Cand<D>> = Vec::new();
        if fixed {
            let dirs: Vec<[f64; D]> = if ctx.allowed.is_empty() {
                evenly_spaced_nd::<D>(p.candidates)
            } else {
                ctx.allowed.to_vec()
            };
            cands.extend(dirs.into_iter().map(|u| Cand::Fixed(unit(u))));
        }
        // Leaders: the farthest robot of each bin of desired directions.
        let mut seen = vec![false; bins.max(1)];
        for &j in &order {
            let a = &agents[j];
            if a.desired.iter().all(|&x| x == 0.0) {
                continue;
            }
            let ang = if D >= 2 { a.desired[1].atan2(a.desired[0]) } else { 0.0 };
            let b = (((ang + std::f64::consts::PI) / std::f64::consts::TAU * bins as f64) as usize)
                .min(bins - 1);
            if !seen[b] {
                seen[b] = true;
                cands.push(Cand::Follow(j));
            }
        }
        if let Some((Cand::Follow(i), _)) = self.held {
            if let Some(j) = agents.iter().position(|a| a.index == i) {
                cands.push(Cand::Follow(j));
            }
        }
        let n = agents.len().min(p.sample);
        let mut sample: Vec<[f64; D]> = (0..n)
            .map(|j| agents[j * agents.len() / n].position)
            .collect();
        sample.extend(order.iter().take(p.tail).map(|&j| agents[j].position));
        let m = sample.len() as f64;
        let field = ctx.field;
        let grid = field.grid();
        let longest = *horizons.last().expect("non-empty");
        let allowed = ctx.allowed;
        let eps = env("CR_EPS", 0.01);
        let s_of = |sum: f64, max: f64| sum / m + max_weight * max;
        let s0 = {
            let (mut sum, mut max) = (0.0, 0.0f64);
            for &q in &sample {
                if !field.has_arrived(q) {
                    let s = field.distance_at_point(q).unwrap_or(0.0);
                    sum += s;
                    max = max.max(s);
                }
            }
            s_of(sum, max)
        };
        // The step-by-step moves of a candidate, for `len` steps (a follower stops
        // its plan when its leader arrives).
        let plan_of = |c: &Cand<D>, len: usize| -> Vec<[f64; D]> {
            let mut plan = Vec::with_capacity(len);
            match *c {
                Cand::Fixed(u) => plan.resize(len, u.map(|x| x * ctx.speed)),
                Cand::Follow(j) => {
                    let mut q = agents[j].position;
                    let mut u = agents[j].desired;
                    for _ in 0..len {
                        if field.has_arrived(q) {
                            break;
                        }
                        let us = super::snap(u, allowed);
                        plan.push(us.map(|x| x * ctx.speed));
                        q = slide(grid, q, us.map(|x| x * ctx.speed));
                        if let Some((d, _)) = field.sample_with_distance(q) {
                            if d.iter().any(|&x| x != 0.0) {
                                u = d;
                            }
                        }
                    }
                }
            }
            plan
        };
        // Best progress rate of a candidate over the horizons.
        let rate = |c: &Cand<D>| -> (f64, usize) {
            let plan = plan_of(c, longest);
            if plan.is_empty() {
                return (f64::NEG_INFINITY, 0);
            }
            let hs: Vec<usize> = horizons
                .iter()
                .map(|&h| h.min(plan.len()))
                .collect();
            let mut sums = vec![0.0; hs.len()];
            let mut maxs = vec![0.0f64; hs.len()];
            for &start in &sample {
                let mut q = start;
                let mut arrived = field.has_arrived(q);
                let mut h = 0;
                for (t, v) in plan.iter().enumerate() {
                    if !arrived {
                        q = slide(grid, q, *v);
                        arrived = field.has_arrived(q);
                    }
                    while h < hs.len() && t + 1 == hs[h] {
                        if !arrived {
                            let s = field.distance_at_point(q).unwrap_or(0.0);
                            sums[h] += s;
                            maxs[h] = maxs[h].max(s);
                        }
                        h += 1;
                    }
                }
            }
            let (best, bh) = (0..hs.len())
                .map(|h| ((s0 - s_of(sums[h], maxs[h])) / hs[h] as f64, hs[h]))
                .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a });
            let first = unit(plan[0]);
            let turn = ctx.previous.map_or(0.0, |prev| angle(&prev, &first));
            (best - p.turn_penalty * turn / 100.0, bh)
        };
        let rh: Vec<(f64, usize)> = cands.par_iter().map(rate).collect();
        let scores: Vec<f64> = rh.iter().map(|x| x.0).collect();
        let mut best = scores
            .iter()
            .enumerate()
            .fold(
                (0, f64::NEG_INFINITY),
                |(bi, bs), (i, &s)| if s > bs { (i, s) } else { (bi, bs) },
            )
            .0;
        let commit = env("CR_COMMIT", 1.0) > 0.0;
        let mut hold = if commit { rh[best].1.max(1) } else { replan };
        if scores[best] <= eps * ctx.speed {
            // No progress in sight: escort a leader home, the one bringing the most
            // sample robots home per step.
            let esc = |c: &Cand<D>| -> f64 {
                let Cand::Follow(j) = *c else {
                    return f64::NEG_INFINITY;
                };
                let cap = (3.0 * agents[j].remaining / ctx.speed) as usize + 50;
                let plan = plan_of(c, cap);
                if plan.is_empty() {
                    return f64::NEG_INFINITY;
                }
                let mut home = 0usize;
                for &start in &sample {
                    let mut q = start;
                    let mut arrived = field.has_arrived(q);
                    for v in &plan {
                        if arrived {
                            break;
                        }
                        q = slide(grid, q, *v);
                        arrived = field.has_arrived(q);
                    }
                    if arrived {
                        home += 1;
                    }
                }
                home as f64 / plan.len() as f64
            };
            let e: Vec<f64> = cands.par_iter().map(esc).collect();
            let (bi, bs) = e.iter().enumerate().fold(
                (0, f64::NEG_INFINITY),
                |(bi, bs), (i, &s)| if s > bs { (i, s) } else { (bi, bs) },
            );
            if bs > f64::NEG_INFINITY {
                best = bi;
                if let Cand::Follow(j) = cands[bi] {
                    hold = (3.0 * agents[j].remaining / ctx.speed) as usize + 50;
                }
            }
        }
        if std::env::var("CR_DEBUG").is_ok() {
            eprintln!("step {} n {} cands {} best {:?} rate {:.3} hold {hold}", ctx.step, agents.len(), cands.len(), cands[best], scores[best]);
        }
        let (held, u) = match cands[best] {
            Cand::Fixed(u) => (Cand::Fixed(u), u),
            Cand::Follow(j) => (Cand::Follow(agents[j].index), agents[j].desired),
        };
        self.held = Some((held, (ctx.step + hold).saturating_sub(replan)));
        u
    }
}
