//! From a checked scenario to a run: the memory it needs, the map, the field and the
//! robots.

use std::path::Path;

use swarmsteer_core::actuation::{Actuator, ActuatorParams, TimeContext};
use swarmsteer_core::error::check_memory;
use swarmsteer_core::maps::BuiltinMap;
use swarmsteer_core::sim::{BYTES_PER_ROBOT, SimParams, StepRecord, Swarm, spawn_in_regions};
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_core::{CoreError, Field, FieldParams, FieldSolver, Grid2, Target};

use super::values::Cx;
use super::{OutputOptions, Scenario, Spawn, core_key};
use crate::{IoError, load_map, map_size};

/// A scenario ready to run: the field solved, the robots placed, every setting
/// checked.
pub struct Prepared {
    /// Scenario name.
    pub name: String,
    /// The governing field.
    pub field: Field<2>,
    /// The field's solver (kept for re-targeting).
    pub solver: FieldSolver<2>,
    /// Start positions (every one in free space; at least one connected to the
    /// target).
    pub start: Vec<[f64; 2]>,
    /// Simulation settings.
    pub sim: SimParams,
    /// The policy: the scenario's `[policy]`, else the motion model's default.
    pub policy: PolicySpec,
    /// Output options.
    pub output: OutputOptions,
    /// Pixel size, µm.
    pub pixel_size_um: Option<f64>,
    /// Seconds per step.
    pub dt: f64,
    /// The `[actuator]` section.
    pub actuator: Option<ActuatorParams>,
}

impl Prepared {
    /// The actuator of [`Prepared::actuator`](field@Prepared::actuator), made for this
    /// run's `dt`, pixel size and speed.
    ///
    /// # Errors
    /// What the actuator cannot work with.
    pub fn make_actuator(&self) -> Result<Option<Actuator>, CoreError> {
        self.actuator
            .as_ref()
            .map(|a| {
                Actuator::new(
                    a,
                    TimeContext {
                        dt: self.dt,
                        pixel_size_um: self.pixel_size_um,
                        speed_px: self.sim.speed,
                    },
                )
            })
            .transpose()
    }
}

fn too_large(e: CoreError) -> IoError {
    IoError::TooLarge(e)
}

/// Refuse a map whose field with `params` would need more than `limit` bytes, from
/// the image header alone (before it is decoded; CSV maps are not judged here).
///
/// # Errors
/// [`IoError::TooLarge`] with the map's size, or an unreadable header.
pub fn check_map_memory(path: &Path, params: &FieldParams, limit: u64) -> Result<(), IoError> {
    if let Some((w, h)) = map_size(path)? {
        check_memory(
            || format!("the field of the {w}×{h} map '{}'", path.display()),
            params.estimated_bytes(w as u64 * h as u64),
            limit,
        )
        .map_err(too_large)?;
    }
    Ok(())
}

impl Scenario {
    /// Refuse runs whose robots, animation frames, coil samples or map would not fit
    /// in `limit` bytes, before anything is allocated; `parallel` runs are held at
    /// once (trials).
    ///
    /// # Errors
    /// [`IoError::TooLarge`] naming what and how much.
    pub fn check_memory(&self, parallel: usize, limit: u64) -> Result<(), IoError> {
        let robots = self.spawn.robot_count() as u64;
        // Per robot: the swarm and the policies' data, and its place in every frame of
        // the animation (position and mark).
        let per_robot = BYTES_PER_ROBOT + self.output.frames as u64 * 24;
        check_memory(
            || {
                format!(
                    "scenario '{}': {robots} robots ({parallel} run(s) at once)",
                    self.source.display()
                )
            },
            robots
                .saturating_mul(per_robot)
                .saturating_mul(parallel.max(1) as u64),
            limit,
        )
        .map_err(too_large)?;
        if let Some(a) = self.actuator()? {
            check_memory(
                || {
                    format!(
                        "scenario '{}': the coil plan of up to {} steps at {} samples per step",
                        self.source.display(),
                        self.sim.max_steps,
                        a.samples_per_step()
                    )
                },
                a.estimated_bytes(self.sim.max_steps),
                limit,
            )
            .map_err(too_large)?;
        }
        check_map_memory(&self.map, &self.field, limit)
    }

    /// Refuse `trials` runs whose step records (kept for the summary and the band
    /// plot) would not fit in `limit` bytes.
    ///
    /// # Errors
    /// [`IoError::TooLarge`].
    pub fn check_trials_memory(&self, trials: usize, limit: u64) -> Result<(), IoError> {
        let per_step = std::mem::size_of::<StepRecord<2>>() as u64;
        check_memory(
            || format!("{trials} trials of up to {} steps", self.sim.max_steps),
            (trials as u64)
                .saturating_mul(self.sim.max_steps as u64)
                .saturating_mul(per_step),
            limit,
        )
        .map_err(too_large)
    }
}

/// Prepare a checked scenario for running: check the memory it needs against `limit`
/// bytes, load the map, solve the field (whether the solver met its tolerance is in
/// `field.stats()`), and place the robots.
///
/// # Errors
/// A run too large for `limit`, a bad map, a target outside the map or in an obstacle
/// (`key 'target'`), a region without free space, a robot in an obstacle
/// (`key 'spawn.points[i]'`), or no robot connected to the target.
///
/// # Example
/// ```
/// use std::path::Path;
/// use swarmsteer_io::scenario::{Format, parse, prepare};
///
/// let dir = tempfile::tempdir()?;
/// std::fs::write(dir.path().join("room.csv"), "1,1,1,1,1\n1,1,1,1,1\n1,1,1,1,1\n")?;
/// let text = r#"{"map": "room.csv", "target": [0, 1], "max_steps": 20,
///                "spawn": {"points": [[4, 1], [3, 0]]}}"#;
/// let scenario = parse(text, Format::Json, &dir.path().join("room.json"))?;
/// let prep = prepare(scenario, 1_000_000_000)?;
/// assert_eq!(prep.start, [[4.0, 1.0], [3.0, 0.0]]);
/// assert_eq!(prep.policy.name(), "critical");
/// // The field leads from the robots towards the target (−x).
/// assert!(prep.field.direction_at([4, 1]).unwrap()[0] < -0.5);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn prepare(scenario: Scenario, limit: u64) -> Result<Prepared, IoError> {
    scenario.check_memory(1, limit)?;
    let cx = Cx {
        path: &scenario.source,
    };
    let map = load_map(&scenario.map, &scenario.load)?;
    check_memory(
        || {
            format!(
                "the field of the {}×{} map '{}'",
                map.width,
                map.height,
                scenario.map.display()
            )
        },
        scenario.field.estimated_bytes(map.free.len() as u64),
        limit,
    )
    .map_err(too_large)?;
    let map_context = || format!("map '{}'", scenario.map.display());
    let grid = Grid2::new([map.width, map.height], &map.free).map_err(|e| IoError::Core {
        context: map_context(),
        source: e,
    })?;
    scenario
        .target
        .nodes(&grid)
        .map_err(|e| core_key(&cx, "target", e))?;
    let solver = FieldSolver::new(grid, scenario.field.clone()).map_err(|e| IoError::Core {
        context: map_context(),
        source: e,
    })?;
    let field = solver.solve(&scenario.target).map_err(|e| IoError::Core {
        context: "computing the governing field".into(),
        source: e,
    })?;
    let start = scenario
        .spawn
        .place(&field)
        .map_err(|e| core_key(&cx, "spawn", e))?;
    check_start(&field, &start, &scenario.spawn, &cx)?;
    Ok(Prepared {
        policy: scenario.policy().within_memory(limit),
        name: scenario.name,
        field,
        solver,
        start,
        sim: scenario.sim,
        output: scenario.output,
        pixel_size_um: scenario.pixel_size_um,
        dt: scenario.dt,
        actuator: scenario.actuator,
    })
}

/// Robots must start in free space (say which one does not), and at least one must be
/// connected to the target.
fn check_start(
    field: &Field<2>,
    start: &[[f64; 2]],
    spawn: &Spawn,
    cx: &Cx,
) -> Result<(), IoError> {
    let swarm = Swarm::new(field, start.to_vec()).map_err(|e| match (e, spawn) {
        (e @ CoreError::RobotInObstacle { index, .. }, Spawn::Points(_)) => {
            cx.err(&format!("spawn.points[{index}]"), e.to_string())
        }
        (e, _) => cx.err("spawn", e.to_string()),
    })?;
    if swarm.agents() == 0 {
        return Err(cx.err(
            "spawn",
            format!(
                "none of the {} robots is connected to the target (walls cut every one \
                 of them off), so there is nothing to steer",
                start.len()
            ),
        ));
    }
    Ok(())
}

/// A compiled-in scenario: a built-in map, the paper's field, `count` robots drawn
/// in `regions` with `seed`, default settings with `max_steps`.
///
/// # Errors
/// A region without free space connected to the target.
pub fn builtin(
    map: BuiltinMap,
    regions: &[[f64; 4]],
    count: usize,
    seed: u64,
    max_steps: usize,
) -> Result<Prepared, IoError> {
    let core = |source| IoError::Core {
        context: format!("built-in map '{}'", map.name),
        source,
    };
    let grid = map.canvas.into_grid();
    let target = Target {
        position: map.target,
        radius: map.target_radius,
    };
    let solver = FieldSolver::new(grid, FieldParams::default()).map_err(core)?;
    let field = solver.solve(&target).map_err(core)?;
    let start = spawn_in_regions(&field, regions, count, seed).map_err(core)?;
    let sim = SimParams {
        max_steps,
        ..SimParams::default()
    };
    Ok(Prepared {
        name: map.name.to_string(),
        field,
        solver,
        start,
        policy: PolicySpec::default_for(sim.motion),
        sim,
        output: OutputOptions::default(),
        pixel_size_um: None,
        dt: 1.0,
        actuator: None,
    })
}
