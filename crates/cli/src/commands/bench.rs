//! `swarmsteer bench`.

use anyhow::{Result, bail};

use crate::cli::BenchArgs;

/// Run the field benchmark and print its table (or JSON).
pub fn run(args: &BenchArgs) -> Result<()> {
    if args.sizes.iter().any(|&s| s < 16) {
        bail!("--sizes: every grid side must be at least 16");
    }
    if args.gather {
        if args.gather_robots == 0 || args.gather_steps == 0 {
            bail!("--gather-robots and --gather-steps must be at least 1");
        }
        let mut rows = Vec::new();
        for name in &args.gather_maps {
            for policy in &args.gather_policies {
                let row =
                    crate::bench::gather(name, policy, args.gather_robots, args.gather_steps)?;
                eprintln!("{}", crate::bench::gather_line(&row));
                rows.push(row);
            }
        }
        if args.json {
            outln!("{}", serde_json::to_string_pretty(&rows)?);
        } else {
            print!("{}", crate::bench::gather_table(&rows));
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
            print!("{}", crate::bench::monte_carlo_table(&row));
        }
        return Ok(());
    }
    let distance = crate::bench::distance_error(201);
    let rows = crate::bench::run(&args.sizes, args.repeats)?;
    let robots: Vec<usize> = args.robots.clone();
    let step_rows = crate::bench::steps(1024, &robots, &["critical", "mean-shift"], 9)?;
    if args.json {
        let v =
            serde_json::json!({ "fields": rows, "distance_error": distance, "steps": step_rows });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", crate::bench::table(&rows));
        outln!();
        print!("{}", crate::bench::step_table(&step_rows));
        outln!(
            "\nintrinsic distance vs exact Euclidean distance, empty {0}×{0} square, source at the centre: max relative error {1:.2} %, mean {2:.2} %",
            distance.size,
            100.0 * distance.max_rel,
            100.0 * distance.mean_rel
        );
    }
    Ok(())
}
