//! Moving a robot through free space without ever entering an obstacle.
//!
//! Free space is the union of the unit boxes of the free nodes (a point belongs to
//! its nearest node, see [`Grid::point_is_free`]). A move walks the boxes its
//! segment passes through in order (a digital differential analyser), so it cannot
//! skip a wall however thin. Where the segment passes exactly through a corner, the
//! axes are crossed one after the other, so a robot never squeezes between two
//! obstacle boxes that touch only at a corner.
//!
//! Walls are smooth surfaces, not their pixel staircase: a robot in a boundary box
//! (a free pixel next to a wall) that is pushed into the wall loses the component of
//! its move along the wall's normal ([`WallNormals`]) and slides on with the
//! tangential rest. Where that tangential move still meets a pixel face, the robot
//! stops at the face and
//! * if the face is the riser of a one-pixel step (the box beyond the obstacle, along
//!   the move's main tangential axis, is free), it climbs the step along the face,
//!   spending as much of the move as it climbs, and slides on;
//! * otherwise (a concave corner, a pixel wall the normal does not see, a node with
//!   no normal) the rest of the move is treated as for a staircase: the component
//!   across the face is lost, the rest slides along it, and the smooth normal is not
//!   used again in this move. So a robot pushed into a concave corner stays put.
//!
//! Every sub-move is walked box by box, so the guarantee holds whatever the normals.

use super::walls::{WallNormals, dot};
use crate::grid::Grid;

/// How far inside its box a robot stopped by a wall is kept.
const SKIN: f64 = 1e-7;

/// Below this length a remaining move is dropped.
const NEGLIGIBLE: f64 = 1e-12;

/// A robot in a boundary box that is not yet stopped by a pixel face is pressed into
/// the smooth wall only if its move points into it by more than this (the sine of
/// about 1°): a move along a straight wall is not disturbed by the noise of its normal.
const GRAZING: f64 = 0.02;

/// Move from `p` by `v`, sliding along walls. `p` must be in free space; the result
/// is in free space and no obstacle box is crossed on the way.
///
/// # Example
/// ```
/// use swarmsteer_core::{Grid2, sim::slide};
/// // A wall at x = 20 (one pixel thick) across a 40×40 map.
/// let free: Vec<bool> = (0..1600).map(|i| i % 40 != 20).collect();
/// let g = Grid2::new([40, 40], &free).unwrap();
/// let q = slide(&g, [18.0, 20.0], [3.0, 1.0]);
/// assert!(q[0] < 19.5 && (q[1] - 21.0).abs() < 1e-6, "{q:?}: stopped at the wall, slid down");
/// ```
pub fn slide<const D: usize>(grid: &Grid<D>, p: [f64; D], v: [f64; D]) -> [f64; D] {
    slide_with_contact(grid, p, v).0
}

/// [`slide`], also saying whether the move was stopped by a wall (the robot touched
/// it during this step: it was pushed into a wall, smooth or pixel).
///
/// # Performance
/// A move of at most one box per axis that meets no wall costs a handful of lookups;
/// the first move that meets a wall builds the grid's [`WallNormals`].
pub fn slide_with_contact<const D: usize>(
    grid: &Grid<D>,
    p: [f64; D],
    v: [f64; D],
) -> ([f64; D], bool) {
    if let Some(q) = free_short_move(grid, p, v) {
        return (q, false);
    }
    slide_legs(grid, p, v, |_| {})
}

/// [`slide_with_contact`], with the path: `p`, then the end of every straight
/// sub-move (the last point is the result). Every segment between consecutive points
/// lies in free space. For tests and drawings.
pub fn slide_path<const D: usize>(
    grid: &Grid<D>,
    p: [f64; D],
    v: [f64; D],
) -> (Vec<[f64; D]>, bool) {
    let mut path = vec![p];
    if let Some(q) = free_short_move(grid, p, v) {
        path.push(q);
        return (path, false);
    }
    let (_, contact) = slide_legs(grid, p, v, |q| path.push(q));
    (path, contact)
}

/// The walk: straight sub-moves (legs) from wall to wall; `leg_end` sees where each ends.
fn slide_legs<const D: usize>(
    grid: &Grid<D>,
    p: [f64; D],
    v: [f64; D],
    mut leg_end: impl FnMut([f64; D]),
) -> ([f64; D], bool) {
    let walls = grid.wall_normals();
    let mut p = p;
    // What is left of the commanded move, before the smooth wall takes its part.
    let mut rest = v;
    let mut smooth = true;
    let mut contact = false;
    for _ in 0..4 * D + 2 {
        let Some(c) = grid.nearest_node(p) else {
            break;
        };
        let mut v = rest;
        let grazing = if contact { 0.0 } else { GRAZING };
        let projected = smooth && press_against(walls, grid, c, p, &mut v, grazing);
        contact |= projected;
        if dot(v, v) < NEGLIGIBLE * NEGLIGIBLE {
            break;
        }
        match walk(grid, p, v, c) {
            Leg::Free(q, c) => {
                p = clamp_to_box(q, c);
                leg_end(p);
                break;
            }
            Leg::Blocked { axis, t, at } => {
                contact = true;
                for j in 0..D {
                    p[j] += t * v[j];
                    v[j] *= 1.0 - t;
                }
                p = clamp_to_box(p, at);
                leg_end(p);
                if projected {
                    if let Some((j, climb)) = riser(grid, p, at, axis, v) {
                        let len = dot(v, v).sqrt();
                        let climb = climb.min(len);
                        let mut up = [0.0; D];
                        up[j] = climb * v[j].signum();
                        if let Leg::Free(q, c) = walk(grid, p, up, at) {
                            p = clamp_to_box(q, c);
                            leg_end(p);
                            rest = v.map(|x| x * (len - climb) / len);
                            continue;
                        }
                    }
                    // Not a step the smooth wall explains: a staircase from here on.
                    smooth = false;
                }
                for x in rest.iter_mut() {
                    *x *= 1.0 - t;
                }
                rest[axis] = 0.0;
            }
        }
    }
    (p, contact)
}

/// Remove from `v` its component into the smooth wall at node `c` beyond the wall's
/// plane, if `c` has a normal and `v` points into the wall (by more than `grazing`
/// times its length): a robot at `p` may still approach the plane, not cross it.
/// Returns whether anything was removed.
#[inline]
fn press_against<const D: usize>(
    walls: &WallNormals<D>,
    grid: &Grid<D>,
    c: [isize; D],
    p: [f64; D],
    v: &mut [f64; D],
    grazing: f64,
) -> bool {
    let Some((n, gap)) = walls.plane_at(grid.layout().index_signed(c), p) else {
        return false;
    };
    let vn = dot(*v, n);
    if vn >= -grazing * dot(*v, *v).sqrt() {
        return false;
    }
    // Stop short of the plane by more than the skin, so that a leg never ends on a face.
    let keep = vn.max(-(gap - 2.0 * SKIN).max(0.0));
    if keep <= vn {
        return false;
    }
    for k in 0..D {
        v[k] += (keep - vn) * n[k];
    }
    true
}

/// A robot at `p` in box `c`, moving by `v`, is stopped by the face of `c` across
/// `axis`. If that obstacle is a one-pixel step along the main other axis of `v`
/// (`j`: the box beside `c` and the box beside the obstacle are free), the axis and
/// how far to move along it to be past the step.
fn riser<const D: usize>(
    grid: &Grid<D>,
    p: [f64; D],
    c: [isize; D],
    axis: usize,
    v: [f64; D],
) -> Option<(usize, f64)> {
    let j = (0..D)
        .filter(|&j| j != axis && v[j] != 0.0)
        .max_by(|&a, &b| v[a].abs().total_cmp(&v[b].abs()))?;
    let s = v[j].signum();
    let mut beside = c;
    beside[j] += s as isize;
    let mut beyond = beside;
    beyond[axis] += v[axis].signum() as isize;
    if !grid.is_free(beside) || !grid.is_free(beyond) {
        return None;
    }
    let face = c[j] as f64 + 0.5 * s;
    Some((j, (face - p[j]) * s + 2.0 * SKIN))
}

/// One straight sub-move walked box by box.
enum Leg<const D: usize> {
    /// The whole move is free; it ends at the point in the box.
    Free([f64; D], [isize; D]),
    /// The face of box `at` across `axis` is reached at parameter `t` ∈ [0, 1] and
    /// the box beyond is an obstacle (or outside the map).
    Blocked { axis: usize, t: f64, at: [isize; D] },
}

/// Walk the boxes of the segment `p + t v`, `t` ∈ [0, 1], from box `c`.
fn walk<const D: usize>(grid: &Grid<D>, p: [f64; D], v: [f64; D], c: [isize; D]) -> Leg<D> {
    let mut c = c;
    // Parameter t at which the segment leaves the current box along each axis.
    let mut t_next = [f64::INFINITY; D];
    let mut t_step = [f64::INFINITY; D];
    for k in 0..D {
        if v[k] != 0.0 {
            let face = c[k] as f64 + 0.5 * v[k].signum();
            t_next[k] = (face - p[k]) / v[k];
            t_step[k] = 1.0 / v[k].abs();
        }
    }
    loop {
        let (k, t) = t_next
            .iter()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |(bk, bt), (k, &t)| if t < bt { (k, t) } else { (bk, bt) },
            );
        if t > 1.0 {
            let mut q = p;
            for j in 0..D {
                q[j] += v[j];
            }
            return Leg::Free(q, c);
        }
        let mut n = c;
        n[k] += v[k].signum() as isize;
        if grid.is_free(n) {
            c = n;
            t_next[k] += t_step[k];
        } else {
            return Leg::Blocked {
                axis: k,
                t: t.max(0.0),
                at: c,
            };
        }
    }
}

/// The common case, done without walking: a move of at most one box per axis whose
/// boxes (every node between the start's and the end's nearest nodes) are all free,
/// and that does not push into the smooth wall of a boundary box, ends at `p + v`.
/// `None` when a wall may be in the way.
#[inline]
fn free_short_move<const D: usize>(grid: &Grid<D>, p: [f64; D], v: [f64; D]) -> Option<[f64; D]> {
    let c0 = grid.nearest_node(p)?;
    let depth = grid.depth(c0);
    if depth == 1 {
        let n = grid.wall_normals().normal(grid, c0);
        if n.is_some_and(|n| dot(v, n) < -GRAZING * dot(v, v).sqrt()) {
            return None;
        }
    }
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
    // Every combination of start and end coordinates (at most 2^D nodes). From a
    // node of depth 3 they are all free when at most two axes change: its axis
    // neighbours are free and not on ∂Ω, so all of theirs are free too.
    if depth == 3 && differ.iter().filter(|&&d| d).count() <= 2 {
        return Some(clamp_to_box(q, c1));
    }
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
        // A wall at x = 20 across a 40×40 map.
        let free: Vec<bool> = (0..1600).map(|i| i % 40 != 20).collect();
        let g = Grid2::new([40, 40], &free).unwrap();
        assert!(!slide_with_contact(&g, [17.0, 20.0], [1.0, 0.5]).1);
        assert!(slide_with_contact(&g, [19.0, 20.0], [1.0, 0.5]).1);
        // Along the wall, not into it: no contact.
        assert!(!slide_with_contact(&g, [19.4, 20.0], [0.0, 1.0]).1);
        assert!(!slide_with_contact(&g, [19.4, 20.0], [0.0, 3.0]).1);
    }

    #[test]
    fn pushed_straight_into_a_wall_a_robot_does_not_drift() {
        let free: Vec<bool> = (0..1600).map(|i| i % 40 != 20).collect();
        let g = Grid2::new([40, 40], &free).unwrap();
        let mut p = [17.3, 20.2];
        for _ in 0..50 {
            let (q, _) = slide_with_contact(&g, p, [1.0, 0.0]);
            assert!(g.point_is_free(q) && q[0] > p[0] - 1e-12, "{q:?}");
            assert!((q[1] - 20.2).abs() < 1e-12, "drifted along the wall: {q:?}");
            p = q;
        }
        assert!(p[0] > 19.5 - 1e-6, "{p:?} reached the wall");
    }

    #[test]
    fn a_deep_node_does_not_vouch_for_the_far_corner_of_a_cube() {
        // 3-D: only the node (4, 4, 4) is an obstacle, so (3, 3, 3) is deep (depth 3)
        // but the box diagonally across all three axes is blocked.
        let free: Vec<bool> = (0..343).map(|i| i != 4 + 7 * 4 + 49 * 4).collect();
        let g = Grid::<3>::new([7, 7, 7], &free).unwrap();
        assert_eq!(g.depth([3, 3, 3]), 3);
        let q = slide(&g, [3.0, 3.0, 3.0], [0.8, 0.8, 0.8]);
        assert!(g.point_is_free(q), "{q:?}");
        assert_ne!(g.nearest_node(q), Some([4, 4, 4]), "{q:?}");
        // Two axes from the same node are free, and the move is exact.
        assert_eq!(
            slide(&g, [3.0, 3.0, 3.0], [0.75, 0.75, 0.0]),
            [3.75, 3.75, 3.0]
        );
    }

    #[test]
    fn in_a_concave_corner_a_robot_stays_put() {
        // Floor at y ≥ 30 and a wall at x ≥ 30; the corner node is (29, 29).
        let free: Vec<bool> = (0..1600).map(|i| i % 40 < 30 && i / 40 < 30).collect();
        let g = Grid2::new([40, 40], &free).unwrap();
        let corner = [29.5 - 1e-7, 29.5 - 1e-7];
        for v in [
            [1.0, 1.0],
            [1.0, 0.0],
            [0.0, 1.0],
            [1.0, 0.3],
            [0.3, 1.0],
            [5.0, 2.0],
        ] {
            let q = slide(&g, corner, v);
            assert!(
                (q[0] - corner[0]).abs() < 1e-6 && (q[1] - corner[1]).abs() < 1e-6,
                "{v:?}: {q:?}"
            );
        }
        // Driven into it from afar, it ends there and stays.
        let mut p = [20.0, 25.0];
        for _ in 0..40 {
            p = slide(&g, p, [0.8, 0.6]);
        }
        let q = slide(&g, p, [0.8, 0.6]);
        assert!(
            (q[0] - p[0]).abs() < 1e-9 && (q[1] - p[1]).abs() < 1e-9,
            "{p:?} -> {q:?}"
        );
        assert!(p[0] > 28.5 && p[1] > 28.5, "{p:?}");
    }

    /// A 400×200 map whose obstacle is the half-plane below a line rising at `deg`
    /// (image coordinates, y down), rasterised by pixel centres.
    fn inclined_wall(deg: f64) -> (Grid2, impl Fn(f64) -> f64) {
        let (w, h) = (400usize, 200usize);
        let slope = deg.to_radians().tan();
        let line = move |x: f64| 180.0 - x * slope;
        let free: Vec<bool> = (0..w * h)
            .map(|i| ((i / w) as f64) <= line((i % w) as f64))
            .collect();
        (Grid2::new([w, h], &free).unwrap(), line)
    }

    /// Push a robot standing on the wall horizontally into it, `steps` steps of 1 px;
    /// the distance it covers. Checks every leg on the way.
    fn slide_into(g: &Grid2, line: impl Fn(f64) -> f64, steps: usize) -> f64 {
        let p0 = [20.0, line(20.0).floor()];
        assert!(g.is_boundary(g.nearest_node(p0).unwrap()), "{p0:?}");
        let mut p = p0;
        for _ in 0..steps {
            let (path, _) = slide_path(g, p, [1.0, 0.0]);
            assert_legs_free(g, &path);
            p = *path.last().unwrap();
            assert_eq!(p, slide(g, path[0], [1.0, 0.0]));
        }
        ((p[0] - p0[0]).powi(2) + (p[1] - p0[1]).powi(2)).sqrt()
    }

    fn assert_legs_free(g: &Grid2, path: &[[f64; 2]]) {
        for w in path.windows(2) {
            for s in 0..=64 {
                let t = s as f64 / 64.0;
                let r = [
                    w[0][0] + t * (w[1][0] - w[0][0]),
                    w[0][1] + t * (w[1][1] - w[0][1]),
                ];
                assert!(
                    g.point_is_free(r),
                    "{:?} -> {:?} crosses a wall",
                    w[0],
                    w[1]
                );
            }
        }
    }

    #[test]
    fn robots_slide_along_inclined_walls_as_along_smooth_ones() {
        for (deg, least) in [(20.0, 90.0), (10.0, 95.0), (5.0, 98.0)] {
            let (g, line) = inclined_wall(deg);
            let d = slide_into(&g, line, 100);
            let smooth = 100.0 * f64::cos(f64::to_radians(deg));
            eprintln!("{deg}°: {d:.2} px (smooth wall {smooth:.2})");
            assert!(d >= least && d <= smooth + 1e-9, "{deg}°: {d}");
        }
    }

    #[test]
    fn the_map_edge_is_a_wall() {
        let g = Grid2::new([4, 4], &[true; 16]).unwrap();
        let q = slide(&g, [3.0, 1.0], [2.0, 1.0]);
        let moved = ((q[0] - 3.0).powi(2) + (q[1] - 1.0).powi(2)).sqrt();
        assert!(q[0] < 3.5 && q[1] > 1.0 && moved <= 5f64.sqrt(), "{q:?}");
        let q = slide(&g, [0.0, 0.0], [-1.0, -1.0]);
        assert!(g.point_is_free(q));
    }
}
