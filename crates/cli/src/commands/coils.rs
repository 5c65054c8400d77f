//! `swarmsteer coils`: from a plan to the coil file a rig can play.
//!
//! # The coil file
//! CSV with the header `t_s,bx_mT,by_mT,bz_mT,ix_A,iy_A,iz_A` and one row per sample,
//! in time order: at `t_s` seconds from the start of the plan, the field along coil
//! axes x, y, z (mT, quantised to the resolution) and the currents that produce it
//! (A). Without an oscillation there is one row per plan step; a rig sets the
//! currents at each row's time stamp and holds them until the next row.

use std::path::Path;

use anyhow::{Result, anyhow, bail};
use swarmsteer_core::actuation::{Actuator, ActuatorParams, CoilPlan, TimeContext};
use swarmsteer_io::CoilRow;

use super::run::read_plan;
use crate::cli::CoilsArgs;
use crate::output::OutputDir;

/// The header of the coil file.
pub use swarmsteer_io::COILS_HEADER;

pub use swarmsteer_io::report::CoilsReport;

/// Parse a coil configuration (see [`swarmsteer_io::report::parse_coil_config`]).
pub fn parse_config(text: &str, path: &Path) -> Result<ActuatorParams> {
    Ok(swarmsteer_io::report::parse_coil_config(text, path)?)
}

/// Read a coil configuration (see [`swarmsteer_io::report::load_coil_config`]).
pub fn load_config(path: &Path) -> Result<ActuatorParams> {
    Ok(swarmsteer_io::report::load_coil_config(path)?)
}

/// The rows of the coil file for `coils`.
pub fn coil_rows(coils: &CoilPlan) -> impl Iterator<Item = CoilRow> + '_ {
    coils.samples.iter().map(|s| CoilRow {
        t_s: s.t_s,
        b_mt: s.b_mt,
        i_a: s.i_a,
    })
}

/// Write `coils` as the coil file (see [`swarmsteer_io::plan`]), whole or not at all.
pub fn write_coils(path: &Path, coils: &CoilPlan) -> Result<()> {
    Ok(swarmsteer_io::write_coils(path, coil_rows(coils))?)
}

/// Whether `a` and `b` name the same file (`b` need not exist yet).
fn same_file(a: &Path, b: &Path) -> bool {
    let canon = |p: &Path| -> Option<std::path::PathBuf> {
        if let Ok(c) = p.canonicalize() {
            return Some(c);
        }
        let dir = match p.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        Some(dir.canonicalize().ok()?.join(p.file_name()?))
    };
    matches!((canon(a), canon(b)), (Some(x), Some(y)) if x == y)
}

/// Run `swarmsteer coils`.
pub fn run(args: &CoilsArgs) -> Result<()> {
    // The output first: it must be a file path, not one of the inputs.
    if args.out.is_dir() {
        bail!(
            "--out '{}' is a folder; give the coil file's path, e.g. '{}'",
            args.out.display(),
            args.out.join("coils.csv").display()
        );
    }
    for (input, what) in std::iter::once((&args.plan, "plan"))
        .chain(args.config.as_ref().map(|c| (c, "coil configuration")))
    {
        if same_file(input, &args.out) {
            bail!(
                "--out '{}' is the {what} it is made from; refusing to overwrite an input, even with --force",
                args.out.display()
            );
        }
    }
    let (dir, name) = match (args.out.parent(), args.out.file_name()) {
        (Some(d), Some(n)) => (
            if d.as_os_str().is_empty() {
                Path::new(".")
            } else {
                d
            },
            n.to_string_lossy().into_owned(),
        ),
        _ => bail!("--out '{}' is not a file path", args.out.display()),
    };
    let out = OutputDir::prepare(dir, &[&name], args.force)?;
    let params = match &args.config {
        Some(p) => load_config(p)?,
        None => ActuatorParams::default(),
    };
    let where_ = args.config.as_ref().map_or_else(
        || "the default actuator".to_string(),
        |p| format!("coil configuration '{}'", p.display()),
    );
    let actuator =
        Actuator::new(&params, TimeContext::default()).map_err(|e| anyhow!("{where_}: {e}"))?;
    let plan = read_plan(&args.plan)?;
    let coils = swarmsteer_io::report::coil_plan(
        &actuator,
        &plan,
        &format!("plan '{}' on {where_}", args.plan.display()),
        crate::output::memory_limit(),
    )
    .map_err(crate::output::lib_error)?;
    out.create()?;
    write_coils(&args.out, &coils)?;
    let report = CoilsReport::new(plan.len(), &coils);
    if args.json {
        outln!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        outln!(
            "wrote {} rows for {} steps ({:.1} s at {} s per step) to {}",
            report.samples,
            report.steps,
            report.duration_s,
            report.step_s,
            args.out.display()
        );
        outln!(
            "quantisation: direction error at most {:.3}°, {:.3}° on average; peak field \
             {:.2}/{:.2}/{:.2} mT, peak current {:.3}/{:.3}/{:.3} A (x/y/z)",
            report.angle_error_max_deg,
            report.angle_error_mean_deg,
            report.peak_field_mt[0],
            report.peak_field_mt[1],
            report.peak_field_mt[2],
            report.peak_current_a[0],
            report.peak_current_a[1],
            report.peak_current_a[2],
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    //! Property tests of the coil configuration: arbitrary bytes and wrong values never
    //! panic; a configuration that is accepted gives commands within its limits.

    use proptest::prelude::*;

    use super::*;

    /// A value for a coil key: right and wrong types, edge numbers.
    fn value() -> impl Strategy<Value = String> {
        prop_oneof![
            prop::sample::select(vec![
                "0",
                "-1",
                "1",
                "3.0",
                "5.0",
                "1e9",
                "1e-300",
                "nan",
                "inf",
                "-inf",
                "true",
                "\"x\"",
                "[1, 2]",
                "[1.0, 0.5, 2.0]",
                "[0, 0, 0]",
                "100.0",
                "1e5",
                "1000000000",
                "[[1, 0, 0], [0, 1, 0], [0, 0, 1]]",
                "[[0, 0, 0], [0, 0, 0], [0, 0, 0]]",
                "[[1, 1, 0], [1, 1, 0], [0, 0, 1]]",
                "[[1, 1e-12, 0], [1, 1, 0], [0, 0, 1]]",
            ])
            .prop_map(str::to_string),
            any::<f64>().prop_map(|v| format!("{v:?}")),
            (-1e4f64..1e4).prop_map(|v| format!("{v:?}")),
        ]
    }

    fn key() -> impl Strategy<Value = &'static str> {
        prop::sample::select(vec![
            "amplitude_mt",
            "max_mt",
            "resolution_mt",
            "max_angle_error_deg",
            "mapping.flip_x",
            "mapping.flip_y",
            "mapping.rotation_deg",
            "mapping.matrix",
            "oscillation.amplitude_mt",
            "oscillation.frequency_hz",
            "calibration.mt_per_a",
            "calibration.matrix",
            "calibration.current_limit_a",
            "time.step_s",
            "time.robot_speed_um_s",
            "time.pixel_size_um",
            "time.samples_per_step",
            "bogus",
        ])
    }

    /// Try a configuration text: parse, check, plan a few directions.
    fn try_config(text: &str) -> Result<()> {
        let params = parse_config(text, Path::new("c.toml"))?;
        let a = Actuator::new(&params, TimeContext::default())?;
        let plan: Vec<[f64; 2]> = (0..8)
            .map(|k| {
                let t = k as f64 * std::f64::consts::FRAC_PI_4;
                [t.cos(), t.sin()]
            })
            .chain([[0.0, 0.0]])
            .collect();
        // Keep to small plans: the memory check is the caller's.
        if a.estimated_bytes(plan.len()) > 64 << 20 {
            return Ok(());
        }
        let coils = a.plan(&plan)?;
        let limit = params.calibration.current_limit_a.map(|l| l.values());
        for s in &coils.samples {
            assert!(s.t_s.is_finite());
            for k in 0..3 {
                assert!(s.b_mt[k].is_finite() && s.i_a[k].is_finite(), "{s:?}");
                assert!(s.b_mt[k].abs() <= params.max_mt * (1.0 + 1e-9), "{s:?}");
                if let Some(l) = limit {
                    assert!(s.i_a[k].abs() <= l[k] * (1.0 + 1e-9), "{s:?}");
                }
            }
        }
        assert!(coils.angle_error_max_deg <= params.max_angle_error_deg);
        Ok(())
    }

    proptest! {
        #[test]
        fn coil_configs_from_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..300)) {
            let _ = try_config(&String::from_utf8_lossy(&bytes));
        }

        #[test]
        fn coil_configs_with_wrong_values(entries in prop::collection::vec((key(), value()), 0..8)) {
            let text: String = entries.iter().map(|(k, v)| format!("{k} = {v}\n")).collect();
            if let Err(e) = try_config(&text) {
                let msg = format!("{e:#}");
                prop_assert!(!msg.is_empty());
            }
        }
    }
}
