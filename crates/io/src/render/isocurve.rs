//! Isocurves by marching squares.

use rayon::prelude::*;

/// A line segment `[start, end]`, each point `[x, y]` in map coordinates
/// (node `(x, y)` sits at integer coordinates).
pub type Segment = [[f64; 2]; 2];

/// Marching squares: the pieces of the isocurve `phi = level` on a row-major
/// `width × height` grid of node values.
///
/// Only cells whose four corners are finite contribute, so curves never enter obstacles
/// or unreachable areas. A node counts as "above" when `phi > level`; crossings are placed
/// by linear interpolation along cell edges, and saddle cells are resolved with the mean
/// of the four corners. Returns an empty list if `phi.len() != width * height`.
pub fn isocurve_segments(width: usize, height: usize, phi: &[f64], level: f64) -> Vec<Segment> {
    isocurves_at_levels(width, height, phi, &[level])
}

/// The pieces of the isocurves of every level of `levels` (any order; non-finite
/// levels are skipped), as [`isocurve_segments`] gives them level by level, in one
/// pass over the grid: the cost is one visit per cell plus one per segment, however
/// many levels there are.
pub fn isocurves_at_levels(
    width: usize,
    height: usize,
    phi: &[f64],
    levels: &[f64],
) -> Vec<Segment> {
    if phi.len() != width * height {
        return Vec::new();
    }
    let rows = Rows {
        width,
        height,
        stride: width,
        offset: 0,
    };
    isocurves_in(rows, phi, levels)
}

/// Where the rows of a grid lie in a slice: node `(x, y)` is at
/// `offset + y * stride + x`.
#[derive(Clone, Copy)]
pub(crate) struct Rows {
    pub width: usize,
    pub height: usize,
    pub stride: usize,
    pub offset: usize,
}

/// [`isocurves_at_levels`] over a grid laid out as `rows` in `phi` (which must hold
/// every node of it).
pub(crate) fn isocurves_in(rows: Rows, phi: &[f64], levels: &[f64]) -> Vec<Segment> {
    let Rows {
        width,
        height,
        stride,
        offset,
    } = rows;
    let mut levels: Vec<f64> = levels.iter().copied().filter(|l| l.is_finite()).collect();
    levels.sort_by(f64::total_cmp);
    if width < 2 || height < 2 || levels.is_empty() {
        return Vec::new();
    }
    // Rows of cells in parallel, collected in row order.
    (0..height - 1)
        .into_par_iter()
        .flat_map_iter(|y| {
            let (top, bottom) = (offset + y * stride, offset + (y + 1) * stride);
            let mut out = Vec::new();
            // The first level above the last cell's lowest corner: neighbouring
            // cells have close values, so it is found by a short walk from there.
            let mut first = 0;
            for x in 0..width - 1 {
                // Corners clockwise from top-left: a (x,y), b (x+1,y), c (x+1,y+1), d (x,y+1).
                let v = [
                    phi[top + x],
                    phi[top + x + 1],
                    phi[bottom + x + 1],
                    phi[bottom + x],
                ];
                if v.iter().any(|p| !p.is_finite()) {
                    continue;
                }
                let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                // A level crosses the cell when some corner is above it and some is not.
                // `first` becomes `levels.partition_point(|&l| l < lo)`.
                while first > 0 && levels[first - 1] >= lo {
                    first -= 1;
                }
                while first < levels.len() && levels[first] < lo {
                    first += 1;
                }
                for &level in levels[first..].iter().take_while(|&&l| l < hi) {
                    cell_segments([x as f64, y as f64], v, level, &mut out);
                }
            }
            out
        })
        .collect()
}

/// The pieces of the isocurve `level` in the cell with top-left corner `at` and
/// corner values `v` (clockwise from top-left).
fn cell_segments(at: [f64; 2], v: [f64; 4], level: f64, out: &mut Vec<Segment>) {
    let [x, y] = at;
    let pos = [[x, y], [x + 1.0, y], [x + 1.0, y + 1.0], [x, y + 1.0]];
    let above = v.map(|p| p > level);
    // Crossing point on edge i (corner i to corner i+1): top, right, bottom, left.
    let cross: [Option<[f64; 2]>; 4] = std::array::from_fn(|i| {
        let j = (i + 1) % 4;
        (above[i] != above[j]).then(|| {
            let t = (level - v[i]) / (v[j] - v[i]);
            [
                pos[i][0] + t * (pos[j][0] - pos[i][0]),
                pos[i][1] + t * (pos[j][1] - pos[i][1]),
            ]
        })
    });
    let mut pts = cross.iter().flatten();
    match cross.iter().flatten().count() {
        2 => {
            let (a, b) = (pts.next(), pts.next());
            out.push([*a.expect("two crossings"), *b.expect("two crossings")]);
        }
        4 => {
            let centre_above = v.iter().sum::<f64>() / 4.0 > level;
            let e = |i: usize| cross[i].expect("saddle has four crossings");
            if above[0] == centre_above {
                // a and c are joined through the centre: cut off corners b and d.
                out.push([e(0), e(1)]);
                out.push([e(2), e(3)]);
            } else {
                // Cut off corners a and c.
                out.push([e(3), e(0)]);
                out.push([e(1), e(2)]);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_pass_over_many_levels_gives_the_segments_of_each_level() {
        let (w, h) = (9, 7);
        let phi: Vec<f64> = (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f64, (i / w) as f64);
                if (x, y) == (4.0, 3.0) {
                    f64::NAN
                } else {
                    (x - 3.3).hypot(y - 2.1) + 0.1 * x * y
                }
            })
            .collect();
        let levels = [2.25, 0.5, 1.0, 3.75, f64::NAN, 1.0 + 1e-12];
        let key = |s: &Segment| s.map(|p| p.map(f64::to_bits));
        let mut one: Vec<_> = levels
            .iter()
            .flat_map(|&l| isocurve_segments(w, h, &phi, l))
            .map(|s| key(&s))
            .collect();
        let mut all: Vec<_> = isocurves_at_levels(w, h, &phi, &levels)
            .iter()
            .map(key)
            .collect();
        one.sort_unstable();
        all.sort_unstable();
        assert!(!all.is_empty());
        assert_eq!(one, all);
    }

    #[test]
    fn linear_ramp_gives_vertical_segments() {
        let (w, h) = (6, 4);
        let phi: Vec<f64> = (0..w * h).map(|i| (i % w) as f64).collect();
        let segs = isocurve_segments(w, h, &phi, 2.5);
        assert_eq!(segs.len(), h - 1);
        for (y, s) in segs.iter().enumerate() {
            let y = y as f64;
            let mut s = *s;
            s.sort_by(|p, q| p[1].total_cmp(&q[1]));
            assert_eq!(s, [[2.5, y], [2.5, y + 1.0]]);
        }
        // Interpolated position.
        let segs = isocurve_segments(w, h, &phi, 0.25);
        assert_eq!(segs.len(), h - 1);
        assert!(segs.iter().flatten().all(|p| (p[0] - 0.25).abs() < 1e-12));
        // Outside the range: nothing.
        assert!(isocurve_segments(w, h, &phi, 10.0).is_empty());
        assert!(isocurve_segments(w, h, &phi, -1.0).is_empty());
    }

    #[test]
    fn nan_cells_are_skipped_and_saddles_split() {
        let (w, h) = (6, 4);
        let mut phi: Vec<f64> = (0..w * h).map(|i| (i % w) as f64).collect();
        phi[w + 2] = f64::NAN; // node (2, 1) touches cells (1..=2, 0..=1)
        let segs = isocurve_segments(w, h, &phi, 2.5);
        // Cells (2,0) and (2,1) are dropped; only row 2 remains.
        assert_eq!(segs.len(), 1);
        assert!(segs[0].iter().all(|p| p[1] >= 2.0));

        let saddle = [1.0, 0.0, 0.0, 1.0]; // 2×2: a=1, b=0, d=0, c=1
        let segs = isocurve_segments(2, 2, &saddle, 0.4);
        assert_eq!(segs.len(), 2);
        assert!(isocurve_segments(3, 3, &saddle, 0.5).is_empty()); // length mismatch
    }
}
