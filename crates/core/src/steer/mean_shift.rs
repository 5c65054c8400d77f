//! The paper's mean-shift steering (Section IV, Eq. 8–11).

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
