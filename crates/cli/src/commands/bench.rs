//! `swarmsteer bench`.

use anyhow::{Result, bail};

use crate::cli::BenchArgs;

/// Steps timed per policy and swarm size in the step benchmark (the median is of
/// these; the mean includes every re-plan, as `per_step_ms` of `swarmsteer run`).
const STEPS: usize = 200;

/// Run the field benchmark and print its table (or JSON).
pub fn run(args: &BenchArgs) -> Result<()> {
    if args.sizes.iter().any(|&s| s < 16) {
        bail!("--sizes: every grid side must be at least 16");
    }
    if args.control {
        if args.control_robots == 0 || args.control_steps == 0 {
            bail!("--control-robots and --control-steps must be at least 1");
        }
        if !(args.control_budget_ms.is_finite() && args.control_budget_ms >= 0.0) {
            bail!("--control-budget-ms must be a finite number ≥ 0");
        }
        use swarmsteer_core::motion::Motion;
        let mut rows = Vec::new();
        for name in &args.gather_maps {
            for (policy, motion) in [("critical", Motion::Slide), ("gather", Motion::Grid)] {
                let row = crate::bench::control(
                    name,
                    policy,
                    motion,
                    args.control_robots,
                    args.control_steps,
                    args.control_budget_ms,
                )?;
                eprint!(
                    "{}",
                    crate::bench::control_table(std::slice::from_ref(&row))
                );
                rows.push(row);
            }
        }
        if args.json {
            outln!("{}", serde_json::to_string_pretty(&rows)?);
        } else {
            outln!("{}", crate::bench::control_table(&rows).trim_end());
        }
        return Ok(());
    }
    if args.gather_bounds {
        if !(2..=7).contains(&args.bound_subset) {
            bail!(
                "--bound-subset must be from 2 to 7 robots, found {}",
                args.bound_subset
            );
        }
        if args.gather_robots == 0 {
            bail!("--gather-robots must be at least 1");
        }
        let mut rows = Vec::new();
        for name in &args.gather_maps {
            let row = crate::bench::gather_bounds(
                name,
                args.gather_robots,
                args.bound_subset,
                args.bound_budget,
            )?;
            eprint!("{}", crate::bench::bound_table(std::slice::from_ref(&row)));
            rows.push(row);
        }
        if args.json {
            outln!("{}", serde_json::to_string_pretty(&rows)?);
        } else {
            outln!("{}", crate::bench::bound_table(&rows).trim_end());
        }
        return Ok(());
    }
    if args.gather {
        let motion = args.gather_motion.motion();
        let max_steps = args.gather_steps.unwrap_or(match motion {
            swarmsteer_core::motion::Motion::Grid => 100_000,
            swarmsteer_core::motion::Motion::Slide => 3_000,
        });
        if args.gather_robots == 0 || max_steps == 0 {
            bail!("--gather-robots and --gather-steps must be at least 1");
        }
        if !(args.gather_noise.is_finite() && args.gather_noise >= 0.0) {
            bail!("--gather-noise must be a finite number ≥ 0");
        }
        if motion == swarmsteer_core::motion::Motion::Grid && args.gather_noise != 0.0 {
            bail!("--gather-noise: the grid world has no noise (use --gather-motion slide)");
        }
        let setting = crate::bench::GatherSetting {
            motion,
            tips: args.gather_start == crate::cli::RobotsArg::Tips,
            robots: args.gather_robots,
            noise: args.gather_noise,
            max_steps,
        };
        let mut rows = Vec::new();
        for name in &args.gather_maps {
            for policy in &args.gather_policies {
                let row = crate::bench::gather(name, policy, &setting)?;
                eprintln!("{}", crate::bench::gather_line(&row));
                rows.push(row);
            }
        }
        if args.json {
            outln!("{}", serde_json::to_string_pretty(&rows)?);
        } else {
            outln!("{}", crate::bench::gather_table(&rows).trim_end());
        }
        return Ok(());
    }
    if args.monte_carlo {
        if args.trials == 0 || args.trial_robots == 0 || args.trial_steps == 0 {
            bail!("--trials, --trial-robots and --trial-steps must be at least 1");
        }
        let row = crate::bench::monte_carlo(args.trials, args.trial_robots, args.trial_steps)?;
        if args.json {
            outln!("{}", serde_json::to_string_pretty(&row)?);
        } else {
            outln!("{}", crate::bench::monte_carlo_table(&row).trim_end());
        }
        return Ok(());
    }
    let distance = crate::bench::distance_error(201);
    let rows = crate::bench::run(&args.sizes, args.repeats)?;
    let robots: Vec<usize> = args.robots.clone();
    let step_rows = crate::bench::steps(1024, &robots, &["critical", "mean-shift"], STEPS)?;
    if args.json {
        let v =
            serde_json::json!({ "fields": rows, "distance_error": distance, "steps": step_rows });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("{}", crate::bench::table(&rows).trim_end());
        outln!();
        outln!("{}", crate::bench::step_table(&step_rows).trim_end());
        outln!(
            "\nintrinsic distance vs exact Euclidean distance, empty {0}×{0} square, source at the centre: max relative error {1:.2} %, mean {2:.2} %",
            distance.size,
            100.0 * distance.max_rel,
            100.0 * distance.mean_rel
        );
    }
    Ok(())
}
