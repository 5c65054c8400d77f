//! The critical-path policy: it brings every robot home, faster than mean-shift, with
//! and without noise, with a discrete actuator, deterministically.

use swarmsteer_core::maps::Canvas;
use swarmsteer_core::sim::{
    Driver, RobotState, RunOutcome, SimParams, Swarm, simulate, spawn_in_regions,
};
use swarmsteer_core::steer::{Critical, CriticalParams, Policy, PolicySpec, StepContext};
use swarmsteer_core::{Field, FieldParams, FieldSolver, Target};

/// A 96² open square with seven round obstacles between the robots (on the left)
/// and the target (on the right): pockets in front of the swarm.
fn pockets() -> (Field<2>, Vec<[f64; 2]>) {
    let mut c = Canvas::new(96, 96, true);
    for (x, y, r) in [
        (51.0, 53.0, 8.0),
        (51.0, 49.0, 6.0),
        (37.0, 49.0, 7.0),
        (68.0, 14.0, 5.0),
        (33.0, 74.0, 7.0),
        (30.0, 89.0, 8.0),
        (61.0, 58.0, 5.0),
    ] {
        c.disk([x, y], r, false);
    }
    let field = FieldSolver::new(c.into_grid(), FieldParams::default())
        .unwrap()
        .solve(&Target {
            position: [86.0, 48.0],
            radius: 4.0,
        })
        .unwrap();
    let start = spawn_in_regions(&field, &[[2.0, 2.0, 20.0, 94.0]], 60, 4).unwrap();
    (field, start)
}

fn run(
    field: &Field<2>,
    start: &[[f64; 2]],
    policy: &mut dyn Policy<2>,
    params: &SimParams,
) -> (RunOutcome<2>, Swarm<2>) {
    let mut swarm = Swarm::new(field, start.to_vec()).unwrap();
    let out = simulate(
        field,
        &mut swarm,
        Driver::Policy(policy),
        params,
        |_, _, _| {},
    )
    .unwrap();
    (out, swarm)
}

fn steps_to_all(spec: &PolicySpec, noise: f64) -> Option<usize> {
    let (field, start) = pockets();
    let params = SimParams {
        noise,
        seed: 5,
        max_steps: 700,
        ..SimParams::default()
    };
    let mut p = spec.build::<2>().unwrap();
    let (out, swarm) = run(&field, &start, p.as_mut(), &params);
    assert!(swarm.states.iter().all(|s| *s != RobotState::Unreachable));
    out.steps_to(1.0)
}

#[test]
fn critical_is_the_default_and_beats_mean_shift_among_pockets() {
    assert_eq!(PolicySpec::default().name(), "critical");
    let ours = steps_to_all(&PolicySpec::default(), 0.0).expect("every robot arrives");
    let paper = steps_to_all(&PolicySpec::from_name("mean-shift").unwrap(), 0.0)
        .expect("mean-shift arrives here too, slowly");
    // Since robots slide along the disks as smooth walls, mean-shift gets round them
    // much faster (294 steps instead of 553); critical still wins.
    assert!(ours < paper, "critical {ours} vs mean-shift {paper} steps");
    assert!(
        steps_to_all(&PolicySpec::default(), 0.3).is_some(),
        "every robot arrives under noise σ = 0.3"
    );
}

/// Checks every direction the policy returns.
struct Checked {
    inner: Critical<2>,
    allowed: Vec<[f64; 2]>,
    calls: usize,
}

impl Policy<2> for Checked {
    fn name(&self) -> &'static str {
        "checked"
    }

    fn direction(&mut self, ctx: &StepContext<'_, 2>) -> [f64; 2] {
        let u = self.inner.direction(ctx);
        assert!((u[0].hypot(u[1]) - 1.0).abs() < 1e-9, "unit: {u:?}");
        if !self.allowed.is_empty() {
            assert!(
                self.allowed
                    .iter()
                    .any(|a| (a[0] - u[0]).abs() < 1e-12 && (a[1] - u[1]).abs() < 1e-12),
                "step {}: {u:?} is not an allowed direction",
                ctx.step
            );
        }
        self.calls += 1;
        u
    }
}

#[test]
fn critical_respects_a_discrete_actuator_and_still_brings_everyone_home() {
    let (field, start) = pockets();
    for directions in [None, Some(6)] {
        let params = SimParams {
            directions,
            max_steps: 900,
            ..SimParams::default()
        };
        let allowed = match directions {
            Some(n) => swarmsteer_core::steer::evenly_spaced(n),
            None => Vec::new(),
        };
        let mut p = Checked {
            inner: Critical::new(CriticalParams::default()).unwrap(),
            allowed,
            calls: 0,
        };
        let (out, _) = run(&field, &start, &mut p, &params);
        assert!(p.calls > 0);
        assert_eq!(out.reached, out.agents, "{directions:?}");
    }
}

#[test]
fn critical_is_deterministic_with_any_thread_count() {
    let (field, start) = pockets();
    let params = SimParams {
        noise: 0.3,
        seed: 9,
        max_steps: 120,
        ..SimParams::default()
    };
    let go = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut p = Critical::new(CriticalParams::default()).unwrap();
                let (out, swarm) = run(&field, &start, &mut p, &params);
                (
                    out.steps.iter().map(|s| s.direction).collect::<Vec<_>>(),
                    swarm.positions,
                )
            })
    };
    assert_eq!(go(1), go(2));
}

#[test]
fn critical_parameters_are_checked() {
    let bad = [
        CriticalParams {
            horizons: vec![],
            ..Default::default()
        },
        CriticalParams {
            sample: 0,
            ..Default::default()
        },
        CriticalParams {
            max_weight: -1.0,
            ..Default::default()
        },
        CriticalParams {
            escort_slack: 0.0,
            ..Default::default()
        },
    ];
    for p in bad {
        assert!(Critical::<2>::new(p.clone()).is_err(), "{p:?}");
    }
    assert_eq!(
        PolicySpec::from_name("critical").unwrap(),
        PolicySpec::Critical(CriticalParams::default())
    );
}
