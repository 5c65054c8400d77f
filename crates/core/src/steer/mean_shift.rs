//! The paper's mean-shift steering (Section IV, Eq. 8–11).
//!
//! # Large swarms: the weighted histogram
//!
//! The exact form sums the kernel over every moving robot at every iteration (an
//! `acos` and an `exp` per robot and iteration). From
//! [`MeanShiftParams::histogram_min_robots`] moving robots on (default 20,000; planar
//! maps only) the step instead first sorts the robots' desired directions into
//! [`HISTOGRAM_BINS`] bins of direction (by pseudo-angle, bins at most 2/1024 ≈
//! 0.002 rad wide), each holding Σ b_i v_i and Σ b_i (b_i: the step-constant part of
//! the kernel, boundary weight × leader term), and iterates over the bins: a bin takes
//! part when the direction of its Σ b_i v_i lies within the window, with the angle
//! kernel of that direction. This changes the output deliberately, and by little:
//! * inside the window, the kernel varies within a bin by at most
//!   `max|k'| · h = 0.61 h / W` relative (h the bin width, a = 0.5), and since it is
//!   evaluated at the bin's weighted mean direction the first-order part cancels:
//!   this error is of order h² (≈ 10⁻⁶);
//! * only robots within one bin width of the window's edge can be counted on the
//!   wrong side of it — the larger part of the difference.
//!
//! Measured against the exact form iterated to convergence (tests below: swarms of
//! 30,000 robots in three clusters of direction), the fixed point moves by at most
//! 1.4·10⁻⁴ rad (asserted: < 2·10⁻⁴); with the default stopping threshold
//! (0.01 rad) both forms stop within that threshold of it. The histogram is built in
//! fixed chunks of robots added in order, so the result is the same with any thread
//! count. Set `histogram_min_robots` above the swarm size to keep the exact form.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::{Agent, Policy, StepContext, angle, unit};
use crate::error::{CoreError, non_negative, positive};

/// Parameters of [`MeanShift`]; `Default` is the paper.
///
/// Interpretations the paper leaves open, as decided here:
/// * the feature space is the unit circle (sphere) of directions; the weighted mean
///   of Eq. 11 is normalised back onto it, and θ is the angle between unit vectors;
/// * the stopping threshold 0.01 is in **radians** (0.57°): iteration stops when the
///   mean turns by less than `tolerance_rad`, or after `max_iterations`;
/// * s_i is the intrinsic distance interpolated bilinearly at the robot's position,
///   s_i⁰ the same at its start (d_i = 0 when s_i⁰ = 0);
/// * a robot is in a "boundary grid" when its nearest node is on ∂Ω;
/// * the first step starts from the desired direction of a robot drawn with the
///   run's seed; later steps start from the previous step's direction;
/// * when no robot lies within the window of the current mean, the mean restarts from
///   the desired direction of the robot farthest from the target.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MeanShiftParams {
    /// Window W of Eq. 8, degrees.
    pub window_deg: f64,
    /// w_b of Eq. 9 for robots in a boundary cell (others: 1).
    pub boundary_weight: f64,
    /// The factor of g_i in the kernel's first exponential, e^(−0.5 g_i) (Eq. 9).
    pub angle_exponent: f64,
    /// The factor of d_i in the kernel's second exponential, e^(−2 d_i) (Eq. 9).
    pub leader_exponent: f64,
    /// Stop when the mean turns by less than this many radians.
    pub tolerance_rad: f64,
    /// Iteration limit.
    pub max_iterations: usize,
    /// From this many moving robots on (planar maps), iterate over a weighted
    /// histogram of directions instead of every robot (see the module docs); more
    /// than the swarm: always the exact form.
    pub histogram_min_robots: usize,
}

impl Default for MeanShiftParams {
    fn default() -> Self {
        Self {
            window_deg: 60.0,
            boundary_weight: 10.0,
            angle_exponent: 0.5,
            leader_exponent: 2.0,
            tolerance_rad: 0.01,
            max_iterations: 100,
            histogram_min_robots: 20_000,
        }
    }
}

/// The paper's mean-shift over desired directions.
#[derive(Debug, Clone)]
pub struct MeanShift {
    params: MeanShiftParams,
    window: f64,
    /// Iterations of the last step (for diagnostics).
    pub last_iterations: usize,
    /// The histogram's buffers, kept between steps: one per chunk of robots.
    chunks: Vec<Vec<Bin>>,
}

/// Bins of direction of the histogram form (see the module docs).
pub const HISTOGRAM_BINS: usize = 4096;

/// Robots per chunk of the histogram (fixed, so its sums do not depend on the thread
/// count).
const HISTOGRAM_CHUNK: usize = 16_384;

/// One bin: Σ b v (x, y) and Σ b.
type Bin = [f64; 3];

/// The bin of the planar direction (x, y) ≠ 0: its pseudo-angle (the "diamond
/// angle", monotone in the angle, 0..4 over the turn) in [`HISTOGRAM_BINS`] bins.
fn bin_of(x: f64, y: f64) -> usize {
    let t = if y >= 0.0 {
        if x >= 0.0 {
            y / (x + y)
        } else {
            1.0 - x / (y - x)
        }
    } else if x < 0.0 {
        2.0 - y / (-x - y)
    } else {
        3.0 + x / (x - y)
    };
    ((t * (HISTOGRAM_BINS / 4) as f64) as usize).min(HISTOGRAM_BINS - 1)
}

impl MeanShift {
    /// A mean-shift policy.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] for a window outside (0°, 180°] or negative weights.
    pub fn new(params: MeanShiftParams) -> Result<Self, CoreError> {
        positive("window_deg", params.window_deg)?;
        if params.window_deg > 180.0 {
            return Err(CoreError::InvalidParameter {
                name: "window_deg",
                value: params.window_deg,
                reason: "must be at most 180 degrees",
            });
        }
        positive("boundary_weight", params.boundary_weight)?;
        non_negative("angle_exponent", params.angle_exponent)?;
        non_negative("leader_exponent", params.leader_exponent)?;
        positive("tolerance_rad", params.tolerance_rad)?;
        Ok(Self {
            window: params.window_deg.to_radians(),
            params,
            last_iterations: 0,
            chunks: Vec::new(),
        })
    }

    /// The part of the kernel (Eq. 9–10) that does not depend on the window's centre:
    /// the boundary weight times the leader term, fixed for a step.
    fn base_weight<const D: usize>(&self, a: &Agent<D>) -> f64 {
        let p = &self.params;
        let d = if a.initial > 0.0 {
            (a.remaining / a.initial).powi(2)
        } else {
            0.0
        };
        let wb = if a.on_boundary {
            p.boundary_weight
        } else {
            1.0
        };
        wb * (-p.leader_exponent * d).exp()
    }
}

impl MeanShift {
    /// The histogram form of the iteration (planar, see the module docs), from `mean`.
    fn histogram_direction<const D: usize>(
        &mut self,
        agents: &[Agent<D>],
        mut mean: [f64; D],
    ) -> [f64; D] {
        let chunks = agents.len().div_ceil(HISTOGRAM_CHUNK);
        self.chunks.resize_with(chunks, Vec::new);
        let mut buffers = std::mem::take(&mut self.chunks);
        let this = &*self;
        buffers
            .par_iter_mut()
            .zip(agents.par_chunks(HISTOGRAM_CHUNK))
            .for_each(|(bins, chunk)| {
                bins.clear();
                bins.resize(HISTOGRAM_BINS, [0.0; 3]);
                for a in chunk.iter().filter(|a| moving(a)) {
                    let b = this.base_weight(a);
                    let (x, y) = (a.desired[0], a.desired[1]);
                    let bin = &mut bins[bin_of(x, y)];
                    bin[0] += b * x;
                    bin[1] += b * y;
                    bin[2] += b;
                }
            });
        // The occupied bins, chunks added in order: (unit direction, Σ b v, Σ b).
        let mut bins: Vec<([f64; 2], Bin)> = Vec::new();
        for k in 0..HISTOGRAM_BINS {
            let mut total = [0.0; 3];
            for chunk in &buffers {
                for j in 0..3 {
                    total[j] += chunk[k][j];
                }
            }
            if total[2] > 0.0 {
                let u = unit([total[0], total[1]]);
                if u != [0.0; 2] {
                    bins.push((u, total));
                }
            }
        }
        self.chunks = buffers;
        let (window, angle_exponent) = (self.window, self.params.angle_exponent);
        let cos_window = window.cos();
        for _ in 0..self.params.max_iterations {
            self.last_iterations += 1;
            let (mut sum, mut wsum) = ([0.0; 2], 0.0);
            for (u, total) in &bins {
                let dot = u[0] * mean[0] + u[1] * mean[1];
                if dot < cos_window {
                    continue;
                }
                let theta = dot.min(1.0).acos();
                let k = (-angle_exponent * (theta / window).powi(2)).exp();
                sum[0] += k * total[0];
                sum[1] += k * total[1];
                wsum += k * total[2];
            }
            if wsum == 0.0 {
                mean = farthest(agents).unwrap_or(mean);
                continue;
            }
            let new = unit(sum);
            if new.iter().all(|&x| x == 0.0) {
                break;
            }
            let mut next = [0.0; D];
            next[0] = new[0];
            next[1] = new[1];
            let turned = angle(&next, &mean);
            mean = next;
            if turned < self.params.tolerance_rad {
                break;
            }
        }
        mean
    }
}

fn moving<const D: usize>(a: &Agent<D>) -> bool {
    a.desired.iter().any(|&x| x != 0.0)
}

fn farthest<const D: usize>(agents: &[Agent<D>]) -> Option<[f64; D]> {
    agents
        .iter()
        .filter(|a| moving(a))
        .fold(None::<&Agent<D>>, |b, a| match b {
            Some(b) if b.remaining >= a.remaining => Some(b),
            _ => Some(a),
        })
        .map(|a| a.desired)
}

/// Agents per chunk of the parallel weighted sum (fixed, so the sum's order does not
/// depend on the thread count).
const CHUNK: usize = 4096;

impl<const D: usize> Policy<D> for MeanShift {
    fn name(&self) -> &'static str {
        "mean-shift"
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        let agents = ctx.agents;
        let movers: Vec<&Agent<D>> = agents.iter().filter(|a| moving(a)).collect();
        if movers.is_empty() {
            return ctx.previous.unwrap_or([0.0; D]);
        }
        let mut mean = match ctx.previous {
            Some(p) if p.iter().any(|&x| x != 0.0) => p,
            _ => {
                let mut rng = Pcg64Mcg::seed_from_u64(ctx.seed ^ 0x6d65_616e_7368_6966);
                movers[rng.random_range(0..movers.len())].desired
            }
        };
        self.last_iterations = 0;
        if D == 2 && movers.len() >= self.params.histogram_min_robots {
            drop(movers);
            return self.histogram_direction(agents, mean);
        }
        let base: Vec<f64> = movers.iter().map(|a| self.base_weight(a)).collect();
        let (window, angle_exponent) = (self.window, self.params.angle_exponent);
        let cos_window = window.cos();
        for _ in 0..self.params.max_iterations {
            self.last_iterations += 1;
            // Weighted sum over the window, in fixed chunks added in order
            // (deterministic with any thread count).
            let partial: Vec<([f64; D], f64)> = movers
                .par_chunks(CHUNK)
                .zip(base.par_chunks(CHUNK))
                .map(|(chunk, base)| {
                    let mut sum = [0.0; D];
                    let mut wsum = 0.0;
                    for (a, &b) in chunk.iter().zip(base) {
                        let dot: f64 = (0..D).map(|j| a.desired[j] * mean[j]).sum();
                        if dot < cos_window {
                            continue; // outside the window (θ > W)
                        }
                        let theta = dot.min(1.0).acos();
                        let k = b * (-angle_exponent * (theta / window).powi(2)).exp();
                        for j in 0..D {
                            sum[j] += k * a.desired[j];
                        }
                        wsum += k;
                    }
                    (sum, wsum)
                })
                .collect();
            let mut sum = [0.0; D];
            let mut wsum = 0.0;
            for (s, w) in partial {
                for j in 0..D {
                    sum[j] += s[j];
                }
                wsum += w;
            }
            if wsum == 0.0 {
                mean = farthest(agents).unwrap_or(mean);
                continue;
            }
            let new = unit(sum);
            if new.iter().all(|&x| x == 0.0) {
                break;
            }
            let turned = angle(&new, &mean);
            mean = new;
            if turned < self.params.tolerance_rad {
                break;
            }
        }
        mean
    }
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    use super::*;
    use crate::motion::{Arrival, Motion, RobotModel};
    use crate::{FieldParams, FieldSolver, Grid2, Target};

    /// `n` agents whose desired directions form three clusters of different spread
    /// and size, with mixed leader terms and boundary flags.
    fn swarm(n: usize, seed: u64) -> Vec<Agent<2>> {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let centres = [(0.3, 0.2, 0.5), (1.5, 0.4, 0.3), (-2.4, 0.8, 0.2)];
        (0..n)
            .map(|index| {
                let r: f64 = rng.random();
                let (c, spread, _) = if r < 0.5 {
                    centres[0]
                } else if r < 0.8 {
                    centres[1]
                } else {
                    centres[2]
                };
                let a = c + spread * (rng.random::<f64>() - 0.5) * 2.0;
                let initial = 10.0 + 100.0 * rng.random::<f64>();
                Agent {
                    index,
                    position: [0.0, 0.0],
                    // Some robots on the target (zero direction) do not take part.
                    desired: if index % 97 == 0 {
                        [0.0, 0.0]
                    } else {
                        [a.cos(), a.sin()]
                    },
                    remaining: initial * rng.random::<f64>(),
                    initial,
                    on_boundary: rng.random::<f64>() < 0.2,
                }
            })
            .collect()
    }

    fn direction(params: &MeanShiftParams, agents: &[Agent<2>], previous: [f64; 2]) -> [f64; 2] {
        let g = Grid2::new([8, 8], &[true; 64]).unwrap();
        let field = FieldSolver::new(g, FieldParams::default())
            .unwrap()
            .solve(&Target::point([1.0, 1.0]))
            .unwrap();
        let ctx = StepContext {
            field: &field,
            agents,
            step: 1,
            previous: Some(previous),
            speed: 1.0,
            allowed: &[],
            seed: 3,
            motion: Motion::Slide,
            robots: RobotModel::default(),
            arrival: Arrival::Absorb,
            factors: &[],
            deadline: None,
        };
        MeanShift::new(params.clone()).unwrap().direction(&ctx)
    }

    fn exact(params: &MeanShiftParams) -> MeanShiftParams {
        MeanShiftParams {
            histogram_min_robots: usize::MAX,
            ..params.clone()
        }
    }

    fn histogram(params: &MeanShiftParams) -> MeanShiftParams {
        MeanShiftParams {
            histogram_min_robots: 0,
            ..params.clone()
        }
    }

    #[test]
    fn the_histogram_moves_the_fixed_point_by_less_than_2e_4_rad() {
        let converged = MeanShiftParams {
            tolerance_rad: 1e-13,
            max_iterations: 2000,
            ..MeanShiftParams::default()
        };
        let mut worst = 0.0f64;
        for seed in 0..6 {
            let agents = swarm(30_000, seed);
            for start in [0.0f64, 1.2, 2.0, -2.0] {
                let prev = [start.cos(), start.sin()];
                let a = direction(&exact(&converged), &agents, prev);
                let b = direction(&histogram(&converged), &agents, prev);
                worst = worst.max(angle(&a, &b));
            }
        }
        eprintln!("largest difference of the fixed points: {worst:.3e} rad");
        assert!(worst < 2e-4, "{worst}");
    }

    #[test]
    fn with_the_default_threshold_both_forms_agree_within_it() {
        let params = MeanShiftParams::default();
        for seed in 0..4 {
            let agents = swarm(25_000, 10 + seed);
            for start in [0.0f64, 1.0, 2.5] {
                let prev = [start.cos(), start.sin()];
                let a = direction(&exact(&params), &agents, prev);
                let b = direction(&histogram(&params), &agents, prev);
                assert!(angle(&a, &b) < 2.0 * params.tolerance_rad, "{a:?} {b:?}");
            }
        }
    }

    #[test]
    fn small_swarms_keep_the_exact_form_and_the_histogram_is_thread_independent() {
        let params = MeanShiftParams::default();
        let agents = swarm(2_000, 1);
        assert!(agents.len() < params.histogram_min_robots);
        let prev = [1.0, 0.0];
        assert_eq!(
            direction(&params, &agents, prev),
            direction(&exact(&params), &agents, prev)
        );
        let big = swarm(70_000, 2);
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| direction(&params, &big, prev))
        };
        assert_eq!(on(1), on(3));
    }

    #[test]
    fn bins_follow_the_angle() {
        let mut last = 0;
        for k in 0..3600 {
            let a = k as f64 * std::f64::consts::TAU / 3600.0;
            let b = bin_of(a.cos(), a.sin());
            assert!(b >= last && b < HISTOGRAM_BINS, "{k}: {b} after {last}");
            last = b;
        }
    }
}
