//! Steering policies (Section IV): from the robots' desired directions to the one
//! common actuating direction of a time step.
//!
//! Every policy implements [`Policy`] and is chosen by name with [`PolicySpec`]:
//! * `critical` (default) — ours, [`Critical`]: it simulates candidate plans (fixed
//!   directions, or following the desired direction of one of the farthest robots) on
//!   a sample of the swarm with the simulation's own wall sliding and takes the one
//!   that lowers `mean + max` of the remaining geodesic distance fastest per step,
//!   holding it for the horizon it was scored at. When nothing makes progress it
//!   escorts a robot home or first gathers the swarm against walls (also considered
//!   once at the start). 100 % on all three example maps with and without noise;
//! * `relay` — [`Relay`]: for a swarm spread over many branches; it escorts one
//!   robot home at a time, choosing each leader by simulating its whole escort on a
//!   sample of the swarm (robots home and distance gained per step);
//! * `gather`, `mte`, `dsp`, `min-sum` — planners over the occupied cells of the grid
//!   world that gather a dispersed swarm (see [`Gather`]);
//! * `mean-shift` — the paper's method (Eq. 8–11), [`MeanShift`];
//! * `average` — the naive mean of all desired directions, [`Average`];
//! * `farthest` — the desired direction of the robot farthest from the target, [`Farthest`];
//! * `shepherd` (experimental) — mean-shift with the escort rule of [`Escorted`]: after
//!   50 steps without progress, the robot nearest to the target is escorted home on
//!   its own desired direction, then mean-shift resumes;
//! * `lookahead` (experimental) — [`Lookahead`]: it tries a fan of candidate
//!   directions on a sample of the swarm for a short horizon, with the same wall
//!   sliding as the simulation, and takes the one that leaves the least remaining
//!   geodesic distance. Faster than mean-shift on branching and open maps without
//!   noise, slower on long channels and fragile under noise.

mod average;
mod critical;
mod escort;
mod farthest;
mod gather;
mod lookahead;
mod mean_shift;
mod relay;

use serde::{Deserialize, Serialize};

pub use average::Average;
pub use critical::{Critical, CriticalParams};
pub use escort::{EscortParams, Escorted};
pub use farthest::Farthest;
pub use gather::{Dsp, Gather, GatherParams, MinSum, Mte, backward_sequence};
pub use lookahead::{Lookahead, LookaheadParams};
pub use mean_shift::{MeanShift, MeanShiftParams};
pub use relay::{Relay, RelayParams};

use crate::error::CoreError;
use crate::field::Field;
use crate::motion::{Arrival, Motion, RobotModel, Rollout};

/// What a policy knows about one robot taking part in this step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Agent<const D: usize> {
    /// Index of the robot in the swarm.
    pub index: usize,
    /// Position.
    pub position: [f64; D],
    /// Desired direction v_i = f(p_i) (unit vector; zero on the target).
    pub desired: [f64; D],
    /// Remaining intrinsic distance s_i to the target.
    pub remaining: f64,
    /// Intrinsic distance s_i⁰ from the robot's start.
    pub initial: f64,
    /// Whether the robot is in a boundary cell (its nearest node is on ∂Ω).
    pub on_boundary: bool,
}

/// Everything a policy sees at a step.
#[derive(Debug, Clone, Copy)]
pub struct StepContext<'a, const D: usize> {
    /// The governing field.
    pub field: &'a Field<D>,
    /// Robots taking part (not arrived under `absorb`, connected to the target).
    pub agents: &'a [Agent<D>],
    /// Step number, from 0.
    pub step: usize,
    /// The direction chosen at the previous step.
    pub previous: Option<[f64; D]>,
    /// Distance a robot moves per step.
    pub speed: f64,
    /// The directions the actuator can produce (empty: any direction).
    pub allowed: &'a [[f64; D]],
    /// Seed for any randomness of the policy.
    pub seed: u64,
    /// The motion model robots move with.
    pub motion: Motion,
    /// The robot model (response and speed spread are predictable; see
    /// [`StepContext::rollout`]).
    pub robots: RobotModel,
    /// What happens at the target.
    pub arrival: Arrival,
    /// Each robot's speed factor, by robot index (empty: all 1).
    pub factors: &'a [f64],
    /// When the answer is due (a closed loop with a time budget): a policy that
    /// searches should stop by then and answer with the best it has found. `None`
    /// (simulations): take the time the search needs, so runs repeat exactly.
    pub deadline: Option<std::time::Instant>,
}

impl<'a, const D: usize> StepContext<'a, D> {
    /// The motion the robots will meet, for simulating plans: the same [`Rollout`] the
    /// simulation moves them with.
    pub fn rollout(&self) -> Rollout<'a, D> {
        Rollout {
            field: self.field,
            motion: self.motion,
            speed: self.speed,
            robots: self.robots,
            arrival: self.arrival,
        }
    }

    /// Whether the deadline has passed.
    pub fn overdue(&self) -> bool {
        self.deadline
            .is_some_and(|d| std::time::Instant::now() >= d)
    }

    /// The speed factor of robot `index`.
    pub fn factor(&self, index: usize) -> f64 {
        self.factors.get(index).copied().unwrap_or(1.0)
    }
}

/// A steering policy: one common direction per step.
pub trait Policy<const D: usize>: Send {
    /// Name, as used on the command line.
    fn name(&self) -> &'static str;
    /// The common direction for this step (a unit vector, or zero to stay).
    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D];
    /// The swarm is not where the last directions should have taken it (a closed loop
    /// observed otherwise): drop any plan being held and decide afresh next time.
    fn replan(&mut self) {}
    /// The direction of a plan this policy holds at this step, if it needs no fresh
    /// look at the whole swarm (at most one robot's features, through
    /// [`Held::agent`]); `None` (the default) asks for [`Policy::direction`] with every
    /// robot sampled. When it answers, the answer must be what
    /// [`Policy::direction`] would have answered: it only saves sampling the field at
    /// every robot (most of a step's cost with 100,000 robots).
    fn held(&mut self, held: &Held<'_, D>) -> Option<[f64; D]> {
        let _ = held;
        None
    }
}

/// What a policy holding a plan sees at a step (see [`Policy::held`]).
pub struct Held<'a, const D: usize> {
    /// Step number, from 0.
    pub step: usize,
    /// Whether any robot takes part (otherwise the full context is needed).
    pub any_agent: bool,
    /// The robot model.
    pub robots: RobotModel,
    /// The directions the actuator can produce (empty: any direction).
    pub allowed: &'a [[f64; D]],
    /// The features of robot `index`, exactly as in [`StepContext::agents`], if it
    /// takes part in this step.
    pub agent: &'a dyn Fn(usize) -> Option<Agent<D>>,
}

/// A policy chosen by name, with its parameters: the `[policy]` section of a
/// scenario file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "name", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PolicySpec {
    /// The paper's mean-shift.
    MeanShift(#[serde(default)] MeanShiftParams),
    /// Naive average.
    Average,
    /// Farthest robot first.
    Farthest,
    /// Look-ahead over candidate directions (experimental).
    Lookahead(#[serde(default)] LookaheadParams),
    /// Mean-shift with the escort rule (experimental).
    Shepherd(#[serde(default)] EscortParams),
    /// Critical-path steering (default).
    Critical(#[serde(default)] CriticalParams),
    /// Gathering by the pilot method over occupied cells.
    Gather(#[serde(default)] GatherParams),
    /// Move to extremum (reference gathering algorithm).
    Mte,
    /// Dynamic shortest path (reference gathering algorithm).
    Dsp,
    /// Greedy min-sum with MTE merges (reference gathering algorithm).
    MinSum,
    /// Relay escorts for dispersed swarms.
    Relay(#[serde(default)] RelayParams),
}

impl Default for PolicySpec {
    fn default() -> Self {
        Self::Critical(CriticalParams::default())
    }
}

/// `gather`'s first polish in an interactive run, millions of cell moves (see
/// [`PolicySpec::interactive`]).
pub const INTERACTIVE_POLISH: u64 = 250;

/// `gather`'s largest pair table in an interactive run, MB (see
/// [`PolicySpec::interactive`]).
pub const INTERACTIVE_PAIR_MB: usize = 16;

/// `gather`'s backward search width in an interactive run (see
/// [`PolicySpec::interactive`]).
pub const INTERACTIVE_BACKWARD_WIDTH: usize = 32;

impl PolicySpec {
    /// The policies `--policy all` compares under a motion model: the steering
    /// policies under slide motion; the gathering planners, `critical` and the
    /// paper's mean-shift in the grid world. (The gathering planners also steer
    /// sliding robots, re-planning every step, which is slow.)
    pub fn names_for(motion: Motion) -> &'static [&'static str] {
        match motion {
            Motion::Slide => &[
                "critical",
                "relay",
                "shepherd",
                "mean-shift",
                "lookahead",
                "average",
                "farthest",
            ],
            Motion::Grid => &["gather", "critical", "mean-shift", "min-sum", "mte", "dsp"],
        }
    }

    /// The default policy for a motion model: `critical` for slide motion, `gather`
    /// for the grid world.
    pub fn default_for(motion: Motion) -> Self {
        match motion {
            Motion::Slide => Self::Critical(CriticalParams::default()),
            Motion::Grid => Self::Gather(GatherParams::default()),
        }
    }

    /// This policy with its own memory bounded by `bytes`: `gather`'s pair table
    /// ([`GatherParams::pair_table_mb`]) is built only when it fits in both limits
    /// (a caller's overall memory limit, e.g. `--max-memory`). Other policies keep
    /// nothing that large and are returned as they are.
    pub fn within_memory(self, bytes: u64) -> Self {
        match self {
            Self::Gather(mut p) => {
                let mb = usize::try_from(bytes >> 20).unwrap_or(usize::MAX);
                p.pair_table_mb = p.pair_table_mb.min(mb);
                Self::Gather(p)
            }
            other => other,
        }
    }

    /// This policy for a live, interactive run (the browser viewer), where one step
    /// may not take seconds: `gather` polishes its first plan for at most
    /// [`INTERACTIVE_POLISH`] million cell moves in one lineage (about half a second
    /// on two cores instead of 20–60 s) and builds a pair table of at most
    /// [`INTERACTIVE_PAIR_MB`] MB (maps of up to about 4,000 free cells; the full
    /// table takes up to 20 s to build), and searches its first sequence backwards
    /// with [`INTERACTIVE_BACKWARD_WIDTH`] preimages per length, bridging no windows
    /// of it. The plans can be longer; what the viewer
    /// exports says which parameters it ran. Other policies are returned as they are.
    pub fn interactive(self) -> Self {
        match self {
            Self::Gather(mut p) => {
                p.polish_first = p.polish_first.min(INTERACTIVE_POLISH);
                p.polish_lineages = 1;
                p.pair_table_mb = p.pair_table_mb.min(INTERACTIVE_PAIR_MB);
                p.backward_width = p.backward_width.min(INTERACTIVE_BACKWARD_WIDTH);
                p.bridge_width = 0;
                Self::Gather(p)
            }
            other => other,
        }
    }

    /// Names accepted by [`PolicySpec::from_name`].
    pub const NAMES: [&'static str; 11] = [
        "critical",
        "relay",
        "gather",
        "shepherd",
        "mean-shift",
        "lookahead",
        "average",
        "farthest",
        "mte",
        "dsp",
        "min-sum",
    ];

    /// The policy with default parameters for `name`.
    ///
    /// # Errors
    /// [`CoreError::UnknownPolicy`].
    pub fn from_name(name: &str) -> Result<Self, CoreError> {
        Ok(match name {
            "mean-shift" => Self::MeanShift(MeanShiftParams::default()),
            "average" => Self::Average,
            "farthest" => Self::Farthest,
            "lookahead" => Self::Lookahead(LookaheadParams::default()),
            "shepherd" => Self::Shepherd(EscortParams::default()),
            "critical" => Self::Critical(CriticalParams::default()),
            "gather" => Self::Gather(GatherParams::default()),
            "mte" => Self::Mte,
            "dsp" => Self::Dsp,
            "min-sum" => Self::MinSum,
            "relay" => Self::Relay(RelayParams::default()),
            _ => {
                return Err(CoreError::UnknownPolicy {
                    name: name.to_string(),
                });
            }
        })
    }

    /// Name as used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Self::MeanShift(_) => "mean-shift",
            Self::Average => "average",
            Self::Farthest => "farthest",
            Self::Lookahead(_) => "lookahead",
            Self::Shepherd(_) => "shepherd",
            Self::Critical(_) => "critical",
            Self::Gather(_) => "gather",
            Self::Mte => "mte",
            Self::Dsp => "dsp",
            Self::MinSum => "min-sum",
            Self::Relay(_) => "relay",
        }
    }

    /// Build the policy.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] for bad parameters.
    pub fn build<const D: usize>(&self) -> Result<Box<dyn Policy<D>>, CoreError> {
        Ok(match self {
            Self::MeanShift(p) => Box::new(MeanShift::new(p.clone())?),
            Self::Average => Box::new(Average),
            Self::Farthest => Box::new(Farthest),
            Self::Lookahead(p) => Box::new(Lookahead::new(p.clone())?),
            Self::Shepherd(p) => Box::new(Escorted::new(
                Box::new(MeanShift::new(MeanShiftParams::default())?),
                *p,
            )),
            Self::Critical(p) => Box::new(Critical::new(p.clone())?),
            Self::Gather(p) => Box::new(Gather::new(p.clone())?),
            Self::Mte => Mte::new(),
            Self::Dsp => Dsp::new(),
            Self::MinSum => MinSum::new(),
            Self::Relay(p) => Box::new(Relay::new(p.clone())?),
        })
    }
}

/// `v / ‖v‖`, or zero.
pub(crate) fn unit<const D: usize>(v: [f64; D]) -> [f64; D] {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    if n > 1e-12 && n.is_finite() {
        v.map(|x| x / n)
    } else {
        [0.0; D]
    }
}

/// Angle between two unit vectors, radians.
pub(crate) fn angle<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| x * y)
        .sum::<f64>()
        .clamp(-1.0, 1.0)
        .acos()
}

/// The allowed direction closest to `d` (or `d` itself when any is allowed).
pub fn snap<const D: usize>(d: [f64; D], allowed: &[[f64; D]]) -> [f64; D] {
    if allowed.is_empty() || d.iter().all(|&x| x == 0.0) {
        return d;
    }
    *allowed
        .iter()
        .max_by(|a, b| {
            let da: f64 = a.iter().zip(&d).map(|(x, y)| x * y).sum();
            let db: f64 = b.iter().zip(&d).map(|(x, y)| x * y).sum();
            da.total_cmp(&db)
        })
        .expect("non-empty")
}

/// `n` directions spread over the unit sphere of dimension `D`: evenly spaced angles
/// in 2-D; in other dimensions ± each axis plus the `n` planar directions in the
/// first two axes.
pub(crate) fn evenly_spaced_nd<const D: usize>(n: usize) -> Vec<[f64; D]> {
    let mut out = Vec::new();
    if D >= 2 {
        for [c, s] in evenly_spaced(n) {
            let mut v = [0.0; D];
            v[0] = c;
            v[1] = s;
            out.push(v);
        }
    }
    if D != 2 {
        for k in 0..D {
            for sgn in [-1.0, 1.0] {
                let mut v = [0.0; D];
                v[k] = sgn;
                out.push(v);
            }
        }
    }
    out
}

/// The `n` evenly spaced planar directions at angles `k·2π/n` (angle = atan2(uy, ux),
/// x right, y down).
pub fn evenly_spaced(n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / n as f64;
            [a.cos(), a.sin()]
        })
        .collect()
}
