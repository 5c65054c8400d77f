//! The subset bound: exact step counts for a *few* robots to be inside the target at once.
//!
//! The pair bound ([`PairSteps::bound`]) is exact for every two robots. Three or more
//! robots can need longer still: a move that suits two of them can push the third
//! away. [`subset_steps`] finds the shortest move sequence that leaves every robot of
//! a small set of cells inside the target at once, by A* over the states of that set
//! (its distinct cells; merged robots are one cell) with the pair bound of the state
//! as the heuristic. The pair bound falls by at most one per move (each pair count
//! does), so it is consistent: when the search pops a state of priority `f`, every
//! state of lower priority has been expanded, and no sequence shorter than `f` gathers
//! the set. A search cut short by its budget therefore still proves that bound.
//!
//! Any subset of the swarm needs no more moves than the whole swarm, so the result is
//! a lower bound on the steps to gather every robot, at least as strong as the pair
//! bound (its subset is chosen to contain the hardest pair; see [`hardest_subset`]).
//! The number of states grows fast with the size of the subset and with the gap
//! between the pair bound and the answer: three robots take seconds to minutes on
//! the 100²–400² benchmark maps.

use rustc_hash::FxHashMap;

use super::{CellWorld, Occupied, PairSteps};
use crate::error::CoreError;

/// The result of [`subset_steps`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SubsetBound {
    /// The cells of the subset, sorted and distinct.
    pub cells: Vec<u32>,
    /// Steps until every robot of the subset is inside the target at once: the exact
    /// count when `exact`, else a proven lower bound on it (the search's budget ran
    /// out first).
    pub steps: u32,
    /// Whether `steps` is the exact count.
    pub exact: bool,
    /// States the search expanded.
    pub expanded: usize,
}

/// The `k` occupied cells whose gathering is taken to be hardest: the hardest pair
/// (the largest pair count, the lowest cells on ties), then one at a time the cell
/// whose smallest pair count with the cells chosen so far is largest (the largest sum
/// of those counts, then the lowest cell, on ties): far from every cell chosen in
/// the sense of gathering, so that it adds the most. Fewer cells when `occ` has
/// fewer; `None` when some pair can never be gathered.
pub fn hardest_subset(pairs: &PairSteps, occ: &Occupied, k: usize) -> Option<Vec<u32>> {
    let cells = &occ.cells;
    if cells.len() <= k {
        return Some(cells.clone());
    }
    let mut best: Option<(u32, u32, u32)> = None;
    for (i, &a) in cells.iter().enumerate() {
        for &b in &cells[i..] {
            let s = pairs.get(a, b)?;
            if best.is_none_or(|(bs, _, _)| s > bs) {
                best = Some((s, a, b));
            }
        }
    }
    let (_, a, b) = best?;
    let mut chosen = vec![a];
    if b != a {
        chosen.push(b);
    }
    while chosen.len() < k {
        let mut pick: Option<((u32, u32), u32)> = None;
        for &c in cells.iter().filter(|c| !chosen.contains(c)) {
            let counts = chosen.iter().map(|&x| pairs.get(x, c));
            let (mut low, mut sum) = (u32::MAX, 0u32);
            for s in counts {
                let s = s?;
                low = low.min(s);
                sum = sum.saturating_add(s);
            }
            if pick.is_none_or(|(key, _)| (low, sum) > key) {
                pick = Some(((low, sum), c));
            }
        }
        let Some((_, c)) = pick else { break };
        chosen.push(c);
    }
    chosen.sort_unstable();
    Some(chosen)
}

/// States of a subset packed into one key: each distinct cell in `bits` bits, sorted,
/// the unused slots all ones.
struct Packing {
    bits: u32,
    slots: usize,
    empty: u128,
}

impl Packing {
    fn new(cells: usize, slots: usize) -> Option<Self> {
        // One value more than the cells, for the empty slot.
        let bits = usize::BITS - cells.leading_zeros();
        (bits as usize * slots <= 128).then(|| Self {
            bits,
            slots,
            empty: (1u128 << bits) - 1,
        })
    }

    /// The key of the cells `s` (sorted in place; duplicates are one cell).
    fn pack(&self, s: &mut [u32]) -> u128 {
        s.sort_unstable();
        let mut key = 0u128;
        let mut n = 0;
        for (i, &c) in s.iter().enumerate() {
            if i == 0 || s[i - 1] != c {
                key |= u128::from(c) << (self.bits as usize * n);
                n += 1;
            }
        }
        for slot in n..self.slots {
            key |= self.empty << (self.bits as usize * slot);
        }
        key
    }

    fn unpack(&self, key: u128, out: &mut Vec<u32>) {
        out.clear();
        for slot in 0..self.slots {
            let c = (key >> (self.bits as usize * slot)) & self.empty;
            if c != self.empty {
                out.push(c as u32);
            }
        }
    }
}

/// The pair bound of the cells `s`, or `None` when some pair can never be gathered.
fn pair_bound(pairs: &PairSteps, s: &[u32]) -> Option<u32> {
    let mut worst = 0;
    for (i, &a) in s.iter().enumerate() {
        for &b in &s[i..] {
            worst = worst.max(pairs.get(a, b)?);
        }
    }
    Some(worst)
}

/// The fewest moves after which every robot on `cells` is inside the target at once
/// (see the module documentation), expanding at most `budget` states (memory: about
/// 100 bytes per expanded state, the states queued included), and telling `progress`
/// the states expanded and the bound proven so far every 65,536 states. `Ok(None)`
/// when no sequence gathers them.
///
/// # Errors
/// [`CoreError::InvalidParameter`] when `pairs` is not the table of `world`, a cell is
/// not one of the world's, or the subset is too large to be searched (more than 128
/// bits for one state: 7 cells on a world of up to 65,535 cells).
pub fn subset_steps<const D: usize>(
    world: &CellWorld<D>,
    pairs: &PairSteps,
    cells: &[u32],
    budget: usize,
    mut progress: impl FnMut(usize, u32),
) -> Result<Option<SubsetBound>, CoreError> {
    let n = world.cells();
    if pairs.cells() != n {
        return Err(CoreError::InvalidParameter {
            name: "pairs",
            value: pairs.cells() as f64,
            reason: "the pair table is not the one of this world (its number of cells differs)",
        });
    }
    if let Some(&c) = cells.iter().find(|&&c| c as usize >= n) {
        return Err(CoreError::InvalidParameter {
            name: "cells",
            value: f64::from(c),
            reason: "not a cell of this world",
        });
    }
    let Some(packing) = Packing::new(n, cells.len().max(1)) else {
        return Err(CoreError::InvalidParameter {
            name: "cells",
            value: cells.len() as f64,
            reason: "too many cells for one search state on a world of this size",
        });
    };
    let mut start = cells.to_vec();
    let start_key = packing.pack(&mut start);
    let mut here = Vec::with_capacity(cells.len());
    packing.unpack(start_key, &mut here);
    let subset = here.clone();
    let Some(h0) = pair_bound(pairs, &here) else {
        return Ok(None);
    };
    // Open states by priority f = g + h, each with the g it was queued with; a state
    // queued again with a smaller g leaves a stale entry behind, skipped when popped.
    let mut open: Vec<Vec<(u128, u32)>> = vec![Vec::new(); h0 as usize + 1];
    let mut best_g: FxHashMap<u128, u32> = FxHashMap::default();
    open[h0 as usize].push((start_key, 0));
    best_g.insert(start_key, 0);
    let mut f = h0 as usize;
    let mut expanded = 0usize;
    let mut next = vec![0u32; here.len()];
    let mut child = Vec::with_capacity(here.len());
    loop {
        // Within one priority, the deepest state first (last in, first out).
        let Some((key, g)) = open.get_mut(f).and_then(Vec::pop) else {
            if f + 1 >= open.len() {
                // Nothing left to expand: no sequence gathers the subset.
                return Ok(None);
            }
            f += 1;
            continue;
        };
        if best_g.get(&key) != Some(&g) {
            continue;
        }
        packing.unpack(key, &mut here);
        if here.iter().all(|&c| world.in_target(c)) {
            return Ok(Some(SubsetBound {
                cells: subset,
                steps: g,
                exact: true,
                expanded,
            }));
        }
        if expanded >= budget {
            return Ok(Some(SubsetBound {
                cells: subset,
                steps: f as u32,
                exact: false,
                expanded,
            }));
        }
        expanded += 1;
        if expanded % (1 << 16) == 0 {
            progress(expanded, f as u32);
        }
        for m in 0..world.moves() {
            let next = &mut next[..here.len()];
            for (t, &c) in next.iter_mut().zip(&here) {
                *t = world.next(c, m);
            }
            let key = packing.pack(next);
            let g = g + 1;
            let known = best_g.entry(key).or_insert(u32::MAX);
            if g >= *known {
                continue;
            }
            *known = g;
            packing.unpack(key, &mut child);
            let Some(h) = pair_bound(pairs, &child) else {
                continue;
            };
            let fc = (g + h) as usize;
            if fc >= open.len() {
                open.resize_with(fc + 1, Vec::new);
            }
            open[fc].push((key, g));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FieldParams, FieldSolver, Grid2, Pde, Target};
    use std::collections::{HashSet, VecDeque};

    /// A small branching map: a comb of dead-end teeth of different lengths and
    /// widths off a corridor, a pocket entered only diagonally, and the target at one
    /// end of the corridor.
    fn comb() -> (CellWorld<2>, Vec<u32>) {
        let (w, h) = (26, 14);
        let mut free = vec![false; w * h];
        let mut open = |x: usize, y: usize| free[y * w + x] = true;
        for x in 1..25 {
            open(x, 1);
            open(x, 2);
        }
        for (k, x) in [4usize, 8, 12, 16, 20, 23].into_iter().enumerate() {
            for y in 3..(5 + 2 * k).min(13) {
                open(x, y);
                if k % 2 == 1 {
                    open(x - 1, y);
                }
            }
        }
        open(13, 6);
        open(14, 7);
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
        let world = CellWorld::new(&field, &crate::steer::evenly_spaced(8));
        let cells: Vec<u32> = (0..world.cells() as u32).collect();
        (world, cells)
    }

    /// The same count by breadth-first search over the subset's states (up to four
    /// cells, sorted, unused slots `u32::MAX`), without a heuristic.
    fn brute_force(world: &CellWorld<2>, cells: &[u32]) -> Option<u32> {
        let key = |s: &mut [u32; 4]| {
            s.sort_unstable();
            let mut out = [u32::MAX; 4];
            let mut n = 0;
            for &c in s.iter() {
                if n == 0 || out[n - 1] != c {
                    out[n] = c;
                    n += 1;
                }
            }
            *s = out;
        };
        let mut start = [u32::MAX; 4];
        start[..cells.len()].copy_from_slice(cells);
        key(&mut start);
        let mut seen = HashSet::from([start]);
        let mut queue = VecDeque::from([(start, 0u32)]);
        while let Some((s, g)) = queue.pop_front() {
            let live = s.iter().filter(|&&c| c != u32::MAX);
            if live.clone().all(|&c| world.in_target(c)) {
                return Some(g);
            }
            for m in 0..world.moves() {
                let mut n = s.map(|c| if c == u32::MAX { c } else { world.next(c, m) });
                key(&mut n);
                if seen.insert(n) {
                    queue.push_back((n, g + 1));
                }
            }
        }
        None
    }

    #[test]
    fn the_search_gives_the_breadth_first_counts_exactly() {
        let (world, cells) = comb();
        let pairs = PairSteps::new(&world, 1 << 24).expect("a pair table");
        // Triples and (every eighth) quadruples spread over the teeth.
        let subsets = (0..16usize).map(|i| {
            let pick = |j: usize| cells[(i * 37 + j * 101 + j * j * 13) % cells.len()];
            (0..3 + usize::from(i % 8 == 0))
                .map(pick)
                .collect::<Vec<u32>>()
        });
        let mut stronger = 0;
        for subset in subsets {
            let found = subset_steps(&world, &pairs, &subset, usize::MAX, |_, _| {})
                .expect("a valid search")
                .expect("the comb is connected");
            assert!(found.exact);
            assert_eq!(
                Some(found.steps),
                brute_force(&world, &subset),
                "{subset:?}"
            );
            let pair = pair_bound(&pairs, &found.cells).expect("gatherable");
            assert!(found.steps >= pair);
            stronger += usize::from(found.steps > pair);
        }
        // The comb's teeth point different ways: some triples need more than any pair.
        assert!(stronger > 0, "no subset beat its pair bound");
    }

    #[test]
    fn two_cells_give_the_pair_count_and_one_cell_its_distance() {
        let (world, cells) = comb();
        let pairs = PairSteps::new(&world, 1 << 24).expect("a pair table");
        for (i, &a) in cells.iter().enumerate().step_by(7) {
            let b = cells[(i * 13 + 5) % cells.len()];
            let found = subset_steps(&world, &pairs, &[a, b], usize::MAX, |_, _| {})
                .expect("a valid search")
                .expect("connected");
            assert_eq!(Some(found.steps), pairs.get(a, b));
            let alone = subset_steps(&world, &pairs, &[a, a], usize::MAX, |_, _| {})
                .expect("a valid search")
                .expect("connected");
            assert_eq!(alone.cells, vec![a]);
            assert_eq!(alone.steps, world.to_target(a));
        }
    }

    #[test]
    fn a_search_cut_short_still_gives_a_lower_bound() {
        let (world, cells) = comb();
        let pairs = PairSteps::new(&world, 1 << 24).expect("a pair table");
        let occ = world.occupied(
            cells
                .iter()
                .map(|&c| world.coords(c))
                .map(|p| [p[0] as f64, p[1] as f64]),
        );
        let subset = hardest_subset(&pairs, &occ, 4).expect("gatherable");
        assert_eq!(subset.len(), 4);
        let exact = subset_steps(&world, &pairs, &subset, usize::MAX, |_, _| {})
            .expect("a valid search")
            .expect("connected");
        let pair = pairs.bound(&occ).expect("gatherable");
        assert!(exact.steps >= pair);
        for budget in [0, 1, 10, 100] {
            let cut = subset_steps(&world, &pairs, &subset, budget, |_, _| {})
                .expect("a valid search")
                .expect("connected");
            assert!(cut.expanded <= budget);
            assert!(cut.steps <= exact.steps, "budget {budget}");
            assert!(cut.exact || cut.steps >= pair.min(exact.steps));
        }
    }

    #[test]
    fn the_hardest_subset_starts_with_the_hardest_pair() {
        let (world, cells) = comb();
        let pairs = PairSteps::new(&world, 1 << 24).expect("a pair table");
        let occ = world.occupied(
            cells
                .iter()
                .step_by(3)
                .map(|&c| world.coords(c))
                .map(|p| [p[0] as f64, p[1] as f64]),
        );
        let pair = pairs.bound(&occ).expect("gatherable");
        let two = hardest_subset(&pairs, &occ, 2).expect("gatherable");
        assert_eq!(pairs.get(two[0], two[1]), Some(pair));
        let five = hardest_subset(&pairs, &occ, 5).expect("gatherable");
        assert_eq!(five.len(), 5);
        assert!(two.iter().all(|c| five.contains(c)));
        assert!(five.iter().all(|c| occ.cells.contains(c)));
    }

    #[test]
    fn bad_subsets_are_refused() {
        let (world, _) = comb();
        let pairs = PairSteps::new(&world, 1 << 24).expect("a pair table");
        let outside = world.cells() as u32;
        assert!(subset_steps(&world, &pairs, &[0, outside], 10, |_, _| {}).is_err());
        let many: Vec<u32> = (0..40).collect();
        assert!(subset_steps(&world, &pairs, &many, 10, |_, _| {}).is_err());
    }
}
