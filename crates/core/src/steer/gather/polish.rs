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
        let mut marks = checkpoints(world, start, &seq, &mut stamps);
        let mut best_len = seq.len();
        let mut best_seq: Option<Vec<u8>> = None;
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
                        let seq = score(world, pairs, &seq, &marks, e, limit, stamps, deadline);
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
                marks = checkpoints(world, start, &seq, &mut stamps);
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

/// The complete sequence that edit `e` of `seq` makes (from the start of `seq`),
/// when it is at most `limit` moves long. `marks` are `seq`'s checkpoints.
#[allow(clippy::too_many_arguments)]
fn score<const D: usize>(
    world: &CellWorld<D>,
    pairs: Option<&PairSteps>,
    seq: &[u8],
    marks: &[(usize, Vec<u32>)],
    e: &Edit,
    limit: usize,
    stamps: &mut Stamps,
    deadline: Option<Instant>,
) -> Option<Vec<u8>> {
    let (at, cells) = &marks[e.at / CHECKPOINT];
    let lead = &seq[*at..e.at];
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

/// The cells every [`CHECKPOINT`] moves along `seq` from `start`, with their positions.
fn checkpoints<const D: usize>(
    world: &CellWorld<D>,
    start: &[u32],
    seq: &[u8],
    stamps: &mut Stamps,
) -> Vec<(usize, Vec<u32>)> {
    let mut out = vec![(0, start.to_vec())];
    let mut cells = start.to_vec();
    let mut next = Vec::with_capacity(cells.len());
    for (i, &m) in seq.iter().enumerate() {
        advance(world, &cells, m as usize, stamps, &mut next);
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
}
