//! Moving a robot through free space without ever entering an obstacle.
//!
//! Free space is the union of the unit boxes of the free nodes (a point belongs to
//! its nearest node, see [`Grid::point_is_free`]). A move walks the boxes its
//! segment passes through in order (a digital differential analyser), so it cannot
//! skip a wall however thin; when the next box is an obstacle (or outside the map)
//! the robot stops at the shared face, loses the velocity component across it and
//! slides on with the rest. Where the segment passes exactly through a corner, the
//! axes are crossed one after the other, so a robot never squeezes between two
//! obstacle boxes that touch only at a corner.

use crate::grid::Grid;

/// How far inside its box a robot stopped by a wall is kept.
const SKIN: f64 = 1e-7;

/// Move from `p` by `v`, sliding along walls. `p` must be in free space; the result
/// is in free space and no obstacle box is crossed on the way.
///
/// # Example
/// ```
/// use swarmsteer_core::{Grid2, sim::slide};
/// // A wall at x = 2 (one pixel thick).
/// let free: Vec<bool> = (0..25).map(|i| i % 5 != 2).collect();
/// let g = Grid2::new([5, 5], &free).unwrap();
/// let q = slide(&g, [1.0, 1.0], [3.0, 1.0]);
/// assert!(q[0] < 1.5 && (q[1] - 2.0).abs() < 1e-12, "{q:?}: stopped at the wall, slid down");
/// ```
pub fn slide<const D: usize>(grid: &Grid<D>, p: [f64; D], v: [f64; D]) -> [f64; D] {
    slide_with_contact(grid, p, v).0
}

/// [`slide`], also saying whether the move was stopped by a wall (the robot touched
/// it during this step).
pub fn slide_with_contact<const D: usize>(
    grid: &Grid<D>,
    p: [f64; D],
    v: [f64; D],
) -> ([f64; D], bool) {
    if let Some(q) = free_short_move(grid, p, v) {
        return (q, false);
    }
    let mut p = p;
    let mut v = v;
    let mut contact = false;
    for _ in 0..=D {
        if v.iter().all(|&x| x == 0.0) {
            break;
        }
        let Some(mut c) = grid.nearest_node(p) else {
            return (p, contact);
        };
        // Parameter t at which the segment p + t v leaves the current box along each axis.
        let mut t_next = [f64::INFINITY; D];
        let mut t_step = [f64::INFINITY; D];
        for k in 0..D {
            if v[k] != 0.0 {
                let face = c[k] as f64 + 0.5 * v[k].signum();
                t_next[k] = (face - p[k]) / v[k];
                t_step[k] = 1.0 / v[k].abs();
            }
        }
        let blocked = loop {
            let (k, t) = t_next
                .iter()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |(bk, bt), (k, &t)| if t < bt { (k, t) } else { (bk, bt) },
                );
            if t > 1.0 {
                break None;
            }
            let mut n = c;
            n[k] += v[k].signum() as isize;
            if grid.is_free(n) {
                c = n;
                t_next[k] += t_step[k];
            } else {
                break Some((k, t.max(0.0)));
            }
        };
        match blocked {
            None => {
                for k in 0..D {
                    p[k] += v[k];
                }
                return (clamp_to_box(p, c), contact);
            }
            Some((k, t)) => {
                contact = true;
                for j in 0..D {
                    p[j] += t * v[j];
                    v[j] *= 1.0 - t;
                }
                v[k] = 0.0;
                p = clamp_to_box(p, c);
            }
        }
    }
    (p, contact)
}

/// The common case, done without walking: a move of at most one box per axis whose
/// boxes (every node between the start's and the end's nearest nodes) are all free
/// ends at `p + v`. `None` when a wall may be in the way.
#[inline]
fn free_short_move<const D: usize>(grid: &Grid<D>, p: [f64; D], v: [f64; D]) -> Option<[f64; D]> {
    let c0 = grid.nearest_node(p)?;
    let mut q = p;
    for k in 0..D {
        q[k] += v[k];
    }
    let c1 = grid.nearest_node(q)?;
    let mut differ = [false; D];
    for k in 0..D {
        match c1[k] - c0[k] {
            0 => {}
            -1 | 1 => differ[k] = true,
            _ => return None,
        }
    }
    // Every combination of start and end coordinates (at most 2^D nodes).
    for m in 0..(1usize << D) {
        if (0..D).any(|k| (m >> k) & 1 == 1 && !differ[k]) {
            continue;
        }
        let mut c = c0;
        for k in 0..D {
            if (m >> k) & 1 == 1 {
                c[k] = c1[k];
            }
        }
        if !grid.is_free(c) {
            return None;
        }
    }
    // Strictly inside the final box, as the walk would leave it.
    Some(clamp_to_box(q, c1))
}

/// Keep `p` strictly inside the box of node `c`.
fn clamp_to_box<const D: usize>(mut p: [f64; D], c: [isize; D]) -> [f64; D] {
    for k in 0..D {
        let m = c[k] as f64;
        p[k] = p[k].clamp(m - 0.5 + SKIN, m + 0.5 - SKIN);
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid2;

    #[test]
    fn a_diagonal_wall_of_touching_pixels_is_not_crossed() {
        // Obstacles at (1,0) and (0,1) touch at a corner; (1,1) is free.
        let free = vec![true, false, true, false, true, true, true, true, true];
        let g = Grid2::new([3, 3], &free).unwrap();
        let q = slide(&g, [0.0, 0.0], [1.0, 1.0]);
        assert_eq!(g.nearest_node(q), Some([0, 0]), "{q:?}");
    }

    #[test]
    fn long_moves_cannot_tunnel_through_thin_walls() {
        let free: Vec<bool> = (0..100).map(|i| i % 10 != 5).collect();
        let g = Grid2::new([10, 10], &free).unwrap();
        for dy in [-3.0, 0.0, 0.7, 4.0] {
            let q = slide(&g, [2.0, 5.0], [7.0, dy]);
            assert!(q[0] < 4.5 && g.point_is_free(q), "{q:?}");
        }
        // Free moves are exact.
        assert_eq!(slide(&g, [1.0, 1.0], [2.0, 0.25]), [3.0, 1.25]);
    }

    #[test]
    fn contact_is_reported_only_when_a_wall_stops_the_move() {
        let free: Vec<bool> = (0..100).map(|i| i % 10 != 5).collect();
        let g = Grid2::new([10, 10], &free).unwrap();
        assert!(!slide_with_contact(&g, [2.0, 5.0], [1.0, 0.5]).1);
        assert!(slide_with_contact(&g, [4.0, 5.0], [1.0, 0.5]).1);
        // Along the wall, not into it: no contact.
        assert!(!slide_with_contact(&g, [4.4, 5.0], [0.0, 1.0]).1);
    }

    #[test]
    fn the_map_edge_is_a_wall() {
        let g = Grid2::new([4, 4], &[true; 16]).unwrap();
        let q = slide(&g, [3.0, 1.0], [2.0, 1.0]);
        assert!(q[0] < 3.5 && (q[1] - 2.0).abs() < 1e-9, "{q:?}");
        let q = slide(&g, [0.0, 0.0], [-1.0, -1.0]);
        assert!(g.point_is_free(q));
    }
}
