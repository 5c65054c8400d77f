//! Following the governing field from a point: does it reach the target?

use rayon::prelude::*;

use super::{Field, Sampling};

/// How a streamline ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StreamlineEnd<const D: usize> {
    /// It arrived at the target after this many steps.
    Reached {
        /// Steps taken.
        steps: usize,
    },
    /// It stopped (against a wall, or circling) before arriving.
    Stalled {
        /// Where it stopped.
        position: [f64; D],
    },
}

/// Follow the field from `start` with steps of length `step`, sliding along walls
/// (when a full step would enter an obstacle, the largest single-axis part of it that
/// stays free is taken). Gives up after `4·δ(start)/step + 100` steps.
pub fn trace<const D: usize>(
    field: &Field<D>,
    start: [f64; D],
    step: f64,
    sampling: Sampling,
) -> StreamlineEnd<D> {
    let grid = field.grid();
    let budget = field
        .distance_at_point(start)
        .map_or(0, |d| (4.0 * d / step) as usize + 100);
    let mut p = start;
    for steps in 0..budget {
        if field.has_arrived(p) {
            return StreamlineEnd::Reached { steps };
        }
        let Some(f) = field.sample(p, sampling) else {
            break;
        };
        let mut q = p;
        for k in 0..D {
            q[k] += step * f[k];
        }
        if grid.point_is_free(q) && field.sample(q, sampling).is_some() {
            p = q;
            continue;
        }
        let mut axes: Vec<usize> = (0..D).collect();
        axes.sort_by(|&a, &b| f[b].abs().total_cmp(&f[a].abs()));
        let slid = axes.into_iter().find_map(|k| {
            let mut q = p;
            q[k] += step * f[k];
            (f[k] != 0.0 && grid.point_is_free(q) && field.sample(q, sampling).is_some())
                .then_some(q)
        });
        match slid {
            Some(q) => p = q,
            None => break,
        }
    }
    if field.has_arrived(p) {
        StreamlineEnd::Reached { steps: budget }
    } else {
        StreamlineEnd::Stalled { position: p }
    }
}

/// Trace from every `stride`-th reachable node along each axis and count the
/// streamlines that reach the target: `(reached, traced)`.
pub fn reach_fraction<const D: usize>(
    field: &Field<D>,
    stride: usize,
    step: f64,
    sampling: Sampling,
) -> (usize, usize) {
    let layout = field.grid().layout();
    let stride = stride.max(1) as isize;
    let starts: Vec<[f64; D]> = layout
        .interior()
        .map(|i| layout.coords(i))
        .filter(|c| c.iter().all(|&v| v % stride == 0) && field.is_reachable(*c))
        .map(|c| c.map(|v| v as f64))
        .collect();
    let reached = starts
        .par_iter()
        .filter(|&&s| {
            matches!(
                trace(field, s, step, sampling),
                StreamlineEnd::Reached { .. }
            )
        })
        .count();
    (reached, starts.len())
}
