//! Seeded mazes on a square cell lattice.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;

use super::{Canvas, GeneratedMap, TARGET_RADIUS, check_size, keep_component};
use crate::error::CoreError;

/// The widest corridor [`maze()`] draws, pixels.
pub const MAX_CORRIDOR: usize = 10;

/// The fewest cells per side of a maze.
const MIN_CELLS: usize = 4;

/// A seeded maze: a perfect maze (randomised depth-first search on a lattice of square
/// cells) whose remaining walls are each removed with probability `loops`.
///
/// The cells are `corridor` pixels wide and separated by walls of
/// `max(1, corridor / 3)` pixels, so the lattice pitch is `corridor + wall`; the lattice
/// is centred on the `size`×`size` canvas with an obstacle margin. The target is the
/// centre of the top-left cell; the tips are the centres of the dead-end cells (one
/// open side) other than the target's.
///
/// # Arguments
/// * `size` — side of the square canvas, 32–16384 pixels;
/// * `seed` — the random generator's seed: the same arguments give the same maze;
/// * `corridor` — corridor width, 1–10 pixels, with at least 4 cells per
///   side;
/// * `loops` — probability in `[0, 1]` that a wall of the perfect maze is removed
///   (0: a perfect maze, exactly one path between two cells).
///
/// # Returns
/// The maze, named `maze-SIZE-cCORRIDOR-sSEED` (with `-lLOOPS` when `loops > 0`).
///
/// # Errors
/// [`CoreError::InvalidParameter`] naming `size`, `corridor` or `loops`.
///
/// # Performance
/// Linear in the pixels: a 2048² maze takes some tens of milliseconds.
///
/// # Example
/// ```
/// let m = swarmsteer_core::maps::maze(100, 7, 4, 0.0)?;
/// assert_eq!(m.name, "maze-100-c4-s7");
/// assert!(!m.tips.is_empty());
/// # Ok::<(), swarmsteer_core::CoreError>(())
/// ```
pub fn maze(
    size: usize,
    seed: u64,
    corridor: usize,
    loops: f64,
) -> Result<GeneratedMap, CoreError> {
    check_size(size)?;
    if !(1..=MAX_CORRIDOR).contains(&corridor) {
        return Err(CoreError::InvalidParameter {
            name: "corridor",
            value: corridor as f64,
            reason: "must be an integer from 1 to 10 pixels",
        });
    }
    if !(loops.is_finite() && (0.0..=1.0).contains(&loops)) {
        return Err(CoreError::InvalidParameter {
            name: "loops",
            value: loops,
            reason: "must be a probability from 0 to 1",
        });
    }
    let wall = (corridor / 3).max(1);
    let pitch = corridor + wall;
    let n = (size - wall) / pitch;
    if n < MIN_CELLS {
        return Err(CoreError::InvalidParameter {
            name: "corridor",
            value: corridor as f64,
            reason: "is too wide for the map size: the maze needs at least 4 cells per side (size ≥ 4·(corridor + wall) + wall)",
        });
    }
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let lattice = Lattice::carve(n, &mut rng, loops);

    let margin = (size - (n * pitch + wall)) / 2;
    let origin = |c: usize| [c % n, c / n].map(|v| margin + wall + v * pitch);
    let centre = |c: usize| origin(c).map(|v| (v + (corridor - 1) / 2) as f64);
    let mut canvas = Canvas::new(size, size, false);
    for c in 0..n * n {
        let [x, y] = origin(c);
        canvas.rect([x, y], [x + corridor, y + corridor], true);
        if lattice.right[c] {
            canvas.rect([x + corridor, y], [x + pitch, y + corridor], true);
        }
        if lattice.down[c] {
            canvas.rect([x, y + corridor], [x + corridor, y + pitch], true);
        }
    }
    let target = centre(0);
    keep_component(&mut canvas, target);
    let tips = (1..n * n)
        .filter(|&c| lattice.degree(c) == 1)
        .map(centre)
        .collect();
    let mut name = format!("maze-{size}-c{corridor}-s{seed}");
    if loops > 0.0 {
        name += &format!("-l{loops}");
    }
    Ok(GeneratedMap {
        name,
        canvas,
        target,
        target_radius: TARGET_RADIUS,
        tips,
    })
}

/// The open walls of an `n`×`n` cell lattice: `right[c]` joins cell `c` to its right
/// neighbour, `down[c]` to the one below.
struct Lattice {
    n: usize,
    right: Vec<bool>,
    down: Vec<bool>,
}

impl Lattice {
    /// A perfect maze by randomised depth-first search from cell 0, then each closed
    /// interior wall opened with probability `loops`.
    fn carve(n: usize, rng: &mut Pcg64Mcg, loops: f64) -> Self {
        let mut l = Self {
            n,
            right: vec![false; n * n],
            down: vec![false; n * n],
        };
        let mut visited = vec![false; n * n];
        let mut stack = vec![0];
        visited[0] = true;
        while let Some(&c) = stack.last() {
            let (x, y) = (c % n, c / n);
            let mut options = [0; 4];
            let mut k = 0;
            for (ok, next) in [
                (x > 0, c.wrapping_sub(1)),
                (x + 1 < n, c + 1),
                (y > 0, c.wrapping_sub(n)),
                (y + 1 < n, c + n),
            ] {
                if ok && !visited[next] {
                    options[k] = next;
                    k += 1;
                }
            }
            if k == 0 {
                stack.pop();
                continue;
            }
            let next = options[rng.random_range(0..k)];
            l.open(c, next);
            visited[next] = true;
            stack.push(next);
        }
        if loops > 0.0 {
            for c in 0..n * n {
                if c % n + 1 < n && !l.right[c] && rng.random::<f64>() < loops {
                    l.right[c] = true;
                }
                if c / n + 1 < n && !l.down[c] && rng.random::<f64>() < loops {
                    l.down[c] = true;
                }
            }
        }
        l
    }

    /// Open the wall between neighbouring cells `a` and `b`.
    fn open(&mut self, a: usize, b: usize) {
        let (lo, hi) = (a.min(b), a.max(b));
        if hi == lo + 1 {
            self.right[lo] = true;
        } else {
            self.down[lo] = true;
        }
    }

    /// Number of open sides of cell `c`.
    fn degree(&self, c: usize) -> usize {
        let n = self.n;
        let (x, y) = (c % n, c / n);
        usize::from(self.right[c])
            + usize::from(self.down[c])
            + usize::from(x > 0 && self.right[c - 1])
            + usize::from(y > 0 && self.down[c - n])
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{assert_connected, assert_tips_free};
    use super::*;

    /// The shortest maximal run of free pixels along rows (`vertical = false`) or
    /// columns.
    fn shortest_run(c: &Canvas, vertical: bool) -> usize {
        let (outer, inner) = if vertical {
            (c.width, c.height)
        } else {
            (c.height, c.width)
        };
        let mut shortest = usize::MAX;
        for a in 0..outer {
            let mut run = 0;
            for b in 0..=inner {
                let free = b < inner && {
                    let (x, y) = if vertical { (a, b) } else { (b, a) };
                    c.free[y * c.width + x]
                };
                if free {
                    run += 1;
                } else if run > 0 {
                    shortest = shortest.min(run);
                    run = 0;
                }
            }
        }
        shortest
    }

    #[test]
    fn mazes_are_deterministic_and_seeded() {
        let a = maze(160, 5, 4, 0.1).unwrap();
        let b = maze(160, 5, 4, 0.1).unwrap();
        assert_eq!(a.canvas.free, b.canvas.free);
        assert_eq!(a.tips, b.tips);
        assert_eq!(a.name, "maze-160-c4-s5-l0.1");
        assert_ne!(a.canvas.free, maze(160, 6, 4, 0.1).unwrap().canvas.free);
    }

    #[test]
    fn mazes_are_connected_with_corridors_of_the_given_width() {
        for (size, corridor, loops) in
            [(100, 1, 0.0), (100, 2, 0.0), (200, 5, 0.05), (300, 10, 0.2)]
        {
            let m = maze(size, 1, corridor, loops).unwrap();
            assert_connected(&m);
            assert_tips_free(&m);
            assert_eq!(shortest_run(&m.canvas, false), corridor, "{}", m.name);
            assert_eq!(shortest_run(&m.canvas, true), corridor, "{}", m.name);
            // An obstacle margin of at least one wall all round.
            let w = m.canvas.width;
            assert!((0..w).all(|i| !m.canvas.free[i] && !m.canvas.free[i * w]));
        }
    }

    #[test]
    fn a_perfect_maze_is_a_tree_and_loops_add_cycles() {
        let n = (100 - 1) / 5;
        let perfect = Lattice::carve(n, &mut Pcg64Mcg::seed_from_u64(3), 0.0);
        let open = |l: &Lattice| l.right.iter().chain(&l.down).filter(|&&o| o).count();
        assert_eq!(open(&perfect), n * n - 1);
        let loopy = Lattice::carve(n, &mut Pcg64Mcg::seed_from_u64(3), 0.2);
        assert!(open(&loopy) > n * n - 1 + n);
        // Every cell of the perfect maze but the start has a way in.
        assert!((0..n * n).all(|c| perfect.degree(c) >= 1));
    }

    #[test]
    fn big_mazes_work() {
        let m = maze(2048, 9, 2, 0.02).unwrap();
        assert_eq!(m.canvas.width, 2048);
        assert!(m.canvas.free_count() > 2048 * 2048 / 3);
        assert!(m.tips.len() > 1000);
    }

    #[test]
    fn bad_arguments_are_named() {
        let name = |r: Result<GeneratedMap, CoreError>| match r {
            Err(CoreError::InvalidParameter { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        assert_eq!(name(maze(31, 0, 2, 0.0)), "size");
        assert_eq!(name(maze(100, 0, 0, 0.0)), "corridor");
        assert_eq!(name(maze(100, 0, 11, 0.0)), "corridor");
        assert_eq!(name(maze(40, 0, 10, 0.0)), "corridor");
        assert_eq!(name(maze(100, 0, 2, -0.1)), "loops");
        assert_eq!(name(maze(100, 0, 2, 1.5)), "loops");
        assert_eq!(name(maze(100, 0, 2, f64::NAN)), "loops");
        let e = maze(40, 0, 10, 0.0).unwrap_err().to_string();
        assert!(e.contains("too wide") && e.contains("corridor"), "{e}");
        assert!(maze(32, 0, 2, 1.0).is_ok());
    }
}
