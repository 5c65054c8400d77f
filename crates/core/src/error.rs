//! The core library's error type.

use thiserror::Error;

/// Everything that can go wrong in the core library. Each message names the value,
/// the node or the parameter at fault.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum CoreError {
    /// The map has no nodes at all.
    #[error("the map is empty ({width}×{height} nodes)")]
    EmptyMap {
        /// Extent along x.
        width: usize,
        /// Extent along y (1 for a 1-D map).
        height: usize,
    },
    /// The mask's length does not match the shape.
    #[error("the map mask has {got} cells but its shape {shape:?} needs {expected}")]
    MaskSize {
        /// Shape given.
        shape: Vec<usize>,
        /// Cells given.
        got: usize,
        /// Cells expected.
        expected: usize,
    },
    /// Every node is an obstacle.
    #[error("the map has no free space: every one of its {nodes} nodes is an obstacle")]
    NoFreeSpace {
        /// Number of nodes.
        nodes: usize,
    },
    /// The target lies outside the map.
    #[error(
        "the target {position:?} lies outside the map (shape {shape:?}; valid coordinates are 0 ≤ x ≤ width−1, 0 ≤ y ≤ height−1)"
    )]
    TargetOutside {
        /// Target position.
        position: Vec<f64>,
        /// Map shape.
        shape: Vec<usize>,
    },
    /// The target's node is an obstacle.
    #[error("the target {position:?} is inside an obstacle (node {node:?} is not free space)")]
    TargetInObstacle {
        /// Target position.
        position: Vec<f64>,
        /// The obstacle node nearest the target.
        node: Vec<usize>,
    },
    /// A numeric parameter is NaN, infinite or out of its range.
    #[error("invalid parameter `{name}` = {value}: {reason}")]
    InvalidParameter {
        /// Parameter name as written in configs and on the command line.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What is allowed.
        reason: &'static str,
    },
    /// No policy has this name.
    #[error("unknown policy '{name}' (known: {})", crate::steer::PolicySpec::NAMES.join(", "))]
    UnknownPolicy {
        /// The name given.
        name: String,
    },
    /// A robot starts outside the free space.
    #[error(
        "robot {index} at ({x}, {y}) is not in free space (inside an obstacle or outside the map)"
    )]
    RobotInObstacle {
        /// Robot index (0-based, in the order given).
        index: usize,
        /// x.
        x: f64,
        /// y (0 in 1-D).
        y: f64,
    },
    /// There are no robots.
    #[error("the swarm has no robots")]
    NoRobots,
    /// Where the robots start cannot be used (see [`Spawn`](crate::sim::Spawn)).
    #[error("{key}: {reason}")]
    InvalidSpawn {
        /// What is wrong, relative to the spawn: `points`, `points[3]`, `regions[1]`,
        /// `count`, or empty for the spawn as a whole.
        key: String,
        /// Why.
        reason: String,
    },
    /// A spawn region has no free position connected to the target.
    #[error("spawn region {index} {region:?} holds no free position connected to the target")]
    EmptyRegion {
        /// Region index.
        index: usize,
        /// The region [x0, y0, x1, y1].
        region: Vec<f64>,
    },
    /// No robot-model preset has this name.
    #[error("unknown preset '{name}' (known: {known})")]
    UnknownPreset {
        /// The name given.
        name: String,
        /// The known names.
        known: String,
    },
    /// A field command is beyond what the rig can produce.
    #[error(
        "step {step} (t = {t_s} s): coil axis {axis}: {quantity} {value:.4} {unit} exceeds the limit {limit} {unit}"
    )]
    ActuatorLimit {
        /// Step of the plan (0-based).
        step: usize,
        /// Time stamp, seconds.
        t_s: f64,
        /// Coil axis, `x`, `y` or `z`.
        axis: char,
        /// `field` or `current`.
        quantity: &'static str,
        /// The commanded value (signed).
        value: f64,
        /// The limit (magnitude).
        limit: f64,
        /// `mT` or `A`.
        unit: &'static str,
    },
    /// The actuator configuration cannot be used.
    #[error("actuator: {0}")]
    Actuator(String),
    /// An observation given to the closed-loop controller cannot be used.
    #[error("observation: {0}")]
    Observation(String),
    /// A request would need more memory than the limit allows.
    #[error(
        "{what} needs about {} of memory, more than the limit of {}",
        human_bytes(*needed),
        human_bytes(*limit)
    )]
    TooLarge {
        /// What was asked for, with its size ("a 20000×20000 map", ...).
        what: String,
        /// Estimated bytes.
        needed: u64,
        /// The limit, bytes.
        limit: u64,
    },
    /// A linear solver failed.
    #[error("the {solver} solver failed: {reason}")]
    SolverFailed {
        /// Which solver.
        solver: &'static str,
        /// Why.
        reason: String,
    },
}

/// Check that `value` is finite and ≥ 0.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, CoreError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(CoreError::InvalidParameter {
            name,
            value,
            reason: "must be a finite number ≥ 0",
        })
    }
}

/// Check that `value` is finite and > 0.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, CoreError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(CoreError::InvalidParameter {
            name,
            value,
            reason: "must be a finite number > 0",
        })
    }
}

/// `bytes` as "1.5 GB" (powers of 1000) for messages.
pub fn human_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= 1e9 {
        format!("{:.1} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.1} MB", b / 1e6)
    } else {
        format!("{:.1} kB", b / 1e3)
    }
}

/// The default memory limit of [`check_memory`]'s callers: 8 GB.
pub const DEFAULT_MEMORY_LIMIT: u64 = 8_000_000_000;

/// Refuse a request estimated at `needed` bytes when it exceeds `limit`.
///
/// # Errors
/// [`CoreError::TooLarge`] naming `what`, the estimate and the limit.
pub fn check_memory(
    what: impl FnOnce() -> String,
    needed: u64,
    limit: u64,
) -> Result<(), CoreError> {
    if needed > limit {
        Err(CoreError::TooLarge {
            what: what(),
            needed,
            limit,
        })
    } else {
        Ok(())
    }
}
