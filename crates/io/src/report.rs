//! Runs of a prepared scenario and their reports: `report.json` of one run,
//! `trials.json` of a Monte Carlo series, and the coil summary of a plan.
//!
//! Every front end (the `swarmsteer` binary, the Python package, a server) runs a
//! scenario through [`run`] and [`trials`], so the same scenario and seed give the same
//! numbers everywhere. The reports serialise to the JSON documented in the README.

use std::path::Path;
use std::time::Instant;

use serde::Serialize;
use swarmsteer_core::CoreError;
use swarmsteer_core::actuation::{Actuator, ActuatorParams, CoilPlan};
use swarmsteer_core::motion::Motion;
use swarmsteer_core::sim::{
    Arrival, Driver, RobotModel, RunOutcome, SimParams, Summary, Swarm, TrialDriver, run_trials,
    simulate, trial_seed,
};

use crate::IoError;
use crate::scenario::Prepared;

/// The report of one run (`report.json`).
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// Scenario name.
    pub scenario: String,
    /// Policy name, or "replay".
    pub policy: String,
    /// Robots connected to the target.
    pub agents: usize,
    /// Robots not connected to the target (left out).
    pub unreachable: usize,
    /// Robots at the target at the end.
    pub reached: usize,
    /// Robots stuck for good at the end.
    pub stuck: usize,
    /// `reached / agents`.
    pub reached_fraction: f64,
    /// Steps taken.
    pub steps: usize,
    /// Steps until half of the agents had arrived (null: never).
    pub steps_to_50: Option<usize>,
    /// Steps until 90 % had arrived.
    pub steps_to_90: Option<usize>,
    /// Steps until all had arrived.
    pub steps_to_100: Option<usize>,
    /// The first step at which every robot was inside the target at once (null:
    /// never); under `absorb` the same as `steps_to_100`.
    pub steps_to_all_in_target: Option<usize>,
    /// Robots inside the target at the end.
    pub in_target_final: usize,
    /// Steps any policy needs at least (the farthest robot's way, see the README).
    pub lower_bound: usize,
    /// `steps_to_all_in_target / lower_bound` (null: never all in).
    pub ratio_to_lower_bound: Option<f64>,
    /// Simulated time, `steps · dt` seconds.
    pub duration_s: f64,
    /// Wall-clock seconds of the simulation.
    pub wall_time_s: f64,
    /// Wall-clock milliseconds per step (every re-plan included).
    pub per_step_ms: f64,
    /// Wall-clock milliseconds of the slowest step.
    pub worst_step_ms: f64,
    /// Motion model.
    pub motion: Motion,
    /// Noise σ, pixels per step.
    pub noise: f64,
    /// Seed.
    pub seed: u64,
    /// Arrival mode.
    pub arrival: Arrival,
    /// Actuator directions, if limited.
    pub directions: Option<usize>,
    /// The robot model.
    pub robots: RobotModel,
    /// The coil commands, when the scenario has an `[actuator]` section.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coils: Option<CoilsReport>,
    /// Why the plan could not be turned into coil commands, when it could not.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coils_error: Option<String>,
}

impl RunReport {
    /// The report of `outcome`, a run of `prep` under `sim` by `policy` (a policy
    /// name, or "replay"); `unreachable` robots were left out of it.
    pub fn new(
        prep: &Prepared,
        sim: &SimParams,
        policy: &str,
        outcome: &RunOutcome<2>,
        unreachable: usize,
    ) -> Self {
        let steps = outcome.steps.len();
        let all_in = outcome.steps_to(1.0);
        Self {
            scenario: prep.name.clone(),
            policy: policy.to_string(),
            agents: outcome.agents,
            unreachable,
            reached: outcome.reached,
            stuck: outcome.stuck,
            reached_fraction: fraction(outcome),
            steps,
            steps_to_50: outcome.steps_to(0.5),
            steps_to_90: outcome.steps_to(0.9),
            steps_to_100: all_in,
            steps_to_all_in_target: all_in,
            in_target_final: outcome.in_target_final,
            lower_bound: outcome.lower_bound,
            ratio_to_lower_bound: all_in.map(|s| s as f64 / outcome.lower_bound.max(1) as f64),
            duration_s: steps as f64 * prep.dt,
            wall_time_s: outcome.wall_time_s,
            per_step_ms: if steps > 0 {
                1000.0 * outcome.wall_time_s / steps as f64
            } else {
                0.0
            },
            worst_step_ms: 1000.0 * outcome.worst_step_s,
            motion: sim.motion,
            noise: sim.noise,
            seed: sim.seed,
            arrival: sim.arrival,
            directions: sim.directions,
            robots: sim.robots,
            coils: None,
            coils_error: None,
        }
    }
}

/// `reached / agents` of a run (0 without agents).
fn fraction(o: &RunOutcome<2>) -> f64 {
    if o.agents > 0 {
        o.reached as f64 / o.agents as f64
    } else {
        0.0
    }
}

/// One run of a prepared scenario.
#[derive(Debug)]
pub struct Run {
    /// Steps and counts.
    pub outcome: RunOutcome<2>,
    /// The swarm at the end.
    pub swarm: Swarm<2>,
    /// The report (without coils; see [`Run::attach_coils`]).
    pub report: RunReport,
    /// The coil commands of the plan, once attached.
    pub coils: Option<CoilPlan>,
}

/// Simulate `prep` under `sim`, driven by a policy (built afresh) or a fixed plan.
/// `observe(step, swarm, direction)` sees the swarm after every step (for frames and
/// progress).
///
/// # Errors
/// A policy or setting the core refuses, or robots it cannot place.
pub fn run(
    prep: &Prepared,
    sim: &SimParams,
    driver: TrialDriver<'_, 2>,
    observe: impl FnMut(usize, &Swarm<2>, [f64; 2]),
) -> Result<Run, CoreError> {
    let mut swarm = Swarm::new(&prep.field, prep.start.clone())?;
    let (label, outcome) = match driver {
        TrialDriver::Policy(spec) => {
            let mut p = spec.build::<2>()?;
            let o = simulate(
                &prep.field,
                &mut swarm,
                Driver::Policy(p.as_mut()),
                sim,
                observe,
            )?;
            (spec.name(), o)
        }
        TrialDriver::Plan(plan) => (
            "replay",
            simulate(&prep.field, &mut swarm, Driver::Plan(plan), sim, observe)?,
        ),
    };
    let report = RunReport::new(prep, sim, label, &outcome, swarm.unreachable());
    Ok(Run {
        outcome,
        swarm,
        report,
        coils: None,
    })
}

impl Run {
    /// The plan: the common direction of every step.
    pub fn plan(&self) -> Vec<[f64; 2]> {
        self.outcome.steps.iter().map(|s| s.direction).collect()
    }

    /// Turn the plan into coil commands (see [`attach_coils`]).
    ///
    /// # Errors
    /// As [`attach_coils`].
    pub fn attach_coils(&mut self, prep: &Prepared, memory_limit: u64) -> Result<(), IoError> {
        let plan = self.plan();
        self.coils = attach_coils(prep, &plan, &mut self.report, memory_limit)?;
        Ok(())
    }
}

/// Turn the `plan` of a run into coil commands when the scenario has an `[actuator]`
/// section, refusing more than `memory_limit` bytes of samples. On success `report`
/// gets the coil summary (and the rig's duration). A plan the rig cannot play (a
/// command beyond the limits, a field that misses the plan's direction) is the error,
/// naming the step and the axis.
///
/// # Errors
/// As above, or an actuator the core refuses.
pub fn attach_coils(
    prep: &Prepared,
    plan: &[[f64; 2]],
    report: &mut RunReport,
    memory_limit: u64,
) -> Result<Option<CoilPlan>, IoError> {
    let Some(actuator) = prep.make_actuator().map_err(|source| IoError::Core {
        context: format!("the actuator of '{}'", prep.name),
        source,
    })?
    else {
        return Ok(None);
    };
    let source = format!("{} plan of '{}'", report.policy, prep.name);
    let coils = coil_plan(&actuator, plan, &source, memory_limit)?;
    report.duration_s = coils.duration_s;
    report.coils = Some(CoilsReport::new(plan.len(), &coils));
    Ok(Some(coils))
}

/// What a plan becomes on the coils (`coils --json`, and `coils` in `report.json`).
#[derive(Debug, Clone, Serialize)]
pub struct CoilsReport {
    /// Plan steps.
    pub steps: usize,
    /// Rows written.
    pub samples: usize,
    /// Seconds per step.
    pub step_s: f64,
    /// Total duration of the plan, s.
    pub duration_s: f64,
    /// Largest angle between a quantised transport field and the exact one, degrees.
    pub angle_error_max_deg: f64,
    /// Mean of that angle, degrees.
    pub angle_error_mean_deg: f64,
    /// Largest field magnitude per coil axis, mT.
    pub peak_field_mt: [f64; 3],
    /// Largest current magnitude per coil axis, A.
    pub peak_current_a: [f64; 3],
}

impl CoilsReport {
    /// Summarise `coils` for a plan of `steps` steps.
    pub fn new(steps: usize, coils: &CoilPlan) -> Self {
        let mut peak_field_mt = [0.0f64; 3];
        let mut peak_current_a = [0.0f64; 3];
        for s in &coils.samples {
            for k in 0..3 {
                peak_field_mt[k] = peak_field_mt[k].max(s.b_mt[k].abs());
                peak_current_a[k] = peak_current_a[k].max(s.i_a[k].abs());
            }
        }
        Self {
            steps,
            samples: coils.samples.len(),
            step_s: coils.step_s,
            duration_s: coils.duration_s,
            angle_error_max_deg: coils.angle_error_max_deg,
            angle_error_mean_deg: coils.angle_error_mean_deg,
            peak_field_mt,
            peak_current_a,
        }
    }
}

/// Parse a coil configuration (TOML, the keys of [`ActuatorParams`]); `path` names
/// the file in errors. A byte-order mark is accepted.
///
/// # Errors
/// A TOML syntax error or an unknown or mistyped key, naming the file.
pub fn parse_coil_config(text: &str, path: &Path) -> Result<ActuatorParams, IoError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    toml::from_str(text).map_err(|e| IoError::CoilConfig {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// Read a coil configuration (TOML, the keys of [`ActuatorParams`]).
///
/// # Errors
/// A folder or unreadable file, or what [`parse_coil_config`] refuses.
pub fn load_coil_config(path: &Path) -> Result<ActuatorParams, IoError> {
    const WHAT: &str = "coil configuration";
    if path.is_dir() {
        return Err(IoError::IsFolder {
            what: WHAT,
            path: path.to_path_buf(),
        });
    }
    let text = std::fs::read_to_string(path).map_err(|source| IoError::Read {
        what: WHAT,
        path: path.to_path_buf(),
        source,
    })?;
    parse_coil_config(&text, path)
}

/// Turn `plan` into coil commands with `actuator`, refusing more than `memory_limit`
/// bytes of samples; `source` names the plan in errors.
///
/// # Errors
/// A plan above the memory limit, or one the rig cannot play (naming the step).
pub fn coil_plan(
    actuator: &Actuator,
    plan: &[[f64; 2]],
    source: &str,
    memory_limit: u64,
) -> Result<CoilPlan, IoError> {
    swarmsteer_core::error::check_memory(
        || {
            format!(
                "{source}: {} plan steps at {} samples per step",
                plan.len(),
                actuator.samples_per_step()
            )
        },
        actuator.estimated_bytes(plan.len()),
        memory_limit,
    )
    .map_err(IoError::TooLarge)?;
    actuator.plan(plan).map_err(|e| IoError::Core {
        context: source.to_string(),
        source: e,
    })
}

/// One trial in `trials.json`.
#[derive(Debug, Clone, Serialize)]
pub struct TrialRow {
    /// The trial's seed.
    pub seed: u64,
    /// Reached fraction at the end.
    pub reached_fraction: f64,
    /// Steps until 90 % had arrived (null: never).
    pub steps_to_90: Option<usize>,
    /// Robots stuck at the end.
    pub stuck: usize,
}

/// The summary of a series of trials (`trials.json`).
#[derive(Debug, Clone, Serialize)]
pub struct TrialsReport {
    /// Scenario name.
    pub scenario: String,
    /// Policy name, or "replay".
    pub policy: String,
    /// Number of trials.
    pub trials: usize,
    /// The series' seed (trial seeds derive from it).
    pub seed: u64,
    /// Robots connected to the target.
    pub agents: usize,
    /// Noise σ, pixels per step.
    pub noise: f64,
    /// The robot model.
    pub robots: RobotModel,
    /// Reached fraction at the end: mean, std, 5th and 95th percentile.
    pub reached_fraction: Summary,
    /// Steps to 90 %, over the trials that got there (null: none did).
    pub steps_to_90: Option<Summary>,
    /// Trials in which 90 % arrived.
    pub trials_reaching_90: usize,
    /// Fraction of the agents stuck at the end.
    pub stuck_fraction: Summary,
    /// Wall-clock seconds for the whole series.
    pub wall_time_s: f64,
    /// Simulated robot-steps per wall-clock second.
    pub robot_steps_per_s: f64,
    /// Every trial.
    pub per_trial: Vec<TrialRow>,
}

/// A finished series of trials.
#[derive(Debug)]
pub struct TrialSeries {
    /// Its summary.
    pub report: TrialsReport,
    /// Its runs.
    pub outcomes: Vec<RunOutcome<2>>,
}

/// Run `n` seeded trials of `prep` (in parallel, deterministic) under `driver`;
/// `done` is called once per finished trial, from any thread.
///
/// # Errors
/// `n = 0`, or what the core refuses.
pub fn trials(
    prep: &Prepared,
    driver: TrialDriver<'_, 2>,
    n: usize,
    done: &(dyn Fn() + Sync),
) -> Result<TrialSeries, CoreError> {
    let label = match driver {
        TrialDriver::Policy(spec) => spec.name(),
        TrialDriver::Plan(_) => "replay",
    };
    if n == 0 {
        return Err(CoreError::InvalidParameter {
            name: "trials",
            value: 0.0,
            reason: "must be at least 1",
        });
    }
    let t0 = Instant::now();
    let outcomes = run_trials(&prep.field, &prep.start, driver, &prep.sim, n, done)?;
    let wall = t0.elapsed().as_secs_f64();
    let agents = outcomes.first().map_or(0, |o| o.agents);
    let per_trial: Vec<TrialRow> = outcomes
        .iter()
        .enumerate()
        .map(|(t, o)| TrialRow {
            seed: trial_seed(prep.sim.seed, t),
            reached_fraction: fraction(o),
            steps_to_90: o.steps_to(0.9),
            stuck: o.stuck,
        })
        .collect();
    let reached: Vec<f64> = per_trial.iter().map(|r| r.reached_fraction).collect();
    let to90: Vec<f64> = per_trial
        .iter()
        .filter_map(|r| r.steps_to_90.map(|s| s as f64))
        .collect();
    let stuck: Vec<f64> = per_trial
        .iter()
        .map(|r| r.stuck as f64 / agents.max(1) as f64)
        .collect();
    let robot_steps: f64 = outcomes
        .iter()
        .map(|o| {
            // Active robots per step: agents minus those arrived or stuck before it.
            o.steps.len() as f64 * o.agents as f64
                - o.steps.iter().map(|s| s.reached as f64).sum::<f64>()
        })
        .sum();
    let report = TrialsReport {
        scenario: prep.name.clone(),
        policy: label.to_string(),
        trials: n,
        seed: prep.sim.seed,
        agents,
        noise: prep.sim.noise,
        robots: prep.sim.robots,
        reached_fraction: Summary::of(&reached).expect("at least one trial"),
        steps_to_90: Summary::of(&to90),
        trials_reaching_90: to90.len(),
        stuck_fraction: Summary::of(&stuck).expect("at least one trial"),
        wall_time_s: wall,
        robot_steps_per_s: robot_steps / wall.max(1e-9),
        per_trial,
    };
    Ok(TrialSeries { report, outcomes })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario;

    fn demo() -> Prepared {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/branch.json");
        let mut sc = scenario::load(&path).expect("scenario");
        sc.sim.max_steps = 600;
        scenario::prepare(sc, u64::MAX).expect("prepared")
    }

    #[test]
    fn a_policy_run_and_its_plan_replayed_give_the_same_report() {
        let prep = demo();
        let spec = prep.policy.clone();
        let live = run(&prep, &prep.sim, TrialDriver::Policy(&spec), |_, _, _| {}).unwrap();
        let plan = live.plan();
        let replay = run(&prep, &prep.sim, TrialDriver::Plan(&plan), |_, _, _| {}).unwrap();
        assert_eq!(live.report.policy, spec.name());
        assert_eq!(replay.report.policy, "replay");
        assert_eq!(live.report.reached, replay.report.reached);
        assert_eq!(live.report.steps_to_50, replay.report.steps_to_50);
        assert!(live.report.reached > 0, "{:?}", live.report);
        assert_eq!(
            live.report.reached_fraction,
            live.report.reached as f64 / live.report.agents as f64
        );
        assert_eq!(live.swarm.positions, replay.swarm.positions);
    }

    #[test]
    fn trials_are_deterministic_and_zero_trials_is_an_error() {
        let mut prep = demo();
        prep.sim.noise = 0.3;
        prep.sim.max_steps = 150;
        let spec = prep.policy.clone();
        let a = trials(&prep, TrialDriver::Policy(&spec), 3, &|| {}).unwrap();
        let b = trials(&prep, TrialDriver::Policy(&spec), 3, &|| {}).unwrap();
        let fr = |s: &TrialSeries| {
            s.report
                .per_trial
                .iter()
                .map(|r| (r.seed, r.reached_fraction))
                .collect::<Vec<_>>()
        };
        assert_eq!(fr(&a), fr(&b));
        assert_eq!(a.report.per_trial.len(), 3);
        assert!(trials(&prep, TrialDriver::Policy(&spec), 0, &|| {}).is_err());
    }

    #[test]
    fn coil_configs_name_the_file_and_the_key() {
        let e = parse_coil_config("amplitude_mt = \"x\"\n", Path::new("rig.toml")).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("coil configuration 'rig.toml'"), "{msg}");
        assert!(msg.contains("amplitude_mt"), "{msg}");
        let ok = parse_coil_config("\u{feff}amplitude_mt = 2.0\n", Path::new("rig.toml")).unwrap();
        assert_eq!(ok.amplitude_mt, 2.0);
        let dir = tempfile::tempdir().unwrap();
        let e = load_coil_config(dir.path()).unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
    }
}
