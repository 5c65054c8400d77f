//! `swarmsteer demo`: the governing fields of the built-in maps, no input needed.

use std::time::Instant;

use anyhow::Result;
use swarmsteer_core::maps::{BuiltinMap, branch, serpentine};
use swarmsteer_core::{Boundary, FieldParams, Pde, Target};
use swarmsteer_io::RenderOptions;

use super::field::{FIELD_FILES, compute};
use crate::cli::DemoArgs;
use crate::output::OutputDir;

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
    println!(
        "| map | field | free pixels | solved | iterations | residual | solve s | streamlines reaching the target |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|");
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
            Some(3),
            None,
            &out,
            &RenderOptions::default(),
            0.0,
        )?;
        let s = r.streamlines.expect("streamlines were asked for");
        println!(
            "| {} | {} | {} | {} | {} | {:.1e} | {:.3} | {:.1} % of {} |",
            map.name,
            label,
            r.free_nodes,
            r.unknowns,
            r.iterations,
            r.residual,
            r.timings.solve_s,
            100.0 * s.fraction,
            s.traced
        );
    }
    println!(
        "\nwrote the pictures and arrays to {}/ in {:.1} s (open */field.png)",
        args.out.display(),
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
