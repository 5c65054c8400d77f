//! Linear solvers for the field equations: geometric multigrid-preconditioned CG
//! (fast) and sparse Cholesky (reference).

pub(crate) mod direct;
pub(crate) mod level;
pub(crate) mod multigrid;
pub(crate) mod simd;
pub mod stencil;
