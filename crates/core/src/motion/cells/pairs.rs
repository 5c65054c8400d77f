//! The pair bound: exact step counts for *two* robots to be inside the target at once.
//!
//! The lower bound of [`CellWorld::lower_bound`] asks each robot alone: a move brings
//! one robot at most one step closer. Two robots share every move, so bringing both
//! home can take far longer than bringing the farther one home (one is pushed against
//! a wall while the other needs the opposite move). [`PairSteps`] is the exact answer
//! for every pair of cells — the length of the shortest move sequence that leaves both
//! inside the target — found by one breadth-first search backwards over the product
//! automaton (pairs of cells, each move applied to both). The largest pair count over
//! the occupied cells is a lower bound for the whole swarm at least as strong as the
//! single-robot one, and often much stronger on branching maps.
//!
//! The table has one entry per unordered pair, `n (n + 1) / 2` 16-bit counts for `n`
//! cells (about 160 MB at 12,600 cells), so it is built only up to a size the caller
//! allows.

use std::sync::atomic::{AtomicU16, Ordering};

use rayon::prelude::*;

use super::{CellWorld, NONE, Occupied};

/// Not (yet) reached: no sequence leaves both robots in the target.
const UNSET: u16 = u16::MAX;

/// Exact step counts for every pair of cells to be inside the target at once.
#[derive(Debug)]
pub struct PairSteps {
    cells: usize,
    /// `steps[tri(a, b)]` for `a ≤ b`; [`UNSET`] where never.
    steps: Vec<u16>,
}

/// Index of the unordered pair `{a, b}`.
#[inline]
fn tri(a: u32, b: u32) -> usize {
    let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
    let hi = hi as usize;
    hi * (hi + 1) / 2 + lo as usize
}

impl PairSteps {
    /// Bytes the table needs for a world of `cells` cells.
    pub fn bytes_for(cells: usize) -> usize {
        cells * (cells + 1) / 2 * std::mem::size_of::<u16>()
    }

    /// The table of `world`, or `None` when it would need more than `max_bytes` or
    /// the world is not a grid world ([`CellWorld::is_lattice`]).
    /// Counts beyond 65,534 steps are not tracked (such pairs read as never).
    pub fn new<const D: usize>(world: &CellWorld<D>, max_bytes: usize) -> Option<Self> {
        let n = world.cells();
        // The backward step below relies on lattice moves (at most two cells end on a
        // cell under one move).
        if Self::bytes_for(n) > max_bytes || !world.is_lattice() {
            return None;
        }
        let moves = world.moves();
        // Predecessors of cell t under move m: the cell that moves onto t and t itself
        // when it is blocked — at most two.
        let mut preds = vec![[NONE; 2]; n * moves];
        for c in 0..n as u32 {
            for m in 0..moves {
                let t = world.next(c, m);
                let slot = &mut preds[t as usize * moves + m];
                let k = usize::from(slot[0] != NONE);
                slot[k] = c;
            }
        }
        let steps: Vec<AtomicU16> = (0..n * (n + 1) / 2)
            .into_par_iter()
            .map(|_| AtomicU16::new(UNSET))
            .collect();
        let inside: Vec<u32> = (0..n as u32).filter(|&c| world.in_target(c)).collect();
        let mut frontier: Vec<(u32, u32)> = Vec::new();
        for (i, &a) in inside.iter().enumerate() {
            for &b in &inside[i..] {
                steps[tri(a, b)].store(0, Ordering::Relaxed);
                frontier.push((a, b));
            }
        }
        let mut level: u16 = 0;
        while !frontier.is_empty() && level < UNSET - 1 {
            level += 1;
            frontier = frontier
                .par_chunks(4096)
                .flat_map_iter(|chunk| {
                    let mut out = Vec::new();
                    for &(a, b) in chunk {
                        for m in 0..moves {
                            let (pa, pb) =
                                (preds[a as usize * moves + m], preds[b as usize * moves + m]);
                            for &x in pa.iter().filter(|&&x| x != NONE) {
                                for &y in pb.iter().filter(|&&y| y != NONE) {
                                    let s = &steps[tri(x, y)];
                                    if s.load(Ordering::Relaxed) == UNSET
                                        && s.compare_exchange(
                                            UNSET,
                                            level,
                                            Ordering::Relaxed,
                                            Ordering::Relaxed,
                                        )
                                        .is_ok()
                                    {
                                        out.push((x, y));
                                    }
                                }
                            }
                        }
                    }
                    out
                })
                .collect();
        }
        Some(Self {
            cells: n,
            steps: steps.into_iter().map(AtomicU16::into_inner).collect(),
        })
    }

    /// Number of cells of the world the table was built for.
    pub fn cells(&self) -> usize {
        self.cells
    }

    /// Steps for robots on `a` and `b` to be inside the target at once; `None` when
    /// no sequence does it.
    #[inline]
    pub fn get(&self, a: u32, b: u32) -> Option<u32> {
        let s = self.steps[tri(a, b)];
        (s != UNSET).then_some(u32::from(s))
    }

    /// The largest pair count over the occupied cells (a single cell counts as the
    /// pair with itself): a lower bound on the steps until every robot of `occ` is
    /// inside the target at once; `None` when some pair can never be.
    pub fn bound(&self, occ: &Occupied) -> Option<u32> {
        let cells = &occ.cells;
        cells
            .par_iter()
            .enumerate()
            .map(|(i, &a)| {
                cells[i..]
                    .iter()
                    .try_fold(0u32, |worst, &b| self.get(a, b).map(|s| worst.max(s)))
            })
            .try_reduce(|| 0, |x, y| Some(x.max(y)))
    }
}
