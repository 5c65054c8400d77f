//! From a scenario file to a field, a swarm and the simulation settings.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use swarmsteer_core::actuation::{Actuator, ActuatorParams, TimeContext};
use swarmsteer_core::motion::Motion;
use swarmsteer_core::sim::{
    Arrival, BYTES_PER_ROBOT, Preset, RobotModel, SimParams, Swarm, spawn_in_regions,
};
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_core::{Field, FieldParams, FieldSolver, Grid2, Target};
use swarmsteer_io::{LoadOptions, Spawn, load_map, load_scenario};

use crate::output::check_memory;

/// Output options of a scenario's `[output]` section.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputOptions {
    /// Write `swarm.gif`.
    pub gif: bool,
    /// Most frames in the animation.
    pub frames: usize,
}

impl Default for OutputOptions {
    fn default() -> Self {
        Self {
            gif: true,
            frames: 200,
        }
    }
}

/// A scenario ready to run.
pub struct Prepared {
    /// Scenario name.
    pub name: String,
    /// The governing field.
    pub field: Field<2>,
    /// The field's solver (kept for re-targeting).
    pub solver: FieldSolver<2>,
    /// Start positions.
    pub start: Vec<[f64; 2]>,
    /// Simulation settings.
    pub sim: SimParams,
    /// The scenario's policy (default: critical).
    pub policy: PolicySpec,
    /// Whether the scenario names its policy (otherwise the motion model's default
    /// applies).
    pub policy_given: bool,
    /// Output options.
    pub output: OutputOptions,
    /// Pixel size, µm.
    pub pixel_size_um: Option<f64>,
    /// Seconds per step.
    pub dt: f64,
    /// The scenario's `[actuator]` section, checked.
    pub actuator: Option<ActuatorParams>,
    /// The robot model as the scenario gives it (preset name, `[robots]` keys, noise).
    pub robots: RobotSource,
}

/// Where the robot model comes from, kept so that `--preset` can re-apply it.
#[derive(Debug, Clone, Default)]
pub struct RobotSource {
    /// The scenario's `preset`.
    pub preset: Option<String>,
    /// The scenario's `[robots]` table.
    pub section: Option<serde_json::Value>,
    /// The scenario's `noise`, when given.
    pub noise: Option<f64>,
    /// The scenario file, for messages.
    pub file: std::path::PathBuf,
}

impl RobotSource {
    /// The robot model and Brownian σ: the preset (`preset` if given, else the
    /// scenario's, else ideal robots), overlaid key by key with the `[robots]`
    /// section; the noise is the scenario's if given, else the preset's.
    pub fn resolve(&self, preset: Option<&str>) -> Result<(RobotModel, f64)> {
        let name = preset.or(self.preset.as_deref());
        let base = match name {
            Some(n) => Some(Preset::named(n).map_err(|e| {
                anyhow!(
                    "{}{e}",
                    if preset.is_some() {
                        String::new()
                    } else {
                        format!("scenario '{}': key 'preset': ", self.file.display())
                    }
                )
            })?),
            None => None,
        };
        let mut model = base.map_or_else(RobotModel::default, |p| p.robots);
        if let Some(section) = &self.section {
            let mut merged = serde_json::to_value(model)?;
            if let (Some(m), Some(overlay)) = (merged.as_object_mut(), section.as_object()) {
                for (k, v) in overlay {
                    m.insert(k.clone(), v.clone());
                }
            }
            model = serde_json::from_value(merged).map_err(|e| {
                anyhow!("scenario '{}': section [robots]: {e}", self.file.display())
            })?;
            model.validate().map_err(|e| {
                anyhow!("scenario '{}': section [robots]: {e}", self.file.display())
            })?;
        }
        let noise = self.noise.or(base.map(|p| p.noise)).unwrap_or(0.0);
        Ok((model, noise))
    }
}

/// Typed contents of a passthrough section, with the section named in errors.
fn section<T: serde::de::DeserializeOwned + Default>(
    file: &Path,
    name: &str,
    v: Option<serde_json::Value>,
) -> Result<T> {
    match v {
        None => Ok(T::default()),
        Some(v) => serde_json::from_value(v)
            .map_err(|e| anyhow!("scenario '{}': section [{name}]: {e}", file.display())),
    }
}

/// A scenario read and checked, before its map is loaded: everything that does not
/// need the map, so that command-line overrides can be applied and checked before
/// the (possibly long) field solve.
pub struct Loaded {
    /// Scenario name.
    pub name: String,
    /// The scenario file.
    pub file: std::path::PathBuf,
    /// The map file.
    pub map: std::path::PathBuf,
    /// How to read the map.
    pub load: LoadOptions,
    /// The target.
    pub target: Target<2>,
    /// Where the robots start.
    pub spawn: Spawn,
    /// The field settings (the `[field]` section), checked.
    pub field_params: FieldParams,
    /// Simulation settings, checked.
    pub sim: SimParams,
    /// The scenario's policy (default: critical).
    pub policy: PolicySpec,
    /// Whether the scenario names its policy.
    pub policy_given: bool,
    /// Output options.
    pub output: OutputOptions,
    /// Pixel size, µm.
    pub pixel_size_um: Option<f64>,
    /// Seconds per step.
    pub dt: f64,
    /// The scenario's `[actuator]` section, checked.
    pub actuator: Option<ActuatorParams>,
    /// The robot model as the scenario gives it.
    pub robots: RobotSource,
}

/// A name of one of the core's enums (`arrival`, `motion`) as the core spells it.
fn named<T: serde::de::DeserializeOwned>(file: &Path, key: &str, v: &str) -> Result<T> {
    serde_json::from_value(serde_json::Value::String(v.to_string()))
        .map_err(|e| anyhow!("scenario '{}': key '{key}': {e}", file.display()))
}

/// Read and check a scenario file, without loading its map.
pub fn load(path: &Path) -> Result<Loaded> {
    let sc = load_scenario(path)?;
    let file = sc.source.clone();
    let field_params: FieldParams = section(&file, "field", sc.field)?;
    field_params
        .validate()
        .map_err(|e| anyhow!("scenario '{}': section [field]: {e}", file.display()))?;
    let policy_given = sc.policy.is_some();
    let policy: PolicySpec = match sc.policy {
        None => PolicySpec::default(),
        Some(v) => serde_json::from_value(v).map_err(|e| {
            anyhow!(
                "scenario '{}': section [policy]: {e} (name is one of {})",
                file.display(),
                PolicySpec::NAMES.join(", ")
            )
        })?,
    };
    policy
        .build::<2>()
        .map_err(|e| anyhow!("scenario '{}': section [policy]: {e}", file.display()))?;
    let output: OutputOptions = section(&file, "output", sc.output)?;
    let arrival: Arrival = match sc.arrival.as_deref() {
        None => Arrival::default(),
        Some(a) => named(&file, "arrival", a)?,
    };
    let motion: Motion = match sc.motion.as_deref() {
        None => Motion::Slide,
        Some(m) => named(&file, "motion", m)?,
    };
    let robots = RobotSource {
        preset: sc.preset.clone(),
        section: sc.robots.clone(),
        noise: sc.noise,
        file: file.clone(),
    };
    let (model, noise) = robots.resolve(None)?;
    let actuator: Option<ActuatorParams> = match sc.actuator {
        None => None,
        Some(v) => {
            let a: ActuatorParams = serde_json::from_value(v)
                .map_err(|e| anyhow!("scenario '{}': section [actuator]: {e}", file.display()))?;
            Actuator::new(
                &a,
                TimeContext {
                    dt: sc.dt,
                    pixel_size_um: sc.pixel_size_um,
                    speed_px: sc.speed,
                },
            )
            .map_err(|e| anyhow!("scenario '{}': section [actuator]: {e}", file.display()))?;
            Some(a)
        }
    };
    let sim = SimParams {
        speed: sc.speed,
        noise,
        robots: model,
        seed: sc.seed,
        max_steps: sc.max_steps,
        arrival,
        directions: sc.directions,
        motion,
        ..SimParams::default()
    };
    sim.validate()
        .map_err(|e| anyhow!("scenario '{}': {e}", file.display()))?;
    Ok(Loaded {
        name: sc.name,
        file,
        map: sc.map,
        load: LoadOptions {
            threshold: sc.threshold,
            invert: sc.invert,
        },
        target: Target {
            position: sc.target,
            radius: sc.target_radius,
        },
        spawn: sc.spawn,
        field_params,
        sim,
        policy,
        policy_given,
        output,
        pixel_size_um: sc.pixel_size_um,
        dt: sc.dt,
        actuator,
        robots,
    })
}

impl Loaded {
    /// The checked actuator, when the scenario has one.
    pub fn actuator(&self) -> Result<Option<Actuator>> {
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
                .map_err(|e| {
                    anyhow!(
                        "scenario '{}': section [actuator]: {e}",
                        self.file.display()
                    )
                })
            })
            .transpose()
    }

    /// Refuse runs whose robots, frames or coil samples would not fit the memory
    /// limit, before anything is allocated. `parallel` runs are held at once (trials).
    pub fn check_memory(&self, parallel: usize) -> Result<()> {
        let robots = self.spawn.robot_count() as u64;
        // Per robot: the swarm and the policies' data, and its place in every frame of
        // the animation (position and mark).
        let per_robot = BYTES_PER_ROBOT + self.output.frames as u64 * 24;
        check_memory(
            || {
                format!(
                    "scenario '{}': {robots} robots ({parallel} run(s) at once)",
                    self.file.display()
                )
            },
            robots
                .saturating_mul(per_robot)
                .saturating_mul(parallel.max(1) as u64),
        )?;
        if let Some(a) = self.actuator()? {
            check_memory(
                || {
                    format!(
                        "scenario '{}': the coil plan of up to {} steps at {} samples per step",
                        self.file.display(),
                        self.sim.max_steps,
                        a.samples_per_step()
                    )
                },
                a.estimated_bytes(self.sim.max_steps),
            )?;
        }
        crate::commands::field::check_map_size(&self.map, &self.field_params)
    }

    /// Refuse `trials` runs whose step records (kept for the summary and the band
    /// plot) would not fit the memory limit.
    pub fn check_trials_memory(&self, trials: usize) -> Result<()> {
        let per_step = std::mem::size_of::<swarmsteer_core::sim::StepRecord<2>>() as u64;
        check_memory(
            || format!("{trials} trials of up to {} steps", self.sim.max_steps),
            (trials as u64)
                .saturating_mul(self.sim.max_steps as u64)
                .saturating_mul(per_step),
        )
    }

    /// Load the map, solve the field and place the robots.
    ///
    /// # Errors
    /// A bad map or target, a robot in an obstacle, or no robot connected to the
    /// target.
    pub fn build(self) -> Result<Prepared> {
        let file = &self.file;
        let map = load_map(&self.map, &self.load)?;
        check_memory(
            || {
                format!(
                    "the field of the {}×{} map '{}'",
                    map.width,
                    map.height,
                    self.map.display()
                )
            },
            crate::commands::field::field_bytes(map.free.len() as u64, &self.field_params),
        )?;
        let grid = Grid2::new([map.width, map.height], &map.free)
            .map_err(|e| anyhow!("map '{}': {e}", self.map.display()))?;
        self.target
            .nodes(&grid)
            .map_err(|e| anyhow!("scenario '{}': key 'target': {e}", file.display()))?;
        let solver = FieldSolver::new(grid, self.field_params.clone())?;
        let field = solver
            .solve(&self.target)
            .context("computing the governing field")?;
        crate::commands::field::warn_unconverged(
            field.stats().converged,
            field.stats().residual,
            field.stats().tolerance,
        );
        let start = match &self.spawn {
            Spawn::Points(points) => points.clone(),
            Spawn::Regions {
                regions,
                count,
                seed,
            } => spawn_in_regions(&field, regions, *count, *seed)
                .map_err(|e| anyhow!("scenario '{}': key 'spawn': {e}", file.display()))?,
        };
        // Robots must start in free space; say which one does not.
        let swarm = Swarm::new(&field, start.clone())
            .map_err(|e| anyhow!("scenario '{}': spawn.points: {e}", file.display()))?;
        if swarm.agents() == 0 {
            bail!(
                "scenario '{}': none of the {} robots is connected to the target (walls cut \
                 every one of them off), so there is nothing to steer",
                file.display(),
                start.len()
            );
        }
        Ok(Prepared {
            name: self.name,
            field,
            solver,
            start,
            sim: self.sim,
            policy: self.policy,
            policy_given: self.policy_given,
            output: self.output,
            pixel_size_um: self.pixel_size_um,
            dt: self.dt,
            actuator: self.actuator,
            robots: self.robots,
        })
    }
}

/// Load and prepare a scenario: map, field, robots.
pub fn prepare(path: &Path) -> Result<Prepared> {
    let loaded = load(path)?;
    loaded.check_memory(1)?;
    loaded.build()
}

/// A compiled-in scenario: a built-in map with robots drawn in rectangles.
pub fn builtin(
    map: swarmsteer_core::maps::BuiltinMap,
    regions: &[[f64; 4]],
    count: usize,
    seed: u64,
    max_steps: usize,
) -> Result<Prepared> {
    let grid = map.canvas.into_grid();
    let target = Target {
        position: map.target,
        radius: map.target_radius,
    };
    let solver = FieldSolver::new(grid, FieldParams::default())?;
    let field = solver.solve(&target)?;
    let start = spawn_in_regions(&field, regions, count, seed)?;
    Ok(Prepared {
        name: map.name.to_string(),
        field,
        solver,
        start,
        sim: SimParams {
            max_steps,
            ..SimParams::default()
        },
        policy: PolicySpec::default(),
        policy_given: false,
        output: OutputOptions::default(),
        pixel_size_um: None,
        dt: 1.0,
        actuator: None,
        robots: RobotSource::default(),
    })
}
