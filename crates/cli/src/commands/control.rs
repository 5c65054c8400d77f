//! `swarmsteer control`: closed-loop steering over standard input/output.
//!
//! One JSON object per line in: `{"positions": [[x, y], ...]}`, optionally with
//! `"target": [x, y]` (moves the target; the field is re-solved on the prepared map).
//! One JSON object per line out, flushed: `{"step": n, "angle_rad": a, "ux": u, "uy": v}`.
//! A malformed line gets `{"error": "..."}` and the loop goes on; end of input ends it.

use std::io::{BufRead, Write};

use anyhow::Result;
use serde::Deserialize;
use swarmsteer_core::sim::{Arrival, SimParams};
use swarmsteer_core::steer::{Agent, PolicySpec, snap};
use swarmsteer_core::{Field, FieldSolver, Target};

use crate::cli::{ArrivalArg, ControlArgs};
use crate::commands::field::{params, read_map};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Request {
    positions: Vec<[f64; 2]>,
    #[serde(default)]
    target: Option<[f64; 2]>,
}

/// The controller state between lines.
pub struct Controller {
    solver: FieldSolver<2>,
    field: Field<2>,
    radius: f64,
    policy: Box<dyn swarmsteer_core::steer::Policy<2>>,
    sim: SimParams,
    allowed: Vec<[f64; 2]>,
    initial: Vec<f64>,
    previous: Option<[f64; 2]>,
    step: usize,
}

impl Controller {
    /// Prepare the map and the first field.
    pub fn new(args: &ControlArgs) -> Result<Self> {
        let grid = read_map(&args.map, &args.field.map_args)?;
        let fp = params(&args.field);
        let solver = FieldSolver::new(grid, fp)?;
        let target = Target {
            position: args.field.target.0,
            radius: args.field.target_radius,
        };
        let field = solver
            .solve(&target)
            .map_err(|e| anyhow::anyhow!("map '{}': {e}", args.map.display()))?;
        let motion = args.motion.motion();
        let spec = match args.policy.as_deref() {
            Some(name) => PolicySpec::from_name(name)?,
            None => PolicySpec::default_for(motion),
        };
        let policy = spec.build::<2>()?;
        let sim = SimParams {
            speed: args.speed,
            arrival: match args.arrival {
                ArrivalArg::Absorb => Arrival::Absorb,
                ArrivalArg::Continue => Arrival::Continue,
            },
            directions: args.directions,
            seed: args.seed,
            motion,
            ..SimParams::default()
        };
        sim.validate()?;
        let allowed = sim.allowed();
        Ok(Self {
            solver,
            field,
            radius: args.field.target_radius,
            policy,
            sim,
            allowed,
            initial: Vec::new(),
            previous: None,
            step: 0,
        })
    }

    /// Answer one input line.
    pub fn answer(&mut self, line: &str) -> serde_json::Value {
        match self.try_answer(line) {
            Ok(v) => v,
            Err(e) => serde_json::json!({ "error": e.to_string() }),
        }
    }

    fn try_answer(&mut self, line: &str) -> Result<serde_json::Value> {
        let req: Request = serde_json::from_str(line)?;
        if let Some(t) = req.target {
            let target = Target {
                position: t,
                radius: self.radius,
            };
            self.field = self.solver.solve(&target)?;
            self.initial.clear();
        }
        if req
            .positions
            .iter()
            .any(|p| !p[0].is_finite() || !p[1].is_finite())
        {
            anyhow::bail!("positions must be finite numbers");
        }
        if self.initial.len() != req.positions.len() {
            self.initial = req
                .positions
                .iter()
                .map(|&p| self.field.distance_at_point(p).unwrap_or(f64::INFINITY))
                .collect();
        }
        let grid = self.field.grid();
        let agents: Vec<Agent<2>> = req
            .positions
            .iter()
            .enumerate()
            .filter_map(|(i, &p)| {
                let remaining = self.field.distance_at_point(p)?;
                if self.sim.arrival == Arrival::Absorb && self.field.has_arrived(p) {
                    return None;
                }
                Some(Agent {
                    index: i,
                    position: p,
                    desired: self.field.sample(p, self.sim.sampling).unwrap_or([0.0; 2]),
                    remaining,
                    initial: self.initial[i],
                    on_boundary: grid.nearest_node(p).is_some_and(|c| grid.is_boundary(c)),
                })
            })
            .collect();
        let ctx = self.sim.context(
            &self.field,
            &agents,
            self.step,
            self.previous,
            &self.allowed,
            &[],
        );
        let u = snap(self.policy.direction(&ctx), &self.allowed);
        if u != [0.0; 2] {
            self.previous = Some(u);
        }
        let out = serde_json::json!({
            "step": self.step,
            "angle_rad": u[1].atan2(u[0]),
            "ux": u[0],
            "uy": u[1],
        });
        self.step += 1;
        Ok(out)
    }
}

/// Run the loop on stdin/stdout.
pub fn run(args: &ControlArgs) -> Result<()> {
    let mut c = Controller::new(args)?;
    let stdin = std::io::stdin();
    let mut stdout = std::io::stdout().lock();
    for line in stdin.lock().lines() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let v = c.answer(&line);
        writeln!(stdout, "{v}")?;
        stdout.flush()?;
    }
    Ok(())
}
