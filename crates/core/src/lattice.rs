//! Lattice mazes: maps made of square cells on a regular pitch.
//!
//! Mazes built for tilt and global-control experiments (and those of
//! [`maps::maze`](crate::maps::maze)) are *lattices*: `corridor`-wide cells every
//! `pitch` pixels along each axis, joined by passages as wide as the cells, with walls
//! of `pitch − corridor` pixels between them and nothing else free. In such a map a
//! push along an axis for exactly one pitch moves every robot of a cell the same way:
//! on to the neighbouring cell at the same offset when the passage is open, or against
//! the wall of its own cell when it is not. So the cells, with the 2·D axis pushes of
//! one pitch, are an exact automaton of the continuous motion for the robots that lie
//! inside a cell's span on every axis (*in phase*); planners can plan over cells
//! instead of pixels (see [`CellWorld::of_lattice`](crate::motion::cells::CellWorld::of_lattice)).

use crate::grid::Grid;

/// Pitches tried by [`Lattice::detect`].
const MAX_PITCH: usize = 64;

/// Fewest cells along every axis for a map to count as a lattice.
const MIN_CELLS: usize = 4;

/// The lattice of a lattice maze (see the module documentation), in node coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lattice<const D: usize> {
    /// Distance between the starts of neighbouring cells, pixels.
    pub pitch: usize,
    /// Width of a cell and of a passage, pixels (`pitch − corridor` is the wall).
    pub corridor: usize,
    /// Node coordinates of the first node of cell 0.
    pub origin: [usize; D],
    /// Cells along each axis.
    pub cells: [usize; D],
}

/// Where a node lies along one axis of a lattice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Part {
    /// In the span of cell `q`.
    Cell(usize),
    /// In the wall after cell `q` (a passage to cell `q + 1` where it is open).
    Wall(usize),
    /// Before the first cell or after the last.
    Outside,
}

impl<const D: usize> Lattice<D> {
    /// The lattice of `grid`'s map, if it is a lattice maze: at least four cells along
    /// every axis, every cell and every passage wholly free or wholly blocked, every
    /// node where walls cross blocked, every free passage between two free cells, and
    /// nothing free outside the cells. The smallest pitch (3 to 64 pixels, corridors of
    /// at least 2) that fits is returned.
    ///
    /// # Performance
    /// One pass over the nodes for the pitch that fits; a wrong one is refuted within
    /// a few rows (a free node where walls would cross), so a 2048² maze takes some
    /// tens of milliseconds and an open map much less.
    pub fn detect(grid: &Grid<D>) -> Option<Self> {
        let layout = grid.layout();
        let free = grid.free_padded();
        let shape = layout.shape;
        // The first free node: the first node of some cell on every axis.
        let first = layout.interior().find(|&i| free[i])?;
        let first = layout.coords(first).map(|x| x as usize);
        for pitch in 3..=MAX_PITCH.min(*shape.iter().max()?) {
            for corridor in 2..pitch {
                let origin = first.map(|x| x % pitch);
                let mut cells = [0; D];
                for k in 0..D {
                    if shape[k] < origin[k] + corridor {
                        cells[k] = 0;
                    } else {
                        cells[k] = (shape[k] - origin[k] - corridor) / pitch + 1;
                    }
                }
                if cells.iter().any(|&n| n < MIN_CELLS) {
                    continue;
                }
                let lattice = Self {
                    pitch,
                    corridor,
                    origin,
                    cells,
                };
                if lattice.fits(grid) {
                    return Some(lattice);
                }
            }
        }
        None
    }

    /// Where coordinate `x` lies along axis `k`.
    fn part(&self, k: usize, x: usize) -> Part {
        if x < self.origin[k] {
            return Part::Outside;
        }
        let (q, r) = (
            (x - self.origin[k]) / self.pitch,
            (x - self.origin[k]) % self.pitch,
        );
        match (q < self.cells[k], r < self.corridor) {
            (false, _) => Part::Outside,
            (true, true) => Part::Cell(q),
            (true, false) if q + 1 < self.cells[k] => Part::Wall(q),
            (true, false) => Part::Outside,
        }
    }

    /// Whether every node of `grid` agrees with this lattice (see [`Lattice::detect`]).
    fn fits(&self, grid: &Grid<D>) -> bool {
        let layout = grid.layout();
        let free = grid.free_padded();
        let is_free = |c: [usize; D]| free[layout.index(c)];
        for i in layout.interior() {
            let c = layout.coords(i).map(|x| x as usize);
            let parts: [Part; D] = std::array::from_fn(|k| self.part(k, c[k]));
            let walls = parts.iter().filter(|p| matches!(p, Part::Wall(_))).count();
            let outside = parts.contains(&Part::Outside);
            if outside || walls > 1 {
                if free[i] {
                    return false;
                }
                continue;
            }
            // The block's first node decides; a free passage needs both its cells.
            let q: [usize; D] = std::array::from_fn(|k| match parts[k] {
                Part::Cell(q) | Part::Wall(q) => q,
                Part::Outside => unreachable!("handled above"),
            });
            let start = self.cell_start(q);
            let mut first = start;
            for k in 0..D {
                if let Part::Wall(_) = parts[k] {
                    first[k] += self.corridor;
                }
            }
            if free[i] != is_free(first) {
                return false;
            }
            if walls == 1 && free[i] {
                let k = (0..D)
                    .find(|&k| matches!(parts[k], Part::Wall(_)))
                    .expect("one wall axis");
                let mut next = start;
                next[k] += self.pitch;
                if !is_free(start) || !is_free(next) {
                    return false;
                }
            }
        }
        true
    }

    /// Node coordinates of the first node of the cell with lattice coordinates `q`.
    pub fn cell_start(&self, q: [usize; D]) -> [usize; D] {
        std::array::from_fn(|k| self.origin[k] + q[k] * self.pitch)
    }

    /// The lattice coordinates of the cell a node belongs to: the cell whose span
    /// holds it, or the cell before the wall it lies in (so every free node belongs
    /// to exactly one cell). `None` outside the lattice.
    pub fn cell_of_node(&self, c: [usize; D]) -> Option<[usize; D]> {
        let mut q = [0; D];
        for k in 0..D {
            q[k] = match self.part(k, c[k]) {
                Part::Cell(q) | Part::Wall(q) => q,
                Part::Outside => return None,
            };
        }
        Some(q)
    }

    /// Whether position `p` lies at least `margin` inside the span of a cell on every
    /// axis.
    pub fn well_inside(&self, p: [f64; D], margin: f64) -> bool {
        (0..D).all(|k| {
            let r = (p[k] - (self.origin[k] as f64 - 0.5)).rem_euclid(self.pitch as f64);
            r >= margin && r <= self.corridor as f64 - margin
        })
    }

    /// Whether position `p` lies within the span of a cell along axis `k` (between the
    /// faces of its first and last nodes), where the cell moves of the lattice are
    /// exact.
    pub fn in_phase(&self, p: [f64; D], k: usize) -> bool {
        let r = (p[k] - (self.origin[k] as f64 - 0.5)).rem_euclid(self.pitch as f64);
        r < self.corridor as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maps;

    #[test]
    fn a_generated_maze_is_found_with_its_lattice() {
        for (size, corridor) in [(100, 4), (200, 8), (120, 2)] {
            let m = maps::maze(size, 3, corridor, 0.05).unwrap();
            let grid = m.canvas.clone().into_grid();
            let l = Lattice::detect(&grid).expect("a maze is a lattice");
            let wall = (corridor / 3).max(1);
            assert_eq!(
                (l.pitch, l.corridor),
                (corridor + wall, corridor),
                "{size} {corridor}"
            );
            let n = (size - wall) / (corridor + wall);
            assert_eq!(l.cells, [n, n]);
            // The target (the centre of the first cell) is in cell (0, 0).
            let t = m.target.map(|x| x as usize);
            assert_eq!(l.cell_of_node(t), Some([0, 0]));
            assert!(l.in_phase(m.target, 0) && l.in_phase(m.target, 1));
        }
    }

    #[test]
    fn maps_that_are_not_lattices_are_refused() {
        let vessel = maps::vessel(200, 3).unwrap().canvas.into_grid();
        assert_eq!(Lattice::detect(&vessel), None);
        let open = Grid::new([50, 50], &[true; 2500]).unwrap();
        assert_eq!(Lattice::detect(&open), None);
        // A maze with one pixel of a wall opened is no longer a lattice.
        let m = maps::maze(100, 3, 4, 0.0).unwrap();
        let mut grid = m.canvas.clone();
        let l = Lattice::detect(&grid.clone().into_grid()).unwrap();
        let s = l.cell_start([1, 1]);
        let corner = [s[0] + l.corridor, s[1] + l.corridor];
        grid.rect(corner, [corner[0] + 1, corner[1] + 1], true);
        assert_eq!(Lattice::detect(&grid.into_grid()), None);
    }

    #[test]
    fn phase_is_the_span_of_the_cells() {
        let l = Lattice {
            pitch: 10,
            corridor: 8,
            origin: [5, 5],
            cells: [4, 4],
        };
        // Cell 0 spans nodes 5..=12, i.e. positions [4.5, 12.5).
        for (x, ok) in [
            (4.6, true),
            (12.4, true),
            (12.6, false),
            (14.4, false),
            (14.6, true),
        ] {
            assert_eq!(l.in_phase([x, 8.0], 0), ok, "{x}");
        }
        assert_eq!(
            l.cell_of_node([13, 8]),
            Some([0, 0]),
            "a passage node belongs to the cell before it"
        );
        assert_eq!(l.cell_of_node([15, 8]), Some([1, 0]));
        assert_eq!(l.cell_of_node([3, 8]), None);
    }
}
