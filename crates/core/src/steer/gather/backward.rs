//! Sequences built from their end: a beam search over *preimages*.
//!
//! For a move sequence `w`, its preimage is the set of cells from which `w` leads
//! into the target. Putting a move `a` in front of `w` gives the preimage
//! `{c : next(c, a) ∈ preimage(w)}`. A sequence gathers the swarm exactly when its
//! preimage holds every occupied cell, so the search starts from the target cells
//! (the empty sequence) and puts moves in front, keeping the `width` largest
//! preimages at each length (more occupied cells held first on ties), until one
//! holds them all. A preimage met before is never kept again: the shorter sequence
//! to it is already in the search (preimages are told apart by a 64-bit hash; a
//! collision only drops a candidate, and the result is a true sequence either way).
//!
//! Forward, a planner must first see that pressing cells against walls will later
//! let them go home together; backward, the preimage simply grows wherever a move
//! funnels cells into it. On the dense, dispersed swarms of the grid benchmarks this
//! finds much shorter first sequences than escorting cells home one by one.
//!
//! Where every move of the world is a translation (the grid world: a robot moves by
//! the move's step when that cell is free and stays otherwise), sets are bitmaps of
//! the world's bounding box and a preimage is a few word operations per 64 nodes
//! (see [`Space`]); elsewhere (slide motion's approximate worlds) one look-up per
//! cell.

use std::time::Instant;

use rayon::prelude::*;
use rustc_hash::FxHashSet;

use crate::motion::cells::CellWorld;

/// A set of cells as bits (of cell indices, or of a bitmap: see [`Space`]).
type Bits = Vec<u64>;

/// How sets of cells are held, and how a preimage is taken.
pub(super) enum Space {
    /// Bit `c` is cell `c`; a preimage looks up every cell's move.
    Cells { cells: usize, moves: usize },
    /// Bit `i` is node `i` of the world's bounding box, padded by the longest step
    /// and flattened row-major: a preimage under a translation by `shift[a]` bits is
    /// `(world & P shifted) | (P & stay[a])`, where `stay[a]` holds the cells whose
    /// move `a` is blocked.
    Bitmap {
        world: Bits,
        stay: Vec<Bits>,
        shift: Vec<isize>,
        /// Cell → bit.
        bit: Vec<u32>,
    },
}

impl Space {
    pub(super) fn of<const D: usize>(world: &CellWorld<D>) -> Self {
        Self::bitmap(world).unwrap_or(Space::Cells {
            cells: world.cells(),
            moves: world.moves(),
        })
    }

    /// The bitmap space, when every move is a translation and the bounding box is
    /// not much larger than the world.
    fn bitmap<const D: usize>(world: &CellWorld<D>) -> Option<Self> {
        let n = world.cells() as u32;
        if n == 0 {
            return None;
        }
        // Each move's step: where it takes the first cell it moves.
        let steps: Vec<[isize; D]> = (0..world.moves())
            .map(|a| {
                let c = (0..n).find(|&c| world.next(c, a) != c)?;
                let (p, q) = (world.coords(c), world.coords(world.next(c, a)));
                Some(std::array::from_fn(|k| q[k] - p[k]))
            })
            .collect::<Option<_>>()?;
        let reach = steps.iter().flatten().map(|s| s.unsigned_abs()).max()?;
        let mut lo = [isize::MAX; D];
        let mut hi = [isize::MIN; D];
        for c in 0..n {
            let x = world.coords(c);
            for k in 0..D {
                lo[k] = lo[k].min(x[k] - reach as isize);
                hi[k] = hi[k].max(x[k] + reach as isize);
            }
        }
        let dims: [usize; D] = std::array::from_fn(|k| (hi[k] - lo[k] + 1) as usize);
        let volume: usize = dims.iter().product();
        if volume > 16 * n as usize {
            return None;
        }
        let flat = |x: [isize; D]| -> usize {
            (0..D)
                .rev()
                .fold(0, |i, k| i * dims[k] + (x[k] - lo[k]) as usize)
        };
        let bit: Vec<u32> = (0..n).map(|c| flat(world.coords(c)) as u32).collect();
        let mut cell_at = vec![u32::MAX; volume];
        for c in 0..n {
            cell_at[bit[c as usize] as usize] = c;
        }
        let words = volume.div_ceil(64);
        let mut map = vec![0u64; words];
        for &b in &bit {
            set(&mut map, b as usize);
        }
        let mut stay = Vec::with_capacity(steps.len());
        let mut shift = Vec::with_capacity(steps.len());
        for (a, s) in steps.iter().enumerate() {
            let offset = (0..D)
                .rev()
                .fold(0isize, |i, k| i * dims[k] as isize + s[k]);
            let mut blocked = vec![0u64; words];
            for c in 0..n {
                let dest = cell_at[(bit[c as usize] as isize + offset) as usize];
                match world.next(c, a) {
                    m if m == c && dest == u32::MAX => set(&mut blocked, bit[c as usize] as usize),
                    m if m == dest => {}
                    _ => return None,
                }
            }
            stay.push(blocked);
            shift.push(offset);
        }
        Some(Space::Bitmap {
            world: map,
            stay,
            shift,
            bit,
        })
    }

    pub(super) fn words(&self) -> usize {
        match self {
            Space::Cells { cells, .. } => cells.div_ceil(64),
            Space::Bitmap { world, .. } => world.len(),
        }
    }

    pub(super) fn of_cells(&self, cells: impl IntoIterator<Item = u32>) -> Bits {
        let mut b = vec![0; self.words()];
        for c in cells {
            let i = match self {
                Space::Cells { .. } => c as usize,
                Space::Bitmap { bit, .. } => bit[c as usize] as usize,
            };
            set(&mut b, i);
        }
        b
    }

    /// Whether the set `b` holds every cell of `cells`.
    pub(super) fn holds(&self, b: &[u64], cells: &[u32]) -> bool {
        cells.iter().all(|&c| match self {
            Space::Cells { .. } => get(b, c as usize),
            Space::Bitmap { bit, .. } => get(b, bit[c as usize] as usize),
        })
    }

    /// What one [`Space::preimage`] costs, in the units of cell moves: one per word
    /// of a bitmap, one per cell otherwise.
    pub(super) fn preimage_work(&self) -> u64 {
        match self {
            Space::Cells { cells, .. } => *cells as u64,
            Space::Bitmap { world, .. } => world.len() as u64,
        }
    }

    /// The preimage of `p` under move `a`, into `out`.
    pub(super) fn preimage<const D: usize>(
        &self,
        world: &CellWorld<D>,
        p: &[u64],
        a: usize,
        out: &mut [u64],
    ) {
        match self {
            Space::Cells { cells, moves } => {
                debug_assert_eq!(*moves, world.moves());
                out.fill(0);
                for c in 0..*cells as u32 {
                    if get(p, world.next(c, a) as usize) {
                        set(out, c as usize);
                    }
                }
            }
            Space::Bitmap {
                world: map,
                stay,
                shift,
                ..
            } => {
                shifted(p, shift[a], out);
                for ((o, (&m, &s)), &q) in out.iter_mut().zip(map.iter().zip(&stay[a])).zip(p) {
                    *o = (*o & m) | (q & s);
                }
            }
        }
    }
}

fn set(b: &mut [u64], i: usize) {
    b[i / 64] |= 1 << (i % 64);
}

fn get(b: &[u64], i: usize) -> bool {
    b[i / 64] >> (i % 64) & 1 == 1
}

/// `out[i] = p[i + s]` bit by bit (zero beyond the ends).
fn shifted(p: &[u64], s: isize, out: &mut [u64]) {
    let n = p.len() as isize;
    let (q, r) = (s.div_euclid(64), s.rem_euclid(64) as u32);
    let word = |i: isize| {
        if (0..n).contains(&i) {
            p[i as usize]
        } else {
            0
        }
    };
    let edge = |i: isize| {
        let j = i + q;
        if r == 0 {
            word(j)
        } else {
            (word(j) >> r) | (word(j + 1) << (64 - r))
        }
    };
    // Words whose sources p[i + q] and p[i + q + 1] both exist.
    let lo = (-q).clamp(0, n) as usize;
    let hi = ((n - 1 - q).clamp(0, n) as usize).max(lo);
    for i in (0..lo).chain(hi..out.len()) {
        out[i] = edge(i as isize);
    }
    if lo == hi {
        return;
    }
    let from = (lo as isize + q) as usize;
    let inner = &mut out[lo..hi];
    if r == 0 {
        inner.copy_from_slice(&p[from..from + inner.len()]);
    } else {
        for (o, w) in inner.iter_mut().zip(p[from..].windows(2)) {
            *o = (w[0] >> r) | (w[1] << (64 - r));
        }
    }
}

/// A preimage's size, the occupied cells it holds and its hash, in one pass (the
/// hash mixes each word with its index on its own, so that words are taken in
/// parallel rather than one after another).
fn score(b: &[u64], occupied: &[u64]) -> (u32, u32, u64) {
    let (mut size, mut held, mut h) = (0, 0, 0u64);
    for (i, (&w, &o)) in b.iter().zip(occupied).enumerate() {
        size += w.count_ones();
        held += (w & o).count_ones();
        let mixed = (w ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
            .wrapping_mul(0xBF58_476D_1CE4_E5B9);
        h = h.wrapping_add(mixed ^ (mixed >> 31));
    }
    (size, held, h)
}

fn ones(b: &[u64]) -> u32 {
    b.iter().map(|w| w.count_ones()).sum()
}

fn common(a: &[u64], b: &[u64]) -> u32 {
    a.iter().zip(b).map(|(x, y)| (x & y).count_ones()).sum()
}

fn hash(b: &[u64]) -> u64 {
    score(b, b).2
}

/// One entry of the beam at some length: where it came from.
#[derive(Clone, Copy)]
struct Entry {
    /// Index of the entry it was made from in the beam one move shorter.
    parent: u32,
    /// The move put in front.
    letter: u8,
}

/// A scored candidate: (preimage size, occupied cells held, hash, parent, move).
type Scored = (u32, u32, u64, u32, u8);

/// A sequence of moves that takes every cell of `cells` into the target of
/// `world`, found by a beam search backwards from the target over the sets of cells
/// that a sequence brings home (its *preimages*), with `width` of them kept per
/// length, the largest first (more of `cells` held first on ties).
/// `None` when none is found within `cap` moves, by `deadline`, or with `width` 0.
///
/// # Performance
/// `width × moves` preimages per move of the sequence. In the grid world (every move
/// a translation) a preimage is a bitmap of the map: about 3 s for 772 moves with
/// width 256 on the 6,798 free pixels of the 200² benchmark vessel tree; in other
/// worlds one look-up per cell.
pub fn backward_sequence<const D: usize>(
    world: &CellWorld<D>,
    cells: &[u32],
    width: usize,
    cap: usize,
    deadline: Option<Instant>,
) -> Option<Vec<u8>> {
    if width == 0 {
        return None;
    }
    let space = Space::of(world);
    let target = space.of_cells((0..world.cells() as u32).filter(|&c| world.in_target(c)));
    bridge(
        &space, world, cells, target, width, cap, false, deadline, &mut 0,
    )
}

/// A sequence that takes every cell of `cells` into the set `target`, by the beam
/// search of [`backward_sequence`] (`held_first`: more of `cells` held ranks before
/// a larger preimage); the work it took is added to `spent`, in the units of
/// [`Space::preimage_work`].
#[allow(clippy::too_many_arguments)]
pub(super) fn bridge<const D: usize>(
    space: &Space,
    world: &CellWorld<D>,
    cells: &[u32],
    target: Bits,
    width: usize,
    cap: usize,
    held_first: bool,
    deadline: Option<Instant>,
    spent: &mut u64,
) -> Option<Vec<u8>> {
    if width == 0 {
        return None;
    }
    let occupied = space.of_cells(cells.iter().copied());
    let all = ones(&occupied);
    if common(&target, &occupied) == all {
        return Some(Vec::new());
    }
    let words = space.words();
    let mut seen = FxHashSet::default();
    seen.insert(hash(&target));
    let mut beam: Vec<Bits> = vec![target];
    let mut levels: Vec<Vec<Entry>> = Vec::new();
    let occupied = &occupied;
    for _ in 0..cap {
        if deadline.is_some_and(|d| Instant::now() >= d) {
            return None;
        }
        *spent += (beam.len() * world.moves()) as u64 * space.preimage_work();
        // Every entry with every move in front, scored; the preimages are made again
        // for the few kept (cheaper than holding them all).
        let mut next: Vec<Scored> = beam
            .par_iter()
            .enumerate()
            .flat_map_iter(|(i, p)| {
                let mut out = vec![0; words];
                (0..world.moves())
                    .map(|a| {
                        space.preimage(world, p, a, &mut out);
                        let (size, held, hash) = score(&out, occupied);
                        (size, held, hash, i as u32, a as u8)
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
        if held_first {
            next.sort_unstable_by(|x, y| (y.1, y.0, x.3, x.4).cmp(&(x.1, x.0, y.3, y.4)));
        } else {
            next.sort_unstable_by(|x, y| (y.0, y.1, x.3, x.4).cmp(&(x.0, x.1, y.3, y.4)));
        }
        if let Some(done) = next.iter().find(|e| e.1 == all) {
            return Some(unwind(&levels, done.3, done.4));
        }
        let kept: Vec<Entry> = next
            .into_iter()
            .filter(|e| seen.insert(e.2))
            .take(width)
            .map(|(_, _, _, parent, letter)| Entry { parent, letter })
            .collect();
        if kept.is_empty() {
            return None;
        }
        *spent += kept.len() as u64 * space.preimage_work();
        beam = kept
            .par_iter()
            .map(|e| {
                let mut out = vec![0; words];
                space.preimage(world, &beam[e.parent as usize], e.letter as usize, &mut out);
                out
            })
            .collect();
        levels.push(kept);
    }
    None
}

/// The sequence of the entry made from `parent` of the last level by `letter`: the
/// moves in the order they are made (the last put in front first).
fn unwind(levels: &[Vec<Entry>], parent: u32, letter: u8) -> Vec<u8> {
    let mut out = vec![letter];
    let mut i = parent as usize;
    for level in levels.iter().rev() {
        let e = level[i];
        out.push(e.letter);
        i = e.parent as usize;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::cells::{PairSteps, subset_steps};
    use crate::{FieldParams, FieldSolver, Grid2, Pde, Target};

    /// A comb of dead-end teeth of different lengths and widths off a corridor (five
    /// teeth, or three on a shorter one), one tooth entered only diagonally, and the
    /// target at one end of the corridor.
    fn comb(teeth: usize) -> CellWorld<2> {
        let (w, h) = (22, 12);
        let mut free = vec![false; w * h];
        let mut open = |x: usize, y: usize| free[y * w + x] = true;
        for x in 1..(4 * teeth + 1).min(21) {
            open(x, 1);
            open(x, 2);
        }
        for (k, x) in [4usize, 8, 12, 16, 19].into_iter().take(teeth).enumerate() {
            for y in 3..(5 + 2 * k).min(11) {
                open(x, y);
                if k % 2 == 1 {
                    open(x - 1, y);
                }
            }
        }
        if teeth > 3 {
            open(13, 6);
            open(14, 7);
        }
        let grid = Grid2::new([w, h], &free).expect("the comb map");
        let params = FieldParams {
            pde: Pde::Harmonic,
            ..FieldParams::default()
        };
        let field = FieldSolver::new(grid, params)
            .expect("a solver")
            .solve(&Target {
                position: [2.0, 1.0],
                radius: 1.5,
            })
            .expect("a field");
        CellWorld::new(&field, &crate::steer::evenly_spaced(8))
    }

    fn gathers(world: &CellWorld<2>, cells: &[u32], seq: &[u8]) -> bool {
        let mut s = cells.to_vec();
        for &m in seq {
            for c in &mut s {
                *c = world.next(*c, m as usize);
            }
        }
        s.iter().all(|&c| world.in_target(c))
    }

    #[test]
    fn bitmap_preimages_are_the_cell_by_cell_ones() {
        let world = comb(5);
        let bitmap = Space::of(&world);
        assert!(
            matches!(bitmap, Space::Bitmap { .. }),
            "the grid world is a bitmap"
        );
        let cells = Space::Cells {
            cells: world.cells(),
            moves: world.moves(),
        };
        let mut h = 7u64;
        for round in 0..40 {
            let chosen: Vec<u32> = (0..world.cells() as u32)
                .filter(|_| {
                    h = h
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (h >> 33) % 3 == 0
                })
                .collect();
            for a in 0..world.moves() {
                let mut by_bits = vec![0; bitmap.words()];
                bitmap.preimage(
                    &world,
                    &bitmap.of_cells(chosen.iter().copied()),
                    a,
                    &mut by_bits,
                );
                let mut by_cells = vec![0; cells.words()];
                cells.preimage(
                    &world,
                    &cells.of_cells(chosen.iter().copied()),
                    a,
                    &mut by_cells,
                );
                // The same cells, each in its own numbering.
                let back: Vec<u32> = (0..world.cells() as u32)
                    .filter(|&c| get(&by_cells, c as usize))
                    .collect();
                assert_eq!(
                    by_bits,
                    bitmap.of_cells(back.iter().copied()),
                    "round {round}, move {a}"
                );
            }
        }
    }

    #[test]
    fn shifting_moves_every_bit_and_drops_those_beyond_the_ends() {
        let mut h = 3u64;
        let p: Vec<u64> = (0..5)
            .map(|_| {
                h = h
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                h
            })
            .collect();
        let bits = 64 * p.len() as isize;
        for s in -330..330 {
            let mut out = vec![0; p.len()];
            shifted(&p, s, &mut out);
            for i in 0..bits {
                let j = i + s;
                let want = (0..bits).contains(&j) && get(&p, j as usize);
                assert_eq!(get(&out, i as usize), want, "shift {s}, bit {i}");
            }
        }
    }

    #[test]
    fn every_cell_is_gathered_by_the_backward_sequence() {
        let world = comb(5);
        for step in [1, 2, 5] {
            let cells: Vec<u32> = (0..world.cells() as u32).step_by(step).collect();
            for width in [1, 4, 32] {
                let seq =
                    backward_sequence(&world, &cells, width, 10_000, None).expect("a sequence");
                assert!(
                    gathers(&world, &cells, &seq),
                    "every {step}th cell, width {width}"
                );
                assert!(
                    seq.len() as u32
                        >= world.lower_bound(&world.occupied(cells.iter().map(|&c| {
                            let x = world.coords(c);
                            [x[0] as f64, x[1] as f64]
                        })))
                );
            }
        }
        let inside: Vec<u32> = (0..world.cells() as u32)
            .filter(|&c| world.in_target(c))
            .collect();
        assert_eq!(
            backward_sequence(&world, &inside, 4, 10, None),
            Some(vec![])
        );
        assert_eq!(
            backward_sequence(&world, &[0, 40], 0, 1000, None),
            None,
            "width 0 is no search"
        );
    }

    #[test]
    fn a_beam_that_keeps_every_preimage_finds_the_optimum() {
        let world = comb(3);
        let pairs = PairSteps::new(&world, 1 << 26).expect("a pair table");
        let n = world.cells() as u32;
        for cells in [
            vec![n - 1],
            vec![3, n - 1],
            vec![n / 3, n / 2, n - 1],
            vec![5, n / 4, n / 2, n - 2],
        ] {
            let exact = subset_steps(&world, &pairs, &cells, 10_000_000, |_, _| {})
                .expect("valid cells")
                .expect("gatherable");
            assert!(exact.exact);
            let seq = backward_sequence(&world, &cells, 1 << 20, 10_000, None).expect("a sequence");
            assert!(gathers(&world, &cells, &seq));
            assert_eq!(seq.len() as u32, exact.steps, "cells {cells:?}");
        }
    }

    #[test]
    fn a_cap_too_short_finds_nothing() {
        let world = comb(3);
        let far = (0..world.cells() as u32)
            .max_by_key(|&c| world.to_target(c))
            .expect("cells");
        let d = world.to_target(far) as usize;
        assert_eq!(
            backward_sequence(&world, &[far], 1 << 20, d - 1, None),
            None
        );
        assert_eq!(
            backward_sequence(&world, &[far], 1 << 20, d, None).map(|s| s.len()),
            Some(d)
        );
    }
}
