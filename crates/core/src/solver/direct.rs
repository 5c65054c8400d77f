//! Sparse Cholesky (faer) on the unknowns of a level: the reference solver and the
//! coarsest level of the multigrid hierarchy.

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};

use super::level::Level;
use crate::error::CoreError;

/// A factorised level: `A_UU = L Lᵀ` over the level's unknowns.
pub(crate) struct DirectSolver {
    unknowns: Vec<usize>,
    llt: Option<faer::sparse::linalg::solvers::Llt<usize, f64>>,
}

impl DirectSolver {
    /// Assemble and factorise the operator of `level` restricted to its unknowns.
    pub(crate) fn new<const D: usize>(level: &Level<D>) -> Result<Self, CoreError> {
        let unknowns: Vec<usize> = (0..level.mask.len()).filter(|&i| level.mask[i]).collect();
        if unknowns.is_empty() {
            return Ok(Self {
                unknowns,
                llt: None,
            });
        }
        let mut number = vec![u32::MAX; level.mask.len()];
        for (u, &i) in unknowns.iter().enumerate() {
            number[i] = u as u32;
        }
        let mut triplets = Vec::with_capacity(unknowns.len() * level.stencil_len());
        for (u, &i) in unknowns.iter().enumerate() {
            level.for_each_entry(i, |j, c| {
                let v = number[j];
                if v != u32::MAX && c != 0.0 {
                    triplets.push(Triplet::new(u, v as usize, c));
                }
            });
        }
        let n = unknowns.len();
        let a =
            SparseColMat::<usize, f64>::try_new_from_triplets(n, n, &triplets).map_err(|e| {
                CoreError::SolverFailed {
                    solver: "direct",
                    reason: format!("cannot assemble the sparse matrix: {e:?}"),
                }
            })?;
        let llt = a
            .sp_cholesky(faer::Side::Lower)
            .map_err(|e| CoreError::SolverFailed {
                solver: "direct",
                reason: format!("sparse Cholesky factorisation failed: {e:?}"),
            })?;
        Ok(Self {
            unknowns,
            llt: Some(llt),
        })
    }

    /// Number of unknowns.
    pub(crate) fn len(&self) -> usize {
        self.unknowns.len()
    }

    /// Solve `A x = b` (padded vectors; `x` is written on the unknowns only).
    pub(crate) fn solve(&self, b: &[f64], x: &mut [f64]) {
        let Some(llt) = &self.llt else { return };
        let mut rhs = faer::Mat::<f64>::from_fn(self.unknowns.len(), 1, |u, _| b[self.unknowns[u]]);
        llt.solve_in_place(rhs.as_mut());
        for (u, &i) in self.unknowns.iter().enumerate() {
            x[i] = rhs[(u, 0)];
        }
    }
}
