//! Polishing a complete move sequence: local search over edits anywhere in it.
//!
//! The pilot search only ever changes the *start* of the kept sequence. Most of what
//! makes a sequence long lies further on: an escort that brings one cell home walks
//! back and forth for others, a run that merged nothing, a detour that later moves
//! repeat. The polisher edits the kept sequence at random places — it deletes a
//! segment, inserts a run of one move before it, replaces it by a run of one or two
//! moves, or replaces everything after a place by a run and the escort rollout — and
//! scores each edited sequence by its **true length**: the edited moves are simulated
//! from the state the sequence reaches at that place, cut where every robot is in the
//! target, and robots the edit leaves outside are escorted home at its end.
//!
//! An edit that keeps the rest of the sequence is scored without simulating that
//! rest where the memory allows: the preimage of every suffix (the cells it leads
//! into the target, as in the backward search) is held, and the edit is complete
//! when the cells its own moves reach lie in the preimage of the rest it keeps (such
//! an edit is then not cut where every robot is first in the target; the sequence
//! taken is, once it is taken). One that leaves cells outside is dropped.
//!
//! After a polish, [`bridge_windows`] searches what the random edits only sample:
//! every window of 16 moves (one every 4) is replaced, where the backward search
//! finds one, by a shorter sequence that takes the cells reached before it into the
//! preimage of what follows it.
//!
//! The search accepts by a threshold: the shortest edit of a batch replaces the
//! sequence being edited when it is at most a slack above the shortest length found
//! so far, the slack shrinking linearly to nothing as the work is spent, and the
//! shortest sequence found is what the polish returns, so polishing can only shorten
//! the kept sequence. Taking only shorter edits stops in the first local optimum; on
//! the eight benchmark maps a slack of 5 % of the length made the plans 1.4 % shorter
//! in all (from 14 % shorter to 5 % longer, the smaller maps gaining). Edits are drawn from a seeded generator and
//! scored in parallel in batches; the shortest of a batch wins (the first on ties),
//! so the result does not depend on the number of threads.

use std::collections::VecDeque;
use std::time::Instant;

use rayon::prelude::*;

use crate::motion::cells::{CellWorld, PairSteps};

use super::backward::{Space, bridge};
use super::pilot::{Stamps, advance, escort_rollout};

/// Segment and run lengths the edits draw from.
const LENGTHS: [usize; 14] = [1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128];

/// Run lengths of inserted runs (the shorter part of [`LENGTHS`]).
const RUNS: usize = 8;

/// Edits scored together (and generated before any of them is scored).
const BATCH: usize = 64;

/// Work counted for an edit besides its cell moves (making it, handing it to a
/// thread): many short edits also take time.
const EDIT_WORK: u64 = 1024;

/// States are remembered every this many moves along the sequence; an edit's state
/// is reached from the nearest one before it.
const CHECKPOINT: usize = 16;

/// Largest memory for the preimages of every suffix of the sequence being edited,
/// bytes; beyond it an edit's rest is simulated instead.
const SUFFIX_BYTES: usize = 512 << 20;

/// One edit of a sequence: from position `at`, drop `cut` moves and put `insert`
/// in their place; with `keep_rest` false, everything after `at` is dropped (the
/// escort rollout then finishes the sequence).
struct Edit {
    at: usize,
    cut: usize,
    insert: Vec<u8>,
    keep_rest: bool,
}

/// The local search, with its random generator (xorshift, seeded per world).
#[derive(Debug, Clone)]
pub(super) struct Polisher {
    state: u64,
}

impl Default for Polisher {
    fn default() -> Self {
        Self {
            state: 0x9E37_79B9_7F4A_7C15,
        }
    }
}

impl Polisher {
    /// The polisher of lineage `k`: its own stream of edits (lineage 0 is the
    /// default one).
    pub(super) fn lineage(k: usize) -> Self {
        let mut p = Self::default();
        // Distinct non-zero states (xorshift never leaves zero).
        p.state ^= (k as u64).wrapping_mul(0xD1B5_4A32_D192_ED03);
        if p.state == 0 {
            p.state = 1;
        }
        p
    }

    fn next(&mut self) -> u64 {
        let mut x = self.state;
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        self.state = x;
        x
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }

    /// A random edit of a sequence of `len` moves under `moves` moves.
    fn edit(&mut self, len: usize, moves: usize) -> Edit {
        let at = self.below(len);
        let cut = LENGTHS[self.below(LENGTHS.len())].min(len - at);
        let m = self.below(moves) as u8;
        let run = LENGTHS[self.below(RUNS)];
        let (cut, insert, keep_rest) = match self.below(5) {
            0 => (cut, Vec::new(), true),
            1 => (0, vec![m; run], true),
            2 => (cut, vec![m; run], true),
            3 => {
                let m2 = self.below(moves) as u8;
                let mut v = vec![m; run];
                v.extend(std::iter::repeat_n(m2, LENGTHS[self.below(RUNS)]));
                (cut, v, true)
            }
            _ => (0, vec![m; run], false),
        };
        Edit {
            at,
            cut,
            insert,
            keep_rest,
        }
    }

    /// Shorten the complete sequence `kept` from the cells `start` by scored edits,
    /// in batches until the edits have made `work` cell moves (each edit counted
    /// besides as [`EDIT_WORK`] moves), or until `deadline` passes.
    ///
    /// The sequence being edited takes the shortest edit of a batch when that is at
    /// most `slack` times the shortest length found so far, times the share of the
    /// work still left, longer than that shortest (threshold accepting); `kept`
    /// becomes the shortest sequence found. Whether it got shorter.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn polish<const D: usize>(
        &mut self,
        world: &CellWorld<D>,
        pairs: Option<&PairSteps>,
        start: &[u32],
        kept: &mut VecDeque<u8>,
        work: u64,
        slack: f64,
        deadline: Option<Instant>,
    ) -> bool {
        if work == 0 || deadline.is_some_and(|d| Instant::now() >= d) {
            return false;
        }
        let mut seq: Vec<u8> = kept.iter().copied().collect();
        let mut stamps = Stamps::new(world.cells());
        let mut marks = checkpoints(world, start, &mut seq, &mut stamps);
        let mut best_len = seq.len();
        let mut best_seq: Option<Vec<u8>> = (seq.len() < kept.len()).then(|| seq.clone());
        let mut suffixes = Suffixes::new(world, seq.len());
        let mut spent = 0;
        if let Some(s) = &mut suffixes {
            spent += s.update(world, &seq);
        }
        // No sequence is shorter than the farthest cell's way home.
        let bound = start.iter().map(|&c| world.to_target(c)).max().unwrap_or(0) as usize;
        while spent < work && seq.len() > bound.max(1) {
            if deadline.is_some_and(|d| Instant::now() >= d) {
                break;
            }
            let batch: Vec<Edit> = (0..BATCH)
                .map(|_| self.edit(seq.len(), world.moves()))
                .collect();
            // The longest sequence accepted: the allowance above the shortest shrinks
            // with the work left.
            let left = 1.0 - spent as f64 / work as f64;
            let limit = best_len + (slack * best_len as f64 * left) as usize;
            let scored: Vec<(Option<Vec<u8>>, u64)> = batch
                .par_iter()
                .map_init(
                    || Stamps::new(world.cells()),
                    |stamps, e| {
                        if deadline.is_some_and(|d| Instant::now() >= d) {
                            return (None, 0);
                        }
                        let before = stamps.work;
                        let seq = score(
                            world,
                            pairs,
                            &seq,
                            &marks,
                            suffixes.as_ref(),
                            e,
                            limit,
                            stamps,
                            deadline,
                        );
                        (seq, stamps.work - before + EDIT_WORK)
                    },
                )
                .collect();
            spent += scored.iter().map(|s| s.1).sum::<u64>();
            let shortest = scored
                .into_iter()
                .filter_map(|s| s.0)
                .min_by_key(Vec::len)
                .filter(|s| s.len() <= limit);
            if let Some(s) = shortest {
                seq = s;
                marks = checkpoints(world, start, &mut seq, &mut stamps);
                if let Some(s) = &mut suffixes {
                    spent += s.update(world, &seq);
                }
                if seq.len() < best_len {
                    best_len = seq.len();
                    best_seq = Some(seq.clone());
                }
            }
        }
        let improved = best_seq.is_some();
        if let Some(b) = best_seq {
            *kept = b.into();
        }
        improved
    }
}

/// The preimages of every suffix of the sequence being edited: with them an edit that
/// keeps the rest of the sequence is scored by simulating only the moves up to the
/// rest, then checking that the cells reached lie in the rest's preimage.
struct Suffixes {
    space: Space,
    target: Vec<u64>,
    /// The preimage of `seq[j..]` at words `j * w .. (j + 1) * w`, `w` the words of
    /// a set.
    bits: Vec<u64>,
}

impl Suffixes {
    /// The space for the suffixes of a sequence of about `len` moves, unless they
    /// would take more than [`SUFFIX_BYTES`].
    fn new<const D: usize>(world: &CellWorld<D>, len: usize) -> Option<Self> {
        let space = Space::of(world);
        if (len + 1).saturating_mul(space.words() * 8) > SUFFIX_BYTES {
            return None;
        }
        let target = space.of_cells((0..world.cells() as u32).filter(|&c| world.in_target(c)));
        Some(Self {
            space,
            target,
            bits: Vec::new(),
        })
    }

    /// Take the preimages of the suffixes of `seq`; the work it took.
    fn update<const D: usize>(&mut self, world: &CellWorld<D>, seq: &[u8]) -> u64 {
        let w = self.space.words();
        self.bits.resize((seq.len() + 1) * w, 0);
        self.bits[seq.len() * w..].copy_from_slice(&self.target);
        for j in (0..seq.len()).rev() {
            let (lo, hi) = self.bits.split_at_mut((j + 1) * w);
            self.space
                .preimage(world, &hi[..w], seq[j] as usize, &mut lo[j * w..]);
        }
        seq.len() as u64 * self.space.preimage_work()
    }

    /// Whether `seq[j..]` takes every cell of `cells` into the target.
    fn gathers(&self, j: usize, cells: &[u32]) -> bool {
        let w = self.space.words();
        self.space.holds(&self.bits[j * w..(j + 1) * w], cells)
    }
}

/// The complete sequence that edit `e` of `seq` makes (from the start of `seq`),
/// when it is at most `limit` moves long. `marks` are `seq`'s checkpoints; with
/// `suffixes`, an edit that keeps the rest of `seq` is taken only when the rest
/// still brings every cell home, and is not cut where they are first all in.
#[allow(clippy::too_many_arguments)]
fn score<const D: usize>(
    world: &CellWorld<D>,
    pairs: Option<&PairSteps>,
    seq: &[u8],
    marks: &[(usize, Vec<u32>)],
    suffixes: Option<&Suffixes>,
    e: &Edit,
    limit: usize,
    stamps: &mut Stamps,
    deadline: Option<Instant>,
) -> Option<Vec<u8>> {
    let (at, cells) = &marks[e.at / CHECKPOINT];
    let lead = &seq[*at..e.at];
    if let (Some(sfx), true) = (suffixes, e.keep_rest) {
        let rest = e.at + e.cut;
        if e.at + e.insert.len() + (seq.len() - rest) > limit {
            return None;
        }
        let moves = lead.iter().chain(&e.insert).copied();
        let (made, ends) = advance_all(world, cells, moves, stamps);
        let made: Vec<u8> = match ends {
            Ends::Home(k) => return Some([&seq[..*at], &made[..k]].concat()),
            Ends::Outside(reached) if sfx.gathers(rest, &reached) => made,
            Ends::Outside(_) => return None,
        };
        return Some([&seq[..*at], &made[..], &seq[rest..]].concat());
    }
    let rest = if e.keep_rest {
        &seq[e.at + e.cut..]
    } else {
        &[]
    };
    let moves = lead.iter().chain(&e.insert).chain(rest).copied();
    let cap = limit.checked_sub(*at)?;
    let tail = complete(world, pairs, cells, moves, cap, stamps, deadline)?;
    Some([&seq[..*at], &tail[..]].concat())
}

/// Moves in a window that [`bridge_windows`] tries to replace.
const WINDOW: usize = 16;

/// Moves between the starts of two windows tried.
const WINDOW_STEP: usize = 4;

/// Sweeps of [`bridge_windows`] at most.
const SWEEPS: usize = 4;

/// Shorten the complete sequence `kept` from the cells `start` by bridging windows:
/// sweeps along it, each replacing windows of [`WINDOW`] moves by shorter bridges
/// from the backward search with `width` preimages per length (see [`sweep`]),
/// until a sweep finds none, [`SWEEPS`] are made, the searches have taken `work`
/// (in the units of [`Space::preimage_work`], about a cell move each), or `deadline`
/// passes. Whether it got shorter.
///
/// # Performance
/// A bridge is at most `WINDOW × width × moves` preimages of a bitmap of the map,
/// and a sweep tries one every [`WINDOW_STEP`] moves: a sweep of the 740 moves on
/// the 200² benchmark vessel tree is about 4,000 million words with width 256,
/// 2 to 3 s on two cores.
pub(super) fn bridge_windows<const D: usize>(
    world: &CellWorld<D>,
    start: &[u32],
    kept: &mut VecDeque<u8>,
    width: usize,
    work: u64,
    deadline: Option<Instant>,
) -> bool {
    let Some(mut sfx) = Suffixes::new(world, kept.len()) else {
        return false;
    };
    let mut seq: Vec<u8> = kept.iter().copied().collect();
    let mut stamps = Stamps::new(world.cells());
    let before = seq.len();
    // No sequence is shorter than the farthest cell's way home.
    let bound = start.iter().map(|&c| world.to_target(c)).max().unwrap_or(0) as usize;
    let mut spent = 0;
    for _ in 0..SWEEPS {
        if width == 0
            || seq.len() <= bound
            || spent >= work
            || !sweep(
                world,
                &mut sfx,
                start,
                &mut seq,
                Budget {
                    width,
                    work,
                    spent: &mut spent,
                    deadline,
                },
                &mut stamps,
            )
        {
            break;
        }
    }
    let shorter = seq.len() < before;
    if shorter {
        *kept = seq.into();
    }
    shorter
}

/// One sweep along `seq` from the cells `start`: each window of [`WINDOW`] moves,
/// one every [`WINDOW_STEP`] moves, is replaced by a shorter sequence, found by the
/// backward search, that takes the cells reached before the window into the
/// preimage of what follows it, where there is one (a window replaced, the next
/// begins where it ended). Only the moves after a window's end are kept from the
/// old sequence, so every bridge holds, and the sequence stays complete. It stops
/// where the budget is spent. Whether it got shorter.
fn sweep<const D: usize>(
    world: &CellWorld<D>,
    sfx: &mut Suffixes,
    start: &[u32],
    seq: &mut Vec<u8>,
    budget: Budget,
    stamps: &mut Stamps,
) -> bool {
    let Budget {
        width,
        work,
        spent,
        deadline,
    } = budget;
    let (win, step) = (WINDOW, WINDOW_STEP);
    *spent += sfx.update(world, seq);
    let space = &sfx.space;
    let w = space.words();
    let mut out = Vec::with_capacity(seq.len());
    let mut cells = start.to_vec();
    let mut next = Vec::new();
    let mut pos = 0;
    let mut go = |cells: &mut Vec<u32>, moves: &[u8], out: &mut Vec<u8>, stamps: &mut Stamps| {
        for &m in moves {
            advance(world, cells, m as usize, stamps, &mut next);
            std::mem::swap(cells, &mut next);
        }
        out.extend_from_slice(moves);
    };
    while pos + win <= seq.len() {
        if *spent >= work || deadline.is_some_and(|d| Instant::now() >= d) {
            break;
        }
        let j = pos + win;
        let into = sfx.bits[j * w..(j + 1) * w].to_vec();
        match bridge(
            space,
            world,
            &cells,
            into,
            width,
            win - 1,
            true,
            deadline,
            spent,
        ) {
            Some(b) => {
                go(&mut cells, &b, &mut out, stamps);
                pos = j;
            }
            None => {
                go(&mut cells, &seq[pos..pos + step], &mut out, stamps);
                pos += step;
            }
        }
    }
    out.extend_from_slice(&seq[pos..]);
    let shorter = out.len() < seq.len();
    *seq = out;
    checkpoints(world, start, seq, stamps);
    shorter
}

/// What the searches of a [`sweep`] may take: preimages per length, the work of
/// them all (with what is spent so far), and the time.
struct Budget<'a> {
    width: usize,
    work: u64,
    spent: &'a mut u64,
    deadline: Option<Instant>,
}

/// Where moves end: every cell home after the first `k`, or else the cells reached.
enum Ends {
    Home(usize),
    Outside(Vec<u32>),
}

/// `moves` made from the cells `start`: the moves and where they end.
fn advance_all<const D: usize>(
    world: &CellWorld<D>,
    start: &[u32],
    moves: impl Iterator<Item = u8>,
    stamps: &mut Stamps,
) -> (Vec<u8>, Ends) {
    let mut cells = start.to_vec();
    let mut next = Vec::with_capacity(cells.len());
    let mut made = Vec::new();
    for m in moves {
        if cells.iter().all(|&c| world.in_target(c)) {
            let k = made.len();
            return (made, Ends::Home(k));
        }
        made.push(m);
        advance(world, &cells, m as usize, stamps, &mut next);
        std::mem::swap(&mut cells, &mut next);
    }
    if cells.iter().all(|&c| world.in_target(c)) {
        let k = made.len();
        return (made, Ends::Home(k));
    }
    (made, Ends::Outside(cells))
}

/// The cells every [`CHECKPOINT`] moves along `seq` from `start`, with their
/// positions; `seq` is cut where every cell is first in the target.
fn checkpoints<const D: usize>(
    world: &CellWorld<D>,
    start: &[u32],
    seq: &mut Vec<u8>,
    stamps: &mut Stamps,
) -> Vec<(usize, Vec<u32>)> {
    let mut out = vec![(0, start.to_vec())];
    let mut cells = start.to_vec();
    let mut next = Vec::with_capacity(cells.len());
    for i in 0..seq.len() {
        if cells.iter().all(|&c| world.in_target(c)) {
            seq.truncate(i);
            break;
        }
        advance(world, &cells, seq[i] as usize, stamps, &mut next);
        std::mem::swap(&mut cells, &mut next);
        if (i + 1) % CHECKPOINT == 0 {
            out.push((i + 1, cells.clone()));
        }
    }
    out
}

/// `moves` from the cells `start` made complete: cut where every robot is in the
/// target, or followed by the escort rollout for the robots they leave outside;
/// `None` when the whole cannot end within `cap` moves.
fn complete<const D: usize>(
    world: &CellWorld<D>,
    pairs: Option<&PairSteps>,
    start: &[u32],
    moves: impl Iterator<Item = u8>,
    cap: usize,
    stamps: &mut Stamps,
    deadline: Option<Instant>,
) -> Option<Vec<u8>> {
    let mut cells = start.to_vec();
    let mut next = Vec::with_capacity(cells.len());
    let mut out = Vec::new();
    for m in moves {
        let farthest = cells.iter().map(|&c| world.to_target(c)).max().unwrap_or(0);
        if farthest == 0 {
            return Some(out);
        }
        // The farthest cell still needs `farthest` moves.
        if out.len() + farthest as usize > cap {
            return None;
        }
        if out.len() % 256 == 255 && deadline.is_some_and(|d| Instant::now() >= d) {
            return None;
        }
        out.push(m);
        advance(world, &cells, m as usize, stamps, &mut next);
        std::mem::swap(&mut cells, &mut next);
    }
    let rest = escort_rollout(
        world,
        pairs,
        &cells,
        cap.checked_sub(out.len())?,
        stamps,
        deadline,
    )?;
    out.extend(rest);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maps::vessel;
    use crate::steer::evenly_spaced;
    use crate::{FieldParams, FieldSolver, Pde, Target};

    /// The grid world of the 100² vessel tree and the cells of 128 robots over it.
    fn world() -> (CellWorld<2>, Vec<u32>) {
        let m = vessel(100, 1).unwrap();
        let start = m.robots_uniform(128, 1, m.target_radius);
        let target = Target {
            position: m.target,
            radius: m.target_radius,
        };
        let params = FieldParams {
            pde: Pde::Harmonic,
            ..FieldParams::default()
        };
        let field = FieldSolver::new(m.canvas.into_grid(), params)
            .unwrap()
            .solve(&target)
            .unwrap();
        let world = CellWorld::new(&field, &evenly_spaced(8));
        let cells = world.occupied(start).cells;
        (world, cells)
    }

    /// The step at which every robot is first in the target.
    fn ends_at(world: &CellWorld<2>, cells: &[u32], seq: &VecDeque<u8>) -> Option<usize> {
        let mut occ = crate::motion::cells::Occupied {
            cells: cells.to_vec(),
            counts: vec![1; cells.len()],
        };
        for (i, &m) in seq.iter().enumerate() {
            if world.all_in(&occ) {
                return Some(i);
            }
            occ = world.step(&occ, m as usize);
        }
        world.all_in(&occ).then_some(seq.len())
    }

    #[test]
    fn polishing_shortens_a_sequence_that_still_gathers_every_robot() {
        let (world, cells) = world();
        let mut stamps = Stamps::new(world.cells());
        let escort = escort_rollout(&world, None, &cells, usize::MAX, &mut stamps, None).unwrap();
        let mut seq: VecDeque<u8> = escort.iter().copied().collect();
        assert_eq!(ends_at(&world, &cells, &seq), Some(seq.len()));
        let improved =
            Polisher::default().polish(&world, None, &cells, &mut seq, 200_000_000, 0.05, None);
        assert!(improved);
        // Much shorter than the escort, still complete, and ending at its last move.
        assert!(
            seq.len() * 3 < escort.len() * 2,
            "{} of {}",
            seq.len(),
            escort.len()
        );
        assert_eq!(ends_at(&world, &cells, &seq), Some(seq.len()));
        let bound = cells.iter().map(|&c| world.to_target(c)).max().unwrap() as usize;
        assert!(seq.len() >= bound);
    }

    #[test]
    fn polishing_is_the_same_on_any_number_of_threads() {
        let (world, cells) = world();
        let mut stamps = Stamps::new(world.cells());
        let escort: VecDeque<u8> =
            escort_rollout(&world, None, &cells, usize::MAX, &mut stamps, None)
                .unwrap()
                .into();
        let polished = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut seq = escort.clone();
            pool.install(|| {
                Polisher::default().polish(&world, None, &cells, &mut seq, 50_000_000, 0.05, None)
            });
            seq
        };
        assert_eq!(polished(1), polished(3));
    }

    #[test]
    fn a_complete_sequence_is_never_made_longer() {
        let (world, cells) = world();
        let mut stamps = Stamps::new(world.cells());
        let mut seq: VecDeque<u8> =
            escort_rollout(&world, None, &cells, usize::MAX, &mut stamps, None)
                .unwrap()
                .into();
        let mut p = Polisher::default();
        let mut last = seq.len();
        // Whatever the sequence being edited climbs to (with slack 1 it may double),
        // what comes back is the shortest one met.
        for slack in [0.0, 0.05, 1.0, 0.05] {
            p.polish(&world, None, &cells, &mut seq, 10_000_000, slack, None);
            assert!(seq.len() <= last, "slack {slack}: {} > {last}", seq.len());
            assert_eq!(ends_at(&world, &cells, &seq), Some(seq.len()));
            last = seq.len();
        }
    }

    #[test]
    fn slack_lets_the_search_take_longer_sequences_on_its_way() {
        // The same edits from the same sequence: strict descent and threshold
        // accepting part ways as soon as the first longer edit is taken, so with slack
        // the search ends somewhere else (both still no longer than where they began).
        let (world, cells) = world();
        let mut stamps = Stamps::new(world.cells());
        let escort: VecDeque<u8> =
            escort_rollout(&world, None, &cells, usize::MAX, &mut stamps, None)
                .unwrap()
                .into();
        let polished = |slack: f64| {
            let mut seq = escort.clone();
            Polisher::default().polish(&world, None, &cells, &mut seq, 30_000_000, slack, None);
            seq
        };
        let (strict, loose) = (polished(0.0), polished(0.2));
        assert!(strict.len() <= escort.len() && loose.len() <= escort.len());
        assert_ne!(strict, loose);
    }

    #[test]
    fn an_edit_scored_through_the_suffix_preimages_is_the_simulated_one_uncut() {
        let (world, cells) = world();
        let mut stamps = Stamps::new(world.cells());
        let mut seq = escort_rollout(&world, None, &cells, usize::MAX, &mut stamps, None).unwrap();
        let marks = checkpoints(&world, &cells, &mut seq, &mut stamps);
        let mut sfx = Suffixes::new(&world, seq.len()).unwrap();
        sfx.update(&world, &seq);
        let mut p = Polisher::default();
        let (mut kept, mut dropped) = (0, 0);
        for _ in 0..2000 {
            let e = p.edit(seq.len(), world.moves());
            let limit = seq.len() * 2;
            let fast = score(
                &world,
                None,
                &seq,
                &marks,
                Some(&sfx),
                &e,
                limit,
                &mut stamps,
                None,
            );
            let slow = score(
                &world,
                None,
                &seq,
                &marks,
                None,
                &e,
                limit,
                &mut stamps,
                None,
            );
            match fast {
                // Complete, and what the simulation gives once cut where every robot
                // is first in the target.
                Some(f) => {
                    let ends = ends_at(&world, &cells, &f.iter().copied().collect()).unwrap();
                    assert_eq!(slow.as_deref(), Some(&f[..ends]));
                    kept += 1;
                }
                // Only an edit whose kept rest no longer gathers every robot (the
                // simulation then escorts them home at its end).
                None if e.keep_rest => {
                    let edited: VecDeque<u8> = seq[..e.at]
                        .iter()
                        .chain(&e.insert)
                        .chain(&seq[e.at + e.cut..])
                        .copied()
                        .collect();
                    assert_eq!(ends_at(&world, &cells, &edited), None);
                    dropped += 1;
                }
                None => {}
            }
        }
        assert!(
            kept > 100 && dropped > 100,
            "{kept} kept, {dropped} dropped"
        );
    }

    #[test]
    fn bridging_windows_shortens_a_polished_sequence_that_still_gathers() {
        let (world, cells) = world();
        let mut stamps = Stamps::new(world.cells());
        let escort = escort_rollout(&world, None, &cells, usize::MAX, &mut stamps, None).unwrap();
        let mut seq: VecDeque<u8> = escort.into();
        Polisher::default().polish(&world, None, &cells, &mut seq, 100_000_000, 0.05, None);
        let polished = seq.len();
        // A budget spent on the first suffix preimages bridges nothing.
        let unbridged = seq.clone();
        assert!(!bridge_windows(&world, &cells, &mut seq, 64, 1, None));
        assert_eq!(seq, unbridged);
        assert!(bridge_windows(&world, &cells, &mut seq, 64, u64::MAX, None));
        assert!(seq.len() < polished, "{} of {polished}", seq.len());
        assert_eq!(ends_at(&world, &cells, &seq), Some(seq.len()));
        // Width 0 and a passed deadline leave it as it is.
        let before = seq.clone();
        assert!(!bridge_windows(&world, &cells, &mut seq, 0, u64::MAX, None));
        assert!(!bridge_windows(
            &world,
            &cells,
            &mut seq,
            64,
            u64::MAX,
            Some(Instant::now())
        ));
        assert_eq!(seq, before);
    }
}
