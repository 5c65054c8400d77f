//! Simulating the swarm under a sequence of common directions.
//!
//! Every step each robot that takes part moves by `speed` (times its own speed factor,
//! see [`RobotModel`]) along the common unit direction (or at the model's offset angle
//! to it), plus optional Gaussian noise — Brownian motion, σ per axis per step, from a
//! generator seeded by the run's seed, the step and the robot, so results do not
//! depend on the thread count — sliding along walls ([`slide`]). A robot has arrived
//! when it is within the target radius of the target (or its nearest node is a target
//! node). A robot that sticks (see [`RobotModel`]) stays where it is for good and
//! leaves the steering: the tracker sees it no longer moves.
//!
//! [`run_trials`] repeats a run with many seeds in parallel (Monte Carlo).

mod episode;
mod spawn;
mod trials;

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use crate::motion::{
    Arrival, Motion, PRESETS, Preset, Response, RobotModel, slide, slide_path, slide_with_contact,
    trial_seed,
};
pub use episode::{Episode, Progress};
pub use spawn::{Spawn, spawn_in_regions};
pub use trials::{Summary, TrialDriver, reach_band, run_trials};

use crate::error::{CoreError, non_negative, positive};
use crate::field::{Field, Sampling};
use crate::grid::Grid;
use crate::motion::{Rollout, random};
use crate::steer::{Agent, Held, Policy, StepContext, evenly_spaced, snap};

/// The state of one robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum RobotState {
    /// Still travelling (or, under `continue`, anywhere).
    Active,
    /// Arrived and absorbed.
    Arrived,
    /// Not connected to the target: reported and left out.
    Unreachable,
    /// Stuck to the substrate for good (see [`RobotModel`]).
    Stuck,
}

/// The most evenly spaced actuator directions [`SimParams::directions`] may ask for
/// (0.1° apart): the policies weigh every allowed direction each step.
pub const MAX_DIRECTIONS: usize = 3600;

/// Bytes a simulation holds per robot (positions, states, speed factors, the
/// policies' per-robot data), for memory estimates before a swarm is made.
pub const BYTES_PER_ROBOT: u64 = 160;

/// Simulation settings; `Default`: speed 1 px/step, no noise, absorb, 4000 steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimParams {
    /// Distance moved per step, pixels.
    pub speed: f64,
    /// Gaussian noise σ per axis per step, pixels.
    pub noise: f64,
    /// Seed of the noise and of the policies' randomness.
    pub seed: u64,
    /// Step limit.
    pub max_steps: usize,
    /// Behaviour at the target.
    pub arrival: Arrival,
    /// The actuator can only produce this many evenly spaced directions (angles
    /// k·2π/N); `None`: any direction. Planar maps only.
    pub directions: Option<usize>,
    /// How the field is sampled at the robots.
    pub sampling: Sampling,
    /// How real robots differ from ideal ones (the `[robots]` section).
    pub robots: RobotModel,
    /// How moves meet walls: continuous sliding, or the grid world.
    pub motion: Motion,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            speed: 1.0,
            noise: 0.0,
            seed: 0,
            max_steps: 4000,
            arrival: Arrival::Absorb,
            directions: None,
            sampling: Sampling::Bilinear,
            robots: RobotModel::default(),
            motion: Motion::Slide,
        }
    }
}

impl SimParams {
    /// Check every parameter.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] naming the parameter.
    pub fn validate(&self) -> Result<(), CoreError> {
        positive("speed", self.speed)?;
        non_negative("noise", self.noise)?;
        if self.max_steps == 0 {
            return Err(CoreError::InvalidParameter {
                name: "max_steps",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        self.robots.validate()?;
        if let Some(n) = self.directions {
            if n < 2 {
                return Err(CoreError::InvalidParameter {
                    name: "directions",
                    value: n as f64,
                    reason: "the actuator needs at least 2 directions",
                });
            }
            if n > MAX_DIRECTIONS {
                return Err(CoreError::InvalidParameter {
                    name: "directions",
                    value: n as f64,
                    reason: "at most 3600 directions (0.1° apart); leave it out for any direction",
                });
            }
        }
        if self.motion == Motion::Grid {
            let bad = |name, value, reason| {
                Err(CoreError::InvalidParameter {
                    name,
                    value,
                    reason,
                })
            };
            if let Some(n) = self.directions.filter(|n| *n != 4 && *n != 8) {
                return bad(
                    "directions",
                    n as f64,
                    "grid motion has 8 directions, or 4 with --directions 4",
                );
            }
            if self.speed != 1.0 {
                return bad(
                    "speed",
                    self.speed,
                    "grid motion moves one cell per step: the speed must be 1",
                );
            }
            if self.noise != 0.0 {
                return bad(
                    "noise",
                    self.noise,
                    "grid motion has no Brownian noise: the noise must be 0",
                );
            }
            if self.robots.speed_cv != 0.0 {
                return bad(
                    "robots.speed_cv",
                    self.robots.speed_cv,
                    "grid motion moves every robot one cell per step: the speed spread must be 0",
                );
            }
        }
        Ok(())
    }

    /// The directions the actuator can produce (empty: any direction): `directions`
    /// evenly spaced angles, and under grid motion 8 unless told 4.
    pub fn allowed<const D: usize>(&self) -> Vec<[f64; D]> {
        let n = match (self.directions, self.motion) {
            (Some(n), _) => n,
            (None, Motion::Grid) => 8,
            (None, Motion::Slide) => return Vec::new(),
        };
        if D != 2 {
            return Vec::new();
        }
        evenly_spaced(n)
            .into_iter()
            .map(|[c, s]| {
                let mut v = [0.0; D];
                v[0] = c;
                v[1] = s;
                v
            })
            .collect()
    }

    /// What a policy sees at `step`: these settings with the field, the agents, the
    /// previous direction, the actuator's directions and the robots' speed factors.
    pub fn context<'a, const D: usize>(
        &self,
        field: &'a Field<D>,
        agents: &'a [Agent<D>],
        step: usize,
        previous: Option<[f64; D]>,
        allowed: &'a [[f64; D]],
        factors: &'a [f64],
    ) -> StepContext<'a, D> {
        StepContext {
            field,
            agents,
            step,
            previous,
            speed: self.speed,
            allowed,
            seed: self.seed,
            motion: self.motion,
            robots: self.robots,
            arrival: self.arrival,
            factors,
            deadline: None,
        }
    }

    /// The motion of one step, as the simulation and the planners see it.
    pub fn rollout<'a, const D: usize>(&self, field: &'a Field<D>) -> Rollout<'a, D> {
        Rollout {
            field,
            motion: self.motion,
            speed: self.speed,
            robots: self.robots,
            arrival: self.arrival,
        }
    }
}

/// A swarm on a field.
#[derive(Debug, Clone)]
pub struct Swarm<const D: usize> {
    /// Positions (pixels).
    pub positions: Vec<[f64; D]>,
    /// States.
    pub states: Vec<RobotState>,
    /// Intrinsic distance from each robot's start (s_i⁰).
    pub initial: Vec<f64>,
    /// Each robot's speed factor (1 for ideal robots; set by [`simulate`] from the
    /// robot model).
    pub speed: Vec<f64>,
    /// Robots that a wall held in place at the last step (see [`advance`]).
    rest: Rest<D>,
}

/// Robots held in place by a wall: where each one rests and the move that did not
/// move it, so that the same move from the same place is not walked again. Motion is
/// a pure function of the map, the motion model, the position and the move, so an
/// entry answers exactly what the walk would; it is keyed by all four (the field is
/// held, so its address cannot be reused while the entry lives).
#[derive(Debug, Clone)]
struct Rest<const D: usize> {
    field: Option<(Arc<Grid<D>>, Motion)>,
    /// Per robot: whether it has an entry (read at every step, so one byte).
    resting: Vec<bool>,
    /// Per robot: the position bits and the move bits of its entry.
    at: Vec<([u64; D], [u64; D])>,
}

impl<const D: usize> Rest<D> {
    fn new() -> Self {
        Self {
            field: None,
            resting: Vec::new(),
            at: Vec::new(),
        }
    }

    /// Make the entries belong to `grid` and `motion` for `robots` robots, clearing
    /// them if they did not.
    fn prepare(&mut self, grid: &Arc<Grid<D>>, motion: Motion, robots: usize) {
        let same = self
            .field
            .as_ref()
            .is_some_and(|(g, m)| Arc::ptr_eq(g, grid) && *m == motion);
        if !same || self.resting.len() != robots {
            self.field = Some((grid.clone(), motion));
            self.resting.clear();
            self.resting.resize(robots, false);
            self.at.clear();
            self.at.resize(robots, ([0; D], [0; D]));
        }
    }
}

fn bits<const D: usize>(x: [f64; D]) -> [u64; D] {
    x.map(f64::to_bits)
}

impl<const D: usize> Swarm<D> {
    /// Place robots on `field`.
    ///
    /// # Errors
    /// [`CoreError::NoRobots`], or [`CoreError::RobotInObstacle`] naming the first
    /// robot outside free space. Robots in free space not connected to the target are
    /// marked [`RobotState::Unreachable`].
    pub fn new(field: &Field<D>, positions: Vec<[f64; D]>) -> Result<Self, CoreError> {
        if positions.is_empty() {
            return Err(CoreError::NoRobots);
        }
        let grid = field.grid();
        let mut states = Vec::with_capacity(positions.len());
        let mut initial = Vec::with_capacity(positions.len());
        for (index, p) in positions.iter().enumerate() {
            if !grid.point_is_free(*p) {
                return Err(CoreError::RobotInObstacle {
                    index,
                    x: p[0],
                    y: if D > 1 { p[1] } else { 0.0 },
                });
            }
            match field.distance_at_point(*p) {
                Some(d) => {
                    states.push(RobotState::Active);
                    initial.push(d);
                }
                None => {
                    states.push(RobotState::Unreachable);
                    initial.push(f64::INFINITY);
                }
            }
        }
        let speed = vec![1.0; positions.len()];
        Ok(Self {
            positions,
            states,
            initial,
            speed,
            rest: Rest::new(),
        })
    }

    /// Draw every robot's speed factor from `model` for a run with `seed`.
    pub fn assign_speeds(&mut self, model: &RobotModel, seed: u64) {
        for (i, f) in self.speed.iter_mut().enumerate() {
            *f = model.speed_factor(seed, i);
        }
    }

    /// Make the swarm ready for a run under `params`, as every run starts: under grid
    /// motion every robot moves to the centre of its cell, under `absorb` robots
    /// already on the target have arrived, and speed factors are drawn from the robot
    /// model with the run's seed.
    pub fn start(&mut self, field: &Field<D>, params: &SimParams) {
        let roll = params.rollout(field);
        for p in &mut self.positions {
            *p = roll.settle(*p);
        }
        if params.arrival == Arrival::Absorb {
            for (p, s) in self.positions.iter().zip(self.states.iter_mut()) {
                if *s == RobotState::Active && field.has_arrived(*p) {
                    *s = RobotState::Arrived;
                }
            }
        }
        self.assign_speeds(&params.robots, params.seed);
    }

    /// Robots connected to the target.
    pub fn agents(&self) -> usize {
        self.states
            .iter()
            .filter(|s| **s != RobotState::Unreachable)
            .count()
    }

    /// Robots not connected to the target.
    pub fn unreachable(&self) -> usize {
        self.states.len() - self.agents()
    }

    /// Robots stuck for good.
    pub fn stuck(&self) -> usize {
        self.states
            .iter()
            .filter(|s| **s == RobotState::Stuck)
            .count()
    }
}

/// One step of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord<const D: usize> {
    /// The common direction applied at this step.
    pub direction: [f64; D],
    /// Robots arrived after the step.
    pub reached: usize,
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct RunOutcome<const D: usize> {
    /// Per step: direction and reached count.
    pub steps: Vec<StepRecord<D>>,
    /// Robots connected to the target.
    pub agents: usize,
    /// Robots arrived at the end.
    pub reached: usize,
    /// Robots stuck at the end.
    pub stuck: usize,
    /// Wall-clock seconds of the whole run.
    pub wall_time_s: f64,
    /// Wall-clock seconds of the slowest step (the policy's decision included).
    pub worst_step_s: f64,
    /// Steps any policy needs at least, from the start ([`lower_bound`]).
    pub lower_bound: usize,
    /// Robots inside the target at the end (arrived ones included).
    pub in_target_final: usize,
}

impl<const D: usize> RunOutcome<D> {
    /// The first step (1-based count of steps taken) after which at least
    /// `fraction` of the agents had arrived, if ever.
    pub fn steps_to(&self, fraction: f64) -> Option<usize> {
        if self.agents == 0 {
            return None;
        }
        let need = (fraction * self.agents as f64 - 1e-9).ceil() as usize;
        self.steps
            .iter()
            .position(|s| s.reached >= need)
            .map(|i| i + 1)
    }

    /// Reached fraction after each step.
    pub fn reached_fraction(&self) -> Vec<f64> {
        let n = self.agents.max(1) as f64;
        self.steps.iter().map(|s| s.reached as f64 / n).collect()
    }
}

/// Where the directions come from.
pub enum Driver<'a, const D: usize> {
    /// A policy, closed loop on the simulated positions.
    Policy(&'a mut dyn Policy<D>),
    /// A fixed plan, open loop.
    Plan(&'a [[f64; D]]),
}

/// The agents taking part at this step, with their features.
pub fn agents<const D: usize>(
    field: &Field<D>,
    swarm: &Swarm<D>,
    sampling: Sampling,
) -> Vec<Agent<D>> {
    let active = (0..swarm.positions.len()).filter(|&i| swarm.states[i] == RobotState::Active);
    let agent = |i: usize| agent(field, swarm, sampling, i);
    if nested() {
        active.map(agent).collect()
    } else {
        // Indexed, so that the agents are written in place.
        let active: Vec<usize> = active.collect();
        active
            .par_iter()
            .with_min_len(PARALLEL_ROBOTS)
            .map(|&i| agent(i))
            .collect()
    }
}

/// The features of robot `i` (taking part or not), as [`agents`] lists them.
fn agent<const D: usize>(
    field: &Field<D>,
    swarm: &Swarm<D>,
    sampling: Sampling,
    i: usize,
) -> Agent<D> {
    let p = swarm.positions[i];
    let grid = field.grid();
    let boundary = || grid.nearest_node(p).is_some_and(|c| grid.is_boundary(c));
    let (desired, remaining, on_boundary) = match sampling {
        Sampling::Bilinear => match field.sample_robot(p) {
            Some(features) => features,
            None => ([0.0; D], 0.0, boundary()),
        },
        _ => (
            field.sample(p, sampling).unwrap_or([0.0; D]),
            field.distance_at_point(p).unwrap_or(0.0),
            boundary(),
        ),
    };
    Agent {
        index: i,
        position: p,
        desired,
        remaining,
        initial: swarm.initial[i],
        on_boundary,
    }
}

/// Whether this runs inside a parallel task already (e.g. one of many trials): then
/// the robots of one swarm are handled in sequence, since splitting them again costs
/// more than it gains. Results are the same either way.
fn nested() -> bool {
    rayon::current_thread_index().is_some()
}

/// Robots per parallel task of a step.
const PARALLEL_ROBOTS: usize = 512;

/// Move every active robot one step under the field direction `u` (its response,
/// times speed and its speed factor, plus noise), then update arrivals and stiction;
/// returns the reached count.
pub fn advance<const D: usize>(
    field: &Field<D>,
    swarm: &mut Swarm<D>,
    u: [f64; D],
    step: usize,
    params: &SimParams,
) -> usize {
    let roll = params.rollout(field);
    let model = params.robots;
    let (sigma, seed, arrival) = (params.noise, params.seed, params.arrival);
    let sticks = model.sticks();
    swarm
        .rest
        .prepare(field.grid(), roll.motion, swarm.positions.len());
    type Robot<'r, const D: usize> = (
        usize,
        (
            ((&'r mut [f64; D], &'r mut RobotState), &'r f64),
            (&'r mut bool, &'r mut ([u64; D], [u64; D])),
        ),
    );
    let move_one = |(i, (((p, s), &f), (resting, at))): Robot<'_, D>| {
        if *s != RobotState::Active {
            return;
        }
        let mut d = roll.velocity(u, f);
        let mut rng = (sigma > 0.0 || sticks).then(|| random::step_rng(seed, step, i));
        if let (true, Some(rng)) = (sigma > 0.0, rng.as_mut()) {
            for k in (0..D).step_by(2) {
                let (a, b) = random::normal_pair(rng);
                d[k] += sigma * a;
                if k + 1 < D {
                    d[k + 1] += sigma * b;
                }
            }
        }
        // A robot that a wall held in place under this very move stays there.
        let (q, on_wall) = if *resting && *at == (bits(*p), bits(d)) {
            (*p, true)
        } else {
            let (q, on_wall) = roll.apply(*p, d);
            if on_wall && bits(q) == bits(*p) {
                *resting = true;
                *at = (bits(q), bits(d));
            } else if *resting {
                *resting = false;
            }
            (q, on_wall)
        };
        *p = q;
        if arrival == Arrival::Absorb && field.has_arrived(*p) {
            *s = RobotState::Arrived;
        } else if let (true, Some(rng)) = (sticks, rng.as_mut()) {
            let chance = if on_wall {
                model.stick_wall
            } else {
                model.stick_anywhere
            };
            if rand::Rng::random::<f64>(rng) < chance {
                *s = RobotState::Stuck;
            }
        }
    };
    // A small swarm, or one of many parallel tasks, is moved in sequence: handing
    // it to the thread pool costs more than it gains. Results are the same.
    if nested() || swarm.positions.len() <= PARALLEL_ROBOTS {
        swarm
            .positions
            .iter_mut()
            .zip(swarm.states.iter_mut())
            .zip(swarm.speed.iter())
            .zip(swarm.rest.resting.iter_mut().zip(swarm.rest.at.iter_mut()))
            .enumerate()
            .for_each(move_one);
    } else {
        swarm
            .positions
            .par_iter_mut()
            .zip(swarm.states.par_iter_mut())
            .zip(swarm.speed.par_iter())
            .zip(
                swarm
                    .rest
                    .resting
                    .par_iter_mut()
                    .zip(swarm.rest.at.par_iter_mut()),
            )
            .enumerate()
            .with_min_len(PARALLEL_ROBOTS)
            .for_each(move_one);
    }
    count_reached(field, swarm, arrival)
}

fn count_reached<const D: usize>(field: &Field<D>, swarm: &Swarm<D>, arrival: Arrival) -> usize {
    match arrival {
        Arrival::Absorb => swarm
            .states
            .iter()
            .filter(|s| **s == RobotState::Arrived)
            .count(),
        Arrival::Continue => swarm
            .positions
            .iter()
            .zip(&swarm.states)
            .filter(|(p, s)| {
                matches!(**s, RobotState::Active | RobotState::Stuck) && field.has_arrived(**p)
            })
            .count(),
    }
}

/// The common direction `policy` chooses at `step` for `swarm` (the robots taking
/// part, their features and speed factors, the previous non-zero direction), as the
/// actuator can produce it: one step of [`simulate`] before the robots move.
pub fn decide<const D: usize>(
    field: &Field<D>,
    swarm: &Swarm<D>,
    policy: &mut dyn Policy<D>,
    step: usize,
    previous: Option<[f64; D]>,
    params: &SimParams,
) -> [f64; D] {
    let allowed: Vec<[f64; D]> = params.allowed();
    // A policy holding a plan may answer without the whole swarm sampled.
    let one = |i: usize| {
        (swarm.states.get(i) == Some(&RobotState::Active))
            .then(|| agent(field, swarm, params.sampling, i))
    };
    let held = Held {
        step,
        any_agent: swarm.states.contains(&RobotState::Active),
        robots: params.robots,
        allowed: &allowed,
        agent: &one,
    };
    if let Some(u) = policy.held(&held) {
        return snap(u, &allowed);
    }
    let agents = agents(field, swarm, params.sampling);
    let ctx = params.context(field, &agents, step, previous, &allowed, &swarm.speed);
    snap(policy.direction(&ctx), &allowed)
}

/// Run a simulation until every agent has arrived (under `absorb`), the plan ends,
/// or `max_steps`. `observe` is called after every step with the step number, the
/// swarm and the direction applied.
///
/// # Errors
/// [`CoreError::InvalidParameter`] for bad parameters.
pub fn simulate<const D: usize>(
    field: &Field<D>,
    swarm: &mut Swarm<D>,
    mut driver: Driver<'_, D>,
    params: &SimParams,
    mut observe: impl FnMut(usize, &Swarm<D>, [f64; D]),
) -> Result<RunOutcome<D>, CoreError> {
    params.validate()?;
    let t0 = Instant::now();
    swarm.start(field, params);
    let agents_total = swarm.agents();
    let bound = lower_bound(field, swarm, params);
    let mut worst_step_s = 0.0f64;
    let mut steps = Vec::new();
    let mut previous: Option<[f64; D]> = None;
    let limit = match &driver {
        Driver::Plan(plan) => plan.len().min(params.max_steps),
        Driver::Policy(_) => params.max_steps,
    };
    for step in 0..limit {
        if params.arrival == Arrival::Absorb && !swarm.states.contains(&RobotState::Active) {
            break;
        }
        let t_step = Instant::now();
        let u = match &mut driver {
            Driver::Plan(plan) => plan[step],
            Driver::Policy(policy) => decide(field, swarm, &mut **policy, step, previous, params),
        };
        let reached = advance(field, swarm, u, step, params);
        worst_step_s = worst_step_s.max(t_step.elapsed().as_secs_f64());
        steps.push(StepRecord {
            direction: u,
            reached,
        });
        observe(step, swarm, u);
        if u.iter().any(|&x| x != 0.0) {
            previous = Some(u);
        }
        if params.arrival == Arrival::Continue && agents_total > 0 && reached == agents_total {
            // Every robot is inside the target at once: gathered.
            break;
        }
    }
    let reached = count_reached(field, swarm, params.arrival);
    Ok(RunOutcome {
        steps,
        agents: agents_total,
        reached,
        stuck: swarm.stuck(),
        wall_time_s: t0.elapsed().as_secs_f64(),
        worst_step_s,
        lower_bound: bound,
        in_target_final: swarm
            .positions
            .iter()
            .zip(&swarm.states)
            .filter(|(p, s)| **s != RobotState::Unreachable && field.has_arrived(**p))
            .count(),
    })
}

/// The steps any policy needs at least to have every robot of `swarm` inside the
/// target: a step shortens a robot's way by at most its own move. Under grid motion
/// that is the largest exact step count over the occupied cells (along the
/// actuator's moves); under slide motion the largest remaining intrinsic distance
/// divided by the fastest robot's step, rounded up.
pub fn lower_bound<const D: usize>(
    field: &Field<D>,
    swarm: &Swarm<D>,
    params: &SimParams,
) -> usize {
    let taking_part = swarm
        .positions
        .iter()
        .zip(&swarm.states)
        .filter(|(_, s)| matches!(**s, RobotState::Active | RobotState::Stuck))
        .map(|(p, _)| *p);
    match params.motion {
        Motion::Grid => {
            let world = crate::motion::cells::CellWorld::new(field, &params.allowed::<D>());
            world.lower_bound(&world.occupied(taking_part)) as usize
        }
        Motion::Slide => {
            let far = taking_part
                .filter(|p| !field.has_arrived(*p))
                .filter_map(|p| field.distance_at_point(p))
                .fold(0.0f64, f64::max);
            let fastest = swarm.speed.iter().copied().fold(0.0f64, f64::max).max(1.0);
            (far / (params.speed * fastest)).ceil() as usize
        }
    }
}
