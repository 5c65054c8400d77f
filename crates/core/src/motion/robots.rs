//! Robots that are not ideal: how they respond to the field, how fast each one is, and
//! how they get lost.
//!
//! The ideal robot of the paper moves by exactly `speed` along the common direction.
//! A [`RobotModel`] adds what a real rig shows:
//! * **response** — [`Response::Force`] (along the field, the default) or
//!   [`Response::Offset`] (at a fixed angle to it in the image plane, as rolling robots
//!   do);
//! * **speed spread** — each robot's speed is `speed` times a factor drawn once per run
//!   from a log-normal distribution with mean 1 and the given coefficient of variation
//!   (always positive, so no robot runs backwards);
//! * **stiction** — in a step where a robot touches a wall (a wall stops part of its
//!   move: it is pressed against it, not just passing by) it sticks for good with
//!   probability `stick_wall`; in any other step with `stick_anywhere`.
//!
//! Brownian motion is the simulation's `noise` (σ per axis per step).
//! Every random draw is keyed by (seed, step, robot), so runs are identical with any
//! number of threads.

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, non_negative};

/// How a robot moves under a field direction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase", tag = "kind", deny_unknown_fields)]
pub enum Response {
    /// Along the field (magnetic gradient pulling, the paper's rig).
    #[default]
    Force,
    /// At a fixed angle to the field in the image plane (x right, y down: a positive
    /// angle turns from +x towards +y), e.g. robots rolling under a rotating field.
    Offset {
        /// The angle, degrees.
        angle_deg: f64,
    },
}

/// A robot model: the `[robots]` section of a scenario. `Default`: the paper's ideal
/// robot (force response, equal speeds, no stiction).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct RobotModel {
    /// Response to the field.
    pub response: Response,
    /// Coefficient of variation (σ/mean) of the per-robot speed factor, ≥ 0.
    pub speed_cv: f64,
    /// Probability that a robot sticks for good in a step where it touches a wall,
    /// in [0, 1].
    pub stick_wall: f64,
    /// Probability that a robot sticks for good in any other step, in [0, 1].
    pub stick_anywhere: f64,
}

/// A named parameter set: robot model and Brownian σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Preset {
    /// Name, as used on the command line and in scenario files.
    pub name: &'static str,
    /// What it models.
    pub description: &'static str,
    /// The robot model.
    pub robots: RobotModel,
    /// Brownian σ per axis per step, pixels.
    pub noise: f64,
}

/// The presets, by name.
///
/// `paper-rig` reproduces the reaching rates of the paper's experiments (Section V)
/// with the paper's `mean-shift` policy: about 76 % of the robots in the serpentine
/// channel and over 90 % in the branch-shaped channel (100 trials on the `channel` and
/// `branch` example scenarios: 75.3 % and 92.0 %). Losses come from robots sticking to
/// the substrate and, in the long channel, from the slowest robots not arriving in
/// time. It was found by a grid search over `speed_cv`, `stick_wall` and
/// `stick_anywhere` with the Brownian σ held at 0.2 px/step (30 trials per point on
/// both scenarios, minimising the squared distance to 76 % and 91 %; the best point
/// confirmed with 100 trials), with robots sliding along the walls as smooth surfaces:
/// sticking alone loses about twice as many robots in the channel as in the branch
/// (the channel takes twice as long), but the paper lost three times as many; the
/// speed spread supplies the rest, because in the long channel the slow robots fall
/// behind the swarm. (Fitted on the pixel staircase, which slows robots at every
/// inclined wall, the same rates needed a 31.5 % speed spread, 7.5e-5 and 3e-5.)
pub const PRESETS: [Preset; 2] = [
    Preset {
        name: "ideal",
        description: "the paper's ideal robots: force response, equal speeds, no losses",
        robots: RobotModel {
            response: Response::Force,
            speed_cv: 0.0,
            stick_wall: 0.0,
            stick_anywhere: 0.0,
        },
        noise: 0.0,
    },
    Preset {
        name: "paper-rig",
        description: "the paper's Helmholtz rig: speeds spread by 20 %, Brownian σ \
                      0.2 px/step, particles sticking to the substrate (9e-5 per step \
                      pressed against a wall, 2e-4 elsewhere)",
        robots: RobotModel {
            response: Response::Force,
            speed_cv: 0.2,
            stick_wall: 9e-5,
            stick_anywhere: 2e-4,
        },
        noise: 0.2,
    },
];

impl Preset {
    /// The preset called `name`.
    ///
    /// # Errors
    /// [`CoreError::UnknownPreset`] listing the known names.
    pub fn named(name: &str) -> Result<Preset, CoreError> {
        PRESETS
            .iter()
            .find(|p| p.name == name)
            .copied()
            .ok_or_else(|| CoreError::UnknownPreset {
                name: name.to_string(),
                known: PRESETS.map(|p| p.name).join(", "),
            })
    }
}

impl RobotModel {
    /// Check every parameter.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] naming the parameter.
    pub fn validate(&self) -> Result<(), CoreError> {
        non_negative("robots.speed_cv", self.speed_cv)?;
        probability("robots.stick_wall", self.stick_wall)?;
        probability("robots.stick_anywhere", self.stick_anywhere)?;
        if let Response::Offset { angle_deg } = self.response {
            if !angle_deg.is_finite() {
                return Err(CoreError::InvalidParameter {
                    name: "robots.response.angle_deg",
                    value: angle_deg,
                    reason: "must be finite",
                });
            }
        }
        Ok(())
    }

    /// Whether any robot can get stuck.
    pub fn sticks(&self) -> bool {
        self.stick_wall > 0.0 || self.stick_anywhere > 0.0
    }

    /// The direction robots move in under the unit field direction `u`.
    pub fn respond<const D: usize>(&self, u: [f64; D]) -> [f64; D] {
        match self.response {
            Response::Force => u,
            Response::Offset { angle_deg } if D >= 2 => {
                let (s, c) = angle_deg.to_radians().sin_cos();
                let mut v = u;
                v[0] = c * u[0] - s * u[1];
                v[1] = s * u[0] + c * u[1];
                v
            }
            Response::Offset { .. } => u,
        }
    }

    /// The field direction to command so that robots move along `v`: the inverse of
    /// [`RobotModel::respond`].
    pub fn command_for<const D: usize>(&self, v: [f64; D]) -> [f64; D] {
        match self.response {
            Response::Offset { angle_deg } if D >= 2 => Self {
                response: Response::Offset {
                    angle_deg: -angle_deg,
                },
                ..*self
            }
            .respond(v),
            _ => v,
        }
    }

    /// The speed factor of robot `i` for a run with `seed` (mean 1, coefficient of
    /// variation `speed_cv`, log-normal; exactly 1 when `speed_cv` is 0).
    pub fn speed_factor(&self, seed: u64, i: usize) -> f64 {
        if self.speed_cv == 0.0 {
            return 1.0;
        }
        let s2 = (1.0 + self.speed_cv * self.speed_cv).ln();
        let z = super::random::normal_pair(&mut super::random::robot_rng(seed, i)).0;
        (s2.sqrt() * z - 0.5 * s2).exp()
    }
}

fn probability(name: &'static str, v: f64) -> Result<(), CoreError> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(CoreError::InvalidParameter {
            name,
            value: v,
            reason: "must be a probability in [0, 1]",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offset_turns_towards_plus_y() {
        let m = RobotModel {
            response: Response::Offset { angle_deg: 90.0 },
            ..RobotModel::default()
        };
        let v = m.respond([1.0, 0.0]);
        assert!(v[0].abs() < 1e-12 && (v[1] - 1.0).abs() < 1e-12, "{v:?}");
        assert_eq!(RobotModel::default().respond([0.6, 0.8]), [0.6, 0.8]);
    }

    #[test]
    fn speed_factors_have_the_requested_spread() {
        let m = RobotModel {
            speed_cv: 0.3,
            ..RobotModel::default()
        };
        let f: Vec<f64> = (0..20_000).map(|i| m.speed_factor(7, i)).collect();
        let mean = f.iter().sum::<f64>() / f.len() as f64;
        let sd = (f.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / f.len() as f64).sqrt();
        assert!((mean - 1.0).abs() < 0.01, "mean {mean}");
        assert!((sd - 0.3).abs() < 0.01, "sd {sd}");
        assert!(f.iter().all(|&x| x > 0.0));
        assert_eq!(m.speed_factor(7, 3), m.speed_factor(7, 3));
        assert_ne!(m.speed_factor(7, 3), m.speed_factor(8, 3));
        assert_eq!(RobotModel::default().speed_factor(7, 3), 1.0);
    }

    #[test]
    fn bad_parameters_are_named() {
        let m = RobotModel {
            stick_wall: 1.5,
            ..RobotModel::default()
        };
        assert!(m.validate().unwrap_err().to_string().contains("stick_wall"));
        let m = RobotModel {
            speed_cv: f64::NAN,
            ..RobotModel::default()
        };
        assert!(m.validate().unwrap_err().to_string().contains("speed_cv"));
        assert!(Preset::named("paper-rig").is_ok());
        let e = Preset::named("lab").unwrap_err().to_string();
        assert!(e.contains("paper-rig") && e.contains("lab"), "{e}");
    }
}
