//! Built-in maps: the paper's channel shapes and generated benchmark maps.
//!
//! All maps are drawn from simple shapes (capsules and disks) so that they need no
//! input files; the shapes match the example maps shipped with the scenarios.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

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
        let (x0, x1) = (a[0].min(b[0]) - radius, a[0].max(b[0]) + radius);
        let (y0, y1) = (a[1].min(b[1]) - radius, a[1].max(b[1]) + radius);
        let d = [b[0] - a[0], b[1] - a[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        for y in (y0.floor().max(0.0) as usize)
            ..=(y1.ceil().min(self.height as f64 - 1.0).max(0.0) as usize)
        {
            for x in (x0.floor().max(0.0) as usize)
                ..=(x1.ceil().min(self.width as f64 - 1.0).max(0.0) as usize)
            {
                let p = [x as f64 - a[0], y as f64 - a[1]];
                let t = if len2 > 0.0 {
                    ((p[0] * d[0] + p[1] * d[1]) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let q = [p[0] - t * d[0], p[1] - t * d[1]];
                if q[0] * q[0] + q[1] * q[1] <= radius * radius {
                    self.free[y * self.width + x] = value;
                }
            }
        }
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
mod tests {
    use super::*;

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
