//! How robots move: the physics shared by the simulation and every planner.
//!
//! This layer sits below steering and simulation: a planner that predicts the swarm
//! and the simulation that moves it call the same [`Rollout`], so a plan is scored
//! with exactly the motion and robot model it will meet.
//!
//! Two motion models ([`Motion`]):
//! * [`Motion::Slide`] — continuous positions; a robot moves by `speed` (times its
//!   speed factor) along its response to the common direction and slides along walls,
//!   never entering an obstacle pixel nor crossing one between two steps ([`slide`]);
//! * [`Motion::Grid`] — the grid world of the gathering literature: positions are
//!   integer cells; each step every robot moves by the commanded unit step, one of
//!   the 8 king moves (or 4 with a 4-direction actuator), if the destination cell is
//!   free, and otherwise stays where it is ([`grid_move`]). There is no sliding; a
//!   diagonal step may pass between two diagonally touching wall cells; robots never
//!   interact, so two robots on one cell stay together for good.
//!
//! [`RobotModel`] says how real robots differ from ideal ones (offset response, speed
//! spread, stiction); the deterministic part of it (response, speed factors) is part
//! of every [`Rollout`].

pub mod cells;
mod grid;
pub(crate) mod random;
mod robots;
mod slide;
mod walls;

use serde::{Deserialize, Serialize};

use crate::field::Field;
use crate::grid::Grid;

pub use grid::{grid_move, lattice_step};
pub use random::trial_seed;
pub use robots::{PRESETS, Preset, Response, RobotModel};
pub use slide::{slide, slide_path, slide_with_contact};
pub use walls::WallNormals;

/// The motion model: how a commanded move meets the walls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Motion {
    /// Continuous positions, sliding along walls.
    #[default]
    Slide,
    /// Integer cells, one king move per step, blocked moves stay put.
    Grid,
}

impl Motion {
    /// Name as used on the command line and in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Slide => "slide",
            Self::Grid => "grid",
        }
    }
}

/// What happens at the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Arrival {
    /// An arrived robot stays and is counted for good.
    #[default]
    Absorb,
    /// Robots are not captured: they keep moving and may leave again; the reached
    /// count is the number inside the target at each step.
    Continue,
}

/// One step of robot motion under a common direction: the motion model, the speed and
/// the deterministic part of the robot model.
#[derive(Debug, Clone, Copy)]
pub struct Rollout<'a, const D: usize> {
    /// The map and target.
    pub field: &'a Field<D>,
    /// The motion model.
    pub motion: Motion,
    /// Distance per step (slide motion), pixels.
    pub speed: f64,
    /// The robot model (its response is applied here; stiction and noise are the
    /// simulation's random part).
    pub robots: RobotModel,
    /// Whether a robot that has arrived stays (absorb) or keeps moving (continue).
    pub arrival: Arrival,
}

impl<'a, const D: usize> Rollout<'a, D> {
    /// The map.
    pub fn grid(&self) -> &'a Grid<D> {
        self.field.grid()
    }

    /// The move commanded to a robot with speed factor `factor` under the common
    /// direction `u`, before walls: its response times speed and factor (slide), or
    /// the lattice step nearest to its response (grid).
    pub fn velocity(&self, u: [f64; D], factor: f64) -> [f64; D] {
        let r = self.robots.respond(u);
        match self.motion {
            Motion::Slide => r.map(|x| x * self.speed * factor),
            Motion::Grid => lattice_step(r),
        }
    }

    /// Move from `p` by the commanded move `v`: the new position and whether a wall
    /// stopped (part of) the move.
    pub fn apply(&self, p: [f64; D], v: [f64; D]) -> ([f64; D], bool) {
        match self.motion {
            Motion::Slide => slide_with_contact(self.grid(), p, v),
            Motion::Grid => grid_move(self.grid(), p, v),
        }
    }

    /// One step of one robot under `u`, with no noise.
    pub fn step(&self, p: [f64; D], u: [f64; D], factor: f64) -> [f64; D] {
        self.apply(p, self.velocity(u, factor)).0
    }

    /// Whether a robot at `p` is inside the target.
    pub fn in_target(&self, p: [f64; D]) -> bool {
        self.field.has_arrived(p)
    }

    /// Move every robot not `done` one step under `u` (factors: per robot, or empty
    /// for ideal robots); under absorb a robot that arrives is marked done.
    pub fn advance(&self, qs: &mut [[f64; D]], factors: &[f64], done: &mut [bool], u: [f64; D]) {
        for (i, (q, d)) in qs.iter_mut().zip(done.iter_mut()).enumerate() {
            if *d {
                continue;
            }
            let f = factors.get(i).copied().unwrap_or(1.0);
            *q = self.step(*q, u, f);
            *d = self.arrival == Arrival::Absorb && self.in_target(*q);
        }
    }

    /// Where a robot may start: under grid motion the centre of its nearest cell.
    pub fn settle(&self, p: [f64; D]) -> [f64; D] {
        match self.motion {
            Motion::Slide => p,
            Motion::Grid => match self.grid().nearest_node(p) {
                Some(c) => c.map(|x| x as f64),
                None => p,
            },
        }
    }
}
