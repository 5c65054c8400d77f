//! A read-only viewer of a closed loop (`swarmsteer control --viewer PORT`): what the
//! controller sees — the tracked positions it receives, its field, the direction it
//! answers — shown by the same page, with every control disabled.
//!
//! The controller's loop calls [`Watched::observe`] (through
//! [`crate::WatchHandle::observe`]) after each answer; the server sends a frame to
//! every open page at once.

use std::sync::Arc;

use serde_json::Value;
use swarmsteer_core::Field;
use swarmsteer_core::actuation::{Actuator, ActuatorParams, TimeContext};
use swarmsteer_core::sim::{RobotState, SimParams};
use swarmsteer_core::steer::PolicySpec;

use crate::frame::{self, FrameHeader};
use crate::live::{State, reach_json};

/// What a closed-loop controller has seen so far.
#[derive(Debug)]
pub struct Watched {
    name: String,
    policy: String,
    sim: SimParams,
    field: Arc<Field<2>>,
    field_version: u32,
    state_version: u32,
    positions: Vec<[f64; 2]>,
    states: Vec<RobotState>,
    direction: [f64; 2],
    step: usize,
    reach: Vec<u32>,
    marks: Vec<usize>,
    actuator: Option<Actuator>,
}

impl Watched {
    /// Nothing seen yet: the controller's first field, its policy's name and its
    /// settings.
    pub fn new(
        name: impl Into<String>,
        policy: impl Into<String>,
        sim: SimParams,
        field: Arc<Field<2>>,
    ) -> Self {
        let actuator = Actuator::new(
            &ActuatorParams::default(),
            TimeContext {
                speed_px: sim.speed,
                ..TimeContext::default()
            },
        )
        .ok();
        Self {
            name: name.into(),
            policy: policy.into(),
            sim,
            field,
            field_version: 1,
            state_version: 1,
            positions: Vec::new(),
            states: Vec::new(),
            direction: [0.0; 2],
            step: 0,
            reach: Vec::new(),
            marks: Vec::new(),
            actuator,
        }
    }

    /// One observation and its answer: the field the controller steers on (a new
    /// one after a moved target), the positions it was given, the direction it
    /// answered and the observation number.
    pub fn observe(
        &mut self,
        field: &Arc<Field<2>>,
        positions: &[[f64; 2]],
        direction: [f64; 2],
        step: usize,
    ) {
        if !Arc::ptr_eq(field, &self.field) {
            self.field = Arc::clone(field);
            self.field_version += 1;
            self.state_version += 1;
            self.marks.push(self.reach.len());
        }
        self.positions = positions.to_vec();
        self.states = positions
            .iter()
            .map(|&p| {
                if self.field.distance_at_point(p).is_none() {
                    RobotState::Unreachable
                } else if self.field.has_arrived(p) {
                    RobotState::Arrived
                } else {
                    RobotState::Active
                }
            })
            .collect();
        self.direction = direction;
        self.step = step;
        let reached = self
            .states
            .iter()
            .filter(|s| **s == RobotState::Arrived)
            .count();
        self.reach.push(reached as u32);
    }

    /// The current field.
    pub fn field(&self) -> &Arc<Field<2>> {
        &self.field
    }

    /// Changes whenever the field does.
    pub fn field_version(&self) -> u32 {
        self.field_version
    }

    fn coil_field(&self, u: [f64; 2]) -> Option<[f64; 3]> {
        let a = self.actuator.as_ref()?;
        a.plan(&[u]).ok()?.samples.first().map(|s| s.b_mt)
    }

    fn reached(&self) -> usize {
        self.states
            .iter()
            .filter(|s| **s == RobotState::Arrived)
            .count()
    }

    /// The state, as `GET /api/state` answers it (`read_only: true`).
    pub fn state(&self, positions: bool) -> State {
        let target = self.field.target();
        let agents = self
            .states
            .iter()
            .filter(|s| **s != RobotState::Unreachable)
            .count();
        State {
            step: self.step,
            running: true,
            policy: self.policy.clone(),
            target: target.position,
            target_radius: target.radius,
            robots: self.positions.len(),
            agents,
            reached: self.reached(),
            stuck: 0,
            positions: positions.then(|| self.positions.clone()),
            states: positions.then(|| self.states.clone()),
            direction: self.direction,
            b_mt: self.coil_field(self.direction),
            noise: self.sim.noise,
            speed: self.sim.speed,
            steps_per_s: 0.0,
            motion: self.sim.motion,
            arrival: self.sim.arrival,
            seed: self.sim.seed,
            name: self.name.clone(),
            map: self.field.grid().shape(),
            field_version: self.field_version,
            state_version: self.state_version,
            read_only: true,
            policies: PolicySpec::names_for(self.sim.motion).to_vec(),
            solve_ms: self.field.stats().timings.solve_s * 1e3,
            prepare_ms: self.field.stats().timings.prepare_s * 1e3,
        }
    }

    /// The binary frame of the last observation.
    pub fn frame(&self) -> Vec<u8> {
        let states: Vec<u8> = self.states.iter().map(|s| frame::state_code(*s)).collect();
        let header = FrameHeader {
            step: self.step as u32,
            reached: self.reached() as u32,
            direction: self.direction,
            b_mt: self.coil_field(self.direction).unwrap_or([f64::NAN; 3]),
            field_version: self.field_version,
            state_version: self.state_version,
            size: self.field.grid().shape(),
            running: true,
            read_only: true,
        };
        frame::encode(&header, &self.positions, &states)
    }

    /// The reached counts observation by observation.
    pub fn reach(&self) -> Value {
        let agents = self
            .states
            .iter()
            .filter(|s| **s != RobotState::Unreachable)
            .count();
        reach_json(&self.reach, agents, &self.marks)
    }
}

#[cfg(test)]
mod tests {
    use swarmsteer_core::{FieldParams, FieldSolver, Grid2, Target};

    use super::*;

    #[test]
    fn observations_become_states_and_frames() {
        let (w, h) = (30, 10);
        let free: Vec<bool> = (0..w * h).map(|i| i % w != 20 || i / w == 9).collect();
        let solver =
            FieldSolver::new(Grid2::new([w, h], &free).unwrap(), FieldParams::default()).unwrap();
        let target = Target {
            position: [2.0, 5.0],
            radius: 1.5,
        };
        let field = Arc::new(solver.solve(&target).unwrap());
        let mut w8 = Watched::new("room", "critical", SimParams::default(), field.clone());
        w8.observe(
            &field,
            &[[2.0, 5.0], [10.0, 5.0], [20.0, 3.0]],
            [1.0, 0.0],
            0,
        );
        let s = w8.state(true);
        assert!(s.read_only);
        assert_eq!((s.robots, s.reached, s.agents), (3, 1, 2));
        assert_eq!(
            s.states.unwrap(),
            [
                RobotState::Arrived,
                RobotState::Active,
                RobotState::Unreachable
            ]
        );
        let b = s.b_mt.unwrap();
        assert!((b[0] - 3.0).abs() < 1e-9 && b[1] == 0.0, "{b:?}");
        let (h, p, codes) = frame::decode(&w8.frame()).unwrap();
        assert!(h.read_only && h.running);
        assert_eq!(p.len(), 3);
        assert_eq!(codes, [1, 0, 2]);
        // A new field (a moved target) is a new version.
        let moved = Arc::new(solver.solve(&Target::point([10.0, 2.0])).unwrap());
        w8.observe(&moved, &[[12.0, 5.0]], [0.0, -1.0], 1);
        assert_eq!(w8.field_version(), 2);
        assert_eq!(w8.reach()["reached"], serde_json::json!([1, 0]));
    }
}
