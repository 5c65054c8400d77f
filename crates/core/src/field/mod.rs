//! The governing field (Section III): φ from the boundary values and the PDE, and its
//! normalised gradient.
//!
//! [`FieldSolver::new`] prepares a map once (boundary rings, multigrid hierarchy);
//! [`FieldSolver::solve`] then computes the field for one target: the intrinsic
//! distance, φ and the directions. Solving again for a moved target reuses the
//! preparation.

mod gradient;
mod params;
mod sample;
mod streamline;

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

pub use params::{Boundary, FieldParams, Pde, SolverKind};
pub use sample::Sampling;
pub use streamline::{StreamlineEnd, reach_fraction, trace};

use crate::distance::geodesic_distance;
use crate::error::CoreError;
use crate::grid::Grid;
use crate::solver::direct::DirectSolver;
use crate::solver::level::{Level, dot};
use crate::solver::multigrid::{Hierarchy, Smoothing};
use crate::solver::stencil::Stencil;
use crate::target::Target;

/// A map prepared for solving fields with one set of [`FieldParams`].
pub struct FieldSolver<const D: usize> {
    grid: Arc<Grid<D>>,
    params: FieldParams,
    stencil: Stencil<D>,
    min_depth: u8,
    hierarchy: Option<Hierarchy<D>>,
    prepare_s: f64,
}

impl<const D: usize> std::fmt::Debug for FieldSolver<D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FieldSolver")
            .field("shape", &self.grid.shape())
            .field("params", &self.params)
            .field("levels", &self.levels())
            .finish()
    }
}

/// Wall-clock seconds of each stage of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Timings {
    /// Map preparation (rings, hierarchy), shared by every solve on the map.
    pub prepare_s: f64,
    /// Intrinsic distance.
    pub distance_s: f64,
    /// Assembling and solving for φ.
    pub solve_s: f64,
    /// Directions from φ.
    pub gradient_s: f64,
}

/// Facts about one solve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldStats {
    /// All nodes of the map.
    pub nodes: usize,
    /// Free nodes.
    pub free_nodes: usize,
    /// Nodes whose φ was solved for.
    pub unknowns: usize,
    /// Nodes with a prescribed φ (boundary rings and target).
    pub fixed_nodes: usize,
    /// Target nodes (φ = 0).
    pub target_nodes: usize,
    /// Free nodes not connected to the target (φ, δ and direction undefined).
    pub unreachable_nodes: usize,
    /// Relative residual ‖b − A x‖₂ / ‖b‖₂ of the solution.
    pub residual: f64,
    /// Iterations of the iterative solver (0 for a direct solve).
    pub iterations: usize,
    /// Solver used: "multigrid" or "direct".
    pub solver: &'static str,
    /// Grid levels of the multigrid hierarchy (1 for a direct solve).
    pub levels: usize,
    /// The relative residual the iterative solver aimed at.
    pub tolerance: f64,
    /// Whether it was reached (a direct solve always counts as reached). A solve
    /// that stops at the iteration limit between the tolerance and 10⁻⁶ is kept, but
    /// callers should say so; beyond 10⁻⁶ it is an error.
    pub converged: bool,
    /// Stage timings.
    pub timings: Timings,
}

impl<const D: usize> FieldSolver<D> {
    /// Prepare `grid` for fields with `params`.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] for bad parameters, [`CoreError::SolverFailed`]
    /// if the coarsest multigrid level cannot be factorised.
    ///
    /// # Performance
    /// Linear in nodes: about 25 ms for a 1024² map with the harmonic operator and
    /// 45 ms with the biharmonic one on two idle cores (`swarmsteer bench`).
    pub fn new(grid: impl Into<Arc<Grid<D>>>, params: FieldParams) -> Result<Self, CoreError> {
        params.validate()?;
        let t0 = Instant::now();
        let grid: Arc<Grid<D>> = grid.into();
        // The distance pass's table of open moves, once per map.
        grid.open_moves();
        let (stencil, min_depth, smoothing) = match params.pde {
            Pde::Harmonic => (
                Stencil::laplacian(),
                2,
                Smoothing {
                    degree: 1,
                    ratio: 4.0,
                    cycles: 1,
                    warm_cycles: 1,
                },
            ),
            Pde::Biharmonic => (
                Stencil::biharmonic(),
                3,
                Smoothing {
                    degree: 1,
                    ratio: 4.0,
                    cycles: 2,
                    warm_cycles: 1,
                },
            ),
        };
        let hierarchy = match params.solver {
            SolverKind::Direct => None,
            SolverKind::Multigrid => {
                let mask: Vec<bool> = grid
                    .depth_padded()
                    .iter()
                    .map(|&d| d >= min_depth)
                    .collect();
                // On a worker thread of the pool, as in `solve`.
                rayon::scope(|_| {
                    let fine = Level::constant(grid.layout().clone(), mask, &stencil);
                    Hierarchy::build(&fine, smoothing)
                })?
            }
        };
        Ok(Self {
            grid,
            params,
            stencil,
            min_depth,
            hierarchy,
            prepare_s: t0.elapsed().as_secs_f64(),
        })
    }

    /// The map.
    pub fn grid(&self) -> &Arc<Grid<D>> {
        &self.grid
    }

    /// The parameters.
    pub fn params(&self) -> &FieldParams {
        &self.params
    }

    /// Levels of the multigrid hierarchy (1 when solving directly).
    pub fn levels(&self) -> usize {
        self.hierarchy.as_ref().map_or(1, |h| h.levels())
    }

    /// Unknowns on the coarsest multigrid level (0 when solving directly).
    pub fn coarsest_unknowns(&self) -> usize {
        self.hierarchy.as_ref().map_or(0, |h| h.coarsest_unknowns())
    }

    /// Compute the governing field for `target`.
    ///
    /// # Errors
    /// Target errors ([`CoreError::TargetOutside`], [`CoreError::TargetInObstacle`],
    /// a bad radius) and [`CoreError::SolverFailed`].
    pub fn solve(&self, target: &Target<D>) -> Result<Field<D>, CoreError> {
        // Run on a worker thread of the pool: the many short parallel loops of the
        // solver then fork and join without waking the pool from outside each time.
        rayon::scope(|_| self.solve_here(target, None, self.params.effective_tolerance()))
    }

    /// Compute the governing field for a moved `target`, warm-started from
    /// `previous` (a field of this map, e.g. of the target before it moved): the
    /// interactive path of the live viewer and `swarmsteer control`.
    ///
    /// The iterative solver starts from `previous`'s φ, shifted by the change of the
    /// boundary values (δ_new − δ_old with [`Boundary::Distance`]), and stops at
    /// [`FieldParams::retarget_tolerance`] (default 1e-6, looser than
    /// [`FieldSolver::solve`]'s; set it equal to `tolerance` for full accuracy). A
    /// `previous` of another map is ignored (a cold start). The direct solver solves
    /// exactly, as in [`FieldSolver::solve`].
    ///
    /// # Errors
    /// As [`FieldSolver::solve`].
    ///
    /// # Performance
    /// On a 512² map on two idle cores (distance and directions included): about
    /// 21 ms harmonic (5 iterations; 7 ms of it the distance pass) and 50 ms
    /// biharmonic (16 V-cycles), against 35 ms and 130 ms for a full solve.
    pub fn retarget(&self, previous: &Field<D>, target: &Target<D>) -> Result<Field<D>, CoreError> {
        let warm = (previous.phi.len() == self.grid.layout().len
            && previous.grid.shape() == self.grid.shape())
        .then_some(previous);
        let tol = self.params.effective_retarget_tolerance();
        rayon::scope(|_| self.solve_here(target, warm, tol))
    }

    fn solve_here(
        &self,
        target: &Target<D>,
        warm: Option<&Field<D>>,
        tol: f64,
    ) -> Result<Field<D>, CoreError> {
        let grid = &*self.grid;
        let layout = grid.layout();
        let t0 = Instant::now();
        let target_nodes = target.nodes(grid)?;
        let dist = geodesic_distance(grid, &target_nodes);
        let t1 = Instant::now();

        let mut is_target = vec![false; layout.len];
        for &i in &target_nodes {
            is_target[i] = true;
        }
        let depth = grid.depth_padded();
        let boundary_value = |i: usize| match self.params.boundary {
            Boundary::Distance => dist[i],
            Boundary::Constant => 1.0,
        };
        // The unknowns, and the prescribed values on reachable nodes that are not
        // unknowns (δ is finite only on reachable interior nodes, never in the
        // padding), in one parallel pass.
        let (mask, fixed): (Vec<bool>, Vec<f64>) = (0..layout.len)
            .into_par_iter()
            .map(|i| {
                let reachable = dist[i].is_finite();
                let unknown = depth[i] >= self.min_depth && reachable && !is_target[i];
                let value = match (reachable && !unknown, is_target[i]) {
                    (true, true) => 0.0,
                    (true, false) => boundary_value(i),
                    (false, _) => 0.0,
                };
                (unknown, value)
            })
            .unzip();
        let reachable_nodes = dist.par_iter().filter(|d| d.is_finite()).count();
        // Initial guess: δ (or the constant), or the previous φ moved by the change of
        // the boundary values where the previous field had one.
        let x0 = |i: usize| match warm {
            Some(w) if w.phi[i].is_finite() && w.distance[i].is_finite() => {
                match self.params.boundary {
                    Boundary::Distance => w.phi[i] + (dist[i] - w.distance[i]),
                    Boundary::Constant => w.phi[i],
                }
            }
            _ => boundary_value(i),
        };
        // φ where reachable, NaN elsewhere.
        let unreachable = |i: usize| !dist[i].is_finite();
        let solved = self.solve_masked(mask, &fixed, x0, tol, warm.is_some(), unreachable)?;
        let phi = solved.phi;
        let t2 = Instant::now();
        let guard = self.params.geodesic_guard_deg.map(f64::to_radians);
        let direction = gradient::directions(layout, &phi, &dist, &is_target, guard);
        let t3 = Instant::now();
        let stats = FieldStats {
            nodes: grid.nodes(),
            free_nodes: grid.free_nodes(),
            unknowns: solved.unknowns,
            // Every unknown is reachable.
            fixed_nodes: reachable_nodes - solved.unknowns,
            target_nodes: target_nodes.len(),
            unreachable_nodes: grid.free_nodes() - reachable_nodes,
            residual: solved.residual,
            iterations: solved.iterations,
            solver: solved.solver,
            levels: solved.levels,
            tolerance: tol,
            converged: solved.converged,
            timings: Timings {
                prepare_s: self.prepare_s,
                distance_s: (t1 - t0).as_secs_f64(),
                solve_s: (t2 - t1).as_secs_f64(),
                gradient_s: (t3 - t2).as_secs_f64(),
            },
        };
        Ok(Field {
            grid: self.grid.clone(),
            target: *target,
            is_target,
            phi,
            distance: dist,
            direction,
            stats,
        })
    }

    /// Solve the field's PDE with arbitrary Dirichlet values: every free node of
    /// depth 1 (harmonic) or depth ≤ 2 (biharmonic) takes `boundary(node)`, and φ is
    /// solved for on all deeper free nodes. Returns φ as a row-major array (NaN on
    /// obstacles) with the solve's report. This is the building block of
    /// [`FieldSolver::solve`]; it also lets users impose boundary values of their own.
    ///
    /// # Errors
    /// [`CoreError::SolverFailed`].
    pub fn solve_dirichlet(
        &self,
        boundary: impl Fn([isize; D]) -> f64,
    ) -> Result<(Vec<f64>, SolveReport), CoreError> {
        let layout = self.grid.layout();
        let depth = self.grid.depth_padded();
        let mask: Vec<bool> = depth.iter().map(|&d| d >= self.min_depth).collect();
        let mut fixed = vec![0.0; layout.len];
        for i in layout.interior() {
            if depth[i] > 0 && !mask[i] {
                fixed[i] = boundary(layout.coords(i));
            }
        }
        let free = self.grid.free_padded();
        let tol = self.params.effective_tolerance();
        let solved = self.solve_masked(mask, &fixed, |_| 0.0, tol, false, |i| !free[i])?;
        Ok((layout.unpad_array(&solved.phi), solved.report()))
    }

    /// Solve for the nodes in `mask` (a subset of the prepared unknowns) with the
    /// prescribed values `fixed` elsewhere, starting from `x0` on the unknowns (a
    /// warm start when `warm`); φ is NaN where `nan(node)`.
    fn solve_masked(
        &self,
        mask: Vec<bool>,
        fixed: &[f64],
        x0: impl Fn(usize) -> f64 + Sync,
        tol: f64,
        warm: bool,
        nan: impl Fn(usize) -> bool + Sync,
    ) -> Result<Solved, CoreError> {
        let layout = self.grid.layout();
        let fine = Level::constant(layout.clone(), mask, &self.stencil);
        // b = −A·fixed, and the initial guess, in one pass after the product.
        let mut b = vec![0.0; layout.len];
        fine.apply(fixed, None, &mut b);
        let mut x = vec![0.0; layout.len];
        x.par_iter_mut()
            .zip(b.par_iter_mut())
            .enumerate()
            .for_each(|(i, (x, b))| {
                *b = -*b;
                if fine.mask[i] {
                    *x = x0(i);
                }
            });
        let (iterations, solver, levels, converged, residual) = match &self.hierarchy {
            Some(h) => {
                // `pcg` reports the true residual of `x`.
                let c = h.pcg(&fine, &b, &mut x, tol, self.params.max_iterations, warm);
                if c.residual.is_nan() || c.residual > tol.max(1e-6) {
                    return Err(CoreError::SolverFailed {
                        solver: "multigrid",
                        reason: format!(
                            "no convergence after {} iterations (relative residual {:.3e}); try the direct solver",
                            c.iterations, c.residual
                        ),
                    });
                }
                (
                    c.iterations,
                    "multigrid",
                    h.levels(),
                    c.residual <= tol,
                    c.residual,
                )
            }
            None => {
                DirectSolver::new(&fine)?.solve(&b, &mut x);
                let mut r = vec![0.0; layout.len];
                fine.apply(&x, Some(&b), &mut r);
                let bnorm = dot(&b, &b).sqrt();
                let rnorm = dot(&r, &r).sqrt();
                let residual = if bnorm > 0.0 { rnorm / bnorm } else { rnorm };
                (0, "direct", 1, true, residual)
            }
        };
        let phi = (0..layout.len)
            .into_par_iter()
            .map(|i| match (nan(i), fine.mask[i]) {
                (true, _) => f64::NAN,
                (false, true) => x[i],
                (false, false) => fixed[i],
            })
            .collect();
        Ok(Solved {
            phi,
            unknowns: fine.unknowns,
            residual,
            iterations,
            solver,
            levels,
            converged,
        })
    }
}

/// The linear solve behind a field.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SolveReport {
    /// Unknowns solved for.
    pub unknowns: usize,
    /// Relative residual ‖b − A x‖₂ / ‖b‖₂.
    pub residual: f64,
    /// Iterations (0 for a direct solve).
    pub iterations: usize,
    /// "multigrid" or "direct".
    pub solver: &'static str,
    /// Grid levels used.
    pub levels: usize,
}

struct Solved {
    phi: Vec<f64>,
    unknowns: usize,
    residual: f64,
    iterations: usize,
    solver: &'static str,
    levels: usize,
    converged: bool,
}

impl Solved {
    fn report(&self) -> SolveReport {
        SolveReport {
            unknowns: self.unknowns,
            residual: self.residual,
            iterations: self.iterations,
            solver: self.solver,
            levels: self.levels,
        }
    }
}

/// The governing field of one map and target.
#[derive(Debug, Clone)]
pub struct Field<const D: usize> {
    grid: Arc<Grid<D>>,
    target: Target<D>,
    is_target: Vec<bool>,
    phi: Vec<f64>,
    distance: Vec<f64>,
    direction: Vec<[f64; D]>,
    stats: FieldStats,
}

impl<const D: usize> Field<D> {
    /// The map.
    pub fn grid(&self) -> &Arc<Grid<D>> {
        &self.grid
    }

    /// The target.
    pub fn target(&self) -> &Target<D> {
        &self.target
    }

    /// Facts about the solve.
    pub fn stats(&self) -> &FieldStats {
        &self.stats
    }

    fn node(&self, c: [isize; D]) -> Option<usize> {
        self.grid
            .layout()
            .contains(c)
            .then(|| self.grid.layout().index_signed(c))
    }

    /// φ at node `c` (NaN on obstacles and unreachable nodes, `None` outside the map).
    pub fn phi_at(&self, c: [isize; D]) -> Option<f64> {
        self.node(c).map(|i| self.phi[i])
    }

    /// δ at node `c` (+∞ on obstacles and unreachable nodes, `None` outside the map).
    pub fn distance_at(&self, c: [isize; D]) -> Option<f64> {
        self.node(c).map(|i| self.distance[i])
    }

    /// Direction at node `c` (unit vector; zero on target nodes; NaN on obstacles
    /// and unreachable nodes; `None` outside the map).
    pub fn direction_at(&self, c: [isize; D]) -> Option<[f64; D]> {
        self.node(c).map(|i| self.direction[i])
    }

    /// Whether node `c` belongs to the target.
    pub fn is_target_node(&self, c: [isize; D]) -> bool {
        self.node(c).is_some_and(|i| self.is_target[i])
    }

    /// Whether node `c` is free and connected to the target.
    pub fn is_reachable(&self, c: [isize; D]) -> bool {
        self.node(c).is_some_and(|i| self.distance[i].is_finite())
    }

    /// Whether the point `p` has arrived: its nearest node is a target node, or it
    /// lies within the target radius of the target position.
    #[inline]
    pub fn has_arrived(&self, p: [f64; D]) -> bool {
        let d2: f64 = (0..D)
            .map(|k| (p[k] - self.target.position[k]).powi(2))
            .sum();
        let r = self.target.radius;
        if d2 <= r * r {
            return true;
        }
        // Every target node lies within max(r, ½√D) of the target position, and a point
        // is within ½√D of its nearest node: farther away, no node test is needed.
        let half_diagonal = 0.5 * (D as f64).sqrt();
        let reach = r.max(half_diagonal) + half_diagonal;
        d2 <= reach * reach
            && self
                .grid
                .nearest_node(p)
                .is_some_and(|c| self.is_target_node(c))
    }

    /// φ in the grid's padded storage ([`Grid::layout`](crate::Grid::layout)), to be
    /// read without a copy; interior nodes as in [`phi_array`](Self::phi_array).
    pub fn padded_phi(&self) -> &[f64] {
        &self.phi
    }

    /// The directions in the grid's padded storage, as [`padded_phi`](Self::padded_phi).
    pub fn padded_direction(&self) -> &[[f64; D]] {
        &self.direction
    }

    /// φ as a row-major array of the map (NaN on obstacles and unreachable nodes).
    pub fn phi_array(&self) -> Vec<f64> {
        self.grid.layout().unpad_array(&self.phi)
    }

    /// δ as a row-major array (NaN on obstacles and unreachable nodes).
    pub fn distance_array(&self) -> Vec<f64> {
        self.grid
            .layout()
            .unpad_array(&self.distance)
            .into_iter()
            .map(|d| if d.is_finite() { d } else { f64::NAN })
            .collect()
    }

    /// Directions as a row-major array of `D`-vectors.
    pub fn direction_array(&self) -> Vec<[f64; D]> {
        self.grid.layout().unpad_array(&self.direction)
    }
}
