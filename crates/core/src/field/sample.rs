//! Sampling the governing field between nodes (Eq. 6).
//!
//! No method blends values across a wall: bilinear and cell sampling use only the
//! corners of the point's cell that are connected to its nearest corner through free
//! corners of the same cell; inverse-distance weighting uses only nodes in line of
//! sight of the point.

use serde::{Deserialize, Serialize};

use super::Field;
use super::gradient::normalise;
use crate::layout::box_offsets;

/// Corners of a cell in up to 3 dimensions (the maps are planar or volumetric).
const MAX_CORNERS: usize = 8;

/// `REACHED[usable][start]`: the corners of a cube (bit k of a corner's number: its
/// offset along axis k) connected to corner `start` through corners of the mask
/// `usable` (neighbours differ in one bit); `start` must be usable. A square's four
/// corners are the first four, so the same table serves planar cells.
const REACHED: [[u8; MAX_CORNERS]; 1 << MAX_CORNERS] = reached_table();

const fn reached_table() -> [[u8; MAX_CORNERS]; 1 << MAX_CORNERS] {
    let mut table = [[0u8; MAX_CORNERS]; 1 << MAX_CORNERS];
    let mut usable = 0;
    while usable < 1 << MAX_CORNERS {
        let mut start = 0;
        while start < MAX_CORNERS {
            // Grow the set by every usable neighbour until it no longer grows.
            let mut set = 1u8 << start;
            loop {
                let mut grown = set;
                let mut m = 0;
                while m < MAX_CORNERS {
                    if (set >> m) & 1 == 1 {
                        let mut k = 0;
                        while k < 3 {
                            let o = m ^ (1 << k);
                            if (usable >> o) & 1 == 1 {
                                grown |= 1 << o;
                            }
                            k += 1;
                        }
                    }
                    m += 1;
                }
                if grown == set {
                    break;
                }
                set = grown;
            }
            table[usable][start] = set;
            start += 1;
        }
        usable += 1;
    }
    table
}

/// The usable corners of a cell.
struct Corners {
    index: [usize; MAX_CORNERS],
    weight: [f64; MAX_CORNERS],
    len: usize,
}

/// How to evaluate the field at a point between nodes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case", tag = "method")]
pub enum Sampling {
    /// Multilinear interpolation of the corner directions of the point's cell
    /// (the default: 2^D lookups).
    #[default]
    Bilinear,
    /// The paper's Eq. 6: inverse-distance weights over the `k` nearest free nodes
    /// (k = 24 in the paper), found by index arithmetic in the 5^D block around the
    /// point.
    Idw {
        /// Number of nodes.
        k: usize,
    },
    /// The paper's per-cell value: the average of the cell's corner directions,
    /// constant over the cell.
    Cell,
}

impl<const D: usize> Field<D> {
    /// The governing direction at point `p`: a unit vector, the zero vector on target
    /// nodes, `None` where `p` is not in the free space connected to the target (its
    /// nearest node is an obstacle, unreachable, or outside the map).
    ///
    /// At a node, every method returns exactly that node's direction.
    ///
    /// # Example
    /// ```
    /// use swarmsteer_core::{FieldParams, FieldSolver, Grid2, Sampling, Target};
    /// let g = Grid2::new([20, 9], &[true; 180]).unwrap();
    /// let field = FieldSolver::new(g, FieldParams::default()).unwrap()
    ///     .solve(&Target::point([2.0, 4.0])).unwrap();
    /// let f = field.sample([15.3, 4.0], Sampling::Bilinear).unwrap();
    /// assert!(f[0] < -0.9, "points back towards the target: {f:?}");
    /// ```
    pub fn sample(&self, p: [f64; D], sampling: Sampling) -> Option<[f64; D]> {
        let near = self.grid.nearest_node(p)?;
        let ni = self.grid.layout().index_signed(near);
        if !self.distance[ni].is_finite() {
            return None;
        }
        let at_node = (0..D).all(|k| p[k] == near[k] as f64);
        if at_node || self.is_target[ni] {
            return Some(self.direction[ni]);
        }
        let v = match sampling {
            Sampling::Bilinear => self.cell_blend(p, true),
            Sampling::Cell => self.cell_blend(p, false),
            Sampling::Idw { k } => self.idw(p, near, k.max(1)),
        };
        Some(normalise(v).unwrap_or(self.direction[ni]))
    }

    /// Interpolate an arbitrary per-node quantity (δ here) bilinearly within the
    /// point's cell, with the same wall rule as [`Field::sample`].
    pub fn distance_at_point(&self, p: [f64; D]) -> Option<f64> {
        let near = self.grid.nearest_node(p)?;
        let ni = self.grid.layout().index_signed(near);
        if !self.distance[ni].is_finite() {
            return None;
        }
        let c = self.cell_corners(p);
        let (mut s, mut w) = (0.0, 0.0);
        for (&i, &wt) in c.index[..c.len].iter().zip(&c.weight[..c.len]) {
            s += wt * self.distance[i];
            w += wt;
        }
        Some(if w > 0.0 { s / w } else { self.distance[ni] })
    }

    /// The usable corners of `p`'s cell (padded indices) with multilinear weights:
    /// the corners connected to the nearest one through usable corners of the cell.
    /// No allocation: at most [`MAX_CORNERS`] corners (grids of up to 3 dimensions).
    fn cell_corners(&self, p: [f64; D]) -> Corners {
        assert!(D <= 3, "sampling supports grids of up to 3 dimensions");
        let layout = self.grid.layout();
        let mut base = [0isize; D];
        let mut frac = [0.0; D];
        for k in 0..D {
            base[k] = crate::grid::floor_to_isize(p[k]);
            frac[k] = p[k] - base[k] as f64;
        }
        let n = 1usize << D;
        let mut index = [0usize; MAX_CORNERS];
        let mut usable = [false; MAX_CORNERS];
        for m in 0..n {
            let mut c = base;
            for (k, ck) in c.iter_mut().enumerate() {
                *ck = ck.saturating_add(((m >> k) & 1) as isize);
            }
            if layout.contains(c) {
                index[m] = layout.index_signed(c);
                usable[m] = self.distance[index[m]].is_finite();
            }
        }
        let start = (0..D).fold(0usize, |m, k| m | (usize::from(frac[k] >= 0.5) << k));
        let mask = (0..n).fold(0usize, |acc, m| acc | (usize::from(usable[m]) << m));
        // The corners connected to the nearest one through usable corners (all of
        // them in the common case, a cell away from walls).
        let reached = if usable[start] {
            REACHED[mask][start]
        } else {
            0
        };
        let mut out = Corners {
            index: [0; MAX_CORNERS],
            weight: [0.0; MAX_CORNERS],
            len: 0,
        };
        for m in (0..n).filter(|&m| (reached >> m) & 1 == 1) {
            let mut w = 1.0;
            for (k, f) in frac.iter().enumerate() {
                w *= if (m >> k) & 1 == 1 { *f } else { 1.0 - f };
            }
            out.index[out.len] = index[m];
            out.weight[out.len] = w;
            out.len += 1;
        }
        out
    }

    /// Direction and remaining distance at `p` in one pass (what the steering needs per
    /// robot): `(sample(p, Bilinear), distance_at_point(p))`.
    pub fn sample_with_distance(&self, p: [f64; D]) -> Option<([f64; D], f64)> {
        self.sample_near(p).map(|(dir, dist, _)| (dir, dist))
    }

    /// [`Field::sample_with_distance`] and whether `p`'s nearest node is on ∂Ω
    /// ([`crate::Grid::is_boundary`]): every feature of a robot in one pass.
    pub(crate) fn sample_robot(&self, p: [f64; D]) -> Option<([f64; D], f64, bool)> {
        let (dir, dist, ni) = self.sample_near(p)?;
        Some((dir, dist, self.grid.depth_padded()[ni] == 1))
    }

    /// [`Field::sample_with_distance`] and the padded index of `p`'s nearest node.
    #[inline]
    fn sample_near(&self, p: [f64; D]) -> Option<([f64; D], f64, usize)> {
        if let Some((v, dist, ni, at_node)) = self.blend_full_cell(p) {
            let dir = if at_node || self.is_target[ni] {
                self.direction[ni]
            } else {
                normalise(v).unwrap_or(self.direction[ni])
            };
            return Some((dir, dist, ni));
        }
        let near = self.grid.nearest_node(p)?;
        let ni = self.grid.layout().index_signed(near);
        if !self.distance[ni].is_finite() {
            return None;
        }
        let c = self.cell_corners(p);
        let (mut v, mut d, mut w) = ([0.0; D], 0.0, 0.0);
        for (&i, &wt) in c.index[..c.len].iter().zip(&c.weight[..c.len]) {
            for (vk, dk) in v.iter_mut().zip(self.direction[i]) {
                *vk += wt * dk;
            }
            d += wt * self.distance[i];
            w += wt;
        }
        let dist = if w > 0.0 { d / w } else { self.distance[ni] };
        let at_node = (0..D).all(|k| p[k] == near[k] as f64);
        let dir = if at_node || self.is_target[ni] {
            self.direction[ni]
        } else {
            normalise(v).unwrap_or(self.direction[ni])
        };
        Some((dir, dist, ni))
    }

    /// The common case of [`Field::sample_with_distance`], a cell whose corners are all
    /// usable (away from walls), without the bookkeeping of [`Self::cell_corners`]:
    /// the blended direction (not normalised), the blended δ, the nearest node's index
    /// and whether `p` is exactly on it. `None` when any corner is not usable or the
    /// cell is not inside the map.
    #[inline]
    fn blend_full_cell(&self, p: [f64; D]) -> Option<([f64; D], f64, usize, bool)> {
        let layout = self.grid.layout();
        let mut base = [0isize; D];
        let mut upper = [0isize; D];
        let mut frac = [0.0; D];
        for k in 0..D {
            if !p[k].is_finite() {
                return None;
            }
            base[k] = crate::grid::floor_to_isize(p[k]);
            upper[k] = base[k].saturating_add(1);
            frac[k] = p[k] - base[k] as f64;
        }
        if !layout.contains(base) || !layout.contains(upper) {
            return None;
        }
        let first = layout.index_signed(base);
        let (mut v, mut d, mut wsum) = ([0.0; D], 0.0, 0.0);
        for m in 0..(1usize << D) {
            let mut i = first;
            let mut w = 1.0;
            for k in 0..D {
                if (m >> k) & 1 == 1 {
                    i += layout.strides[k];
                    w *= frac[k];
                } else {
                    w *= 1.0 - frac[k];
                }
            }
            let dist = self.distance[i];
            if !dist.is_finite() {
                return None;
            }
            d += w * dist;
            wsum += w;
            for (vk, dk) in v.iter_mut().zip(self.direction[i]) {
                *vk += w * dk;
            }
        }
        let mut near = first;
        let mut at_node = true;
        for k in 0..D {
            // The nearest node rounds half away from zero; coordinates here are ≥ 0.
            if frac[k] >= 0.5 {
                near += layout.strides[k];
                at_node &= frac[k] == 1.0;
            } else {
                at_node &= frac[k] == 0.0;
            }
        }
        Some((v, d / wsum, near, at_node))
    }

    fn cell_blend(&self, p: [f64; D], weighted: bool) -> [f64; D] {
        let c = self.cell_corners(p);
        let mut v = [0.0; D];
        for (&i, &w) in c.index[..c.len].iter().zip(&c.weight[..c.len]) {
            let w = if weighted { w } else { 1.0 };
            for (vk, dk) in v.iter_mut().zip(self.direction[i]) {
                *vk += w * dk;
            }
        }
        v
    }

    fn idw(&self, p: [f64; D], near: [isize; D], k: usize) -> [f64; D] {
        let layout = self.grid.layout();
        let mut cand: Vec<(f64, usize)> = box_offsets::<D>(2)
            .into_iter()
            .filter_map(|o| {
                let mut c = near;
                for j in 0..D {
                    c[j] += o[j];
                }
                if !layout.contains(c) {
                    return None;
                }
                let i = layout.index_signed(c);
                if !self.distance[i].is_finite() || !self.visible(p, c) {
                    return None;
                }
                let d: f64 = (0..D)
                    .map(|j| (p[j] - c[j] as f64).powi(2))
                    .sum::<f64>()
                    .sqrt();
                Some((d, i))
            })
            .collect();
        cand.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        cand.truncate(k);
        let mut v = [0.0; D];
        for (d, i) in cand {
            let w = 1.0 / d.max(1e-12);
            for (vk, dk) in v.iter_mut().zip(self.direction[i]) {
                *vk += w * dk;
            }
        }
        v
    }

    /// Whether the segment from `p` to node `c` stays in free space (checked every
    /// quarter cell).
    fn visible(&self, p: [f64; D], c: [isize; D]) -> bool {
        let len: f64 = (0..D)
            .map(|j| (p[j] - c[j] as f64).powi(2))
            .sum::<f64>()
            .sqrt();
        let steps = (len * 4.0).ceil() as usize;
        (0..=steps).all(|s| {
            let t = if steps == 0 {
                1.0
            } else {
                s as f64 / steps as f64
            };
            let mut q = p;
            for j in 0..D {
                q[j] += t * (c[j] as f64 - p[j]);
            }
            self.grid.point_is_free(q)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The corners reachable from `start` through `usable` by a plain search over
    /// the edges of a `d`-cube.
    fn search(usable: usize, start: usize, d: usize) -> u8 {
        let mut set = 0u8;
        let mut stack = vec![start];
        while let Some(m) = stack.pop() {
            if (set >> m) & 1 == 1 {
                continue;
            }
            set |= 1 << m;
            for k in 0..d {
                let o = m ^ (1 << k);
                if (usable >> o) & 1 == 1 {
                    stack.push(o);
                }
            }
        }
        set
    }

    #[test]
    fn the_corner_table_is_the_connected_set_of_squares_and_cubes() {
        for (d, corners) in [(2, 4), (3, 8)] {
            for usable in 0..1usize << corners {
                for start in (0..corners).filter(|&s| (usable >> s) & 1 == 1) {
                    assert_eq!(
                        REACHED[usable][start],
                        search(usable, start, d),
                        "{d}-D, usable {usable:#010b}, start {start}"
                    );
                }
            }
        }
        // Two opposite corners of a square are not connected on their own.
        assert_eq!(REACHED[0b1001][0], 0b0001);
        assert_eq!(REACHED[0b1011][0], 0b1011);
    }
}
