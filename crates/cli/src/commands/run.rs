//! `swarmsteer run` and `swarmsteer replay`: simulate a scenario under a policy or a
//! saved plan, and write the plan, the report and the pictures.

use std::path::Path;

use anyhow::{Result, bail};
use serde::Serialize;
use swarmsteer_core::actuation::CoilPlan;
use swarmsteer_core::sim::{RobotState, RunOutcome, SimParams, StepRecord, Swarm, TrialDriver};
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_io::{
    AnimationOptions, RenderOptions, Series, SwarmFrame, render_reach_plot, save_png,
    write_swarm_gif,
};

use swarmsteer_io::report;
use swarmsteer_io::scenario::{self, Prepared, Scenario};

use crate::cli::{ReplayArgs, RunArgs, SimOverrides, TrialArgs};
use crate::output::{OutputDir, UsageError, lib_error, memory_limit};

pub use swarmsteer_io::report::RunReport;

/// Apply a `--preset` (robot model and its Brownian σ, which replaces the scenario's
/// `noise`; the scenario's `[robots]` keys still apply) and then the command-line
/// overrides to the scenario's settings. A combination the settings do not allow
/// (e.g. grid motion with 6 directions) is a malformed command line.
pub fn apply_model(scenario: &mut Scenario, o: &SimOverrides, t: &TrialArgs) -> Result<()> {
    if let Some(name) = &t.preset {
        // The command line wins over the file: the preset's Brownian σ replaces the
        // scenario's `noise` (`--noise` overrides it in turn).
        scenario.apply_preset(name)?;
    }
    apply_overrides(&mut scenario.sim, o)?;
    Ok(())
}

/// Load the scenario's map, solve its field and place its robots (see
/// [`scenario::prepare`]), warning when the solver stopped short of its tolerance.
pub fn prepare(scenario: Scenario) -> Result<Prepared> {
    let prep = scenario::prepare(scenario, memory_limit()).map_err(lib_error)?;
    let stats = prep.field.stats();
    super::field::warn_unconverged(stats.converged, stats.residual, stats.tolerance);
    Ok(prep)
}

/// Apply command-line overrides to the scenario's settings.
///
/// # Errors
/// A [`UsageError`] when the result is not a valid setting.
pub fn apply_overrides(sim: &mut SimParams, o: &SimOverrides) -> Result<()> {
    let scenario = sim.clone();
    if let Some(n) = o.noise {
        sim.noise = n;
    }
    if let Some(s) = o.seed {
        sim.seed = s;
    }
    if let Some(a) = o.arrival {
        sim.arrival = a.arrival();
    }
    if let Some(d) = o.directions {
        sim.directions = Some(d);
    }
    if let Some(m) = o.motion {
        sim.motion = m.motion();
    }
    if let Some(m) = o.max_steps {
        sim.max_steps = m;
    }
    if let Err(e) = sim.validate() {
        // Say whether the flags or the scenario are at fault.
        if scenario.validate().is_ok() {
            return Err(UsageError(format!("the command line's settings: {e}")).into());
        }
        return Err(e.into());
    }
    Ok(())
}

/// The outcome of one simulated run with its animation frames.
pub struct Simulated {
    /// Steps and counts.
    pub outcome: RunOutcome<2>,
    /// The swarm at the end.
    pub swarm: Swarm<2>,
    /// Animation frames.
    pub frames: Vec<SwarmFrame>,
    /// Report.
    pub report: RunReport,
    /// The coil commands of the plan, when the scenario has an actuator.
    pub coils: Option<CoilPlan>,
}

/// Turn the run's plan into coil commands when the scenario has an `[actuator]`
/// section (see [`report::attach_coils`]); the run itself is kept.
pub fn attach_coils(prep: &Prepared, run: &mut Simulated) -> Result<()> {
    let plan: Vec<[f64; 2]> = run.outcome.steps.iter().map(|s| s.direction).collect();
    run.coils =
        report::attach_coils(prep, &plan, &mut run.report, memory_limit()).map_err(lib_error)?;
    Ok(())
}

fn frame(step: usize, swarm: &Swarm<2>, direction: Option<[f64; 2]>) -> SwarmFrame {
    SwarmFrame::of(step, swarm, direction)
}

/// Simulate `prep` with `policy` (or the fixed `plan`), recording up to
/// `max_frames` frames; a progress bar on stderr when it is a terminal.
pub fn simulate_run(
    prep: &Prepared,
    sim: &SimParams,
    policy: Option<&PolicySpec>,
    plan: Option<&[[f64; 2]]>,
    max_frames: usize,
) -> Result<Simulated> {
    let driver = match (policy, plan) {
        (Some(spec), _) => TrialDriver::Policy(spec),
        (None, Some(plan)) => TrialDriver::Plan(plan),
        (None, None) => bail!("nothing drives the run"),
    };
    let stride = (sim.max_steps / max_frames.max(1)).max(1);
    let first = Swarm::new(&prep.field, prep.start.clone())?;
    let mut frames = vec![frame(0, &first, None)];
    let bar = indicatif::ProgressBar::new(sim.max_steps as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix:>11} {spinner} [{bar:30}] {pos}/{len} steps {elapsed} {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(policy.map_or("replay", |p| p.name()).to_string());
    // A planner's first decision can take tens of seconds (`gather` on a large map):
    // keep the spinner and the clock moving, and say what it is doing.
    bar.enable_steady_tick(std::time::Duration::from_millis(250));
    if policy.is_some() {
        bar.set_message("planning");
    }
    let agents = first.agents().max(1);
    let observe = |step: usize, s: &Swarm<2>, u: [f64; 2]| {
        if (step + 1) % stride == 0 {
            frames.push(frame(step + 1, s, Some(u)));
        }
        if step % 16 == 0 {
            bar.set_position(step as u64);
            let arrived = s
                .states
                .iter()
                .filter(|x| **x == RobotState::Arrived)
                .count();
            bar.set_message(format!(
                "{:.0} % arrived",
                100.0 * arrived as f64 / agents as f64
            ));
        }
    };
    let run = report::run(prep, sim, driver, observe)?;
    bar.finish_and_clear();
    let last = run.outcome.steps.len();
    if frames.last().is_some_and(|f| f.step != last) {
        frames.push(frame(
            last,
            &run.swarm,
            run.outcome.steps.last().map(|s| s.direction),
        ));
    }
    Ok(Simulated {
        outcome: run.outcome,
        swarm: run.swarm,
        frames,
        report: run.report,
        coils: None,
    })
}

/// Write `plan.csv` (see [`swarmsteer_io::plan`]).
pub fn write_plan(path: &Path, steps: &[StepRecord<2>]) -> Result<()> {
    let plan: Vec<[f64; 2]> = steps.iter().map(|s| s.direction).collect();
    Ok(swarmsteer_io::write_plan(path, &plan)?)
}

/// Read a plan written by [`write_plan`], every column checked (see
/// [`swarmsteer_io::plan`]).
pub fn read_plan(path: &Path) -> Result<Vec<[f64; 2]>> {
    Ok(swarmsteer_io::read_plan(path)?)
}

/// Files of one run.
pub const RUN_FILES: [&str; 4] = ["plan.csv", "report.json", "swarm.gif", "coils.csv"];

/// Write a run's plan, report and animation into `out`.
pub fn write_run(prep: &Prepared, run: &Simulated, out: &OutputDir, gif: bool) -> Result<()> {
    out.create()?;
    write_plan(&out.file("plan.csv"), &run.outcome.steps)?;
    write_json(&out.file("report.json"), &run.report)?;
    if gif {
        write_gif(prep, run, &out.file("swarm.gif"))?;
    }
    if let Some(coils) = &run.coils {
        super::coils::write_coils(&out.file("coils.csv"), coils)?;
    }
    Ok(())
}

/// Write `value` as pretty JSON, whole or not at all.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let text = serde_json::to_string_pretty(value)? + "\n";
    Ok(swarmsteer_io::write_atomic(path, |w| {
        w.write_all(text.as_bytes())
    })?)
}

/// Write the animation of a run over the field picture.
pub fn write_gif(prep: &Prepared, run: &Simulated, path: &Path) -> Result<()> {
    let [w, h] = prep.field.grid().shape();
    let render = RenderOptions::default();
    let bg = swarmsteer_io::field_picture(&prep.field, &render)?;
    write_swarm_gif(
        path,
        &bg,
        w,
        h,
        render.scale_for(w, h),
        &run.frames,
        &AnimationOptions::default(),
    )?;
    Ok(())
}

/// Draw the reached-fraction curves of `runs`.
pub fn write_reach_plot(path: &Path, title: &str, runs: &[&Simulated]) -> Result<()> {
    let series: Vec<Series> = runs
        .iter()
        .map(|r| {
            let mut values = vec![0.0];
            values.extend(r.outcome.reached_fraction());
            Series {
                label: r.report.policy.clone(),
                values,
                band: None,
            }
        })
        .collect();
    let img = render_reach_plot(title, "step", &series, 900, 520)?;
    save_png(path, &img)?;
    Ok(())
}

fn print_table(reports: &[RunReport]) -> Result<()> {
    outln!(
        "| scenario | policy | reached | steps to 50 % | steps to 90 % | steps to 100 % | ms/step |"
    );
    outln!("|---|---|---:|---:|---:|---:|---:|");
    let opt = |v: Option<usize>| v.map_or("never".to_string(), |s| s.to_string());
    for r in reports {
        outln!(
            "| {} | {} | {}/{} ({:.1} %) | {} | {} | {} | {:.3} |",
            r.scenario,
            r.policy,
            r.reached,
            r.agents,
            100.0 * r.reached_fraction,
            opt(r.steps_to_50),
            opt(r.steps_to_90),
            opt(r.steps_to_100),
            r.per_step_ms
        );
    }
    Ok(())
}

/// Run `swarmsteer run`.
pub fn run(args: &RunArgs) -> Result<()> {
    // Everything that does not need the map is checked first: the scenario, the
    // overrides, the policies, the output folders and the memory.
    let mut loaded = scenario::load(&args.scenario)?;
    apply_model(&mut loaded, &args.sim, &args.trials)?;
    // The scenario's policy (with its parameters), else the motion model's default.
    let own = loaded.policy();
    let policies: Vec<PolicySpec> = match args.policy.as_deref() {
        None => vec![own.clone()],
        Some("all") => PolicySpec::names_for(loaded.sim.motion)
            .iter()
            .map(|n| {
                if *n == own.name() {
                    Ok(own.clone())
                } else {
                    PolicySpec::from_name(n)
                }
            })
            .collect::<Result<_, _>>()?,
        Some(name) => vec![if name == own.name() {
            own.clone()
        } else {
            PolicySpec::from_name(name)?
        }],
    };
    let policies: Vec<PolicySpec> = policies
        .into_iter()
        .map(|p| p.within_memory(memory_limit()))
        .collect();
    if let Some(n) = args.trials.trials {
        check_memory(&loaded, rayon::current_num_threads().min(n), Some(n))?;
        let outs = super::trials::prepare_outputs(
            &args.output,
            policies.iter().map(|p| p.name()),
            policies.len() > 1,
        )?;
        let prep = prepare(loaded)?;
        return super::trials::run_policies(&prep, &policies, n, &args.output, outs);
    }
    check_memory(&loaded, 1, None)?;
    let several = policies.len() > 1;
    // Check the output folders before the (possibly long) runs; they are made only
    // when there is something to write.
    let outs: Option<(OutputDir, Vec<OutputDir>)> = match &args.output.out {
        None => None,
        Some(dir) => {
            let mut v = Vec::new();
            for p in &policies {
                let d = if several {
                    dir.join(p.name())
                } else {
                    dir.clone()
                };
                v.push(OutputDir::prepare(&d, &RUN_FILES, args.output.force)?);
            }
            Some((
                OutputDir::prepare(dir, &["reach.png"], args.output.force)?,
                v,
            ))
        }
    };
    let prep = prepare(loaded)?;
    let gif = prep.output.gif && !args.output.no_gif;
    let mut runs = Vec::new();
    let mut coil_errors = Vec::new();
    for (k, p) in policies.iter().enumerate() {
        let mut r = simulate_run(&prep, &prep.sim, Some(p), None, prep.output.frames)?;
        // The plan exists: check it against the actuator now, and keep the plan and
        // the report whatever the coils say.
        if let Err(e) = attach_coils(&prep, &mut r) {
            r.report.coils_error = Some(format!("{e:#}"));
            coil_errors.push(e);
        }
        if let Some((_, outs)) = &outs {
            write_run(&prep, &r, &outs[k], gif)?;
        }
        runs.push(r);
    }
    if let (Some((top, _)), Some(dir)) = (&outs, &args.output.out) {
        top.create()?;
        let refs: Vec<&Simulated> = runs.iter().collect();
        write_reach_plot(
            &dir.join("reach.png"),
            &format!("{}: robots at the target", prep.name),
            &refs,
        )?;
    }
    let reports: Vec<RunReport> = runs.into_iter().map(|r| r.report).collect();
    warn_unreachable(&reports);
    if args.output.json {
        let v = if several {
            serde_json::to_value(&reports)?
        } else {
            serde_json::to_value(&reports[0])?
        };
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_table(&reports)?;
        if let Some(dir) = &args.output.out {
            outln!(
                "wrote plans, reports{} and reach.png to {}",
                if gif { ", animations" } else { "" },
                dir.display()
            );
        }
    }
    if let Some(first) = coil_errors.into_iter().next() {
        let kept = if args.output.out.is_some() {
            "plan.csv and report.json were written, coils.csv was not"
        } else {
            "no coil file made"
        };
        return Err(first.context(format!("the plan cannot be played on the rig ({kept})")));
    }
    Ok(())
}

/// Refuse a run (`parallel` at once, `trials` in all) above the memory limit.
fn check_memory(sc: &Scenario, parallel: usize, trials: Option<usize>) -> Result<()> {
    sc.check_memory(parallel, memory_limit())
        .map_err(lib_error)?;
    if let Some(n) = trials {
        sc.check_trials_memory(n, memory_limit())
            .map_err(lib_error)?;
    }
    Ok(())
}

fn warn_unreachable(reports: &[RunReport]) {
    if let Some(r) = reports.first().filter(|r| r.unreachable > 0) {
        eprintln!(
            "warning: {} robots are not connected to the target and were left out",
            r.unreachable
        );
    }
}

/// Run `swarmsteer replay`.
pub fn replay(args: &ReplayArgs) -> Result<()> {
    let plan = read_plan(&args.plan)?;
    let mut loaded = scenario::load(&args.scenario)?;
    apply_model(&mut loaded, &args.sim, &args.trials)?;
    // The step limit is the scenario's (or --max-steps); a shorter plan ends sooner.
    if plan.len() > loaded.sim.max_steps {
        eprintln!(
            "warning: the plan has {} steps; only the first {} are replayed (max_steps{})",
            plan.len(),
            loaded.sim.max_steps,
            if args.sim.max_steps.is_some() {
                " from --max-steps"
            } else {
                " of the scenario; --max-steps to change it"
            }
        );
    }
    if let Some(n) = args.trials.trials {
        check_memory(&loaded, rayon::current_num_threads().min(n), Some(n))?;
        let outs = super::trials::prepare_outputs(&args.output, ["replay"].into_iter(), false)?;
        let prep = prepare(loaded)?;
        return super::trials::run_plan(&prep, &plan, n, &args.output, outs);
    }
    check_memory(&loaded, 1, None)?;
    let out = match &args.output.out {
        Some(d) => Some(OutputDir::prepare(
            d,
            &["report.json", "swarm.gif", "reach.png"],
            args.output.force,
        )?),
        None => None,
    };
    let prep = prepare(loaded)?;
    let gif = prep.output.gif && !args.output.no_gif;
    let run = simulate_run(&prep, &prep.sim, None, Some(&plan), prep.output.frames)?;
    if let Some(out) = &out {
        out.create()?;
        write_json(&out.file("report.json"), &run.report)?;
        if gif {
            write_gif(&prep, &run, &out.file("swarm.gif"))?;
        }
        write_reach_plot(
            &out.file("reach.png"),
            &format!("{}: replayed plan", prep.name),
            &[&run],
        )?;
    }
    warn_unreachable(std::slice::from_ref(&run.report));
    if args.output.json {
        outln!("{}", serde_json::to_string_pretty(&run.report)?);
    } else {
        print_table(std::slice::from_ref(&run.report))?;
    }
    Ok(())
}
