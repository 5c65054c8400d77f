//! `swarmsteer coils`: from a plan to the coil file a rig can play.
//!
//! # The coil file
//! CSV with the header `t_s,bx_mT,by_mT,bz_mT,ix_A,iy_A,iz_A` and one row per sample,
//! in time order: at `t_s` seconds from the start of the plan, the field along coil
//! axes x, y, z (mT, quantised to the resolution) and the currents that produce it
//! (A). Without an oscillation there is one row per plan step; a rig sets the
//! currents at each row's time stamp and holds them until the next row.

use std::io::Write as _;
use std::path::Path;

use anyhow::{Context, Result, anyhow};
use serde::Serialize;
use swarmsteer_core::actuation::{Actuator, ActuatorParams, CoilPlan, TimeContext};

use super::run::read_plan;
use crate::cli::CoilsArgs;
use crate::output::OutputDir;

/// The header of the coil file.
pub const COILS_HEADER: &str = "t_s,bx_mT,by_mT,bz_mT,ix_A,iy_A,iz_A";

/// What `coils` reports.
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

/// Read a coil configuration (TOML, the keys of [`ActuatorParams`]).
pub fn load_config(path: &Path) -> Result<ActuatorParams> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the coil configuration '{}'", path.display()))?;
    toml::from_str(&text).map_err(|e| anyhow!("coil configuration '{}': {e}", path.display()))
}

/// Write `coils` as the coil file (see the module docs).
pub fn write_coils(path: &Path, coils: &CoilPlan) -> Result<()> {
    let mut out = std::io::BufWriter::new(
        std::fs::File::create(path)
            .with_context(|| format!("cannot create '{}'", path.display()))?,
    );
    writeln!(out, "{COILS_HEADER}")?;
    for s in &coils.samples {
        let [bx, by, bz] = s.b_mt;
        let [ix, iy, iz] = s.i_a;
        writeln!(
            out,
            "{:.6},{bx:.6},{by:.6},{bz:.6},{ix:.6},{iy:.6},{iz:.6}",
            s.t_s
        )?;
    }
    out.flush()?;
    Ok(())
}

/// Run `swarmsteer coils`.
pub fn run(args: &CoilsArgs) -> Result<()> {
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
    let coils = actuator
        .plan(&plan)
        .map_err(|e| anyhow!("plan '{}': {e}", args.plan.display()))?;
    let (dir, name) = match (args.out.parent(), args.out.file_name()) {
        (Some(d), Some(n)) => (
            if d.as_os_str().is_empty() {
                Path::new(".")
            } else {
                d
            },
            n.to_string_lossy().into_owned(),
        ),
        _ => anyhow::bail!("--out '{}' is not a file path", args.out.display()),
    };
    let out = OutputDir::prepare(dir, &[&name], args.force)?;
    write_coils(&out.file(&name), &coils)?;
    let report = CoilsReport::new(plan.len(), &coils);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "wrote {} rows for {} steps ({:.1} s at {} s per step) to {}",
            report.samples,
            report.steps,
            report.duration_s,
            report.step_s,
            args.out.display()
        );
        println!(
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
