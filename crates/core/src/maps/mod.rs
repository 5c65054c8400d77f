//! Built-in maps: the paper's channel shapes and generated benchmark maps.
//!
//! All maps are drawn from simple shapes (capsules, disks, rectangles) so that they need
//! no input files; the shapes match the example maps shipped with the scenarios.
//!
//! * [`branch`], [`serpentine`], [`scattered_disks`] — fixed shapes ([`BuiltinMap`]);
//! * [`vessel()`] — a seeded vessel-like branching tree, and [`maze()`] — a seeded maze
//!   with optional loops, both [`GeneratedMap`]s that know their dead ends.
//!
//! ```
//! use swarmsteer_core::maps::{maze, vessel};
//!
//! let tree = vessel(200, 3)?;
//! assert!(tree.tips.len() >= 16);
//! let m = maze(120, 3, 4, 0.05)?;
//! let [x, y] = m.target.map(|v| v as usize);
//! assert!(m.canvas.free[y * m.canvas.width + x]);
//! assert!(maze(120, 3, 0, 0.0).is_err());
//! # Ok::<(), swarmsteer_core::CoreError>(())
//! ```

mod maze;
mod vessel;

pub use maze::{MAX_CORRIDOR, maze};
pub use vessel::vessel;

use std::collections::VecDeque;

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use crate::error::CoreError;
use crate::grid::Grid2;

/// A map being drawn: `free[y * width + x]`.
#[derive(Debug, Clone)]
pub struct Canvas {
    /// Width in nodes.
    pub width: usize,
    /// Height in nodes.
    pub height: usize,
    /// Row-major free mask.
    pub free: Vec<bool>,
}

impl Canvas {
    /// A canvas filled with `free`.
    pub fn new(width: usize, height: usize, free: bool) -> Self {
        Self {
            width,
            height,
            free: vec![free; width * height],
        }
    }

    /// Set every node within `radius` of the segment `a`–`b` to `value`.
    pub fn capsule(&mut self, a: [f64; 2], b: [f64; 2], radius: f64, value: bool) {
        let free = &mut self.free;
        capsule_nodes(self.width, self.height, a, b, radius, |i| free[i] = value);
    }

    /// Set every node with `x0 ≤ x < x1`, `y0 ≤ y < y1` to `value` (clipped to the
    /// canvas).
    pub fn rect(&mut self, [x0, y0]: [usize; 2], [x1, y1]: [usize; 2], value: bool) {
        let (x1, y1) = (x1.min(self.width), y1.min(self.height));
        for y in y0..y1 {
            for x in x0..x1 {
                self.free[y * self.width + x] = value;
            }
        }
    }

    /// Number of free nodes.
    pub fn free_count(&self) -> usize {
        self.free.iter().filter(|&&f| f).count()
    }

    /// Whether the node nearest `p` lies on the canvas and is free.
    pub fn is_free_at(&self, p: [f64; 2]) -> bool {
        let [x, y] = p.map(f64::round);
        x >= 0.0
            && y >= 0.0
            && (x as usize) < self.width
            && (y as usize) < self.height
            && self.free[y as usize * self.width + x as usize]
    }

    /// Set every node within `radius` of `c` to `value`.
    pub fn disk(&mut self, c: [f64; 2], radius: f64, value: bool) {
        self.capsule(c, c, radius, value);
    }

    /// The grid of this canvas.
    ///
    /// # Panics
    /// If the canvas has no free node (built-in maps always have some).
    pub fn into_grid(self) -> Grid2 {
        Grid2::new([self.width, self.height], &self.free).expect("built-in maps have free space")
    }
}

/// A built-in map with a suggested target.
#[derive(Debug, Clone)]
pub struct BuiltinMap {
    /// Short name.
    pub name: &'static str,
    /// The map.
    pub canvas: Canvas,
    /// Target position.
    pub target: [f64; 2],
    /// Target radius.
    pub target_radius: f64,
}

/// A generated map: the canvas, a suggested target and the dead ends.
///
/// Made by [`vessel()`] and [`maze()`]; every free node is 4-connected to the target's
/// node. A [`BuiltinMap`] converts into one with no tips.
#[derive(Debug, Clone)]
pub struct GeneratedMap {
    /// Name with its parameters, e.g. `vessel-200-s3` or `maze-400-c4-s3`.
    pub name: String,
    /// The map.
    pub canvas: Canvas,
    /// Target position, a free node's centre.
    pub target: [f64; 2],
    /// Suggested arrival radius, pixels.
    pub target_radius: f64,
    /// Free node centres at the dead ends: the leaf tips and side stubs of a vessel
    /// tree, the dead-end cells of a maze.
    pub tips: Vec<[f64; 2]>,
}

impl GeneratedMap {
    /// The default field of this map for its target and radius (tests).
    #[cfg(test)]
    pub(crate) fn default_field(&self) -> crate::field::Field<2> {
        crate::FieldSolver::new(
            self.canvas.clone().into_grid(),
            crate::FieldParams::default(),
        )
        .expect("a generated map prepares")
        .solve(&crate::Target {
            position: self.target,
            radius: self.target_radius,
        })
        .expect("a generated map's target is free")
    }

    /// `count` robot positions spread round-robin over the tips: the first round sits
    /// on the tips, later rounds within 2 px of them (seeded offsets, always on free
    /// node centres). Empty when the map has no tips.
    ///
    /// # Example
    /// ```
    /// let m = swarmsteer_core::maps::vessel(200, 1)?;
    /// let robots = m.robots_at_tips(100, 0);
    /// assert_eq!(robots[0], m.tips[0]);
    /// assert!(robots.iter().all(|&p| m.canvas.is_free_at(p)));
    /// # Ok::<(), swarmsteer_core::CoreError>(())
    /// ```
    pub fn robots_at_tips(&self, count: usize, seed: u64) -> Vec<[f64; 2]> {
        if self.tips.is_empty() {
            return Vec::new();
        }
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        (0..count)
            .map(|k| {
                let tip = self.tips[k % self.tips.len()];
                if k < self.tips.len() {
                    return tip;
                }
                (0..8)
                    .map(|_| {
                        let d = [rng.random_range(-2..=2), rng.random_range(-2..=2)];
                        [tip[0] + f64::from(d[0]), tip[1] + f64::from(d[1])]
                    })
                    .find(|&p| self.canvas.is_free_at(p))
                    .unwrap_or(tip)
            })
            .collect()
    }

    /// `count` robot positions drawn uniformly (seeded) among the free node centres
    /// farther than `clear` from the target; distinct while there are enough nodes,
    /// with replacement otherwise. Empty when no node qualifies.
    pub fn robots_uniform(&self, count: usize, seed: u64, clear: f64) -> Vec<[f64; 2]> {
        let w = self.canvas.width;
        let mut nodes: Vec<[f64; 2]> = (0..self.canvas.free.len())
            .filter(|&i| self.canvas.free[i])
            .map(|i| [(i % w) as f64, (i / w) as f64])
            .filter(|p| (p[0] - self.target[0]).hypot(p[1] - self.target[1]) > clear)
            .collect();
        if nodes.is_empty() {
            return Vec::new();
        }
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        if nodes.len() >= count {
            for i in 0..count {
                let j = rng.random_range(i..nodes.len());
                nodes.swap(i, j);
            }
            nodes.truncate(count);
            nodes
        } else {
            (0..count)
                .map(|_| nodes[rng.random_range(0..nodes.len())])
                .collect()
        }
    }
}

impl From<BuiltinMap> for GeneratedMap {
    fn from(m: BuiltinMap) -> Self {
        Self {
            name: m.name.to_string(),
            canvas: m.canvas,
            target: m.target,
            target_radius: m.target_radius,
            tips: Vec::new(),
        }
    }
}

/// Visit the index of every node within `radius` of the segment `a`–`b`.
pub(crate) fn capsule_nodes(
    width: usize,
    height: usize,
    a: [f64; 2],
    b: [f64; 2],
    radius: f64,
    mut visit: impl FnMut(usize),
) {
    let (x0, x1) = (a[0].min(b[0]) - radius, a[0].max(b[0]) + radius);
    let (y0, y1) = (a[1].min(b[1]) - radius, a[1].max(b[1]) + radius);
    if x1 < 0.0 || y1 < 0.0 {
        return;
    }
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    for y in (y0.floor().max(0.0) as usize)..=(y1.ceil().min(height as f64 - 1.0) as usize) {
        for x in (x0.floor().max(0.0) as usize)..=(x1.ceil().min(width as f64 - 1.0) as usize) {
            let p = [x as f64 - a[0], y as f64 - a[1]];
            let t = if len2 > 0.0 {
                ((p[0] * d[0] + p[1] * d[1]) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = [p[0] - t * d[0], p[1] - t * d[1]];
            if q[0] * q[0] + q[1] * q[1] <= radius * radius {
                visit(y * width + x);
            }
        }
    }
}

/// The arrival radius the generators suggest, pixels (as in the example scenarios).
pub const TARGET_RADIUS: f64 = 10.0;

/// The smallest and largest `size` the generators accept.
pub const SIZE_RANGE: (usize, usize) = (32, 16384);

/// Check a generator's `size`.
fn check_size(size: usize) -> Result<(), CoreError> {
    if (SIZE_RANGE.0..=SIZE_RANGE.1).contains(&size) {
        Ok(())
    } else {
        Err(CoreError::InvalidParameter {
            name: "size",
            value: size as f64,
            reason: "must be an integer from 32 to 16384 pixels",
        })
    }
}

/// Keep only the free nodes 4-connected to the node nearest `from` (the others become
/// obstacle) and return the 4-neighbour path length from it to every node (`u32::MAX`
/// on obstacles).
fn keep_component(canvas: &mut Canvas, from: [f64; 2]) -> Vec<u32> {
    let (w, h) = (canvas.width, canvas.height);
    let start = node(canvas, from);
    let mut dist = vec![u32::MAX; w * h];
    let mut queue = VecDeque::new();
    if canvas.free[start] {
        dist[start] = 0;
        queue.push_back(start);
    }
    while let Some(i) = queue.pop_front() {
        let (x, y) = (i % w, i / w);
        let next = dist[i] + 1;
        let mut visit = |j: usize| {
            if canvas.free[j] && dist[j] == u32::MAX {
                dist[j] = next;
                queue.push_back(j);
            }
        };
        if x > 0 {
            visit(i - 1);
        }
        if x + 1 < w {
            visit(i + 1);
        }
        if y > 0 {
            visit(i - w);
        }
        if y + 1 < h {
            visit(i + w);
        }
    }
    for (f, d) in canvas.free.iter_mut().zip(&dist) {
        *f &= *d != u32::MAX;
    }
    dist
}

/// Node index of the pixel centre nearest `p` (which must lie on the canvas).
fn node(canvas: &Canvas, p: [f64; 2]) -> usize {
    p[1].round() as usize * canvas.width + p[0].round() as usize
}

/// A 480×320 branch-shaped (dendritic) channel: a trunk on the left splitting twice
/// into four leaves, like the paper's Fig. 5 and its second experiment. Target at
/// the trunk's end.
pub fn branch() -> BuiltinMap {
    let mut c = Canvas::new(480, 320, false);
    let r = 12.0;
    let (root, fork, up, down) = ([25.0, 160.0], [140.0, 160.0], [240.0, 88.0], [240.0, 232.0]);
    c.capsule(root, fork, r, true);
    c.capsule(fork, up, r, true);
    c.capsule(fork, down, r, true);
    for (from, tips) in [
        (up, [[455.0, 45.0], [455.0, 133.0]]),
        (down, [[455.0, 187.0], [455.0, 275.0]]),
    ] {
        for tip in tips {
            c.capsule(from, tip, r, true);
        }
    }
    BuiltinMap {
        name: "branch",
        canvas: c,
        target: [35.0, 160.0],
        target_radius: 10.0,
    }
}

/// A 400×300 serpentine channel, 26 px wide: four horizontal legs joined at
/// alternating ends, like the paper's Fig. 7 experiment. Target at the end of the
/// last leg.
pub fn serpentine() -> BuiltinMap {
    let mut c = Canvas::new(400, 300, false);
    let r = 13.0;
    let legs = [45.0, 115.0, 185.0, 255.0];
    let (left, right) = (30.0, 370.0);
    for (i, &y) in legs.iter().enumerate() {
        c.capsule([left, y], [right, y], r, true);
        if let Some(&next) = legs.get(i + 1) {
            let x = if i % 2 == 0 { right } else { left };
            c.capsule([x, y], [x, next], r, true);
        }
    }
    BuiltinMap {
        name: "channel",
        canvas: c,
        target: [35.0, 255.0],
        target_radius: 10.0,
    }
}

/// An open `size`×`size` square with `count` round obstacles of radii in
/// `size/64 .. size/24`, placed at random with `seed`; the target at
/// `(0.9·size, 0.5·size)` is kept clear.
pub fn scattered_disks(size: usize, count: usize, seed: u64) -> BuiltinMap {
    let mut c = Canvas::new(size, size, true);
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let s = size as f64;
    let target = [(0.9 * s).round(), (0.5 * s).round()];
    for _ in 0..count {
        let r = rng.random_range(s / 64.0..s / 24.0);
        let p = [rng.random_range(0.0..s), rng.random_range(0.0..s)];
        if (p[0] - target[0]).hypot(p[1] - target[1]) > r + 4.0 {
            c.disk(p, r, false);
        }
    }
    BuiltinMap {
        name: "disks",
        canvas: c,
        target,
        target_radius: 0.0,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// 4-neighbour path lengths from `from` to every node (`u32::MAX`: unreached).
    pub(crate) fn bfs(c: &Canvas, from: [f64; 2]) -> Vec<u32> {
        let mut dist = vec![u32::MAX; c.free.len()];
        let start = node(c, from);
        assert!(c.free[start], "start {from:?} is not free");
        dist[start] = 0;
        let mut queue = VecDeque::from([start]);
        while let Some(i) = queue.pop_front() {
            let (x, y) = (i % c.width, i / c.width);
            let mut next = Vec::new();
            if x > 0 {
                next.push(i - 1);
            }
            if x + 1 < c.width {
                next.push(i + 1);
            }
            if y > 0 {
                next.push(i - c.width);
            }
            if y + 1 < c.height {
                next.push(i + c.width);
            }
            for j in next {
                if c.free[j] && dist[j] == u32::MAX {
                    dist[j] = dist[i] + 1;
                    queue.push_back(j);
                }
            }
        }
        dist
    }

    /// The free nodes exactly `steps` 4-neighbour steps from `from`.
    pub(crate) fn bfs_ring(c: &Canvas, from: [f64; 2], steps: u32) -> Vec<usize> {
        let dist = bfs(c, from);
        (0..dist.len()).filter(|&i| dist[i] == steps).collect()
    }

    /// Every free node is reached from the target, which is free.
    pub(crate) fn assert_connected(m: &GeneratedMap) {
        let dist = bfs(&m.canvas, m.target);
        for (i, (&f, &d)) in m.canvas.free.iter().zip(&dist).enumerate() {
            assert!(!f || d != u32::MAX, "{}: free node {i} is cut off", m.name);
        }
        assert!(m.canvas.free_count() > 0);
    }

    /// The tips are distinct free pixel centres other than the target.
    pub(crate) fn assert_tips_free(m: &GeneratedMap) {
        for (k, t) in m.tips.iter().enumerate() {
            assert_eq!(t.map(f64::round), *t, "{}: tip {t:?}", m.name);
            assert!(m.canvas.is_free_at(*t), "{}: tip {t:?}", m.name);
            assert_ne!(*t, m.target, "{}", m.name);
            assert!(!m.tips[..k].contains(t), "{}: tip {t:?} twice", m.name);
        }
    }

    #[test]
    fn builtin_maps_convert_without_tips() {
        let g = GeneratedMap::from(branch());
        assert_eq!((g.name.as_str(), g.tips.len()), ("branch", 0));
        assert!(g.canvas.is_free_at(g.target));
    }

    #[test]
    fn robots_sit_on_free_nodes() {
        let m = vessel(200, 2).unwrap();
        let tips = m.robots_at_tips(300, 1);
        assert_eq!(tips.len(), 300);
        assert_eq!(tips[..m.tips.len()], m.tips[..]);
        assert!(tips.iter().all(|&p| m.canvas.is_free_at(p)));
        assert_eq!(tips, m.robots_at_tips(300, 1));
        let uniform = m.robots_uniform(256, 1, 10.0);
        assert_eq!(uniform.len(), 256);
        assert!(uniform.iter().all(|&p| m.canvas.is_free_at(p)));
        assert!(
            uniform
                .iter()
                .all(|p| (p[0] - m.target[0]).hypot(p[1] - m.target[1]) > 10.0)
        );
        let mut distinct = uniform.clone();
        distinct.sort_by(|a, b| a.partial_cmp(b).unwrap());
        distinct.dedup();
        assert_eq!(distinct.len(), 256);
        assert_ne!(uniform, m.robots_uniform(256, 2, 10.0));
        assert!(GeneratedMap::from(branch()).robots_at_tips(5, 0).is_empty());
    }

    #[test]
    fn keep_component_drops_islands() {
        let mut c = Canvas::new(20, 10, false);
        c.rect([1, 1], [8, 8], true);
        c.rect([12, 1], [18, 8], true);
        let dist = keep_component(&mut c, [2.0, 2.0]);
        assert_eq!(c.free_count(), 49);
        assert_eq!(dist[7 * 20 + 7], 10);
        assert!(!c.free[3 * 20 + 14]);
    }

    #[test]
    fn builtin_maps_have_their_target_in_free_space() {
        for m in [branch(), serpentine(), scattered_disks(256, 40, 7)] {
            let w = m.canvas.width;
            let [x, y] = m.target.map(|v| v as usize);
            assert!(m.canvas.free[y * w + x], "{}", m.name);
            let free = m.canvas.free.iter().filter(|&&f| f).count();
            assert!(free > w, "{}", m.name);
        }
    }

    #[test]
    fn generated_maps_are_deterministic() {
        assert_eq!(
            scattered_disks(128, 20, 3).canvas.free,
            scattered_disks(128, 20, 3).canvas.free
        );
        assert_ne!(
            scattered_disks(128, 20, 3).canvas.free,
            scattered_disks(128, 20, 4).canvas.free
        );
    }
}
