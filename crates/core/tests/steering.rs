//! Simulation and steering: walls are never crossed, runs are deterministic, the
//! policies behave as documented.

use swarmsteer_core::maps;
use swarmsteer_core::motion::{Motion, RobotModel};
use swarmsteer_core::sim::{
    Arrival, Driver, RobotState, SimParams, Swarm, agents, simulate, slide, slide_path,
    spawn_in_regions,
};
use swarmsteer_core::steer::{
    MeanShift, MeanShiftParams, Policy, PolicySpec, StepContext, evenly_spaced,
};
use swarmsteer_core::{Field, FieldParams, FieldSolver, Target};

fn branch_field() -> Field<2> {
    let m = maps::branch();
    FieldSolver::new(m.canvas.into_grid(), FieldParams::default())
        .unwrap()
        .solve(&Target {
            position: m.target,
            radius: m.target_radius,
        })
        .unwrap()
}

fn leaves(field: &Field<2>, count: usize) -> Vec<[f64; 2]> {
    let regions = [
        [360.0, 30.0, 466.0, 80.0],
        [360.0, 100.0, 466.0, 150.0],
        [360.0, 170.0, 466.0, 220.0],
        [360.0, 240.0, 466.0, 290.0],
    ];
    spawn_in_regions(field, &regions, count, 2).unwrap()
}

/// Every straight leg of `path` lies in free space (sampled finely enough that no
/// pixel is skipped: the legs of one move are at most a few pixels long).
fn assert_legs_free(grid: &swarmsteer_core::Grid2, path: &[[f64; 2]]) {
    for w in path.windows(2) {
        let len = ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt();
        let samples = (len * 64.0).ceil().max(1.0) as usize;
        for s in 0..=samples {
            let t = s as f64 / samples as f64;
            let r = [
                w[0][0] + t * (w[1][0] - w[0][0]),
                w[0][1] + t * (w[1][1] - w[0][1]),
            ];
            assert!(
                grid.point_is_free(r),
                "leg {:?} -> {:?} crosses a wall at {r:?}",
                w[0],
                w[1]
            );
        }
    }
}

#[test]
fn random_moves_never_end_in_or_jump_over_a_wall() {
    let mut state = 12345u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    // Disks, and random pixel noise (thin walls, diagonal touching pixels, corridors).
    let disks = maps::scattered_disks(128, 40, 9);
    let mut grids = vec![(disks.canvas.into_grid(), disks.target)];
    for density in [0.15, 0.35] {
        let (w, h) = (64usize, 48usize);
        let free: Vec<bool> = (0..w * h).map(|_| next() > density).collect();
        let grid = swarmsteer_core::Grid2::new([w, h], &free).unwrap();
        let start = (0..w * h).find(|&i| free[i]).unwrap();
        grids.push((grid, [(start % w) as f64, (start / w) as f64]));
    }
    for (grid, start) in grids {
        let mut p = start;
        for i in 0..20000 {
            let reach = if i % 10 == 0 { 12.0 } else { 3.0 };
            let v = [reach * (2.0 * next() - 1.0), reach * (2.0 * next() - 1.0)];
            let (path, _) = slide_path(&grid, p, v);
            let q = *path.last().unwrap();
            assert_eq!(q, slide(&grid, p, v));
            assert!(grid.point_is_free(q), "{p:?} + {v:?} -> {q:?} is in a wall");
            assert_legs_free(&grid, &path);
            let walked: f64 = path
                .windows(2)
                .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
                .sum();
            assert!(
                walked <= (v[0] * v[0] + v[1] * v[1]).sqrt() + 1e-9,
                "sliding never lengthens a move: {p:?} + {v:?} -> {path:?}"
            );
            p = q;
        }
    }
}

#[test]
fn noisy_runs_are_deterministic_with_any_thread_count() {
    let field = branch_field();
    let start = leaves(&field, 300);
    let params = SimParams {
        noise: 0.3,
        seed: 11,
        max_steps: 300,
        ..SimParams::default()
    };
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut swarm = Swarm::new(&field, start.clone()).unwrap();
                let mut policy = PolicySpec::default().build::<2>().unwrap();
                let out = simulate(
                    &field,
                    &mut swarm,
                    Driver::Policy(policy.as_mut()),
                    &params,
                    |_, _, _| {},
                )
                .unwrap();
                (
                    out.steps.iter().map(|s| s.direction).collect::<Vec<_>>(),
                    swarm.positions,
                )
            })
    };
    let a = run(1);
    let b = run(2);
    assert_eq!(a.0, b.0, "same plan");
    assert_eq!(a.1, b.1, "same positions");
    let other = {
        let mut swarm = Swarm::new(&field, start.clone()).unwrap();
        let p = SimParams {
            seed: 12,
            ..params.clone()
        };
        simulate(&field, &mut swarm, Driver::Plan(&a.0), &p, |_, _, _| {}).unwrap();
        swarm.positions
    };
    assert_ne!(other, a.1, "another seed, other noise");
}

#[test]
fn lookahead_brings_the_branch_swarm_home_faster_than_mean_shift() {
    let field = branch_field();
    let start = leaves(&field, 200);
    let params = SimParams {
        max_steps: 3000,
        ..SimParams::default()
    };
    let steps_to_all = |spec: PolicySpec| {
        let mut swarm = Swarm::new(&field, start.clone()).unwrap();
        let mut p = spec.build::<2>().unwrap();
        let out = simulate(
            &field,
            &mut swarm,
            Driver::Policy(p.as_mut()),
            &params,
            |_, _, _| {},
        )
        .unwrap();
        assert!(swarm.states.iter().all(|s| *s != RobotState::Unreachable));
        out.steps_to(1.0)
    };
    let ours =
        steps_to_all(PolicySpec::from_name("lookahead").unwrap()).expect("every robot arrives");
    let paper = steps_to_all(PolicySpec::from_name("mean-shift").unwrap())
        .expect("mean-shift arrives on the branch");
    assert!(ours < paper, "lookahead {ours} vs mean-shift {paper}");
    assert_eq!(
        steps_to_all(PolicySpec::Average),
        None,
        "the naive average stalls, as in the paper"
    );
}

#[test]
fn policies_return_unit_vectors_and_respect_a_discrete_actuator() {
    let field = branch_field();
    let start = leaves(&field, 100);
    let swarm = Swarm::new(&field, start).unwrap();
    let agents = agents(&field, &swarm, Default::default());
    let allowed: Vec<[f64; 2]> = evenly_spaced(6);
    for name in PolicySpec::NAMES {
        for allowed in [&[][..], &allowed[..]] {
            let mut p = PolicySpec::from_name(name).unwrap().build::<2>().unwrap();
            let ctx = StepContext {
                field: &field,
                agents: &agents,
                step: 0,
                previous: None,
                speed: 1.0,
                allowed,
                seed: 3,
                motion: Motion::Slide,
                robots: RobotModel::default(),
                arrival: Arrival::Absorb,
                factors: &[],
                deadline: None,
            };
            let u = swarmsteer_core::steer::snap(p.direction(&ctx), allowed);
            let n = u[0].hypot(u[1]);
            assert!((n - 1.0).abs() < 1e-9, "{name}: {u:?}");
            if !allowed.is_empty() {
                assert!(
                    allowed
                        .iter()
                        .any(|a| (a[0] - u[0]).abs() < 1e-12 && (a[1] - u[1]).abs() < 1e-12),
                    "{name}: {u:?}"
                );
            }
        }
    }
}

#[test]
fn mean_shift_follows_the_weighted_majority_within_its_window() {
    let field = branch_field();
    // 30 robots want to go left, 10 want to go right: the mean is the left group's.
    let mk = |i: usize, d: [f64; 2]| swarmsteer_core::steer::Agent {
        index: i,
        position: [100.0, 160.0],
        desired: d,
        remaining: 50.0,
        initial: 100.0,
        on_boundary: false,
    };
    let mut agents: Vec<_> = (0..30)
        .map(|i| mk(i, [-1.0, 0.05 * (i % 3) as f64 - 0.05]))
        .collect();
    agents.extend((30..40).map(|i| mk(i, [1.0, 0.0])));
    for a in &mut agents {
        let n = a.desired[0].hypot(a.desired[1]);
        a.desired = [a.desired[0] / n, a.desired[1] / n];
    }
    let mut ms = MeanShift::new(MeanShiftParams::default()).unwrap();
    let ctx = StepContext {
        field: &field,
        agents: &agents,
        step: 5,
        previous: Some([-0.8, 0.6]),
        speed: 1.0,
        allowed: &[],
        seed: 0,
        motion: Motion::Slide,
        robots: RobotModel::default(),
        arrival: Arrival::Absorb,
        factors: &[],
        deadline: None,
    };
    let u = ms.direction(&ctx);
    assert!(u[0] < -0.99, "{u:?}");
    assert!(
        ms.last_iterations <= 20,
        "converges quickly: {}",
        ms.last_iterations
    );
    // The right group alone wins when the window starts there.
    let ctx = StepContext {
        previous: Some([1.0, 0.0]),
        ..ctx
    };
    assert!(ms.direction(&ctx)[0] > 0.99);
    assert!(
        MeanShift::new(MeanShiftParams {
            window_deg: f64::NAN,
            ..Default::default()
        })
        .is_err()
    );
}

#[test]
fn arrived_robots_may_leave_again_under_continue() {
    let field = branch_field();
    let start = vec![[35.0, 160.0], [300.0, 100.0]];
    let plan = vec![[1.0, 0.0]; 40];
    for (arrival, expect) in [(Arrival::Absorb, 1), (Arrival::Continue, 0)] {
        let mut swarm = Swarm::new(&field, start.clone()).unwrap();
        let p = SimParams {
            arrival,
            max_steps: 40,
            ..SimParams::default()
        };
        let out = simulate(&field, &mut swarm, Driver::Plan(&plan), &p, |_, _, _| {}).unwrap();
        assert_eq!(out.reached, expect, "{arrival:?}");
    }
}

#[test]
fn the_escort_rule_takes_over_after_the_patience_runs_out() {
    use swarmsteer_core::steer::{Agent, EscortParams, Escorted};
    struct Stuck;
    impl Policy<2> for Stuck {
        fn name(&self) -> &'static str {
            "stuck"
        }
        fn direction(&mut self, _: &StepContext<'_, 2>) -> [f64; 2] {
            [0.0, -1.0]
        }
    }
    let field = branch_field();
    let agent = |index, remaining, desired| Agent {
        index,
        position: [100.0, 160.0],
        desired,
        remaining,
        initial: 200.0,
        on_boundary: false,
    };
    let agents = [
        agent(0, 80.0, [1.0, 0.0]),
        agent(1, 30.0, [-1.0, 0.0]),
        agent(2, 50.0, [0.0, 1.0]),
    ];
    let mut p = Escorted::new(Box::new(Stuck), EscortParams { patience: 10 });
    for step in 0..10 {
        let ctx = StepContext {
            field: &field,
            agents: &agents,
            step,
            previous: None,
            speed: 1.0,
            allowed: &[],
            seed: 0,
            motion: Motion::Slide,
            robots: RobotModel::default(),
            arrival: Arrival::Absorb,
            factors: &[],
            deadline: None,
        };
        assert_eq!(
            p.direction(&ctx),
            [0.0, -1.0],
            "the wrapped policy while it has patience (step {step})"
        );
    }
    let ctx = StepContext {
        field: &field,
        agents: &agents,
        step: 10,
        previous: None,
        speed: 1.0,
        allowed: &[],
        seed: 0,
        motion: Motion::Slide,
        robots: RobotModel::default(),
        arrival: Arrival::Absorb,
        factors: &[],
        deadline: None,
    };
    assert_eq!(
        p.direction(&ctx),
        [-1.0, 0.0],
        "escorts the robot nearest to the target"
    );
    // Once that robot has arrived (it is no longer an agent), the wrapped policy resumes.
    let rest = [agents[0], agents[2]];
    let ctx = StepContext {
        agents: &rest,
        step: 11,
        ..ctx
    };
    assert_eq!(p.direction(&ctx), [0.0, -1.0]);
}

#[test]
fn short_moves_along_walls_never_cross_them() {
    // Moves of at most one pixel per axis take the fast path when no wall is near;
    // near one, a move may turn round a corner: each of its legs is straight and free.
    let m = maps::scattered_disks(96, 30, 4);
    let grid = m.canvas.into_grid();
    let mut state = 777u64;
    let mut next = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut p = m.target;
    for _ in 0..50000 {
        let v = [2.0 * next() - 1.0, 2.0 * next() - 1.0];
        let (path, _) = slide_path(&grid, p, v);
        let q = *path.last().unwrap();
        assert_eq!(q, slide(&grid, p, v));
        assert!(grid.point_is_free(q), "{p:?} + {v:?} -> {q:?} is in a wall");
        assert_legs_free(&grid, &path);
        p = q;
    }
}

#[test]
fn stuck_robots_stay_put_and_leave_the_steering() {
    let field = branch_field();
    let start = leaves(&field, 60);
    let params = SimParams {
        max_steps: 400,
        noise: 0.2,
        seed: 3,
        robots: RobotModel {
            stick_anywhere: 0.01,
            ..RobotModel::default()
        },
        ..SimParams::default()
    };
    let mut swarm = Swarm::new(&field, start).unwrap();
    let mut policy = PolicySpec::default().build::<2>().unwrap();
    let mut pinned: Vec<Option<[f64; 2]>> = vec![None; 60];
    let out = simulate(
        &field,
        &mut swarm,
        Driver::Policy(policy.as_mut()),
        &params,
        |_, s, _| {
            for (i, st) in s.states.iter().enumerate() {
                if *st == RobotState::Stuck {
                    let p = *pinned[i].get_or_insert(s.positions[i]);
                    assert_eq!(p, s.positions[i], "stuck robot {i} moved");
                }
            }
        },
    )
    .unwrap();
    let stuck = pinned.iter().filter(|p| p.is_some()).count();
    assert_eq!(out.stuck, stuck);
    // About 1 − 0.99^T of them stick; some do, not all.
    assert!(stuck > 5 && stuck < 60, "{stuck} stuck");
    assert!(agents(&field, &swarm, params.sampling).len() <= 60 - stuck - out.reached);
}

#[test]
fn an_offset_response_turns_every_move() {
    use swarmsteer_core::sim::{Response, RobotModel};
    let g = swarmsteer_core::Grid2::new([40, 40], &[true; 1600]).unwrap();
    let field = FieldSolver::new(g, FieldParams::default())
        .unwrap()
        .solve(&Target::point([2.0, 2.0]))
        .unwrap();
    let params = SimParams {
        robots: RobotModel {
            response: Response::Offset { angle_deg: 90.0 },
            ..RobotModel::default()
        },
        max_steps: 10,
        ..SimParams::default()
    };
    let mut swarm = Swarm::new(&field, vec![[20.0, 20.0]]).unwrap();
    let plan = vec![[1.0, 0.0]; 10];
    simulate(
        &field,
        &mut swarm,
        Driver::Plan(&plan),
        &params,
        |_, _, _| {},
    )
    .unwrap();
    let p = swarm.positions[0];
    assert!(
        (p[0] - 20.0).abs() < 1e-9 && (p[1] - 30.0).abs() < 1e-9,
        "{p:?}"
    );
}
