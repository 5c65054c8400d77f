//! temp
fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .map(|s| s.parse().unwrap())
        .collect();
    let rows = swarmsteer::bench::run(&sizes, 1).unwrap();
    print!("{}", swarmsteer::bench::table(&rows));
}
