//! `swarmsteer field`: the governing field of a map.

use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use serde::Serialize;
use swarmsteer_core::field::reach_fraction;
use swarmsteer_core::{
    Boundary, Field, FieldParams, FieldSolver, Grid2, Pde, Sampling, SolverKind, Target,
};
use swarmsteer_io::{
    FieldView, LoadOptions, RenderOptions, load_map, render_field, save_png, write_npy_f64,
};

use crate::cli::{BoundaryArg, FieldArgs, FieldOptions, MapArgs, PdeArg, SolverArg};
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

/// Stage timings of `field`, seconds.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct FieldTimings {
    /// Reading the map.
    pub load_s: f64,
    /// Preparing the map (rings, multigrid hierarchy).
    pub prepare_s: f64,
    /// Intrinsic distance.
    pub distance_s: f64,
    /// Solving for φ.
    pub solve_s: f64,
    /// Directions.
    pub gradient_s: f64,
    /// Writing arrays and the picture.
    pub write_s: f64,
    /// Everything.
    pub total_s: f64,
}

/// The JSON report of `field`.
#[derive(Debug, Clone, Serialize)]
pub struct FieldReport {
    /// Map path or built-in name.
    pub map: String,
    /// Map width in pixels.
    pub width: usize,
    /// Map height in pixels.
    pub height: usize,
    /// Pixels.
    pub nodes: usize,
    /// Free pixels.
    pub free_nodes: usize,
    /// Pixels solved for.
    pub unknowns: usize,
    /// Pixels with prescribed φ (boundary rings, target).
    pub fixed_nodes: usize,
    /// Target pixels.
    pub target_nodes: usize,
    /// Free pixels not connected to the target.
    pub unreachable_nodes: usize,
    /// Relative residual of the solve.
    pub residual: f64,
    /// Solver iterations.
    pub iterations: usize,
    /// Solver.
    pub solver: &'static str,
    /// Multigrid levels.
    pub levels: usize,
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
    /// Stage timings.
    pub timings: FieldTimings,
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
    let map = load_map(path, &opts)?;
    Grid2::new([map.width, map.height], &map.free)
        .map_err(|e| anyhow::anyhow!("map '{}': {e}", path.display()))
}

/// The field parameters given on the command line.
pub fn params(args: &FieldOptions) -> FieldParams {
    FieldParams {
        pde: match args.pde {
            PdeArg::Harmonic => Pde::Harmonic,
            PdeArg::Biharmonic => Pde::Biharmonic,
        },
        boundary: match args.boundary {
            BoundaryArg::Distance => Boundary::Distance,
            BoundaryArg::Constant => Boundary::Constant,
        },
        solver: match args.solver {
            SolverArg::Multigrid => SolverKind::Multigrid,
            SolverArg::Direct => SolverKind::Direct,
        },
        tolerance: args.tolerance,
        geodesic_guard_deg: args.geodesic_guard,
        ..FieldParams::default()
    }
}

/// Write the arrays and the picture of `field` into `out`; returns the paths.
pub fn write_outputs(
    field: &Field<2>,
    out: &OutputDir,
    render: &RenderOptions,
) -> Result<Vec<String>> {
    let [w, h] = field.grid().shape();
    let phi = field.phi_array();
    let dist = field.distance_array();
    let dir = field.direction_array();
    let flat: Vec<f64> = dir.iter().flatten().copied().collect();
    write_npy_f64(&out.file("phi.npy"), &[h, w], &phi)?;
    write_npy_f64(&out.file("distance.npy"), &[h, w], &dist)?;
    write_npy_f64(&out.file("direction.npy"), &[h, w, 2], &flat)?;
    let img = picture(field, &phi, &dir, render)?;
    save_png(&out.file("field.png"), &img)?;
    Ok(FIELD_FILES
        .iter()
        .map(|f| out.file(f).display().to_string())
        .collect())
}

/// The field picture of `field` (φ and directions as returned by its `*_array`
/// methods, passed in so that callers who already have them do not recompute).
pub fn picture(
    field: &Field<2>,
    phi: &[f64],
    dir: &[[f64; 2]],
    render: &RenderOptions,
) -> Result<swarmsteer_io::RgbImage> {
    let [w, h] = field.grid().shape();
    let free: Vec<bool> = field
        .grid()
        .layout()
        .unpad_array(field.grid().free_padded());
    let view = FieldView {
        width: w,
        height: h,
        free: &free,
        phi,
        direction: dir,
        target: field.target().position,
        target_radius: field.target().radius,
    };
    Ok(render_field(&view, render)?)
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
    load_s: f64,
) -> Result<(Field<2>, FieldReport)> {
    let t0 = Instant::now();
    let [width, height] = grid.shape();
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
    let outputs = write_outputs(&field, out, render)?;
    let write_s = tw.elapsed().as_secs_f64();
    let st = field.stats();
    let max_distance_px = field
        .distance_array()
        .into_iter()
        .filter(|d| d.is_finite())
        .fold(0.0, f64::max);
    let report = FieldReport {
        map: name.to_string(),
        width,
        height,
        nodes: st.nodes,
        free_nodes: st.free_nodes,
        unknowns: st.unknowns,
        fixed_nodes: st.fixed_nodes,
        target_nodes: st.target_nodes,
        unreachable_nodes: st.unreachable_nodes,
        residual: st.residual,
        iterations: st.iterations,
        solver: st.solver,
        levels: st.levels,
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
            prepare_s: st.timings.prepare_s,
            distance_s: st.timings.distance_s,
            solve_s: st.timings.solve_s,
            gradient_s: st.timings.gradient_s,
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
    // Check cheap things before reading the map or touching the output folder.
    params.validate()?;
    if !(args.target_radius.is_finite() && args.target_radius >= 0.0) {
        anyhow::bail!(
            "--target-radius must be a finite number ≥ 0, found {}",
            args.target_radius
        );
    }
    if all.streamlines == Some(0) {
        anyhow::bail!("--streamlines must be at least 1");
    }
    let grid = read_map(&all.map, &args.map_args)?;
    let load_s = t0.elapsed().as_secs_f64();
    // Fail on a bad target before creating any output.
    target
        .nodes(&grid)
        .map_err(|e| anyhow::anyhow!("map '{}': {e}", all.map.display()))?;
    let out = OutputDir::prepare(&all.out, &FIELD_FILES, all.force)?;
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
        load_s,
    )?;
    if report.unreachable_nodes > 0 {
        eprintln!(
            "warning: {} free pixels are not connected to the target; they are NaN in the outputs",
            report.unreachable_nodes
        );
    }
    if all.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_summary(&report);
    }
    Ok(())
}

/// A few human-readable lines about a field.
pub fn print_summary(r: &FieldReport) {
    println!(
        "{}: {}×{} pixels, {} free, {} solved for ({} {:?} / {:?}), residual {:.1e} after {} iterations",
        r.map,
        r.width,
        r.height,
        r.free_nodes,
        r.unknowns,
        r.solver,
        r.pde,
        r.boundary,
        r.residual,
        r.iterations
    );
    if let Some(s) = r.streamlines {
        println!(
            "streamlines: {} of {} reach the target ({:.1} %)",
            s.reached,
            s.traced,
            100.0 * s.fraction
        );
    }
    let t = r.timings;
    println!(
        "time: load {:.3} s, prepare {:.3} s, distance {:.3} s, solve {:.3} s, gradient {:.3} s, write {:.3} s, total {:.3} s",
        t.load_s, t.prepare_s, t.distance_s, t.solve_s, t.gradient_s, t.write_s, t.total_s
    );
    println!("wrote {}", r.outputs.join(", "));
}
