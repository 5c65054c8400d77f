//! The grid world as an automaton, for planners: free cells are states, the
//! actuator's moves are letters, and a swarm is the set of occupied cells.
//!
//! Under [`Motion::Grid`] robots never interact and two robots on
//! one cell move together for good, so a planner needs only the *occupied cells* (with
//! how many robots each holds): their number never grows, and a step is one table
//! look-up per occupied cell. [`CellWorld`] holds that table, the target cells and the
//! exact step count from every cell to the target (a breadth-first search over the
//! moves), which gives the lower bound on any gathering: a move shortens a robot's
//! step count by at most one.

use std::collections::VecDeque;

use crate::field::Field;
use crate::layout::Layout;

use rayon::prelude::*;

use super::grid::lattice_step;
use super::{Motion, RobotModel, Rollout};
use crate::lattice::Lattice;

mod pairs;
mod subset;

pub use pairs::PairSteps;
pub use subset::{SubsetBound, hardest_subset, subset_steps};

/// "No cell" / "unreachable" marker.
pub const NONE: u32 = u32::MAX;

/// The free cells connected to the target, their moves and step counts to the target.
#[derive(Debug, Clone)]
pub struct CellWorld<const D: usize> {
    layout: Layout<D>,
    /// Padded node index → cell (or [`NONE`]).
    cell_of: Vec<u32>,
    coords: Vec<[isize; D]>,
    directions: Vec<[f64; D]>,
    /// `next[c * moves + m]`: where a robot on cell `c` ends under move `m`.
    next: Vec<u32>,
    to_target: Vec<u32>,
    in_target: Vec<bool>,
    /// The target this world was built for (position, radius), to notice a new one.
    key: ([f64; D], f64),
    /// `back[back_start[d]..back_start[d + 1]]`: the cells with a move onto `d`
    /// (other than `d` itself), for breadth-first searches backwards.
    back_start: Vec<u32>,
    back: Vec<u32>,
    /// The motion the moves were made with: `None` for lattice steps (grid motion),
    /// else the rollout's speed and robot response (slide motion).
    model: Option<(f64, RobotModel)>,
    /// For the cells of a lattice maze ([`CellWorld::of_lattice`]): the lattice and
    /// the steps of slide motion that make one move.
    lattice: Option<(Lattice<D>, usize)>,
}

/// Occupied cells, sorted and distinct, with the number of robots on each.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
pub struct Occupied {
    /// The cells, ascending.
    pub cells: Vec<u32>,
    /// Robots on each cell.
    pub counts: Vec<u32>,
}

impl Occupied {
    /// Number of distinct occupied cells.
    pub fn len(&self) -> usize {
        self.cells.len()
    }

    /// Whether no cell is occupied.
    pub fn is_empty(&self) -> bool {
        self.cells.is_empty()
    }

    /// Rebuild from unsorted `(cell, count)` pairs, merging equal cells.
    fn from_pairs(pairs: &mut [(u32, u32)]) -> Self {
        pairs.sort_unstable_by_key(|p| p.0);
        let mut out = Occupied {
            cells: Vec::with_capacity(pairs.len()),
            counts: Vec::with_capacity(pairs.len()),
        };
        for &(c, n) in pairs.iter() {
            if out.cells.last() == Some(&c) {
                *out.counts.last_mut().expect("non-empty") += n;
            } else {
                out.cells.push(c);
                out.counts.push(n);
            }
        }
        out
    }
}

impl<const D: usize> CellWorld<D> {
    /// The automaton of `field`'s map under the actuator `directions` (unit vectors;
    /// each becomes its nearest lattice step, see [`lattice_step`]): the grid world.
    pub fn new(field: &Field<D>, directions: &[[f64; D]]) -> Self {
        let steps: Vec<[isize; D]> = directions
            .iter()
            .map(|&u| lattice_step(u).map(|x| x as isize))
            .collect();
        Self::build(field, directions, None, |world, at, m| {
            let mut n = at;
            for k in 0..D {
                n[k] += steps[m][k];
            }
            world.cell_of_coords(n)
        })
    }

    /// The automaton of the motion `rollout` moves robots with: under grid motion
    /// the grid world of [`CellWorld::new`]; under slide motion a robot on a cell
    /// moves from the cell's centre by one step of `rollout` (its speed, response
    /// and sliding along the walls) to the cell nearest to where it ends. That is an
    /// approximation of continuous motion (a robot is rounded to its cell every
    /// step), good enough to plan with when the plan is checked against the robots
    /// as they really are.
    pub fn of_rollout(rollout: &Rollout<'_, D>, directions: &[[f64; D]]) -> Self {
        if rollout.motion == Motion::Grid {
            return Self::new(rollout.field, directions);
        }
        let model = Some((rollout.speed, rollout.robots));
        Self::build(rollout.field, directions, model, |world, at, m| {
            let p = at.map(|x| x as f64);
            world.cell_at(rollout.step(p, directions[m], 1.0))
        })
    }

    /// The cells of `field`, their moves under `next_of(world, cell coords, move)`
    /// (`None`: the robot stays), the target cells and the step counts into them.
    fn build(
        field: &Field<D>,
        directions: &[[f64; D]],
        model: Option<(f64, RobotModel)>,
        next_of: impl Fn(&Self, [isize; D], usize) -> Option<u32> + Sync,
    ) -> Self {
        let layout = field.grid().layout().clone();
        let mut cell_of = vec![NONE; layout.len];
        let mut coords = Vec::new();
        for i in layout.interior() {
            let c = layout.coords(i);
            if field.is_reachable(c) {
                cell_of[i] = coords.len() as u32;
                coords.push(c);
            }
        }
        let in_target: Vec<bool> = coords
            .iter()
            .map(|c| field.has_arrived(c.map(|x| x as f64)))
            .collect();
        let mut world = Self {
            layout,
            cell_of,
            coords,
            directions: directions.to_vec(),
            next: Vec::new(),
            to_target: Vec::new(),
            in_target,
            key: (field.target().position, field.target().radius),
            back_start: Vec::new(),
            back: Vec::new(),
            model,
            lattice: None,
        };
        let moves = directions.len();
        let next: Vec<u32> = (0..world.cells() * moves)
            .into_par_iter()
            .with_min_len(1024)
            .map(|i| {
                let c = (i / moves) as u32;
                next_of(&world, world.coords[c as usize], i % moves).unwrap_or(c)
            })
            .collect();
        world.next = next;
        world.finish();
        world
    }

    /// The backward adjacency and the step counts into the target, once `next` and
    /// `in_target` are set.
    fn finish(&mut self) {
        self.index_back();
        let sources: Vec<u32> = (0..self.cells() as u32)
            .filter(|&c| self.in_target[c as usize])
            .collect();
        self.to_target = self.steps_to(&sources);
    }

    /// The automaton of a lattice maze's *cells* under slide motion (see
    /// [`crate::lattice`]): one state per free cell connected to the target, one move
    /// per axis direction (+x, +y, …, −x, −y, …) made of exactly one pitch of motion,
    /// `pitch / speed` steps, which takes every robot of a cell that lies within the
    /// cells' spans to the neighbouring cell through an open passage, or leaves it in
    /// its own cell against a wall. A node belongs to its cell or to the cell before
    /// the wall it lies in ([`Lattice::cell_of_node`]); a cell is in the target when
    /// all its nodes are.
    ///
    /// `None` unless the motion is slide, the robots respond along the field with one
    /// speed and never stick, a pitch is a whole number of steps, and some cell lies
    /// wholly in the target: the cells are then not an exact model.
    pub fn of_lattice(rollout: &Rollout<'_, D>, lattice: &Lattice<D>) -> Option<Self> {
        let ideal = RobotModel::default();
        let r = rollout.robots;
        if rollout.motion != Motion::Slide
            || r.response != ideal.response
            || r.speed_cv != 0.0
            || r.stick_wall != 0.0
            || r.stick_anywhere != 0.0
        {
            return None;
        }
        let steps = lattice.pitch as f64 / rollout.speed;
        if !(steps >= 1.0 && (steps - steps.round()).abs() < 1e-9) {
            return None;
        }
        let field = rollout.field;
        let layout = field.grid().layout().clone();
        let index_of = |q: [usize; D]| {
            let mut i = 0;
            let mut stride = 1;
            for k in 0..D {
                i += q[k] * stride;
                stride *= lattice.cells[k];
            }
            i
        };
        let total: usize = lattice.cells.iter().product();
        // Lattice cell → cell of this world, for the cells whose first node is reachable.
        let mut cell_of_lattice = vec![NONE; total];
        let mut coords = Vec::new();
        let mut starts = Vec::new();
        for i in 0..total {
            let mut q = [0; D];
            let mut rest = i;
            for k in 0..D {
                q[k] = rest % lattice.cells[k];
                rest /= lattice.cells[k];
            }
            let start = lattice.cell_start(q);
            if field.is_reachable(start.map(|x| x as isize)) {
                cell_of_lattice[i] = coords.len() as u32;
                let centre = start.map(|x| (x + (lattice.corridor - 1) / 2) as isize);
                coords.push(centre);
                starts.push(q);
            }
        }
        let mut cell_of = vec![NONE; layout.len];
        let mut in_target = vec![true; coords.len()];
        for i in layout.interior() {
            let c = layout.coords(i);
            if !field.is_reachable(c) {
                continue;
            }
            let Some(q) = lattice.cell_of_node(c.map(|x| x as usize)) else {
                continue;
            };
            let cell = cell_of_lattice[index_of(q)];
            if cell == NONE {
                continue;
            }
            cell_of[i] = cell;
            if !field.has_arrived(c.map(|x| x as f64)) {
                in_target[cell as usize] = false;
            }
        }
        if !in_target.contains(&true) {
            return None;
        }
        let directions: Vec<[f64; D]> = (0..2 * D)
            .map(|m| {
                let mut u = [0.0; D];
                u[m % D] = if m < D { 1.0 } else { -1.0 };
                u
            })
            .collect();
        let free = field.grid().free_padded();
        let mut next = Vec::with_capacity(coords.len() * directions.len());
        for q in &starts {
            let here = cell_of_lattice[index_of(*q)];
            for m in 0..directions.len() {
                let k = m % D;
                let forward = m < D;
                let mut to = *q;
                let open = if forward {
                    to[k] += 1;
                    // The passage's first node, just past the cell's span.
                    let mut p = lattice.cell_start(*q);
                    p[k] += lattice.corridor;
                    to[k] < lattice.cells[k] && free[layout.index(p)]
                } else if q[k] > 0 {
                    to[k] -= 1;
                    let mut p = lattice.cell_start(to);
                    p[k] += lattice.corridor;
                    free[layout.index(p)]
                } else {
                    false
                };
                let target = if open {
                    cell_of_lattice[index_of(to)]
                } else {
                    NONE
                };
                next.push(if target == NONE { here } else { target });
            }
        }
        let mut world = Self {
            layout,
            cell_of,
            coords,
            directions,
            next,
            to_target: Vec::new(),
            in_target,
            key: (field.target().position, field.target().radius),
            back_start: Vec::new(),
            back: Vec::new(),
            model: Some((rollout.speed, rollout.robots)),
            lattice: Some((*lattice, steps.round() as usize)),
        };
        world.finish();
        Some(world)
    }

    /// This world without the cells more than `limit` moves from the target: a move
    /// into one of them leaves a robot where it is. The step counts of the cells
    /// kept are unchanged (a shortest way home only passes cells nearer home).
    pub fn within(&self, limit: u32) -> Self {
        let moves = self.moves();
        let mut renumber = vec![NONE; self.cells()];
        let mut coords = Vec::new();
        for c in 0..self.cells() {
            if self.to_target[c] <= limit {
                renumber[c] = coords.len() as u32;
                coords.push(self.coords[c]);
            }
        }
        let kept: Vec<usize> = (0..self.cells()).filter(|&c| renumber[c] != NONE).collect();
        let next = kept
            .iter()
            .flat_map(|&c| {
                let renumber = &renumber;
                (0..moves).map(move |m| {
                    let n = renumber[self.next[c * moves + m] as usize];
                    if n == NONE { renumber[c] } else { n }
                })
            })
            .collect();
        let mut world = Self {
            layout: self.layout.clone(),
            cell_of: self
                .cell_of
                .iter()
                .map(|&c| {
                    if c == NONE {
                        NONE
                    } else {
                        renumber[c as usize]
                    }
                })
                .collect(),
            coords,
            directions: self.directions.clone(),
            next,
            to_target: Vec::new(),
            in_target: kept.iter().map(|&c| self.in_target[c]).collect(),
            key: self.key,
            back_start: Vec::new(),
            back: Vec::new(),
            model: self.model,
            lattice: self.lattice,
        };
        world.finish();
        world
    }

    /// The lattice and the steps per move of a world of lattice cells
    /// ([`CellWorld::of_lattice`]).
    pub fn lattice(&self) -> Option<&(Lattice<D>, usize)> {
        self.lattice.as_ref()
    }

    /// Steps of motion that make one move: 1, or `pitch / speed` for the cells of a
    /// lattice maze.
    pub fn steps_per_move(&self) -> usize {
        self.lattice.map_or(1, |(_, s)| s)
    }

    /// The cell at integer coordinates `n`, if any.
    fn cell_of_coords(&self, n: [isize; D]) -> Option<u32> {
        if !self.layout.contains(n) {
            return None;
        }
        let c = self.cell_of[self.layout.index_signed(n)];
        (c != NONE).then_some(c)
    }

    /// Fill the backward adjacency from `next` (each predecessor once per cell).
    fn index_back(&mut self) {
        let moves = self.moves();
        let n = self.cells();
        let mut count = vec![0u32; n + 1];
        let preds = |c: usize| {
            let row = &self.next[c * moves..(c + 1) * moves];
            (0..moves).filter(move |&m| row[m] != c as u32 && !row[..m].contains(&row[m]))
        };
        for c in 0..n {
            for m in preds(c) {
                count[self.next[c * moves + m] as usize + 1] += 1;
            }
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut back = vec![0u32; count[n] as usize];
        for c in 0..n {
            for m in preds(c) {
                let d = self.next[c * moves + m] as usize;
                back[fill[d] as usize] = c as u32;
                fill[d] += 1;
            }
        }
        self.back_start = count;
        self.back = back;
    }

    /// Whether the moves are exact: lattice steps (the grid world) or the cell moves of
    /// a lattice maze, not rounded slide steps.
    pub fn is_lattice(&self) -> bool {
        self.model.is_none() || self.lattice.is_some()
    }

    /// Whether this world is the one [`CellWorld::of_rollout`] makes for `rollout`
    /// and `directions` (same map, target, motion, speed and response).
    pub fn serves_rollout(&self, rollout: &Rollout<'_, D>, directions: &[[f64; D]]) -> bool {
        let model = (rollout.motion == Motion::Slide).then_some((rollout.speed, rollout.robots));
        self.serves(rollout.field)
            && self.model == model
            && self.directions == directions
            && self.lattice.is_none()
    }

    /// Whether this world is the one [`CellWorld::of_lattice`] makes for `rollout`.
    pub fn serves_lattice(&self, rollout: &Rollout<'_, D>) -> bool {
        self.lattice.is_some()
            && self.serves(rollout.field)
            && self.model == Some((rollout.speed, rollout.robots))
    }

    /// Whether this world was built for `field`'s target.
    pub fn serves(&self, field: &Field<D>) -> bool {
        self.key == (field.target().position, field.target().radius)
            && self.layout.shape == field.grid().layout().shape
    }

    /// Number of cells.
    pub fn cells(&self) -> usize {
        self.coords.len()
    }

    /// Number of moves (letters).
    pub fn moves(&self) -> usize {
        self.directions.len()
    }

    /// The actuator direction of move `m`.
    pub fn direction(&self, m: usize) -> [f64; D] {
        self.directions[m]
    }

    /// The coordinates of cell `c`.
    pub fn coords(&self, c: u32) -> [isize; D] {
        self.coords[c as usize]
    }

    /// Where a robot on cell `c` ends under move `m`.
    #[inline]
    pub fn next(&self, c: u32, m: usize) -> u32 {
        self.next[c as usize * self.directions.len() + m]
    }

    /// Steps from cell `c` into the target (0 inside it).
    #[inline]
    pub fn to_target(&self, c: u32) -> u32 {
        self.to_target[c as usize]
    }

    /// Whether cell `c` is inside the target.
    #[inline]
    pub fn in_target(&self, c: u32) -> bool {
        self.in_target[c as usize]
    }

    /// The cell of a position (its nearest node), if it is a cell of this world.
    pub fn cell_at(&self, p: [f64; D]) -> Option<u32> {
        let mut c = [0isize; D];
        for k in 0..D {
            if !p[k].is_finite() {
                return None;
            }
            c[k] = p[k].round() as isize;
        }
        self.cell_of_coords(c)
    }

    /// The occupied cells of `positions` (positions off the world are left out).
    pub fn occupied(&self, positions: impl IntoIterator<Item = [f64; D]>) -> Occupied {
        let mut pairs: Vec<(u32, u32)> = positions
            .into_iter()
            .filter_map(|p| self.cell_at(p))
            .map(|c| (c, 1))
            .collect();
        Occupied::from_pairs(&mut pairs)
    }

    /// The occupied cells after move `m`.
    pub fn step(&self, occ: &Occupied, m: usize) -> Occupied {
        let mut pairs: Vec<(u32, u32)> = occ
            .cells
            .iter()
            .zip(&occ.counts)
            .map(|(&c, &n)| (self.next(c, m), n))
            .collect();
        Occupied::from_pairs(&mut pairs)
    }

    /// Whether every occupied cell is inside the target.
    pub fn all_in(&self, occ: &Occupied) -> bool {
        occ.cells.iter().all(|&c| self.in_target(c))
    }

    /// The largest step count to the target over the occupied cells: the lower bound
    /// on the steps still needed to have every robot inside the target.
    pub fn lower_bound(&self, occ: &Occupied) -> u32 {
        occ.cells
            .iter()
            .map(|&c| self.to_target(c))
            .max()
            .unwrap_or(0)
    }

    /// Steps from every cell to the nearest of `sources` (breadth-first over the
    /// moves, backwards); [`NONE`] where none can be reached.
    pub fn steps_to(&self, sources: &[u32]) -> Vec<u32> {
        let mut dist = vec![NONE; self.cells()];
        let mut queue = VecDeque::with_capacity(self.cells());
        for &s in sources {
            if dist[s as usize] == NONE {
                dist[s as usize] = 0;
                queue.push_back(s);
            }
        }
        while let Some(d) = queue.pop_front() {
            let next = dist[d as usize] + 1;
            let (from, to) = (self.back_start[d as usize], self.back_start[d as usize + 1]);
            for &c in &self.back[from as usize..to as usize] {
                if dist[c as usize] == NONE {
                    dist[c as usize] = next;
                    queue.push_back(c);
                }
            }
        }
        dist
    }

    /// A move that takes a robot on `c` one step closer under the step counts `dist`
    /// (the first such move), or `None` when `c` is at a source or cut off.
    pub fn downhill(&self, c: u32, dist: &[u32]) -> Option<usize> {
        let here = dist[c as usize];
        if here == 0 || here == NONE {
            return None;
        }
        (0..self.moves()).find(|&m| dist[self.next(c, m) as usize] == here - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FieldParams, FieldSolver, Grid2, Pde, Target};

    fn world(rows: &[&str], target: [f64; 2], radius: f64) -> CellWorld<2> {
        let free: Vec<bool> = rows
            .iter()
            .flat_map(|r| r.chars().map(|c| c != '#'))
            .collect();
        let g = Grid2::new([rows[0].len(), rows.len()], &free).unwrap();
        let params = FieldParams {
            pde: Pde::Harmonic,
            ..FieldParams::default()
        };
        let field = FieldSolver::new(g, params)
            .unwrap()
            .solve(&Target {
                position: target,
                radius,
            })
            .unwrap();
        CellWorld::new(&field, &crate::steer::evenly_spaced(8))
    }

    /// A generated maze's field and its lattice (pitch 10: corridors of 8, walls of 2).
    fn maze_field() -> (Field<2>, Lattice<2>) {
        let field = crate::maps::maze(160, 5, 8, 0.1).unwrap().default_field();
        let lattice = *field.grid().lattice().expect("a maze is a lattice");
        (field, lattice)
    }

    fn slide(field: &Field<2>, speed: f64) -> Rollout<'_, 2> {
        Rollout {
            field,
            motion: Motion::Slide,
            speed,
            robots: RobotModel::default(),
            arrival: super::super::Arrival::Continue,
        }
    }

    #[test]
    fn a_lattice_cell_move_is_exact_under_slide_motion() {
        let (field, lattice) = maze_field();
        let roll = slide(&field, 2.0);
        let w = CellWorld::of_lattice(&roll, &lattice).expect("an exact world");
        assert_eq!((w.moves(), w.steps_per_move()), (4, 5));
        let c = lattice.corridor as f64;
        // Robots all over a cell's span (which is [−0.5, c − 0.5) around its first
        // node) but half a pixel from its faces, where the cell moves are exact; the
        // planners keep robots off the faces (see `steer::gather`), where a move
        // along the face can be caught by the rounded corner at the wall's end.
        let offsets = [0.0, 1.5, c / 2.0 - 0.5, c - 2.54, c - 1.0];
        let mut moved = 0;
        for cell in 0..w.cells() as u32 {
            let q = lattice
                .cell_of_node(w.coords(cell).map(|x| x as usize))
                .unwrap();
            let s = lattice.cell_start(q).map(|x| x as f64);
            for m in 0..w.moves() {
                let want = w.next(cell, m);
                moved += usize::from(want != cell);
                for &ox in &offsets {
                    for &oy in &offsets {
                        let mut p = [s[0] + ox, s[1] + oy];
                        assert_eq!(w.cell_at(p), Some(cell));
                        for _ in 0..w.steps_per_move() {
                            p = roll.step(p, w.direction(m), 1.0);
                        }
                        assert_eq!(
                            w.cell_at(p),
                            Some(want),
                            "cell {cell} move {m} from offset ({ox}, {oy})"
                        );
                    }
                }
            }
        }
        assert!(
            moved > w.cells(),
            "the cells are joined: {moved} moves change cell"
        );
        // The target's cell is in the target, and every cell can get there.
        let t = w.cell_at(field.target().position).unwrap();
        assert!(w.in_target(t));
        assert!((0..w.cells() as u32).all(|c| w.to_target(c) != NONE));
    }

    #[test]
    fn a_world_within_a_limit_keeps_the_step_counts() {
        let (field, lattice) = maze_field();
        let w = CellWorld::of_lattice(&slide(&field, 2.0), &lattice).unwrap();
        let far = (0..w.cells() as u32).map(|c| w.to_target(c)).max().unwrap();
        let limit = far / 2;
        let near = w.within(limit);
        assert!(near.cells() < w.cells() && near.cells() > 1);
        for c in 0..w.cells() as u32 {
            let p = w.coords(c).map(|x| x as f64);
            match near.cell_at(p) {
                Some(n) => {
                    assert!(w.to_target(c) <= limit);
                    assert_eq!(near.to_target(n), w.to_target(c));
                    for m in 0..w.moves() {
                        // A move stays in the world, or is refused.
                        let to = near.next(n, m);
                        let full = w.next(c, m);
                        if w.to_target(full) <= limit {
                            assert_eq!(near.coords(to), w.coords(full));
                        } else {
                            assert_eq!(to, n);
                        }
                    }
                }
                None => assert!(w.to_target(c) > limit),
            }
        }
    }

    #[test]
    fn a_lattice_world_needs_exact_motion() {
        let (field, lattice) = maze_field();
        assert!(
            CellWorld::of_lattice(&slide(&field, 3.0), &lattice).is_none(),
            "10 px is not 3 px steps"
        );
        assert!(CellWorld::of_lattice(&slide(&field, 10.0), &lattice).is_some());
        let mut roll = slide(&field, 2.0);
        roll.robots.speed_cv = 0.1;
        assert!(CellWorld::of_lattice(&roll, &lattice).is_none());
        roll = slide(&field, 2.0);
        roll.motion = Motion::Grid;
        assert!(CellWorld::of_lattice(&roll, &lattice).is_none());
    }

    #[test]
    fn step_counts_are_king_move_distances() {
        let w = world(&["......", "......", "......"], [0.0, 0.0], 0.0);
        let c = w.cell_at([5.0, 2.0]).unwrap();
        assert_eq!(w.to_target(c), 5);
        assert_eq!(w.to_target(w.cell_at([2.0, 2.0]).unwrap()), 2);
        // A wall makes the way longer: (3,0) → (3,1) → (2,2) → (1,1) → (0,0).
        let w = world(&["..#...", "..#...", "......"], [0.0, 0.0], 0.0);
        assert_eq!(w.to_target(w.cell_at([3.0, 0.0]).unwrap()), 4);
    }

    #[test]
    fn robots_on_one_cell_merge_and_stay_merged() {
        let w = world(&["....", "....", "...."], [0.0, 0.0], 0.0);
        let occ = w.occupied([[0.0, 0.0], [1.0, 0.0], [3.0, 2.0]]);
        assert_eq!(occ.len(), 3);
        // Left: (1,0) joins (0,0), which is blocked by the map edge.
        let left = (0..w.moves()).find(|&m| w.direction(m)[0] < -0.9).unwrap();
        let after = w.step(&occ, left);
        assert_eq!(after.len(), 2);
        assert_eq!(after.counts.iter().sum::<u32>(), 3);
        let mut s = after.clone();
        for m in 0..w.moves() {
            s = w.step(&s, m);
            assert!(s.len() <= 2);
        }
        assert_eq!(w.lower_bound(&occ), 3);
        assert!(!w.all_in(&occ));
        assert!(w.all_in(&w.occupied([[0.0, 0.0]])));
    }

    /// Shortest sequence leaving robots on `a` and `b` in the target, by a forward
    /// breadth-first search over pairs (the reference for the backward table).
    fn pair_forward(w: &CellWorld<2>, a: u32, b: u32) -> Option<u32> {
        let mut seen = std::collections::HashSet::from([(a, b)]);
        let mut queue = VecDeque::from([((a, b), 0u32)]);
        while let Some(((x, y), d)) = queue.pop_front() {
            if w.in_target(x) && w.in_target(y) {
                return Some(d);
            }
            for m in 0..w.moves() {
                let n = (w.next(x, m), w.next(y, m));
                if seen.insert(n) {
                    queue.push_back((n, d + 1));
                }
            }
        }
        None
    }

    #[test]
    fn the_pair_bound_counts_the_moves_two_robots_share() {
        // A one-row corridor, target in the middle: robots at both ends must first be
        // pressed together at one end (12 moves), then walked 6 cells home.
        let w = world(&["............."], [6.0, 0.0], 0.0);
        let pairs = PairSteps::new(&w, 1 << 20).unwrap();
        let (l, r) = (
            w.cell_at([0.0, 0.0]).unwrap(),
            w.cell_at([12.0, 0.0]).unwrap(),
        );
        assert_eq!(pairs.get(l, r), Some(18));
        let occ = w.occupied([[0.0, 0.0], [12.0, 0.0], [5.0, 0.0]]);
        assert_eq!(w.lower_bound(&occ), 6);
        assert_eq!(pairs.bound(&occ), Some(18));
        // A cell with itself is the single robot's count.
        for c in 0..w.cells() as u32 {
            assert_eq!(pairs.get(c, c), Some(w.to_target(c)));
        }
        assert!(PairSteps::new(&w, 10).is_none(), "a size limit is kept");
    }

    #[test]
    fn the_pair_table_equals_a_forward_search_for_every_pair() {
        let w = world(
            &["..#.....", "..#..#..", ".....#..", "###.##..", "........"],
            [7.0, 4.0],
            1.0,
        );
        let pairs = PairSteps::new(&w, 1 << 20).unwrap();
        for a in 0..w.cells() as u32 {
            for b in 0..w.cells() as u32 {
                assert_eq!(pairs.get(a, b), pair_forward(&w, a, b), "cells {a}, {b}");
                assert!(pairs.get(a, b).unwrap() >= w.to_target(a).max(w.to_target(b)));
            }
        }
    }

    #[test]
    fn downhill_moves_shorten_the_way_by_one() {
        let w = world(&["..#...", "..#...", "......"], [0.0, 0.0], 0.0);
        let mut c = w.cell_at([5.0, 0.0]).unwrap();
        let mut steps = 0;
        while let Some(m) = w.downhill(c, &w.to_target) {
            let n = w.next(c, m);
            assert_eq!(w.to_target(n) + 1, w.to_target(c));
            c = n;
            steps += 1;
        }
        assert_eq!(steps, 5);
        assert!(w.in_target(c));
        assert_eq!(w.to_target(w.cell_at([5.0, 0.0]).unwrap()), 5);
    }
}
