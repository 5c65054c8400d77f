//! The governing field f = −∇φ / ‖∇φ‖ at the nodes (Eq. 7).
//!
//! Central differences where both axis neighbours carry φ, one-sided differences
//! next to walls (and across from unreachable nodes), nothing along an axis where
//! neither neighbour carries φ. Where the gradient vanishes the direction falls back
//! to the geodesic descent direction, so a direction is never NaN on a reachable free
//! node. Target nodes get the zero vector (there is nowhere left to go).

use rayon::prelude::*;

use crate::layout::Layout;

/// Geodesic descent direction at padded node `i`: per axis, towards the neighbour
/// with the smaller distance if it is smaller than δ(i) (upwind differences), then
/// normalised. Every reachable non-target node has a 4-neighbour closer to the target,
/// so the result is a unit vector there.
pub(crate) fn geodesic_direction<const D: usize>(
    layout: &Layout<D>,
    dist: &[f64],
    i: usize,
) -> [f64; D] {
    let mut g = [0.0; D];
    let d0 = dist[i];
    for (k, gk) in g.iter_mut().enumerate() {
        let s = layout.strides[k];
        let (lo, hi) = (dist[i - s], dist[i + s]);
        if hi < lo && hi < d0 {
            *gk = d0 - hi;
        } else if lo < d0 {
            *gk = -(d0 - lo);
        }
    }
    normalise(g).unwrap_or([0.0; D])
}

/// `v / ‖v‖`, or `None` when `‖v‖` is zero or not finite.
pub(crate) fn normalise<const D: usize>(v: [f64; D]) -> Option<[f64; D]> {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    (n.is_finite() && n > 0.0).then(|| v.map(|x| x / n))
}

fn dotp<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Rotate the unit vector `f` towards the unit vector `g` so that the angle between
/// them is at most `max_angle` (radians).
pub(crate) fn guard<const D: usize>(f: [f64; D], g: [f64; D], max_angle: f64) -> [f64; D] {
    let c = dotp(&f, &g);
    if c >= max_angle.cos() {
        return f;
    }
    let mut perp = [0.0; D];
    for k in 0..D {
        perp[k] = f[k] - c * g[k];
    }
    let u = normalise(perp).unwrap_or_else(|| {
        // f is opposite to g: any direction perpendicular to g will do.
        let k = (0..D)
            .min_by(|&a, &b| g[a].abs().total_cmp(&g[b].abs()))
            .unwrap_or(0);
        let mut e = [0.0; D];
        e[k] = 1.0;
        let ge = g[k];
        for j in 0..D {
            e[j] -= ge * g[j];
        }
        normalise(e).unwrap_or([0.0; D])
    });
    let (s, c) = max_angle.sin_cos();
    let mut out = [0.0; D];
    for k in 0..D {
        out[k] = c * g[k] + s * u[k];
    }
    normalise(out).unwrap_or(g)
}

/// Directions at every node (padded layout): unit vectors on reachable free nodes,
/// zero on target nodes, NaN elsewhere.
pub(crate) fn directions<const D: usize>(
    layout: &Layout<D>,
    phi: &[f64],
    dist: &[f64],
    is_target: &[bool],
    guard_rad: Option<f64>,
) -> Vec<[f64; D]> {
    let mut out = vec![[f64::NAN; D]; layout.len];
    let rl = layout.row_len();
    out.par_chunks_mut(rl)
        .enumerate()
        .with_min_len(4)
        .for_each(|(q, row)| {
            if layout.interior_row(q).is_none() {
                return;
            }
            for xi in layout.pad..layout.pad + layout.shape[0] {
                let i = q * rl + xi;
                if !phi[i].is_finite() {
                    continue;
                }
                if is_target[i] {
                    row[xi] = [0.0; D];
                    continue;
                }
                let mut g = [0.0; D];
                for (k, gk) in g.iter_mut().enumerate() {
                    let s = layout.strides[k];
                    let (lo, hi) = (phi[i - s], phi[i + s]);
                    *gk = match (lo.is_finite(), hi.is_finite()) {
                        (true, true) => 0.5 * (hi - lo),
                        (true, false) => phi[i] - lo,
                        (false, true) => hi - phi[i],
                        (false, false) => 0.0,
                    };
                }
                let scale = phi[i].abs().max(1.0);
                let n = g.iter().map(|x| x * x).sum::<f64>().sqrt();
                // The geodesic descent direction only where it is used.
                let geo = || geodesic_direction(layout, dist, i);
                let f = if n > 1e-12 * scale {
                    g.map(|x| -x / n)
                } else {
                    geo()
                };
                row[xi] = match guard_rad {
                    Some(a) => guard(f, geo(), a),
                    None => f,
                };
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guard_limits_the_angle() {
        let g = [1.0, 0.0];
        let f = [0.0, 1.0];
        let out = guard(f, g, 30f64.to_radians());
        let angle = dotp(&out, &g).acos().to_degrees();
        assert!((angle - 30.0).abs() < 1e-9, "{angle}");
        assert!(out[1] > 0.0, "rotated towards g from f's side");
        assert_eq!(
            guard([0.9f64.sqrt(), 0.1f64.sqrt()], g, 30f64.to_radians()),
            [0.9f64.sqrt(), 0.1f64.sqrt()]
        );
        let opposite = guard([-1.0, 0.0], g, 45f64.to_radians());
        assert!((dotp(&opposite, &g) - 45f64.to_radians().cos()).abs() < 1e-12);
    }
}
