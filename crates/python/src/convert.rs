//! Python values to library values and back: maps, points, option names, JSON.

use std::path::PathBuf;

use numpy::{PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyString;
use swarmsteer_core::motion::{Arrival, Motion};
use swarmsteer_core::{Boundary, Grid2, Pde, SolverKind};
use swarmsteer_io::{LoadOptions, MapImage, load_map};

use crate::errors;

/// A map given as a file path or as a bool array (H, W), True = free.
pub struct MapArg {
    /// The path, or `<array>`, for messages.
    pub name: String,
    /// The mask.
    pub map: MapImage,
}

impl MapArg {
    /// The grid of the map; errors name the map.
    pub fn grid(&self) -> PyResult<Grid2> {
        Grid2::new([self.map.width, self.map.height], &self.map.free)
            .map_err(|e| errors::core_on(&self.name, e))
    }
}

/// Read `map`: a path (str or os.PathLike) is loaded with `threshold` and `invert`,
/// anything else must be a two-dimensional bool array.
pub fn map_arg(map: &Bound<'_, PyAny>, threshold: u8, invert: bool) -> PyResult<MapArg> {
    let py = map.py();
    if map.is_instance_of::<PyString>() || map.hasattr("__fspath__")? {
        let path: PathBuf = map.extract()?;
        let opts = LoadOptions { threshold, invert };
        let loaded = py.detach(|| load_map(&path, &opts)).map_err(errors::io)?;
        return Ok(MapArg {
            name: path.display().to_string(),
            map: loaded,
        });
    }
    let np = py.import("numpy")?;
    if !map.is_instance(&np.getattr("ndarray")?)? && !map.hasattr("__array__")? {
        return Err(PyTypeError::new_err(format!(
            "map must be a file path or a bool array (H, W) with True = free, not {}",
            map.get_type().name()?
        )));
    }
    let arr = np.call_method1("asarray", (map,))?;
    let dtype: String = arr.getattr("dtype")?.str()?.extract()?;
    if dtype != "bool" {
        return Err(errors::value(format!(
            "a map array must be of dtype bool (True = free), found {dtype}; \
             e.g. `image > 128` makes one"
        )));
    }
    let arr = np.call_method1("ascontiguousarray", (arr,))?;
    let arr = arr.cast_into::<PyArrayDyn<bool>>()?;
    let shape = arr.shape().to_vec();
    if shape.len() != 2 {
        return Err(errors::value(format!(
            "a map array must have two dimensions (H, W), found shape {shape:?}"
        )));
    }
    let free = arr.readonly().as_slice()?.to_vec();
    Ok(MapArg {
        name: "<array>".to_string(),
        map: MapImage {
            width: shape[1],
            height: shape[0],
            free,
        },
    })
}

/// `points` as an (N, 2) array of x, y (anything `numpy.asarray` takes).
pub fn points(points: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<[f64; 2]>> {
    let np = points.py().import("numpy")?;
    let arr = np
        .call_method1("ascontiguousarray", (points, "float64"))
        .map_err(|e| {
            errors::value(format!(
                "{what} must be an (N, 2) array of x, y: {}",
                e.value(points.py())
            ))
        })?;
    let arr = arr.cast_into::<PyArrayDyn<f64>>()?;
    let shape = arr.shape().to_vec();
    if shape.len() != 2 || shape[1] != 2 {
        return Err(errors::value(format!(
            "{what} must be an (N, 2) array of x, y, found shape {shape:?}"
        )));
    }
    let flat = arr.readonly().as_slice()?.to_vec();
    Ok(flat.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// A pair of finite numbers.
pub fn pair(v: (f64, f64), what: &str) -> PyResult<[f64; 2]> {
    if v.0.is_finite() && v.1.is_finite() {
        Ok([v.0, v.1])
    } else {
        Err(errors::value(format!(
            "{what} must be a pair of finite numbers, found ({}, {})",
            v.0, v.1
        )))
    }
}

/// One of `names`, or a `ValueError` listing them.
fn choice<T: Copy>(what: &str, given: &str, names: &[(&str, T)]) -> PyResult<T> {
    names
        .iter()
        .find(|(n, _)| *n == given)
        .map(|(_, v)| *v)
        .ok_or_else(|| {
            let known: Vec<&str> = names.iter().map(|(n, _)| *n).collect();
            errors::value(format!(
                "unknown {what} '{given}' (known: {})",
                known.join(", ")
            ))
        })
}

/// `"harmonic"` or `"biharmonic"`.
pub fn pde(s: &str) -> PyResult<Pde> {
    choice(
        "pde",
        s,
        &[("harmonic", Pde::Harmonic), ("biharmonic", Pde::Biharmonic)],
    )
}

/// `"distance"` or `"constant"`.
pub fn boundary(s: &str) -> PyResult<Boundary> {
    choice(
        "boundary",
        s,
        &[
            ("distance", Boundary::Distance),
            ("constant", Boundary::Constant),
        ],
    )
}

/// `"multigrid"` or `"direct"`.
pub fn solver(s: &str) -> PyResult<SolverKind> {
    choice(
        "solver",
        s,
        &[
            ("multigrid", SolverKind::Multigrid),
            ("direct", SolverKind::Direct),
        ],
    )
}

/// `"slide"` or `"grid"`.
pub fn motion(s: &str) -> PyResult<Motion> {
    choice(
        "motion",
        s,
        &[("slide", Motion::Slide), ("grid", Motion::Grid)],
    )
}

/// `"absorb"` or `"continue"`.
pub fn arrival(s: &str) -> PyResult<Arrival> {
    choice(
        "arrival",
        s,
        &[("absorb", Arrival::Absorb), ("continue", Arrival::Continue)],
    )
}

/// A JSON value as the Python object `json.loads` makes of it.
pub fn json_to_py<'py>(py: Python<'py>, v: &serde_json::Value) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (v.to_string(),))
}

/// A Python object (a dict of plain values) as JSON, through `json.dumps`.
pub fn py_to_json(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<serde_json::Value> {
    let text: String = obj
        .py()
        .import("json")?
        .call_method1("dumps", (obj,))
        .map_err(|e| {
            errors::value(format!(
                "{what} must be a dict of plain values: {}",
                e.value(obj.py())
            ))
        })?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| errors::value(format!("{what}: {e}")))
}
