//! The live simulation behind `swarmsteer serve`: a prepared scenario stepped one step
//! at a time, whose target, walls, policy and settings change while it runs.
//!
//! A [`Live`] holds the prepared map (the [`FieldSolver`] with its multigrid
//! hierarchy), the current [`Field`], the swarm and the policy. Its steps are those of
//! [`sim::simulate`] ([`Swarm::start`](sim::Swarm::start) once, then
//! [`sim::decide`] and [`sim::advance`] per step), so a stepped run with a seed is the
//! simulated run, bit for bit. What changes while it runs:
//!
//! * **the target** ([`Live::set_target`]): the field is re-solved on the prepared
//!   map, every robot not stuck takes part again (arrived ones too), and the policy
//!   starts afresh;
//! * **the walls** ([`Live::edit_walls`]): rectangles of pixels become obstacles or
//!   free space, the map is prepared again and the field solved; a robot inside a
//!   new wall moves to the nearest free pixel;
//! * the policy, the noise, the motion model, the speed, the seed, the robots
//!   ([`Live::set_policy`], [`Live::apply`], [`Live::respawn`]).
//!
//! The step limit of the scenario does not stop a live run: it runs until paused, or
//! until no robot is left to steer.

use std::collections::VecDeque;
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use serde_json::{Value, json};
use swarmsteer_core::actuation::{Actuator, ActuatorParams, TimeContext};
use swarmsteer_core::motion::{Arrival, Motion};
use swarmsteer_core::sim::{self, RobotState, SimParams, Spawn, Swarm, spawn_in_regions};
use swarmsteer_core::steer::{Policy, PolicySpec};
use swarmsteer_core::{CoreError, Field, FieldSolver, Grid2, Target};
use swarmsteer_io::scenario::{Prepared, Scenario, prepare};

use crate::ServerError;
use crate::frame::{self, FrameHeader};

/// Most robots a live run may have.
pub const MAX_ROBOTS: usize = 200_000;

/// Most rectangles in one wall edit.
pub const MAX_RECTANGLES: usize = 20_000;

/// Most steps one `step` request may take.
pub const MAX_STEPS_PER_REQUEST: usize = 10_000;

/// Fastest simulation speed, steps per second.
pub const MAX_STEPS_PER_S: f64 = 10_000.0;

/// Largest robot displacement per step, and largest Brownian σ, a live run
/// accepts, pixels.
pub const MAX_SPEED_PX: f64 = 50.0;

/// Points of the reach curve sent to the page at most.
const REACH_POINTS: usize = 4000;

/// What a re-solve for a new target cost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Retarget {
    /// Wall-clock milliseconds of the field re-solve ([`FieldSolver::retarget`],
    /// warm-started from the field it replaces).
    pub solve_ms: f64,
    /// Of which: the intrinsic distance, the linear solve, the directions.
    pub distance_ms: f64,
    /// The linear solve for φ.
    pub phi_ms: f64,
    /// The directions from φ.
    pub gradient_ms: f64,
    /// Iterations of the multigrid solver.
    pub iterations: usize,
    /// The whole request: solve, swarm and policy.
    pub total_ms: f64,
    /// The new field version.
    pub field_version: u32,
}

/// What a wall edit cost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WallEdit {
    /// Pixels that changed.
    pub changed: usize,
    /// Wall-clock milliseconds of preparing the edited map ([`FieldSolver::new`]).
    pub prepare_ms: f64,
    /// Of solving the field on it.
    pub solve_ms: f64,
    /// Robots moved out of new walls.
    pub moved: usize,
    /// The whole request.
    pub total_ms: f64,
    /// The new field version.
    pub field_version: u32,
}

/// The settings `POST /api/settings` may change (every key optional).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// Brownian σ per step, pixels.
    pub noise: Option<f64>,
    /// Motion model, `"slide"` or `"grid"`.
    pub motion: Option<Motion>,
    /// Robot displacement per step, pixels.
    pub speed: Option<f64>,
    /// Simulation steps per second while running (0 < s ≤ 10 000).
    pub steps_per_s: Option<f64>,
    /// Seed of the noise and the policies.
    pub seed: Option<u64>,
    /// `"absorb"` or `"continue"`.
    pub arrival: Option<Arrival>,
}

/// The state `GET /api/state` answers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct State {
    /// Steps since the last reset.
    pub step: usize,
    /// Whether the simulation runs.
    pub running: bool,
    /// The policy's name.
    pub policy: String,
    /// Target position `[x, y]`, pixels.
    pub target: [f64; 2],
    /// Arrival radius, pixels.
    pub target_radius: f64,
    /// Robots in the swarm.
    pub robots: usize,
    /// Robots connected to the target.
    pub agents: usize,
    /// Robots arrived.
    pub reached: usize,
    /// Robots stuck for good.
    pub stuck: usize,
    /// Positions `[x, y]` of every robot (left out with `?positions=false`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub positions: Option<Vec<[f64; 2]>>,
    /// Each robot's state: `"active"`, `"arrived"`, `"unreachable"` or `"stuck"`
    /// (left out with `?positions=false`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub states: Option<Vec<RobotState>>,
    /// The common direction of the last step `[ux, uy]` (zero: no field).
    pub direction: [f64; 2],
    /// The coil field it becomes, mT per coil axis (`null` when the actuator cannot
    /// produce it).
    pub b_mt: Option<[f64; 3]>,
    /// Brownian σ per step.
    pub noise: f64,
    /// Pixels per step.
    pub speed: f64,
    /// Steps per second while running.
    pub steps_per_s: f64,
    /// Motion model.
    pub motion: Motion,
    /// Arrival mode.
    pub arrival: Arrival,
    /// Seed.
    pub seed: u64,
    /// Scenario name.
    pub name: String,
    /// Map size `[width, height]`.
    pub map: [usize; 2],
    /// Changes whenever the field does.
    pub field_version: u32,
    /// Changes with every setting.
    pub state_version: u32,
    /// Whether this viewer only watches (no changes accepted).
    pub read_only: bool,
    /// The policies that can be chosen.
    pub policies: Vec<&'static str>,
    /// Milliseconds of the last field solve.
    pub solve_ms: f64,
    /// Milliseconds of the last map preparation.
    pub prepare_ms: f64,
}

/// A live run; see the [module docs](self).
pub struct Live {
    name: String,
    size: [usize; 2],
    free: Vec<bool>,
    solver: FieldSolver<2>,
    field: Arc<Field<2>>,
    sim: SimParams,
    spec: PolicySpec,
    policy: Box<dyn Policy<2>>,
    /// The overall memory limit (bytes) that a policy chosen later must keep to.
    memory_limit: u64,
    spawn: Spawn,
    swarm: Swarm<2>,
    step: usize,
    previous: Option<[f64; 2]>,
    direction: [f64; 2],
    plan: Vec<[f64; 2]>,
    reach: Vec<u32>,
    marks: Vec<usize>,
    running: bool,
    steps_per_s: f64,
    field_version: u32,
    state_version: u32,
    actuator: Actuator,
    actuator_params: ActuatorParams,
    dt: f64,
    pixel_size_um: Option<f64>,
    solve_ms: f64,
    prepare_ms: f64,
}

impl std::fmt::Debug for Live {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Live")
            .field("name", &self.name)
            .field("size", &self.size)
            .field("step", &self.step)
            .field("robots", &self.swarm.positions.len())
            .field("policy", &self.spec.name())
            .finish()
    }
}

fn core(context: &str) -> impl FnOnce(CoreError) -> ServerError + '_ {
    move |e| ServerError::core(context, e)
}

fn bad(msg: impl Into<String>) -> ServerError {
    ServerError::BadRequest(msg.into())
}

impl Live {
    /// A live run of a prepared scenario whose robots were placed by `spawn` (kept
    /// to place them again on a reset). The simulation starts paused at 60 steps
    /// per second.
    ///
    /// # Errors
    /// An actuator the scenario's settings do not fit.
    pub fn new(prepared: Prepared, spawn: Spawn) -> Result<Self, ServerError> {
        let actuator = prepared
            .make_actuator()
            .map_err(core("the scenario's [actuator]"))?;
        let actuator_params = prepared.actuator.unwrap_or_default();
        let actuator = match actuator {
            Some(a) => a,
            None => Actuator::new(
                &actuator_params,
                TimeContext {
                    dt: prepared.dt,
                    pixel_size_um: prepared.pixel_size_um,
                    speed_px: prepared.sim.speed,
                },
            )
            .map_err(core("the default actuator"))?,
        };
        let grid = prepared.solver.grid();
        let size = grid.shape();
        let free = grid.layout().unpad_array(grid.free_padded());
        let field = Arc::new(prepared.field);
        let spec = prepared.policy.interactive();
        let policy = spec.build::<2>().map_err(core("the scenario's policy"))?;
        let swarm = Swarm::new(&field, prepared.start).map_err(core("the robots"))?;
        let solve_ms = field.stats().timings.solve_s * 1e3;
        let prepare_ms = field.stats().timings.prepare_s * 1e3;
        let mut live = Self {
            name: prepared.name,
            size,
            free,
            solver: prepared.solver,
            field,
            sim: prepared.sim,
            spec,
            policy,
            memory_limit: u64::MAX,
            spawn,
            swarm,
            step: 0,
            previous: None,
            direction: [0.0; 2],
            plan: Vec::new(),
            reach: Vec::new(),
            marks: Vec::new(),
            running: false,
            steps_per_s: 60.0,
            field_version: 1,
            state_version: 1,
            actuator,
            actuator_params,
            dt: prepared.dt,
            pixel_size_um: prepared.pixel_size_um,
            solve_ms,
            prepare_ms,
        };
        live.swarm.start(&live.field, &live.sim);
        Ok(live)
    }

    /// Prepare `scenario` (within `memory_limit` bytes, see
    /// [`swarmsteer_io::scenario::prepare`]) and make a live run of it.
    ///
    /// # Errors
    /// What preparing the scenario reports.
    pub fn from_scenario(scenario: Scenario, memory_limit: u64) -> Result<Self, ServerError> {
        let spawn = scenario.spawn.clone();
        let prepared = prepare(scenario, memory_limit)?;
        let mut live = Self::new(prepared, spawn)?;
        live.memory_limit = memory_limit;
        Ok(live)
    }

    /// A live run of the built-in branch map (the paper's Fig. 5 channel) with
    /// `count` robots drawn in its four leaves: what `swarmsteer serve` shows
    /// without a scenario.
    ///
    /// # Errors
    /// A count of 0 or above [`MAX_ROBOTS`].
    pub fn builtin_branch(count: usize) -> Result<Self, ServerError> {
        if count == 0 || count > MAX_ROBOTS {
            return Err(bad(format!(
                "robots must be between 1 and {MAX_ROBOTS}, found {count}"
            )));
        }
        let regions = vec![
            [360.0, 30.0, 466.0, 80.0],
            [360.0, 100.0, 466.0, 150.0],
            [360.0, 170.0, 466.0, 220.0],
            [360.0, 240.0, 466.0, 290.0],
        ];
        let seed = 1;
        let prepared = swarmsteer_io::scenario::builtin(
            swarmsteer_core::maps::branch(),
            &regions,
            count,
            seed,
            100_000,
        )?;
        Self::new(
            prepared,
            Spawn::Regions {
                regions,
                count,
                seed,
            },
        )
    }

    /// The current field.
    pub fn field(&self) -> &Arc<Field<2>> {
        &self.field
    }

    /// The swarm.
    pub fn swarm(&self) -> &Swarm<2> {
        &self.swarm
    }

    /// Steps since the last reset.
    pub fn step_count(&self) -> usize {
        self.step
    }

    /// The direction applied at each step since the last reset.
    pub fn plan(&self) -> &[[f64; 2]] {
        &self.plan
    }

    /// Whether the simulation runs.
    pub fn running(&self) -> bool {
        self.running
    }

    /// Steps per second while running.
    pub fn steps_per_s(&self) -> f64 {
        self.steps_per_s
    }

    /// The simulation settings.
    pub fn sim(&self) -> &SimParams {
        &self.sim
    }

    /// Changes whenever the field changes.
    pub fn field_version(&self) -> u32 {
        self.field_version
    }

    /// Changes with every setting (and with every field).
    pub fn state_version(&self) -> u32 {
        self.state_version
    }

    /// The map's free pixels, row-major.
    pub fn free(&self) -> &[bool] {
        &self.free
    }

    /// Whether a step can be taken: some robot is still travelling (under `absorb`),
    /// or not every agent is in the target (under `continue`).
    pub fn has_work(&self) -> bool {
        match self.sim.arrival {
            Arrival::Absorb => self.swarm.states.contains(&RobotState::Active),
            Arrival::Continue => {
                let agents = self.swarm.agents();
                agents > 0 && self.reached() < agents
            }
        }
    }

    /// Robots arrived (under `continue`: inside the target now).
    pub fn reached(&self) -> usize {
        match self.sim.arrival {
            Arrival::Absorb => self
                .swarm
                .states
                .iter()
                .filter(|s| **s == RobotState::Arrived)
                .count(),
            Arrival::Continue => self
                .swarm
                .positions
                .iter()
                .zip(&self.swarm.states)
                .filter(|(p, s)| {
                    matches!(**s, RobotState::Active | RobotState::Stuck)
                        && self.field.has_arrived(**p)
                })
                .count(),
        }
    }

    /// Take one step (the policy's direction, then every robot moves). Returns
    /// `false`, taking none, when nothing is left to steer. A running simulation
    /// pauses when nothing is left to steer, also right after the step that made it
    /// so.
    pub fn step_once(&mut self) -> bool {
        if !self.has_work() {
            if self.running {
                self.running = false;
                self.state_version += 1;
            }
            return false;
        }
        let u = sim::decide(
            &self.field,
            &self.swarm,
            &mut *self.policy,
            self.step,
            self.previous,
            &self.sim,
        );
        let reached = sim::advance(&self.field, &mut self.swarm, u, self.step, &self.sim);
        self.plan.push(u);
        self.reach.push(reached as u32);
        self.direction = u;
        if u != [0.0; 2] {
            self.previous = Some(u);
        }
        self.step += 1;
        // A run pauses as soon as nothing is left to steer, so that no state shows
        // every robot home while still running.
        if self.running && !self.has_work() {
            self.running = false;
            self.state_version += 1;
        }
        true
    }

    /// Start or stop the simulation.
    pub fn set_running(&mut self, running: bool) {
        if self.running != running {
            self.running = running;
            self.state_version += 1;
        }
    }

    /// Take up to `n` steps at once (at most [`MAX_STEPS_PER_REQUEST`]); returns the
    /// steps taken.
    ///
    /// # Errors
    /// `n` = 0 or above the limit.
    pub fn step_n(&mut self, n: usize) -> Result<usize, ServerError> {
        if n == 0 || n > MAX_STEPS_PER_REQUEST {
            return Err(bad(format!(
                "steps must be between 1 and {MAX_STEPS_PER_REQUEST}, found {n}"
            )));
        }
        let mut taken = 0;
        while taken < n && self.step_once() {
            taken += 1;
        }
        self.state_version += 1;
        Ok(taken)
    }

    /// Back to the start: the robots placed again by the spawn on the current map
    /// (robots of explicit points that now lie in a wall are left out), step 0, the
    /// policy afresh, paused.
    ///
    /// # Errors
    /// A spawn that places no robot on the current map.
    pub fn reset(&mut self) -> Result<(), ServerError> {
        let positions = self.place(&self.spawn)?;
        self.restart(positions)
    }

    /// Place the robots of `spawn` on the current field, leaving out points in walls.
    fn place(&self, spawn: &Spawn) -> Result<Vec<[f64; 2]>, ServerError> {
        let grid = self.field.grid();
        let positions: Vec<[f64; 2]> = spawn
            .place(&self.field)
            .map_err(core("placing the robots"))?
            .into_iter()
            .filter(|p| grid.point_is_free(*p))
            .collect();
        if positions.is_empty() {
            return Err(bad(
                "every robot of the spawn lies in a wall of the current map",
            ));
        }
        Ok(positions)
    }

    fn restart(&mut self, positions: Vec<[f64; 2]>) -> Result<(), ServerError> {
        let mut swarm = Swarm::new(&self.field, positions).map_err(core("the robots"))?;
        swarm.start(&self.field, &self.sim);
        self.policy = self.spec.build::<2>().map_err(core("the policy"))?;
        self.swarm = swarm;
        self.step = 0;
        self.previous = None;
        self.direction = [0.0; 2];
        self.plan.clear();
        self.reach.clear();
        self.marks.clear();
        self.running = false;
        self.state_version += 1;
        Ok(())
    }

    /// Draw `count` robots (default: as many as now) uniformly in `regions`
    /// (default: the whole map) with `seed` (default: the simulation's seed), on the
    /// free pixels connected to the target, and restart from them ([`Live::reset`]
    /// later places them the same way).
    ///
    /// # Errors
    /// A count of 0 or above [`MAX_ROBOTS`], bad rectangles, rectangles without a
    /// free pixel connected to the target.
    pub fn respawn(
        &mut self,
        count: Option<usize>,
        regions: Option<Vec<[f64; 4]>>,
        seed: Option<u64>,
    ) -> Result<(), ServerError> {
        let count = count.unwrap_or(self.swarm.positions.len());
        if count == 0 || count > MAX_ROBOTS {
            return Err(bad(format!(
                "count must be between 1 and {MAX_ROBOTS}, found {count}"
            )));
        }
        let regions =
            regions.unwrap_or_else(|| vec![[0.0, 0.0, self.size[0] as f64, self.size[1] as f64]]);
        let seed = seed.unwrap_or(self.sim.seed);
        let positions =
            spawn_in_regions(&self.field, &regions, count, seed).map_err(core("spawn"))?;
        self.restart(positions)?;
        self.spawn = Spawn::Regions {
            regions,
            count,
            seed,
        };
        Ok(())
    }

    /// Choose the policy by name (its default parameters, made
    /// [interactive](PolicySpec::interactive): `gather` polishes its first plan for
    /// about half a second, not 8–40 s); it starts afresh.
    ///
    /// # Errors
    /// An unknown name.
    pub fn set_policy(&mut self, name: &str) -> Result<(), ServerError> {
        let spec = PolicySpec::from_name(name)
            .map_err(|e| {
                bad(format!(
                    "{e} (choose one of: {})",
                    PolicySpec::NAMES.join(", ")
                ))
            })?
            .within_memory(self.memory_limit)
            .interactive();
        self.policy = spec.build::<2>().map_err(core("the policy"))?;
        self.spec = spec;
        self.state_version += 1;
        Ok(())
    }

    /// Change settings (see [`Settings`]): checked together, applied only when
    /// every one is valid. A change of motion model moves every robot as the
    /// simulation's start does (to its cell's centre in the grid world) and starts
    /// the policy afresh.
    ///
    /// # Errors
    /// A value out of range, or a combination the motion model does not allow (the
    /// grid world needs speed 1 and no noise).
    pub fn apply(&mut self, s: &Settings) -> Result<(), ServerError> {
        let mut sim = self.sim.clone();
        if let Some(v) = s.noise {
            sim.noise = v;
        }
        if let Some(v) = s.motion {
            sim.motion = v;
        }
        if let Some(v) = s.speed {
            sim.speed = v;
        }
        if let Some(v) = s.seed {
            sim.seed = v;
        }
        if let Some(v) = s.arrival {
            sim.arrival = v;
        }
        sim.validate().map_err(core("settings"))?;
        for (name, v) in [("speed", sim.speed), ("noise", sim.noise)] {
            if v > MAX_SPEED_PX {
                return Err(bad(format!(
                    "{name} must be at most {MAX_SPEED_PX} px per step in a live run, found {v}"
                )));
            }
        }
        let steps_per_s = s.steps_per_s.unwrap_or(self.steps_per_s);
        if !(steps_per_s.is_finite() && steps_per_s > 0.0 && steps_per_s <= MAX_STEPS_PER_S) {
            return Err(bad(format!(
                "steps_per_s must be a number in (0, {MAX_STEPS_PER_S}], found {steps_per_s}"
            )));
        }
        let actuator = Actuator::new(
            &self.actuator_params,
            TimeContext {
                dt: self.dt,
                pixel_size_um: self.pixel_size_um,
                speed_px: sim.speed,
            },
        )
        .map_err(core("the actuator"))?;
        let motion_changed = sim.motion != self.sim.motion;
        self.sim = sim;
        self.actuator = actuator;
        self.steps_per_s = steps_per_s;
        if motion_changed {
            let roll = self.sim.rollout(&self.field);
            for p in &mut self.swarm.positions {
                *p = roll.settle(*p);
            }
            self.rebind();
            self.policy = self.spec.build::<2>().map_err(core("the policy"))?;
            self.previous = None;
        }
        self.state_version += 1;
        Ok(())
    }

    /// Move the target (and, optionally, change its radius): the field is re-solved
    /// on the prepared map, every robot that is not stuck takes part again, and the
    /// policy starts afresh.
    ///
    /// # Errors
    /// A target outside the map, in a wall, or with a bad radius (nothing changes
    /// then); a failed solve.
    pub fn set_target(
        &mut self,
        position: [f64; 2],
        radius: Option<f64>,
    ) -> Result<Retarget, ServerError> {
        let t0 = Instant::now();
        let target = Target {
            position,
            radius: radius.unwrap_or(self.field.target().radius),
        };
        target.validate().map_err(core("target"))?;
        target.nodes(self.solver.grid()).map_err(core("target"))?;
        let field = self
            .solver
            .retarget(&self.field, &target)
            .map_err(core("solving the field"))?;
        let stats = field.stats().clone();
        self.install(field)?;
        Ok(Retarget {
            solve_ms: (stats.timings.distance_s + stats.timings.solve_s + stats.timings.gradient_s)
                * 1e3,
            distance_ms: stats.timings.distance_s * 1e3,
            phi_ms: stats.timings.solve_s * 1e3,
            gradient_ms: stats.timings.gradient_s * 1e3,
            iterations: stats.iterations,
            total_ms: t0.elapsed().as_secs_f64() * 1e3,
            field_version: self.field_version,
        })
    }

    /// Take a new field: the swarm re-bound to it, the policy afresh.
    fn install(&mut self, field: Field<2>) -> Result<(), ServerError> {
        let t = field.stats().timings;
        self.solve_ms = (t.distance_s + t.solve_s + t.gradient_s) * 1e3;
        self.field = Arc::new(field);
        self.field_version += 1;
        self.state_version += 1;
        self.rebind();
        self.policy = self.spec.build::<2>().map_err(core("the policy"))?;
        self.previous = None;
        self.marks.push(self.step);
        Ok(())
    }

    /// The swarm on the current field: connected robots take part again (arrived
    /// ones too), stuck ones stay stuck, speed factors are kept.
    fn rebind(&mut self) {
        let old = &self.swarm;
        let Ok(mut swarm) = Swarm::new(&self.field, old.positions.clone()) else {
            // (Every position is free: a new wall moves robots out first.)
            return;
        };
        for (s, old_s) in swarm.states.iter_mut().zip(&old.states) {
            if *old_s == RobotState::Stuck && *s == RobotState::Active {
                *s = RobotState::Stuck;
            }
        }
        swarm.speed.clone_from(&old.speed);
        if self.sim.arrival == Arrival::Absorb {
            for (p, s) in swarm.positions.iter().zip(swarm.states.iter_mut()) {
                if *s == RobotState::Active && self.field.has_arrived(*p) {
                    *s = RobotState::Arrived;
                }
            }
        }
        self.swarm = swarm;
    }

    /// Edit the map: every pixel `(x, y)` with `x0 ≤ x < x1` and `y0 ≤ y < y1` of a
    /// rectangle of `add` becomes a wall, then every pixel of a rectangle of `remove`
    /// becomes free space (rectangles may reach beyond the map). The map is prepared
    /// again and the field solved for the same target; a robot inside a new wall
    /// moves to the nearest free pixel.
    ///
    /// # Errors
    /// More than [`MAX_RECTANGLES`] rectangles, a rectangle that is not finite or
    /// empty, walls over the target or over every pixel (nothing changes then).
    pub fn edit_walls(
        &mut self,
        add: &[[f64; 4]],
        remove: &[[f64; 4]],
    ) -> Result<WallEdit, ServerError> {
        let t0 = Instant::now();
        if add.len() + remove.len() > MAX_RECTANGLES {
            return Err(bad(format!(
                "at most {MAX_RECTANGLES} rectangles per edit, found {}",
                add.len() + remove.len()
            )));
        }
        for (key, list) in [("add", add), ("remove", remove)] {
            for (i, r) in list.iter().enumerate() {
                if r.iter().any(|v| !v.is_finite()) || r[2] <= r[0] || r[3] <= r[1] {
                    return Err(bad(format!(
                        "{key}[{i}] = {r:?}: a rectangle is [x0, y0, x1, y1] of finite numbers with x1 > x0 and y1 > y0"
                    )));
                }
            }
        }
        let mut free = self.free.clone();
        for (list, value) in [(add, false), (remove, true)] {
            for r in list {
                let [(x0, x1), (y0, y1)] = [0, 1].map(|k| span(r[k], r[k + 2], self.size[k]));
                for y in y0..y1 {
                    for x in x0..x1 {
                        let i = y * self.size[0] + x;
                        free[i] = value;
                    }
                }
            }
        }
        let changed = free.iter().zip(&self.free).filter(|(a, b)| a != b).count();
        let target = *self.field.target();
        let w = self.size[0];
        let centre =
            [0, 1].map(|k| (target.position[k].round().max(0.0) as usize).min(self.size[k] - 1));
        if !free[centre[1] * w + centre[0]] {
            return Err(bad(format!(
                "the edit would cover the target at ({}, {}) with a wall (move the target first)",
                target.position[0], target.position[1]
            )));
        }
        let grid = Grid2::new(self.size, &free).map_err(core("the edited map"))?;
        target.nodes(&grid).map_err(|e| {
            bad(format!(
                "the edit would leave no target: {e} (move the target first)"
            ))
        })?;
        let t1 = Instant::now();
        let solver = FieldSolver::new(grid, self.solver.params().clone())
            .map_err(core("preparing the edited map"))?;
        let prepare_ms = t1.elapsed().as_secs_f64() * 1e3;
        let field = solver.solve(&target).map_err(core("solving the field"))?;
        let t = field.stats().timings;
        let solve_ms = (t.distance_s + t.solve_s + t.gradient_s) * 1e3;
        let moved = self.move_out_of_walls(&free);
        self.free = free;
        self.solver = solver;
        self.prepare_ms = prepare_ms;
        self.install(field)?;
        Ok(WallEdit {
            changed,
            prepare_ms,
            solve_ms,
            moved,
            total_ms: t0.elapsed().as_secs_f64() * 1e3,
            field_version: self.field_version,
        })
    }

    /// Move every robot whose nearest pixel is a wall of `free` to the nearest free
    /// pixel (4-neighbour steps); returns how many moved.
    fn move_out_of_walls(&mut self, free: &[bool]) -> usize {
        let [w, h] = self.size;
        let node = |p: [f64; 2]| -> usize {
            let x = (p[0].round().max(0.0) as usize).min(w - 1);
            let y = (p[1].round().max(0.0) as usize).min(h - 1);
            y * w + x
        };
        if self.swarm.positions.iter().all(|p| free[node(*p)]) {
            return 0;
        }
        // Multi-source breadth-first search from every free pixel: the free pixel
        // nearest to each wall pixel.
        let mut nearest = vec![usize::MAX; w * h];
        let mut queue = VecDeque::new();
        for (i, &f) in free.iter().enumerate() {
            if f {
                nearest[i] = i;
                queue.push_back(i);
            }
        }
        while let Some(i) = queue.pop_front() {
            let (x, y) = (i % w, i / w);
            let mut visit = |j: usize| {
                if nearest[j] == usize::MAX {
                    nearest[j] = nearest[i];
                    queue.push_back(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < w {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - w);
            }
            if y + 1 < h {
                visit(i + w);
            }
        }
        let mut moved = 0;
        for p in &mut self.swarm.positions {
            let i = node(*p);
            if !free[i] {
                let j = nearest[i];
                *p = [(j % w) as f64, (j / w) as f64];
                moved += 1;
            }
        }
        moved
    }

    /// The coil field of `u`, mT, or `None` when the actuator cannot produce it.
    fn coil_field(&self, u: [f64; 2]) -> Option<[f64; 3]> {
        self.actuator
            .plan(&[u])
            .ok()
            .and_then(|p| p.samples.first().map(|s| s.b_mt))
    }

    /// The state (see [`State`]), with every robot's position and state when
    /// `positions`.
    pub fn state(&self, positions: bool) -> State {
        let target = self.field.target();
        State {
            step: self.step,
            running: self.running,
            policy: self.spec.name().to_string(),
            target: target.position,
            target_radius: target.radius,
            robots: self.swarm.positions.len(),
            agents: self.swarm.agents(),
            reached: self.reached(),
            stuck: self.swarm.stuck(),
            positions: positions.then(|| self.swarm.positions.clone()),
            states: positions.then(|| self.swarm.states.clone()),
            direction: self.direction,
            b_mt: self.coil_field(self.direction),
            noise: self.sim.noise,
            speed: self.sim.speed,
            steps_per_s: self.steps_per_s,
            motion: self.sim.motion,
            arrival: self.sim.arrival,
            seed: self.sim.seed,
            name: self.name.clone(),
            map: self.size,
            field_version: self.field_version,
            state_version: self.state_version,
            read_only: false,
            policies: PolicySpec::names_for(self.sim.motion).to_vec(),
            solve_ms: self.solve_ms,
            prepare_ms: self.prepare_ms,
        }
    }

    /// The binary frame of the current state (see [`crate::frame`]).
    pub fn frame(&self) -> Vec<u8> {
        let states: Vec<u8> = self
            .swarm
            .states
            .iter()
            .map(|s| frame::state_code(*s))
            .collect();
        let header = FrameHeader {
            step: self.step as u32,
            reached: self.reached() as u32,
            direction: self.direction,
            b_mt: self.coil_field(self.direction).unwrap_or([f64::NAN; 3]),
            field_version: self.field_version,
            state_version: self.state_version,
            size: self.size,
            running: self.running,
            read_only: false,
        };
        frame::encode(&header, &self.swarm.positions, &states)
    }

    /// The reach curve since the last reset: robots arrived after each step (every
    /// `every`-th step when there are many), the agents, and the steps at which the
    /// target or the map changed.
    pub fn reach(&self) -> Value {
        reach_json(&self.reach, self.swarm.agents(), &self.marks)
    }

    /// The directions applied since the last reset as a plan file
    /// ([`swarmsteer_io::plan::format_plan`]).
    pub fn plan_csv(&self) -> String {
        swarmsteer_io::plan::format_plan(&self.plan)
    }

    /// The file name the exported map gets: the scenario name (letters, digits,
    /// `-`, `_`) with `-map.csv`.
    pub fn map_file_name(&self) -> String {
        let stem: String = self
            .name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        format!("{stem}-map.csv")
    }

    /// The current map as a CSV map (`1` free, `0` wall; one row per line), as
    /// [`swarmsteer_io::parse_csv_map`] reads it.
    pub fn map_csv(&self) -> String {
        let [w, h] = self.size;
        let mut out = String::with_capacity(2 * w * h + 64);
        out.push_str(&format!("# {}: {w}×{h}, 1 = free, 0 = wall\n", self.name));
        for y in 0..h {
            for x in 0..w {
                if x > 0 {
                    out.push(',');
                }
                out.push(if self.free[y * w + x] { '1' } else { '0' });
            }
            out.push('\n');
        }
        out
    }

    /// The current scenario in the JSON interchange format (see
    /// [`swarmsteer_io::scenario`]), its `map` the file of [`Live::map_csv`]
    /// ([`Live::map_file_name`]); the step limit is the scenario's, or the steps
    /// taken when more. The robot model, the field and the policy are not keys of
    /// that format.
    pub fn scenario_json(&self) -> Value {
        let target = self.field.target();
        let spawn = match &self.spawn {
            Spawn::Points(points) => json!({ "points": points }),
            Spawn::Regions {
                regions,
                count,
                seed,
            } => json!({ "regions": regions, "count": count, "seed": seed }),
        };
        let mut doc = json!({
            "name": self.name,
            "map": self.map_file_name(),
            "target": target.position,
            "target_radius": target.radius,
            "spawn": spawn,
            "speed": self.sim.speed,
            "max_steps": self.sim.max_steps.max(self.step),
            "noise": self.sim.noise,
            "dt": self.dt,
            "seed": self.sim.seed,
            "arrival": self.sim.arrival,
            "motion": self.sim.motion,
        });
        if let (Some(n), Some(m)) = (self.sim.directions, doc.as_object_mut()) {
            m.insert("directions".into(), json!(n));
        }
        doc
    }

    /// The current scenario as a TOML scenario: the keys of
    /// [`Live::scenario_json`] and what only TOML scenarios hold — the field's
    /// parameters (`[field]`), the policy with its parameters (`[policy]`) and the
    /// robot model (`[robots]`) — so that `swarmsteer run` repeats what the page
    /// shows.
    pub fn scenario_toml(&self) -> Result<String, ServerError> {
        let mut doc = self.scenario_json();
        let extra = [
            ("field", serde_json::to_value(self.solver.params())),
            ("policy", serde_json::to_value(&self.spec)),
            ("robots", serde_json::to_value(self.sim.robots)),
        ];
        if let Some(m) = doc.as_object_mut() {
            for (key, value) in extra {
                let value =
                    value.map_err(|e| ServerError::Internal(format!("exporting {key}: {e}")))?;
                m.insert(key.into(), value);
            }
        }
        drop_nulls(&mut doc);
        let text = toml::to_string(&doc)
            .map_err(|e| ServerError::Internal(format!("exporting the scenario: {e}")))?;
        Ok(format!(
            "# A swarmsteer scenario exported from the live viewer. Save the map export\n\
             # ({}) beside it and run: swarmsteer run scenario.toml\n{text}",
            self.map_file_name()
        ))
    }
}

/// Remove the `null`s of `v` (TOML has none; a missing key means the default).
fn drop_nulls(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.retain(|_, x| !x.is_null());
            m.values_mut().for_each(drop_nulls);
        }
        Value::Array(a) => a.iter_mut().for_each(drop_nulls),
        _ => {}
    }
}

/// A scenario for a bare map (an image or a CSV grid, read with the default
/// options): the target with its radius, `count` robots drawn over the whole free
/// space connected to the target (seed 0), the default settings. It goes through
/// [`swarmsteer_io::scenario::parse`], so every value is checked there.
///
/// # Errors
/// A map that cannot be read; a bad target or count.
pub fn scenario_for_map(
    map: &Path,
    target: [f64; 2],
    target_radius: f64,
    count: usize,
) -> Result<Scenario, ServerError> {
    let image = swarmsteer_io::load_map(map, &swarmsteer_io::LoadOptions::default())?;
    let absolute = std::path::absolute(map).unwrap_or_else(|_| map.to_path_buf());
    let name = map
        .file_stem()
        .map_or_else(|| "map".to_string(), |s| s.to_string_lossy().into_owned());
    let text = json!({
        "name": name,
        "map": absolute,
        "target": target,
        "target_radius": target_radius,
        "spawn": {
            "regions": [[0, 0, image.width, image.height]],
            "count": count,
            "seed": 0,
        },
        "max_steps": 100_000,
    })
    .to_string();
    let source = absolute.with_extension("json");
    Ok(swarmsteer_io::scenario::parse(
        &text,
        swarmsteer_io::ScenarioFormat::Json,
        &source,
    )?)
}

/// The reach curve as JSON (see [`Live::reach`]).
pub(crate) fn reach_json(reach: &[u32], agents: usize, marks: &[usize]) -> Value {
    let every = reach.len().div_ceil(REACH_POINTS).max(1);
    let points: Vec<u32> = reach.iter().step_by(every).copied().collect();
    json!({
        "steps": reach.len(),
        "every": every,
        "reached": points,
        "agents": agents,
        "marks": marks,
    })
}

/// The pixels `lo ≤ v < hi` of one axis of a map `n` pixels long.
fn span(lo: f64, hi: f64, n: usize) -> (usize, usize) {
    let clamp = |v: f64| v.ceil().clamp(0.0, n as f64) as usize;
    (clamp(lo), clamp(hi))
}

#[cfg(test)]
mod tests {
    use swarmsteer_core::maps;
    use swarmsteer_io::scenario::builtin;

    use super::*;

    fn branch(count: usize) -> Live {
        let regions = vec![[360.0, 30.0, 466.0, 80.0], [360.0, 240.0, 466.0, 290.0]];
        let prepared = builtin(maps::branch(), &regions, count, 3, 4000).unwrap();
        Live::new(
            prepared,
            Spawn::Regions {
                regions,
                count,
                seed: 3,
            },
        )
        .unwrap()
    }

    #[test]
    fn a_live_run_is_the_simulated_run_bit_for_bit() {
        let mut live = branch(40);
        live.apply(&Settings {
            noise: Some(0.4),
            seed: Some(3),
            ..Settings::default()
        })
        .unwrap();
        live.reset().unwrap();
        live.step_n(120).unwrap();
        let regions = [[360.0, 30.0, 466.0, 80.0], [360.0, 240.0, 466.0, 290.0]];
        let prepared = builtin(maps::branch(), &regions, 40, 3, 4000).unwrap();
        let params = SimParams {
            noise: 0.4,
            seed: 3,
            max_steps: 120,
            ..SimParams::default()
        };
        let mut swarm = Swarm::new(&prepared.field, prepared.start).unwrap();
        let mut policy = prepared.policy.build::<2>().unwrap();
        let outcome = sim::simulate(
            &prepared.field,
            &mut swarm,
            sim::Driver::Policy(&mut *policy),
            &params,
            |_, _, _| {},
        )
        .unwrap();
        let plan: Vec<[f64; 2]> = outcome.steps.iter().map(|s| s.direction).collect();
        assert_eq!(live.plan(), plan);
        assert_eq!(live.swarm().positions, swarm.positions);
    }

    #[test]
    fn a_running_simulation_pauses_at_the_step_that_brings_the_last_robot_home() {
        let mut live = branch(10);
        live.set_running(true);
        while live.step_once() {
            let home = live.reached() == 10;
            assert_eq!(live.running(), !home, "step {}", live.step_count());
            assert!(live.step_count() < 4000);
        }
        assert_eq!(live.reached(), 10);
    }

    #[test]
    fn pixel_spans_are_half_open_and_clamped() {
        assert_eq!(span(2.0, 5.0, 10), (2, 5));
        assert_eq!(span(1.5, 4.2, 10), (2, 5));
        assert_eq!(span(-3.0, 100.0, 10), (0, 10));
        assert_eq!(span(20.0, 30.0, 10), (10, 10));
    }

    #[test]
    fn steps_arrive_and_reset_repeats_the_run() {
        let mut live = branch(30);
        assert_eq!(live.step_n(200).unwrap(), 200);
        let after = live.swarm().positions.clone();
        let plan = live.plan().to_vec();
        live.reset().unwrap();
        assert_eq!(live.step_count(), 0);
        live.step_n(200).unwrap();
        assert_eq!(live.swarm().positions, after);
        assert_eq!(live.plan(), plan);
        assert!(live.step_n(0).is_err());
    }

    #[test]
    fn a_moved_target_is_solved_and_a_wall_target_refused() {
        let mut live = branch(20);
        live.step_n(50).unwrap();
        let before = live.field_version();
        // Inside the trunk, then in the solid corner.
        let r = live.set_target([100.0, 160.0], Some(5.0)).unwrap();
        assert!(r.solve_ms > 0.0 && r.field_version == before + 1, "{r:?}");
        assert_eq!(live.state(false).target, [100.0, 160.0]);
        let e = live.set_target([2.0, 2.0], None).unwrap_err();
        assert_eq!(e.status(), 400);
        assert!(e.to_string().contains("obstacle"), "{e}");
        let e = live.set_target([-50.0, 2.0], None).unwrap_err();
        assert!(e.to_string().contains("outside"), "{e}");
        assert_eq!(live.state(false).target, [100.0, 160.0]);
        assert_eq!(live.field_version(), before + 1);
    }

    #[test]
    fn a_wall_moves_robots_out_and_refuses_to_cover_the_target() {
        let mut live = branch(40);
        // A wall across the trunk between the leaves and the target.
        let e = live
            .edit_walls(&[[100.0, 100.0, 110.0, 220.0]], &[])
            .unwrap();
        assert!(e.changed > 0 && e.prepare_ms > 0.0, "{e:?}");
        assert!(!live.free()[160 * 480 + 105]);
        // Every robot is now cut off from the target.
        assert_eq!(live.swarm().agents(), 0);
        assert!(!live.step_once());
        // Remove it again; robots take part again.
        live.edit_walls(&[], &[[100.0, 100.0, 110.0, 220.0]])
            .unwrap();
        assert_eq!(live.swarm().agents(), 40);
        // A wall on the robots moves them out.
        let p = live.swarm().positions[0];
        let r = [p[0] - 2.0, p[1] - 2.0, p[0] + 3.0, p[1] + 3.0];
        let e = live.edit_walls(&[r], &[]).unwrap();
        assert!(e.moved >= 1);
        let grid = live.field().grid().clone();
        assert!(
            live.swarm()
                .positions
                .iter()
                .all(|p| grid.point_is_free(*p))
        );
        // Over the target: refused, nothing changed.
        let version = live.field_version();
        let e = live
            .edit_walls(&[[30.0, 150.0, 40.0, 170.0]], &[])
            .unwrap_err();
        assert_eq!(e.status(), 400);
        assert!(e.to_string().contains("target"), "{e}");
        assert_eq!(live.field_version(), version);
        assert!(live.edit_walls(&[[5.0, 5.0, 5.0, 9.0]], &[]).is_err());
        assert!(live.edit_walls(&[[f64::NAN, 5.0, 6.0, 9.0]], &[]).is_err());
    }

    #[test]
    fn settings_policy_and_respawn() {
        let mut live = branch(10);
        assert!(
            live.set_policy("nope")
                .unwrap_err()
                .to_string()
                .contains("mean-shift")
        );
        live.set_policy("gather").unwrap();
        let interactive = PolicySpec::from_name("gather").unwrap().interactive();
        assert_eq!(live.spec, interactive);
        live.set_policy("mean-shift").unwrap();
        assert_eq!(live.state(false).policy, "mean-shift");
        live.apply(&Settings {
            noise: Some(0.5),
            steps_per_s: Some(240.0),
            ..Settings::default()
        })
        .unwrap();
        assert_eq!((live.sim().noise, live.steps_per_s()), (0.5, 240.0));
        // The grid world refuses noise; nothing changes.
        let e = live
            .apply(&Settings {
                motion: Some(Motion::Grid),
                ..Settings::default()
            })
            .unwrap_err();
        assert!(e.to_string().contains("noise"), "{e}");
        assert_eq!(live.sim().motion, Motion::Slide);
        live.apply(&Settings {
            motion: Some(Motion::Grid),
            noise: Some(0.0),
            ..Settings::default()
        })
        .unwrap();
        assert!(
            live.swarm()
                .positions
                .iter()
                .all(|p| p[0].fract() == 0.0 && p[1].fract() == 0.0)
        );
        assert!(
            live.apply(&Settings {
                steps_per_s: Some(0.0),
                ..Settings::default()
            })
            .is_err()
        );
        let e = live
            .apply(&Settings {
                motion: Some(Motion::Slide),
                speed: Some(1e300),
                ..Settings::default()
            })
            .unwrap_err();
        assert!(e.to_string().contains("at most 50"), "{e}");
        live.respawn(Some(500), Some(vec![[360.0, 30.0, 466.0, 80.0]]), Some(9))
            .unwrap();
        assert_eq!(live.swarm().positions.len(), 500);
        assert!(live.respawn(Some(0), None, None).is_err());
        assert!(
            live.respawn(Some(5), Some(vec![[0.0, 0.0, 3.0, 3.0]]), None)
                .is_err()
        );
    }

    #[test]
    fn exports_read_back() {
        let mut live = branch(12);
        live.step_n(30).unwrap();
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(live.map_file_name()), live.map_csv()).unwrap();
        let path = dir.path().join("exported.json");
        std::fs::write(&path, live.scenario_json().to_string()).unwrap();
        let scenario = swarmsteer_io::scenario::load(&path).unwrap();
        assert_eq!(scenario.target.position, live.field().target().position);
        let prepared = prepare(scenario, 1 << 32).unwrap();
        assert_eq!(prepared.start.len(), 12);
        let plan = swarmsteer_io::parse_plan(&live.plan_csv(), "plan.csv".as_ref()).unwrap();
        assert_eq!(plan, live.plan());
        let frame = frame::decode(&live.frame()).unwrap();
        assert_eq!(frame.0.step, 30);
        assert_eq!(frame.1.len(), 12);
    }

    #[test]
    fn the_toml_export_keeps_the_policy_the_field_and_the_robots() {
        let mut live = branch(12);
        live.set_policy("mean-shift").unwrap();
        live.apply(&Settings {
            noise: Some(0.25),
            ..Settings::default()
        })
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(live.map_file_name()), live.map_csv()).unwrap();
        let path = dir.path().join("scenario.toml");
        let text = live.scenario_toml().unwrap();
        assert!(text.starts_with("# A swarmsteer scenario"), "{text}");
        std::fs::write(&path, &text).unwrap();
        let scenario = swarmsteer_io::scenario::load(&path).unwrap();
        assert_eq!(scenario.policy.as_ref(), Some(&live.spec));
        assert_eq!(&scenario.field, live.solver.params());
        assert_eq!(scenario.sim.noise, 0.25);
        let (robots, _) = scenario.robots.resolve(None, &path).unwrap();
        assert_eq!(robots, live.sim().robots);
        assert_eq!(scenario.target.position, live.field().target().position);
        // The same scenario runs: the export is a complete scenario file.
        let prepared = prepare(scenario, 1 << 32).unwrap();
        assert_eq!(prepared.start.len(), 12);
    }
}
