//! Relay escorts: bring a dispersed swarm home one escorted robot at a time, choosing
//! each leader by what its whole escort does to the swarm.
//!
//! Under one common input a robot comes home only when the input sequence contains
//! its way home; the others slide into walls, wait there and are carried along
//! later. Escorting one robot (following its desired direction at every step until it
//! has arrived) always ends with that robot home, so a policy made of escorts cannot
//! stall, and robots in the same pocket travel home with the leader. What decides the
//! speed is *which* robot to escort. At every decision the policy simulates, on an
//! evenly spread sample of the swarm and with the simulation's own motion, the
//! complete escort of each of a set of candidate leaders — the nearest robots (short
//! escorts) and robots spread over all remaining distances (escorts that sweep the
//! far branches) — and follows the leader whose escort scores most per step:
//!
//! `score = (robots home + progress_weight · Σ drop of remaining distance / mean
//! remaining distance) / escort steps`
//!
//! (the sample's robots home, plus the distance the sample as a whole comes closer,
//! counted in mean robots). The leader is followed on its observed desired direction,
//! so noise does not break the plan, for `hold` steps or until it has arrived, then
//! the choice is made afresh.
//!
//! Measured (see the README): on a 2048² maze with 10,000 robots spread over a 400²
//! corner, about 70 % home within 5× the lower bound (`critical` 26 %, `shepherd`
//! 39 %); from every tip of the four benchmark trees, every robot home in
//! 479–2,941 steps without noise. It waits less for the swarm than `critical`, so
//! on the clustered example maps it is slower (the channel map takes twice as long)
//! and it is not the default.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::critical::{World, escort_steps};
use super::{Agent, Held, Policy, StepContext, snap};
use crate::error::{CoreError, non_negative, positive};

/// Parameters of [`Relay`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RelayParams {
    /// Robots simulated to score an escort, evenly spread over the robots taking part.
    pub sample: usize,
    /// Candidate leaders of each kind: this many nearest robots, and this many spread
    /// evenly over the ranks of remaining distance (the farthest among them).
    pub leaders: usize,
    /// Steps a chosen leader is followed before the choice is made afresh (sooner when
    /// it arrives).
    pub hold: usize,
    /// An escort is simulated until its leader has arrived, or for at most this many
    /// times the leader's remaining distance (plus 50 steps).
    pub escort_slack: f64,
    /// Weight of the sample's drop in remaining distance (in mean robots) against its
    /// robots brought home.
    pub progress_weight: f64,
}

impl Default for RelayParams {
    fn default() -> Self {
        Self {
            sample: 1000,
            leaders: 16,
            hold: 64,
            escort_slack: 3.0,
            progress_weight: 10.0,
        }
    }
}

/// Relay-escort steering; see the module documentation.
#[derive(Debug, Clone)]
pub struct Relay<const D: usize> {
    params: RelayParams,
    /// The robot being followed and the step at which the choice is made afresh.
    leader: Option<(usize, usize)>,
}

impl<const D: usize> Relay<D> {
    /// A relay-escort policy.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] for a zero sample, leader count or hold, a
    /// non-positive escort slack or a negative progress weight.
    pub fn new(params: RelayParams) -> Result<Self, CoreError> {
        for (name, v) in [
            ("sample", params.sample),
            ("leaders", params.leaders),
            ("hold", params.hold),
        ] {
            if v == 0 {
                return Err(CoreError::InvalidParameter {
                    name,
                    value: 0.0,
                    reason: "must be at least 1",
                });
            }
        }
        positive("escort_slack", params.escort_slack)?;
        non_negative("progress_weight", params.progress_weight)?;
        Ok(Self {
            params,
            leader: None,
        })
    }

    /// The candidate leaders (positions in `agents`): the nearest moving robots and
    /// robots spread evenly over the ranks of remaining distance, in index order.
    fn candidates(&self, agents: &[Agent<D>]) -> Vec<usize> {
        let mut order: Vec<usize> = (0..agents.len())
            .filter(|&i| moving(&agents[i].desired))
            .collect();
        if order.is_empty() {
            return order;
        }
        order.sort_by(|&a, &b| {
            agents[a]
                .remaining
                .total_cmp(&agents[b].remaining)
                .then(agents[a].index.cmp(&agents[b].index))
        });
        let k = self.params.leaders;
        let last = order.len() - 1;
        let mut leaders: Vec<usize> = order.iter().take(k).copied().collect();
        leaders.extend((1..=k).map(|j| order[last * j / k]));
        leaders.sort_unstable();
        leaders.dedup();
        leaders
    }
}

fn moving<const D: usize>(u: &[f64; D]) -> bool {
    u.iter().any(|&x| x != 0.0)
}

impl<const D: usize> Policy<D> for Relay<D> {
    fn name(&self) -> &'static str {
        "relay"
    }

    fn replan(&mut self) {
        self.leader = None;
    }

    /// The leader being followed, as [`Policy::direction`] follows it, without
    /// sampling every robot.
    fn held(&mut self, held: &Held<'_, D>) -> Option<[f64; D]> {
        let (i, until) = self.leader?;
        if !held.any_agent || held.step >= until {
            return None;
        }
        let a = (held.agent)(i)?;
        moving(&a.desired).then(|| snap(held.robots.command_for(a.desired), held.allowed))
    }

    fn direction(&mut self, ctx: &StepContext<'_, D>) -> [f64; D] {
        let agents = ctx.agents;
        let command = |a: &Agent<D>| snap(ctx.robots.command_for(a.desired), ctx.allowed);
        if let Some((i, until)) = self.leader {
            if ctx.step < until {
                if let Some(a) = agents.iter().find(|a| a.index == i && moving(&a.desired)) {
                    return command(a);
                }
            }
        }
        self.leader = None;
        let leaders = self.candidates(agents);
        if leaders.is_empty() {
            return ctx.previous.unwrap_or([0.0; D]);
        }
        let world = World {
            field: ctx.field,
            roll: ctx.rollout(),
            speed: ctx.speed,
            allowed: ctx.allowed,
        };
        let n = agents.len();
        let m = self.params.sample.min(n);
        let sample: Vec<&Agent<D>> = (0..m).map(|j| &agents[j * n / m]).collect();
        let qs: Vec<[f64; D]> = sample.iter().map(|a| a.position).collect();
        let fs: Vec<f64> = sample.iter().map(|a| ctx.factor(a.index)).collect();
        let before: f64 = sample.iter().map(|a| a.remaining).sum();
        let mean = (before / m as f64).max(1.0);
        let p = &self.params;
        let scores: Vec<f64> = leaders
            .par_iter()
            .map(|&l| {
                let a = &agents[l];
                let len = escort_steps(p.escort_slack, a.remaining, ctx.speed);
                let moves = world.follow(a.position, a.desired, ctx.factor(a.index), len);
                let mut q = qs.clone();
                let mut done = vec![false; m];
                world.apply(&mut q, &fs, &mut done, &moves);
                let home = done.iter().filter(|&&d| d).count() as f64;
                let after: f64 = q
                    .iter()
                    .zip(&done)
                    .filter(|&(_, &d)| !d)
                    .map(|(&q, _)| world.remaining(q))
                    .sum();
                (home + p.progress_weight * (before - after) / mean) / moves.len().max(1) as f64
            })
            .collect();
        // The best score; the first candidate (lowest position) on ties.
        let best = (0..leaders.len()).fold(0, |b, i| if scores[i] > scores[b] { i } else { b });
        let a = &agents[leaders[best]];
        self.leader = Some((a.index, ctx.step + p.hold));
        command(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Driver, SimParams, Swarm, simulate};
    use crate::{FieldParams, FieldSolver, Grid2, Target};

    #[test]
    fn bad_parameters_are_refused_by_name() {
        for (params, name) in [
            (
                RelayParams {
                    sample: 0,
                    ..RelayParams::default()
                },
                "sample",
            ),
            (
                RelayParams {
                    hold: 0,
                    ..RelayParams::default()
                },
                "hold",
            ),
            (
                RelayParams {
                    escort_slack: f64::NAN,
                    ..RelayParams::default()
                },
                "escort_slack",
            ),
            (
                RelayParams {
                    progress_weight: -1.0,
                    ..RelayParams::default()
                },
                "progress_weight",
            ),
        ] {
            match Relay::<2>::new(params) {
                Err(CoreError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{name}: {other:?}"),
            }
        }
    }

    /// [`Relay`] without [`Policy::held`]: every step through [`Policy::direction`].
    struct Full(Relay<2>);

    impl Policy<2> for Full {
        fn name(&self) -> &'static str {
            "full"
        }
        fn direction(&mut self, ctx: &StepContext<'_, 2>) -> [f64; 2] {
            self.0.direction(ctx)
        }
        fn replan(&mut self) {
            self.0.replan();
        }
    }

    /// A comb: a corridor along the top (the target at its left end) with six dead-end
    /// teeth hanging down, robots at the bottom of every tooth.
    fn comb() -> (crate::field::Field<2>, Vec<[f64; 2]>) {
        let (w, h) = (64usize, 40usize);
        let free: Vec<bool> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                let corridor = (1..7).contains(&y) && (1..w - 1).contains(&x);
                let tooth = (1..h - 1).contains(&y) && x >= 8 && (x - 8) % 9 < 4;
                corridor || tooth
            })
            .collect();
        let field = FieldSolver::new(Grid2::new([w, h], &free).unwrap(), FieldParams::default())
            .unwrap()
            .solve(&Target {
                position: [3.0, 3.0],
                radius: 2.5,
            })
            .unwrap();
        let start: Vec<[f64; 2]> = (0..6)
            .flat_map(|t| (0..10).map(move |k| [9.0 + 9.0 * t as f64 + 0.2 * k as f64, 36.0]))
            .collect();
        assert!(start.iter().all(|&p| field.grid().point_is_free(p)));
        (field, start)
    }

    fn run(
        field: &crate::field::Field<2>,
        start: &[[f64; 2]],
        policy: &mut dyn Policy<2>,
        noise: f64,
    ) -> (usize, Vec<[f64; 2]>) {
        let params = SimParams {
            noise,
            seed: 3,
            max_steps: 3000,
            ..SimParams::default()
        };
        let mut swarm = Swarm::new(field, start.to_vec()).unwrap();
        let out = simulate(
            field,
            &mut swarm,
            Driver::Policy(policy),
            &params,
            |_, _, _| {},
        )
        .unwrap();
        (out.reached, swarm.positions)
    }

    #[test]
    fn every_robot_comes_home_from_every_dead_end() {
        let (field, start) = comb();
        for noise in [0.0, 0.3] {
            let mut relay = Relay::new(RelayParams::default()).unwrap();
            let (reached, _) = run(&field, &start, &mut relay, noise);
            assert_eq!(reached, start.len(), "noise {noise}");
        }
    }

    #[test]
    fn holding_a_leader_without_sampling_the_swarm_changes_nothing() {
        let (field, start) = comb();
        let mut held = Relay::new(RelayParams::default()).unwrap();
        let mut full = Full(Relay::new(RelayParams::default()).unwrap());
        let a = run(&field, &start, &mut held, 0.2);
        let b = run(&field, &start, &mut full, 0.2);
        assert_eq!(a, b);
    }
}
