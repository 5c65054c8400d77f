//! `GatherBatch`: the native core of `swarmsteer/Gather-v0` and its vector form —
//! many episodes ([`Episode`]) stepped, measured and observed in one call.

use std::sync::{Arc, Mutex, MutexGuard};

use numpy::{PyArray1, PyArray2, PyArray3, PyArrayDyn, PyArrayMethods};
use pyo3::prelude::*;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;
use swarmsteer_core::Field;
use swarmsteer_core::sim::{Episode, Progress, RobotState, SimParams};
use swarmsteer_io::{
    AnimationOptions, IoError, RenderOptions, RgbImage, RobotMark, SwarmFrame, SwarmPainter,
    field_picture,
};

use crate::convert;
use crate::errors;
use crate::field::PyField;

/// Robots per parallel task when many episodes step at once.
const ROBOTS_PER_TASK: usize = 2048;
/// Fewer robots in all than this step in sequence: waking the thread pool for a
/// few microseconds of work costs more than it gains.
const PARALLEL_ROBOTS: usize = 16384;

/// The settings every episode of a batch shares.
struct Settings {
    params: SimParams,
    n_robots: usize,
    time_penalty: f64,
    max_steps: usize,
    image: bool,
}

/// The episodes and the picture of the map they share.
struct Batch {
    episodes: Vec<Option<Episode<2>>>,
    /// The painter of `render`, for the field it was made for.
    painter: Option<(Arc<Field<2>>, SwarmPainter)>,
    /// (width, height) of the map.
    shape: Option<[usize; 2]>,
    /// The image observation without robots: channel 0 free space, channel 1 zero.
    base: Vec<u8>,
}

/// The native core of the Gather environments (see `swarmsteer.envs`).
///
/// GatherBatch(n_envs, n_robots, motion="grid", arrival="absorb", directions=8,
///             noise=0.0, time_penalty=0.001, max_steps=2000, obs="image")
///
/// `reset(i, field, seed, spawn=None)` starts episode `i` on `field` with `n_robots`
/// robots drawn uniformly (from `seed`) over the free pixels connected to the target
/// (and inside the bool mask `spawn`); `step(actions)` steps every episode in one
/// call, on all cores; `step_one(action)` steps episode 0. Rewards are those of the
/// core's `Episode` (see the `GatherEnv` docstring).
#[pyclass(name = "GatherBatch", module = "swarmsteer._swarmsteer", frozen)]
pub struct PyGatherBatch {
    settings: Settings,
    batch: Mutex<Batch>,
}

impl PyGatherBatch {
    fn lock(&self) -> MutexGuard<'_, Batch> {
        self.batch.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Length of one observation.
    fn obs_len(&self, shape: [usize; 2]) -> usize {
        if self.settings.image {
            shape[0] * shape[1] * 2
        } else {
            self.settings.n_robots * 2
        }
    }

    /// The episode's direction for `action`: an index into the allowed directions, or
    /// an angle in radians when any direction is allowed.
    fn direction(e: &Episode<2>, action: f64) -> PyResult<[f64; 2]> {
        let allowed = e.allowed();
        if allowed.is_empty() {
            if !action.is_finite() {
                return Err(errors::value(format!(
                    "action must be a finite angle, found {action}"
                )));
            }
            return Ok([action.cos(), action.sin()]);
        }
        if action.fract() != 0.0 || action < 0.0 || action >= allowed.len() as f64 {
            return Err(errors::value(format!(
                "action must be an integer in 0..{}, found {action}",
                allowed.len() - 1
            )));
        }
        Ok(allowed[action as usize])
    }
}

/// Write the image observation of `e` into `out`.
fn observe(e: &Episode<2>, base: &[u8], out: &mut [u8]) {
    out.copy_from_slice(base);
    count_robots(e, out);
}

/// Add the robots of `e` to channel 1 of the image `out`.
fn count_robots(e: &Episode<2>, out: &mut [u8]) {
    let grid = e.field().grid();
    let [w, h] = grid.shape();
    let swarm = e.swarm();
    let on_nodes = e.params().motion == swarmsteer_core::motion::Motion::Grid;
    for (p, s) in swarm.positions.iter().zip(&swarm.states) {
        if *s == RobotState::Unreachable {
            continue;
        }
        // Grid positions are whole numbers: no rounding needed.
        let cell = if on_nodes {
            Some([p[0] as isize, p[1] as isize])
        } else {
            grid.nearest_node(*p)
        };
        if let Some([x, y]) =
            cell.filter(|&[x, y]| x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h)
        {
            let c = &mut out[2 * (y as usize * w + x as usize) + 1];
            *c = c.saturating_add(1);
        }
    }
}

/// Step every episode along its direction (`None`: not stepped, no reward) and write
/// its observation into its `len`-long chunk of `out`, in parallel when asked.
fn step_all<T: Send>(
    episodes: &mut [Option<Episode<2>>],
    dirs: &[Option<[f64; 2]>],
    out: &mut [T],
    len: usize,
    parallel: bool,
    per_task: usize,
    write: impl Fn(&Episode<2>, &mut [T]) + Sync,
) -> Vec<Progress> {
    let one = |(e, u): (&mut Option<Episode<2>>, &Option<[f64; 2]>), chunk: &mut [T]| {
        let e = e.as_mut().expect("every episode was reset");
        let p = match u {
            Some(u) => e.step(*u),
            None => Progress {
                reward: 0.0,
                ..e.progress()
            },
        };
        write(e, chunk);
        p
    };
    if parallel {
        episodes
            .par_iter_mut()
            .zip(dirs.par_iter())
            .zip(out.par_chunks_mut(len))
            .with_min_len(per_task)
            .map(|(pair, chunk)| one(pair, chunk))
            .collect()
    } else {
        episodes
            .iter_mut()
            .zip(dirs)
            .zip(out.chunks_mut(len))
            .map(|(pair, chunk)| one(pair, chunk))
            .collect()
    }
}

/// Write the positions of `e` as float32 x, y into `out`.
fn observe_positions(e: &Episode<2>, out: &mut [f32]) {
    for (o, p) in out.chunks_exact_mut(2).zip(&e.swarm().positions) {
        o[0] = p[0] as f32;
        o[1] = p[1] as f32;
    }
}

/// The picture of a map without robots.
fn base_image(field: &Field<2>) -> Vec<u8> {
    let grid = field.grid();
    let free = grid.layout().unpad_array(grid.free_padded());
    free.iter()
        .flat_map(|f| [if *f { 255 } else { 0 }, 0])
        .collect()
}

/// One step's numbers for every episode.
struct Outcome {
    reward: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
    in_target: Vec<f64>,
    max_remaining: Vec<f64>,
    sum_remaining: Vec<f64>,
    steps: Vec<u64>,
}

impl Outcome {
    fn of(progress: &[Progress], max_steps: usize) -> Self {
        Self {
            reward: progress.iter().map(|p| p.reward).collect(),
            terminated: progress.iter().map(|p| p.done).collect(),
            truncated: progress
                .iter()
                .map(|p| !p.done && p.steps >= max_steps)
                .collect(),
            in_target: progress.iter().map(|p| p.in_target).collect(),
            max_remaining: progress.iter().map(|p| p.max_remaining).collect(),
            sum_remaining: progress.iter().map(|p| p.sum_remaining).collect(),
            steps: progress.iter().map(|p| p.steps as u64).collect(),
        }
    }
}

/// What `step` returns: obs, reward, terminated, truncated, in_target,
/// max_remaining, sum_remaining, steps.
type StepTuple<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<u64>>,
);

#[pymethods]
impl PyGatherBatch {
    #[new]
    #[pyo3(signature = (n_envs, n_robots, motion = "grid", arrival = "absorb", directions = Some(8),
        noise = 0.0, time_penalty = 0.001, max_steps = 2000, obs = "image"))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n_envs: usize,
        n_robots: usize,
        motion: &str,
        arrival: &str,
        directions: Option<usize>,
        noise: f64,
        time_penalty: f64,
        max_steps: usize,
        obs: &str,
    ) -> PyResult<Self> {
        if n_envs == 0 {
            return Err(errors::value("n_envs must be at least 1, found 0"));
        }
        if n_robots == 0 {
            return Err(errors::value("n_robots must be at least 1, found 0"));
        }
        if max_steps == 0 {
            return Err(errors::value("max_steps must be at least 1, found 0"));
        }
        let image = match obs {
            "image" => true,
            "positions" => false,
            other => {
                return Err(errors::value(format!(
                    "obs must be 'image' or 'positions', found '{other}'"
                )));
            }
        };
        if !(time_penalty.is_finite() && time_penalty >= 0.0) {
            return Err(errors::value(format!(
                "time_penalty must be a finite number ≥ 0, found {time_penalty}"
            )));
        }
        let params = SimParams {
            noise,
            motion: convert::motion(motion)?,
            arrival: convert::arrival(arrival)?,
            directions,
            max_steps,
            ..SimParams::default()
        };
        params.validate().map_err(errors::core)?;
        Ok(Self {
            settings: Settings {
                params,
                n_robots,
                time_penalty,
                max_steps,
                image,
            },
            batch: Mutex::new(Batch {
                episodes: (0..n_envs).map(|_| None).collect(),
                painter: None,
                shape: None,
                base: Vec::new(),
            }),
        })
    }

    /// Number of episodes.
    #[getter]
    fn n_envs(&self) -> usize {
        self.lock().episodes.len()
    }

    /// The directions the actuator can produce, float64 (K, 2): action k is row k,
    /// the angle 2πk/K (empty: any direction, actions are angles).
    #[getter]
    fn allowed<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let a = self.settings.params.allowed::<2>();
        let flat: Vec<f64> = a.iter().flatten().copied().collect();
        PyArray1::from_vec(py, flat).reshape([a.len(), 2])
    }

    /// Start episode `i` on `field` with robots drawn from `seed`; returns its
    /// observation.
    #[pyo3(signature = (i, field, seed, spawn = None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        i: usize,
        field: &Bound<'py, PyField>,
        seed: u64,
        spawn: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let f: Arc<Field<2>> = Arc::clone(&field.get().field);
        let [w, h] = f.grid().shape();
        let mask: Option<Vec<bool>> = match spawn {
            None => None,
            Some(m) => {
                let m = convert::map_arg(m, 128, false)?.map;
                if [m.width, m.height] != [w, h] {
                    return Err(errors::value(format!(
                        "spawn must be a bool array of the map's shape ({h}, {w}), found ({}, {})",
                        m.height, m.width
                    )));
                }
                Some(m.free)
            }
        };
        let settings = &self.settings;
        let episode = py.detach(|| -> PyResult<Episode<2>> {
            let cells: Vec<usize> = (0..w * h)
                .filter(|&k| {
                    mask.as_ref().is_none_or(|m| m[k])
                        && f.distance_at([(k % w) as isize, (k / w) as isize])
                            .is_some_and(f64::is_finite)
                })
                .collect();
            if cells.is_empty() {
                return Err(errors::value(
                    "no free pixel connected to the target to spawn robots on",
                ));
            }
            let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
            let jitter = settings.params.motion == swarmsteer_core::motion::Motion::Slide;
            let positions = (0..settings.n_robots)
                .map(|_| {
                    let k = cells[rng.random_range(0..cells.len())];
                    let mut p = [(k % w) as f64, (k / w) as f64];
                    if jitter {
                        p[0] += rng.random_range(-0.45..0.45);
                        p[1] += rng.random_range(-0.45..0.45);
                    }
                    p
                })
                .collect();
            Episode::new(f, positions, settings.params.clone(), settings.time_penalty)
                .map_err(errors::core)
        })?;
        let mut b = self.lock();
        let n = b.episodes.len();
        if i >= n {
            return Err(errors::value(format!(
                "episode {i} does not exist (0..{})",
                n - 1
            )));
        }
        match b.shape {
            Some(s) if s != [w, h] => {
                return Err(errors::value(format!(
                    "every episode of a batch runs on maps of one size: {}×{} given, {}×{} before",
                    w, h, s[0], s[1]
                )));
            }
            Some(_) => {}
            None => {
                b.base = base_image(episode.field());
                b.shape = Some([w, h]);
            }
        }
        b.episodes[i] = Some(episode);
        let obs = self.observation_of(py, &b, i)?;
        Ok(obs)
    }

    /// The observation of episode `i`: uint8 (H, W, 2) or float32 (n_robots, 2).
    fn observation<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyAny>> {
        let b = self.lock();
        self.observation_of(py, &b, i)
    }

    /// Episode `i` as a picture, uint8 (H', W', 3): the frame `swarm.gif` shows for
    /// it (the field's picture, robots coloured by state, the last direction as an
    /// arrow, the step and the arrived count).
    fn render<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let mut guard = self.lock();
        let b = &mut *guard;
        let e = Self::episode(b, i)?.clone();
        let field = Arc::clone(e.field());
        let max_steps = self.settings.max_steps;
        let img = py.detach(|| -> Result<RgbImage, IoError> {
            let fresh = !matches!(&b.painter, Some((f, _)) if Arc::ptr_eq(f, &field));
            if fresh {
                let render = RenderOptions::default();
                let bg = field_picture(&field, &render)?;
                let [w, h] = field.grid().shape();
                // The label is sized for the longest it can be.
                let widest = SwarmFrame {
                    step: max_steps,
                    positions: vec![[0.0, 0.0]; e.swarm().positions.len()],
                    marks: vec![RobotMark::Stuck; e.swarm().positions.len()],
                    direction: None,
                };
                let painter = SwarmPainter::new(
                    &bg,
                    w,
                    h,
                    render.scale_for(w, h),
                    &[widest],
                    &AnimationOptions::default(),
                )?;
                b.painter = Some((Arc::clone(&field), painter));
            }
            let (_, painter) = b.painter.as_ref().expect("made above");
            let frame = SwarmFrame::of(e.progress().steps, e.swarm(), e.last_direction());
            Ok(painter.rgb(&frame))
        });
        let img = img.map_err(errors::io)?;
        let (w, h) = img.dimensions();
        PyArray1::from_vec(py, img.into_raw()).reshape([h as usize, w as usize, 3])
    }

    /// The progress of episode `i`: (in_target, max_remaining, sum_remaining, steps,
    /// done).
    fn progress(&self, i: usize) -> PyResult<(f64, f64, f64, usize, bool)> {
        let b = self.lock();
        let p = Self::episode(&b, i)?.progress();
        Ok((
            p.in_target,
            p.max_remaining,
            p.sum_remaining,
            p.steps,
            p.done,
        ))
    }

    /// Robot positions of episode `i`, float64 (N, 2).
    fn positions<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let b = self.lock();
        let e = Self::episode(&b, i)?;
        let flat: Vec<f64> = e.swarm().positions.iter().flatten().copied().collect();
        let n = flat.len() / 2;
        PyArray1::from_vec(py, flat).reshape([n, 2])
    }

    /// Step episode 0 with `action`: (obs, reward, terminated, truncated, in_target,
    /// max_remaining, sum_remaining, steps).
    #[allow(clippy::type_complexity)]
    fn step_one<'py>(
        &self,
        py: Python<'py>,
        action: f64,
    ) -> PyResult<(Bound<'py, PyAny>, f64, bool, bool, f64, f64, f64, usize)> {
        let mut b = self.lock();
        let e = b.episodes[0].as_mut().ok_or_else(|| {
            pyo3::exceptions::PyRuntimeError::new_err("call reset() before step()")
        })?;
        let u = Self::direction(e, action)?;
        let p = e.step(u);
        let obs = self.observation_of(py, &b, 0)?;
        Ok((
            obs,
            p.reward,
            p.done,
            !p.done && p.steps >= self.settings.max_steps,
            p.in_target,
            p.max_remaining,
            p.sum_remaining,
            p.steps,
        ))
    }

    /// Step every episode: `actions` (n_envs,) (indices, or angles when any direction
    /// is allowed); episodes where the bool mask `skip` is True are not stepped (their
    /// reward is 0). Returns (obs, reward, terminated, truncated, in_target,
    /// max_remaining, sum_remaining, steps), each with the episodes along axis 0.
    #[pyo3(signature = (actions, skip = None))]
    fn step<'py>(
        &self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        skip: Option<Vec<bool>>,
    ) -> PyResult<StepTuple<'py>> {
        let np = py.import("numpy")?;
        let actions = np
            .call_method1("ascontiguousarray", (actions, "float64"))?
            .cast_into::<PyArrayDyn<f64>>()?;
        let actions: Vec<f64> = actions.readonly().as_slice()?.to_vec();
        let mut guard = self.lock();
        let b = &mut *guard;
        let n = b.episodes.len();
        if actions.len() != n {
            return Err(errors::value(format!(
                "actions must have one entry per episode ({n}), found {}",
                actions.len()
            )));
        }
        let skip = skip.unwrap_or_else(|| vec![false; n]);
        if skip.len() != n {
            return Err(errors::value(format!(
                "skip must have one entry per episode ({n}), found {}",
                skip.len()
            )));
        }
        let mut dirs = Vec::with_capacity(n);
        for (k, e) in b.episodes.iter().enumerate() {
            let e = e.as_ref().ok_or_else(|| {
                pyo3::exceptions::PyRuntimeError::new_err(format!(
                    "episode {k} was never reset: call reset() before step()"
                ))
            })?;
            dirs.push(if skip[k] {
                None
            } else {
                Some(Self::direction(e, actions[k])?)
            });
        }
        let shape = b.shape.expect("an episode was reset");
        let len = self.obs_len(shape);
        let image = self.settings.image;
        let per_task = (ROBOTS_PER_TASK / self.settings.n_robots).max(1);
        let base = &b.base;
        let episodes = &mut b.episodes;
        let parallel = n > per_task
            && n * self.settings.n_robots >= PARALLEL_ROBOTS
            && rayon::current_num_threads() > 1;
        let (progress, bytes, floats) = py.detach(|| {
            // The image of every episode starts as the map's (copied, not zeroed).
            let mut bytes = if image { base.repeat(n) } else { Vec::new() };
            let mut floats = if image {
                Vec::new()
            } else {
                vec![0f32; n * len]
            };
            let progress = if image {
                step_all(
                    episodes,
                    &dirs,
                    &mut bytes,
                    len,
                    parallel,
                    per_task,
                    count_robots,
                )
            } else {
                step_all(
                    episodes,
                    &dirs,
                    &mut floats,
                    len,
                    parallel,
                    per_task,
                    observe_positions,
                )
            };
            (progress, bytes, floats)
        });
        let [w, h] = shape;
        let obs = if image {
            PyArray1::from_vec(py, bytes)
                .reshape([n, h, w, 2])?
                .into_any()
        } else {
            PyArray1::from_vec(py, floats)
                .reshape([n, self.settings.n_robots, 2])?
                .into_any()
        };
        let o = Outcome::of(&progress, self.settings.max_steps);
        Ok((
            obs,
            PyArray1::from_vec(py, o.reward),
            PyArray1::from_vec(py, o.terminated),
            PyArray1::from_vec(py, o.truncated),
            PyArray1::from_vec(py, o.in_target),
            PyArray1::from_vec(py, o.max_remaining),
            PyArray1::from_vec(py, o.sum_remaining),
            PyArray1::from_vec(py, o.steps),
        ))
    }
}

impl PyGatherBatch {
    fn episode(b: &Batch, i: usize) -> PyResult<&Episode<2>> {
        b.episodes
            .get(i)
            .ok_or_else(|| errors::value(format!("episode {i} does not exist")))?
            .as_ref()
            .ok_or_else(|| {
                pyo3::exceptions::PyRuntimeError::new_err(format!(
                    "episode {i} was never reset: call reset() first"
                ))
            })
    }

    fn observation_of<'py>(
        &self,
        py: Python<'py>,
        b: &Batch,
        i: usize,
    ) -> PyResult<Bound<'py, PyAny>> {
        let e = Self::episode(b, i)?;
        let [w, h] = b.shape.expect("an episode was reset");
        if self.settings.image {
            let mut out = vec![0u8; w * h * 2];
            observe(e, &b.base, &mut out);
            Ok(PyArray1::from_vec(py, out).reshape([h, w, 2])?.into_any())
        } else {
            let mut out = vec![0f32; self.settings.n_robots * 2];
            observe_positions(e, &mut out);
            Ok(PyArray1::from_vec(py, out)
                .reshape([self.settings.n_robots, 2])?
                .into_any())
        }
    }
}
