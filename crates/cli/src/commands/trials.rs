//! `run --trials N` and `replay --trials N`: Monte Carlo over seeds.

use std::path::Path;

use anyhow::Result;
use swarmsteer_core::sim::{TrialDriver, reach_band};
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_io::{Series, render_reach_plot, save_png};

use crate::cli::RunOutput;
use crate::output::OutputDir;
use swarmsteer_io::Prepared;

pub use swarmsteer_io::report::{TrialRow, TrialSeries, TrialsReport};

/// Run `n` trials of `prep` under `driver`, with a progress bar on terminals.
pub fn series(
    prep: &Prepared,
    label: &str,
    driver: TrialDriver<'_, 2>,
    n: usize,
    bar: &indicatif::ProgressBar,
) -> Result<TrialSeries> {
    bar.set_prefix(label.to_string());
    Ok(swarmsteer_io::report::trials(prep, driver, n, &|| {
        bar.inc(1)
    })?)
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
