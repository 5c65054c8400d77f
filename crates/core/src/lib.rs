//! # swarmsteer-core
//!
//! Computation for steering a swarm of micro-robots with one global actuating field,
//! after *Steering Micro-Robotic Swarm by Dynamic Actuating Fields* (Sections III–IV).
//! No I/O, images or command line here: those live in `swarmsteer-io` and the
//! `swarmsteer` binary.
//!
//! The principal types:
//! * [`Grid`] — the free space Ω of a map on a regular `D`-dimensional grid, with its
//!   boundary rings;
//! * [`Target`] — the target node or disk;
//! * [`distance::geodesic_distance`] — the intrinsic distance δ (Eq. 5);
//! * [`FieldSolver`] — a map prepared once for fields with [`FieldParams`]
//!   (harmonic Eq. 1/3 or biharmonic Eq. 2; distance Eq. 5 or constant Eq. 4
//!   boundary), solving for one [`Target`] at a time;
//! * [`Field`] — φ, δ and the governing directions f = −∇φ/‖∇φ‖ (Eq. 7), sampled
//!   anywhere with [`Sampling`] (Eq. 6).
//!
//! ```
//! use swarmsteer_core::{FieldParams, FieldSolver, Grid2, Pde, Target};
//!
//! // A 40×20 room with a wall in the middle, open at the bottom.
//! let (w, h) = (40, 20);
//! let free: Vec<bool> = (0..w * h).map(|i| !(i % w == 20 && i / w < 14)).collect();
//! let grid = Grid2::new([w, h], &free).unwrap();
//! let solver = FieldSolver::new(grid, FieldParams { pde: Pde::Biharmonic, ..Default::default() }).unwrap();
//! let field = solver.solve(&Target::point([35.0, 5.0])).unwrap();
//! // A robot left of the wall is sent down, towards the opening.
//! let f = field.direction_at([10, 5]).unwrap();
//! assert!(f[1] > 0.5, "{f:?}");
//! assert!(field.stats().residual < 1e-8);
//! ```

pub mod actuation;
pub mod control;
pub mod distance;
pub mod error;
pub mod field;
pub mod grid;
pub mod lattice;
pub mod layout;
pub mod maps;
pub mod motion;
pub mod sim;
pub mod solver;
pub mod steer;
pub mod target;

pub use error::CoreError;
pub use field::{
    Boundary, Field, FieldParams, FieldSolver, FieldStats, Pde, Sampling, SolverKind, Timings,
};
pub use grid::{Grid, Grid2};
pub use target::Target;
