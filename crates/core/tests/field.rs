//! Numerical truths of the governing field.

use swarmsteer_core::field::{StreamlineEnd, reach_fraction, trace};
use swarmsteer_core::maps::{self, BuiltinMap};
use swarmsteer_core::{
    Boundary, Field, FieldParams, FieldSolver, Grid2, Pde, Sampling, SolverKind, Target,
};

fn params(pde: Pde, solver: SolverKind) -> FieldParams {
    FieldParams {
        pde,
        solver,
        ..FieldParams::default()
    }
}

/// A 96×80 map with round obstacles (big enough for a multigrid hierarchy).
fn disks() -> BuiltinMap {
    let mut m = maps::scattered_disks(96, 14, 5);
    // Make it non-square to catch axis mix-ups.
    m.canvas.free.truncate(96 * 80);
    m.canvas.height = 80;
    m.target = [86.0, 40.0];
    m
}

fn max_rel_diff(a: &[f64], b: &[f64]) -> f64 {
    let scale = b
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .filter(|(x, y)| x.is_finite() || y.is_finite())
        .map(|(x, y)| (x - y).abs() / scale)
        .fold(0.0, f64::max)
}

fn check_polynomial(pde: Pde, f: impl Fn(f64, f64) -> f64 + Copy) {
    let grid = disks().canvas.into_grid();
    let [w, _] = grid.shape();
    for solver in [SolverKind::Multigrid, SolverKind::Direct] {
        let s = FieldSolver::new(
            grid.clone(),
            FieldParams {
                tolerance: Some(1e-13),
                ..params(pde, solver)
            },
        )
        .unwrap();
        assert_eq!(s.levels() > 1, solver == SolverKind::Multigrid);
        let (phi, report) = s.solve_dirichlet(|c| f(c[0] as f64, c[1] as f64)).unwrap();
        assert!(report.unknowns > 1000);
        let exact: Vec<f64> = (0..phi.len())
            .map(|i| {
                if phi[i].is_finite() {
                    f((i % w) as f64, (i / w) as f64)
                } else {
                    f64::NAN
                }
            })
            .collect();
        let err = max_rel_diff(&phi, &exact);
        assert!(
            err < 1e-10,
            "{pde:?} {solver:?}: max relative error {err:e}"
        );
    }
}

#[test]
fn harmonic_solver_reproduces_a_discrete_harmonic_cubic() {
    // x³ − 3xy² and x² − y² are exactly harmonic on the 5-point stencil.
    check_polynomial(Pde::Harmonic, |x, y| {
        (x * x * x - 3.0 * x * y * y) / 1000.0 + x * x - y * y
    });
}

#[test]
fn biharmonic_solver_reproduces_a_discrete_biharmonic_quadratic() {
    // x² + y² is not harmonic (Δ = 4) but is biharmonic.
    check_polynomial(Pde::Biharmonic, |x, y| {
        x * x + y * y + (x * x * x - 3.0 * x * y * y) / 500.0
    });
}

#[test]
fn harmonic_field_obeys_the_maximum_principle() {
    let m = maps::branch();
    let grid = m.canvas.into_grid();
    let field = FieldSolver::new(grid.clone(), params(Pde::Harmonic, SolverKind::Multigrid))
        .unwrap()
        .solve(&Target::point(m.target))
        .unwrap();
    let [w, h] = grid.shape();
    let mut boundary_max = 0.0f64;
    for y in 0..h as isize {
        for x in 0..w as isize {
            if grid.is_boundary([x, y]) {
                boundary_max = boundary_max.max(field.phi_at([x, y]).unwrap());
            }
        }
    }
    let phi = field.phi_array();
    let finite: Vec<f64> = phi.into_iter().filter(|v| v.is_finite()).collect();
    let (lo, hi) = finite
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    assert_eq!(lo, 0.0, "the target holds the minimum");
    assert!(
        hi <= boundary_max + 1e-9,
        "interior maximum {hi} above boundary maximum {boundary_max}"
    );
}

#[test]
fn direct_and_multigrid_solvers_agree() {
    for m in [maps::branch(), disks()] {
        let grid = m.canvas.clone().into_grid();
        for pde in [Pde::Harmonic, Pde::Biharmonic] {
            for boundary in [Boundary::Distance, Boundary::Constant] {
                let solve = |solver| {
                    FieldSolver::new(
                        grid.clone(),
                        FieldParams {
                            boundary,
                            ..params(pde, solver)
                        },
                    )
                    .unwrap()
                    .solve(&Target {
                        position: m.target,
                        radius: 3.0,
                    })
                    .unwrap()
                };
                let mg = solve(SolverKind::Multigrid);
                let direct = solve(SolverKind::Direct);
                assert!(mg.stats().iterations > 0 && direct.stats().iterations == 0);
                let d = max_rel_diff(&mg.phi_array(), &direct.phi_array());
                assert!(
                    d < 1e-8,
                    "{} {pde:?} {boundary:?}: relative difference {d:e}",
                    m.name
                );
                assert!(mg.stats().residual < 1e-7);
            }
        }
    }
}

#[test]
fn biharmonic_streamlines_reach_the_target_from_every_node() {
    for (m, stride) in [(disks(), 1), (maps::branch(), 2), (maps::serpentine(), 3)] {
        let grid = m.canvas.clone().into_grid();
        let field = FieldSolver::new(grid, FieldParams::default())
            .unwrap()
            .solve(&Target::point(m.target))
            .unwrap();
        let (reached, traced) = reach_fraction(&field, stride, 0.5, Sampling::Bilinear);
        assert!(traced > 1000, "{}: {traced}", m.name);
        assert_eq!(
            reached,
            traced,
            "{}: {} of {traced} streamlines stall",
            m.name,
            traced - reached
        );
    }
}

#[test]
fn harmonic_streamlines_stall_at_dead_ends_and_the_guard_removes_them() {
    for (m, stride) in [(maps::branch(), 3), (maps::serpentine(), 4)] {
        let grid = m.canvas.clone().into_grid();
        let fraction = |guard| {
            let p = FieldParams {
                pde: Pde::Harmonic,
                geodesic_guard_deg: guard,
                ..FieldParams::default()
            };
            let field = FieldSolver::new(grid.clone(), p)
                .unwrap()
                .solve(&Target::point(m.target))
                .unwrap();
            let (r, t) = reach_fraction(&field, stride, 0.5, Sampling::Bilinear);
            r as f64 / t as f64
        };
        let paper = fraction(None);
        let guarded = fraction(Some(45.0));
        println!(
            "harmonic field, {} map: {:.1} % of streamlines arrive; with a 45° guard {:.1} %",
            m.name,
            100.0 * paper,
            100.0 * guarded
        );
        assert!(
            paper < 0.5,
            "{}: the harmonic field's dead ends: {paper}",
            m.name
        );
        assert_eq!(guarded, 1.0, "{}: guarded", m.name);
    }
}

fn field_of(m: &BuiltinMap, pde: Pde) -> Field<2> {
    FieldSolver::new(
        m.canvas.clone().into_grid(),
        params(pde, SolverKind::Multigrid),
    )
    .unwrap()
    .solve(&Target::point(m.target))
    .unwrap()
}

#[test]
fn sampling_at_a_node_returns_the_node_value_and_directions_are_unit() {
    let m = disks();
    let field = field_of(&m, Pde::Biharmonic);
    let [w, h] = field.grid().shape();
    for y in (0..h as isize).step_by(3) {
        for x in (0..w as isize).step_by(3) {
            let Some(d) = field.direction_at([x, y]) else {
                continue;
            };
            if !field.is_reachable([x, y]) {
                assert!(d[0].is_nan());
                continue;
            }
            for s in [Sampling::Bilinear, Sampling::Cell, Sampling::Idw { k: 24 }] {
                assert_eq!(
                    field.sample([x as f64, y as f64], s),
                    Some(d),
                    "{s:?} at ({x},{y})"
                );
            }
            let n = d[0].hypot(d[1]);
            assert!(
                field.is_target_node([x, y]) || (n - 1.0).abs() < 1e-12,
                "|f| = {n} at ({x},{y})"
            );
            // Between nodes: unit vectors, never NaN.
            for s in [Sampling::Bilinear, Sampling::Cell, Sampling::Idw { k: 24 }] {
                if let Some(v) = field.sample([x as f64 + 0.3, y as f64 - 0.2], s) {
                    let n = v[0].hypot(v[1]);
                    assert!(n == 0.0 || (n - 1.0).abs() < 1e-12, "{s:?}: {v:?}");
                }
            }
        }
    }
}

#[test]
fn sampling_never_blends_across_a_wall() {
    // A corridor folded around a one-pixel wall: above the wall robots go right,
    // below it they go left (the target is at the lower-left end).
    let (w, h) = (40, 9);
    let mut free = vec![true; w * h];
    for x in 0..w - 3 {
        free[4 * w + x] = false; // wall at y = 4 from x = 0 to 36
    }
    let grid = Grid2::new([w, h], &free).unwrap();
    let field = FieldSolver::new(grid, FieldParams::default())
        .unwrap()
        .solve(&Target::point([1.0, 7.0]))
        .unwrap();
    for x in 3..30 {
        for s in [Sampling::Bilinear, Sampling::Cell, Sampling::Idw { k: 24 }] {
            let above = field.sample([x as f64 + 0.5, 3.4], s).unwrap();
            let below = field.sample([x as f64 + 0.5, 4.6], s).unwrap();
            assert!(above[0] > 0.5, "{s:?} above the wall at x={x}: {above:?}");
            assert!(below[0] < -0.5, "{s:?} below the wall at x={x}: {below:?}");
        }
    }
    assert_eq!(
        field.sample([10.0, 4.2], Sampling::Bilinear),
        None,
        "inside the wall"
    );
}

#[test]
fn a_target_disk_is_all_zero_and_unreachable_pockets_are_reported() {
    let mut m = disks();
    // A sealed pocket: a ring of obstacle around (10, 10).
    let w = m.canvas.width;
    for y in 4..17 {
        for x in 4..17 {
            let r = ((x as f64 - 10.0).powi(2) + (y as f64 - 10.0).powi(2)).sqrt();
            m.canvas.free[y * w + x] = !(5.0..6.5).contains(&r);
        }
    }
    let grid = m.canvas.into_grid();
    let field = FieldSolver::new(grid, FieldParams::default())
        .unwrap()
        .solve(&Target {
            position: m.target,
            radius: 4.0,
        })
        .unwrap();
    let st = field.stats();
    assert!(st.target_nodes >= 45, "{}", st.target_nodes);
    assert!(
        st.unreachable_nodes >= 69,
        "the pocket's pixels: {}",
        st.unreachable_nodes
    );
    assert!(field.phi_at([10, 10]).unwrap().is_nan());
    assert!(field.distance_array()[10 * w + 10].is_nan());
    for dy in -4..=4isize {
        for dx in -4..=4isize {
            let c = [86 + dx, 40 + dy];
            if field.is_target_node(c) {
                assert_eq!(field.phi_at(c), Some(0.0));
                assert_eq!(field.direction_at(c), Some([0.0, 0.0]));
            }
        }
    }
}

#[test]
fn a_new_target_on_a_prepared_map_equals_a_fresh_solve() {
    let m = maps::branch();
    let grid = m.canvas.clone().into_grid();
    let solver = FieldSolver::new(grid.clone(), FieldParams::default()).unwrap();
    let _first = solver.solve(&Target::point(m.target)).unwrap();
    let moved = Target::point([300.0, 97.0]);
    let again = solver.solve(&moved).unwrap();
    let fresh = FieldSolver::new(grid, FieldParams::default())
        .unwrap()
        .solve(&moved)
        .unwrap();
    let same = again
        .phi_array()
        .iter()
        .zip(fresh.phi_array())
        .all(|(a, b)| a.to_bits() == b.to_bits());
    assert!(
        same,
        "re-solving on a prepared map differs from a fresh solve"
    );
    assert!(matches!(
        trace(&again, [450.0, 275.0], 0.5, Sampling::Bilinear),
        StreamlineEnd::Reached { .. }
    ));
}

/// Two rooms with no door between them: a target in one leaves every row of the
/// other without unknowns. Solving for the top room and then for the bottom one
/// (the solver keeps its work vectors between solves) gives, bit for bit, what a
/// fresh solver gives, for both operators and warm re-solves alike.
#[test]
fn solves_in_turn_on_disjoint_rooms_equal_fresh_solves() {
    let (w, h) = (90, 80);
    let free: Vec<bool> = (0..w * h).map(|i| !(38..42).contains(&(i / w))).collect();
    let grid = std::sync::Arc::new(Grid2::new([w, h], &free).unwrap());
    let (top, bottom) = (Target::point([20.0, 10.0]), Target::point([70.0, 70.0]));
    for pde in [Pde::Harmonic, Pde::Biharmonic] {
        let p = params(pde, SolverKind::Multigrid);
        let solver = FieldSolver::new(grid.clone(), p.clone()).unwrap();
        let first = solver.solve(&top).unwrap();
        let second = solver.solve(&bottom).unwrap();
        let warm = solver.retarget(&second, &top).unwrap();
        let fresh = |t: &Target<2>| {
            FieldSolver::new(grid.clone(), p.clone())
                .unwrap()
                .solve(t)
                .unwrap()
        };
        let fresh_warm = FieldSolver::new(grid.clone(), p.clone())
            .unwrap()
            .retarget(&second, &top)
            .unwrap();
        let differing = |a: &Field<2>, b: &Field<2>| {
            let (a, b) = (a.phi_array(), b.phi_array());
            a.iter()
                .zip(&b)
                .filter(|(x, y)| x.to_bits() != y.to_bits())
                .count()
        };
        assert!(
            second.stats().unreachable_nodes > 0,
            "{pde:?}: the rooms must be apart"
        );
        for (name, a, b) in [
            ("first solve", &first, &fresh(&top)),
            ("the other room", &second, &fresh(&bottom)),
            ("warm re-solve", &warm, &fresh_warm),
        ] {
            assert_eq!(
                differing(a, b),
                0,
                "{pde:?}, {name}: values differ from a fresh solver's"
            );
        }
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let m = disks();
    let solve = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let f = field_of(&m, Pde::Biharmonic);
                (f.phi_array(), f.direction_array(), f.stats().iterations)
            })
    };
    let one = solve(1);
    let three = solve(3);
    assert_eq!(one.2, three.2);
    assert!(
        one.0
            .iter()
            .zip(&three.0)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
    assert!(
        one.1
            .iter()
            .zip(&three.1)
            .all(|(a, b)| a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits())
    );
}

#[test]
fn geodesic_distance_bounds_the_straight_line() {
    let m = disks();
    let field = field_of(&m, Pde::Harmonic);
    let [w, h] = field.grid().shape();
    for y in 0..h as isize {
        for x in 0..w as isize {
            if let Some(d) = field.distance_at([x, y]).filter(|d| d.is_finite()) {
                let e = (x as f64 - m.target[0]).hypot(y as f64 - m.target[1]);
                assert!(d >= e - 1e-9, "δ {d} < |p − q| {e} at ({x},{y})");
            }
        }
    }
}

#[test]
fn an_unreachable_tolerance_is_reported_and_one_or_more_is_refused() {
    let m = disks();
    let grid = m.canvas.clone().into_grid();
    let target = Target::point(m.target);
    let tight = FieldParams {
        tolerance: Some(1e-30),
        ..FieldParams::default()
    };
    let field = FieldSolver::new(grid.clone(), tight)
        .unwrap()
        .solve(&target)
        .unwrap();
    assert!(
        !field.stats().converged,
        "1e-30 is below rounding: {:?}",
        field.stats()
    );
    assert_eq!(field.stats().tolerance, 1e-30);
    let usual = FieldSolver::new(grid.clone(), FieldParams::default())
        .unwrap()
        .solve(&target)
        .unwrap();
    assert!(usual.stats().converged);
    for t in [1.0, 2.0, 0.0, -1e-3] {
        let p = FieldParams {
            tolerance: Some(t),
            ..FieldParams::default()
        };
        let Err(e) = FieldSolver::new(grid.clone(), p) else {
            panic!("tolerance {t} accepted");
        };
        assert!(e.to_string().contains("tolerance"), "{e}");
    }
}

/// The free node nearest to `p` (by square rings), as a position.
fn free_near(grid: &Grid2, p: [f64; 2]) -> [f64; 2] {
    let c = [p[0].round() as isize, p[1].round() as isize];
    for r in 0..50isize {
        for dy in -r..=r {
            for dx in -r..=r {
                let q = [c[0] + dx, c[1] + dy];
                if (dx.abs() == r || dy.abs() == r) && grid.depth(q) >= 3 {
                    return [q[0] as f64, q[1] as f64];
                }
            }
        }
    }
    panic!("no free node near {p:?}")
}

/// Largest angle (radians) between the directions of two fields of one map, and the
/// mean, over the nodes where both have one.
fn direction_error(a: &Field<2>, b: &Field<2>) -> (f64, f64) {
    let (mut max, mut sum, mut n) = (0.0f64, 0.0, 0usize);
    for (u, v) in a.direction_array().iter().zip(b.direction_array()) {
        if !(u[0].is_finite() && v[0].is_finite()) || *u == [0.0, 0.0] || v == [0.0, 0.0] {
            continue;
        }
        let angle = (u[0] * v[0] + u[1] * v[1]).clamp(-1.0, 1.0).acos();
        max = max.max(angle);
        sum += angle;
        n += 1;
    }
    (max, sum / n.max(1) as f64)
}

#[test]
fn a_warm_re_solve_at_full_tolerance_matches_the_direct_solver() {
    for m in [maps::branch(), disks()] {
        let grid = m.canvas.clone().into_grid();
        for pde in [Pde::Harmonic, Pde::Biharmonic] {
            for boundary in [Boundary::Distance, Boundary::Constant] {
                let full = FieldParams {
                    boundary,
                    ..params(pde, SolverKind::Multigrid)
                };
                let solver = FieldSolver::new(
                    grid.clone(),
                    FieldParams {
                        retarget_tolerance: Some(full.effective_tolerance()),
                        ..full.clone()
                    },
                )
                .unwrap();
                let first = solver.solve(&Target::point(m.target)).unwrap();
                let moved = Target {
                    position: free_near(&grid, [m.target[0] - 6.0, m.target[1] + 2.0]),
                    radius: 3.0,
                };
                let warm = solver.retarget(&first, &moved).unwrap();
                let direct = FieldSolver::new(
                    grid.clone(),
                    FieldParams {
                        solver: SolverKind::Direct,
                        ..full.clone()
                    },
                )
                .unwrap()
                .solve(&moved)
                .unwrap();
                let d = max_rel_diff(&warm.phi_array(), &direct.phi_array());
                assert!(
                    d < 1e-8,
                    "{} {pde:?} {boundary:?}: relative difference {d:e}",
                    m.name
                );
                assert_eq!(warm.stats().tolerance, full.effective_tolerance());
                assert!(warm.stats().converged);
                // Warm from the field of the same target: already (almost) solved.
                let again = solver.retarget(&direct, &moved).unwrap();
                assert!(
                    again.stats().iterations <= 1,
                    "{} {pde:?} {boundary:?}: {} iterations from the solution",
                    m.name,
                    again.stats().iterations
                );
            }
        }
    }
}

#[test]
fn the_default_re_solve_tolerance_bounds_the_direction_error() {
    for m in [maps::branch(), disks()] {
        let grid = m.canvas.clone().into_grid();
        for pde in [Pde::Harmonic, Pde::Biharmonic] {
            let solver =
                FieldSolver::new(grid.clone(), params(pde, SolverKind::Multigrid)).unwrap();
            let mut previous = solver.solve(&Target::point(m.target)).unwrap();
            for k in 1..=3 {
                let moved = Target::point(free_near(
                    &grid,
                    [m.target[0] - 5.0 * k as f64, m.target[1] + k as f64],
                ));
                let warm = solver.retarget(&previous, &moved).unwrap();
                let full = solver.solve(&moved).unwrap();
                assert_eq!(warm.stats().tolerance, 1e-6);
                assert!(warm.stats().residual <= 1e-6);
                assert!(warm.stats().iterations < full.stats().iterations);
                let (max, mean) = direction_error(&warm, &full);
                assert!(
                    max < 0.02 && mean < 5e-4,
                    "{} {pde:?}: direction error max {max:e} mean {mean:e} rad",
                    m.name
                );
                previous = warm;
            }
        }
    }
}

#[test]
fn re_solves_do_not_depend_on_the_thread_count() {
    let m = disks();
    let solve = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let grid = m.canvas.clone().into_grid();
                let solver = FieldSolver::new(grid.clone(), FieldParams::default()).unwrap();
                let first = solver.solve(&Target::point(m.target)).unwrap();
                let f = solver
                    .retarget(&first, &Target::point(free_near(&grid, [60.0, 30.0])))
                    .unwrap();
                (f.phi_array(), f.stats().iterations)
            })
    };
    let (one, three) = (solve(1), solve(3));
    assert_eq!(one.1, three.1);
    assert!(
        one.0
            .iter()
            .zip(&three.0)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
}

#[test]
fn a_re_solve_tolerance_of_one_or_more_is_refused() {
    for t in [1.0, 0.0, -1e-3, f64::NAN] {
        let p = FieldParams {
            retarget_tolerance: Some(t),
            ..FieldParams::default()
        };
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("retarget_tolerance"), "{e}");
    }
    let p = FieldParams {
        tolerance: Some(1e-4),
        ..FieldParams::default()
    };
    assert_eq!(
        p.effective_retarget_tolerance(),
        1e-4,
        "never tighter than a first solve"
    );
}
