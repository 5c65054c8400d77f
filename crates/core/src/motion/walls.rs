//! The walls as smooth surfaces: a unit normal and a plane for every free node next
//! to a wall.
//!
//! A wall drawn on a grid is a staircase of pixel faces; a robot sliding along the
//! faces catches on every riser of an inclined wall. The normal of the wall as it
//! really is: the outward normals of the pixel faces that boundary nodes share with
//! obstacles (the map's edge counts as an obstacle), summed over the boundary nodes
//! within [`RADIUS`] (Chebyshev) with Gaussian weights ([`SIGMA`]). Summing face
//! normals is the discrete divergence theorem: over whole steps of a staircase the sum
//! is exactly the normal of the line the staircase was drawn from, and the Gaussian
//! damps the remainder of a partial step. Boundary nodes whose faces point the other
//! way (the far side of a thin wall or corridor) are left out; where the faces
//! disagree (a one-pixel corridor, the tip of a thin wall) the sum is short and the
//! node gets no normal, so motion there falls back to the pixel faces.
//!
//! The wall's plane through a node rests on the obstacle boxes near it (within
//! [`SUPPORT_RADIUS`], on the wall's side): it touches the outermost corners of the
//! staircase, so a robot sliding along the plane clears every riser.

use crate::grid::Grid;
use crate::layout::box_offsets;

/// Standard deviation of the Gaussian weights of the average, nodes: wide enough to
/// span two steps of the staircase of a wall inclined by 5°.
pub const SIGMA: f64 = 4.0;

/// Half-width of the window over which gradients are averaged (Chebyshev), nodes.
pub const RADIUS: isize = 9;

/// Half-width of the window of obstacle boxes that the smooth wall's plane rests on
/// (Chebyshev), nodes: half a step of the staircase of a wall inclined by 5°.
pub const SUPPORT_RADIUS: isize = 6;

/// Minimum ratio |Σ w g| / Σ w |g| for a node to get a normal.
const COHERENCE: f64 = 0.5;

/// Scale of the fixed-point components.
const UNIT: f64 = i16::MAX as f64;

/// A unit normal (pointing into free space) for every free boundary node whose wall
/// is coherent enough to have one; see the module docs.
#[derive(Debug, Clone)]
pub struct WallNormals<const D: usize> {
    /// Per padded node: 0 where there is no normal, else 1 + its index in `planes`
    /// (a dense array of 4 bytes a node; the planes of the few boundary nodes are
    /// packed, each in one piece).
    slot: Vec<u32>,
    /// Per node with a normal: the unit normal n (its fixed-point value, unpacked
    /// once) and the offset h of the smooth wall's plane {x : n·x = h}, the
    /// supporting plane of the obstacle boxes near the node on the wall's side.
    planes: Vec<([f64; D], f64)>,
}

impl<const D: usize> WallNormals<D> {
    /// Compute the normals of `grid`.
    ///
    /// # Performance
    /// (2·`RADIUS` + 1)^D + (2·`SUPPORT_RADIUS` + 1)^D reads per boundary node
    /// (about 2 µs in 2-D).
    pub fn new(grid: &Grid<D>) -> Self {
        let layout = grid.layout();
        let free = grid.free_padded();
        let depth = grid.depth_padded();
        let strides = layout.strides;
        // The outward normals of a node's faces that are shared with obstacles, summed.
        let faces = |i: usize| {
            let mut g = [0.0; D];
            for k in 0..D {
                g[k] = f64::from(u8::from(!free[i - strides[k]]))
                    - f64::from(u8::from(!free[i + strides[k]]));
            }
            g
        };
        let window: Vec<([isize; D], f64)> = box_offsets::<D>(RADIUS)
            .into_iter()
            .map(|o| {
                let r2 = o.iter().map(|&x| (x * x) as f64).sum::<f64>();
                (o, (-0.5 * r2 / (SIGMA * SIGMA)).exp())
            })
            .collect();
        let mut slot = vec![0u32; layout.len];
        let mut planes = Vec::new();
        for i in layout.interior().filter(|&i| depth[i] == 1) {
            let c = layout.coords(i);
            let g0 = faces(i);
            let mut sum = [0.0; D];
            let mut weight = 0.0;
            for (o, w) in &window {
                let mut n = c;
                for k in 0..D {
                    n[k] += o[k];
                }
                if !layout.contains(n) {
                    continue;
                }
                let j = layout.index_signed(n);
                if depth[j] != 1 {
                    continue;
                }
                let g = faces(j);
                if dot(g, g0) <= 0.0 {
                    continue;
                }
                for k in 0..D {
                    sum[k] += w * g[k];
                }
                weight += w * dot(g, g).sqrt();
            }
            let len = dot(sum, sum).sqrt();
            if weight > 0.0 && len >= COHERENCE * weight {
                let fixed = sum.map(|x| (x / len * UNIT).round() as i16);
                let n = dequantize(fixed);
                let offset = f64::from(support(grid, c, n) as f32);
                planes.push((n, offset));
                slot[i] = u32::try_from(planes.len()).expect("fewer boundary nodes than 2^32");
            }
        }
        Self { slot, planes }
    }

    /// The smooth wall at the node with padded index `i`: its unit normal and the
    /// signed distance of `p` from it (positive in free space).
    #[inline]
    pub fn plane_at(&self, i: usize, p: [f64; D]) -> Option<([f64; D], f64)> {
        let (n, h) = self.plane(i)?;
        Some((n, dot(n, p) - h))
    }

    #[inline]
    fn plane(&self, i: usize) -> Option<([f64; D], f64)> {
        let k = self.slot[i].checked_sub(1)?;
        Some(self.planes[k as usize])
    }

    /// The unit normal at the node with padded index `i`, if it has one.
    #[inline]
    pub fn at(&self, i: usize) -> Option<[f64; D]> {
        self.plane(i).map(|(n, _)| n)
    }

    /// The unit normal at node `c` of `grid`, if it has one.
    pub fn normal(&self, grid: &Grid<D>, c: [isize; D]) -> Option<[f64; D]> {
        if !grid.layout().contains(c) {
            return None;
        }
        self.at(grid.layout().index_signed(c))
    }
}

/// A stored normal as a unit vector.
#[inline]
fn dequantize<const D: usize>(n: [i16; D]) -> [f64; D] {
    let v = n.map(f64::from);
    let len = dot(v, v).sqrt();
    v.map(|x| x / len)
}

/// The offset of the supporting plane with normal `n` of the obstacle boxes within
/// [`SUPPORT_RADIUS`] of node `c` that lie on the wall's side of `c` (n·(o − c) ≤ 0):
/// the largest n·x over their corners.
fn support<const D: usize>(grid: &Grid<D>, c: [isize; D], n: [f64; D]) -> f64 {
    let half = 0.5 * n.iter().map(|x| x.abs()).sum::<f64>();
    let mut best = f64::NEG_INFINITY;
    for o in box_offsets::<D>(SUPPORT_RADIUS) {
        let behind = (0..D).map(|k| n[k] * o[k] as f64).sum::<f64>();
        if behind > 0.0 {
            continue;
        }
        let mut b = c;
        for k in 0..D {
            b[k] += o[k];
        }
        if !grid.is_free(b) {
            best = best.max(dot(n, b.map(|x| x as f64)) + half);
        }
    }
    best
}

#[inline]
pub(crate) fn dot<const D: usize>(a: [f64; D], b: [f64; D]) -> f64 {
    (0..D).map(|k| a[k] * b[k]).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid2;

    #[test]
    fn normals_of_straight_walls_are_exact() {
        // A floor (rows y ≥ 20 are obstacles) in a wide map.
        let (w, h) = (60, 30);
        let free: Vec<bool> = (0..w * h).map(|i| i / w < 20).collect();
        let g = Grid2::new([w, h], &free).unwrap();
        let n = WallNormals::new(&g);
        let m = n.normal(&g, [30, 19]).unwrap();
        assert!(m[0].abs() < 1e-9 && (m[1] + 1.0).abs() < 1e-4, "{m:?}");
        assert_eq!(n.normal(&g, [30, 10]), None, "not a boundary node");
    }
}
