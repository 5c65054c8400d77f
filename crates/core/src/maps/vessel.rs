//! Seeded vessel-like branching trees.
//!
//! The tree grows breadth first from a root vessel at one edge of the canvas. Each
//! vessel is a polyline of capsules whose heading wanders (random jitter, pulled back
//! towards the vessel's own heading) and bifurcates at its end into two thinner
//! vessels after Murray's law (r³ = r₁³ + r₂³). A piece that would come closer than a
//! wall's thickness to another vessel, or to the canvas edge, tries other headings; if
//! none fits, the vessel ends there (a dead end) or, now and then, joins the vessel it
//! met (an anastomosis, a loop). Short side stubs are added last.

use std::collections::VecDeque;
use std::f64::consts::FRAC_PI_2;

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::{Canvas, GeneratedMap, TARGET_RADIUS, capsule_nodes, check_size, keep_component};
use crate::error::CoreError;

/// Thinnest vessel radius, pixels (corridors about 3 px wide).
const MIN_RADIUS: f64 = 1.0;
/// Largest heading change between two pieces of a vessel, radians.
const JITTER: f64 = 0.3;
/// How strongly a vessel's heading is pulled back to its initial heading per piece.
const PULL: f64 = 0.3;
/// Probability that a vessel stopped by another one joins it (a loop).
const ANASTOMOSIS: f64 = 0.15;
/// Probability of a side stub per piece.
const STUB: f64 = 0.08;

/// A seeded vessel-like branching tree on a `size`×`size` canvas (obstacle background).
///
/// A root vessel enters from one edge (chosen by the seed) with a diameter of 8 px on a
/// 200² canvas, growing mildly with the size (6 px at 100², 12 px from 800²); it
/// bifurcates recursively, the radii after Murray's law down to 1 px (≈ 3 px wide
/// corridors), the vessels bending, ending at dead ends, occasionally joined by a
/// short anastomosis (a loop), with short side stubs. Walls between vessels are at
/// least `max(3, size/256)` px thick. Only the free pixels 4-connected to the target
/// are kept.
///
/// # Arguments
/// * `size` — side of the square canvas, 32–16384 pixels;
/// * `seed` — the random generator's seed: the same arguments give the same tree.
///
/// # Returns
/// The tree, named `vessel-SIZE-sSEED`, with the target in the root vessel near the
/// edge and the tips at the vessels' dead ends (at least 16 from 200² on).
///
/// # Errors
/// [`CoreError::InvalidParameter`] naming `size`.
///
/// # Performance
/// Linear in the pixels: a 2048² tree takes some tens of milliseconds.
///
/// # Example
/// ```
/// let m = swarmsteer_core::maps::vessel(200, 3)?;
/// assert_eq!((m.canvas.width, m.name.as_str()), (200, "vessel-200-s3"));
/// assert!(m.tips.len() >= 16);
/// # Ok::<(), swarmsteer_core::CoreError>(())
/// ```
pub fn vessel(size: usize, seed: u64) -> Result<GeneratedMap, CoreError> {
    check_size(size)?;
    let s = size as f64;
    let mut g = Grower {
        canvas: Canvas::new(size, size, false),
        labels: vec![0; size * size],
        next_id: 1,
        max_depth: (8.0 + 2.0 * (s / 100.0).log2()).max(4.0) as u32,
        gap: (s / 256.0).max(3.0),
        rng: Pcg64Mcg::seed_from_u64(seed),
        tips: Vec::new(),
        stubs: Vec::new(),
    };
    let root_radius = (4.0 + (s / 200.0).log2()).clamp(3.0, 6.0);
    let edge = g.rng.random_range(0..4u8);
    let along = g.rng.random_range(0.3..0.7) * s;
    let inset = root_radius + 1.0;
    let (start, heading) = match edge {
        0 => ([inset, along], 0.0),
        1 => ([along, inset], FRAC_PI_2),
        2 => ([s - 1.0 - inset, along], 2.0 * FRAC_PI_2),
        _ => ([along, s - 1.0 - inset], -FRAC_PI_2),
    };
    let start = start.map(f64::round);
    let target = [
        start[0] + (root_radius + 1.0) * heading.cos(),
        start[1] + (root_radius + 1.0) * heading.sin(),
    ]
    .map(f64::round);
    let mut queue = VecDeque::from([vec![Vessel {
        start,
        heading,
        radius: root_radius,
        length: 0.2 * s * 1.2,
        depth: 0,
        parent: [0, 0],
    }]]);
    while let Some(fork) = queue.pop_front() {
        let mut siblings = Vec::new();
        for v in fork {
            if let Some(children) = g.grow(&v, &siblings) {
                siblings.push(children.0);
                if let Some(c) = children.1 {
                    queue.push_back(c);
                }
            }
        }
    }
    g.draw_stubs();

    let mut canvas = g.canvas;
    let dist = keep_component(&mut canvas, target);
    let mut tips: Vec<[f64; 2]> = Vec::new();
    for (p, r) in g.tips {
        let p = p.map(f64::round);
        if canvas.is_free_at(p) && !tips.contains(&p) && dead_end(&canvas, &dist, p, r) {
            tips.push(p);
        }
    }
    Ok(GeneratedMap {
        name: format!("vessel-{size}-s{seed}"),
        canvas,
        target,
        target_radius: TARGET_RADIUS,
        tips,
    })
}

/// Whether the free pixel `p` at the end of a vessel of radius `r` is a dead end: no
/// pixel reachable from it within a window of a few radii lies more than a vessel
/// radius farther from the target (along 4-neighbour paths).
pub(crate) fn dead_end(canvas: &Canvas, dist: &[u32], p: [f64; 2], r: f64) -> bool {
    let w = canvas.width;
    let reach = (3.0 * r + 8.0) as usize;
    let slack = (1.5 * r + 2.0) as u32;
    let (px, py) = (p[0] as usize, p[1] as usize);
    let start = py * w + px;
    let limit = dist[start].saturating_add(slack);
    let (x0, y0) = (px.saturating_sub(reach), py.saturating_sub(reach));
    let side = 2 * reach + 1;
    let local = |j: usize| {
        let (x, y) = (j % w, j / w);
        (x >= x0 && y >= y0 && x - x0 < side && y - y0 < side).then(|| (y - y0) * side + x - x0)
    };
    let mut seen = vec![false; side * side];
    seen[local(start).expect("the start is in its window")] = true;
    let mut queue = VecDeque::from([start]);
    while let Some(i) = queue.pop_front() {
        if dist[i] > limit {
            return false;
        }
        let (x, y) = (i % w, i / w);
        for (ok, j) in [
            (x > 0, i.wrapping_sub(1)),
            (x + 1 < w, i + 1),
            (y > 0, i.wrapping_sub(w)),
            (y + 1 < canvas.height, i + w),
        ] {
            if !ok || !canvas.free[j] {
                continue;
            }
            if let Some(k) = local(j).filter(|&k| !seen[k]) {
                seen[k] = true;
                queue.push_back(j);
            }
        }
    }
    true
}

/// A vessel to grow.
#[derive(Debug, Clone)]
struct Vessel {
    start: [f64; 2],
    heading: f64,
    radius: f64,
    length: f64,
    depth: u32,
    /// Label ids of the last two pieces of the parent (0 = none).
    parent: [u32; 2],
}

/// What a piece would run into.
enum Hit {
    /// The canvas edge.
    Edge,
    /// Another vessel, at this pixel.
    Vessel([f64; 2]),
}

/// The growing tree.
struct Grower {
    canvas: Canvas,
    /// Which piece last painted each pixel (0 = none).
    labels: Vec<u32>,
    next_id: u32,
    /// Most bifurcation levels.
    max_depth: u32,
    /// Least wall thickness between vessels.
    gap: f64,
    rng: Pcg64Mcg,
    /// Candidate dead ends with their vessel radius.
    tips: Vec<([f64; 2], f64)>,
    /// Side stubs to add at the end: (start, heading, radius, host piece id).
    stubs: Vec<([f64; 2], f64, f64, u32)>,
}

impl Grower {
    /// Grow one vessel piece by piece. Returns its first piece id (none when not even
    /// one piece fits) and the fork at its end, if it bifurcates.
    fn grow(&mut self, v: &Vessel, siblings: &[u32]) -> Option<(u32, Option<Vec<Vessel>>)> {
        let r = v.radius;
        let step = 4.0 * r + 4.0;
        let pieces = (v.length / step).ceil().max(1.0) as usize;
        let len = v.length / pieces as f64;
        // Pixels of these pieces may be near: the parent's end, the siblings' starts
        // (their pieces are numbered consecutively) and this vessel's last pieces.
        let mut allowed = vec![0, 0, 0, v.parent[0], v.parent[1]];
        for &f in siblings {
            allowed.extend([f, f + 1]);
        }
        let (mut p, mut heading) = (v.start, v.heading);
        let mut first = None;
        let mut last = [v.parent[0], v.parent[1]];
        for k in 0..pieces {
            let base =
                heading + self.rng.random_range(-JITTER..JITTER) + PULL * (v.heading - heading);
            let sign = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
            // Turn away from the canvas edge; stop at another vessel.
            let mut fitted = None;
            let mut met = None;
            for turn in [0.0, 0.35, -0.35, 0.7, -0.7] {
                let a = base + sign * turn;
                let q = [p[0] + len * a.cos(), p[1] + len * a.sin()];
                match self.collision(p, q, r, &allowed) {
                    None => fitted = Some((q, a)),
                    Some(Hit::Vessel(at)) => met = Some(at),
                    Some(Hit::Edge) => continue,
                }
                break;
            }
            let Some((q, a)) = fitted else {
                first?;
                match met {
                    // Blocked by a vessel: now and then join it (a loop), else end.
                    Some(at) => {
                        if (at[0] - p[0]).hypot(at[1] - p[1]) <= 2.0 * step
                            && self.rng.random::<f64>() < ANASTOMOSIS
                        {
                            self.paint(p, at, r);
                        } else {
                            self.tips.push((p, r));
                        }
                        return first.map(|f| (f, None));
                    }
                    // Blocked by the edge: fork here, the children turn.
                    None => break,
                }
            };
            let id = self.paint(p, q, r);
            first.get_or_insert(id);
            last = [id, last[0]];
            allowed.copy_within(0..2, 1);
            allowed[0] = id;
            if k > 0 && self.rng.random::<f64>() < STUB {
                let side = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
                let turn = side * self.rng.random_range(0.9..1.4);
                self.stubs
                    .push((p, a + turn, (0.6 * r).max(MIN_RADIUS), id));
            }
            p = q;
            heading = a;
        }
        let first = first?;
        // Bifurcate after Murray's law, the thinner child turning more.
        let q = self.rng.random_range(0.55..1.0_f64);
        let r1 = (r / (1.0 + q.powi(3)).cbrt()).max(MIN_RADIUS);
        let r2 = (q * r1).max(MIN_RADIUS);
        let spread = self.rng.random_range(0.6..1.2);
        let side = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
        let (w1, w2) = (r2 * r2 / (r1 * r1 + r2 * r2), r1 * r1 / (r1 * r1 + r2 * r2));
        let mut fork = Vec::new();
        for (radius, turn) in [(r1, -side * spread * w1), (r2, side * spread * w2)] {
            let length = self.length(radius, v.depth + 1);
            if v.depth < self.max_depth {
                fork.push(Vessel {
                    start: p,
                    heading: heading + turn,
                    radius,
                    length,
                    depth: v.depth + 1,
                    parent: last,
                });
            }
        }
        self.tips.push((p, r));
        Some((first, (!fork.is_empty()).then_some(fork)))
    }

    /// A random length between two forks for a vessel of radius `r` at `depth`: a
    /// fifth of the canvas for the root, 0.8 times less per level, at least 10 radii.
    fn length(&mut self, r: f64, depth: u32) -> f64 {
        let l = 0.2 * self.canvas.width as f64 * 0.8f64.powi(depth as i32);
        l.max(10.0 * r + 8.0) * self.rng.random_range(0.8..1.2)
    }

    /// Add the side stubs that fit.
    fn draw_stubs(&mut self) {
        for (p, heading, r, host) in std::mem::take(&mut self.stubs) {
            let len = self.rng.random_range(3.0..6.0) * r + 4.0;
            let q = [p[0] + len * heading.cos(), p[1] + len * heading.sin()];
            if self.collision(p, q, r, &[host]).is_none() {
                self.paint(p, q, r);
                self.tips.push((q, r));
            }
        }
    }

    /// Paint the capsule `a`–`b` of radius `r` as a new piece; returns its id.
    fn paint(&mut self, a: [f64; 2], b: [f64; 2], r: f64) -> u32 {
        let id = self.next_id;
        self.next_id += 1;
        let (free, labels) = (&mut self.canvas.free, &mut self.labels);
        capsule_nodes(self.canvas.width, self.canvas.height, a, b, r, |i| {
            free[i] = true;
            labels[i] = id;
        });
        id
    }

    /// What the piece `p`–`q` of radius `r` would come too close to: the canvas edge,
    /// or a pixel of a piece other than `allowed` within `r + gap` of its axis (beyond
    /// its start's own disk).
    fn collision(&self, p: [f64; 2], q: [f64; 2], r: f64, allowed: &[u32]) -> Option<Hit> {
        let c = &self.canvas;
        let margin = r + 2.0;
        let (w, h) = (c.width as f64, c.height as f64);
        if q[0] < margin || q[1] < margin || q[0] > w - 1.0 - margin || q[1] > h - 1.0 - margin {
            return Some(Hit::Edge);
        }
        let reach = r + self.gap;
        let own = (r + 1.0) * (r + 1.0);
        let mut hit = None;
        capsule_nodes(c.width, c.height, p, q, reach, |i| {
            if hit.is_some() || !c.free[i] || allowed.contains(&self.labels[i]) {
                return;
            }
            let at = [(i % c.width) as f64, (i / c.width) as f64];
            if (at[0] - p[0]).powi(2) + (at[1] - p[1]).powi(2) > own {
                hit = Some(at);
            }
        });
        hit.map(Hit::Vessel)
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{assert_connected, assert_tips_free, bfs, bfs_ring};
    use super::*;

    #[test]
    fn vessel_trees_are_deterministic_and_seeded() {
        let a = vessel(200, 4).unwrap();
        let b = vessel(200, 4).unwrap();
        assert_eq!(a.canvas.free, b.canvas.free);
        assert_eq!((a.target, &a.tips), (b.target, &b.tips));
        assert_ne!(a.canvas.free, vessel(200, 5).unwrap().canvas.free);
    }

    #[test]
    fn vessel_trees_are_connected_with_many_dead_end_tips() {
        for seed in 0..6 {
            let m = vessel(200, seed).unwrap();
            assert_connected(&m);
            assert_tips_free(&m);
            assert!(m.tips.len() >= 16, "{}: {} tips", m.name, m.tips.len());
            // A tip is a dead end: every pixel 14 steps away from it lies behind it,
            // not ahead (as it would in a through corridor).
            let dist = bfs(&m.canvas, m.target);
            for t in &m.tips {
                let d = dist[t[1] as usize * m.canvas.width + t[0] as usize];
                let ring = bfs_ring(&m.canvas, *t, 14);
                assert!(!ring.is_empty(), "{}: tip {t:?}", m.name);
                for q in ring {
                    assert!(dist[q] <= d + 12, "{}: tip {t:?}", m.name);
                }
            }
            // Corridors 3–13 px wide: the trunk is at most 12 px in diameter.
            let free = m.canvas.free_count();
            assert!(
                free > 200 * 200 / 20 && free < 200 * 200 / 2,
                "{}: {free}",
                m.name
            );
        }
    }

    #[test]
    fn the_target_sits_in_the_root_vessel_near_an_edge() {
        for seed in 0..8 {
            let m = vessel(300, seed).unwrap();
            let edge = m
                .target
                .iter()
                .map(|&v| v.min(299.0 - v))
                .fold(f64::MAX, f64::min);
            assert!(edge <= 14.0, "{}: {:?}", m.name, m.target);
            assert!(m.canvas.is_free_at(m.target));
        }
    }

    #[test]
    fn small_and_big_trees_work() {
        let small = vessel(100, 1).unwrap();
        assert_connected(&small);
        assert!(small.tips.len() >= 4, "{}", small.tips.len());
        let t = std::time::Instant::now();
        let big = vessel(2048, 1).unwrap();
        let secs = t.elapsed().as_secs_f64();
        assert!(big.tips.len() > 200, "{}", big.tips.len());
        assert!(big.canvas.free_count() > 2048 * 2048 / 50);
        assert!(secs < 10.0, "{secs} s");
        assert!(vessel(32, 0).is_ok());
    }

    #[test]
    fn bad_sizes_are_named() {
        for size in [0, 31, 20000] {
            match vessel(size, 0) {
                Err(CoreError::InvalidParameter { name: "size", .. }) => {}
                other => panic!("{size}: {other:?}"),
            }
        }
    }
}
