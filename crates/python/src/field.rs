//! `load_map` and `Field`: maps and governing fields as numpy arrays.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use swarmsteer_core::{Field, FieldParams, FieldSolver, Sampling, Target};
use swarmsteer_io::{LoadOptions, load_map as io_load_map};

use crate::convert::{self, json_to_py};
use crate::errors;

/// Read a map file (PNG, BMP, PGM/PPM, TIFF, or a CSV grid of 0/1) as a bool array
/// of shape (H, W), True = free space: a pixel is free when its 8-bit luma is above
/// `threshold` (with `invert`, when it is not); in a CSV grid 1 is free (0 with
/// `invert`).
///
/// Raises OSError (FileNotFoundError, IsADirectoryError) when the file cannot be read
/// and ValueError when it is not a map.
#[pyfunction]
#[pyo3(signature = (path, threshold = 128, invert = false))]
pub fn load_map<'py>(
    py: Python<'py>,
    path: PathBuf,
    threshold: u8,
    invert: bool,
) -> PyResult<Bound<'py, PyArray2<bool>>> {
    let opts = LoadOptions { threshold, invert };
    let map = py
        .detach(|| io_load_map(&path, &opts))
        .map_err(errors::io)?;
    let arr = Array2::from_shape_vec((map.height, map.width), map.free)
        .map_err(|e| errors::value(e.to_string()))?;
    Ok(arr.into_pyarray(py))
}

/// The governing field of a map for one target.
///
/// Field(map, target, target_radius=0.0, pde="biharmonic", boundary="distance",
///       solver="multigrid", geodesic_guard=None, tolerance=None, threshold=128,
///       invert=False)
///
/// `map` is a file path (read as `load_map(path, threshold, invert)` reads it) or a
/// bool array (H, W) with True = free; `target` is (x, y) in pixels (x = column,
/// y = row); every free pixel within `target_radius` of it is a target pixel. The
/// solve is the same as `swarmsteer field`'s, with the same defaults: the arrays are
/// bit for bit those of its `.npy` files. The map is prepared once: `retarget` solves
/// for another target on it without preparing again.
///
/// Raises ValueError for a bad map, target or parameter (the message names it),
/// OSError for a map file that cannot be read, RuntimeError for a failed solve.
#[pyclass(name = "Field", module = "swarmsteer", frozen)]
pub struct PyField {
    pub(crate) solver: Arc<FieldSolver<2>>,
    pub(crate) field: Arc<Field<2>>,
    name: String,
}

impl PyField {
    /// Solve for `target` on the prepared map, without the GIL.
    fn solve(
        py: Python<'_>,
        solver: Arc<FieldSolver<2>>,
        target: Target<2>,
        name: String,
    ) -> PyResult<Self> {
        let field = py
            .detach(|| solver.solve(&target))
            .map_err(|e| errors::core_on(&name, e))?;
        Ok(Self {
            solver,
            field: Arc::new(field),
            name,
        })
    }

    /// (width, height).
    fn shape(&self) -> (usize, usize) {
        let [w, h] = self.field.grid().shape();
        (w, h)
    }
}

/// Values at many points, NaN where there is none.
fn at_points<const K: usize>(
    py: Python<'_>,
    pts: &[[f64; 2]],
    f: impl Fn([f64; 2]) -> Option<[f64; K]> + Sync,
) -> Vec<f64> {
    py.detach(|| {
        pts.iter()
            .flat_map(|&p| f(p).unwrap_or([f64::NAN; K]))
            .collect()
    })
}

#[pymethods]
impl PyField {
    #[new]
    #[pyo3(signature = (map, target, target_radius = 0.0, pde = "biharmonic",
        boundary = "distance", solver = "multigrid", geodesic_guard = None,
        tolerance = None, threshold = 128, invert = false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        map: &Bound<'_, PyAny>,
        target: (f64, f64),
        target_radius: f64,
        pde: &str,
        boundary: &str,
        solver: &str,
        geodesic_guard: Option<f64>,
        tolerance: Option<f64>,
        threshold: u8,
        invert: bool,
    ) -> PyResult<Self> {
        let params = FieldParams {
            pde: convert::pde(pde)?,
            boundary: convert::boundary(boundary)?,
            solver: convert::solver(solver)?,
            tolerance,
            geodesic_guard_deg: geodesic_guard,
            ..FieldParams::default()
        };
        params.validate().map_err(errors::core)?;
        let target = Target {
            position: convert::pair(target, "target")?,
            radius: target_radius,
        };
        let map = convert::map_arg(map, threshold, invert)?;
        let grid = map.grid()?;
        // A bad target fails before the map is prepared, as on the command line.
        target
            .nodes(&grid)
            .map_err(|e| errors::core_on(&map.name, e))?;
        let prepared = py
            .detach(|| FieldSolver::new(grid, params))
            .map_err(|e| errors::core_on(&map.name, e))?;
        Self::solve(py, Arc::new(prepared), target, map.name)
    }

    /// The field of another target on the same prepared map (the fast path: no
    /// preparation, only the distance and the solve). `target_radius=None` keeps this
    /// field's radius. With `warm=True` the solve starts from this field and stops at
    /// the map's `retarget_tolerance` (default 1e-6), as the live viewer and
    /// `swarmsteer control` do: two to three times faster, directions within about
    /// 1e-3 rad of a full solve on average; otherwise it is a full solve, bit for bit
    /// a new `Field`'s. Returns a new Field; this one is unchanged.
    #[pyo3(signature = (target, target_radius = None, warm = false))]
    fn retarget(
        &self,
        py: Python<'_>,
        target: (f64, f64),
        target_radius: Option<f64>,
        warm: bool,
    ) -> PyResult<Self> {
        let target = Target {
            position: convert::pair(target, "target")?,
            radius: target_radius.unwrap_or(self.field.target().radius),
        };
        if !warm {
            return Self::solve(py, Arc::clone(&self.solver), target, self.name.clone());
        }
        let field = py
            .detach(|| self.solver.retarget(&self.field, &target))
            .map_err(|e| errors::core_on(&self.name, e))?;
        Ok(Self {
            solver: Arc::clone(&self.solver),
            field: Arc::new(field),
            name: self.name.clone(),
        })
    }

    /// φ, float64 (H, W): NaN on obstacles and on pixels not connected to the
    /// target (a new array on every access).
    #[getter]
    fn phi<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (w, h) = self.shape();
        let v = py.detach(|| self.field.phi_array());
        let a = Array2::from_shape_vec((h, w), v).map_err(|e| errors::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// The intrinsic distance δ to the target in pixels, float64 (H, W): NaN on
    /// obstacles and on pixels not connected to the target.
    #[getter]
    fn distance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (w, h) = self.shape();
        let v = py.detach(|| self.field.distance_array());
        let a = Array2::from_shape_vec((h, w), v).map_err(|e| errors::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// The governing direction −∇φ/‖∇φ‖, float64 (H, W, 2) as (ux, uy), x right,
    /// y down: (0, 0) on target pixels, NaN on obstacles.
    #[getter]
    fn direction<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<f64>>> {
        let (w, h) = self.shape();
        let v: Vec<f64> =
            py.detach(|| self.field.direction_array().into_iter().flatten().collect());
        let a = Array3::from_shape_vec((h, w, 2), v).map_err(|e| errors::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// Facts about the solve, as in `swarmsteer field --json`: nodes, free_nodes,
    /// unknowns, fixed_nodes, target_nodes, unreachable_nodes, residual, iterations,
    /// solver, levels, tolerance, converged, timings (prepare_s, distance_s, solve_s,
    /// gradient_s), map, width, height, pde, boundary, geodesic_guard_deg, target,
    /// target_radius, max_distance_px.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (w, h) = self.shape();
        let params = self.solver.params();
        let target = self.field.target();
        let max_distance_px = py.detach(|| {
            self.field
                .distance_array()
                .into_iter()
                .filter(|d| d.is_finite())
                .fold(0.0, f64::max)
        });
        let mut v =
            serde_json::to_value(self.field.stats()).map_err(|e| errors::value(e.to_string()))?;
        if let serde_json::Value::Object(m) = &mut v {
            let extra = serde_json::json!({
                "map": self.name,
                "width": w,
                "height": h,
                "pde": params.pde,
                "boundary": params.boundary,
                "geodesic_guard_deg": params.geodesic_guard_deg,
                "target": target.position,
                "target_radius": target.radius,
                "max_distance_px": max_distance_px,
            });
            if let serde_json::Value::Object(e) = extra {
                m.extend(e);
            }
        }
        json_to_py(py, &v)
    }

    /// The target (x, y).
    #[getter]
    fn target(&self) -> (f64, f64) {
        let p = self.field.target().position;
        (p[0], p[1])
    }

    /// The target radius, pixels.
    #[getter]
    fn target_radius(&self) -> f64 {
        self.field.target().radius
    }

    /// The map as a bool array (H, W), True = free.
    #[getter]
    fn free<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<bool>>> {
        let (w, h) = self.shape();
        let grid = self.field.grid();
        let v = grid.layout().unpad_array(grid.free_padded());
        let a = Array2::from_shape_vec((h, w), v).map_err(|e| errors::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// (H, W), as numpy shapes go.
    #[getter(shape)]
    fn np_shape(&self) -> (usize, usize) {
        let (w, h) = self.shape();
        (h, w)
    }

    /// The governing direction at each of `points` ((N, 2) x, y; bilinear between
    /// pixels, never across a wall) as an (N, 2) array of unit vectors: (0, 0) on
    /// target pixels, NaN at points not in the free space connected to the target.
    fn sample<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let pts = convert::points(points, "points")?;
        let n = pts.len();
        let v = at_points(py, &pts, |p| self.field.sample(p, Sampling::Bilinear));
        let a = Array2::from_shape_vec((n, 2), v).map_err(|e| errors::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// The remaining intrinsic distance (pixels) from each of `points` ((N, 2) x, y)
    /// to the target, interpolated bilinearly, as an (N,) array: NaN at points not in
    /// the free space connected to the target.
    fn distance_at<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let pts = convert::points(points, "points")?;
        let v = at_points(py, &pts, |p| self.field.distance_at_point(p).map(|d| [d]));
        Ok(Array1::from_vec(v).into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        let (w, h) = self.shape();
        let t = self.field.target();
        format!(
            "Field(map='{}', {w}×{h}, target=({}, {}), target_radius={}, pde='{}')",
            self.name,
            t.position[0],
            t.position[1],
            t.radius,
            match self.solver.params().pde {
                swarmsteer_core::Pde::Harmonic => "harmonic",
                swarmsteer_core::Pde::Biharmonic => "biharmonic",
            }
        )
    }
}
