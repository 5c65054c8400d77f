//! The closed-loop controller: the simulation's answers, a time budget, re-planning
//! when the swarm is elsewhere, and what it does with positions it cannot use.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use swarmsteer_core::control::{Controller, Source};
use swarmsteer_core::maps;
use swarmsteer_core::motion::Motion;
use swarmsteer_core::sim::{Arrival, Driver, SimParams, Swarm, advance, simulate};
use swarmsteer_core::steer::{Policy, PolicySpec, StepContext};
use swarmsteer_core::{CoreError, FieldParams, FieldSolver, Pde, Target};

/// The generated 100² vessel tree: the prepared map, its target and `n` robots.
fn vessel(n: usize) -> (FieldSolver<2>, Target<2>, Vec<[f64; 2]>) {
    let m = maps::vessel(100, 1).unwrap();
    let start = m.robots_uniform(n, 1, m.target_radius);
    let target = Target {
        position: m.target,
        radius: m.target_radius,
    };
    let params = FieldParams {
        pde: Pde::Harmonic,
        ..FieldParams::default()
    };
    (
        FieldSolver::new(m.canvas.into_grid(), params).unwrap(),
        target,
        start,
    )
}

/// Steer `n` robots in closed loop (positions moved by the simulation's own step)
/// and by the simulation itself, with no time budget: the same directions.
fn closed_loop_matches_simulation(sim: SimParams, policy: &str, n: usize) {
    let (solver, target, start) = vessel(n);
    let field = solver.solve(&target).unwrap();
    let roll = sim.rollout(&field);
    let start: Vec<[f64; 2]> = start.iter().map(|&p| roll.settle(p)).collect();
    let mut swarm = Swarm::new(&field, start.clone()).unwrap();
    let mut p = PolicySpec::from_name(policy).unwrap().build::<2>().unwrap();
    let out = simulate(
        &field,
        &mut swarm,
        Driver::Policy(p.as_mut()),
        &sim,
        |_, _, _| {},
    )
    .unwrap();
    assert!(out.steps.len() > 20, "a run worth comparing");

    let policy = PolicySpec::from_name(policy).unwrap().build::<2>().unwrap();
    let mut c = Controller::new(solver, target, policy, sim.clone(), None).unwrap();
    let mut swarm = Swarm::new(&field, start).unwrap();
    for (step, rec) in out.steps.iter().enumerate() {
        let a = c.answer(&swarm.positions, None).unwrap();
        assert_eq!(a.step, step);
        assert_eq!(a.source, Source::Policy);
        assert!(!a.replanned, "step {step}: the swarm is where predicted");
        assert_eq!(a.direction, rec.direction, "step {step}");
        advance(&field, &mut swarm, a.direction, step, &sim);
    }
}

#[test]
fn closed_loop_gives_the_simulations_directions_in_the_grid_world() {
    let sim = SimParams {
        motion: Motion::Grid,
        arrival: Arrival::Continue,
        max_steps: 3000,
        ..SimParams::default()
    };
    closed_loop_matches_simulation(sim, "gather", 48);
}

#[test]
fn closed_loop_gives_the_simulations_directions_under_slide_motion() {
    let sim = SimParams {
        max_steps: 400,
        ..SimParams::default()
    };
    closed_loop_matches_simulation(sim, "critical", 60);
}

/// A policy that takes `first` to decide the first time and no time after, and
/// counts the re-plans it is told of.
struct Slow {
    first: Duration,
    calls: usize,
    replans: Arc<AtomicUsize>,
}

impl Policy<2> for Slow {
    fn name(&self) -> &'static str {
        "slow"
    }

    fn direction(&mut self, _ctx: &StepContext<'_, 2>) -> [f64; 2] {
        if self.calls == 0 {
            std::thread::sleep(self.first);
        }
        self.calls += 1;
        [0.0, 1.0]
    }

    fn replan(&mut self) {
        self.replans.fetch_add(1, Ordering::SeqCst);
    }
}

fn slow_controller(first: Duration, budget: Option<Duration>) -> (Controller<2>, Arc<AtomicUsize>) {
    slow_controller_with(first, budget, SimParams::default())
}

fn slow_controller_with(
    first: Duration,
    budget: Option<Duration>,
    sim: SimParams,
) -> (Controller<2>, Arc<AtomicUsize>) {
    let (solver, target, _) = vessel(0);
    let replans = Arc::new(AtomicUsize::new(0));
    let policy = Slow {
        first,
        calls: 0,
        replans: Arc::clone(&replans),
    };
    let c = Controller::new(solver, target, Box::new(policy), sim, budget).unwrap();
    (c, replans)
}

#[test]
fn a_long_plan_does_not_hold_up_the_answer() {
    let (_, _, start) = vessel(20);
    let (mut c, _) = slow_controller(Duration::from_millis(1500), Some(Duration::from_millis(20)));
    let t = Instant::now();
    let a = c.answer(&start, None).unwrap();
    // The policy needs 1.5 s; the answer came long before (a wide margin for a
    // loaded machine), from the farthest robot.
    assert!(
        t.elapsed() < Duration::from_millis(750),
        "{:?}",
        t.elapsed()
    );
    assert_eq!(a.source, Source::Fallback);
    assert!(a.direction != [0.0, 0.0]);
    let far = c.field().sample(
        *start
            .iter()
            .max_by(|p, q| {
                let d = |p: &[f64; 2]| c.field().distance_at_point(*p).unwrap();
                d(p).total_cmp(&d(q))
            })
            .unwrap(),
        Default::default(),
    );
    assert_eq!(Some(a.direction), far);
    // Once the long decision is over, the policy answers again.
    std::thread::sleep(Duration::from_millis(1600));
    let b = c.answer(&start, None).unwrap();
    assert_eq!(b.source, Source::Policy);
    assert_eq!(b.direction, [0.0, 1.0]);
}

#[test]
fn in_the_grid_world_a_long_plan_is_waited_for_by_holding() {
    let sim = SimParams {
        motion: Motion::Grid,
        ..SimParams::default()
    };
    let (_, _, start) = vessel(20);
    let start: Vec<[f64; 2]> = start.iter().map(|p| p.map(f64::round)).collect();
    let budget = Some(Duration::from_millis(20));
    let (mut c, _) = slow_controller_with(Duration::from_millis(600), budget, sim);
    let a = c.answer(&start, None).unwrap();
    assert_eq!((a.source, a.direction), (Source::Fallback, [0.0, 0.0]));
    std::thread::sleep(Duration::from_millis(700));
    let b = c.answer(&start, None).unwrap();
    assert_eq!(b.source, Source::Policy);
    assert!(
        b.direction[0].abs() < 1e-12 && b.direction[1] == 1.0,
        "snapped to down: {b:?}"
    );
}

#[test]
fn without_a_budget_every_answer_waits_for_the_policy() {
    let (_, _, start) = vessel(5);
    let (mut c, _) = slow_controller(Duration::from_millis(200), None);
    let t = Instant::now();
    let a = c.answer(&start, None).unwrap();
    assert!(t.elapsed() >= Duration::from_millis(200));
    assert_eq!((a.source, a.direction), (Source::Policy, [0.0, 1.0]));
}

#[test]
fn a_swarm_that_is_not_where_predicted_makes_the_policy_replan() {
    let (_, _, start) = vessel(10);
    let (mut c, replans) = slow_controller(Duration::ZERO, None);
    let a = c.answer(&start, None).unwrap();
    assert!(!a.replanned);
    // Moved as answered (one step down, where the way is free): no re-plan.
    let field = c.field().clone();
    let roll = SimParams::default().rollout(&field);
    let moved: Vec<[f64; 2]> = start
        .iter()
        .map(|&p| roll.step(p, a.direction, 1.0))
        .collect();
    assert!(!c.answer(&moved, None).unwrap().replanned);
    assert_eq!(replans.load(Ordering::SeqCst), 0);
    // Not moved at all (the rig paused): the policy is told to re-plan, once.
    let b = c.answer(&moved, None).unwrap();
    assert!(b.replanned);
    assert_eq!(replans.load(Ordering::SeqCst), 1);
    // A different swarm: re-plan again.
    assert!(c.answer(&start[..4], None).unwrap().replanned);
    assert_eq!(replans.load(Ordering::SeqCst), 2);
}

#[test]
fn the_target_is_solved_only_when_it_moves_and_checked_first() {
    let (solver, target, start) = vessel(10);
    let spec = PolicySpec::from_name("critical").unwrap();
    let budget = Some(Duration::from_millis(20));
    let mut c = Controller::new(
        solver,
        target,
        spec.build().unwrap(),
        SimParams::default(),
        budget,
    )
    .unwrap();
    c.answer(&start, Some(target.position)).unwrap();
    assert_eq!(c.solves(), 1, "the same target again is not solved again");
    // A target in a wall or off the map is refused at once; the old field stays.
    let err = c.answer(&start, Some([0.0, 0.0])).unwrap_err();
    assert!(matches!(err, CoreError::TargetInObstacle { .. }), "{err}");
    let err = c.answer(&start, Some([-50.0, 10.0])).unwrap_err();
    assert!(matches!(err, CoreError::TargetOutside { .. }), "{err}");
    assert_eq!(c.solves(), 1);
    // A real move is solved; meanwhile the answer is to hold, never the old field.
    let moved = start[3];
    let mut answers = vec![c.answer(&start, Some(moved)).unwrap()];
    assert_eq!(c.solves(), 2);
    while answers.last().unwrap().source == Source::Hold {
        answers.push(c.answer(&start, Some(moved)).unwrap());
        assert!(answers.len() < 10_000, "the solve never ended");
    }
    assert_eq!(c.solves(), 2);
    assert_eq!(c.field().target().position, moved);
    for a in &answers[..answers.len() - 1] {
        assert_eq!(a.direction, [0.0, 0.0]);
    }
}

#[test]
fn unusable_positions_are_counted_and_nothing_left_means_hold() {
    let (solver, target, start) = vessel(4);
    let spec = PolicySpec::from_name("critical").unwrap();
    let mut c = Controller::new(
        solver,
        target,
        spec.build().unwrap(),
        SimParams::default(),
        None,
    )
    .unwrap();
    // Off the map, in a wall (the corner is a wall), on the target, and one robot.
    let positions = [[-10.0, 5.0], [0.0, 0.0], target.position, start[0]];
    let a = c.answer(&positions, None).unwrap();
    assert_eq!((a.ignored, a.arrived, a.source), (2, 1, Source::Policy));
    let b = c.answer(&positions[..3], None).unwrap();
    assert_eq!((b.ignored, b.arrived), (2, 1));
    assert_eq!(
        (b.source, b.direction),
        (Source::Hold, [0.0, 0.0]),
        "nothing left to steer"
    );
    let err = c.answer(&[[f64::NAN, 1.0]], None).unwrap_err();
    assert!(err.to_string().contains("position 0"), "{err}");
    assert!(matches!(
        Controller::new(
            vessel(0).0,
            target,
            spec.build().unwrap(),
            SimParams::default(),
            Some(Duration::ZERO)
        ),
        Err(CoreError::InvalidParameter { name: "budget", .. })
    ));
}

#[test]
fn coordinates_far_outside_any_map_are_nowhere_not_a_crash() {
    let (solver, target, _) = vessel(0);
    let field = solver.solve(&target).unwrap();
    let roll = SimParams::default().rollout(&field);
    for p in [
        [-1e300, 5.0],
        [5.0, 1e300],
        [f64::MAX, f64::MIN],
        [9.3e18, -9.3e18],
    ] {
        assert_eq!(field.sample_with_distance(p), None, "{p:?}");
        assert_eq!(field.distance_at_point(p), None, "{p:?}");
        assert_eq!(field.sample(p, Default::default()), None, "{p:?}");
        let _ = roll.step(p, [1.0, 0.0], 1.0);
    }
}

/// Under `continue`, a swarm that is all in the target is held there rather than
/// steered out of it; one robot outside and the policy steers again.
#[test]
fn a_swarm_all_in_the_target_is_held_under_continue() {
    let (solver, target, _) = vessel(1);
    let sim = SimParams {
        arrival: Arrival::Continue,
        ..SimParams::default()
    };
    let field = solver.solve(&target).unwrap();
    let [x, y] = target.position;
    let inside: Vec<[f64; 2]> = [[0.0, 0.0], [2.0, 0.0], [0.0, 2.0], [-2.0, -1.0]]
        .iter()
        .map(|d| [x + d[0], y + d[1]])
        .filter(|&p| field.has_arrived(p))
        .collect();
    assert!(inside.len() >= 2, "robots inside the target: {inside:?}");
    let policy = PolicySpec::from_name("critical")
        .unwrap()
        .build::<2>()
        .unwrap();
    let mut c = Controller::new(solver, target, policy, sim, None).unwrap();
    for _ in 0..3 {
        let a = c.answer(&inside, None).unwrap();
        assert_eq!((a.direction, a.source), ([0.0; 2], Source::Hold));
        assert_eq!(a.arrived, inside.len());
    }
    let m = maps::vessel(100, 1).unwrap();
    let far = m.robots_uniform(50, 1, m.target_radius);
    let mut swarm = inside.clone();
    swarm.extend(far.iter().copied().find(|&p| !field.has_arrived(p)));
    let a = c.answer(&swarm, None).unwrap();
    assert_eq!(a.source, Source::Policy);
    assert_ne!(a.direction, [0.0; 2]);
}
