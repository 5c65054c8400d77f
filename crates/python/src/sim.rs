//! `Simulation`: a swarm moved step by step on a field, as `swarmsteer run` moves it.

use std::sync::{Arc, Mutex, MutexGuard};

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use swarmsteer_core::Field;
use swarmsteer_core::motion::{Arrival, Preset, RobotModel};
use swarmsteer_core::sim::{RobotState, SimParams, Swarm, advance};
use swarmsteer_core::steer::snap;

use crate::convert;
use crate::errors;
use crate::field::PyField;

/// The robot model of `robots`: None (ideal robots), a preset name, or a dict with
/// the keys of a scenario's `[robots]` section. A preset also brings its noise.
pub fn robot_model(robots: Option<&Bound<'_, PyAny>>) -> PyResult<(RobotModel, Option<f64>)> {
    let Some(r) = robots else {
        return Ok((RobotModel::default(), None));
    };
    if let Ok(name) = r.extract::<String>() {
        let p = Preset::named(&name).map_err(errors::core)?;
        return Ok((p.robots, Some(p.noise)));
    }
    let v = convert::py_to_json(r, "robots")?;
    let model: RobotModel =
        serde_json::from_value(v).map_err(|e| errors::value(format!("robots: {e}")))?;
    Ok((model, None))
}

/// The moving part of a simulation.
struct State {
    swarm: Swarm<2>,
    step: usize,
}

/// A swarm of robots on a field, moved one common direction at a time.
///
/// Simulation(field, positions, speed=1.0, noise=None, seed=0, motion="slide",
///            arrival="absorb", directions=None, robots=None)
///
/// `positions` is an (N, 2) array of x, y in free space; robots not connected to the
/// target are left out (`unreachable`). `motion` is "slide" (continuous, sliding
/// along walls) or "grid" (one cell per step, blocked moves stay put; robots start on
/// their nearest cell); `arrival` "absorb" (arrived robots stay) or "continue";
/// `directions` N limits the actuator to the angles 2πk/N; `robots` is a preset
/// name ("ideal", "paper-rig": its noise applies unless `noise` is given) or a dict
/// like a scenario's `[robots]` section (`speed_cv`, `stick_wall`, `stick_anywhere`,
/// `response`). Every step is the simulation's own (`swarmsteer run` moves robots the
/// same way), and noise comes from `seed`, the step and the robot only: the same
/// inputs give the same positions.
#[pyclass(name = "Simulation", module = "swarmsteer", frozen)]
pub struct PySimulation {
    field: Arc<Field<2>>,
    field_obj: Py<PyField>,
    params: SimParams,
    allowed: Vec<[f64; 2]>,
    state: Mutex<State>,
}

impl PySimulation {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// One value per robot.
    fn per_robot<T>(&self, f: impl Fn(&[f64; 2], RobotState) -> T) -> Vec<T> {
        let s = self.lock();
        s.swarm
            .positions
            .iter()
            .zip(&s.swarm.states)
            .map(|(p, st)| f(p, *st))
            .collect()
    }
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (field, positions, speed = 1.0, noise = None, seed = 0,
        motion = "slide", arrival = "absorb", directions = None, robots = None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        field: Bound<'_, PyField>,
        positions: &Bound<'_, PyAny>,
        speed: f64,
        noise: Option<f64>,
        seed: u64,
        motion: &str,
        arrival: &str,
        directions: Option<usize>,
        robots: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let (model, preset_noise) = robot_model(robots)?;
        let params = SimParams {
            speed,
            noise: noise.or(preset_noise).unwrap_or(0.0),
            seed,
            arrival: convert::arrival(arrival)?,
            directions,
            robots: model,
            motion: convert::motion(motion)?,
            ..SimParams::default()
        };
        params.validate().map_err(errors::core)?;
        let pts = convert::points(positions, "positions")?;
        let f = Arc::clone(&field.get().field);
        let swarm = py
            .detach(|| {
                let mut swarm = Swarm::new(&f, pts)?;
                swarm.start(&f, &params);
                Ok(swarm)
            })
            .map_err(errors::core)?;
        Ok(Self {
            allowed: params.allowed(),
            field: f,
            field_obj: field.unbind(),
            params,
            state: Mutex::new(State { swarm, step: 0 }),
        })
    }

    /// Move every active robot one step under the common `direction` (ux, uy):
    /// normalised to a unit vector ((0, 0) holds) and, with `directions`, snapped to
    /// the nearest allowed one. Returns the number of robots arrived (absorb) or
    /// inside the target (continue) after the step.
    fn step(&self, py: Python<'_>, direction: Vec<f64>) -> PyResult<usize> {
        let [ux, uy] = <[f64; 2]>::try_from(direction.as_slice()).map_err(|_| {
            errors::value(format!(
                "direction must be a pair (ux, uy), found {} numbers",
                direction.len()
            ))
        })?;
        let u = convert::pair((ux, uy), "direction")?;
        let norm = u[0].hypot(u[1]);
        let u = if norm > 0.0 {
            snap([u[0] / norm, u[1] / norm], &self.allowed)
        } else {
            [0.0, 0.0]
        };
        let mut s = self.lock();
        let state = &mut *s;
        let reached =
            py.detach(|| advance(&self.field, &mut state.swarm, u, state.step, &self.params));
        state.step += 1;
        Ok(reached)
    }

    /// Robot positions, float64 (N, 2) as x, y (a copy).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: Vec<f64> = self.per_robot(|p, _| *p).into_iter().flatten().collect();
        let n = flat.len() / 2;
        let a = Array2::from_shape_vec((n, 2), flat).map_err(|e| errors::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// Which robots have arrived and been absorbed, bool (N,) (always False under
    /// continue arrival: see `in_target`).
    #[getter]
    fn arrived<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v = self.per_robot(|_, s| s == RobotState::Arrived);
        Array1::from_vec(v).into_pyarray(py)
    }

    /// Which robots are stuck to the substrate for good, bool (N,).
    #[getter]
    fn stuck<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v = self.per_robot(|_, s| s == RobotState::Stuck);
        Array1::from_vec(v).into_pyarray(py)
    }

    /// Which robots are not connected to the target (left out), bool (N,).
    #[getter]
    fn unreachable<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v = self.per_robot(|_, s| s == RobotState::Unreachable);
        Array1::from_vec(v).into_pyarray(py)
    }

    /// Which robots are inside the target now, bool (N,).
    #[getter]
    fn in_target<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        let v = self.per_robot(|p, s| s != RobotState::Unreachable && self.field.has_arrived(*p));
        Array1::from_vec(v).into_pyarray(py)
    }

    /// Each robot's remaining intrinsic distance to the target, pixels, float64 (N,):
    /// 0 once arrived (absorb), NaN when not connected to the target.
    #[getter]
    fn remaining<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let v = self.per_robot(|p, s| match s {
            RobotState::Arrived => 0.0,
            RobotState::Unreachable => f64::NAN,
            _ => self.field.distance_at_point(*p).unwrap_or(f64::NAN),
        });
        Array1::from_vec(v).into_pyarray(py)
    }

    /// Steps taken so far.
    #[getter]
    fn steps(&self) -> usize {
        self.lock().step
    }

    /// Whether every robot taking part has arrived (absorb) or is inside the target
    /// at once (continue); robots stuck for good count as done under absorb.
    #[getter]
    fn done(&self) -> bool {
        let s = self.lock();
        let mut it = s.swarm.positions.iter().zip(&s.swarm.states);
        match self.params.arrival {
            Arrival::Absorb => !s.swarm.states.contains(&RobotState::Active),
            Arrival::Continue => {
                it.all(|(p, st)| *st == RobotState::Unreachable || self.field.has_arrived(*p))
            }
        }
    }

    /// The directions the actuator can produce, float64 (K, 2): row k is the angle
    /// 2πk/K (empty when any direction is allowed).
    #[getter]
    fn allowed<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let flat: Vec<f64> = self.allowed.iter().flatten().copied().collect();
        let a = Array2::from_shape_vec((self.allowed.len(), 2), flat)
            .map_err(|e| errors::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// The field the robots move on.
    #[getter]
    fn field(&self, py: Python<'_>) -> Py<PyField> {
        self.field_obj.clone_ref(py)
    }

    /// The swarm as an image, uint8 (H, W, 2): channel 0 is 255 on free pixels and 0
    /// on obstacles, channel 1 the number of robots (not left out) whose nearest pixel
    /// it is, clipped at 255.
    fn image<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let grid = self.field.grid();
        let [w, h] = grid.shape();
        let s = self.lock();
        let img = py.detach(|| {
            let free = grid.layout().unpad_array(grid.free_padded());
            let mut img = vec![0u8; w * h * 2];
            for (i, f) in free.iter().enumerate() {
                img[2 * i] = if *f { 255 } else { 0 };
            }
            for (p, st) in s.swarm.positions.iter().zip(&s.swarm.states) {
                if *st == RobotState::Unreachable {
                    continue;
                }
                if let Some([x, y]) = grid.nearest_node(*p) {
                    let c = &mut img[2 * (y as usize * w + x as usize) + 1];
                    *c = c.saturating_add(1);
                }
            }
            img
        });
        drop(s);
        let a = Array3::from_shape_vec((h, w, 2), img).map_err(|e| errors::value(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    fn __len__(&self) -> usize {
        self.lock().swarm.positions.len()
    }
}
