//! An episode: a swarm moved one common direction at a time from outside (see
//! [`Episode`]).

use std::sync::Arc;

use super::{Arrival, Motion, RobotState, SimParams, Swarm, advance};
use crate::error::{CoreError, non_negative};
use crate::field::Field;
use crate::steer::snap;

/// The progress of an episode after a step (or at its start).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Steps taken.
    pub steps: usize,
    /// The reward of the last step (0 at the start); see [`Episode`].
    pub reward: f64,
    /// Fraction of the robots taking part that are inside the target now.
    pub in_target: f64,
    /// `S`: the sum of the remaining intrinsic distances, pixels.
    pub sum_remaining: f64,
    /// `M`: the largest remaining intrinsic distance, pixels.
    pub max_remaining: f64,
    /// Whether the swarm has gathered (see [`Episode`]).
    pub done: bool,
}

/// An episode: a swarm moved one common direction at a time by an outside agent (a
/// learning loop, a person at a viewer), with the measures of its progress.
///
/// The step is the simulation's own ([`advance`]), started as every run starts
/// ([`Swarm::start`]). After each step the episode measures, over the robots taking
/// part (connected to the target), the sum `S` and the maximum `M` of their remaining
/// intrinsic distances (0 for an absorbed robot; a stuck robot keeps its distance),
/// and the fraction inside the target. Its reward is the drop of both, normalised by
/// their values `S₀`, `M₀` at the start (at least one pixel), minus a time penalty:
///
/// `reward = (S_prev − S) / S₀ + (M_prev − M) / M₀ − time_penalty`
///
/// so an episode that gathers every robot earns about 2 minus the penalties, whatever
/// the map's size. It is done when every robot has arrived (absorb; robots stuck for
/// good count as done) or every robot is inside the target at once (continue).
#[derive(Debug, Clone)]
pub struct Episode<const D: usize> {
    field: Arc<Field<D>>,
    params: SimParams,
    allowed: Vec<[f64; D]>,
    swarm: Swarm<D>,
    time_penalty: f64,
    sum0: f64,
    max0: f64,
    last: Progress,
    last_direction: Option<[f64; D]>,
}

impl<const D: usize> Episode<D> {
    /// Start an episode with robots at `positions` (robots not connected to the target
    /// are left out and not measured).
    ///
    /// # Errors
    /// Bad `params`, a negative or non-finite `time_penalty`, no robots, or a robot
    /// outside free space.
    pub fn new(
        field: Arc<Field<D>>,
        positions: Vec<[f64; D]>,
        params: SimParams,
        time_penalty: f64,
    ) -> Result<Self, CoreError> {
        params.validate()?;
        non_negative("time_penalty", time_penalty)?;
        let mut swarm = Swarm::new(&field, positions)?;
        swarm.start(&field, &params);
        let mut e = Self {
            allowed: params.allowed(),
            field,
            params,
            swarm,
            time_penalty,
            sum0: 1.0,
            max0: 1.0,
            last: Progress {
                steps: 0,
                reward: 0.0,
                in_target: 0.0,
                sum_remaining: 0.0,
                max_remaining: 0.0,
                done: false,
            },
            last_direction: None,
        };
        e.last = e.measure(0, 0.0);
        e.sum0 = e.last.sum_remaining.max(1.0);
        e.max0 = e.last.max_remaining.max(1.0);
        Ok(e)
    }

    /// Move the swarm one step under the common direction `u`: normalised to a unit
    /// vector (zero, or anything not finite, holds) and snapped to the nearest allowed
    /// direction when the actuator is limited.
    pub fn step(&mut self, u: [f64; D]) -> Progress {
        let norm = u.iter().map(|x| x * x).sum::<f64>().sqrt();
        let u = if norm > 0.0 && norm.is_finite() {
            snap(u.map(|x| x / norm), &self.allowed)
        } else {
            [0.0; D]
        };
        advance(
            &self.field,
            &mut self.swarm,
            u,
            self.last.steps,
            &self.params,
        );
        self.last_direction = Some(u);
        let before = self.last;
        let mut now = self.measure(before.steps + 1, 0.0);
        now.reward = (before.sum_remaining - now.sum_remaining) / self.sum0
            + (before.max_remaining - now.max_remaining) / self.max0
            - self.time_penalty;
        self.last = now;
        now
    }

    /// Move the swarm one step along allowed direction `k` (see
    /// [`SimParams::allowed`]).
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] when the actuator is not limited to a set of
    /// directions or `k` is not one of them.
    pub fn step_action(&mut self, k: usize) -> Result<Progress, CoreError> {
        let u = *self.allowed.get(k).ok_or(CoreError::InvalidParameter {
            name: "action",
            value: k as f64,
            reason: "must be the index of one of the allowed directions",
        })?;
        Ok(self.step(u))
    }

    fn measure(&self, steps: usize, reward: f64) -> Progress {
        let (mut sum, mut max, mut inside, mut taking_part) = (0.0f64, 0.0f64, 0usize, 0usize);
        let mut all_in = true;
        // Under grid motion robots sit on nodes: their distance is the node's.
        let on_nodes = self.params.motion == Motion::Grid;
        let check_inside = self.params.arrival == Arrival::Continue;
        for (p, s) in self.swarm.positions.iter().zip(&self.swarm.states) {
            let remaining = match s {
                RobotState::Unreachable => continue,
                RobotState::Arrived => {
                    // Absorbed: inside the target, nothing left to go.
                    taking_part += 1;
                    inside += 1;
                    continue;
                }
                // Exact: grid positions are whole numbers.
                RobotState::Active | RobotState::Stuck if on_nodes => {
                    self.field.distance_at(p.map(|x| x as isize))
                }
                RobotState::Active | RobotState::Stuck => self.field.distance_at_point(*p),
            }
            .unwrap_or(0.0);
            taking_part += 1;
            // Under absorb a robot still taking part after a step is outside the
            // target (the step would have absorbed it).
            let here = check_inside && self.field.has_arrived(*p);
            inside += usize::from(here);
            all_in &= here;
            sum += remaining;
            max = max.max(remaining);
        }
        let done = match self.params.arrival {
            Arrival::Absorb => !self.swarm.states.contains(&RobotState::Active),
            Arrival::Continue => all_in,
        };
        Progress {
            steps,
            reward,
            in_target: inside as f64 / taking_part.max(1) as f64,
            sum_remaining: sum,
            max_remaining: max,
            done,
        }
    }

    /// The progress after the last step.
    pub fn progress(&self) -> Progress {
        self.last
    }

    /// The direction applied at the last step (after snapping; `None` before the
    /// first).
    pub fn last_direction(&self) -> Option<[f64; D]> {
        self.last_direction
    }

    /// The swarm.
    pub fn swarm(&self) -> &Swarm<D> {
        &self.swarm
    }

    /// The field the swarm moves on.
    pub fn field(&self) -> &Arc<Field<D>> {
        &self.field
    }

    /// The settings of the episode.
    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// The directions the actuator can produce (empty: any direction).
    pub fn allowed(&self) -> &[[f64; D]] {
        &self.allowed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;
    use crate::motion::Motion;
    use crate::target::Target;
    use crate::{FieldParams, FieldSolver};

    /// An open 40×10 corridor with the target at its left end.
    fn corridor() -> Arc<Field<2>> {
        let grid = Grid::new([40, 10], &[true; 400]).unwrap();
        let solver = FieldSolver::new(grid, FieldParams::default()).unwrap();
        let target = Target {
            position: [2.0, 5.0],
            radius: 2.0,
        };
        Arc::new(solver.solve(&target).unwrap())
    }

    fn grid_params() -> SimParams {
        SimParams {
            motion: Motion::Grid,
            directions: Some(8),
            ..SimParams::default()
        }
    }

    #[test]
    fn a_step_home_is_rewarded_a_step_away_penalised_and_gathering_ends_it() {
        let field = corridor();
        let start = vec![[30.0, 5.0], [20.0, 5.0]];
        let mut e = Episode::new(field, start, grid_params(), 0.01).unwrap();
        let p0 = e.progress();
        assert_eq!(p0.steps, 0);
        assert!(!p0.done);
        // Action 4 is the angle π: towards the target.
        let home = e.step_action(4).unwrap();
        assert!(home.reward > 0.0, "{home:?}");
        assert!(home.max_remaining < p0.max_remaining);
        let away = e.step_action(0).unwrap();
        assert!(away.reward < 0.0, "{away:?}");
        let mut last = away;
        for _ in 0..100 {
            last = e.step_action(4).unwrap();
            if last.done {
                break;
            }
        }
        assert!(last.done, "{last:?}");
        assert_eq!(last.in_target, 1.0);
        assert_eq!(last.max_remaining, 0.0);
        assert!(e.step_action(8).is_err());
    }

    #[test]
    fn rewards_add_up_to_the_normalised_drops() {
        let field = corridor();
        let start = vec![[30.0, 5.0], [25.0, 3.0], [12.0, 8.0]];
        let mut e = Episode::new(field, start, grid_params(), 0.0).unwrap();
        let p0 = e.progress();
        let mut total = 0.0;
        for k in [4, 4, 3, 5, 4, 0, 4, 4] {
            total += e.step_action(k).unwrap().reward;
        }
        let p = e.progress();
        let expect = (p0.sum_remaining - p.sum_remaining) / p0.sum_remaining
            + (p0.max_remaining - p.max_remaining) / p0.max_remaining;
        assert!((total - expect).abs() < 1e-12, "{total} vs {expect}");
        // Holding costs nothing but the time penalty, and a NaN direction holds.
        let before = e.swarm().positions.clone();
        assert_eq!(e.step([f64::NAN, 0.0]).reward, 0.0);
        assert_eq!(e.swarm().positions, before);
    }
}
