//! Monte Carlo: the same scenario run many times with different seeds.
//!
//! Trial `t` of a series with seed `S` runs with seed [`trial_seed`]`(S, t)`, which
//! drives its noise, stiction, speed factors and the policy's own randomness; the
//! start positions and the field are shared. Trials run in parallel on all cores and
//! come back in trial order, so a series gives the same numbers with any thread count.

use rayon::prelude::*;

use super::{Driver, RunOutcome, SimParams, Swarm, simulate};
use crate::error::CoreError;
use crate::field::Field;
use crate::motion::trial_seed;
use crate::steer::PolicySpec;

/// What drives every trial.
#[derive(Debug, Clone, Copy)]
pub enum TrialDriver<'a, const D: usize> {
    /// A policy, built afresh for each trial (closed loop).
    Policy(&'a PolicySpec),
    /// A fixed plan (open loop).
    Plan(&'a [[f64; D]]),
}

/// Run `trials` seeded trials of `params` from `start` on `field`, in parallel.
/// `done` is called once per finished trial (from any thread), e.g. for a progress bar.
///
/// # Errors
/// Bad parameters, a policy that cannot be built, or robots outside free space.
///
/// # Example
/// ```
/// use swarmsteer_core::sim::{SimParams, TrialDriver, run_trials};
/// use swarmsteer_core::steer::PolicySpec;
/// use swarmsteer_core::{FieldParams, FieldSolver, Grid2, Target};
/// let g = Grid2::new([30, 10], &[true; 300]).unwrap();
/// let field = FieldSolver::new(g, FieldParams::default()).unwrap()
///     .solve(&Target { position: [2.0, 5.0], radius: 2.0 }).unwrap();
/// let params = SimParams { noise: 0.3, max_steps: 200, ..SimParams::default() };
/// let start = vec![[25.0, 3.0], [25.0, 7.0]];
/// let spec = PolicySpec::default();
/// let a = run_trials(&field, &start, TrialDriver::Policy(&spec), &params, 4, &|| {}).unwrap();
/// let b = run_trials(&field, &start, TrialDriver::Policy(&spec), &params, 4, &|| {}).unwrap();
/// assert_eq!(a.len(), 4);
/// assert!(a.iter().all(|o| o.reached == 2));
/// assert_eq!(a[3].steps.len(), b[3].steps.len(), "same seeds, same runs");
/// ```
pub fn run_trials<const D: usize>(
    field: &Field<D>,
    start: &[[f64; D]],
    driver: TrialDriver<'_, D>,
    params: &SimParams,
    trials: usize,
    done: &(dyn Fn() + Sync),
) -> Result<Vec<RunOutcome<D>>, CoreError> {
    params.validate()?;
    if let TrialDriver::Policy(spec) = driver {
        spec.build::<D>()?;
    }
    Swarm::new(field, start.to_vec())?;
    (0..trials)
        .into_par_iter()
        .map(|t| {
            let p = SimParams {
                seed: trial_seed(params.seed, t),
                ..params.clone()
            };
            let mut swarm = Swarm::new(field, start.to_vec())?;
            let out = match driver {
                TrialDriver::Policy(spec) => {
                    let mut policy = spec.build::<D>()?;
                    simulate(
                        field,
                        &mut swarm,
                        Driver::Policy(policy.as_mut()),
                        &p,
                        |_, _, _| {},
                    )
                }
                TrialDriver::Plan(plan) => {
                    simulate(field, &mut swarm, Driver::Plan(plan), &p, |_, _, _| {})
                }
            };
            done();
            out
        })
        .collect()
}

/// Mean, spread and tails of a sample.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Summary {
    /// Number of values.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n − 1 in the denominator; 0 for one value).
    pub std: f64,
    /// 5th percentile (linear interpolation between order statistics).
    pub p5: f64,
    /// 95th percentile.
    pub p95: f64,
}

impl Summary {
    /// Summarise `values` (NaN values are ignored); `None` when none is left.
    ///
    /// # Example
    /// ```
    /// use swarmsteer_core::sim::Summary;
    /// let s = Summary::of(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
    /// assert_eq!((s.n, s.mean), (5, 3.0));
    /// assert!((s.std - 2.5f64.sqrt()).abs() < 1e-12);
    /// assert!((s.p5 - 1.2).abs() < 1e-12 && (s.p95 - 4.8).abs() < 1e-12);
    /// ```
    pub fn of(values: &[f64]) -> Option<Summary> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let mean = v.iter().sum::<f64>() / n as f64;
        let std = if n > 1 {
            (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Some(Summary {
            n,
            mean,
            std,
            p5: percentile(&v, 0.05),
            p95: percentile(&v, 0.95),
        })
    }
}

/// The `q`-quantile of sorted `v` (linear between order statistics).
fn percentile(v: &[f64], q: f64) -> f64 {
    let x = q * (v.len() - 1) as f64;
    let lo = x.floor() as usize;
    let hi = (lo + 1).min(v.len() - 1);
    v[lo] + (x - lo as f64) * (v[hi] - v[lo])
}

/// Per step, the mean, 5th and 95th percentile of the reached fraction over
/// `outcomes` (a trial that ended early keeps its last value), starting with step 0
/// (before the first move).
pub fn reach_band<const D: usize>(outcomes: &[RunOutcome<D>]) -> [Vec<f64>; 3] {
    let len = outcomes.iter().map(|o| o.steps.len()).max().unwrap_or(0);
    let curves: Vec<Vec<f64>> = outcomes.iter().map(RunOutcome::reached_fraction).collect();
    let mut out = [vec![0.0], vec![0.0], vec![0.0]];
    let mut column = Vec::with_capacity(curves.len());
    for s in 0..len {
        column.clear();
        column.extend(
            curves
                .iter()
                .map(|c| c.get(s).or(c.last()).copied().unwrap_or(0.0)),
        );
        if let Some(sum) = Summary::of(&column) {
            out[0].push(sum.mean);
            out[1].push(sum.p5);
            out[2].push(sum.p95);
        }
    }
    out
}
