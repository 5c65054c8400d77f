//! `swarmsteer field`: the governing field of a map.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use serde::Serialize;
use swarmsteer_core::field::reach_fraction;
use swarmsteer_core::{
    Boundary, Field, FieldParams, FieldSolver, FieldStats, Grid2, Pde, Sampling, Target,
};
use swarmsteer_io::{
    LoadOptions, RenderOptions, load_map, save_png, write_npy_f64, write_npy_f64_rows,
};

use crate::cli::{FieldArgs, FieldOptions, MapArgs};
use crate::output::OutputDir;

/// Files written by `field`.
pub const FIELD_FILES: [&str; 4] = ["phi.npy", "distance.npy", "direction.npy", "field.png"];

/// Streamline statistics.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct StreamlineReport {
    /// Every `stride`-th pixel per axis was a start.
    pub stride: usize,
    /// Streamlines traced.
    pub traced: usize,
    /// Streamlines that reached the target.
    pub reached: usize,
    /// `reached / traced`.
    pub fraction: f64,
}

/// The stages of `field` outside the core's solve, seconds (the core's stages are in
/// [`FieldStats::timings`]).
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct FieldTimings {
    /// Reading the map.
    pub load_s: f64,
    /// Writing arrays and the picture.
    pub write_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// The JSON report of `field`: the core's [`FieldStats`] and what the command adds.
#[derive(Debug, Clone, Serialize)]
pub struct FieldReport {
    /// Map path or built-in name.
    pub map: String,
    /// Map width in pixels.
    pub width: usize,
    /// Map height in pixels.
    pub height: usize,
    /// The solve: nodes, unknowns, residual, iterations, solver, whether the
    /// tolerance was met, stage timings.
    #[serde(flatten)]
    pub stats: FieldStats,
    /// Interior equation.
    pub pde: Pde,
    /// Boundary values.
    pub boundary: Boundary,
    /// Geodesic guard, degrees.
    pub geodesic_guard_deg: Option<f64>,
    /// Target position (x, y), pixels.
    pub target: [f64; 2],
    /// Target radius, pixels.
    pub target_radius: f64,
    /// Pixel size in µm, if given.
    pub pixel_size_um: Option<f64>,
    /// Largest intrinsic distance to the target, pixels.
    pub max_distance_px: f64,
    /// Largest intrinsic distance in µm, if the pixel size is known.
    pub max_distance_um: Option<f64>,
    /// Streamline statistics, if asked for.
    pub streamlines: Option<StreamlineReport>,
    /// Files written.
    pub outputs: Vec<String>,
    /// Load, write and total time (merged into `timings` by [`FieldReport::to_json`]).
    #[serde(skip)]
    pub timings: FieldTimings,
}

impl FieldReport {
    /// The report as JSON, with the command's stage timings (`load_s`, `write_s`,
    /// `total_s`) beside the core's in `timings`.
    pub fn to_json(&self) -> serde_json::Value {
        let mut v = serde_json::to_value(self).unwrap_or_default();
        if let (Some(t), Ok(serde_json::Value::Object(extra))) = (
            v.get_mut("timings").and_then(|t| t.as_object_mut()),
            serde_json::to_value(self.timings),
        ) {
            t.extend(extra);
        }
        v
    }
}

/// Refuse a map whose field would need more memory than the limit, from its size
/// alone (before it is decoded).
pub fn check_map_size(path: &Path, params: &FieldParams) -> Result<()> {
    swarmsteer_io::check_map_memory(path, params, crate::output::memory_limit())
        .map_err(crate::output::lib_error)
}

/// Read a map file into a grid.
pub fn read_map(path: &Path, args: &MapArgs) -> Result<Grid2> {
    if let Some(p) = args.pixel_size {
        anyhow::ensure!(
            p.is_finite() && p > 0.0,
            "--pixel-size must be a positive number of µm, found {p}"
        );
    }
    let opts = LoadOptions {
        threshold: args.threshold,
        invert: args.invert,
    };
    // Before decoding: a huge image fails here, in a moment, not after the decoder
    // and the solver have taken all memory.
    check_map_size(path, &FieldParams::default())?;
    let map = load_map(path, &opts)?;
    crate::output::check_memory(
        || {
            format!(
                "the field of the {}×{} map '{}'",
                map.width,
                map.height,
                path.display()
            )
        },
        FieldParams::default().estimated_bytes(map.free.len() as u64),
    )?;
    Grid2::new([map.width, map.height], &map.free)
        .map_err(|e| anyhow::anyhow!("map '{}': {e}", path.display()))
}

/// The field parameters given on the command line.
pub fn params(args: &FieldOptions) -> FieldParams {
    FieldParams {
        pde: args.pde.into(),
        boundary: args.boundary.into(),
        solver: args.solver.into(),
        tolerance: args.tolerance,
        geodesic_guard_deg: args.geodesic_guard,
        ..FieldParams::default()
    }
}

/// Which of the files of `field` to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outputs {
    /// `phi.npy`.
    pub phi: bool,
    /// `distance.npy`.
    pub distance: bool,
    /// `direction.npy`.
    pub direction: bool,
    /// `field.png`.
    pub png: bool,
}

impl Default for Outputs {
    fn default() -> Self {
        Self {
            phi: true,
            distance: true,
            direction: true,
            png: true,
        }
    }
}

impl Outputs {
    /// Parse `phi,distance,direction,png` (any non-empty subset, in any order).
    ///
    /// # Errors
    /// An unknown or repeated name, or an empty list.
    pub fn parse(s: &str) -> Result<Self, String> {
        let mut o = Self {
            phi: false,
            distance: false,
            direction: false,
            png: false,
        };
        for name in s.split(',').map(str::trim) {
            let slot = match name {
                "phi" => &mut o.phi,
                "distance" => &mut o.distance,
                "direction" => &mut o.direction,
                "png" => &mut o.png,
                "" => {
                    return Err(
                        "an empty name in the list (known: phi, distance, direction, png)".into(),
                    );
                }
                other => {
                    return Err(format!(
                        "unknown output '{other}' (known: phi, distance, direction, png)"
                    ));
                }
            };
            if *slot {
                return Err(format!("'{name}' is listed twice"));
            }
            *slot = true;
        }
        Ok(o)
    }

    /// The file names chosen, in the order of [`FIELD_FILES`].
    pub fn files(&self) -> Vec<&'static str> {
        FIELD_FILES
            .iter()
            .zip([self.phi, self.distance, self.direction, self.png])
            .filter(|(_, on)| *on)
            .map(|(f, _)| *f)
            .collect()
    }
}

/// Write the chosen arrays and the picture of `field` into `out`; returns the paths.
pub fn write_outputs(
    field: &Field<2>,
    out: &OutputDir,
    render: &RenderOptions,
    which: Outputs,
) -> Result<Vec<String>> {
    let [w, h] = field.grid().shape();
    // Everything that can fail for a reason other than the disk is checked first, so a
    // bad option writes nothing; each file is then written whole or not at all.
    if which.png {
        render.check(w, h)?;
    }
    out.create()?;
    let layout = field.grid().layout();
    // The arrays' rows straight from the field's padded storage.
    let row = |y: usize| layout.index([0, y])..layout.index([0, y]) + w;
    let phi_rows = (0..h).map(|y| &field.padded_phi()[row(y)]);
    let direction_rows = (0..h).map(|y| field.padded_direction()[row(y)].as_flattened());
    // One thread per file, so that encoding, copying and the system's writing overlap.
    let results: Vec<std::result::Result<(), swarmsteer_io::IoError>> = std::thread::scope(|s| {
        let mut writers = Vec::new();
        if which.png {
            // Drawn while the arrays are written.
            writers.push(s.spawn(|| {
                let img = swarmsteer_io::field_picture(field, render)?;
                save_png(&out.file("field.png"), &img)
            }));
        }
        if which.phi {
            writers.push(s.spawn(|| write_npy_f64_rows(&out.file("phi.npy"), &[h, w], phi_rows)));
        }
        if which.direction {
            writers.push(s.spawn(|| {
                write_npy_f64_rows(&out.file("direction.npy"), &[h, w, 2], direction_rows)
            }));
        }
        if which.distance {
            writers.push(s.spawn(|| {
                write_npy_f64(&out.file("distance.npy"), &[h, w], &field.distance_array())
            }));
        }
        writers
            .into_iter()
            .map(|t| t.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    });
    for r in results {
        r?;
    }
    Ok(which
        .files()
        .iter()
        .map(|f| out.file(f).display().to_string())
        .collect())
}

/// Solve, optionally trace streamlines, write, and report.
#[allow(clippy::too_many_arguments)]
pub fn compute(
    name: &str,
    grid: Grid2,
    target: Target<2>,
    params: FieldParams,
    streamlines: Option<usize>,
    pixel_size: Option<f64>,
    out: &OutputDir,
    render: &RenderOptions,
    which: Outputs,
    load_s: f64,
) -> Result<(Field<2>, FieldReport)> {
    let t0 = Instant::now();
    let [width, height] = grid.shape();
    crate::output::check_memory(
        || format!("the field of the {width}×{height} map '{name}'"),
        params.estimated_bytes(width as u64 * height as u64),
    )?;
    let solver = FieldSolver::new(grid, params.clone())?;
    let field = solver.solve(&target)?;
    let lines = streamlines.map(|stride| {
        let (reached, traced) = reach_fraction(&field, stride, 0.5, Sampling::Bilinear);
        StreamlineReport {
            stride,
            traced,
            reached,
            fraction: if traced > 0 {
                reached as f64 / traced as f64
            } else {
                0.0
            },
        }
    });
    let tw = Instant::now();
    let outputs = write_outputs(&field, out, render, which)?;
    let write_s = tw.elapsed().as_secs_f64();
    let max_distance_px = field
        .distance_array()
        .into_iter()
        .filter(|d| d.is_finite())
        .fold(0.0, f64::max);
    let report = FieldReport {
        map: name.to_string(),
        width,
        height,
        stats: field.stats().clone(),
        pde: params.pde,
        boundary: params.boundary,
        geodesic_guard_deg: params.geodesic_guard_deg,
        target: target.position,
        target_radius: target.radius,
        pixel_size_um: pixel_size,
        max_distance_px,
        max_distance_um: pixel_size.map(|p| p * max_distance_px),
        streamlines: lines,
        outputs,
        timings: FieldTimings {
            load_s,
            write_s,
            total_s: load_s + t0.elapsed().as_secs_f64(),
        },
    };
    Ok((field, report))
}

/// Run `swarmsteer field`.
pub fn run(all: &FieldArgs) -> Result<()> {
    let args = &all.field;
    let t0 = Instant::now();
    let target = Target {
        position: args.target.0,
        radius: args.target_radius,
    };
    let params = params(args);
    // The flags were checked as the command line was read; the map's size is checked
    // before it is decoded, and the output folder before the solve.
    params.validate()?;
    check_map_size(&all.map, &params)?;
    let which = all.outputs.unwrap_or_default();
    let out = OutputDir::prepare(&all.out, &which.files(), all.force)?;
    let grid = read_map(&all.map, &args.map_args)?;
    let load_s = t0.elapsed().as_secs_f64();
    // Fail on a bad target before creating any output.
    target
        .nodes(&grid)
        .map_err(|e| anyhow::anyhow!("map '{}': {e}", all.map.display()))?;
    let render = RenderOptions {
        scale: all.scale,
        isocurves: all.isocurves,
        arrow_spacing: None,
    };
    let name = all.map.display().to_string();
    let (_, report) = compute(
        &name,
        grid,
        target,
        params,
        all.streamlines,
        args.map_args.pixel_size,
        &out,
        &render,
        which,
        load_s,
    )?;
    if report.stats.unreachable_nodes > 0 {
        eprintln!(
            "warning: {} free pixels are not connected to the target; they are NaN in the outputs",
            report.stats.unreachable_nodes
        );
    }
    warn_unconverged(
        report.stats.converged,
        report.stats.residual,
        report.stats.tolerance,
    );
    if all.json {
        outln!("{}", serde_json::to_string_pretty(&report.to_json())?);
    } else {
        print_summary(&report)?;
    }
    Ok(())
}

/// Say so on stderr when the solver stopped short of its tolerance.
pub fn warn_unconverged(converged: bool, residual: f64, tolerance: f64) {
    if !converged {
        eprintln!(
            "warning: the solver stopped at relative residual {residual:.3e}, short of the \
             tolerance {tolerance:.1e} (the iteration limit or rounding); the field is kept"
        );
    }
}

/// A few human-readable lines about a field.
pub fn print_summary(r: &FieldReport) -> Result<()> {
    outln!(
        "{}: {}×{} pixels, {} free, {} solved for ({} {:?} / {:?}), residual {:.1e} after {} iterations",
        r.map,
        r.width,
        r.height,
        r.stats.free_nodes,
        r.stats.unknowns,
        r.stats.solver,
        r.pde,
        r.boundary,
        r.stats.residual,
        r.stats.iterations
    );
    if let Some(s) = r.streamlines {
        outln!(
            "streamlines: {} of {} reach the target ({:.1} %)",
            s.reached,
            s.traced,
            100.0 * s.fraction
        );
    }
    let (t, c) = (r.timings, r.stats.timings);
    outln!(
        "time: load {:.3} s, prepare {:.3} s, distance {:.3} s, solve {:.3} s, gradient {:.3} s, write {:.3} s, total {:.3} s",
        t.load_s,
        c.prepare_s,
        c.distance_s,
        c.solve_s,
        c.gradient_s,
        t.write_s,
        t.total_s
    );
    outln!("wrote {}", r.outputs.join(", "));
    Ok(())
}
