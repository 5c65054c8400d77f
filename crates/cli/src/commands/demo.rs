//! `swarmsteer demo`: the governing fields of the built-in maps, no input needed.

use std::time::Instant;

use anyhow::Result;
use swarmsteer_core::maps::{BuiltinMap, branch, serpentine};
use swarmsteer_core::{Boundary, FieldParams, Pde, Target};
use swarmsteer_io::RenderOptions;

use super::field::{FIELD_FILES, compute};
use super::run::{RUN_FILES, Simulated, attach_coils, simulate_run, write_reach_plot, write_run};
use crate::cli::DemoArgs;
use crate::output::OutputDir;
use swarmsteer_core::actuation::ActuatorParams;
use swarmsteer_core::motion::Motion;
use swarmsteer_core::sim::Preset;
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_io::scenario::builtin;

/// The field variants shown for each map: (folder suffix, label, parameters).
fn variants() -> Vec<(&'static str, &'static str, FieldParams)> {
    let base = FieldParams::default();
    vec![
        (
            "biharmonic",
            "biharmonic, φ = δ on ∂Ω (paper, Fig. 4b/5)",
            base.clone(),
        ),
        (
            "harmonic",
            "harmonic, φ = δ on ∂Ω",
            FieldParams {
                pde: Pde::Harmonic,
                ..base.clone()
            },
        ),
        (
            "harmonic-guard",
            "harmonic + geodesic guard 45°",
            FieldParams {
                pde: Pde::Harmonic,
                geodesic_guard_deg: Some(45.0),
                ..base.clone()
            },
        ),
        (
            "constant",
            "biharmonic, φ = 1 on ∂Ω (Fig. 4a)",
            FieldParams {
                boundary: Boundary::Constant,
                ..base
            },
        ),
    ]
}

/// Run the demo.
pub fn run(args: &DemoArgs) -> Result<()> {
    let t0 = Instant::now();
    let maps: Vec<BuiltinMap> = vec![branch(), serpentine()];
    // Check every output location before computing anything.
    let mut jobs = Vec::new();
    for map in &maps {
        for (suffix, label, params) in variants() {
            let dir = args.out.join(format!("{}-{suffix}", map.name));
            let out = OutputDir::prepare(&dir, &FIELD_FILES, args.force)?;
            jobs.push((map, label, params, out));
        }
    }
    outln!(
        "| map | field | free pixels | solved | iterations | residual | solve s | streamlines reaching the target |"
    );
    outln!("|---|---|---:|---:|---:|---:|---:|---:|");
    for (map, label, params, out) in jobs {
        let target = Target {
            position: map.target,
            radius: 0.0,
        };
        let (_, r) = compute(
            map.name,
            map.canvas.clone().into_grid(),
            target,
            params,
            Some(4),
            None,
            &out,
            &RenderOptions::default(),
            super::field::Outputs::default(),
            0.0,
        )?;
        let s = r.streamlines.expect("streamlines were asked for");
        outln!(
            "| {} | {} | {} | {} | {} | {:.1e} | {:.3} | {:.1} % of {} |",
            map.name,
            label,
            r.stats.free_nodes,
            r.stats.unknowns,
            r.stats.iterations,
            r.stats.residual,
            r.stats.timings.solve_s,
            100.0 * s.fraction,
            s.traced
        );
    }
    outln!();
    steering(args)?;
    outln!(
        "\nwrote the pictures, plans and reports to {}/ in {:.1} s (open */field.png, */reach.png, */*/swarm.gif)",
        args.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The paper's two experiments: a serpentine channel and a branch-shaped channel,
/// every policy.
fn steering(args: &DemoArgs) -> Result<()> {
    let scenarios = [
        (serpentine(), vec![[20.0, 33.0, 200.0, 58.0]], 300, 1, 4000),
        (
            branch(),
            vec![
                [360.0, 30.0, 466.0, 80.0],
                [360.0, 100.0, 466.0, 150.0],
                [360.0, 170.0, 466.0, 220.0],
                [360.0, 240.0, 466.0, 290.0],
            ],
            400,
            2,
            3000,
        ),
    ];
    let mut prepared = Vec::new();
    for (map, regions, count, seed, steps) in scenarios {
        let dir = args.out.join(format!("{}-swarm", map.name));
        let mut prep = builtin(map, &regions, count, seed, steps)?;
        // The paper's rig: every plan also becomes a coil file (3 mT, 0.1 mT steps).
        prep.actuator = Some(ActuatorParams::default());
        let outs: Vec<OutputDir> = PolicySpec::names_for(Motion::Slide)
            .iter()
            .map(|p| OutputDir::prepare(&dir.join(p), &RUN_FILES, args.force))
            .collect::<Result<_>>()?;
        OutputDir::prepare(&dir, &["reach.png"], args.force)?;
        prepared.push((prep, dir, outs));
    }
    outln!("| scenario | policy | reached | steps to 90 % | steps to 100 % |");
    outln!("|---|---|---:|---:|---:|");
    for (prep, dir, outs) in &prepared {
        let mut runs = Vec::new();
        for (name, out) in PolicySpec::names_for(Motion::Slide).iter().zip(outs) {
            let spec = PolicySpec::from_name(name)?;
            let mut run = simulate_run(prep, &prep.sim, Some(&spec), None, 120)?;
            attach_coils(prep, &mut run)?;
            write_run(prep, &run, out, true)?;
            let r = &run.report;
            let opt = |v: Option<usize>| v.map_or("never".to_string(), |s| s.to_string());
            outln!(
                "| {} | {} | {:.1} % | {} | {} |",
                r.scenario,
                r.policy,
                100.0 * r.reached_fraction,
                opt(r.steps_to_90),
                opt(r.steps_to_100)
            );
            runs.push(run);
        }
        let refs: Vec<&Simulated> = runs.iter().collect();
        write_reach_plot(
            &dir.join("reach.png"),
            &format!("{}: robots at the target", prep.name),
            &refs,
        )?;
    }
    outln!();
    paper_rig(args, prepared.into_iter().map(|(p, _, _)| p).collect())
}

/// Trials of the paper's mean-shift under the `paper-rig` preset: what the paper's
/// rig showed.
fn paper_rig(args: &DemoArgs, prepared: Vec<swarmsteer_io::Prepared>) -> Result<()> {
    const TRIALS: usize = 20;
    let preset = Preset::named("paper-rig")?;
    let output = crate::cli::RunOutput {
        out: None,
        force: args.force,
        no_gif: true,
        json: false,
    };
    outln!(
        "paper-rig robots (losses by sticking, speed spread, Brownian motion), {TRIALS} trials:"
    );
    for mut prep in prepared {
        prep.sim.robots = preset.robots;
        prep.sim.noise = preset.noise;
        let out = crate::cli::RunOutput {
            out: Some(args.out.join(format!("{}-paper-rig", prep.name))),
            ..output.clone()
        };
        // The preset reproduces the paper's numbers with the paper's policy.
        let mean_shift = PolicySpec::from_name("mean-shift")?;
        let outs = super::trials::prepare_outputs(&out, ["mean-shift"].into_iter(), false)?;
        super::trials::run_policies(&prep, &[mean_shift], TRIALS, &out, outs)?;
    }
    Ok(())
}
