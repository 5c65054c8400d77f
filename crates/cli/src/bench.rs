//! The field benchmark: grid size × stage × time, printed as a table.

use std::time::Instant;

use swarmsteer_core::maps::scattered_disks;
use swarmsteer_core::{FieldParams, FieldSolver, Pde, Target};

/// One measured configuration.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    /// Grid side (nodes).
    pub size: usize,
    /// "harmonic" or "biharmonic".
    pub pde: &'static str,
    /// Unknowns solved for.
    pub unknowns: usize,
    /// CG iterations.
    pub iterations: usize,
    /// Map preparation (hierarchy), seconds.
    pub prepare_s: f64,
    /// Intrinsic distance, seconds.
    pub distance_s: f64,
    /// Solve, seconds.
    pub solve_s: f64,
    /// Gradient, seconds.
    pub gradient_s: f64,
    /// distance + solve + gradient, seconds.
    pub field_s: f64,
    /// A new target on the prepared map, as the live viewer and `swarmsteer control`
    /// solve it ([`FieldSolver::retarget`]: distance + warm-started solve + gradient),
    /// median of 5 re-solves alternating between two targets far apart, seconds.
    pub retarget_s: f64,
    /// CG iterations of the median re-solve.
    pub retarget_iterations: usize,
    /// The same for a target nudged by a few pixels (a drag), median of 5, seconds.
    pub nudge_s: f64,
    /// Relative residual.
    pub residual: f64,
}

/// The benchmark map of side `size`: an open square with scattered round obstacles
/// (about one per 5,000 nodes).
pub fn bench_map(size: usize) -> swarmsteer_core::maps::BuiltinMap {
    scattered_disks(size, size * size / 5000, 42)
}

/// Measure every size in `sizes` for both PDEs, best of `repeats` runs per stage.
pub fn run(sizes: &[usize], repeats: usize) -> anyhow::Result<Vec<BenchRow>> {
    let mut rows = Vec::new();
    for &size in sizes {
        let map = bench_map(size);
        for pde in [Pde::Harmonic, Pde::Biharmonic] {
            let params = FieldParams {
                pde,
                ..FieldParams::default()
            };
            let mut best: Option<BenchRow> = None;
            for _ in 0..repeats.max(1) {
                let grid = map.canvas.clone().into_grid();
                let t = Instant::now();
                let solver = FieldSolver::new(grid, params.clone())?;
                let prepare_s = t.elapsed().as_secs_f64();
                let field = solver.solve(&Target::point(map.target))?;
                let st = field.stats();
                // The dynamic-target case, through the viewer's and the controller's
                // function: re-solve on the prepared map from the field in use,
                // alternating between two targets far apart (a click), then nudging
                // the target by a few pixels (a drag); medians of 5.
                let moved = nearest_free(&map.canvas, [0.85 * size as f64, 0.6 * size as f64]);
                let mut previous = field.clone();
                let mut times = Vec::new();
                for k in 0..5 {
                    let target = if k % 2 == 0 { moved } else { map.target };
                    let t = Instant::now();
                    let f = solver.retarget(&previous, &Target::point(target))?;
                    times.push((t.elapsed().as_secs_f64(), f.stats().iterations));
                    previous = f;
                }
                times.sort_by(|a, b| a.0.total_cmp(&b.0));
                let (retarget_s, retarget_iterations) = times[2];
                let mut nudges = Vec::new();
                for k in 1..=5 {
                    let p = [moved[0] - 4.0 * k as f64, moved[1] + 3.0 * k as f64];
                    let target = nearest_free(&map.canvas, p);
                    let t = Instant::now();
                    let f = solver.retarget(&previous, &Target::point(target))?;
                    nudges.push(t.elapsed().as_secs_f64());
                    previous = f;
                }
                nudges.sort_by(f64::total_cmp);
                let nudge_s = nudges[2];
                let tm = st.timings;
                let row = BenchRow {
                    size,
                    pde: match pde {
                        Pde::Harmonic => "harmonic",
                        Pde::Biharmonic => "biharmonic",
                    },
                    unknowns: st.unknowns,
                    iterations: st.iterations,
                    prepare_s,
                    distance_s: tm.distance_s,
                    solve_s: tm.solve_s,
                    gradient_s: tm.gradient_s,
                    field_s: tm.distance_s + tm.solve_s + tm.gradient_s,
                    retarget_s,
                    retarget_iterations,
                    nudge_s,
                    residual: st.residual,
                };
                best = Some(match best {
                    Some(b) if b.field_s + b.prepare_s <= row.field_s + row.prepare_s => b,
                    _ => row,
                });
            }
            rows.extend(best);
        }
    }
    Ok(rows)
}

/// The rows as a Markdown table.
pub fn table(rows: &[BenchRow]) -> String {
    let mut out = String::from(
        "| grid | pde | unknowns | CG its | prepare s | distance s | solve s | gradient s | field s | prepare+field s | new target s | its | nudge s | residual |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        out += &format!(
            "| {0}² | {1} | {2} | {3} | {4:.3} | {5:.3} | {6:.3} | {7:.3} | {8:.3} | {9:.3} | {10:.3} | {11} | {12:.3} | {13:.1e} |\n",
            r.size,
            r.pde,
            r.unknowns,
            r.iterations,
            r.prepare_s,
            r.distance_s,
            r.solve_s,
            r.gradient_s,
            r.field_s,
            r.prepare_s + r.field_s,
            r.retarget_s,
            r.retarget_iterations,
            r.nudge_s,
            r.residual
        );
    }
    out
}

/// The free node nearest to `p` (by Chebyshev rings).
fn nearest_free(c: &swarmsteer_core::maps::Canvas, p: [f64; 2]) -> [f64; 2] {
    let (x0, y0) = (p[0] as isize, p[1] as isize);
    for r in 0..(c.width.max(c.height) as isize) {
        for dy in -r..=r {
            for dx in -r..=r {
                let (x, y) = (x0 + dx, y0 + dy);
                if (dx.abs() == r || dy.abs() == r)
                    && x >= 0
                    && y >= 0
                    && (x as usize) < c.width
                    && (y as usize) < c.height
                    && c.free[y as usize * c.width + x as usize]
                {
                    return [x as f64, y as f64];
                }
            }
        }
    }
    p
}

/// Error of the intrinsic distance against the exact Euclidean distance.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct DistanceError {
    /// Side of the empty square.
    pub size: usize,
    /// Largest relative error.
    pub max_rel: f64,
    /// Mean relative error.
    pub mean_rel: f64,
}

/// Measure δ against |p − q| in an empty `size`×`size` square from its centre.
pub fn distance_error(size: usize) -> DistanceError {
    let g =
        swarmsteer_core::Grid2::new([size, size], &vec![true; size * size]).expect("non-empty map");
    let c = size / 2;
    let l = g.layout();
    let d = swarmsteer_core::distance::geodesic_distance(&g, &[l.index([c, c])]);
    let (mut max_rel, mut sum, mut n) = (0.0f64, 0.0, 0usize);
    for y in 0..size {
        for x in 0..size {
            let e = (x as f64 - c as f64).hypot(y as f64 - c as f64);
            if e > 0.0 {
                let rel = d[l.index([x, y])] / e - 1.0;
                max_rel = max_rel.max(rel);
                sum += rel;
                n += 1;
            }
        }
    }
    DistanceError {
        size,
        max_rel,
        mean_rel: sum / n as f64,
    }
}

/// Steps of the step benchmark's median (the first ones).
const MEDIAN_STEPS: usize = 9;

/// Cost of one simulation step for a swarm size and policy.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StepRow {
    /// Grid side.
    pub size: usize,
    /// Robots.
    pub robots: usize,
    /// Policy.
    pub policy: &'static str,
    /// Median milliseconds per step over the first 9 steps (features + policy +
    /// motion + collisions).
    pub step_ms: f64,
    /// Median milliseconds to answer one controller request (features + policy).
    pub decide_ms: f64,
    /// Mean milliseconds per step over every step timed, re-plans included (what
    /// `per_step_ms` of `swarmsteer run` reports).
    pub mean_step_ms: f64,
    /// The slowest step, milliseconds.
    pub worst_step_ms: f64,
}

/// Time simulation steps on the `size`² benchmark map for each robot count.
pub fn steps(
    size: usize,
    robots: &[usize],
    policies: &[&'static str],
    repeats: usize,
) -> anyhow::Result<Vec<StepRow>> {
    use swarmsteer_core::sim::{SimParams, Swarm, advance, decide};
    use swarmsteer_core::steer::PolicySpec;
    let map = bench_map(size);
    let solver = FieldSolver::new(map.canvas.clone().into_grid(), FieldParams::default())?;
    let field = solver.solve(&Target::point(map.target))?;
    let [w, h] = field.grid().shape();
    let mut rows = Vec::new();
    for &n in robots {
        // Robots on free nodes spread over the left half of the map.
        let mut start = Vec::with_capacity(n);
        let mut k = 0usize;
        while start.len() < n {
            let (x, y) = ((k * 7919) % (w / 2), (k * 104_729 / (w / 2)) % h);
            k += 1;
            if field.is_reachable([x as isize, y as isize]) {
                start.push([x as f64, y as f64]);
            }
        }
        for &name in policies {
            let spec = PolicySpec::from_name(name)?;
            let mut policy = spec.build::<2>()?;
            let mut swarm = Swarm::new(&field, start.clone())?;
            let params = SimParams::default();
            let mut step_t = Vec::new();
            let mut decide_t = Vec::new();
            let mut previous = None;
            for step in 0..repeats.max(3) {
                let t = Instant::now();
                let u = decide(&field, &swarm, &mut *policy, step, previous, &params);
                decide_t.push(t.elapsed().as_secs_f64());
                advance(&field, &mut swarm, u, step, &params);
                step_t.push(t.elapsed().as_secs_f64());
                previous = Some(u);
            }
            // The median of the first steps, from the swarm as placed (comparable with
            // earlier releases); the mean and worst over every step.
            let median = |v: &[f64]| {
                let mut v = v[..v.len().min(MEDIAN_STEPS)].to_vec();
                v.sort_by(f64::total_cmp);
                1000.0 * v[v.len() / 2]
            };
            let mean_step_ms = 1000.0 * step_t.iter().sum::<f64>() / step_t.len() as f64;
            let worst_step_ms = 1000.0 * step_t.iter().copied().fold(0.0, f64::max);
            rows.push(StepRow {
                size,
                robots: n,
                policy: name,
                step_ms: median(&step_t),
                decide_ms: median(&decide_t),
                mean_step_ms,
                worst_step_ms,
            });
        }
    }
    Ok(rows)
}

/// The step rows as a Markdown table.
pub fn step_table(rows: &[StepRow]) -> String {
    let mut out = String::from(
        "| grid | robots | policy | ms per step | ms per decision | mean ms per step | worst step ms |\n|---|---:|---|---:|---:|---:|---:|\n",
    );
    for r in rows {
        out += &format!(
            "| {}² | {} | {} | {:.3} | {:.3} | {:.3} | {:.1} |\n",
            r.size, r.robots, r.policy, r.step_ms, r.decide_ms, r.mean_step_ms, r.worst_step_ms
        );
    }
    out
}

/// The Monte Carlo benchmark's result.
#[derive(Debug, Clone, serde::Serialize)]
pub struct MonteCarloRow {
    /// Map.
    pub map: &'static str,
    /// Policy.
    pub policy: &'static str,
    /// Trials.
    pub trials: usize,
    /// Robots per trial.
    pub robots: usize,
    /// Steps per trial.
    pub steps: usize,
    /// Robot-steps, trials × robots × steps (robots stuck on the way cost less).
    pub robot_steps: f64,
    /// Governing field, computed once, seconds.
    pub field_s: f64,
    /// All trials, seconds.
    pub trials_s: f64,
    /// Nanoseconds per robot-step (wall clock, all cores).
    pub ns_per_robot_step: f64,
    /// Mean reached fraction at the end (robots inside the target).
    pub reached_mean: f64,
    /// Threads used.
    pub threads: usize,
}

/// Run `trials` trials of `robots` paper-rig robots for `steps` steps on the built-in
/// serpentine channel under mean-shift, every robot moving every step (`continue`).
pub fn monte_carlo(trials: usize, robots: usize, steps: usize) -> anyhow::Result<MonteCarloRow> {
    use swarmsteer_core::maps::serpentine;
    use swarmsteer_core::sim::{
        Arrival, Preset, SimParams, TrialDriver, run_trials, spawn_in_regions,
    };
    use swarmsteer_core::steer::PolicySpec;
    let map = serpentine();
    let t = Instant::now();
    let solver = FieldSolver::new(map.canvas.clone().into_grid(), FieldParams::default())?;
    let field = solver.solve(&Target {
        position: map.target,
        radius: map.target_radius,
    })?;
    let field_s = t.elapsed().as_secs_f64();
    let start = spawn_in_regions(&field, &[[20.0, 33.0, 200.0, 58.0]], robots, 1)?;
    let preset = Preset::named("paper-rig")?;
    let params = SimParams {
        max_steps: steps,
        arrival: Arrival::Continue,
        noise: preset.noise,
        robots: preset.robots,
        ..SimParams::default()
    };
    let spec = PolicySpec::from_name("mean-shift")?;
    let t = Instant::now();
    let outcomes = run_trials(
        &field,
        &start,
        TrialDriver::Policy(&spec),
        &params,
        trials,
        &|| {},
    )?;
    let trials_s = t.elapsed().as_secs_f64();
    let robot_steps = (trials * robots * steps) as f64;
    let reached_mean = outcomes
        .iter()
        .map(|o| o.reached as f64 / o.agents.max(1) as f64)
        .sum::<f64>()
        / trials as f64;
    Ok(MonteCarloRow {
        map: map.name,
        policy: "mean-shift",
        trials,
        robots,
        steps,
        robot_steps,
        field_s,
        trials_s,
        ns_per_robot_step: 1e9 * trials_s / robot_steps.max(1.0),
        reached_mean,
        threads: rayon::current_num_threads(),
    })
}

/// The Monte Carlo row as a Markdown table.
pub fn monte_carlo_table(r: &MonteCarloRow) -> String {
    format!(
        "| map | policy | trials × robots × steps | robot-steps | field s | trials s | ns per robot-step | threads | reached (mean) |\n|---|---|---|---:|---:|---:|---:|---:|---:|\n| {} | {} | {} × {} × {} | {:.2e} | {:.2} | {:.2} | {:.1} | {} | {:.1} % |\n",
        r.map,
        r.policy,
        r.trials,
        r.robots,
        r.steps,
        r.robot_steps,
        r.field_s,
        r.trials_s,
        r.ns_per_robot_step,
        r.threads,
        100.0 * r.reached_mean
    )
}

/// One row of the gathering benchmark.
#[derive(Debug, Clone, serde::Serialize)]
pub struct GatherRow {
    /// Benchmark map name.
    pub map: String,
    /// Free pixels of the map.
    pub free: usize,
    /// Robots.
    pub robots: usize,
    /// Motion model.
    pub motion: &'static str,
    /// Where the robots start: `uniform` or `tips`.
    pub start: &'static str,
    /// Noise σ, px per step.
    pub noise: f64,
    /// Policy.
    pub policy: String,
    /// Steps until every robot was inside the target at once (grid motion, arrival
    /// `continue`) or had arrived (slide motion, `absorb`); null: not within the step
    /// limit.
    pub steps_to_all_in_target: Option<usize>,
    /// Share of the robots in the target at the end.
    pub reached: f64,
    /// The lower bound on those steps.
    pub lower_bound: usize,
    /// Their ratio.
    pub ratio: Option<f64>,
    /// The pair bound (grid motion, maps small enough for its table): the largest
    /// number of steps any two robots need to be inside the target at once, exact
    /// (see `swarmsteer_core::motion::cells::PairSteps`); null when not computed.
    pub pair_bound: Option<usize>,
    /// Wall-clock milliseconds per step (every re-plan included).
    pub per_step_ms: f64,
    /// The slowest step, ms.
    pub worst_step_ms: f64,
}

/// The benchmark map `name` of `tests/data/gather/`, generated with the same seed and
/// settings as the committed files.
pub fn gather_map(name: &str) -> anyhow::Result<swarmsteer_core::maps::GeneratedMap> {
    use swarmsteer_core::maps::{maze, vessel};
    Ok(match name {
        "vessel-100" => vessel(100, 1)?,
        "vessel-200" => vessel(200, 1)?,
        "vessel-300" => vessel(300, 1)?,
        "vessel-400" => vessel(400, 1)?,
        "maze-100-c2" => maze(100, 1, 2, 0.0)?,
        "maze-200-c4" => maze(200, 1, 4, 0.05)?,
        "maze-300-c6" => maze(300, 1, 6, 0.1)?,
        "maze-400-c8" => maze(400, 1, 8, 0.2)?,
        other => anyhow::bail!(
            "unknown benchmark map '{other}' (vessel-100, vessel-200, vessel-300, vessel-400, \
             maze-100-c2, maze-200-c4, maze-300-c6, maze-400-c8)"
        ),
    })
}

/// How a gathering run is set up.
#[derive(Debug, Clone, Copy)]
pub struct GatherSetting {
    /// Grid world (8 directions, arrival `continue`) or slide motion (`absorb`).
    pub motion: swarmsteer_core::motion::Motion,
    /// Robots at the tips (dead ends) instead of uniform over the free pixels.
    pub tips: bool,
    /// Robots.
    pub robots: usize,
    /// Noise σ (slide motion only).
    pub noise: f64,
    /// Step limit.
    pub max_steps: usize,
}

/// Gather the robots of `setting` on benchmark map `name` with `policy`.
pub fn gather(name: &str, policy: &str, setting: &GatherSetting) -> anyhow::Result<GatherRow> {
    use swarmsteer_core::motion::Motion;
    use swarmsteer_core::sim::{Arrival, Driver, SimParams, Swarm, simulate};
    use swarmsteer_core::steer::PolicySpec;
    let map = gather_map(name)?;
    let start = if setting.tips {
        map.robots_at_tips(setting.robots, 1)
    } else {
        map.robots_uniform(setting.robots, 1, map.target_radius)
    };
    let target = Target {
        position: map.target,
        radius: map.target_radius,
    };
    let free = map.canvas.free_count();
    let solver = FieldSolver::new(map.canvas.into_grid(), FieldParams::default())?;
    let field = solver.solve(&target)?;
    let pair_bound = match setting.motion {
        Motion::Grid => {
            // Once per map and start: the table takes seconds on the larger maps.
            let key = (name.to_string(), setting.robots, setting.tips);
            let mut known = PAIR_BOUNDS.lock().unwrap_or_else(|e| e.into_inner());
            *known
                .entry(key)
                .or_insert_with(|| pair_bound(&field, &start))
        }
        Motion::Slide => None,
    };
    let mut p = PolicySpec::from_name(policy)?.build::<2>()?;
    let mut swarm = Swarm::new(&field, start)?;
    let params = SimParams {
        motion: setting.motion,
        arrival: match setting.motion {
            Motion::Grid => Arrival::Continue,
            Motion::Slide => Arrival::Absorb,
        },
        noise: setting.noise,
        max_steps: setting.max_steps,
        ..SimParams::default()
    };
    let out = simulate(
        &field,
        &mut swarm,
        Driver::Policy(p.as_mut()),
        &params,
        |_, _, _| {},
    )?;
    let all = out.steps_to(1.0);
    Ok(GatherRow {
        map: name.to_string(),
        free,
        robots: setting.robots,
        motion: setting.motion.name(),
        start: if setting.tips { "tips" } else { "uniform" },
        noise: setting.noise,
        policy: policy.to_string(),
        steps_to_all_in_target: all,
        reached: out.in_target_final.max(out.reached) as f64 / out.agents.max(1) as f64,
        lower_bound: out.lower_bound,
        ratio: all.map(|s| s as f64 / out.lower_bound.max(1) as f64),
        pair_bound,
        per_step_ms: 1000.0 * out.wall_time_s / out.steps.len().max(1) as f64,
        worst_step_ms: 1000.0 * out.worst_step_s,
    })
}

/// Pair bounds already computed, by map, robots and start.
static PAIR_BOUNDS: std::sync::Mutex<
    std::collections::BTreeMap<(String, usize, bool), Option<usize>>,
> = std::sync::Mutex::new(std::collections::BTreeMap::new());

/// Largest table of pair counts the benchmark builds (bytes).
const PAIR_TABLE_BYTES: usize = 1 << 30;

/// The pair bound of robots at `start` under 8-direction grid motion, when its table
/// fits in [`PAIR_TABLE_BYTES`].
fn pair_bound(field: &swarmsteer_core::Field<2>, start: &[[f64; 2]]) -> Option<usize> {
    use swarmsteer_core::motion::cells::{CellWorld, PairSteps};
    let world = CellWorld::new(field, &swarmsteer_core::steer::evenly_spaced(8));
    let pairs = PairSteps::new(&world, PAIR_TABLE_BYTES)?;
    pairs
        .bound(&world.occupied(start.iter().copied()))
        .map(|b| b as usize)
}

/// The lower bounds of one gathering benchmark map (grid motion, 8 directions).
#[derive(Debug, Clone, serde::Serialize)]
pub struct BoundRow {
    /// Benchmark map name.
    pub map: String,
    /// Free pixels.
    pub free: usize,
    /// Robots (uniform over the free pixels, as in the gathering table).
    pub robots: usize,
    /// The largest remaining distance minus the target radius, in steps.
    pub lower_bound: usize,
    /// The pair bound; null when its table is too large.
    pub pair_bound: Option<usize>,
    /// Robots in the subset searched.
    pub subset: usize,
    /// The subset bound (see `swarmsteer_core::motion::cells::subset_steps`); null
    /// without a pair table.
    pub subset_bound: Option<usize>,
    /// Whether the subset bound is the subset's exact count (else a proven bound on
    /// it: the search's budget ran out).
    pub exact: bool,
    /// States the subset's search expanded.
    pub expanded: usize,
    /// Seconds for the pair table and the search.
    pub seconds: f64,
}

/// The lower bounds of benchmark map `name` with `robots` robots: the subset bound of
/// the `k` robots hardest to gather together, from at most `budget` expanded states.
pub fn gather_bounds(
    name: &str,
    robots: usize,
    k: usize,
    budget: usize,
) -> anyhow::Result<BoundRow> {
    use swarmsteer_core::motion::cells::{CellWorld, PairSteps, hardest_subset, subset_steps};
    let map = gather_map(name)?;
    let start = map.robots_uniform(robots, 1, map.target_radius);
    let target = Target {
        position: map.target,
        radius: map.target_radius,
    };
    let free = map.canvas.free_count();
    let solver = FieldSolver::new(map.canvas.into_grid(), FieldParams::default())?;
    let field = solver.solve(&target)?;
    let t0 = Instant::now();
    let bar = indicatif::ProgressBar::new(budget as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix:>11} {spinner} [{bar:30}] {pos}/{len} states {elapsed} {msg}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(name.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(250));
    bar.set_message("pair table");
    let world = CellWorld::new(&field, &swarmsteer_core::steer::evenly_spaced(8));
    let occ = world.occupied(start.iter().copied());
    let lower_bound = world.lower_bound(&occ) as usize;
    let mut row = BoundRow {
        map: name.to_string(),
        free,
        robots,
        lower_bound,
        pair_bound: None,
        subset: k,
        subset_bound: None,
        exact: false,
        expanded: 0,
        seconds: 0.0,
    };
    if let Some(pairs) = PairSteps::new(&world, PAIR_TABLE_BYTES) {
        let Some(pair) = pairs.bound(&occ) else {
            anyhow::bail!("{name}: some robots can never be gathered");
        };
        row.pair_bound = Some(pair as usize);
        let subset = hardest_subset(&pairs, &occ, k)
            .ok_or_else(|| anyhow::anyhow!("{name}: some robots can never be gathered"))?;
        bar.set_message(format!("bound ≥ {pair}"));
        let progress = |expanded: usize, bound: u32| {
            bar.set_position(expanded as u64);
            bar.set_message(format!("bound ≥ {bound}"));
        };
        if let Some(found) = subset_steps(&world, &pairs, &subset, budget, progress)? {
            row.subset_bound = Some(found.steps as usize);
            row.exact = found.exact;
            row.expanded = found.expanded;
        }
    }
    bar.finish_and_clear();
    row.seconds = t0.elapsed().as_secs_f64();
    Ok(row)
}

/// The bound rows as a Markdown table.
pub fn bound_table(rows: &[BoundRow]) -> String {
    let mut s = String::from(
        "| map | free px | robots | lower bound | pair bound | subset | subset bound | states expanded | s |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let bound = match (r.subset_bound, r.exact) {
            (Some(b), true) => b.to_string(),
            (Some(b), false) => format!("≥ {b}"),
            (None, _) => "–".to_string(),
        };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {:.1} |\n",
            r.map,
            r.free,
            r.robots,
            r.lower_bound,
            r.pair_bound.map_or("–".to_string(), |b| b.to_string()),
            r.subset,
            bound,
            r.expanded,
            r.seconds
        ));
    }
    s
}

/// One row as a Markdown table line.
pub fn gather_line(r: &GatherRow) -> String {
    let opt = |v: Option<usize>| v.map_or("never".to_string(), |s| s.to_string());
    format!(
        "| {} | {} | {} | {} | {} | {} | {} | {} | {:.1} % | {} | {} | {} | {:.2} | {:.1} |",
        r.map,
        r.free,
        r.robots,
        r.motion,
        r.start,
        r.noise,
        r.policy,
        opt(r.steps_to_all_in_target),
        100.0 * r.reached,
        r.lower_bound,
        r.ratio.map_or("–".to_string(), |x| format!("{x:.2}×")),
        r.pair_bound.map_or("–".to_string(), |b| b.to_string()),
        r.per_step_ms,
        r.worst_step_ms
    )
}

/// The gathering rows as a Markdown table.
pub fn gather_table(rows: &[GatherRow]) -> String {
    let mut s = String::from(
        "| map | free px | robots | motion | start | noise | policy | steps to all in target | in target | lower bound | ratio | pair bound | ms/step | worst step ms |\n|---|---:|---:|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s.push_str(&gather_line(r));
        s.push('\n');
    }
    s
}

/// Latency of the closed loop on one benchmark map.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ControlRow {
    /// Benchmark map name.
    pub map: String,
    /// Robots.
    pub robots: usize,
    /// Motion model.
    pub motion: &'static str,
    /// Policy.
    pub policy: String,
    /// The time budget, ms.
    pub budget_ms: f64,
    /// Observations answered.
    pub answers: usize,
    /// Median answer time, ms.
    pub median_ms: f64,
    /// 99th percentile of the answer time, ms.
    pub p99_ms: f64,
    /// The slowest answer, ms.
    pub max_ms: f64,
    /// Share of the answers that came from the fallback (the policy still planning).
    pub fallback: f64,
    /// Robots in the target after the last answer.
    pub in_target: usize,
}

/// Steer `robots` robots spread over benchmark map `name` in closed loop for `steps`
/// observations (each moved as the simulation moves them), timing every answer of
/// the controller under the time budget `budget_ms`; arrival `continue`.
pub fn control(
    name: &str,
    policy: &str,
    motion: swarmsteer_core::motion::Motion,
    robots: usize,
    steps: usize,
    budget_ms: f64,
) -> anyhow::Result<ControlRow> {
    use std::time::Duration;
    use swarmsteer_core::control::{Controller, Source};
    use swarmsteer_core::sim::{Arrival, SimParams, Swarm, advance};
    use swarmsteer_core::steer::PolicySpec;
    let map = gather_map(name)?;
    let target = Target {
        position: map.target,
        radius: map.target_radius,
    };
    let sim = SimParams {
        motion,
        arrival: Arrival::Continue,
        ..SimParams::default()
    };
    let solver = FieldSolver::new(map.canvas.clone().into_grid(), FieldParams::default())?;
    let field = solver.solve(&target)?;
    let roll = sim.rollout(&field);
    let start: Vec<[f64; 2]> = map
        .robots_uniform(robots, 1, map.target_radius)
        .into_iter()
        .map(|p| roll.settle(p))
        .collect();
    let mut swarm = Swarm::new(&field, start)?;
    let budget = (budget_ms > 0.0).then(|| Duration::from_secs_f64(budget_ms / 1e3));
    let policy_box = PolicySpec::from_name(policy)?.build::<2>()?;
    let mut c = Controller::new(solver, target, policy_box, sim.clone(), budget)?;
    let mut times = Vec::with_capacity(steps);
    let mut fallbacks = 0;
    for step in 0..steps {
        let t = Instant::now();
        let a = c.answer(&swarm.positions, None)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        fallbacks += usize::from(a.source == Source::Fallback);
        advance(&field, &mut swarm, a.direction, step, &sim);
    }
    times.sort_by(f64::total_cmp);
    let at = |q: f64| times[((times.len() - 1) as f64 * q).round() as usize];
    Ok(ControlRow {
        map: name.to_string(),
        robots,
        motion: motion.name(),
        policy: policy.to_string(),
        budget_ms,
        answers: steps,
        median_ms: at(0.5),
        p99_ms: at(0.99),
        max_ms: at(1.0),
        fallback: fallbacks as f64 / steps as f64,
        in_target: swarm
            .positions
            .iter()
            .filter(|&&p| field.has_arrived(p))
            .count(),
    })
}

/// The closed-loop rows as a Markdown table.
pub fn control_table(rows: &[ControlRow]) -> String {
    let mut s = String::from(
        "| map | robots | motion | policy | budget ms | answers | median ms | p99 ms | max ms | fallback | in target |\n|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.3} | {:.2} | {:.2} | {:.1} % | {} |\n",
            r.map,
            r.robots,
            r.motion,
            r.policy,
            r.budget_ms,
            r.answers,
            r.median_ms,
            r.p99_ms,
            r.max_ms,
            100.0 * r.fallback,
            r.in_target
        ));
    }
    s
}
