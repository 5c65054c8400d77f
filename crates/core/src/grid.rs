//! The free space Ω of a map as a regular grid, and its boundary rings.

use std::sync::{Arc, OnceLock};

use crate::error::CoreError;
use crate::lattice::Lattice;
use crate::layout::{Layout, axis_offsets};
use crate::motion::WallNormals;

/// Ghost layers around every internal array: enough for the biharmonic stencil
/// (radius 2) and for the 16-neighbourhood of the distance computation.
pub const PAD: usize = 2;

/// A binary map on a `D`-dimensional regular grid: node spacing 1, node `c` at
/// position `c` (x = column, y = row, origin at the first node).
///
/// Besides the mask it records each free node's *depth*: 1 on the boundary ∂Ω (a free
/// node with an obstacle or the map's edge among its 2·D axis neighbours), 2 on the
/// next ring (a free node, not on ∂Ω, with a ∂Ω node among its axis neighbours), 3
/// for everything deeper. Obstacles have depth 0.
#[derive(Debug, Clone)]
pub struct Grid<const D: usize> {
    layout: Layout<D>,
    free: Vec<bool>,
    depth: Vec<u8>,
    free_nodes: usize,
    /// The smooth walls' normals, built on first use (sliding robots need them, most
    /// other users do not).
    walls: OnceLock<Arc<WallNormals<D>>>,
    /// The map's lattice, if it is a lattice maze, found on first use.
    lattice: OnceLock<Option<Lattice<D>>>,
    /// The distance pass's open moves per node, built on first use.
    open_moves: OnceLock<Vec<u16>>,
}

/// A planar map.
pub type Grid2 = Grid<2>;

impl<const D: usize> Grid<D> {
    /// Build a grid from a row-major mask (axis 0 fastest: `free[y * width + x]` in 2-D).
    ///
    /// # Errors
    /// [`CoreError::EmptyMap`] for a zero extent, [`CoreError::MaskSize`] when the mask
    /// does not have `shape.product()` cells, [`CoreError::NoFreeSpace`] when every node
    /// is an obstacle.
    pub fn new(shape: [usize; D], free: &[bool]) -> Result<Self, CoreError> {
        let expected: usize = shape.iter().product();
        if expected == 0 {
            return Err(CoreError::EmptyMap {
                width: shape.first().copied().unwrap_or(0),
                height: shape.get(1).copied().unwrap_or(1),
            });
        }
        if free.len() != expected {
            return Err(CoreError::MaskSize {
                shape: shape.to_vec(),
                got: free.len(),
                expected,
            });
        }
        let free_nodes = free.iter().filter(|&&f| f).count();
        if free_nodes == 0 {
            return Err(CoreError::NoFreeSpace { nodes: expected });
        }
        let layout = Layout::new(shape, PAD);
        let free = layout.pad_array(free, false);
        let axes: Vec<isize> = axis_offsets::<D>()
            .into_iter()
            .map(|o| layout.offset(o))
            .collect();
        let mut depth = vec![0u8; layout.len];
        let interior: Vec<usize> = layout.interior().filter(|&i| free[i]).collect();
        for &i in &interior {
            let on_boundary = axes.iter().any(|&o| !free[(i as isize + o) as usize]);
            depth[i] = if on_boundary { 1 } else { 3 };
        }
        for &i in &interior {
            if depth[i] == 3 && axes.iter().any(|&o| depth[(i as isize + o) as usize] == 1) {
                depth[i] = 2;
            }
        }
        Ok(Self {
            layout,
            free,
            depth,
            free_nodes,
            walls: OnceLock::new(),
            lattice: OnceLock::new(),
            open_moves: OnceLock::new(),
        })
    }

    /// The padded layout shared by every array of this grid.
    pub fn layout(&self) -> &Layout<D> {
        &self.layout
    }

    /// Extent along each axis.
    pub fn shape(&self) -> [usize; D] {
        self.layout.shape
    }

    /// Number of nodes (free and obstacle).
    pub fn nodes(&self) -> usize {
        self.layout.nodes()
    }

    /// Number of free nodes.
    pub fn free_nodes(&self) -> usize {
        self.free_nodes
    }

    /// Padded free mask (false in the padding).
    pub fn free_padded(&self) -> &[bool] {
        &self.free
    }

    /// Padded depth array (0 obstacle, 1 ∂Ω, 2 second ring, 3 deeper).
    pub fn depth_padded(&self) -> &[u8] {
        &self.depth
    }

    /// The unit normals of the walls as smooth surfaces at the boundary nodes
    /// ([`WallNormals`]), computed on the first call and kept: about 2 µs per boundary
    /// node (0.09 s for a 2048² map of 400 disks with 48,000 boundary nodes, where
    /// `Grid::new` takes 0.02 s).
    pub fn wall_normals(&self) -> &WallNormals<D> {
        self.walls.get_or_init(|| Arc::new(WallNormals::new(self)))
    }

    /// Per padded node, the moves of the distance pass open from it, as bits (planar
    /// maps only; empty otherwise): built on the first call and kept, 2–3 ms for
    /// a 512² map.
    pub(crate) fn open_moves(&self) -> &[u16] {
        self.open_moves
            .get_or_init(|| crate::distance::open_moves(self))
    }

    /// The map's lattice if it is a lattice maze ([`Lattice::detect`]), found on the
    /// first call and kept.
    pub fn lattice(&self) -> Option<&Lattice<D>> {
        self.lattice.get_or_init(|| Lattice::detect(self)).as_ref()
    }

    /// Whether the node at integer coordinates `c` exists and is free.
    #[inline]
    pub fn is_free(&self, c: [isize; D]) -> bool {
        self.layout.contains(c) && self.free[self.layout.index_signed(c)]
    }

    /// Depth of the node at `c` (0 for obstacles and outside the map).
    pub fn depth(&self, c: [isize; D]) -> u8 {
        if self.layout.contains(c) {
            self.depth[self.layout.index_signed(c)]
        } else {
            0
        }
    }

    /// Whether the node at `c` is on the boundary ∂Ω.
    pub fn is_boundary(&self, c: [isize; D]) -> bool {
        self.depth(c) == 1
    }

    /// The node nearest to the point `p` (rounded coordinates), if it lies in the map.
    pub fn nearest_node(&self, p: [f64; D]) -> Option<[isize; D]> {
        let mut c = [0isize; D];
        for k in 0..D {
            if !p[k].is_finite() {
                return None;
            }
            c[k] = round_to_isize(p[k]);
        }
        self.layout.contains(c).then_some(c)
    }

    /// Whether a point lies in free space: its nearest node is free. This is the
    /// continuous free space used by streamlines and robots: each free node owns the
    /// unit box around it.
    pub fn point_is_free(&self, p: [f64; D]) -> bool {
        self.nearest_node(p).is_some_and(|c| self.is_free(c))
    }
}

/// `x.round() as isize` (half away from zero) without a library call: this is on the
/// hot path of every robot move.
#[inline]
pub(crate) fn round_to_isize(x: f64) -> isize {
    let t = x as isize; // truncation towards zero
    let f = x - t as f64;
    // Saturating: a coordinate beyond the isize range stays far outside any map.
    if f >= 0.5 {
        t.saturating_add(1)
    } else if f <= -0.5 {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// `x.floor() as isize` without a library call.
#[inline]
pub(crate) fn floor_to_isize(x: f64) -> isize {
    let t = x as isize;
    if (t as f64) > x {
        t.saturating_sub(1)
    } else {
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_rounding_matches_the_library() {
        for i in -2000i64..2000 {
            let x = i as f64 * 0.25 + [0.0, 1e-9, -1e-9, 0.37][i.rem_euclid(4) as usize];
            assert_eq!(round_to_isize(x), x.round() as isize, "{x}");
            assert_eq!(floor_to_isize(x), x.floor() as isize, "{x}");
        }
        // Beyond the isize range: saturated like `as`, no overflow.
        for x in [-1e300, 1e300, f64::MIN, f64::MAX] {
            assert_eq!(round_to_isize(x), x.round() as isize, "{x}");
            assert_eq!(floor_to_isize(x), x.floor() as isize, "{x}");
        }
    }

    fn grid(rows: &[&str]) -> Grid2 {
        let w = rows[0].len();
        let free: Vec<bool> = rows
            .iter()
            .flat_map(|r| r.chars().map(|c| c == '.'))
            .collect();
        Grid2::new([w, rows.len()], &free).unwrap()
    }

    #[test]
    fn rings_are_counted_from_walls_and_edges() {
        let g = grid(&[
            ".......", ".......", ".......", "...#...", ".......", ".......", ".......",
        ]);
        assert_eq!(g.depth([0, 0]), 1);
        assert_eq!(g.depth([1, 1]), 2);
        assert_eq!(
            g.depth([2, 2]),
            2,
            "diagonal to the obstacle's ring-1 neighbours"
        );
        assert_eq!(g.depth([3, 2]), 1, "touches the obstacle");
        assert_eq!(g.depth([3, 3]), 0);
        assert_eq!(g.depth([1, 3]), 2);
        assert_eq!(g.depth([-1, 0]), 0);
        assert_eq!(g.free_nodes(), 48);
    }

    #[test]
    fn bad_masks_are_rejected() {
        assert!(matches!(
            Grid2::new([0, 3], &[]),
            Err(CoreError::EmptyMap { .. })
        ));
        assert!(matches!(
            Grid2::new([2, 2], &[true; 3]),
            Err(CoreError::MaskSize { .. })
        ));
        assert!(matches!(
            Grid2::new([2, 2], &[false; 4]),
            Err(CoreError::NoFreeSpace { nodes: 4 })
        ));
    }

    #[test]
    fn points_belong_to_their_nearest_node() {
        let g = grid(&["..#", "..."]);
        assert!(g.point_is_free([1.49, 0.0]));
        assert!(!g.point_is_free([1.51, 0.0]));
        assert!(!g.point_is_free([-0.6, 0.0]));
        assert!(!g.point_is_free([f64::NAN, 0.0]));
    }
}
