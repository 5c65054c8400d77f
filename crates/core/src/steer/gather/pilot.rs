//! `gather`: the pilot method over runs of moves, with a complete rollout.
//!
//! The policy keeps the best complete move sequence it knows from the current state
//! (every robot in the target at its end). At each step it tries candidate
//! *prefixes* — runs of one move (which press the swarm against walls, where robots
//! merge), runs of two moves, the first steps of the way home of the farthest cells,
//! and merges (each of the farthest cells moved towards the occupied cell nearest to
//! it) — and scores each by the **true length** of prefix
//! plus a cheap complete rollout from where the prefix leaves the swarm. The kept
//! sequence is replaced only when a candidate is strictly shorter, so the length
//! still to go falls by at least one every step: it cannot cycle, and it is never
//! worse than its rollouts.
//!
//! The rollouts are escort-the-farthest (move the occupied cell farthest from the
//! target along its shortest path until it is in the target, then the next farthest).
//! When the map is small enough for the pair table ([`PairSteps`]: the exact step
//! count for every two cells to be in the target at once), they escort *pairs*: the
//! farthest cell and the occupied cell hardest to gather with it walk in together
//! along a shortest sequence for the two, which stops bringing one home from pushing
//! its partner out; the candidates then also include such pair escorts.
//! The first kept sequence comes from a search *backwards* from the target (see the
//! `backward` module: the sets of cells that a sequence brings home, grown move by
//! move) in the grid world, when that is shorter than the escort rollout's; it is a
//! third to a fifth as long on the dispersed swarms of the benchmark. Escorts can
//! cycle under `continue` arrival, so when the first one does not end within 32
//! times the lower bound and the backward search finds nothing shorter, the first
//! sequence is DSP's, which always ends.
//!
//! In the grid world the kept sequence is also *polished* at every step (see the
//! `polish` module): a local search edits it anywhere, not only at its start, may
//! take a slightly longer sequence on its way out of a local optimum, and keeps the
//! shortest whole sequence it meets. Its work is counted in cell
//! moves, not time, so the plans do not depend on the machine. The first polish
//! runs several local searches with their own random edits from the same sequence
//! and keeps the better half after each round (successive halving): local search
//! ends in different places from different edits. Merged robots
//! are one cell, identical states are scored once, and rollouts are cut at the
//! length to beat. A search that finds nothing shorter is followed by a pause of up
//! to `pause_limit` steps before the next (doubling while searches keep failing),
//! and in a closed loop with a time budget the search stops at the deadline.
//!
//! On a lattice maze under slide motion (see [`crate::lattice`]) the world is the
//! maze's cells ([`CellWorld::of_lattice`]), which is exact: the policy plans there
//! as in the grid world and makes each move `pitch / speed` steps, after aligning
//! the swarm with the cells and stepping robots off walls before moves that would
//! take them past a wall's end (the `cellmoves` module).
//!
//! Elsewhere under slide motion the cell world is an approximation and its plans can stop
//! coming true: each step's repair then promises no earlier end than before. When no
//! kept sequence has promised an earlier end for 64 steps, the policy escorts the
//! robot farthest from the target by that robot's own desired direction (until it
//! arrives, or for three times its remaining distance plus 50 steps) and then plans
//! afresh.

use std::collections::{HashSet, VecDeque};
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::CoreError;
use crate::motion::cells::{CellWorld, Occupied, PairSteps};
use crate::steer::{Held, Policy, StepContext, snap};

use super::backward::backward_sequence;
use super::cellmoves::CellMoves;
use super::dsp::DspDecider;
use super::polish::{Polisher, bridge_windows};
use super::{Decider, WorldCache, holds, occupied_of, roll_out, walk_home};

/// Parameters of [`Gather`]; `Default` is the tuned policy (the same on every map).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GatherParams {
    /// Lengths of the runs of one move tried as prefixes.
    pub run_lengths: Vec<usize>,
    /// Lengths of each segment of the runs of two moves tried as prefixes.
    pub pair_lengths: Vec<usize>,
    /// The farthest occupied cells whose way home is tried as a prefix.
    pub leaders: usize,
    /// Lengths of those escorts tried as prefixes.
    pub escort_lengths: Vec<usize>,
    /// After a better sequence is found through a prefix of length L, the next
    /// `L / commit_divisor` moves are made without searching again (larger: more
    /// searches, slower and usually shorter).
    pub commit_divisor: usize,
    /// After `n` searches in a row that found nothing shorter, the next search is
    /// `min(2ⁿ⁻¹, pause_limit)` steps later (0: search at every step). The kept
    /// sequence is followed meanwhile, so pausing costs only chances, not
    /// completeness.
    pub pause_limit: usize,
    /// Largest pair table ([`PairSteps`]) built, MB: with one, the rollouts escort
    /// pairs of cells instead of single cells and the candidates include pair
    /// escorts (0: never). 640 MB holds maps of up to about 25,000 free cells; the
    /// table is built once per map and target (about 20 s at 22,851 cells).
    pub pair_table_mb: usize,
    /// Work of the polisher at the first search in a world, in millions of cell
    /// moves (grid motion only; see the `polish` module): local search that deletes,
    /// inserts and replaces runs anywhere in the kept sequence and keeps an edit when
    /// the whole gets shorter (0: no polishing). Two cores make about 850
    /// million a second on the 100² benchmark maps: the default takes about 20 s
    /// there (16,000 million gave 2.5 % shorter plans than 4,000 over the eight
    /// benchmark maps). A time budget (`control --budget-ms`) cuts it short.
    pub polish_first: u64,
    /// Work of the polisher at every later step, millions of cell moves (the
    /// default: a whole step takes 37–138 ms on the benchmark maps on two cores;
    /// 40 million gave 3 % shorter plans than 20 million over the eight benchmark
    /// maps, 4 % on the four larger). Not under a time budget (`control
    /// --budget-ms`), where only the first step polishes, until its deadline.
    pub polish_step: u64,
    /// Lineages of the first polish (1: one local search): that many local
    /// searches with their own random edits start from the same sequence and the
    /// better half goes on after each round (successive halving), the work of
    /// `polish_first` shared out so that the rounds together make it. Local search
    /// ends in different places from different edits; keeping the best of several
    /// is worth more than polishing one for longer. Not under a time budget.
    pub polish_lineages: usize,
    /// How far the polish may climb out of a local optimum: an edit is taken when
    /// it leaves the sequence at most `polish_slack` times the shortest length found
    /// so far, scaled by the share of the polish's work still left, longer than that
    /// shortest (threshold accepting); the shortest sequence found is what is kept,
    /// so a polish still never makes the kept sequence longer. With 0 only edits no
    /// longer than the shortest are taken. From 0 to 1.
    pub polish_slack: f64,
    /// Preimages kept per length by the backward search that makes the first
    /// sequence in the grid world ([`backward_sequence`](crate::steer::backward_sequence);
    /// 0: the escort rollout's instead). Wider is slower and mostly shorter (on
    /// `vessel-100` 332 / 311 / 306 / 300 moves with 64 / 256 / 1,024 / 4,096). Not
    /// under a time budget, where the first sequence must come at once.
    pub backward_width: usize,
    /// Preimages kept per length by the backward search that bridges windows of the
    /// sequence after the first polish (0: none): sweeps along the sequence replace
    /// windows of 16 moves by shorter ones that still take the cells reached before
    /// the window into the preimage of what follows it (on `maze-100-c2` 1,863 →
    /// 1,596 moves, on `vessel-200` 762 → 695). Seconds on the 100² and 200² maps,
    /// up to [`bridge_work`](Self::bridge_work) on the larger; not under a time
    /// budget. At the same work, 64 found as much as 256 on `vessel-400` and
    /// `maze-300-c6`.
    pub bridge_width: usize,
    /// Work of the bridging sweeps, in millions of words of the preimages' bitmaps
    /// (a word costs about what a cell move of the polisher does): the sweeps stop
    /// where it is spent. A sweep searches bitmaps of the whole map once per window,
    /// so its work grows with the map's area times the plan's length: 1,000 million
    /// for all the sweeps on `vessel-100`, 11,000 on `vessel-200`, about 33,000 for
    /// one sweep on `vessel-400`. The default, 64,000, bounds the 300² and 400² maps
    /// at about 100 s on two cores (`vessel-400` 1,404 steps, 1,462 with 16,000 in
    /// 36 s, 1,377 unbounded in several minutes).
    pub bridge_work: u64,
}

impl Default for GatherParams {
    fn default() -> Self {
        Self {
            run_lengths: vec![1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64],
            pair_lengths: vec![4, 16],
            leaders: 6,
            escort_lengths: vec![8, 32],
            commit_divisor: 4,
            pause_limit: 4,
            pair_table_mb: 640,
            polish_first: 16000,
            polish_step: 40,
            polish_lineages: 4,
            polish_slack: 0.05,
            backward_width: 256,
            bridge_width: 256,
            bridge_work: 64000,
        }
    }
}

/// Escort the farthest: the rollout policy. The leader is the occupied cell farthest
/// from the target (the first on ties); it is walked home along its shortest path
/// (the first downhill move in angle order), then the next farthest is taken.
#[derive(Debug, Clone, Default)]
struct Escort {
    leader: Option<u32>,
}

impl<const D: usize> Decider<D> for Escort {
    fn reset(&mut self) {
        self.leader = None;
    }

    fn decide(&mut self, world: &CellWorld<D>, occ: &Occupied) -> Option<usize> {
        if world.all_in(occ) {
            return None;
        }
        let valid = |&l: &u32| holds(occ, l) && !world.in_target(l);
        let l = match self.leader.filter(valid) {
            Some(l) => l,
            None => *occ
                .cells
                .iter()
                .max_by_key(|&&c| (world.to_target(c), std::cmp::Reverse(c)))?,
        };
        let m = walk_home(world, l)?;
        self.leader = Some(world.next(l, m));
        Some(m)
    }
}

/// Marks for removing duplicate cells in O(1) each: a cell is taken when its stamp
/// differs from the current generation.
pub(super) struct Stamps {
    stamp: Vec<u32>,
    generation: u32,
    /// Cell moves made through these marks ([`advance`] counts them): the work of a
    /// search, independent of the machine and of the number of threads.
    pub(super) work: u64,
}

impl Stamps {
    pub(super) fn new(cells: usize) -> Self {
        Self {
            stamp: vec![0; cells],
            generation: 0,
            work: 0,
        }
    }

    /// Start a new set.
    fn clear(&mut self) {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.fill(0);
            self.generation = 1;
        }
    }

    /// Whether `c` is new to the set (and take it).
    fn take(&mut self, c: u32) -> bool {
        let s = &mut self.stamp[c as usize];
        let new = *s != self.generation;
        *s = self.generation;
        new
    }
}

/// The occupied cell whose pair count with `far` is largest (the lowest index on
/// ties), with that count; `None` when some pair with `far` can never be gathered.
fn worst_partner(pairs: &PairSteps, cells: &[u32], far: u32) -> Option<(u32, u32)> {
    let mut worst = (0, far);
    for &c in cells {
        let s = pairs.get(far, c)?;
        if s > worst.0 || (s == worst.0 && c < worst.1) {
            worst = (s, c);
        }
    }
    Some(worst)
}

/// The escort rollout ([`Escort`]) from the cells `start`, made fast: the cells are
/// kept unsorted and without duplicates, and the leader is not looked up (a leader's
/// cell stays occupied: robots never vanish). The moves, or `None` beyond `cap`.
///
/// With a pair table the rollout escorts *pairs*: the farthest cell and the occupied
/// cell that is hardest to gather with it are walked into the target together along
/// a shortest sequence for the two ([`PairSteps`]), then the next such pair.
pub(super) fn escort_rollout<const D: usize>(
    world: &CellWorld<D>,
    pairs: Option<&PairSteps>,
    start: &[u32],
    cap: usize,
    stamps: &mut Stamps,
    deadline: Option<Instant>,
) -> Option<Vec<u8>> {
    let mut cells = start.to_vec();
    let mut next = Vec::with_capacity(cells.len());
    let mut moves = Vec::new();
    let mut leader: Option<u32> = None;
    let mut leaders: Option<(u32, u32)> = None;
    loop {
        // The farthest cell (the lowest index on ties), as the decider picks it.
        let mut far: Option<(u32, u32)> = None;
        for &c in &cells {
            let d = world.to_target(c);
            if d > 0 && far.is_none_or(|(fd, fc)| d > fd || (d == fd && c < fc)) {
                far = Some((d, c));
            }
        }
        let Some((far_steps, far)) = far else {
            return Some(moves);
        };
        // The farthest cell still needs `far_steps` moves: cut as soon as the cap
        // cannot be met.
        if moves.len() + far_steps as usize > cap {
            return None;
        }
        if moves.len() % 256 == 255 && deadline.is_some_and(|d| Instant::now() >= d) {
            return None;
        }
        let m = match pairs {
            None => {
                let l = leader.filter(|&l| !world.in_target(l)).unwrap_or(far);
                let m = walk_home(world, l)?;
                leader = Some(world.next(l, m));
                m
            }
            Some(p) => {
                let both_in = |(a, b): (u32, u32)| world.in_target(a) && world.in_target(b);
                let ((a, b), left) = match leaders.filter(|&l| !both_in(l)) {
                    Some((a, b)) => ((a, b), p.get(a, b)?),
                    None => {
                        let (s, partner) = worst_partner(p, &cells, far)?;
                        ((far, partner), s)
                    }
                };
                if moves.len() + left as usize > cap {
                    return None;
                }
                stamps.work += PAIR_WORK * world.moves() as u64;
                let m = (0..world.moves())
                    .find(|&m| p.get(world.next(a, m), world.next(b, m)) == Some(left - 1))?;
                leaders = Some((world.next(a, m), world.next(b, m)));
                m
            }
        };
        moves.push(m as u8);
        advance(world, &cells, m, stamps, &mut next);
        std::mem::swap(&mut cells, &mut next);
    }
}

/// Work counted for a move besides its cells (finding the farthest cell, choosing
/// the move), and for one look-up in the pair table (a cache miss, mostly).
const STEP_WORK: u64 = 16;
const PAIR_WORK: u64 = 16;

/// The distinct cells `cells` lead to under move `m`, into `out`.
///
/// Never inlined: compiled on its own, the loop runs faster than inlined into the
/// polisher's scoring closure (the first polish of `vessel-100` in about 5.3 s
/// instead of 7.2 s, the same plans).
#[inline(never)]
pub(super) fn advance<const D: usize>(
    world: &CellWorld<D>,
    cells: &[u32],
    m: usize,
    stamps: &mut Stamps,
    out: &mut Vec<u32>,
) {
    stamps.clear();
    stamps.work += cells.len() as u64 + STEP_WORK;
    out.clear();
    for &c in cells {
        let n = world.next(c, m);
        if stamps.take(n) {
            out.push(n);
        }
    }
}

/// `moves` made complete from `start`: cut where every robot is in the target, or
/// followed by the escort rollout for the robots it leaves outside; `None` when that
/// rollout does not end within `cap` moves.
fn repair<const D: usize>(
    world: &CellWorld<D>,
    pairs: Option<&PairSteps>,
    start: &[u32],
    moves: &mut VecDeque<u8>,
    cap: usize,
    stamps: &mut Stamps,
) -> Option<()> {
    let mut cells = start.to_vec();
    let mut next = Vec::with_capacity(cells.len());
    for (i, &m) in moves.iter().enumerate() {
        if cells.iter().all(|&c| world.in_target(c)) {
            moves.truncate(i);
            return Some(());
        }
        advance(world, &cells, m as usize, stamps, &mut next);
        std::mem::swap(&mut cells, &mut next);
    }
    let rest = escort_rollout(world, pairs, &cells, cap, stamps, None)?;
    moves.extend(rest);
    Some(())
}

/// The pilot-method gathering policy; see the module documentation.
pub struct Gather<const D: usize> {
    params: GatherParams,
    cache: WorldCache<D>,
    /// The best complete sequence known from the predicted state.
    kept: VecDeque<u8>,
    predicted: Option<Occupied>,
    /// The state the last move was chosen for, and that move.
    last: Option<(Occupied, u8)>,
    /// Moves still to make before the next search (the chosen prefix's, or a pause).
    committed: usize,
    /// Searches in a row that found nothing shorter.
    failures: u32,
    /// The pair table of the current world, when it fits in `pair_table_mb`.
    pairs: Option<PairSteps>,
    /// Hashes of the last states met in an approximate world (slide motion), to
    /// notice the swarm going round in a cycle.
    recent: VecDeque<u64>,
    /// In an approximate world: the earliest step at which a kept sequence promised
    /// to end, and the step it was promised at.
    promise: Option<(usize, usize)>,
    /// An escort of one robot (its index) by its own desired direction, until a step:
    /// what an approximate world falls back on when its plans stop coming closer.
    escort: Option<(usize, usize)>,
    /// The local search over the kept sequence, and whether its first (longer)
    /// polish in this world is still to come.
    polisher: Polisher,
    first_polish: bool,
    /// In the world of a lattice maze's cells: the steps of motion still to make for
    /// the moves chosen (a move is `pitch / speed` steps), the last move made, and
    /// whether the swarm has been aligned with the cells once.
    cell_moves: CellMoves<D>,
    /// In the world of a lattice maze's cells: whether the swarm was where the plan
    /// put it, at each of the last [`DERAIL_WINDOW`] decisions.
    surprises: VecDeque<bool>,
}

impl<const D: usize> Gather<D> {
    /// The policy.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] for an empty or zero run length.
    pub fn new(params: GatherParams) -> Result<Self, CoreError> {
        for (name, v) in [
            ("run_lengths", &params.run_lengths),
            ("pair_lengths", &params.pair_lengths),
            ("escort_lengths", &params.escort_lengths),
        ] {
            if v.contains(&0) || (name == "run_lengths" && v.is_empty()) {
                return Err(CoreError::InvalidParameter {
                    name,
                    value: 0.0,
                    reason: "run lengths must be positive step counts (run_lengths non-empty)",
                });
            }
        }
        if params.polish_lineages == 0 {
            return Err(CoreError::InvalidParameter {
                name: "polish_lineages",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        if !(0.0..=1.0).contains(&params.polish_slack) {
            return Err(CoreError::InvalidParameter {
                name: "polish_slack",
                value: params.polish_slack,
                reason: "must be a number from 0 to 1",
            });
        }
        if params.commit_divisor == 0 {
            return Err(CoreError::InvalidParameter {
                name: "commit_divisor",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        Ok(Self {
            params,
            cache: WorldCache::default(),
            kept: VecDeque::new(),
            predicted: None,
            last: None,
            committed: 0,
            failures: 0,
            pairs: None,
            recent: VecDeque::new(),
            promise: None,
            escort: None,
            polisher: Polisher::lineage(0),
            first_polish: true,
            cell_moves: CellMoves::default(),
            surprises: VecDeque::new(),
        })
    }
}

/// A candidate prefix: its moves and the state it leads to.
struct Prefix {
    moves: Vec<u8>,
    state: Occupied,
}

/// The prefixes that walk cell `from` step by step (`next_move` of where it is, until
/// `None`), each kept at the lengths `lengths` when its state is new.
fn walk_prefixes<const D: usize>(
    world: &CellWorld<D>,
    occ: &Occupied,
    from: u32,
    lengths: &[usize],
    mut next_move: impl FnMut(u32) -> Option<usize>,
    seen: &mut HashSet<Occupied>,
    out: &mut Vec<Prefix>,
) {
    let longest = lengths.iter().copied().max().unwrap_or(0);
    let (mut l, mut s, mut moves) = (from, occ.clone(), Vec::new());
    for len in 1..=longest {
        let Some(m) = next_move(l) else { break };
        l = world.next(l, m);
        s = world.step(&s, m);
        moves.push(m as u8);
        if lengths.contains(&len) && seen.insert(s.clone()) {
            out.push(Prefix {
                moves: moves.clone(),
                state: s.clone(),
            });
        }
    }
}

/// The candidate prefixes from `occ`, each state once (the shortest prefix to it).
fn prefixes<const D: usize>(
    world: &CellWorld<D>,
    pairs: Option<&PairSteps>,
    occ: &Occupied,
    params: &GatherParams,
) -> Vec<Prefix> {
    let mut seen: HashSet<Occupied> = HashSet::from([occ.clone()]);
    let mut out = Vec::new();
    let longest = params.run_lengths.iter().copied().max().unwrap_or(0);
    let pair_longest = params.pair_lengths.iter().copied().max().unwrap_or(0);
    // Runs of one move; the states after `pair_lengths` steps seed the second segment.
    let mut seeds: Vec<(u8, usize, Occupied)> = Vec::new();
    for m in 0..world.moves() {
        let mut s = occ.clone();
        for len in 1..=longest.max(pair_longest) {
            let n = world.step(&s, m);
            if n == s {
                break;
            }
            s = n;
            if params.run_lengths.contains(&len) && seen.insert(s.clone()) {
                out.push(Prefix {
                    moves: vec![m as u8; len],
                    state: s.clone(),
                });
            }
            if params.pair_lengths.contains(&len) {
                seeds.push((m as u8, len, s.clone()));
            }
        }
    }
    // Escorts of the farthest cells, one at a time.
    let mut far: Vec<u32> = occ.cells.clone();
    far.sort_by_key(|&c| (std::cmp::Reverse(world.to_target(c)), c));
    for &lead in far.iter().take(params.leaders) {
        let home = |l: u32| walk_home(world, l);
        walk_prefixes(
            world,
            occ,
            lead,
            &params.escort_lengths,
            home,
            &mut seen,
            &mut out,
        );
    }
    // With a pair table: escorts of the farthest cells with their hardest partners.
    if let Some(p) = pairs {
        for &lead in far.iter().take(params.leaders) {
            let Some((_, mut partner)) = worst_partner(p, &occ.cells, lead) else {
                continue;
            };
            let together = |a: u32| {
                let left = p.get(a, partner).filter(|&s| s > 0)?;
                let m = (0..world.moves())
                    .find(|&m| p.get(world.next(a, m), world.next(partner, m)) == Some(left - 1))?;
                partner = world.next(partner, m);
                Some(m)
            };
            walk_prefixes(
                world,
                occ,
                lead,
                &params.escort_lengths,
                together,
                &mut seen,
                &mut out,
            );
        }
    }
    // Merges: each of the farthest cells moved towards the occupied cell nearest to
    // it (along the shortest path to where that cell is now).
    for &a in far.iter().take(params.leaders) {
        let from_a = world.steps_to(&[a]);
        let Some(b) = occ
            .cells
            .iter()
            .copied()
            .filter(|&c| c != a && from_a[c as usize] != crate::motion::cells::NONE)
            .min_by_key(|&c| (from_a[c as usize], c))
        else {
            continue;
        };
        let to_b = world.steps_to(&[b]);
        let towards = |l: u32| world.downhill(l, &to_b);
        walk_prefixes(
            world,
            occ,
            a,
            &params.escort_lengths,
            towards,
            &mut seen,
            &mut out,
        );
    }
    for (m1, len1, s1) in seeds {
        for m2 in 0..world.moves() {
            if m2 == m1 as usize {
                continue;
            }
            let mut s = s1.clone();
            for len2 in 1..=pair_longest {
                let n = world.step(&s, m2);
                if n == s {
                    break;
                }
                s = n;
                if params.pair_lengths.contains(&len2) && seen.insert(s.clone()) {
                    let mut moves = vec![m1; len1];
                    moves.extend(std::iter::repeat_n(m2 as u8, len2));
                    out.push(Prefix {
                        moves,
                        state: s.clone(),
                    });
                }
            }
        }
    }
    out
}

impl<const D: usize> Gather<D> {
    /// A complete sequence from `occ`: in the grid world the backward search's when
    /// it is shorter than the escort rollout's, else the escort rollout's, or DSP's
    /// (which always ends) when the escort does not end within 32 times the lower
    /// bound.
    fn initial(
        world: &CellWorld<D>,
        pairs: Option<&PairSteps>,
        occ: &Occupied,
        width: usize,
        deadline: Option<Instant>,
    ) -> VecDeque<u8> {
        // Under `continue` arrival escorts can cycle (bringing one cell home pushes
        // another out): give up on them well before DSP, which always ends.
        let cap = 32 * world.lower_bound(occ) as usize + 64;
        let mut stamps = Stamps::new(world.cells());
        let escort = escort_rollout(world, pairs, &occ.cells, cap, &mut stamps, None);
        // In the grid world and without a time budget (it takes seconds on the larger
        // maps), the backward search: on dispersed swarms its sequences are a fifth
        // to a third of the escort's.
        let grid_world = world.is_lattice() && world.lattice().is_none();
        let back = (grid_world && deadline.is_none())
            .then(|| {
                let cap = escort.as_ref().map_or(cap, Vec::len);
                backward_sequence(world, &occ.cells, width, cap, None)
            })
            .flatten();
        if let Some(s) = back.or(escort) {
            return s.into();
        }
        roll_out(
            &mut DspDecider::default(),
            world,
            occ,
            64 * world.cells().max(64),
        )
        .unwrap_or_default()
        .into()
    }

    /// Replace the kept sequence by a shorter one through a candidate prefix, if any;
    /// candidates not scored by `deadline` are left out.
    fn improve(&mut self, world: &CellWorld<D>, occ: &Occupied, deadline: Option<Instant>) {
        // An approximate world (slide motion) must beat the kept plan by a margin, or
        // plans the model favours only by its rounding would take turns.
        let best = if world.is_lattice() {
            self.kept.len()
        } else {
            self.kept.len() - self.kept.len() / 20
        };
        let pairs = self.pairs.as_ref();
        let cands = prefixes(world, pairs, occ, &self.params);
        let totals: Vec<Option<(Vec<u8>, usize)>> = cands
            .par_iter()
            .map_init(
                || Stamps::new(world.cells()),
                |stamps, c| {
                    let used = c.moves.len();
                    if used >= best || deadline.is_some_and(|d| Instant::now() >= d) {
                        return None;
                    }
                    let rest = escort_rollout(
                        world,
                        pairs,
                        &c.state.cells,
                        best - used - 1,
                        stamps,
                        deadline,
                    )?;
                    let mut all = c.moves.clone();
                    all.extend(rest);
                    Some((all, used))
                },
            )
            .collect();
        let shortest = totals
            .into_iter()
            .flatten()
            .min_by_key(|s| s.0.len())
            .filter(|s| s.0.len() < best);
        if let Some((s, used)) = shortest {
            self.kept = s.into();
            self.committed = used / self.params.commit_divisor;
            self.failures = 0;
        } else {
            self.failures = self.failures.saturating_add(1);
            let pause = 1usize << (self.failures - 1).min(20);
            self.committed = pause.min(self.params.pause_limit);
        }
    }
}

impl<const D: usize> Gather<D> {
    /// Polish the kept sequence (the longer first polish once per world, then its
    /// windows bridged by the backward search when there is no time budget). In a
    /// closed loop with a time budget only the first polish is made (cut at its
    /// deadline): a later one re-simulates the whole plan before its first edit,
    /// milliseconds on the larger maps, and most answers would no longer come at once.
    fn polish(&mut self, world: &CellWorld<D>, occ: &Occupied, deadline: Option<Instant>) {
        let first = std::mem::take(&mut self.first_polish);
        if first && deadline.is_none() {
            if self.params.polish_lineages > 1 {
                self.polish_lineages(world, occ);
            } else {
                self.polish_once(world, occ, self.params.polish_first, None);
            }
            let width = self.params.bridge_width;
            let work = self.params.bridge_work.saturating_mul(1_000_000);
            bridge_windows(world, &occ.cells, &mut self.kept, width, work, None);
            return;
        }
        let millions = if first {
            self.params.polish_first
        } else if deadline.is_some() {
            return;
        } else {
            self.params.polish_step
        };
        self.polish_once(world, occ, millions, deadline);
    }

    /// One local search on the kept sequence, `millions` of cell moves of work.
    fn polish_once(
        &mut self,
        world: &CellWorld<D>,
        occ: &Occupied,
        millions: u64,
        deadline: Option<Instant>,
    ) {
        self.polisher.polish(
            world,
            self.pairs.as_ref(),
            &occ.cells,
            &mut self.kept,
            millions.saturating_mul(1_000_000),
            self.params.polish_slack,
            deadline,
        );
    }
}

impl<const D: usize> Gather<D> {
    /// The first polish by successive halving over [`GatherParams::polish_lineages`]
    /// local searches: each round gives every lineage still in the same work, then
    /// keeps the shorter half (the earlier lineage on ties), until one is left. The
    /// rounds together make `polish_first` cell moves.
    fn polish_lineages(&mut self, world: &CellWorld<D>, occ: &Occupied) {
        let k = self.params.polish_lineages;
        // Lineages polished over all rounds: k + ⌈k/2⌉ + … + 1.
        let mut runs = 0;
        let mut n = k;
        loop {
            runs += n;
            if n == 1 {
                break;
            }
            n = n.div_ceil(2);
        }
        let work = self.params.polish_first.saturating_mul(1_000_000) / runs as u64;
        let pairs = self.pairs.as_ref();
        let mut alive: Vec<(usize, Polisher, VecDeque<u8>)> = (0..k)
            .map(|i| (i, Polisher::lineage(i), self.kept.clone()))
            .collect();
        loop {
            for (_, polisher, kept) in &mut alive {
                polisher.polish(
                    world,
                    pairs,
                    &occ.cells,
                    kept,
                    work,
                    self.params.polish_slack,
                    None,
                );
            }
            if alive.len() == 1 {
                break;
            }
            alive.sort_by_key(|(i, _, kept)| (kept.len(), *i));
            alive.truncate(alive.len().div_ceil(2));
        }
        let (_, polisher, kept) = alive.pop().expect("one lineage is left");
        self.polisher = polisher;
        self.kept = kept;
    }
}

/// States remembered to notice a cycle, and the steps then followed without searching.
const CYCLE_WINDOW: usize = 32;
const CYCLE_HOLD: usize = 32;

/// Steps without an earlier promised end after which an approximate world's plans
/// count as stalled (every repair pushes the end back as far as the swarm came).
const STALL_STEPS: usize = 64;

/// An escort lasts until its robot has arrived, or at most this many times the robot's
/// remaining distance over the speed, plus 50 steps.
const ESCORT_SLACK: f64 = 3.0;

impl<const D: usize> Gather<D> {
    /// Whether `occ` was met in the last [`CYCLE_WINDOW`] steps (and remember it).
    fn revisits(&mut self, occ: &Occupied) -> bool {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        occ.hash(&mut h);
        let h = h.finish();
        let seen = self.recent.contains(&h);
        if self.recent.len() == CYCLE_WINDOW {
            self.recent.pop_front();
        }
        self.recent.push_back(h);
        seen
    }
}

impl<const D: usize> Gather<D> {
    /// Whether the kept sequences have not promised an earlier end for
    /// [`STALL_STEPS`] steps (and remember the promise of this one).
    fn stalled(&mut self, step: usize) -> bool {
        let end = step + self.kept.len();
        match self.promise {
            Some((best, _)) if end >= best => {}
            _ => self.promise = Some((end, step)),
        }
        self.promise
            .is_some_and(|(_, since)| step - since > STALL_STEPS)
    }

    /// Escort the robot farthest from the target by its own desired direction, and
    /// plan afresh afterwards.
    fn start_escort(&mut self, ctx: &StepContext<'_, D>) {
        let far = ctx
            .agents
            .iter()
            .filter(|a| a.desired.iter().any(|&x| x != 0.0))
            .fold(None::<&crate::steer::Agent<D>>, |b, a| match b {
                Some(b) if b.remaining >= a.remaining => Some(b),
                _ => Some(a),
            });
        self.escort = far.map(|a| {
            let steps = (ESCORT_SLACK * a.remaining / ctx.speed) as usize + 50;
            (a.index, ctx.step + steps)
        });
        self.kept.clear();
        self.promise = None;
        self.predicted = None;
        self.recent.clear();
    }

    /// The escort's direction, while it lasts.
    fn escorting(&mut self, ctx: &StepContext<'_, D>) -> Option<[f64; D]> {
        let (i, until) = self.escort?;
        let a = ctx.agents.iter().find(|a| a.index == i);
        match a {
            Some(a) if ctx.step < until && a.desired.iter().any(|&x| x != 0.0) => {
                Some(snap(ctx.robots.command_for(a.desired), ctx.allowed))
            }
            _ => {
                self.escort = None;
                None
            }
        }
    }
}

/// Decisions watched, and how many of them may find the swarm off the plan, before
/// the plans over a lattice maze's cells count as derailed (noise, robots that are
/// not ideal): without noise the swarm is off the plan at under 1 % of them.
const DERAIL_WINDOW: usize = 32;
const DERAIL_LIMIT: usize = 8;

impl<const D: usize> Gather<D> {
    /// Whether the plans over a lattice maze's cells keep failing to come true: more
    /// than a quarter of the last 32 decisions found the swarm elsewhere. The cell
    /// moves are exact only for robots that move as the model says; `critical` then
    /// hands the swarm to relay escorts.
    pub fn derailed(&self) -> bool {
        self.surprises.len() == DERAIL_WINDOW
            && self.surprises.iter().filter(|&&s| s).count() > DERAIL_LIMIT
    }

    /// The first step of move `m`: the move itself in a world of nodes, the first of
    /// its steps in the world of a lattice maze's cells (the rest are queued).
    fn emit(&mut self, world: &CellWorld<D>, m: usize, occ: &Occupied) -> [f64; D] {
        if world.lattice().is_none() {
            return world.direction(m);
        }
        self.cell_moves.push(world, m, &occ.cells);
        self.cell_moves.queue.pop_front().expect("a move has steps")
    }
}

impl<const D: usize> Policy<D> for Gather<D> {
    fn name(&self) -> &'static str {
        "gather"
    }

    fn replan(&mut self) {
        self.predicted = None;
        self.promise = None;
        self.cell_moves.reset();
    }

    /// The steps of a lattice cell move under way, as [`Policy::direction`] makes
    /// them, without sampling every robot.
    fn held(&mut self, held: &Held<'_, D>) -> Option<[f64; D]> {
        if !held.any_agent {
            return None;
        }
        self.cell_moves.queue.pop_front()
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        if let Some(u) = self.cell_moves.queue.pop_front() {
            return u;
        }
        if let Some(u) = self.escorting(ctx) {
            return u;
        }
        let mut cache = std::mem::take(&mut self.cache);
        let (world, fresh) = cache.get(ctx);
        if fresh {
            self.cell_moves.reset();
            self.pairs = PairSteps::new(world, self.params.pair_table_mb << 20);
        }
        if let Some(&(lattice, _)) = world.lattice() {
            let target = ctx.field.target().position;
            if let Some(u) = self.cell_moves.align(world, &lattice, ctx.agents, target) {
                // A new start: plan afresh from where the alignment leaves the swarm.
                self.kept.clear();
                self.predicted = None;
                self.last = None;
                self.cache = cache;
                return u;
            }
        }
        let occ = occupied_of(world, ctx);
        let u = if world.all_in(&occ) || occ.is_empty() {
            self.predicted = Some(occ);
            [0.0; D]
        } else {
            if let Some((from, m)) = self.last.take() {
                if from == occ && self.predicted.as_ref() != Some(&occ) {
                    // The last move was not made (a closed loop held the swarm while
                    // this was planning): the sequence from here still holds.
                    self.kept.push_front(m);
                    self.predicted = Some(occ.clone());
                }
            }
            let unexpected = self.predicted.as_ref() != Some(&occ);
            if world.lattice().is_some() && self.predicted.is_some() {
                if self.surprises.len() == DERAIL_WINDOW {
                    self.surprises.pop_front();
                }
                self.surprises.push_back(unexpected);
            }
            if unexpected && !fresh && !self.kept.is_empty() {
                // The swarm is not where the plan put it (slide motion, noise, a closed
                // loop): keep following the plan from where the swarm is, with the
                // robots it now misses escorted home at its end. (Planning afresh
                // instead can alternate between two plans for ever.)
                let mut stamps = Stamps::new(world.cells());
                let cap = 32 * world.lower_bound(&occ) as usize + 64;
                let pairs = self.pairs.as_ref();
                if repair(world, pairs, &occ.cells, &mut self.kept, cap, &mut stamps).is_none() {
                    self.kept.clear();
                }
            }
            if fresh {
                self.polisher = Polisher::lineage(0);
                self.first_polish = true;
            }
            if fresh || self.kept.is_empty() {
                self.kept = Self::initial(
                    world,
                    self.pairs.as_ref(),
                    &occ,
                    self.params.backward_width,
                    ctx.deadline,
                );
                self.committed = 0;
                self.failures = 0;
            }
            if !world.is_lattice() && self.revisits(&occ) {
                // Back where the swarm was a few steps ago: the model's rounding made
                // two plans take turns. Follow the kept plan a while without searching.
                self.committed = self.committed.max(CYCLE_HOLD);
            }
            if self.committed == 0 {
                self.improve(world, &occ, ctx.deadline);
            }
            if world.is_lattice() {
                self.polish(world, &occ, ctx.deadline);
            }
            self.committed = self.committed.saturating_sub(1);
            if !world.is_lattice() && self.stalled(ctx.step) {
                self.start_escort(ctx);
                self.cache = cache;
                return self.escorting(ctx).unwrap_or([0.0; D]);
            }
            match self.kept.pop_front() {
                Some(m) => {
                    self.predicted = Some(world.step(&occ, m as usize));
                    self.last = Some((occ.clone(), m));
                    self.emit(world, m as usize, &occ)
                }
                None => {
                    // No complete sequence within reach: escort the farthest.
                    let m = Escort::default().decide(world, &occ);
                    self.predicted = m.map(|m| world.step(&occ, m));
                    m.map_or([0.0; D], |m| self.emit(world, m, &occ))
                }
            }
        };
        self.cache = cache;
        u
    }
}
