//! Grid-world physics, planners against the simulation, and the gathering policies.

use swarmsteer_core::maps;
use swarmsteer_core::motion::cells::{CellWorld, PairSteps};
use swarmsteer_core::motion::{Motion, Response, RobotModel};
use swarmsteer_core::sim::{Arrival, Driver, SimParams, Swarm, advance, simulate};
use swarmsteer_core::steer::{Gather, GatherParams, Policy, PolicySpec, evenly_spaced};
use swarmsteer_core::{Field, FieldParams, FieldSolver, Grid2, Pde, Target};

/// A field on a map drawn as rows of '.' (free) and '#' (wall).
fn field_of(rows: &[&str], target: [f64; 2], radius: f64) -> Field<2> {
    let free: Vec<bool> = rows
        .iter()
        .flat_map(|r| r.chars().map(|c| c != '#'))
        .collect();
    let g = Grid2::new([rows[0].len(), rows.len()], &free).unwrap();
    let params = FieldParams {
        pde: Pde::Harmonic,
        ..FieldParams::default()
    };
    FieldSolver::new(g, params)
        .unwrap()
        .solve(&Target {
            position: target,
            radius,
        })
        .unwrap()
}

fn grid_params(max_steps: usize) -> SimParams {
    SimParams {
        motion: Motion::Grid,
        arrival: Arrival::Continue,
        max_steps,
        ..SimParams::default()
    }
}

const E: [f64; 2] = [1.0, 0.0];
const SE: [f64; 2] = [
    std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
];
const W: [f64; 2] = [-1.0, 0.0];

#[test]
fn grid_moves_are_exact_blocked_robots_stay_and_merges_are_for_good() {
    let field = field_of(
        &["........", "...#....", "..#.....", "........"],
        [7.0, 3.0],
        0.0,
    );
    // Robot 0 is blocked by the wall at (3,1); robot 1 passes diagonally between the
    // touching walls (3,1) and (2,2); robot 2 starts off-centre and is settled.
    let start = vec![[2.0, 1.0], [2.0, 1.0], [0.3, 0.2]];
    let mut swarm = Swarm::new(&field, start).unwrap();
    let params = grid_params(10);
    let plan = [E, W, SE, E];
    simulate(
        &field,
        &mut swarm,
        Driver::Plan(&plan),
        &params,
        |_, _, _| {},
    )
    .unwrap();
    // E: (2,1) blocked → stays; (0,0) → (1,0). W: (2,1) → (1,1); (1,0) → (0,0).
    // SE: (1,1) → (2,2)? a wall: stays; (0,0) → (1,1): the two robots merge.
    // E: both (1,1) → (2,1).
    assert_eq!(swarm.positions[0], [2.0, 1.0]);
    assert_eq!(swarm.positions[1], [2.0, 1.0]);
    assert_eq!(swarm.positions[2], [2.0, 1.0]);

    // A diagonal passes between two diagonally touching wall cells.
    let mut swarm = Swarm::new(&field, vec![[2.0, 1.0]]).unwrap();
    simulate(
        &field,
        &mut swarm,
        Driver::Plan(&[SE]),
        &params,
        |_, _, _| {},
    )
    .unwrap();
    assert_eq!(swarm.positions[0], [3.0, 2.0]);
}

#[test]
fn grid_motion_refuses_what_it_cannot_model() {
    let base = grid_params(10);
    for (params, key) in [
        (
            SimParams {
                noise: 0.3,
                ..base.clone()
            },
            "noise",
        ),
        (
            SimParams {
                directions: Some(6),
                ..base.clone()
            },
            "directions",
        ),
        (
            SimParams {
                speed: 2.0,
                ..base.clone()
            },
            "speed",
        ),
    ] {
        let e = params.validate().unwrap_err().to_string();
        assert!(e.contains(key), "{e}");
    }
    assert!(
        SimParams {
            directions: Some(4),
            ..base
        }
        .validate()
        .is_ok()
    );
}

/// The generated 100² vessel tree with `n` robots spread over it.
fn vessel(n: usize) -> (Field<2>, Vec<[f64; 2]>) {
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
    let field = FieldSolver::new(m.canvas.into_grid(), params)
        .unwrap()
        .solve(&target)
        .unwrap();
    (field, start)
}

#[test]
fn the_planners_cell_world_moves_exactly_as_the_simulation() {
    let (field, start) = vessel(200);
    let params = grid_params(1);
    let world = CellWorld::new(&field, &evenly_spaced(8));
    let mut swarm = Swarm::new(&field, start.clone()).unwrap();
    let mut occ = world.occupied(start.iter().copied());
    let mut rng = 12345u64;
    for step in 0..300 {
        rng = rng
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        let m = (rng >> 33) as usize % 8;
        advance(&field, &mut swarm, world.direction(m), step, &params);
        occ = world.step(&occ, m);
        assert_eq!(
            world.occupied(swarm.positions.iter().copied()),
            occ,
            "step {step}"
        );
    }
    // Merges only: the number of occupied cells never grew.
    assert!(occ.len() < 200);
    assert_eq!(occ.counts.iter().sum::<u32>(), 200);
}

#[test]
fn planners_predict_the_simulated_slide_motion_with_the_robot_model() {
    // Offset response and speed spread: the rollout planners use is the simulation's.
    let (field, start) = vessel(50);
    let params = SimParams {
        robots: RobotModel {
            response: Response::Offset { angle_deg: 25.0 },
            speed_cv: 0.3,
            ..RobotModel::default()
        },
        max_steps: 1,
        ..SimParams::default()
    };
    let mut swarm = Swarm::new(&field, start.clone()).unwrap();
    swarm.assign_speeds(&params.robots, params.seed);
    let roll = params.rollout(&field);
    let mut qs = start;
    let mut done = vec![false; qs.len()];
    for step in 0..200 {
        let a = step as f64 * 0.05;
        let u = [a.cos(), a.sin()];
        advance(&field, &mut swarm, u, step, &params);
        roll.advance(&mut qs, &swarm.speed, &mut done, u);
        assert_eq!(qs, swarm.positions, "step {step}");
    }
}

fn gathered(field: &Field<2>, start: &[[f64; 2]], policy: &str) -> (Option<usize>, usize) {
    let mut p = PolicySpec::from_name(policy).unwrap().build::<2>().unwrap();
    gathered_by(field, start, p.as_mut())
}

fn gathered_by(
    field: &Field<2>,
    start: &[[f64; 2]],
    p: &mut dyn Policy<2>,
) -> (Option<usize>, usize) {
    let mut swarm = Swarm::new(field, start.to_vec()).unwrap();
    let out = simulate(
        field,
        &mut swarm,
        Driver::Policy(p),
        &grid_params(20_000),
        |_, _, _| {},
    )
    .unwrap();
    (out.steps_to(1.0), out.lower_bound)
}

#[test]
fn every_gathering_policy_gets_every_robot_into_the_target_at_once() {
    let (field, start) = vessel(64);
    let (dsp, bound) = gathered(&field, &start, "dsp");
    let dsp = dsp.expect("dsp is complete");
    assert!(dsp >= bound);
    for name in ["mte", "min-sum"] {
        let (steps, _) = gathered(&field, &start, name);
        assert!(steps.is_some(), "{name} did not gather");
    }
    // The pilot method is never worse than its first sequence (the escort rollout
    // here), which on this tree is already shorter than DSP.
    let (gather, _) = gathered(&field, &start, "gather");
    let gather = gather.expect("gather gathers");
    assert!(
        gather >= bound && gather <= dsp,
        "gather {gather}, dsp {dsp}"
    );
}

#[test]
fn gathering_is_deterministic() {
    let (field, start) = vessel(32);
    assert_eq!(
        gathered(&field, &start, "gather"),
        gathered(&field, &start, "gather")
    );
}

#[test]
fn no_gathering_beats_the_pair_bound_and_the_pair_table_is_optional() {
    let (field, start) = vessel(64);
    let world = CellWorld::new(&field, &evenly_spaced(8));
    let pairs = PairSteps::new(&world, 1 << 26).expect("a small map fits");
    let pair_bound = pairs
        .bound(&world.occupied(start.iter().copied()))
        .expect("every pair can be gathered") as usize;
    let with_pairs = gathered(&field, &start, "gather");
    assert!(
        pair_bound >= with_pairs.1,
        "the pair bound is the stronger one"
    );
    let mut single = Gather::<2>::new(GatherParams {
        pair_table_mb: 0,
        ..GatherParams::default()
    })
    .unwrap();
    let without = gathered_by(&field, &start, &mut single);
    for (steps, how) in [(with_pairs.0, "with"), (without.0, "without")] {
        let steps = steps.unwrap_or_else(|| panic!("gather {how} pairs did not gather"));
        assert!(steps >= pair_bound, "{how} pairs: {steps} < {pair_bound}");
    }
}

#[test]
fn the_slide_world_moves_robots_as_the_rollout_moves_its_cells_centres() {
    let (field, _) = vessel(1);
    let params = SimParams::default();
    let roll = params.rollout(&field);
    let dirs = evenly_spaced(8);
    let world = CellWorld::of_rollout(&roll, &dirs);
    assert!(!world.is_lattice() && world.serves_rollout(&roll, &dirs));
    let lattice = CellWorld::new(&field, &dirs);
    assert_eq!(world.cells(), lattice.cells());
    let mut slid = 0;
    for c in 0..world.cells() as u32 {
        let p = world.coords(c).map(|x| x as f64);
        for (m, &u) in dirs.iter().enumerate() {
            let want = world.cell_at(roll.step(p, u, 1.0)).unwrap_or(c);
            assert_eq!(world.next(c, m), want, "cell {c} move {m}");
            slid += usize::from(world.next(c, m) != lattice.next(c, m));
        }
        // Every cell can still be brought home.
        assert_ne!(world.to_target(c), swarmsteer_core::motion::cells::NONE);
    }
    // Sliding along walls moves robots the grid world holds.
    assert!(slid > 0);
    // A world for other motion is not reused.
    let grid = SimParams {
        motion: Motion::Grid,
        ..SimParams::default()
    };
    assert!(!world.serves_rollout(&grid.rollout(&field), &dirs));
}

#[test]
fn gather_brings_a_dispersed_swarm_home_under_slide_motion() {
    let (field, start) = vessel(48);
    let mut p = PolicySpec::from_name("gather")
        .unwrap()
        .build::<2>()
        .unwrap();
    let mut swarm = Swarm::new(&field, start).unwrap();
    let params = SimParams {
        max_steps: 3000,
        ..SimParams::default()
    };
    let out = simulate(
        &field,
        &mut swarm,
        Driver::Policy(p.as_mut()),
        &params,
        |_, _, _| {},
    )
    .unwrap();
    assert_eq!(out.reached, out.agents, "{} of {}", out.reached, out.agents);
}

#[test]
fn an_overall_memory_limit_bounds_the_pair_table_and_nothing_else() {
    let Ok(PolicySpec::Gather(defaults)) = PolicySpec::from_name("gather") else {
        panic!("gather is a policy");
    };
    let Ok(PolicySpec::Gather(p)) =
        PolicySpec::from_name("gather").map(|s| s.within_memory(100 << 20))
    else {
        panic!("gather stays gather");
    };
    assert_eq!(p.pair_table_mb, 100);
    assert_eq!(p.run_lengths, defaults.run_lengths);
    // A limit above the policy's own leaves it as it is.
    let Ok(PolicySpec::Gather(p)) =
        PolicySpec::from_name("gather").map(|s| s.within_memory(u64::MAX))
    else {
        panic!("gather stays gather");
    };
    assert_eq!(p, defaults);
    let critical = PolicySpec::from_name("critical").unwrap();
    assert_eq!(critical.clone().within_memory(1), critical);
}

#[test]
fn an_interactive_run_caps_the_first_polish_and_the_pair_table() {
    use swarmsteer_core::steer::{
        INTERACTIVE_BACKWARD_WIDTH, INTERACTIVE_PAIR_MB, INTERACTIVE_POLISH,
    };
    let Ok(PolicySpec::Gather(p)) = PolicySpec::from_name("gather").map(PolicySpec::interactive)
    else {
        panic!("gather stays gather");
    };
    assert_eq!(
        (
            p.polish_first,
            p.polish_lineages,
            p.pair_table_mb,
            p.backward_width,
            p.bridge_width
        ),
        (
            INTERACTIVE_POLISH,
            1,
            INTERACTIVE_PAIR_MB,
            INTERACTIVE_BACKWARD_WIDTH,
            0
        )
    );
    assert_eq!(p.run_lengths, GatherParams::default().run_lengths);
    // Budgets already below the caps are kept.
    let small = PolicySpec::Gather(GatherParams {
        polish_first: 10,
        polish_lineages: 1,
        pair_table_mb: 1,
        backward_width: 8,
        bridge_width: 0,
        ..GatherParams::default()
    });
    assert_eq!(small.clone().interactive(), small);
    let critical = PolicySpec::from_name("critical").unwrap();
    assert_eq!(critical.clone().interactive(), critical);
}

/// Under slide motion `gather` plans in an approximate cell world whose plans can stop
/// coming true (on this tree from its 68 tips every repaired plan promised the same
/// end for thousands of steps, and no robot came home); it then escorts the farthest
/// robot by its own desired direction, so every robot arrives.
#[test]
fn gather_under_slide_motion_escorts_when_its_plans_stall() {
    let m = maps::vessel(300, 1).unwrap();
    let start = m.robots_at_tips(136, 1);
    let target = Target {
        position: m.target,
        radius: m.target_radius,
    };
    let params = FieldParams {
        pde: Pde::Harmonic,
        ..FieldParams::default()
    };
    let field = FieldSolver::new(m.canvas.into_grid(), params)
        .unwrap()
        .solve(&target)
        .unwrap();
    let mut p = PolicySpec::from_name("gather")
        .unwrap()
        .build::<2>()
        .unwrap();
    let mut swarm = Swarm::new(&field, start).unwrap();
    let params = SimParams {
        max_steps: 3000,
        ..SimParams::default()
    };
    let out = simulate(
        &field,
        &mut swarm,
        Driver::Policy(p.as_mut()),
        &params,
        |_, _, _| {},
    )
    .unwrap();
    assert_eq!(out.reached, out.agents, "{} of {}", out.reached, out.agents);
}

#[test]
fn polishing_the_kept_sequence_makes_gathering_shorter_here() {
    // Local search over the whole kept sequence (on by default under grid motion).
    let (field, start) = vessel(64);
    let (polished, bound) = gathered(&field, &start, "gather");
    let mut plain = Gather::<2>::new(GatherParams {
        polish_first: 0,
        polish_step: 0,
        ..GatherParams::default()
    })
    .unwrap();
    let (unpolished, _) = gathered_by(&field, &start, &mut plain);
    let (polished, unpolished) = (polished.unwrap(), unpolished.unwrap());
    assert!(polished >= bound);
    assert!(
        polished < unpolished,
        "polished {polished}, unpolished {unpolished}"
    );
}

#[test]
fn the_backward_search_gives_a_shorter_first_plan_on_any_thread_count() {
    // Unpolished, so that the plans are the pilot's from its first sequence: the
    // backward search's (the default) or the escort rollout's.
    let (field, start) = vessel(64);
    let plan = |width: usize, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut p = Gather::<2>::new(GatherParams {
                polish_first: 0,
                polish_step: 0,
                backward_width: width,
                ..GatherParams::default()
            })
            .unwrap();
            gathered_by(&field, &start, &mut p)
        })
    };
    let (backward, bound) = plan(GatherParams::default().backward_width, 1);
    let (escort, _) = plan(0, 2);
    let (backward, escort) = (backward.unwrap(), escort.unwrap());
    assert!(backward >= bound);
    assert!(backward < escort, "backward {backward}, escort {escort}");
    assert_eq!(
        plan(GatherParams::default().backward_width, 3).0,
        Some(backward)
    );
}

#[test]
fn polishing_in_lineages_gathers_and_repeats_on_any_thread_count() {
    // Four local searches from the same plan, the better half going on each round.
    let (field, start) = vessel(64);
    let params = GatherParams {
        polish_first: 40,
        polish_step: 0,
        polish_lineages: 4,
        bridge_width: 0,
        ..GatherParams::default()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut p = Gather::<2>::new(params.clone()).unwrap();
            gathered_by(&field, &start, &mut p)
        })
    };
    let (one, bound) = run(1);
    let steps = one.expect("gathers every robot");
    assert!(steps >= bound);
    assert_eq!(run(3).0, Some(steps));
    let mut unpolished = Gather::<2>::new(GatherParams {
        polish_first: 0,
        polish_step: 0,
        bridge_width: 0,
        ..GatherParams::default()
    })
    .unwrap();
    let (plain, _) = gathered_by(&field, &start, &mut unpolished);
    assert!(steps < plain.unwrap(), "{steps} against {plain:?}");
    assert!(
        Gather::<2>::new(GatherParams {
            polish_lineages: 0,
            ..GatherParams::default()
        })
        .is_err()
    );
    for slack in [-0.1, 1.5, f64::NAN, f64::INFINITY] {
        let err = Gather::<2>::new(GatherParams {
            polish_slack: slack,
            ..GatherParams::default()
        })
        .err()
        .unwrap_or_else(|| panic!("polish_slack {slack} accepted"));
        assert!(err.to_string().contains("polish_slack"), "{err}");
    }
}
