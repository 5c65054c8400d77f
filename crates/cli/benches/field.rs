//! `cargo bench`: the field benchmark table (grid size × stage × time).
//!
//! Sizes can be chosen with `SWARMSTEER_BENCH_SIZES=256,512`; each configuration is
//! run `SWARMSTEER_BENCH_REPEATS` times (default 3) and the fastest run is shown.

fn main() {
    let sizes: Vec<usize> = std::env::var("SWARMSTEER_BENCH_SIZES")
        .ok()
        .map(|s| s.split(',').filter_map(|v| v.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![256, 512, 1024]);
    let repeats = std::env::var("SWARMSTEER_BENCH_REPEATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3);
    let rows = swarmsteer::bench::run(&sizes, repeats).expect("benchmark maps solve");
    print!("{}", swarmsteer::bench::table(&rows));
    let steps = swarmsteer::bench::steps(
        1024,
        &[1000, 10_000, 100_000],
        &["lookahead", "mean-shift"],
        9,
    )
    .expect("benchmark swarm runs");
    println!();
    print!("{}", swarmsteer::bench::step_table(&steps));
    let d = swarmsteer::bench::distance_error(201);
    println!(
        "\nintrinsic distance vs Euclidean, empty {}² square: max relative error {:.2} %, mean {:.2} %",
        d.size,
        100.0 * d.max_rel,
        100.0 * d.mean_rel
    );
}
