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
    tail: Option<(usize, Vec<usize>)>,
    escort_next: bool,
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
        Ok(Self {
            params,
            held: None,
            tail: None,
            escort_next: false,
        })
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
        if self.escort_next && env("CR_AFTER", 1.0) > 0.0 {
            // A gathering move has ended: escort the farthest robot home, as its
            // evaluation assumed.
            self.escort_next = false;
            if let Some(a) = agents
                .iter()
                .filter(|a| a.desired.iter().any(|&x| x != 0.0))
                .fold(None::<&Agent<D>>, |b, a| match b {
                    Some(b) if b.remaining >= a.remaining => Some(b),
                    _ => Some(a),
                })
            {
                let hold = (3.0 * a.remaining / ctx.speed) as usize + 50;
                self.held = Some((Cand::Follow(a.index), (ctx.step + hold).saturating_sub(replan)));
                return a.desired;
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
        // The sample: robots evenly spread over the swarm plus the farthest ones.
        // Its members change only when a robot arrives, so that between arrivals the
        // score is one function of the swarm's state (and a plan cannot cycle).
        if self.tail.as_ref().is_none_or(|(count, _)| *count != agents.len()) {
            let tail: Vec<usize> = order.iter().take(p.tail).map(|&j| agents[j].index).collect();
            self.tail = Some((agents.len(), tail));
        }
        let n = agents.len().min(p.sample);
        let mut sample: Vec<[f64; D]> = (0..n)
            .map(|j| agents[j * agents.len() / n].position)
            .collect();
        if let Some((_, tail)) = &self.tail {
            sample.extend(
                agents
                    .iter()
                    .filter(|a| tail.contains(&a.index))
                    .map(|a| a.position),
            );
        }
        let p = &self.params;
        let m = sample.len() as f64;
        let field = ctx.field;
        let grid = field.grid();
        let longest = *horizons.last().expect("non-empty");
        let allowed = ctx.allowed;
        let eps = env("CR_EPS", 0.01);
        let full_escort = env("CR_FULL", 1.0) > 0.0;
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
        // Following the desired direction from `q` (starting with `u`) until arrival.
        let follow_from = |mut q: [f64; D], mut u: [f64; D], len: usize| -> Vec<[f64; D]> {
            let mut plan = Vec::with_capacity(len);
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
            plan
        };
        // The step-by-step moves of a candidate, for `len` steps (a follower stops
        // its plan when its leader arrives).
        let plan_of = |c: &Cand<D>, len: usize| -> Vec<[f64; D]> {
            let mut plan = Vec::with_capacity(len);
            match *c {
                Cand::Fixed(u) => plan.resize(len, u.map(|x| x * ctx.speed)),
                Cand::Follow(j) => plan = follow_from(agents[j].position, agents[j].desired, len),
            }
            plan
        };
        let _unused = || {
            let len = 0;
            let mut plan: Vec<[f64; D]> = Vec::new();
            {
                {
                    let mut q = agents[0].position;
                    let mut u = agents[0].desired;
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
            let full = match *c {
                Cand::Follow(j) if full_escort => {
                    (3.0 * agents[j].remaining / ctx.speed) as usize + 50
                }
                _ => 0,
            };
            let plan = plan_of(c, longest.max(full));
            if plan.is_empty() {
                return (f64::NEG_INFINITY, 0);
            }
            let mut hs: Vec<usize> = horizons
                .iter()
                .map(|&h| h.min(plan.len()))
                .collect();
            if full > 0 {
                hs.push(plan.len());
            }
            hs.sort_unstable();
            hs.dedup();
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
        let first = self.held.is_none() && env("CR_FIRST", 1.0) > 0.0;
        if first || scores[best] <= eps * ctx.speed {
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
            let (bi, be) = e.iter().enumerate().fold(
                (0, f64::NEG_INFINITY),
                |(bi, bs), (i, &s)| if s > bs { (i, s) } else { (bi, bs) },
            );
            if be > f64::NEG_INFINITY && !first {
                best = bi;
                if let Cand::Follow(j) = cands[bi] {
                    hold = (3.0 * agents[j].remaining / ctx.speed) as usize + 50;
                }
            }
            // Gathering: hold one direction until the sample stops moving, then
            // escort the largest clump.
            let gdirs: Vec<[f64; D]> = if ctx.allowed.is_empty() {
                evenly_spaced_nd::<D>(env("CR_GDIRS", 8.0) as usize)
            } else {
                ctx.allowed.to_vec()
            };
            let cap_g: usize = (grid.shape().iter().sum::<usize>() as f64 / ctx.speed) as usize;
            // Sequential escorts of the farthest robot, each until it arrives: robots
            // home and steps taken (capped).
            let seq_cap = 4 * cap_g;
            let seq = |qs: &mut Vec<[f64; D]>, done: &mut Vec<bool>| -> (usize, usize) {
                let mut t = 0;
                loop {
                    let lead = (0..qs.len())
                        .filter(|&i| !done[i])
                        .map(|i| (i, field.distance_at_point(qs[i]).unwrap_or(0.0)))
                        .fold(None::<(usize, f64)>, |b, x| match b {
                            Some(b) if b.1 >= x.1 => Some(b),
                            _ => Some(x),
                        });
                    let Some((l, r0)) = lead else { break };
                    if t >= seq_cap {
                        break;
                    }
                    let Some((u0, _)) = field.sample_with_distance(qs[l]) else {
                        break;
                    };
                    let cap = ((3.0 * r0 / ctx.speed) as usize + 50).min(seq_cap - t);
                    let plan = follow_from(qs[l], u0, cap);
                    if plan.is_empty() {
                        done[l] = true;
                        continue;
                    }
                    for (q, d) in qs.iter_mut().zip(done.iter_mut()) {
                        for v in &plan {
                            if *d {
                                break;
                            }
                            *q = slide(grid, *q, *v);
                            *d = field.has_arrived(*q);
                        }
                    }
                    t += plan.len();
                    if !done[l] {
                        // The leader did not make it: give up on it in the estimate.
                        done[l] = true;
                    }
                }
                (done.iter().filter(|&&d| d).count(), t)
            };
            let gather = |u: &[f64; D]| -> (f64, usize) {
                let v = u.map(|x| x * ctx.speed);
                let mut qs: Vec<[f64; D]> = sample.clone();
                let mut done: Vec<bool> = qs.iter().map(|&q| field.has_arrived(q)).collect();
                let mut hg = 0;
                while hg < cap_g {
                    let mut moved = false;
                    for (q, d) in qs.iter_mut().zip(done.iter_mut()) {
                        if *d {
                            continue;
                        }
                        let r = slide(grid, *q, v);
                        if (0..D).any(|k| (r[k] - q[k]).abs() > 1e-6) {
                            moved = true;
                        }
                        *q = r;
                        *d = field.has_arrived(r);
                    }
                    hg += 1;
                    if !moved {
                        break;
                    }
                }
                let (home, t) = seq(&mut qs, &mut done);
                (home as f64 - t as f64 / (hg + t + 1) as f64 * 0.0 - (hg + t) as f64 * 1e-6, hg)
            };
            let g: Vec<(f64, usize)> = gdirs.par_iter().map(gather).collect();
            let (gi, gs) = g.iter().enumerate().fold(
                (0, f64::NEG_INFINITY),
                |(bi, bs), (i, s)| if s.0 > bs { (i, s.0) } else { (bi, bs) },
            );
            let stay = {
                let mut qs = sample.clone();
                let mut done: Vec<bool> = qs.iter().map(|&q| field.has_arrived(q)).collect();
                let (home, t) = seq(&mut qs, &mut done);
                home as f64 - t as f64 * 1e-6
            };
            let bs = stay;
            if std::env::var("CR_DEBUG").is_ok() {
                eprintln!("  stay {bs:.4} gather {gs:.4} ({:?} for {})", gdirs[gi], g[gi].1);
            }
            if gs > bs + env("CR_GMARGIN", 0.0) * 1e-6 && env("CR_GATHER", 1.0) > 0.0 {
                cands.push(Cand::Fixed(unit(gdirs[gi])));
                best = cands.len() - 1;
                hold = g[gi].1.max(1);
                self.escort_next = !first || env("CR_AFTER0", 0.0) > 0.0;
            }
        }
        if std::env::var("CR_DEBUG").is_ok() {
            eprintln!("step {} n {} cands {} best {:?} rate {:.3} hold {hold}", ctx.step, agents.len(), cands.len(), cands[best], scores.get(best).copied().unwrap_or(f64::NAN));
        }
        let (held, u) = match cands[best] {
            Cand::Fixed(u) => (Cand::Fixed(u), u),
            Cand::Follow(j) => (Cand::Follow(agents[j].index), agents[j].desired),
        };
        self.held = Some((held, (ctx.step + hold).saturating_sub(replan)));
        u
    }
}
