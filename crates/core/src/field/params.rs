//! Parameters of the governing field.

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, positive};

/// Default of [`FieldParams::retarget_tolerance`].
const RETARGET_TOLERANCE: f64 = 1e-6;

/// Which partial differential equation φ satisfies in the interior of Ω.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Pde {
    /// Δφ = 0 (Eq. 1), discretised with the 5-point stencil (`L x = 0`). Boundary
    /// values on ∂Ω only.
    Harmonic,
    /// Δ²φ = 0 (Eq. 2/3), discretised as `L² x = 0` (13-point stencil). Its two
    /// boundary conditions are imposed as values on the two outermost rings of Ω:
    /// ∂Ω and the ring of free nodes next to it both take the boundary value, which
    /// fixes φ and (to first order) its normal derivative, like a clamped plate. The
    /// paper's default.
    #[default]
    Biharmonic,
}

/// The Dirichlet values on the boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Boundary {
    /// φ = δ(p, q_t), the intrinsic distance to the target (Eq. 5, Fig. 4b).
    #[default]
    Distance,
    /// φ = 1 on ∂Ω (Eq. 4, Fig. 4a): pushes robots to the medial axis.
    Constant,
}

/// Which linear solver computes φ.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// Multigrid-preconditioned conjugate gradients (linear in nodes).
    #[default]
    Multigrid,
    /// Sparse Cholesky (faer): exact to rounding, slow and memory-hungry on big maps.
    Direct,
}

/// Everything that defines the governing field of a map, besides the target.
/// `Default` is the paper's field: biharmonic, distance boundary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FieldParams {
    /// Interior equation.
    pub pde: Pde,
    /// Boundary values.
    pub boundary: Boundary,
    /// Linear solver.
    pub solver: SolverKind,
    /// Relative residual ‖b − A x‖ / ‖b‖ at which the iterative solver stops
    /// (0 < tolerance < 1; [`FieldStats::converged`](crate::FieldStats) says whether
    /// it was reached).
    /// `None` (default) picks the value at which φ agrees with the exact discrete
    /// solution to about 1e-8 relative: 1e-9 for the harmonic, 1e-10 for the
    /// biharmonic operator (whose conditioning is the square of the harmonic one's).
    pub tolerance: Option<f64>,
    /// Relative residual at which a re-solve for a moved target
    /// ([`FieldSolver::retarget`](crate::FieldSolver::retarget): the live viewer's and
    /// `swarmsteer control`'s new-target path) stops, warm-started from the previous
    /// field (0 < tolerance < 1). `None` (default) picks 1e-6 for both operators (or
    /// [`FieldParams::tolerance`] if that is looser): the directions then agree with
    /// the full-accuracy field to 1e-4 rad on average and to a few 1e-3 rad at the
    /// worst node of the test maps (tested: below 2e-2 and 5e-4 mean; up to 2e-2 at a
    /// few nodes near stagnation points of a 512² map), in a third to two thirds of
    /// the iterations. Set it to the value of [`FieldParams::tolerance`] for re-solves
    /// as exact as a first solve.
    /// [`FieldSolver::solve`](crate::FieldSolver::solve) (and so every file output) never uses it.
    pub retarget_tolerance: Option<f64>,
    /// Iteration limit of the iterative solver.
    pub max_iterations: usize,
    /// Remedy for the harmonic field's dead ends (not in the paper; `None` keeps the
    /// paper's field): the largest angle, in degrees, allowed between the governing
    /// direction and the geodesic descent direction −∇δ. A direction beyond it is
    /// rotated towards −∇δ until the angle is exactly this value, so that δ decreases
    /// along every streamline and none can stop at a wall. 0 gives the pure geodesic
    /// direction; 90 only removes directions that climb δ.
    pub geodesic_guard_deg: Option<f64>,
}

impl Default for FieldParams {
    fn default() -> Self {
        Self {
            pde: Pde::default(),
            boundary: Boundary::default(),
            solver: SolverKind::default(),
            tolerance: None,
            retarget_tolerance: None,
            max_iterations: 400,
            geodesic_guard_deg: None,
        }
    }
}

impl FieldParams {
    /// The solver tolerance in force (see [`FieldParams::tolerance`]).
    pub fn effective_tolerance(&self) -> f64 {
        self.tolerance.unwrap_or(match self.pde {
            Pde::Harmonic => 1e-9,
            Pde::Biharmonic => 1e-10,
        })
    }

    /// The re-solve tolerance in force (see [`FieldParams::retarget_tolerance`]): the
    /// value set, else 1e-6 (or [`FieldParams::effective_tolerance`] if that is looser).
    pub fn effective_retarget_tolerance(&self) -> f64 {
        self.retarget_tolerance
            .unwrap_or(RETARGET_TOLERANCE.max(self.effective_tolerance()))
    }

    /// Bytes the field of a map with `pixels` pixels needs with these parameters
    /// (map, grid rings, solver hierarchy, φ, δ, directions, picture), for refusing a
    /// map before it is decoded. Peak memory on an all-free 1024² map was 213 B per
    /// pixel (biharmonic, multigrid), 190 B (harmonic) and 910 B (harmonic, direct);
    /// these are rounded up, and the biharmonic direct solve, whose factor fills in
    /// more, is taken as three times the harmonic one.
    pub fn estimated_bytes(&self, pixels: u64) -> u64 {
        let per_pixel = match (self.solver, self.pde) {
            (SolverKind::Multigrid, _) => 250,
            (SolverKind::Direct, Pde::Harmonic) => 1_000,
            (SolverKind::Direct, Pde::Biharmonic) => 3_000,
        };
        pixels.saturating_mul(per_pixel)
    }

    /// Check every numeric parameter.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] naming the first bad parameter.
    pub fn validate(&self) -> Result<(), CoreError> {
        if let Some(t) = self.tolerance {
            positive("tolerance", t)?;
            if t >= 1.0 {
                return Err(CoreError::InvalidParameter {
                    name: "tolerance",
                    value: t,
                    reason: "a relative residual must be below 1 (at 1 the solver does nothing)",
                });
            }
        }
        if let Some(t) = self.retarget_tolerance {
            positive("retarget_tolerance", t)?;
            if t >= 1.0 {
                return Err(CoreError::InvalidParameter {
                    name: "retarget_tolerance",
                    value: t,
                    reason: "a relative residual must be below 1 (at 1 the solver does nothing)",
                });
            }
        }
        if self.max_iterations == 0 {
            return Err(CoreError::InvalidParameter {
                name: "max_iterations",
                value: 0.0,
                reason: "must be at least 1",
            });
        }
        if let Some(g) = self.geodesic_guard_deg {
            if !(g.is_finite() && (0.0..=90.0).contains(&g)) {
                return Err(CoreError::InvalidParameter {
                    name: "geodesic_guard_deg",
                    value: g,
                    reason: "must be an angle in degrees between 0 and 90",
                });
            }
        }
        Ok(())
    }
}
