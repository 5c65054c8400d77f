//! Grid-world motion: integer cells, one lattice step per step, blocked moves stay.

use crate::grid::Grid;

/// sin 22.5°: an axis takes part in the lattice step when the direction's component
/// along it is at least this fraction of its length, which picks the nearest of the
/// 8 king moves in the plane.
const AXIS_SHARE: f64 = 0.382_683_432_365_089_8;

/// The lattice step (every component −1, 0 or 1) nearest to the direction `u`; zero
/// for a zero direction.
///
/// # Example
/// ```
/// use swarmsteer_core::motion::lattice_step;
/// assert_eq!(lattice_step([1.0, 0.1]), [1.0, 0.0]);
/// assert_eq!(lattice_step([0.7, -0.7]), [1.0, -1.0]);
/// assert_eq!(lattice_step([0.0, 0.0]), [0.0, 0.0]);
/// ```
pub fn lattice_step<const D: usize>(u: [f64; D]) -> [f64; D] {
    let n = u.iter().map(|x| x * x).sum::<f64>().sqrt();
    if !(n > 1e-12 && n.is_finite()) {
        return [0.0; D];
    }
    u.map(|x| {
        if x.abs() >= AXIS_SHARE * n - 1e-12 {
            x.signum()
        } else {
            0.0
        }
    })
}

/// One grid-world move from the cell of `p` by the lattice step `v`: the destination
/// cell's centre when it is free (and on the map), otherwise `p` itself; the flag says
/// the move was blocked. Only the destination is tested, so a diagonal step passes
/// between two diagonally touching wall cells.
///
/// # Example
/// ```
/// use swarmsteer_core::{Grid2, motion::grid_move};
/// // A wall at x = 2.
/// let free: Vec<bool> = (0..25).map(|i| i % 5 != 2).collect();
/// let g = Grid2::new([5, 5], &free).unwrap();
/// assert_eq!(grid_move(&g, [1.0, 1.0], [1.0, 1.0]), ([1.0, 1.0], true));
/// assert_eq!(grid_move(&g, [1.0, 1.0], [-1.0, 1.0]), ([0.0, 2.0], false));
/// ```
pub fn grid_move<const D: usize>(grid: &Grid<D>, p: [f64; D], v: [f64; D]) -> ([f64; D], bool) {
    if v.iter().all(|&x| x == 0.0) {
        return (p, false);
    }
    // Robots on the grid sit on whole numbers: their cell is exact, no rounding.
    let exact = p.map(|x| x as isize);
    let c = if (0..D).all(|k| exact[k] as f64 == p[k]) {
        exact
    } else if let Some(c) = grid.nearest_node(p) {
        c
    } else {
        return (p, true);
    };
    let mut n = c;
    for k in 0..D {
        n[k] += v[k].round() as isize;
    }
    if grid.is_free(n) {
        (n.map(|x| x as f64), false)
    } else {
        (p, true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid2;

    /// A 4×4 map from rows of '.' (free) and '#' (wall).
    fn map(rows: &[&str]) -> Grid2 {
        let free: Vec<bool> = rows
            .iter()
            .flat_map(|r| r.chars().map(|c| c == '.'))
            .collect();
        Grid2::new([rows[0].len(), rows.len()], &free).unwrap()
    }

    #[test]
    fn lattice_steps_are_the_nearest_king_moves() {
        for k in 0..16 {
            let a = (k as f64 + 0.5) * std::f64::consts::TAU / 16.0;
            let s = lattice_step([a.cos(), a.sin()]);
            // The nearest multiple of 45°.
            let m = ((a / std::f64::consts::FRAC_PI_4).round() as i32).rem_euclid(8);
            let b = m as f64 * std::f64::consts::FRAC_PI_4;
            assert_eq!(s, [b.cos().round(), b.sin().round()], "angle {a}");
        }
        // Exact axis and diagonal directions, with rounding noise.
        assert_eq!(lattice_step([6e-17, 1.0]), [0.0, 1.0]);
        assert_eq!(lattice_step([-0.5f64.sqrt(), 0.5f64.sqrt()]), [-1.0, 1.0]);
        assert_eq!(lattice_step([f64::NAN, 1.0]), [0.0, 0.0]);
    }

    #[test]
    fn blocked_moves_stay_free_moves_go() {
        let g = map(&["....", ".#..", "....", "...."]);
        assert_eq!(grid_move(&g, [0.0, 1.0], [1.0, 0.0]), ([0.0, 1.0], true));
        assert_eq!(grid_move(&g, [0.0, 0.0], [1.0, 0.0]), ([1.0, 0.0], false));
        // The map edge blocks.
        assert_eq!(grid_move(&g, [0.0, 0.0], [-1.0, 0.0]), ([0.0, 0.0], true));
        assert_eq!(grid_move(&g, [3.0, 3.0], [1.0, 1.0]), ([3.0, 3.0], true));
        // No sliding: a diagonal into a wall does not turn into its free component.
        assert_eq!(grid_move(&g, [0.0, 0.0], [1.0, 1.0]), ([0.0, 0.0], true));
    }

    #[test]
    fn a_diagonal_passes_between_touching_wall_cells() {
        let g = map(&[".#..", "#...", "....", "...."]);
        assert_eq!(grid_move(&g, [0.0, 0.0], [1.0, 1.0]), ([1.0, 1.0], false));
        assert_eq!(grid_move(&g, [1.0, 1.0], [-1.0, -1.0]), ([0.0, 0.0], false));
    }
}
