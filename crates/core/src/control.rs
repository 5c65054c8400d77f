//! Closed-loop steering: one common direction per observation of the swarm, within a
//! time budget.
//!
//! A [`Controller`] is what a tracking loop talks to: it is given the robots'
//! observed positions (and, when it moves, the target) and answers the direction to
//! apply now. The policy decides on a thread of its own, so that no answer waits for a
//! long plan: the controller waits for the policy's answer at most `budget` less a
//! margin (a tenth of it, 2 ms at most, for the work after the decision, plus the
//! largest delay with which the answering thread woke up from its recent waits: on a
//! busy or virtual machine a sleeping thread can be woken milliseconds late) (and tells
//! a searching policy, through [`StepContext::deadline`](crate::steer::StepContext::deadline), when to stop), and when the
//! policy is still planning it answers at once — under slide motion with the desired
//! direction of the robot farthest from the target (the
//! [`Farthest`](crate::steer::Farthest) rule, cheap and always meaningful), in the
//! grid world by holding, which keeps the swarm in the state being planned for — and
//! takes up the policy's answers again once it has caught up. The planner runs on all
//! cores but one, which is left to answering. A new target is solved on the same thread
//! ([`FieldSolver::retarget`], warm-started from the field in use); until its field is ready the
//! answer is to hold (zero), never a direction of the old field.
//!
//! The controller also predicts, with the simulation's own [`Rollout`](crate::motion::Rollout), where its
//! answer should take every robot. When the next observation is elsewhere (the mean
//! distance from the prediction exceeds half a step plus 1.5 σ of the noise, or the
//! number of robots changed), the policy is told to [`replan`](Policy::replan) rather
//! than carry on with a plan made for a swarm that is not there.
//!
//! Without a budget (`None`) every answer is the policy's own, in the same order as
//! in the simulation: the same observations give the same answers.

use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::error::CoreError;
use crate::field::{Field, FieldSolver};
use crate::motion::{Arrival, Motion};
use crate::sim::SimParams;
use crate::steer::{Agent, Policy, snap};
use crate::target::Target;

/// Where an answer came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The policy answered within the budget.
    Policy,
    /// The policy was still planning: the farthest robot's desired direction (slide
    /// motion), or zero (the grid world).
    Fallback,
    /// Zero: the field of a new target is being solved, no robot is left to steer, or
    /// (arrival `continue`) every robot taking part is in the target.
    Hold,
}

/// The answer to one observation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Answer<const D: usize> {
    /// Observation number, from 0.
    pub step: usize,
    /// The direction to apply (a unit vector, or zero to hold).
    #[serde(with = "crate::target::serde_array")]
    pub direction: [f64; D],
    /// Where it came from.
    pub source: Source,
    /// Positions left out: outside the map, in a wall or cut off from the target.
    pub ignored: usize,
    /// Robots already in the target (left out under `absorb`).
    pub arrived: usize,
    /// Whether the observation differed from the prediction, so the policy re-plans.
    pub replanned: bool,
}

/// Work for the planning thread.
enum Job<const D: usize> {
    Solve(Target<D>),
    Decide {
        id: u64,
        agents: Vec<Agent<D>>,
        step: usize,
        previous: Option<[f64; D]>,
        replan: bool,
        deadline: Option<Instant>,
    },
}

/// What the planning thread sends back.
enum Reply<const D: usize> {
    Field(Result<Arc<Field<D>>, CoreError>),
    Direction { id: u64, u: [f64; D] },
}

/// The planning thread: solves fields and runs the policy, one job after another.
fn plan<const D: usize>(
    solver: FieldSolver<D>,
    mut field: Arc<Field<D>>,
    mut policy: Box<dyn Policy<D>>,
    sim: SimParams,
    jobs: Receiver<Job<D>>,
    replies: Sender<Reply<D>>,
) {
    let allowed = sim.allowed::<D>();
    for job in jobs {
        let reply = match job {
            Job::Solve(target) => {
                // Warm-started from the field in use: the interactive re-solve.
                let solved = solver.retarget(&field, &target).map(Arc::new);
                if let Ok(f) = &solved {
                    field = Arc::clone(f);
                }
                Reply::Field(solved)
            }
            Job::Decide {
                id,
                agents,
                step,
                previous,
                replan,
                deadline,
            } => {
                if replan {
                    policy.replan();
                }
                let mut ctx = sim.context(&field, &agents, step, previous, &allowed, &[]);
                ctx.deadline = deadline;
                Reply::Direction {
                    id,
                    u: snap(policy.direction(&ctx), &allowed),
                }
            }
        };
        if replies.send(reply).is_err() {
            return;
        }
    }
}

/// A closed-loop controller; see the module documentation.
pub struct Controller<const D: usize> {
    field: Arc<Field<D>>,
    sim: SimParams,
    allowed: Vec<[f64; D]>,
    budget: Option<Duration>,
    jobs: Sender<Job<D>>,
    replies: Receiver<Reply<D>>,
    /// The decision the planning thread is working on.
    busy: Option<u64>,
    next_id: u64,
    /// The target whose field is being solved.
    solving: Option<Target<D>>,
    /// A solve that failed after its observation was answered: told with the next.
    failed: Option<CoreError>,
    /// Each robot's intrinsic distance when first seen.
    initial: Vec<f64>,
    previous: Option<[f64; D]>,
    /// Where the last answer should take every robot taking part (by index).
    predicted: Option<Vec<Option<[f64; D]>>>,
    /// The policy has not been told of a divergence yet.
    replan_pending: bool,
    step: usize,
    solves: usize,
    /// How late the answering thread woke from its recent timed waits.
    wake_ups: WakeUps,
}

/// How late a thread woke from its last few timed waits: what the deadline keeps in
/// hand for the next one.
#[derive(Debug, Clone, Default)]
struct WakeUps {
    /// The most recent delays, oldest first.
    late: std::collections::VecDeque<Duration>,
}

impl WakeUps {
    /// Waits remembered.
    const KEPT: usize = 32;

    /// A wait that should have ended at `due` ended at `now`.
    fn record(&mut self, due: Instant, now: Instant) {
        if self.late.len() == Self::KEPT {
            self.late.pop_front();
        }
        self.late.push_back(now.saturating_duration_since(due));
    }

    /// How long before the end of `budget` to stop waiting for the policy: a tenth of
    /// the budget (2 ms at most) plus the largest recent delay, half the budget at
    /// most.
    fn margin(&self, budget: Duration) -> Duration {
        let late = self.late.iter().max().copied().unwrap_or_default();
        ((budget / 10).min(ANSWER_MARGIN) + late).min(budget / 2)
    }
}

impl<const D: usize> Controller<D> {
    /// A controller on the prepared map `solver`, steering towards `target` with
    /// `policy` under the simulation settings `sim`, answering within `budget` (`None`:
    /// wait for every decision of the policy). The first field is solved here.
    ///
    /// # Errors
    /// Invalid settings, a zero budget, and the target's errors.
    pub fn new(
        solver: FieldSolver<D>,
        target: Target<D>,
        policy: Box<dyn Policy<D>>,
        sim: SimParams,
        budget: Option<Duration>,
    ) -> Result<Self, CoreError> {
        sim.validate()?;
        if budget == Some(Duration::ZERO) {
            return Err(CoreError::InvalidParameter {
                name: "budget",
                value: 0.0,
                reason: "a time budget must be positive (none: wait for every decision)",
            });
        }
        let field = Arc::new(solver.solve(&target)?);
        if sim.motion == Motion::Slide {
            // Computed on first use otherwise, by whichever thread comes first, and
            // the other would wait for it: the first answer would be late.
            field.grid().wall_normals();
        }
        let (jobs, job_rx) = mpsc::channel();
        let (reply_tx, replies) = mpsc::channel();
        // The planner leaves one core to the answering thread, so that an answer
        // is not kept waiting behind the search.
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(cores.saturating_sub(1).max(1))
            .thread_name(|i| format!("swarmsteer-planner-{i}"))
            .build()
            .map_err(|e| planner_stopped(&e.to_string()))?;
        let (f, s) = (Arc::clone(&field), sim.clone());
        std::thread::Builder::new()
            .name("swarmsteer-planner".into())
            .spawn(move || pool.install(|| plan(solver, f, policy, s, job_rx, reply_tx)))
            .map_err(|e| planner_stopped(&e.to_string()))?;
        Ok(Self {
            allowed: sim.allowed(),
            field,
            sim,
            budget,
            jobs,
            replies,
            busy: None,
            next_id: 0,
            solving: None,
            failed: None,
            initial: Vec::new(),
            previous: None,
            predicted: None,
            replan_pending: false,
            step: 0,
            solves: 1,
            wake_ups: WakeUps::default(),
        })
    }

    /// The field being steered on.
    pub fn field(&self) -> &Arc<Field<D>> {
        &self.field
    }

    /// Fields solved so far (the first one included).
    pub fn solves(&self) -> usize {
        self.solves
    }

    /// Answer one observation: the robots' `positions` (in the same order every time;
    /// a change of count counts as a new swarm) and, optionally, the target's new
    /// position (the same position again costs nothing).
    ///
    /// # Errors
    /// [`CoreError::Observation`] for a position that is not finite, the target's
    /// errors for a new target outside the map or in a wall, a solve that failed, and
    /// a planning thread that stopped.
    pub fn answer(
        &mut self,
        positions: &[[f64; D]],
        target: Option<[f64; D]>,
    ) -> Result<Answer<D>, CoreError> {
        // The policy's answer is waited for until a little before the budget is
        // spent, which leaves time for the prediction below and for a late wake-up.
        let deadline = self
            .budget
            .map(|b| Instant::now() + b - self.wake_ups.margin(b));
        if let Some((i, p)) = positions
            .iter()
            .enumerate()
            .find(|(_, p)| p.iter().any(|x| !x.is_finite()))
        {
            return Err(CoreError::Observation(format!(
                "position {i} {p:?} is not a pair of finite numbers"
            )));
        }
        self.collect(Some(Instant::now()))?;
        if let Some(e) = self.failed.take() {
            return Err(e);
        }
        if let Some(t) = target {
            self.retarget(t)?;
        }
        if self.solving.is_some() {
            self.collect(deadline)?;
            if let Some(e) = self.failed.take() {
                return Err(e);
            }
        }
        let (agents, ignored, arrived) = self.agents(positions);
        let replanned = self.diverged(positions);
        self.replan_pending |= replanned;
        let mut answer = Answer {
            step: self.step,
            direction: [0.0; D],
            source: Source::Hold,
            ignored,
            arrived,
            replanned,
        };
        let taking_part: Vec<(usize, [f64; D])> =
            agents.iter().map(|a| (a.index, a.position)).collect();
        // Under `continue` a swarm that is all in the target is kept there.
        let home = self.sim.arrival == Arrival::Continue && arrived == agents.len();
        if self.solving.is_none() && !agents.is_empty() && !home {
            let fallback = self.fallback(&agents);
            (answer.direction, answer.source) = match self.decide(agents, deadline)? {
                Some(u) => (u, Source::Policy),
                None => (fallback, Source::Fallback),
            };
        }
        let roll = self.sim.rollout(&self.field);
        let mut predicted = vec![None; positions.len()];
        for (i, p) in taking_part {
            predicted[i] = Some(roll.step(p, answer.direction, 1.0));
        }
        self.predicted = Some(predicted);
        if answer.direction != [0.0; D] {
            self.previous = Some(answer.direction);
        }
        self.step += 1;
        Ok(answer)
    }

    /// Start solving the field of a new target position (checked here first).
    fn retarget(&mut self, position: [f64; D]) -> Result<(), CoreError> {
        let current = self.solving.as_ref().unwrap_or(self.field.target());
        if current.position == position {
            return Ok(());
        }
        let target = Target {
            position,
            radius: current.radius,
        };
        target.nodes(self.field.grid())?;
        self.jobs
            .send(Job::Solve(target))
            .map_err(|_| planner_stopped("it cannot take work"))?;
        self.solving = Some(target);
        self.solves += 1;
        self.initial.clear();
        self.predicted = None;
        Ok(())
    }

    /// The robots taking part, with the counts of ignored and arrived positions.
    fn agents(&mut self, positions: &[[f64; D]]) -> (Vec<Agent<D>>, usize, usize) {
        let field = &*self.field;
        if self.initial.len() != positions.len() {
            self.initial = positions
                .iter()
                .map(|&p| field.distance_at_point(p).unwrap_or(f64::INFINITY))
                .collect();
        }
        let grid = field.grid();
        let (mut ignored, mut arrived) = (0, 0);
        let mut agents = Vec::with_capacity(positions.len());
        for (i, &p) in positions.iter().enumerate() {
            let Some((desired, remaining)) =
                field.sample_with_distance(p).filter(|(_, r)| r.is_finite())
            else {
                ignored += 1;
                continue;
            };
            if field.has_arrived(p) {
                arrived += 1;
                if self.sim.arrival == Arrival::Absorb {
                    continue;
                }
            }
            agents.push(Agent {
                index: i,
                position: p,
                desired,
                remaining,
                initial: self.initial[i],
                on_boundary: grid.nearest_node(p).is_some_and(|c| grid.is_boundary(c)),
            });
        }
        (agents, ignored, arrived)
    }

    /// Whether `positions` are not where the last answer should have taken the robots.
    fn diverged(&self, positions: &[[f64; D]]) -> bool {
        let Some(predicted) = &self.predicted else {
            return false;
        };
        if predicted.len() != positions.len() {
            return true;
        }
        let (mut total, mut count) = (0.0, 0usize);
        for (a, b) in predicted.iter().zip(positions) {
            if let Some(a) = a {
                total += (0..D).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
                count += 1;
            }
        }
        count > 0 && total / count as f64 > 0.5 * self.sim.speed + 1.5 * self.sim.noise
    }

    /// The answer while the policy is still planning: under slide motion the farthest
    /// robot's desired direction, as the actuator can produce it; in the grid world
    /// to hold, which keeps the swarm where the policy is planning for.
    fn fallback(&self, agents: &[Agent<D>]) -> [f64; D] {
        if self.sim.motion == Motion::Grid {
            return [0.0; D];
        }
        let far = agents
            .iter()
            .filter(|a| a.desired.iter().any(|&x| x != 0.0))
            .fold(None::<&Agent<D>>, |best, a| match best {
                Some(b) if b.remaining >= a.remaining => Some(b),
                _ => Some(a),
            });
        far.map_or([0.0; D], |a| {
            snap(self.sim.robots.command_for(a.desired), &self.allowed)
        })
    }

    /// The policy's direction for `agents`, or `None` when it is not ready by
    /// `deadline`.
    fn decide(
        &mut self,
        agents: Vec<Agent<D>>,
        deadline: Option<Instant>,
    ) -> Result<Option<[f64; D]>, CoreError> {
        let mut agents = Some(agents);
        let mut mine = None;
        loop {
            if self.busy.is_none() {
                let Some(agents) = agents.take() else {
                    return Ok(None);
                };
                let id = self.next_id;
                self.next_id += 1;
                self.jobs
                    .send(Job::Decide {
                        id,
                        agents,
                        step: self.step,
                        previous: self.previous,
                        replan: std::mem::take(&mut self.replan_pending),
                        deadline: deadline.map(|d| d - SEARCH_MARGIN),
                    })
                    .map_err(|_| planner_stopped("it cannot take work"))?;
                self.busy = Some(id);
                mine = Some(id);
            }
            match self.receive(deadline)? {
                None => return Ok(None),
                Some(Reply::Direction { id, u }) => {
                    self.busy = None;
                    if mine == Some(id) {
                        return Ok(Some(u));
                    }
                }
                Some(Reply::Field(solved)) => self.adopt(solved),
            }
        }
    }

    /// Take in replies until `deadline` (`None`: until the planning thread is idle)
    /// or until nothing is outstanding.
    fn collect(&mut self, deadline: Option<Instant>) -> Result<(), CoreError> {
        while self.busy.is_some() || self.solving.is_some() {
            match self.receive(deadline)? {
                None => return Ok(()),
                Some(Reply::Direction { .. }) => self.busy = None,
                Some(Reply::Field(solved)) => self.adopt(solved),
            }
        }
        Ok(())
    }

    /// The next reply, waiting until `deadline` at most (`None`: for as long as it
    /// takes).
    fn receive(&mut self, deadline: Option<Instant>) -> Result<Option<Reply<D>>, CoreError> {
        let stopped = || planner_stopped("it ended unexpectedly");
        match deadline {
            None => self.replies.recv().map(Some).map_err(|_| stopped()),
            Some(d) => {
                let left = d.saturating_duration_since(Instant::now());
                if left.is_zero() {
                    return match self.replies.try_recv() {
                        Ok(r) => Ok(Some(r)),
                        Err(TryRecvError::Empty) => Ok(None),
                        Err(TryRecvError::Disconnected) => Err(stopped()),
                    };
                }
                match self.replies.recv_timeout(left) {
                    Ok(r) => Ok(Some(r)),
                    Err(RecvTimeoutError::Timeout) => {
                        self.wake_ups.record(d, Instant::now());
                        Ok(None)
                    }
                    Err(RecvTimeoutError::Disconnected) => Err(stopped()),
                }
            }
        }
    }

    /// A solved field of the new target (or why it failed: the old field stays).
    fn adopt(&mut self, solved: Result<Arc<Field<D>>, CoreError>) {
        self.solving = None;
        match solved {
            Ok(f) => {
                self.field = f;
                self.predicted = None;
            }
            Err(e) => self.failed = Some(e),
        }
    }
}

/// How long before the budget is spent the controller stops waiting for the policy
/// (a tenth of the budget when that is less).
const ANSWER_MARGIN: Duration = Duration::from_millis(2);

/// How long before the answer is due a searching policy is asked to stop.
const SEARCH_MARGIN: Duration = Duration::from_millis(2);

fn planner_stopped(why: &str) -> CoreError {
    CoreError::SolverFailed {
        solver: "control planner",
        reason: format!("the planning thread stopped: {why}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_margin_keeps_the_recent_worst_wake_up_in_hand() {
        let budget = Duration::from_millis(20);
        let mut w = WakeUps::default();
        assert_eq!(
            w.margin(budget),
            Duration::from_millis(2),
            "a tenth, 2 ms at most"
        );
        assert_eq!(
            w.margin(Duration::from_millis(5)),
            Duration::from_micros(500)
        );
        let t = Instant::now();
        w.record(t, t + Duration::from_millis(3));
        w.record(t, t + Duration::from_millis(1));
        // A wait that ended early (the clock read before the deadline) counts as 0.
        w.record(t + Duration::from_millis(1), t);
        assert_eq!(
            w.margin(budget),
            Duration::from_millis(5),
            "2 ms + the worst 3 ms"
        );
        w.record(t, t + Duration::from_millis(40));
        assert_eq!(
            w.margin(budget),
            Duration::from_millis(10),
            "half the budget at most"
        );
        // Once enough punctual waits follow, the late ones are forgotten.
        for _ in 0..WakeUps::KEPT {
            w.record(t, t);
        }
        assert_eq!(w.margin(budget), Duration::from_millis(2));
    }
}
