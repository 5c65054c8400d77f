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
//! target, and robots the edit leaves outside are escorted home at its end. Once an
//! edited sequence reaches a state that the kept one passes through later than the
//! edit has taken to get there, it is done: the kept sequence's own moves from that
//! state end (the same cells, the same moves), so the edit is scored without
//! simulating them — merges make such rejoins common, and each saves the rest of a
//! simulation. States are compared by a 64-bit fingerprint of the occupied cells, and
//! a sequence is checked from its start before it is kept. An edit
//! is kept only when it makes the whole sequence strictly shorter, so polishing can
//! only shorten it. Edits are drawn from a seeded generator and scored in parallel in
//! batches; the shortest of a batch wins (the first on ties), so the result does not
//! depend on the number of threads.

use std::collections::VecDeque;
use std::time::Instant;

use rayon::prelude::*;
use rustc_hash::FxHashMap;

use crate::motion::cells::{CellWorld, PairSteps};

use super::pilot::{Stamps, advance_print, escort_rollout, fingerprint};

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
    /// Whether it got shorter.
    pub(super) fn polish<const D: usize>(
        &mut self,
        world: &CellWorld<D>,
        pairs: Option<&PairSteps>,
        start: &[u32],
        kept: &mut VecDeque<u8>,
        work: u64,
        deadline: Option<Instant>,
    ) -> bool {
        if work == 0 || deadline.is_some_and(|d| Instant::now() >= d) {
            return false;
        }
        let mut seq: Vec<u8> = kept.iter().copied().collect();
        let mut stamps = Stamps::new(world.cells());
        let Some(mut trace) = Trace::of(world, start, &seq, &mut stamps) else {
            // Not a complete sequence: nothing to polish.
            return false;
        };
        let mut improved = false;
        let mut spent = 0;
        // No sequence is shorter than the farthest cell's way home.
        let bound = start.iter().map(|&c| world.to_target(c)).max().unwrap_or(0) as usize;
        while spent < work && seq.len() > bound.max(1) {
            if deadline.is_some_and(|d| Instant::now() >= d) {
                break;
            }
            let batch: Vec<Edit> = (0..BATCH)
                .map(|_| self.edit(seq.len(), world.moves()))
                .collect();
            let best = seq.len();
            let scored: Vec<(Option<Vec<u8>>, u64)> = batch
                .par_iter()
                .map_init(
                    || Stamps::new(world.cells()),
                    |stamps, e| {
                        if deadline.is_some_and(|d| Instant::now() >= d) {
                            return (None, 0);
                        }
                        let before = stamps.work;
                        let seq = score(world, pairs, &seq, &trace, e, stamps, deadline);
                        (seq, stamps.work - before + EDIT_WORK)
                    },
                )
                .collect();
            spent += scored.iter().map(|s| s.1).sum::<u64>();
            let shortest = scored
                .into_iter()
                .filter_map(|s| s.0)
                .min_by_key(Vec::len)
                .filter(|s| s.len() < best);
            // A shortcut through a fingerprint shared by two different states would
            // not gather every robot: the new sequence is checked before it is kept.
            if let Some((s, t)) =
                shortest.and_then(|s| Trace::of(world, start, &s, &mut stamps).map(|t| (s, t)))
            {
                seq = s;
                trace = t;
                improved = true;
            }
        }
        if improved {
            *kept = seq.into();
        }
        improved
    }
}

/// The complete sequence that edit `e` of `seq` makes (from the start of `seq`),
/// when it is shorter than `seq`. `trace` is `seq`'s.
fn score<const D: usize>(
    world: &CellWorld<D>,
    pairs: Option<&PairSteps>,
    seq: &[u8],
    trace: &Trace,
    e: &Edit,
    stamps: &mut Stamps,
    deadline: Option<Instant>,
) -> Option<Vec<u8>> {
    let mark = e.at / CHECKPOINT;
    let at = trace.marks[mark].0;
    let lead = &seq[at..e.at];
    let rest = if e.keep_rest {
        &seq[e.at + e.cut..]
    } else {
        &[]
    };
    let moves = lead.iter().chain(&e.insert).chain(rest).copied();
    let cap = seq.len() - 1 - at;
    let from = Departure {
        trace,
        seq,
        mark,
        after: lead.len(),
    };
    let tail = complete(world, pairs, from, moves, cap, stamps, deadline)?;
    Some([&seq[..at], &tail[..]].concat())
}

/// The states a complete sequence passes through.
struct Trace {
    /// The cells every [`CHECKPOINT`] moves along it, with their positions.
    marks: Vec<(usize, Vec<u32>)>,
    /// The fingerprint of the cells after each of its prefixes, with the length of
    /// the longest prefix that ends there.
    states: FxHashMap<u64, usize>,
}

impl Trace {
    /// The trace of `seq` from the cells `start`; `None` unless `seq` brings every
    /// robot into the target at its end and not before.
    fn of<const D: usize>(
        world: &CellWorld<D>,
        start: &[u32],
        seq: &[u8],
        stamps: &mut Stamps,
    ) -> Option<Self> {
        let all_in = |cells: &[u32]| cells.iter().all(|&c| world.in_target(c));
        let mut marks = vec![(0, start.to_vec())];
        let mut states = FxHashMap::default();
        states.insert(fingerprint(start), 0);
        let mut cells = start.to_vec();
        let mut next = Vec::with_capacity(cells.len());
        for (i, &m) in seq.iter().enumerate() {
            if all_in(&cells) {
                return None;
            }
            let print = advance_print(world, &cells, m as usize, stamps, &mut next);
            std::mem::swap(&mut cells, &mut next);
            states.insert(print, i + 1);
            if (i + 1) % CHECKPOINT == 0 {
                marks.push((i + 1, cells.clone()));
            }
        }
        all_in(&cells).then_some(Self { marks, states })
    }
}

/// Where the moves of an edited sequence start: from `seq`'s checkpoint `mark`,
/// leaving `seq` after their first `after` moves. From then on, a state that `seq`
/// passes through later is followed by `seq`'s own moves from there, which are known
/// to end (the same state, the same moves): the edited sequence *rejoins* it.
#[derive(Clone, Copy)]
struct Departure<'a> {
    trace: &'a Trace,
    seq: &'a [u8],
    mark: usize,
    after: usize,
}

/// `moves` from the checkpoint of `from` made complete: cut where every robot is in
/// the target, or where they rejoin the sequence they edit, or followed by the escort
/// rollout for the robots they leave outside; `None` when the whole cannot end within
/// `cap` moves.
fn complete<const D: usize>(
    world: &CellWorld<D>,
    pairs: Option<&PairSteps>,
    from: Departure<'_>,
    moves: impl Iterator<Item = u8>,
    cap: usize,
    stamps: &mut Stamps,
    deadline: Option<Instant>,
) -> Option<Vec<u8>> {
    let (base, start) = &from.trace.marks[from.mark];
    let mut cells = start.clone();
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
        let print = advance_print(world, &cells, m as usize, stamps, &mut next);
        std::mem::swap(&mut cells, &mut next);
        if out.len() > from.after
            && let Some(&q) = from.trace.states.get(&print)
            && q > base + out.len()
        {
            // `seq` gets here later than this sequence does.
            let left = &from.seq[q..];
            if out.len() + left.len() > cap {
                return None;
            }
            out.extend_from_slice(left);
            return Some(out);
        }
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
            Polisher::default().polish(&world, None, &cells, &mut seq, 200_000_000, None);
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
                Polisher::default().polish(&world, None, &cells, &mut seq, 50_000_000, None)
            });
            seq
        };
        assert_eq!(polished(1), polished(3));
    }

    /// The cells after the moves `seq` from `cells`, sorted.
    fn state_after(world: &CellWorld<2>, cells: &[u32], seq: &[u8]) -> Vec<u32> {
        let mut stamps = Stamps::new(world.cells());
        let (mut cells, mut next) = (cells.to_vec(), Vec::new());
        for &m in seq {
            advance_print(world, &cells, m as usize, &mut stamps, &mut next);
            std::mem::swap(&mut cells, &mut next);
        }
        cells.sort_unstable();
        cells
    }

    #[test]
    fn a_trace_is_only_made_of_a_sequence_that_ends_at_its_last_move() {
        let (world, cells) = world();
        let mut stamps = Stamps::new(world.cells());
        let seq = escort_rollout(&world, None, &cells, usize::MAX, &mut stamps, None).unwrap();
        let trace = Trace::of(&world, &cells, &seq, &mut stamps).unwrap();
        assert_eq!(trace.marks.len(), seq.len() / CHECKPOINT + 1);
        assert_eq!(trace.states.get(&fingerprint(&cells)), Some(&0));
        // Too short, or going on after every robot is in.
        assert!(Trace::of(&world, &cells, &seq[..seq.len() - 1], &mut stamps).is_none());
        let longer = [&seq[..], &seq[seq.len() - 1..]].concat();
        assert!(Trace::of(&world, &cells, &longer, &mut stamps).is_none());
        // The fingerprint does not depend on the order of the cells.
        let mut reversed = cells.clone();
        reversed.reverse();
        assert_eq!(fingerprint(&reversed), fingerprint(&cells));
        assert_ne!(fingerprint(&cells[1..]), fingerprint(&cells));
    }

    #[test]
    fn an_edit_that_reaches_a_later_state_of_the_sequence_follows_it_from_there() {
        let (world, cells) = world();
        let mut stamps = Stamps::new(world.cells());
        let seq = escort_rollout(&world, None, &cells, usize::MAX, &mut stamps, None).unwrap();
        // A place `k` and a move `m` whose opposite undoes it there.
        let (k, m) = (0..seq.len())
            .flat_map(|k| (0..8u8).map(move |m| (k, m)))
            .find(|&(k, m)| {
                let back = [&seq[..k], &[m, (m + 4) % 8]].concat();
                state_after(&world, &cells, &back) == state_after(&world, &cells, &seq[..k])
            })
            .expect("a move undone by its opposite");
        let n = (m + 4) % 8;
        // The sequence with that detour made twice: it still ends at its last move.
        let detours = [&seq[..k], &[m, n, m, n], &seq[k..]].concat();
        let trace = Trace::of(&world, &cells, &detours, &mut stamps).unwrap();
        // Moves that leave it after `k` and reach, in one move, the state it has
        // after `k + 3`: they go on with its moves from there, two fewer in all.
        let from = Departure {
            trace: &trace,
            seq: &detours,
            mark: 0,
            after: k,
        };
        let moves = || seq[..k].iter().copied().chain([m]);
        let cap = detours.len() - 1;
        let done = complete(&world, None, from, moves(), cap, &mut stamps, None);
        assert_eq!(done.unwrap(), [&seq[..k], &[m, n], &seq[k..]].concat());
        // Without rejoining, the escort rollout finishes them otherwise.
        let apart = Departure {
            after: usize::MAX,
            ..from
        };
        let own = complete(&world, None, apart, moves(), cap, &mut stamps, None);
        assert_ne!(own, Some([&seq[..k], &[m, n], &seq[k..]].concat()));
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
        for _ in 0..4 {
            p.polish(&world, None, &cells, &mut seq, 10_000_000, None);
            assert!(seq.len() <= last);
            assert_eq!(ends_at(&world, &cells, &seq), Some(seq.len()));
            last = seq.len();
        }
    }
}
