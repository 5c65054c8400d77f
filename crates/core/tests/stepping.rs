//! A run stepped by hand with `Swarm::start`, `sim::decide` and `sim::advance` (as a
//! live viewer steps it) is the run of `sim::simulate`, bit for bit.

use swarmsteer_core::maps;
use swarmsteer_core::motion::{Motion, RobotModel};
use swarmsteer_core::sim::{
    Driver, RobotState, SimParams, Swarm, advance, decide, simulate, spawn_in_regions,
};
use swarmsteer_core::steer::{GatherParams, PolicySpec};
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

/// `steps` steps by hand: the directions and the final swarm.
fn by_hand(
    field: &Field<2>,
    start_positions: &[[f64; 2]],
    spec: &PolicySpec,
    params: &SimParams,
    steps: usize,
) -> (Vec<[f64; 2]>, Swarm<2>) {
    let mut swarm = Swarm::new(field, start_positions.to_vec()).unwrap();
    let mut policy = spec.build::<2>().unwrap();
    swarm.start(field, params);
    let mut previous = None;
    let mut plan = Vec::new();
    for step in 0..steps {
        if !swarm.states.contains(&RobotState::Active) {
            break;
        }
        let u = decide(field, &swarm, &mut *policy, step, previous, params);
        advance(field, &mut swarm, u, step, params);
        plan.push(u);
        if u != [0.0; 2] {
            previous = Some(u);
        }
    }
    (plan, swarm)
}

#[test]
fn stepping_by_hand_is_simulate() {
    let field = branch_field();
    let regions = [[360.0, 30.0, 466.0, 80.0], [360.0, 240.0, 466.0, 290.0]];
    let robots = spawn_in_regions(&field, &regions, 120, 4).unwrap();
    let cases = [
        ("critical", Motion::Slide, 0.3, RobotModel::default()),
        (
            "mean-shift",
            Motion::Slide,
            0.0,
            RobotModel {
                speed_cv: 0.2,
                stick_wall: 0.002,
                ..RobotModel::default()
            },
        ),
        ("gather", Motion::Grid, 0.0, RobotModel::default()),
    ];
    for (name, motion, noise, model) in cases {
        let params = SimParams {
            max_steps: 150,
            noise,
            motion,
            robots: model,
            seed: 7,
            ..SimParams::default()
        };
        // Bridging the windows of gather's first plan takes minutes on this map's
        // large bitmaps in an unoptimised build, and is not what is tested here.
        let spec = match PolicySpec::from_name(name).unwrap() {
            PolicySpec::Gather(p) => PolicySpec::Gather(GatherParams {
                bridge_width: 0,
                ..p
            }),
            other => other,
        };
        let (plan, swarm) = by_hand(&field, &robots, &spec, &params, params.max_steps);
        let mut sim_swarm = Swarm::new(&field, robots.clone()).unwrap();
        let mut policy = spec.build::<2>().unwrap();
        let outcome = simulate(
            &field,
            &mut sim_swarm,
            Driver::Policy(&mut *policy),
            &params,
            |_, _, _| {},
        )
        .unwrap();
        let sim_plan: Vec<[f64; 2]> = outcome.steps.iter().map(|s| s.direction).collect();
        assert_eq!(plan, sim_plan, "{name}: the directions differ");
        assert_eq!(swarm.positions, sim_swarm.positions, "{name}: positions");
        assert_eq!(swarm.states, sim_swarm.states, "{name}: states");
        assert_eq!(swarm.speed, sim_swarm.speed, "{name}: speed factors");
    }
}

/// Every robot moved by `advance` is where one `Rollout::apply` of its move takes it,
/// also when it rests against a wall (a resting robot is not walked again), when the
/// caller moves robots between steps, and when the map changes under the swarm.
#[test]
fn robots_resting_against_a_wall_move_as_the_walk_says() {
    // A 90×60 room with a square block in the middle.
    let (w, h) = (90usize, 60usize);
    let free: Vec<bool> = (0..w * h)
        .map(|i| !((35..55).contains(&(i % w)) && (20..40).contains(&(i / w))))
        .collect();
    let solve = |free: &[bool]| {
        FieldSolver::new(
            swarmsteer_core::Grid2::new([w, h], free).unwrap(),
            FieldParams::default(),
        )
        .unwrap()
        .solve(&Target {
            position: [5.0, 5.0],
            radius: 2.0,
        })
        .unwrap()
    };
    let field = solve(&free);
    let params = SimParams::default();
    let start = spawn_in_regions(&field, &[[10.0, 10.0, 85.0, 55.0]], 300, 2).unwrap();
    let mut swarm = Swarm::new(&field, start).unwrap();
    swarm.start(&field, &params);
    // Into the walls for a long time (most robots come to rest), then along them.
    let pushes = [[-1.0, 0.0], [0.0, 1.0], [-0.6, 0.8], [0.0, 1.0]];
    let mut resting = 0;
    let mut check = |field: &Field<2>, swarm: &mut Swarm<2>, u: [f64; 2], step: usize| {
        let roll = params.rollout(field);
        let before = swarm.positions.clone();
        let states = swarm.states.clone();
        advance(field, swarm, u, step, &params);
        for i in 0..before.len() {
            if states[i] == RobotState::Active {
                let (q, _) = roll.apply(before[i], roll.velocity(u, swarm.speed[i]));
                assert_eq!(swarm.positions[i], q, "robot {i} at step {step}");
                resting += usize::from(q == before[i]);
            }
        }
    };
    for step in 0..400 {
        if step == 250 {
            // The caller moves a resting robot; it must not be taken for resting.
            let i = (0..swarm.positions.len())
                .find(|&i| swarm.states[i] == RobotState::Active)
                .unwrap();
            swarm.positions[i][1] -= 0.5;
        }
        check(&field, &mut swarm, pushes[step / 100], step);
    }
    // The same swarm on the map without the block: robots that rested against it
    // move on.
    let open = solve(&vec![true; w * h]);
    check(&open, &mut swarm, [-1.0, 0.0], 400);
    assert!(resting > 10_000, "few robots rested: {resting}");
}
