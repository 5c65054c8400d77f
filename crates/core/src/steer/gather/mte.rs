//! MTE, move to extremum, and MSTE, greedy min-sum (Becker, Fekete, Huang, Keldenich,
//! Kleist, Krupke, Rieck, Schmidt, ICRA 2020).
//!
//! **MTE.** The extreme cells — for each of the 8 flips and swaps of the axes, the
//! lexicographically largest free cell — are cells every robot can be driven to.
//! First, repeat the two-move pattern ⟨right, up⟩ until nothing moves (robots park in
//! convex corners of one kind, so few groups remain). Then, for a pair of occupied
//! cells, take the extremum `q` with the least summed distance to both and move the
//! one of the pair farther from `q` one step along its shortest path to `q`, until
//! the two share a cell; repeat with the next pair; walk the last cell home.
//!
//! **MSTE (`min-sum`).** Each step apply the move that lowers the sum over robots of
//! the step counts to the target the most; when no move lowers it, make one MTE
//! merge. The sum falls at every greedy step and merges are final, so it ends.
//!
//! Interpretations: the pair is chosen as DSP chooses it (the farthest pair); ties go
//! to the first move in angle order; a pair that has not merged after four times its
//! summed distance to the extremum plus 64 steps (with king moves and walls the sum
//! does not always fall as fast as the paper's 4-move argument has it) is finished
//! by DSP.

use crate::motion::cells::{CellWorld, NONE, Occupied};
use crate::steer::Policy;

use super::dsp::DspDecider;
use super::{CellPolicy, Decider, far_pair, holds, walk_home};

/// The extreme cells of a world and the step counts to each.
#[derive(Debug, Clone)]
struct Extremes<const D: usize> {
    /// Identifies the cells they were found for.
    key: (usize, [isize; D]),
    cells: Vec<(u32, Vec<u32>)>,
}

impl<const D: usize> Extremes<D> {
    fn key(world: &CellWorld<D>) -> (usize, [isize; D]) {
        (world.cells(), world.coords(world.cells() as u32 - 1))
    }

    fn new(world: &CellWorld<D>) -> Self {
        let mut found: Vec<u32> = Vec::new();
        // Orderings of the first two axes: which one leads, and the sign of each.
        for swap in [false, true] {
            for sx in [-1isize, 1] {
                for sy in [-1isize, 1] {
                    let key = |c: u32| {
                        let p = world.coords(c);
                        let (x, y) = (sx * p[0], if D > 1 { sy * p[1] } else { 0 });
                        if swap { (y, x) } else { (x, y) }
                    };
                    let best = (0..world.cells() as u32).max_by_key(|&c| key(c));
                    if let Some(b) = best {
                        if !found.contains(&b) {
                            found.push(b);
                        }
                    }
                }
            }
        }
        Self {
            key: Self::key(world),
            cells: found
                .into_iter()
                .map(|q| (q, world.steps_to(&[q])))
                .collect(),
        }
    }
}

/// A pair being merged at an extremum.
#[derive(Debug, Clone, Copy)]
struct Merge {
    a: u32,
    b: u32,
    /// Index of the extremum.
    q: usize,
    steps: usize,
    /// Steps allowed before DSP takes over.
    limit: usize,
}

/// MTE's state.
#[derive(Debug, Clone, Default)]
pub(super) struct MteDecider<const D: usize> {
    extremes: Option<Extremes<D>>,
    /// Whether the parking pattern is done, and its step count.
    parked: bool,
    park_steps: usize,
    merge: Option<Merge>,
    /// DSP, for a pair that will not merge at its extremum.
    dsp: Option<DspDecider>,
}

impl<const D: usize> MteDecider<D> {
    /// Keep the extremes for `world` (recomputed when the cells change).
    fn prepare(&mut self, world: &CellWorld<D>) {
        if self
            .extremes
            .as_ref()
            .is_none_or(|e| e.key != Extremes::key(world))
        {
            self.extremes = Some(Extremes::new(world));
            self.parked = false;
            self.park_steps = 0;
            self.merge = None;
            self.dsp = None;
        }
    }

    /// One step of parking, or `None` once nothing moves under the pattern.
    fn park(&mut self, world: &CellWorld<D>, occ: &Occupied) -> Option<usize> {
        let find = |want: [f64; 2]| {
            (0..world.moves()).find(|&m| {
                let u = world.direction(m);
                (u[0] - want[0]).abs() < 1e-9 && (D < 2 || (u[1] - want[1]).abs() < 1e-9)
            })
        };
        let (Some(right), Some(up)) = (find([1.0, 0.0]), find([0.0, -1.0])) else {
            return None;
        };
        if self.parked || self.park_steps > world.cells() {
            self.parked = true;
            return None;
        }
        let pattern = [right, up];
        let first = pattern[self.park_steps % 2];
        let second = pattern[(self.park_steps + 1) % 2];
        for m in [first, second] {
            if world.step(occ, m) != *occ {
                self.park_steps += 1;
                return Some(m);
            }
        }
        self.parked = true;
        None
    }

    /// One step of merging a pair at an extremum (a new pair when none is under way).
    fn merge_step(&mut self, world: &CellWorld<D>, occ: &Occupied) -> Option<usize> {
        if let Some(dsp) = self.dsp.as_mut() {
            if let Some(m) = dsp.decide(world, occ) {
                return Some(m);
            }
        }
        let valid = |g: &Merge| g.a != g.b && holds(occ, g.a) && holds(occ, g.b);
        if !self.merge.as_ref().is_some_and(valid) {
            self.dsp = None;
            let (a, b) = far_pair(world, occ)?;
            let ext = &self.extremes.as_ref().expect("prepared").cells;
            let q = (0..ext.len())
                .filter(|&i| ext[i].1[a as usize] != NONE && ext[i].1[b as usize] != NONE)
                .min_by_key(|&i| ext[i].1[a as usize] as u64 + ext[i].1[b as usize] as u64)?;
            let sum = ext[q].1[a as usize] as usize + ext[q].1[b as usize] as usize;
            self.merge = Some(Merge {
                a,
                b,
                q,
                steps: 0,
                limit: 4 * sum + 64,
            });
        }
        let g = self.merge.expect("set");
        if g.steps > g.limit {
            // Finish this pair by DSP.
            self.merge = None;
            let mut dsp = DspDecider::default();
            let m = dsp.decide(world, occ);
            self.dsp = Some(dsp);
            return m;
        }
        let dist = &self.extremes.as_ref().expect("prepared").cells[g.q].1;
        let mover = if dist[g.a as usize] >= dist[g.b as usize] {
            g.a
        } else {
            g.b
        };
        let m = world.downhill(mover, dist)?;
        self.merge = Some(Merge {
            a: world.next(g.a, m),
            b: world.next(g.b, m),
            q: g.q,
            steps: g.steps + 1,
            limit: g.limit,
        });
        Some(m)
    }
}

impl<const D: usize> Decider<D> for MteDecider<D> {
    fn reset(&mut self) {
        self.merge = None;
        self.dsp = None;
    }

    fn decide(&mut self, world: &CellWorld<D>, occ: &Occupied) -> Option<usize> {
        if world.all_in(occ) {
            return None;
        }
        self.prepare(world);
        if let Some(m) = self.park(world, occ) {
            return Some(m);
        }
        if occ.len() == 1 {
            return walk_home(world, occ.cells[0]);
        }
        self.merge_step(world, occ)
    }
}

/// MTE as a steering policy (`--policy mte`).
pub struct Mte;

impl Mte {
    /// The policy.
    #[allow(clippy::new_ret_no_self)]
    pub fn new<const D: usize>() -> Box<dyn Policy<D>> {
        Box::new(CellPolicy::new("mte", MteDecider::<D>::default()))
    }
}

/// Greedy min-sum's state: the cell count when an MTE merge began, while one is
/// under way.
#[derive(Debug, Clone, Default)]
pub(super) struct MinSumDecider<const D: usize> {
    mte: MteDecider<D>,
    merging_from: Option<usize>,
}

/// The sum over robots of the step counts to the target.
fn total<const D: usize>(world: &CellWorld<D>, occ: &Occupied) -> u64 {
    occ.cells
        .iter()
        .zip(&occ.counts)
        .map(|(&c, &n)| n as u64 * world.to_target(c) as u64)
        .sum()
}

impl<const D: usize> Decider<D> for MinSumDecider<D> {
    fn reset(&mut self) {
        self.mte.reset();
        self.merging_from = None;
    }

    fn decide(&mut self, world: &CellWorld<D>, occ: &Occupied) -> Option<usize> {
        if world.all_in(occ) {
            return None;
        }
        self.mte.prepare(world);
        self.mte.parked = true;
        match self.merging_from {
            // The merge is done once two cells have become one.
            Some(n) if occ.len() < n => self.reset(),
            Some(_) => {
                if let Some(m) = self.mte.merge_step(world, occ) {
                    return Some(m);
                }
                self.reset();
            }
            None => {}
        }
        let now = total(world, occ);
        let best = (0..world.moves())
            .map(|m| (m, total(world, &world.step(occ, m))))
            .min_by_key(|&(m, s)| (s, m))
            .expect("at least one move");
        if best.1 < now {
            return Some(best.0);
        }
        self.merging_from = Some(occ.len());
        self.mte.merge_step(world, occ)
    }
}

/// Greedy min-sum as a steering policy (`--policy min-sum`).
pub struct MinSum;

impl MinSum {
    /// The policy.
    #[allow(clippy::new_ret_no_self)]
    pub fn new<const D: usize>() -> Box<dyn Policy<D>> {
        Box::new(CellPolicy::new("min-sum", MinSumDecider::<D>::default()))
    }
}
