//! `run --trials N` and `replay --trials N`: Monte Carlo over seeds.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use serde::Serialize;
use swarmsteer_core::sim::{
    RobotModel, RunOutcome, Summary, TrialDriver, reach_band, run_trials, trial_seed,
};
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_io::{Series, render_reach_plot, save_png};

use crate::cli::RunOutput;
use crate::output::OutputDir;
use swarmsteer_io::Prepared;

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

/// A finished series.
pub struct TrialSeries {
    /// Its summary.
    pub report: TrialsReport,
    /// Its runs.
    pub outcomes: Vec<RunOutcome<2>>,
}

/// Run `n` trials of `prep` under `driver`, with a progress bar on terminals.
pub fn series(
    prep: &Prepared,
    label: &str,
    driver: TrialDriver<'_, 2>,
    n: usize,
    bar: &indicatif::ProgressBar,
) -> Result<TrialSeries> {
    let t0 = Instant::now();
    bar.set_prefix(label.to_string());
    let outcomes = run_trials(&prep.field, &prep.start, driver, &prep.sim, n, &|| {
        bar.inc(1)
    })?;
    let wall = t0.elapsed().as_secs_f64();
    let agents = outcomes.first().map_or(0, |o| o.agents);
    let frac = |o: &RunOutcome<2>| {
        if o.agents > 0 {
            o.reached as f64 / o.agents as f64
        } else {
            0.0
        }
    };
    let per_trial: Vec<TrialRow> = outcomes
        .iter()
        .enumerate()
        .map(|(t, o)| TrialRow {
            seed: trial_seed(prep.sim.seed, t),
            reached_fraction: frac(o),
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

/// A progress bar over `total` trials (hidden when stderr is not a terminal).
pub fn progress(total: usize) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{prefix:>11} [{bar:30}] {pos}/{len} trials {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar
}

/// Run the trials of every policy (closed loop) and write / print the results.
pub fn run_policies(
    prep: &Prepared,
    policies: &[PolicySpec],
    n: usize,
    output: &RunOutput,
    outs: Option<Vec<OutputDir>>,
) -> Result<()> {
    let bar = progress(n * policies.len());
    let mut all = Vec::new();
    for p in policies {
        all.push(series(prep, p.name(), TrialDriver::Policy(p), n, &bar)?);
    }
    bar.finish_and_clear();
    finish(prep, &all, outs, output, "robots at the target")
}

/// Run the trials of a fixed plan (open loop) and write / print the results.
pub fn run_plan(
    prep: &Prepared,
    plan: &[[f64; 2]],
    n: usize,
    output: &RunOutput,
    outs: Option<Vec<OutputDir>>,
) -> Result<()> {
    let bar = progress(n);
    let s = series(prep, "replay", TrialDriver::Plan(plan), n, &bar)?;
    bar.finish_and_clear();
    finish(prep, &[s], outs, output, "replayed plan")
}

/// Check the output folders of a series (one per policy with `several`) before it
/// runs; nothing is created yet.
pub fn prepare_outputs<'a>(
    output: &RunOutput,
    names: impl Iterator<Item = &'a str>,
    several: bool,
) -> Result<Option<Vec<OutputDir>>> {
    let Some(dir) = &output.out else {
        return Ok(None);
    };
    let mut v = Vec::new();
    for name in names {
        let d = if several { dir.join(name) } else { dir.clone() };
        v.push(OutputDir::prepare(&d, &["trials.json"], output.force)?);
    }
    OutputDir::prepare(dir, &["reach.png"], output.force)?;
    Ok(Some(v))
}

fn finish(
    prep: &Prepared,
    all: &[TrialSeries],
    outs: Option<Vec<OutputDir>>,
    output: &RunOutput,
    what: &str,
) -> Result<()> {
    if let (Some(outs), Some(dir)) = (&outs, &output.out) {
        for (s, o) in all.iter().zip(outs) {
            o.create()?;
            super::run::write_json(&o.file("trials.json"), &s.report)?;
        }
        crate::output::OutputDir::prepare(dir, &[], true)?.create()?;
        let title = format!(
            "{}: {what}, mean and 5 to 95 % band over {} trials",
            prep.name,
            all.first().map_or(0, |s| s.report.trials)
        );
        write_band_plot(&dir.join("reach.png"), &title, all)?;
    }
    let reports: Vec<&TrialsReport> = all.iter().map(|s| &s.report).collect();
    if output.json {
        let v = if reports.len() > 1 {
            serde_json::to_value(&reports)?
        } else {
            serde_json::to_value(reports[0])?
        };
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_table(&reports)?;
        if let Some(dir) = &output.out {
            outln!("wrote trials.json and reach.png to {}", dir.display());
        }
    }
    Ok(())
}

fn write_band_plot(path: &Path, title: &str, all: &[TrialSeries]) -> Result<()> {
    let series: Vec<Series> = all
        .iter()
        .map(|s| {
            let [mean, lo, hi] = reach_band(&s.outcomes);
            Series {
                label: s.report.policy.clone(),
                values: mean,
                band: Some((lo, hi)),
            }
        })
        .collect();
    let img = render_reach_plot(title, "step", &series, 900, 520)?;
    save_png(path, &img)?;
    Ok(())
}

fn print_table(reports: &[&TrialsReport]) -> Result<()> {
    outln!(
        "| scenario | policy | trials | reached (mean ± std) | reached p5 | steps to 90 % (mean ± std) | steps to 90 % p5 | trials reaching 90 % | stuck |"
    );
    outln!("|---|---|---:|---:|---:|---:|---:|---:|---:|");
    for r in reports {
        let f = &r.reached_fraction;
        let steps = r.steps_to_90.map_or_else(
            || ("never".to_string(), "–".to_string()),
            |s| {
                (
                    format!("{:.0} ± {:.0}", s.mean, s.std),
                    format!("{:.0}", s.p5),
                )
            },
        );
        outln!(
            "| {} | {} | {} | {:.1} ± {:.1} % | {:.1} % | {} | {} | {}/{} | {:.1} % |",
            r.scenario,
            r.policy,
            r.trials,
            100.0 * f.mean,
            100.0 * f.std,
            100.0 * f.p5,
            steps.0,
            steps.1,
            r.trials_reaching_90,
            r.trials,
            100.0 * r.stuck_fraction.mean
        );
    }
    Ok(())
}
