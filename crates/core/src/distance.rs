//! The intrinsic (geodesic) distance δ(p, q_t) from the target to every free node (Eq. 5).
//!
//! One pass of Dijkstra's algorithm from the target nodes over a 16-neighbourhood in
//! 2-D (in general: every displacement in `{-2..2}^D` whose components are coprime),
//! with each move weighted by its Euclidean length. A move may not cut a corner: every
//! node its segment passes within half a cell of (Chebyshev) must be free. Because the
//! shortest move has length 1, a bucket queue with unit-wide buckets is exact and runs
//! in linear time (no heap).
//!
//! On a planar map the corner rules are taken once per map ([`Grid`] keeps, per node,
//! a bit for each of the 16 moves that is open from it), and a node's 16 tests read
//! five rows of five distances and are combined without a branch: the same
//! distances, bit for bit, as the general pass, in about 30 % less time (7 ms against
//! 10 ms for a 512² map).
//!
//! Accuracy: the 16 directions are at most 26.6° apart, so a path between two of them
//! is at most `1/cos(13.3°) − 1 ≈ 2.8 %` longer than the straight line; in an empty
//! square the measured maximum relative error is 2.7 % and the mean about 1 % (see the
//! tests and the `bench` command). An 8-neighbourhood would allow 8.2 %.

use rayon::prelude::*;

use crate::grid::Grid;
use crate::layout::box_offsets;

/// Distance assigned to nodes that cannot be reached from the target.
pub const UNREACHABLE: f64 = f64::INFINITY;

/// One move of the neighbourhood, as linear offsets in a padded layout.
#[derive(Debug, Clone)]
struct Move {
    offset: isize,
    length: f64,
    via: Vec<isize>,
}

fn gcd(a: isize, b: isize) -> isize {
    if b == 0 { a.abs() } else { gcd(b, a % b) }
}

/// The moves of the neighbourhood for grid `grid`.
fn moves<const D: usize>(grid: &Grid<D>) -> Vec<Move> {
    let layout = grid.layout();
    box_offsets::<D>(2)
        .into_iter()
        .filter(|o| o.iter().any(|&c| c != 0) && o.iter().fold(0, |g, &c| gcd(g, c)) == 1)
        .map(|o| {
            let length = o.iter().map(|&c| (c * c) as f64).sum::<f64>().sqrt();
            // Nodes strictly between start and end whose cell the segment touches.
            let via = box_offsets::<D>(2)
                .into_iter()
                .filter(|q| {
                    q != &o
                        && q.iter().any(|&c| c != 0)
                        && (0..D).all(|k| q[k] * o[k] >= 0 && q[k].abs() <= o[k].abs())
                        && (0..=1000).any(|s| {
                            let t = s as f64 / 1000.0;
                            (0..D).all(|k| (t * o[k] as f64 - q[k] as f64).abs() <= 0.5 + 1e-9)
                        })
                })
                .map(|q| layout.offset(q))
                .collect();
            Move {
                offset: layout.offset(o),
                length,
                via,
            }
        })
        .collect()
}

/// Geodesic distance from the `sources` (padded indices, distance 0) to every node,
/// in the grid's padded layout; [`UNREACHABLE`] on obstacles, in the padding and on
/// free nodes not connected to the sources.
///
/// # Performance
/// Linear in the number of free nodes: 16 tests per node in 2-D, about 7 ms for a
/// 512² map (the first call on a map also takes its open moves, 2–3 ms;
/// [`crate::FieldSolver::new`] takes them when it prepares the map).
///
/// # Example
/// ```
/// use swarmsteer_core::{Grid2, distance::geodesic_distance};
/// let g = Grid2::new([10, 1], &[true; 10]).unwrap();
/// let d = geodesic_distance(&g, &[g.layout().index([0, 0])]);
/// assert_eq!(d[g.layout().index([7, 0])], 7.0);
/// ```
pub fn geodesic_distance<const D: usize>(grid: &Grid<D>, sources: &[usize]) -> Vec<f64> {
    if D == 2 {
        let open = grid.open_moves();
        planar(grid.free_padded(), open, grid.layout().row_len(), sources)
    } else {
        general(grid, sources)
    }
}

/// [`geodesic_distance`] in any dimension, checking each move's corners as it goes.
fn general<const D: usize>(grid: &Grid<D>, sources: &[usize]) -> Vec<f64> {
    let free = grid.free_padded();
    let moves = moves(grid);
    let max_len = moves.iter().map(|m| m.length).fold(1.0, f64::max);
    // A power of two, so that the bucket of a distance is a mask, not a division.
    let n_buckets = (max_len.ceil() as usize + 1).next_power_of_two();
    let wrap = n_buckets - 1;
    // Obstacles start at −∞ so that no relaxation can ever reach them (one load fewer
    // per relaxation); they are set back to UNREACHABLE at the end.
    let mut dist: Vec<f64> = free
        .iter()
        .map(|&f| if f { UNREACHABLE } else { f64::NEG_INFINITY })
        .collect();
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); n_buckets];
    let mut queued = 0usize;
    for &s in sources {
        if free[s] && dist[s] != 0.0 {
            dist[s] = 0.0;
            buckets[0].push(s as u32);
            queued += 1;
        }
    }
    let mut k = 0usize;
    while queued > 0 {
        let slot = k & wrap;
        let bucket = std::mem::take(&mut buckets[slot]);
        queued -= bucket.len();
        for &u in &bucket {
            let u = u as usize;
            let du = dist[u];
            // An entry left behind when the node's distance fell into an earlier
            // bucket (every bucket holds distances in [k, k + 1), and the buckets
            // in use span fewer than `n_buckets` values).
            if (du as usize) & wrap != slot {
                continue;
            }
            for m in &moves {
                let v = (u as isize + m.offset) as usize;
                let nd = du + m.length;
                if nd < dist[v] && m.via.iter().all(|&o| free[(u as isize + o) as usize]) {
                    dist[v] = nd;
                    buckets[nd as usize & wrap].push(v as u32);
                    queued += 1;
                }
            }
        }
        // Reuse the allocation.
        let mut bucket = bucket;
        bucket.clear();
        if buckets[slot].is_empty() {
            buckets[slot] = bucket;
        }
        k += 1;
    }
    for d in &mut dist {
        if *d == f64::NEG_INFINITY {
            *d = UNREACHABLE;
        }
    }
    dist
}

/// The 16 moves of the plane as (dx, dy), in the bit order of [`open_moves`]: the rows
/// dy = −2 ..= 2, and dx ascending in each.
const PLANAR: [(isize, isize); 16] = [
    (-1, -2),
    (1, -2),
    (-2, -1),
    (-1, -1),
    (0, -1),
    (1, -1),
    (2, -1),
    (-1, 0),
    (1, 0),
    (-2, 1),
    (-1, 1),
    (0, 1),
    (1, 1),
    (2, 1),
    (-1, 2),
    (1, 2),
];

/// For a planar grid: per padded node, bit `k` set when the move `PLANAR[k]` is open
/// from it (the node, its destination and every node the move passes are free); empty
/// for other dimensions. Built once per map ([`Grid::open_moves`]), so that the
/// distance pass checks no corners.
pub(crate) fn open_moves<const D: usize>(grid: &Grid<D>) -> Vec<u16> {
    if D != 2 {
        return Vec::new();
    }
    let layout = grid.layout();
    let rl = layout.row_len() as isize;
    let free = grid.free_padded();
    // The 5×5 box around a node as bits (bit 5·(dy + 2) + (dx + 2)), and for each
    // move the bits that must all be free: its destination and the nodes it passes.
    let bit = |o: isize| {
        let (dy, dx) = (
            (o + 2 * rl + 2).div_euclid(rl) - 2,
            (o + 2 * rl + 2).rem_euclid(rl) - 2,
        );
        1u32 << (5 * (dy + 2) + dx + 2)
    };
    let all = moves(grid);
    let need: Vec<u32> = PLANAR
        .iter()
        .map(|&(dx, dy)| {
            let offset = dy * rl + dx;
            let m = all
                .iter()
                .find(|m| m.offset == offset)
                .expect("a planar move");
            m.via.iter().fold(bit(offset), |b, &o| b | bit(o))
        })
        .collect();
    // Free interior nodes are those of positive depth.
    let depth = grid.depth_padded();
    (0..free.len())
        .into_par_iter()
        .map(|u| {
            if depth[u] == 0 {
                return 0;
            }
            let mut around = 0u32;
            for dy in 0..5 {
                let a = (u as isize + (dy - 2) * rl - 2) as usize;
                for (dx, &f) in free[a..a + 5].iter().enumerate() {
                    around |= u32::from(f) << (5 * dy as usize + dx);
                }
            }
            need.iter()
                .enumerate()
                .fold(0u16, |bits, (k, &n)| bits | u16::from(around & n == n) << k)
        })
        .collect()
}

// The planar pass reads two nodes beyond a free node on every side: a narrower
// padding would index outside the arrays.
const _: () = assert!(
    crate::grid::PAD >= 2,
    "the planar distance pass needs a padding of 2"
);

/// [`geodesic_distance`] on a planar grid (rows of `row_len` nodes) with the open
/// moves of every node precomputed: the same distances, bit for bit, with the 16
/// comparisons of a node read from five rows of five and taken without a branch.
fn planar(free: &[bool], open: &[u16], row_len: usize, sources: &[usize]) -> Vec<f64> {
    let rl = row_len as isize;
    let offset: [isize; 16] = PLANAR.map(|(dx, dy)| dy * rl + dx);
    let length: [f64; 16] = PLANAR.map(|(dx, dy)| ((dx * dx + dy * dy) as f64).sqrt());
    let (l2, l5) = (2f64.sqrt(), 5f64.sqrt());
    // Moves are at most √5 < 3 long: four buckets, the bucket of a distance a mask.
    const BUCKETS: usize = 4;
    let wrap = BUCKETS - 1;
    let mut dist = vec![UNREACHABLE; free.len()];
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); BUCKETS];
    let mut queued = 0usize;
    for &s in sources {
        if free[s] && dist[s] != 0.0 {
            dist[s] = 0.0;
            buckets[0].push(s as u32);
            queued += 1;
        }
    }
    let mut k = 0usize;
    while queued > 0 {
        let slot = k & wrap;
        let bucket = std::mem::take(&mut buckets[slot]);
        queued -= bucket.len();
        for &u in &bucket {
            let u = u as usize;
            let du = dist[u];
            // An entry left behind when the node's distance fell into an earlier
            // bucket.
            if (du as usize) & wrap != slot {
                continue;
            }
            let (d1, d2, d5) = (du + 1.0, du + l2, du + l5);
            let row = |dy: isize| -> &[f64; 5] {
                let a = (u as isize + dy * rl - 2) as usize;
                dist[a..a + 5].try_into().expect("five nodes")
            };
            let (r0, r1, r2, r3, r4) = (row(-2), row(-1), row(0), row(1), row(2));
            let bit = |shorter: bool, k: u32| u16::from(shorter) << k;
            let shorter = bit(d5 < r0[1], 0)
                | bit(d5 < r0[3], 1)
                | bit(d5 < r1[0], 2)
                | bit(d2 < r1[1], 3)
                | bit(d1 < r1[2], 4)
                | bit(d2 < r1[3], 5)
                | bit(d5 < r1[4], 6)
                | bit(d1 < r2[1], 7)
                | bit(d1 < r2[3], 8)
                | bit(d5 < r3[0], 9)
                | bit(d2 < r3[1], 10)
                | bit(d1 < r3[2], 11)
                | bit(d2 < r3[3], 12)
                | bit(d5 < r3[4], 13)
                | bit(d5 < r4[1], 14)
                | bit(d5 < r4[3], 15);
            // The destinations are distinct, so no update below changes another's test.
            let mut bits = shorter & open[u];
            while bits != 0 {
                let m = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let v = (u as isize + offset[m]) as usize;
                let nd = du + length[m];
                dist[v] = nd;
                buckets[nd as usize & wrap].push(v as u32);
                queued += 1;
            }
        }
        // Reuse the allocation.
        let mut bucket = bucket;
        bucket.clear();
        if buckets[slot].is_empty() {
            buckets[slot] = bucket;
        }
        k += 1;
    }
    dist
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid2;

    /// A map of random walls (with diagonal gaps and one-pixel pillars) and three
    /// sources.
    fn rubble(n: usize, seed: u64) -> (Grid2, Vec<usize>) {
        let mut h = seed;
        let mut next = move || {
            h = h
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (h >> 33) as usize
        };
        let free: Vec<bool> = (0..n * n).map(|_| next() % 100 >= 30).collect();
        let g = Grid2::new([n, n], &free).unwrap();
        let l = g.layout().clone();
        let sources: Vec<usize> = (0..n * n)
            .filter(|&i| free[i])
            .step_by(n * n / 3)
            .map(|i| l.index([i % n, i / n]))
            .collect();
        (g, sources)
    }

    #[test]
    fn the_planar_pass_gives_the_general_distances_bit_for_bit() {
        for seed in 0..6 {
            let (g, sources) = rubble(61 + seed as usize, seed);
            let planar = geodesic_distance(&g, &sources);
            let generic = general(&g, &sources);
            assert_eq!(planar.len(), generic.len());
            for (i, (a, b)) in planar.iter().zip(&generic).enumerate() {
                assert_eq!(
                    a.to_bits(),
                    b.to_bits(),
                    "seed {seed}, node {i}: {a} vs {b}"
                );
            }
            let reached = planar.iter().filter(|d| d.is_finite()).count();
            assert!(reached > 10, "seed {seed}: only {reached} nodes reached");
        }
    }

    #[test]
    fn sixteen_moves_with_no_corner_cutting() {
        let g = Grid2::new([5, 5], &[true; 25]).unwrap();
        let m = moves(&g);
        assert_eq!(m.len(), 16);
        let row = g.layout().row_len() as isize;
        let knight = m.iter().find(|m| m.offset == 2 + row).unwrap();
        let mut via = knight.via.clone();
        via.sort();
        assert_eq!(via, vec![1, 1 + row], "(2,1) passes (1,0) and (1,1)");
        let diag = m.iter().find(|m| m.offset == 1 + row).unwrap();
        assert_eq!(diag.via.len(), 2);
        assert!(
            m.iter()
                .filter(|m| m.length == 1.0)
                .all(|m| m.via.is_empty())
        );
    }

    #[test]
    fn open_square_is_close_to_euclidean() {
        let n = 101;
        let g = Grid2::new([n, n], &vec![true; n * n]).unwrap();
        let l = g.layout();
        let d = geodesic_distance(&g, &[l.index([50, 50])]);
        let mut max_rel: f64 = 0.0;
        for y in 0..n {
            for x in 0..n {
                let e = ((x as f64 - 50.0).powi(2) + (y as f64 - 50.0).powi(2)).sqrt();
                let v = d[l.index([x, y])];
                assert!(v >= e - 1e-9, "geodesic {v} < euclidean {e} at ({x},{y})");
                if e > 0.0 {
                    max_rel = max_rel.max(v / e - 1.0);
                }
            }
        }
        assert!(max_rel < 0.028, "max relative error {max_rel}");
        assert!(
            max_rel > 0.02,
            "a 16-neighbourhood cannot be this exact: {max_rel}"
        );
    }

    #[test]
    fn walls_are_not_crossed_even_diagonally() {
        // A diagonal wall of single pixels: no 4-connected path across it.
        let n = 6;
        let mut free = vec![true; n * n];
        for i in 0..n {
            free[i * n + (n - 1 - i)] = false;
        }
        let g = Grid2::new([n, n], &free).unwrap();
        let d = geodesic_distance(&g, &[g.layout().index([0, 0])]);
        assert!(d[g.layout().index([5, 5])].is_infinite());
        assert!(d[g.layout().index([4, 0])].is_finite());
    }

    #[test]
    fn detour_around_a_wall() {
        // Wall at x = 5 for y = 0..8 of a 11×10 map: from (0,0) to (10,0) the path goes
        // around (5, 8..9), so it is at least 2·hypot(5, 8) long.
        let (w, h) = (11, 10);
        let mut free = vec![true; w * h];
        for y in 0..8 {
            free[y * w + 5] = false;
        }
        let g = Grid2::new([w, h], &free).unwrap();
        let d = geodesic_distance(&g, &[g.layout().index([0, 0])]);
        let v = d[g.layout().index([10, 0])];
        let lower = 2.0 * (25.0f64 + 64.0).sqrt();
        assert!(v >= lower && v <= lower * 1.06, "{v} vs {lower}");
    }
}
