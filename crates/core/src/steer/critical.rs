//! Critical-path steering: plan by simulating, value progress per step, never stall.
//!
//! The time until the *last* robot is home is at least the largest remaining
//! intrinsic distance, so the farthest robots are the critical path. The policy
//! scores a state of the swarm by `S = mean δ + max_weight · max δ` over a sample of
//! the robots (δ: remaining intrinsic distance, 0 once arrived) and, at every re-plan,
//! chooses among candidate plans the one with the best **progress rate**
//! `(S_now − S_after) / steps` at the best of its horizons, simulating the sample with
//! the simulation's own wall sliding. A plan is either a fixed direction (which can
//! push robots into walls, where they wait and gather) or *following one robot*: the
//! common direction is that robot's desired direction at its (simulated) position,
//! step after step, so the plan stays meaningful round bends over long horizons. The
//! leaders tried are the farthest robot of each sector of desired directions. The
//! chosen plan is held for the horizon it was scored at, so that what was promised is
//! delivered.
//!
//! Two rules keep it from stalling, the weak point of greedy look-ahead:
//! * the sample changes only when a robot arrives, so between arrivals `S` is one
//!   function of the swarm's state and must fall at every re-plan (no cycles without
//!   noise);
//! * when no plan makes real progress (best rate at most `stall_rate`), it switches to
//!   macro moves, scored by robots brought home per step: *escort* a leader until it
//!   has arrived (robots in the same pocket travel with it), or *gather*: hold one
//!   direction until the sample stops moving (robots pile up in the corners that
//!   direction leads to), then escort the farthest robot home. A gather is taken
//!   when, estimated by sequential escorts of the farthest robot, it brings more of
//!   the sample home, or as many sooner, than not gathering. The same comparison is
//!   made once at the start (there the look-ahead takes over after the gather), which
//!   is how an open swarm is first driven into a corner.
//!
//! Measured on the example scenarios (see the README): every robot home on the
//! channel, branch and obstacle maps, with and without noise σ = 0.3 (1427, 611 and
//! 979 steps without noise, where mean-shift needs 2771, 526 and strands 3 % on the
//! obstacle map). It costs about 1–4 ms per step
//! for hundreds to a thousand robots (the sample does not grow with the swarm), with
//! single re-plans of 0.1–0.3 s when gathering is weighed.
//!
//! A swarm spread over many branches is another problem: its robots' desired
//! directions point every way, so no plan of one direction or one leader serves many
//! of them, and gathering it first takes thousands of steps. When the swarm first
//! seen is dispersed — the mean of its robots' desired directions shorter than
//! [`CriticalParams::relay_below`] (0.8; at least 0.95 on the three example maps,
//! at most 0.37 with robots at the tips of a tree or spread over a maze) — under
//! slide motion with `absorb` arrival, the whole run is handed to [`Relay`]:
//! escorts of one robot at a time, each leader chosen by simulating its whole
//! escort. On a lattice maze (see [`crate::lattice`]) whose cells are an exact model
//! of the motion, it is handed to [`Gather`] instead, which plans over the maze's
//! cells the way it plans in the grid world; when those plans keep failing to come
//! true (noise: [`Gather::derailed`]) the swarm goes on to [`Relay`].
//!
//! With a discrete actuator the fixed directions are the allowed ones and followed
//! directions are snapped as the simulation does. The policy is deterministic: the
//! candidates are scored in parallel but chosen in a fixed order.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::gather::{Gather, GatherParams, lattice_world};
use super::relay::{Relay, RelayParams};
use super::{Agent, Held, Policy, StepContext, angle, evenly_spaced_nd, snap, unit};
use crate::error::{CoreError, non_negative, positive};
use crate::field::Field;
use crate::motion::{Arrival, Motion, Rollout};

/// Parameters of [`Critical`]; `Default` is the tuned policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CriticalParams {
    /// Evenly spaced fixed directions tried, when the actuator is unconstrained (with a
    /// discrete actuator: its directions).
    pub candidates: usize,
    /// Sectors of desired directions: the farthest robot of each is a leader to follow.
    pub leader_sectors: usize,
    /// Look-ahead durations in steps; a plan is scored at the best of them and held
    /// for that long.
    pub horizons: Vec<usize>,
    /// Robots simulated, evenly spread over the robots taking part.
    pub sample: usize,
    /// The farthest robots, simulated besides the sample (fixed until an arrival).
    pub tail: usize,
    /// Weight of the largest remaining distance against the mean in the score.
    pub max_weight: f64,
    /// Progress rate (score per step) lost per radian of turn from the previous
    /// direction: a tie-breaker for smooth plans.
    pub turn_penalty: f64,
    /// Below this progress rate (per unit of speed), the swarm counts as stalled and
    /// macro moves (escort, gather) are considered.
    pub stall_rate: f64,
    /// Evenly spaced directions tried for gathering (with a discrete actuator: its
    /// directions).
    pub gather_directions: usize,
    /// An escort lasts until its leader has arrived, or at most this many times the
    /// leader's remaining distance (plus 50 steps).
    pub escort_slack: f64,
    /// A swarm first seen dispersed — the length of the mean of its robots' desired
    /// directions (1 when all agree, near 0 when they point every way) below this —
    /// is handed to [`Relay`] for the whole run, under slide motion with `absorb`
    /// arrival. 0 never hands it over.
    pub relay_below: f64,
}

impl Default for CriticalParams {
    fn default() -> Self {
        Self {
            candidates: 24,
            leader_sectors: 8,
            horizons: vec![16, 64, 160],
            sample: 128,
            tail: 16,
            max_weight: 1.0,
            turn_penalty: 5e-4,
            stall_rate: 0.02,
            gather_directions: 8,
            escort_slack: 3.0,
            relay_below: 0.8,
        }
    }
}

/// A plan: a fixed direction, or following one robot's desired direction.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Plan<const D: usize> {
    Fixed([f64; D]),
    /// Position in the agent list while planning; robot index once held.
    Follow(usize),
}

/// Critical-path steering; see the module documentation.
#[derive(Debug)]
pub struct Critical<const D: usize> {
    params: CriticalParams,
    /// The plan being held (robot index for a follower) and the step it ends at.
    held: Option<(Plan<D>, usize)>,
    /// The tail of the sample: agent count when chosen and robot indices.
    tail: Option<(usize, Vec<usize>)>,
    /// A gathering move is under way: escort the farthest robot when it ends.
    escort_next: bool,
    /// Decided at the first step: `Some(Some(_))` when the swarm was dispersed and is
    /// steered by relay escorts or by cell plans of a lattice maze, `Some(None)` when
    /// it is steered here.
    relay: Option<Option<Handed<D>>>,
}

/// The policy a dispersed swarm is handed to.
enum Handed<const D: usize> {
    Relay(Relay<D>),
    Cells(Box<Gather<D>>),
}

impl<const D: usize> std::fmt::Debug for Handed<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Handed::Relay(r) => f.debug_tuple("Relay").field(r).finish(),
            Handed::Cells(_) => f.write_str("Cells(Gather)"),
        }
    }
}

impl<const D: usize> Handed<D> {
    fn policy(&mut self) -> &mut dyn Policy<D> {
        match self {
            Handed::Relay(r) => r,
            Handed::Cells(g) => g.as_mut(),
        }
    }
}

impl<const D: usize> Critical<D> {
    /// A critical-path policy.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] for zero candidates, sectors, sample, gather
    /// directions or horizons, a negative weight, penalty or stall rate, or a
    /// non-positive escort slack.
    pub fn new(params: CriticalParams) -> Result<Self, CoreError> {
        for (name, v) in [
            ("candidates", params.candidates),
            ("leader_sectors", params.leader_sectors),
            ("sample", params.sample),
            ("gather_directions", params.gather_directions),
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
        non_negative("stall_rate", params.stall_rate)?;
        positive("escort_slack", params.escort_slack)?;
        if !(0.0..=1.0).contains(&params.relay_below) {
            return Err(CoreError::InvalidParameter {
                name: "relay_below",
                value: params.relay_below,
                reason: "must be a number from 0 to 1",
            });
        }
        let mut params = params;
        params.horizons.sort_unstable();
        params.horizons.dedup();
        Ok(Self {
            params,
            held: None,
            tail: None,
            escort_next: false,
            relay: None,
        })
    }
}

fn moving<const D: usize>(u: &[f64; D]) -> bool {
    u.iter().any(|&x| x != 0.0)
}

/// How far the robots' desired directions agree: the length of their mean (moving
/// robots only; 1 when there are none).
fn coherence<const D: usize>(agents: &[Agent<D>]) -> f64 {
    let mut sum = [0.0; D];
    let mut n = 0usize;
    for a in agents.iter().filter(|a| moving(&a.desired)) {
        for (s, x) in sum.iter_mut().zip(a.desired) {
            *s += x;
        }
        n += 1;
    }
    if n == 0 {
        return 1.0;
    }
    sum.iter().map(|x| x * x).sum::<f64>().sqrt() / n as f64
}

/// What the plans are simulated with.
pub(super) struct World<'a, const D: usize> {
    pub(super) field: &'a Field<D>,
    pub(super) roll: Rollout<'a, D>,
    pub(super) speed: f64,
    pub(super) allowed: &'a [[f64; D]],
}

impl<const D: usize> World<'_, D> {
    pub(super) fn remaining(&self, q: [f64; D]) -> f64 {
        self.field.distance_at_point(q).unwrap_or(0.0)
    }

    /// The commands of following the desired direction from `q` (starting with `u`)
    /// for at most `len` steps, until arrival, for a robot with speed factor `f`.
    pub(super) fn follow(
        &self,
        mut q: [f64; D],
        mut u: [f64; D],
        f: f64,
        len: usize,
    ) -> Vec<[f64; D]> {
        let mut moves = Vec::with_capacity(len.min(4096));
        for _ in 0..len {
            if self.field.has_arrived(q) {
                break;
            }
            let v = snap(self.roll.robots.command_for(u), self.allowed);
            moves.push(v);
            q = self.roll.step(q, v, f);
            if let Some((d, _)) = self.field.sample_with_distance(q) {
                if moving(&d) {
                    u = d;
                }
            }
        }
        moves
    }

    /// Apply the commands `moves` to the robots not yet arrived (speed factors `fs`).
    pub(super) fn apply(
        &self,
        qs: &mut [[f64; D]],
        fs: &[f64],
        done: &mut [bool],
        moves: &[[f64; D]],
    ) {
        for ((q, d), &f) in qs.iter_mut().zip(done.iter_mut()).zip(fs) {
            for v in moves {
                if *d {
                    break;
                }
                *q = self.roll.step(*q, *v, f);
                *d = self.field.has_arrived(*q);
            }
        }
    }

    /// Sequential escorts of the farthest robot, each until it has arrived (a leader
    /// that does not make it is given up), for at most `cap` steps: robots home and
    /// steps taken.
    fn escorts(
        &self,
        qs: &mut [[f64; D]],
        fs: &[f64],
        done: &mut [bool],
        slack: f64,
        cap: usize,
    ) -> (usize, usize) {
        let mut t = 0;
        while t < cap {
            let lead = (0..qs.len())
                .filter(|&i| !done[i])
                .map(|i| (i, self.remaining(qs[i])))
                .fold(None::<(usize, f64)>, |b, x| match b {
                    Some(b) if b.1 >= x.1 => Some(b),
                    _ => Some(x),
                });
            let Some((l, r)) = lead else { break };
            let Some((u, _)) = self.field.sample_with_distance(qs[l]) else {
                done[l] = true;
                continue;
            };
            let len = (escort_steps(slack, r, self.speed)).min(cap - t);
            let moves = self.follow(qs[l], u, fs[l], len);
            self.apply(qs, fs, done, &moves);
            t += moves.len();
            done[l] = true;
        }
        (done.iter().filter(|&&d| d).count(), t)
    }
}

/// Steps allowed for escorting a robot at remaining distance `r`.
pub(super) fn escort_steps(slack: f64, r: f64, speed: f64) -> usize {
    (slack * r / speed) as usize + 50
}

/// The index and value of the largest value (the first on ties); `(0, −∞)` when none
/// is larger than −∞.
fn argmax(values: impl IntoIterator<Item = f64>) -> (usize, f64) {
    values
        .into_iter()
        .enumerate()
        .fold((0, f64::NEG_INFINITY), |(bi, bv), (i, v)| {
            if v > bv { (i, v) } else { (bi, bv) }
        })
}

impl<const D: usize> Policy<D> for Critical<D> {
    fn name(&self) -> &'static str {
        "critical"
    }

    fn replan(&mut self) {
        self.held = None;
        self.escort_next = false;
        if let Some(Some(r)) = &mut self.relay {
            r.policy().replan();
        }
    }

    /// The held plan, as [`Policy::direction`] holds it, without sampling every robot.
    fn held(&mut self, held: &Held<'_, D>) -> Option<[f64; D]> {
        if let Some(Some(r)) = &mut self.relay {
            return r.policy().held(held);
        }
        let (plan, until) = self.held?;
        if !held.any_agent || held.step >= until {
            return None;
        }
        match plan {
            Plan::Fixed(u) => Some(u),
            Plan::Follow(i) => {
                let a = (held.agent)(i)?;
                moving(&a.desired).then(|| snap(held.robots.command_for(a.desired), held.allowed))
            }
        }
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        let agents = ctx.agents;
        if agents.is_empty() {
            return ctx.previous.unwrap_or([0.0; D]);
        }
        if self.relay.is_none() {
            let hand_over = ctx.motion == Motion::Slide
                && ctx.arrival == Arrival::Absorb
                && coherence(agents) < self.params.relay_below;
            self.relay = Some(hand_over.then(|| {
                if lattice_world(ctx).is_some() {
                    let g = Gather::new(GatherParams::default());
                    Handed::Cells(Box::new(g.expect("the default parameters are valid")))
                } else {
                    let r = Relay::new(RelayParams::default());
                    Handed::Relay(r.expect("the default parameters are valid"))
                }
            }));
        }
        if let Some(Some(Handed::Cells(g))) = &self.relay {
            if g.derailed() {
                // The cell plans do not come true (noise): relay escorts from here.
                let r = Relay::new(RelayParams::default());
                self.relay = Some(Some(Handed::Relay(
                    r.expect("the default parameters are valid"),
                )));
            }
        }
        if let Some(Some(r)) = &mut self.relay {
            return r.policy().direction(ctx);
        }
        // Hold the current plan.
        if let Some((plan, until)) = self.held {
            if ctx.step < until {
                match plan {
                    Plan::Fixed(u) => return u,
                    Plan::Follow(i) => {
                        if let Some(a) = agents.iter().find(|a| a.index == i) {
                            if moving(&a.desired) {
                                return snap(ctx.robots.command_for(a.desired), ctx.allowed);
                            }
                        }
                    }
                }
            }
        }
        let p = &self.params;
        let farthest =
            agents
                .iter()
                .filter(|a| moving(&a.desired))
                .fold(None::<&Agent<D>>, |b, a| match b {
                    Some(b) if b.remaining >= a.remaining => Some(b),
                    _ => Some(a),
                });
        if std::mem::take(&mut self.escort_next) {
            // A gathering move has ended: escort the farthest robot home, as its
            // evaluation assumed.
            if let Some(a) = farthest {
                let until = ctx.step + escort_steps(p.escort_slack, a.remaining, ctx.speed);
                self.held = Some((Plan::Follow(a.index), until));
                return snap(ctx.robots.command_for(a.desired), ctx.allowed);
            }
        }
        let world = World {
            field: ctx.field,
            roll: ctx.rollout(),
            speed: ctx.speed,
            allowed: ctx.allowed,
        };
        // Farthest first (ties: lowest index), a total order of the robots.
        let farther = |&a: &usize, &b: &usize| {
            agents[b]
                .remaining
                .total_cmp(&agents[a].remaining)
                .then(agents[a].index.cmp(&agents[b].index))
        };
        // Candidates: fixed directions, then leaders.
        let fixed: Vec<[f64; D]> = if ctx.allowed.is_empty() {
            evenly_spaced_nd::<D>(p.candidates)
        } else {
            ctx.allowed.to_vec()
        };
        let mut plans: Vec<Plan<D>> = fixed.into_iter().map(|u| Plan::Fixed(unit(u))).collect();
        // The farthest moving robot of each sector of desired directions, farthest
        // first (one pass, not a sort of the whole swarm).
        let sectors = p.leader_sectors;
        let mut leader: Vec<Option<usize>> = vec![None; sectors];
        for (j, a) in agents.iter().enumerate() {
            let u = a.desired;
            if !moving(&u) {
                continue;
            }
            let angle = if D >= 2 { u[1].atan2(u[0]) } else { 0.0 };
            let s = (((angle + std::f64::consts::PI) / std::f64::consts::TAU * sectors as f64)
                as usize)
                .min(sectors - 1);
            if leader[s].is_none_or(|b| farther(&j, &b).is_lt()) {
                leader[s] = Some(j);
            }
        }
        let mut leaders: Vec<usize> = leader.into_iter().flatten().collect();
        leaders.sort_by(farther);
        plans.extend(leaders.into_iter().map(Plan::Follow));
        if let Some((Plan::Follow(i), _)) = self.held {
            if let Some(j) = agents.iter().position(|a| a.index == i) {
                plans.push(Plan::Follow(j));
            }
        }
        // The sample: robots evenly spread over the swarm plus the farthest ones. Its
        // members change only when a robot arrives, so that between arrivals the
        // score is one function of the swarm's state (and plans cannot cycle).
        if self
            .tail
            .as_ref()
            .is_none_or(|(count, _)| *count != agents.len())
        {
            let mut order: Vec<usize> = (0..agents.len()).collect();
            if p.tail > 0 && p.tail < order.len() {
                order.select_nth_unstable_by(p.tail - 1, farther);
                order.truncate(p.tail);
            }
            order.sort_by(farther);
            let tail = order
                .iter()
                .take(p.tail)
                .map(|&j| agents[j].index)
                .collect();
            self.tail = Some((agents.len(), tail));
        }
        let n = agents.len().min(p.sample);
        let mut members: Vec<&Agent<D>> = (0..n).map(|j| &agents[j * agents.len() / n]).collect();
        if let Some((_, tail)) = &self.tail {
            if agents.windows(2).all(|w| w[0].index < w[1].index) {
                // Agents in index order (as a simulation lists them): look the tail up.
                let mut found: Vec<usize> = tail
                    .iter()
                    .filter_map(|i| agents.binary_search_by_key(i, |a| a.index).ok())
                    .collect();
                found.sort_unstable();
                members.extend(found.into_iter().map(|j| &agents[j]));
            } else {
                members.extend(agents.iter().filter(|a| tail.contains(&a.index)));
            }
        }
        let sample: Vec<[f64; D]> = members.iter().map(|a| a.position).collect();
        let factors: Vec<f64> = members.iter().map(|a| ctx.factor(a.index)).collect();
        let m = sample.len() as f64;
        let score = |sum: f64, max: f64| sum / m + p.max_weight * max;
        let s0 = {
            let (mut sum, mut max) = (0.0, 0.0f64);
            for &q in sample.iter().filter(|q| !world.field.has_arrived(**q)) {
                let s = world.remaining(q);
                sum += s;
                max = max.max(s);
            }
            score(sum, max)
        };
        let longest = *p.horizons.last().expect("validated non-empty");
        let moves_of = |plan: &Plan<D>, len: usize| -> Vec<[f64; D]> {
            match *plan {
                Plan::Fixed(u) => vec![u; len],
                Plan::Follow(j) => world.follow(
                    agents[j].position,
                    agents[j].desired,
                    ctx.factor(agents[j].index),
                    len,
                ),
            }
        };
        // Best progress rate of a plan over the horizons, and that horizon.
        let rate = |plan: &Plan<D>| -> (f64, usize) {
            let moves = moves_of(plan, longest);
            if moves.is_empty() {
                return (f64::NEG_INFINITY, 0);
            }
            let mut hs: Vec<usize> = p.horizons.iter().map(|&h| h.min(moves.len())).collect();
            hs.dedup();
            let mut sums = vec![0.0; hs.len()];
            let mut maxs = vec![0.0f64; hs.len()];
            for (&start, &f) in sample.iter().zip(&factors) {
                let mut q = start;
                let mut arrived = world.field.has_arrived(q);
                let mut h = 0;
                for (t, v) in moves.iter().enumerate() {
                    if !arrived {
                        q = world.roll.step(q, *v, f);
                        arrived = world.field.has_arrived(q);
                    }
                    while h < hs.len() && t + 1 == hs[h] {
                        if !arrived {
                            let s = world.remaining(q);
                            sums[h] += s;
                            maxs[h] = maxs[h].max(s);
                        }
                        h += 1;
                    }
                }
            }
            let (best, horizon) = (0..hs.len())
                .map(|h| ((s0 - score(sums[h], maxs[h])) / hs[h] as f64, hs[h]))
                .fold((f64::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a });
            let turn = ctx
                .previous
                .map_or(0.0, |prev| angle(&prev, &unit(moves[0])));
            (best - p.turn_penalty * turn, horizon)
        };
        let rates: Vec<(f64, usize)> = plans.par_iter().map(rate).collect();
        let (mut best, best_rate) = argmax(rates.iter().map(|r| r.0));
        let mut hold = rates[best].1.max(1);
        let first = self.held.is_none();
        if first || best_rate <= p.stall_rate * ctx.speed {
            if !first {
                // Stalled: escort the leader that brings the most sample robots home
                // per step.
                let home_rate = |plan: &Plan<D>| -> f64 {
                    let Plan::Follow(j) = *plan else {
                        return f64::NEG_INFINITY;
                    };
                    let len = escort_steps(p.escort_slack, agents[j].remaining, ctx.speed);
                    let moves = moves_of(plan, len);
                    if moves.is_empty() {
                        return f64::NEG_INFINITY;
                    }
                    let mut qs = sample.clone();
                    let mut done: Vec<bool> =
                        qs.iter().map(|&q| world.field.has_arrived(q)).collect();
                    world.apply(&mut qs, &factors, &mut done, &moves);
                    done.iter().filter(|&&d| d).count() as f64 / moves.len() as f64
                };
                let home: Vec<f64> = plans.par_iter().map(home_rate).collect();
                let (i, r) = argmax(home);
                if let (true, Plan::Follow(j)) = (r > f64::NEG_INFINITY, plans[i]) {
                    best = i;
                    hold = escort_steps(p.escort_slack, agents[j].remaining, ctx.speed);
                }
            }
            // Gathering, compared with not gathering, both finished by sequential
            // escorts: (robots home, steps).
            let gather_dirs: Vec<[f64; D]> = if ctx.allowed.is_empty() {
                evenly_spaced_nd::<D>(p.gather_directions)
            } else {
                ctx.allowed.to_vec()
            };
            let cap = (world.roll.grid().shape().iter().sum::<usize>() as f64 / ctx.speed) as usize;
            let fresh = || {
                let done: Vec<bool> = sample.iter().map(|&q| world.field.has_arrived(q)).collect();
                (sample.clone(), done)
            };
            let stay = || {
                let (mut qs, mut done) = fresh();
                world.escorts(&mut qs, &factors, &mut done, p.escort_slack, 4 * cap)
            };
            let gather = |u: &[f64; D]| -> (usize, usize, usize) {
                let (mut qs, mut done) = fresh();
                let mut held = 0;
                while held < cap {
                    let mut moved = false;
                    for ((q, d), &f) in qs.iter_mut().zip(done.iter_mut()).zip(&factors) {
                        if *d {
                            continue;
                        }
                        let r = world.roll.step(*q, *u, f);
                        moved |= (0..D).any(|k| (r[k] - q[k]).abs() > 1e-6);
                        *q = r;
                        *d = world.field.has_arrived(r);
                    }
                    held += 1;
                    if !moved {
                        break;
                    }
                }
                let (home, t) =
                    world.escorts(&mut qs, &factors, &mut done, p.escort_slack, 4 * cap);
                (home, held + t, held)
            };
            // Not gathering is weighed beside the gathers, in parallel with them.
            let (stay, gathers): (_, Vec<(usize, usize, usize)>) =
                rayon::join(stay, || gather_dirs.par_iter().map(gather).collect());
            // More robots home first, then fewer steps; the first on ties.
            let better =
                |a: (usize, usize), b: (usize, usize)| a.0 > b.0 || (a.0 == b.0 && a.1 < b.1);
            let mut pick: Option<usize> = None;
            for (i, g) in gathers.iter().enumerate() {
                let bar = pick.map_or(stay, |k| (gathers[k].0, gathers[k].1));
                if better((g.0, g.1), bar) {
                    pick = Some(i);
                }
            }
            if let Some(i) = pick {
                plans.push(Plan::Fixed(unit(gather_dirs[i])));
                best = plans.len() - 1;
                hold = gathers[i].2.max(1);
                // At the start the look-ahead takes over after gathering; a gather out
                // of a stall is finished by an escort, as evaluated.
                self.escort_next = !first;
            }
        }
        let (plan, u) = match plans[best] {
            Plan::Fixed(u) => (Plan::Fixed(u), u),
            Plan::Follow(j) => (
                Plan::Follow(agents[j].index),
                ctx.robots.command_for(agents[j].desired),
            ),
        };
        self.held = Some((plan, ctx.step + hold));
        snap(u, ctx.allowed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Driver, SimParams, Swarm, simulate};
    use crate::{FieldParams, FieldSolver, Grid2, Target};

    /// [`Critical`] without [`Policy::held`]: every step through
    /// [`Policy::direction`], the whole swarm sampled.
    struct Full(Critical<2>);

    impl Policy<2> for Full {
        fn name(&self) -> &'static str {
            "full"
        }
        fn direction(&mut self, ctx: &StepContext<'_, 2>) -> [f64; 2] {
            self.0.direction(ctx)
        }
        fn replan(&mut self) {
            self.0.replan();
        }
    }

    #[test]
    fn holding_a_plan_without_sampling_the_swarm_changes_nothing() {
        // A 60×40 room with a wall across most of it, the target beyond the wall.
        let (w, h) = (60usize, 40usize);
        let free: Vec<bool> = (0..w * h).map(|i| !(i % w == 30 && i / w < 30)).collect();
        let field = FieldSolver::new(Grid2::new([w, h], &free).unwrap(), FieldParams::default())
            .unwrap()
            .solve(&Target {
                position: [50.0, 5.0],
                radius: 3.0,
            })
            .unwrap();
        let start: Vec<[f64; 2]> = (0..300)
            .map(|k| [(3 + (k * 7) % 25) as f64 + 0.25, (2 + (k * 13) % 36) as f64])
            .filter(|p| field.grid().point_is_free(*p))
            .collect();
        let params = SimParams {
            noise: 0.2,
            seed: 5,
            max_steps: 600,
            ..SimParams::default()
        };
        let run = |policy: &mut dyn Policy<2>| {
            let mut swarm = Swarm::new(&field, start.clone()).unwrap();
            let out = simulate(
                &field,
                &mut swarm,
                Driver::Policy(policy),
                &params,
                |_, _, _| {},
            )
            .unwrap();
            (out.steps, swarm.positions)
        };
        let mut held = Critical::new(CriticalParams::default()).unwrap();
        let mut full = Full(Critical::new(CriticalParams::default()).unwrap());
        let (a, pa) = run(&mut held);
        let (b, pb) = run(&mut full);
        assert!(a.len() > 50, "{}", a.len());
        assert_eq!(a, b);
        assert_eq!(pa, pb);
    }

    #[test]
    fn a_swarm_that_starts_dispersed_is_handed_to_relay_escorts() {
        // A plus: four arms round the target at the centre, robots at every arm's end,
        // whose desired directions point four ways.
        let n = 61usize;
        let free: Vec<bool> = (0..n * n)
            .map(|i| {
                let (x, y) = (i % n, i / n);
                (1..n - 1).contains(&x) && (27..34).contains(&y)
                    || (1..n - 1).contains(&y) && (27..34).contains(&x)
            })
            .collect();
        let field = FieldSolver::new(Grid2::new([n, n], &free).unwrap(), FieldParams::default())
            .unwrap()
            .solve(&Target {
                position: [30.0, 30.0],
                radius: 2.5,
            })
            .unwrap();
        let start: Vec<[f64; 2]> = (0..40)
            .map(|k| {
                let o = 28.0 + (k / 4) as f64 * 0.5;
                match k % 4 {
                    0 => [3.0, o],
                    1 => [57.0, o],
                    2 => [o, 3.0],
                    _ => [o, 57.0],
                }
            })
            .collect();
        let agents: Vec<Agent<2>> = (0..start.len())
            .map(|i| {
                let (d, r) = field.sample_with_distance(start[i]).unwrap();
                Agent {
                    index: i,
                    position: start[i],
                    desired: d,
                    remaining: r,
                    initial: r,
                    on_boundary: false,
                }
            })
            .collect();
        assert!(coherence(&agents) < 0.1, "{}", coherence(&agents));
        let params = SimParams {
            max_steps: 2000,
            ..SimParams::default()
        };
        let run = |policy: &mut dyn Policy<2>| {
            let mut swarm = Swarm::new(&field, start.clone()).unwrap();
            let out = simulate(
                &field,
                &mut swarm,
                Driver::Policy(policy),
                &params,
                |_, _, _| {},
            )
            .unwrap();
            (out.reached, out.steps.len(), swarm.positions)
        };
        let mut critical = Critical::new(CriticalParams::default()).unwrap();
        let mut relay = Relay::new(RelayParams::default()).unwrap();
        let (reached, steps, positions) = run(&mut critical);
        assert_eq!(reached, start.len());
        assert_eq!((reached, steps, positions), run(&mut relay));
        // Its own plans, asked for, differ.
        let mut own = Critical::new(CriticalParams {
            relay_below: 0.0,
            ..CriticalParams::default()
        })
        .unwrap();
        assert_ne!(run(&mut own).1, steps);
    }

    #[test]
    fn the_hand_over_threshold_must_be_a_fraction() {
        for v in [f64::NAN, -0.1, 1.5] {
            let e = Critical::<2>::new(CriticalParams {
                relay_below: v,
                ..CriticalParams::default()
            });
            assert!(
                matches!(
                    e,
                    Err(CoreError::InvalidParameter {
                        name: "relay_below",
                        ..
                    })
                ),
                "{v}"
            );
        }
    }
}
