//! `Controller`: the closed loop of `swarmsteer control`, one call per observation.

use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

use pyo3::prelude::*;
use swarmsteer_core::control::{Answer, Controller};
use swarmsteer_core::sim::SimParams;
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_core::{FieldParams, FieldSolver, Target};

use crate::convert::{self, json_to_py};
use crate::errors;

/// The controller and the target it steers to.
struct State {
    controller: Controller<2>,
    target: Option<[f64; 2]>,
}

/// A closed-loop controller: observed robot positions in, one common direction out.
///
/// Controller(map, target, target_radius=10.0, policy=None, directions=None,
///            motion="slide", arrival="absorb", seed=0, speed=1.0, budget_ms=None,
///            pde="biharmonic", boundary="distance", solver="multigrid",
///            geodesic_guard=None, threshold=128, invert=False)
///
/// The same controller as `swarmsteer control`: `map` (a path or a bool array
/// (H, W), True = free) is prepared once and the field of `target` solved; `policy`
/// is one of `swarmsteer.POLICIES` (None: "gather" under grid motion, else
/// "critical"). The policy decides on a planning thread of its own; with `budget_ms`
/// an answer waits at most that long (then the farthest robot's direction under
/// slide motion, or hold under grid motion, until the policy has caught up); with
/// `budget_ms=None` (default) every answer is the policy's own and the same
/// observations give the same answers.
#[pyclass(name = "Controller", module = "swarmsteer", frozen)]
pub struct PyController {
    state: Mutex<State>,
}

impl PyController {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Answer `positions`, without the GIL.
    fn answer_inner(&self, py: Python<'_>, positions: &Bound<'_, PyAny>) -> PyResult<Answer<2>> {
        let pts = convert::points(positions, "positions")?;
        let mut s = self.lock();
        let state = &mut *s;
        let target = state.target;
        py.detach(|| state.controller.answer(&pts, target))
            .map_err(errors::core)
    }
}

#[pymethods]
impl PyController {
    #[new]
    #[pyo3(signature = (map, target, target_radius = 10.0, policy = None, directions = None,
        motion = "slide", arrival = "absorb", seed = 0, speed = 1.0, budget_ms = None,
        pde = "biharmonic", boundary = "distance", solver = "multigrid",
        geodesic_guard = None, threshold = 128, invert = false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        map: &Bound<'_, PyAny>,
        target: (f64, f64),
        target_radius: f64,
        policy: Option<&str>,
        directions: Option<usize>,
        motion: &str,
        arrival: &str,
        seed: u64,
        speed: f64,
        budget_ms: Option<f64>,
        pde: &str,
        boundary: &str,
        solver: &str,
        geodesic_guard: Option<f64>,
        threshold: u8,
        invert: bool,
    ) -> PyResult<Self> {
        let params = FieldParams {
            pde: convert::pde(pde)?,
            boundary: convert::boundary(boundary)?,
            solver: convert::solver(solver)?,
            geodesic_guard_deg: geodesic_guard,
            ..FieldParams::default()
        };
        params.validate().map_err(errors::core)?;
        let motion = convert::motion(motion)?;
        let spec = match policy {
            Some(name) => PolicySpec::from_name(name).map_err(errors::core)?,
            None => PolicySpec::default_for(motion),
        };
        let sim = SimParams {
            speed,
            arrival: convert::arrival(arrival)?,
            directions,
            seed,
            motion,
            ..SimParams::default()
        };
        sim.validate().map_err(errors::core)?;
        let budget = match budget_ms {
            None => None,
            Some(b) if b.is_finite() && b > 0.0 => Some(Duration::from_secs_f64(b / 1e3)),
            Some(b) => {
                return Err(errors::value(format!(
                    "budget_ms must be a positive number of milliseconds (None: wait for \
                     every decision), found {b}"
                )));
            }
        };
        let target = Target {
            position: convert::pair(target, "target")?,
            radius: target_radius,
        };
        let map = convert::map_arg(map, threshold, invert)?;
        let grid = map.grid()?;
        target
            .nodes(&grid)
            .map_err(|e| errors::core_on(&map.name, e))?;
        let policy = spec.build::<2>().map_err(errors::core)?;
        let controller = py
            .detach(|| {
                let solver = FieldSolver::new(grid, params)?;
                Controller::new(solver, target, policy, sim, budget)
            })
            .map_err(|e| errors::core_on(&map.name, e))?;
        Ok(Self {
            state: Mutex::new(State {
                controller,
                target: None,
            }),
        })
    }

    /// The direction (ux, uy) to apply now for the robots observed at `positions`
    /// ((N, 2) x, y, in the same order every time): a unit vector, or (0, 0) to hold.
    /// Positions outside the map, in walls or cut off from the target are left out.
    fn step(&self, py: Python<'_>, positions: &Bound<'_, PyAny>) -> PyResult<(f64, f64)> {
        let a = self.answer_inner(py, positions)?;
        Ok((a.direction[0], a.direction[1]))
    }

    /// Like `step`, with everything `swarmsteer control` answers: a dict with `step`,
    /// `angle_rad`, `ux`, `uy`, `source` ("policy", "fallback" or "hold"), `ignored`,
    /// `arrived` and `replanned`.
    fn answer<'py>(
        &self,
        py: Python<'py>,
        positions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let a = self.answer_inner(py, positions)?;
        let [ux, uy] = a.direction;
        let v = serde_json::json!({
            "step": a.step,
            "angle_rad": uy.atan2(ux),
            "ux": ux,
            "uy": uy,
            "source": a.source,
            "ignored": a.ignored,
            "arrived": a.arrived,
            "replanned": a.replanned,
        });
        json_to_py(py, &v)
    }

    /// Move the target to (x, y) (same radius): its field is solved on the prepared
    /// map, and until it is ready the answer is to hold. Raises ValueError for a
    /// target outside the map or in a wall.
    fn set_target(&self, target: (f64, f64)) -> PyResult<()> {
        let p = convert::pair(target, "target")?;
        let mut s = self.lock();
        let t = Target {
            position: p,
            radius: s.controller.field().target().radius,
        };
        t.nodes(s.controller.field().grid()).map_err(errors::core)?;
        s.target = Some(p);
        Ok(())
    }

    /// The target (x, y) steered to.
    #[getter]
    fn target(&self) -> (f64, f64) {
        let s = self.lock();
        let p = s.target.unwrap_or(s.controller.field().target().position);
        (p[0], p[1])
    }

    /// Fields solved so far (the first one included).
    #[getter]
    fn solves(&self) -> usize {
        self.lock().controller.solves()
    }
}
