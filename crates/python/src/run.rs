//! `run` and `coils`: `swarmsteer run` and `swarmsteer coils` as functions, through the
//! library's own scenario, report and coil code.

use std::path::{Path, PathBuf};

use numpy::{PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use swarmsteer_core::actuation::{Actuator, ActuatorParams, TimeContext};
use swarmsteer_core::error::DEFAULT_MEMORY_LIMIT;
use swarmsteer_core::sim::TrialDriver;
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_io::report::{self, coil_plan, load_coil_config};
use swarmsteer_io::scenario::{self, Scenario};
use swarmsteer_io::{IoError, ScenarioFormat, check_plan, read_plan};

use crate::convert::{self, json_to_py, py_to_json};
use crate::errors;

/// Whether `obj` is a path (str or os.PathLike).
fn is_path(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    Ok(obj.is_instance_of::<PyString>() || obj.hasattr("__fspath__")?)
}

/// A scenario from a path or from a dict in the interchange JSON (whose relative map
/// path is taken from the working directory).
fn scenario_arg(obj: &Bound<'_, PyAny>) -> PyResult<Scenario> {
    if is_path(obj)? {
        let path: PathBuf = obj.extract()?;
        return obj
            .py()
            .detach(|| scenario::load(&path))
            .map_err(errors::io);
    }
    if !obj.is_instance_of::<PyDict>() {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "scenario must be a file path or a dict in the interchange JSON, not {}",
            obj.get_type().name()?
        )));
    }
    let text = py_to_json(obj, "scenario")?.to_string();
    scenario::parse(&text, ScenarioFormat::Json, Path::new("<dict>")).map_err(errors::io)
}

/// Simulate a scenario as `swarmsteer run` does and return its report.
///
/// run(scenario, policy=None, noise=None, seed=None, trials=None, preset=None)
///
/// `scenario` is a scenario file (JSON or TOML) or a dict in the interchange JSON
/// (a relative map path is then taken from the working directory). The arguments
/// override the scenario as the flags of `swarmsteer run` do: `policy` one of
/// `swarmsteer.POLICIES` (None: the scenario's policy, else the motion model's
/// default), `preset` a robot model of `swarmsteer.PRESETS` (its Brownian σ replaces
/// the scenario's noise; `noise` overrides it in turn). Returns `report.json` as a
/// dict — the same numbers as `swarmsteer run --json` for the same scenario and seed
/// (wall-clock times aside) — or, with `trials=N`, the `trials.json` summary of N
/// seeded trials run in parallel. A plan the scenario's `[actuator]` cannot play
/// keeps its report, with the reason under `"coils_error"`, and warns.
///
/// The GIL is released while the field is solved and the swarm moves, and the
/// function keeps nothing between calls, so it is safe from many threads and
/// processes at once (e.g. mapped over a Dask cluster).
#[pyfunction]
#[pyo3(signature = (scenario, policy = None, noise = None, seed = None, trials = None, preset = None))]
pub fn run<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    policy: Option<&str>,
    noise: Option<f64>,
    seed: Option<u64>,
    trials: Option<usize>,
    preset: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut sc = scenario_arg(scenario)?;
    if let Some(name) = preset {
        sc.apply_preset(name).map_err(errors::io)?;
    }
    if let Some(n) = noise {
        sc.sim.noise = n;
    }
    if let Some(s) = seed {
        sc.sim.seed = s;
    }
    sc.sim.validate().map_err(errors::core)?;
    let own = sc.policy();
    let spec = match policy {
        Some(name) if name != own.name() => PolicySpec::from_name(name).map_err(errors::core)?,
        _ => own,
    };
    let limit = DEFAULT_MEMORY_LIMIT;
    let parallel = trials.map_or(1, |n| rayon_threads().min(n.max(1)));
    sc.check_memory(parallel, limit).map_err(errors::io)?;
    if let Some(n) = trials {
        sc.check_trials_memory(n, limit).map_err(errors::io)?;
    }
    let (value, coils_error) = py.detach(|| -> PyResult<(serde_json::Value, Option<String>)> {
        let prep = scenario::prepare(sc, limit).map_err(errors::io)?;
        let driver = TrialDriver::Policy(&spec);
        if let Some(n) = trials {
            let series = report::trials(&prep, driver, n, &|| {}).map_err(errors::core)?;
            return Ok((to_json(&series.report)?, None));
        }
        let mut r = report::run(&prep, &prep.sim, driver, |_, _, _| {}).map_err(errors::core)?;
        let coils_error = r.attach_coils(&prep, limit).err().map(|e| e.to_string());
        r.report.coils_error.clone_from(&coils_error);
        Ok((to_json(&r.report)?, coils_error))
    })?;
    if let Some(e) = coils_error {
        let warning = py.get_type::<pyo3::exceptions::PyUserWarning>();
        PyErr::warn(
            py,
            &warning,
            &std::ffi::CString::new(format!("the plan cannot be played on the rig: {e}"))
                .unwrap_or_default(),
            1,
        )?;
    }
    json_to_py(py, &value)
}

/// The worker threads a series of trials runs on.
fn rayon_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn to_json(v: &impl serde::Serialize) -> PyResult<serde_json::Value> {
    serde_json::to_value(v).map_err(|e| errors::value(e.to_string()))
}

/// A coil configuration: None (the default rig), a TOML path, or a dict of its keys.
fn config_arg(config: Option<&Bound<'_, PyAny>>) -> PyResult<(ActuatorParams, String)> {
    let Some(obj) = config else {
        return Ok((ActuatorParams::default(), "the default actuator".into()));
    };
    if is_path(obj)? {
        let path: PathBuf = obj.extract()?;
        let params = load_coil_config(&path).map_err(errors::io)?;
        return Ok((params, format!("coil configuration '{}'", path.display())));
    }
    let text = py_to_json(obj, "config")?.to_string();
    let params = serde_path_to_error::deserialize(&mut serde_json::Deserializer::from_str(&text))
        .map_err(|e| {
        errors::io(IoError::CoilConfig {
            path: "<dict>".into(),
            reason: format!("key '{}': {}", e.path(), e.inner()),
        })
    })?;
    Ok((params, "coil configuration '<dict>'".into()))
}

/// Turn a plan into the coil commands a rig plays, as `swarmsteer coils` does.
///
/// coils(plan, config=None) -> numpy.ndarray (T', 7)
///
/// `plan` is a `plan.csv` path or a (T, 2) array of unit directions ux, uy (a row
/// 0, 0 = no field); `config` is None (the default rig: 3 mT, 0.1 mT steps), a coil
/// configuration TOML path, or a dict of the same keys. Returns one row per sample:
/// t_s, bx_mT, by_mT, bz_mT, ix_A, iy_A, iz_A — the columns of `coils.csv`. A plan
/// beyond the rig's limits raises ValueError naming the step and the axis.
#[pyfunction]
#[pyo3(signature = (plan, config = None))]
pub fn coils<'py>(
    py: Python<'py>,
    plan: &Bound<'py, PyAny>,
    config: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (directions, source) = if is_path(plan)? {
        let path: PathBuf = plan.extract()?;
        let p = py.detach(|| read_plan(&path)).map_err(errors::io)?;
        (p, format!("plan '{}'", path.display()))
    } else {
        let p = convert::points(plan, "plan")?;
        check_plan(&p, Path::new("<array>")).map_err(errors::io)?;
        (p, "plan '<array>'".to_string())
    };
    let (params, where_) = config_arg(config)?;
    let actuator = Actuator::new(&params, TimeContext::default())
        .map_err(|e| errors::value(format!("{where_}: {e}")))?;
    let source = format!("{source} on {where_}");
    let table = py.detach(|| -> Result<Vec<f64>, IoError> {
        let c = coil_plan(&actuator, &directions, &source, DEFAULT_MEMORY_LIMIT)?;
        Ok(c.samples
            .iter()
            .flat_map(|s| {
                [
                    s.t_s, s.b_mt[0], s.b_mt[1], s.b_mt[2], s.i_a[0], s.i_a[1], s.i_a[2],
                ]
            })
            .collect())
    });
    let table = table.map_err(errors::io)?;
    let rows = table.len() / 7;
    numpy::PyArray1::from_vec(py, table).reshape([rows, 7])
}
