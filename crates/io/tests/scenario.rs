//! The scenario API as a front end other than the command line uses it: load a file or
//! parse text, change settings, prepare the run, simulate it with the core.

use std::path::{Path, PathBuf};

use swarmsteer_core::sim::{Driver, Swarm, simulate};

/// Watches nothing.
fn ignore(_: usize, _: &Swarm<2>, _: [f64; 2]) {}
use swarmsteer_io::scenario::{self, Format, Spawn};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

const LIMIT: u64 = 8_000_000_000;

#[test]
fn a_shared_scenario_loads_prepares_and_runs() {
    let sc = scenario::load(&data("branch.json")).unwrap();
    assert_eq!(sc.policy().name(), "critical");
    let prep = scenario::prepare(sc, LIMIT).unwrap();
    assert_eq!(prep.name, "branch");
    assert_eq!(prep.start.len(), 400);
    assert!(prep.field.stats().converged);
    // Every robot starts on free space, inside one of the scenario's regions.
    let Spawn::Regions { regions, .. } = scenario::load(&data("branch.json")).unwrap().spawn else {
        panic!("branch.json draws its robots in regions");
    };
    for p in &prep.start {
        assert!(prep.field.grid().point_is_free(*p), "{p:?}");
        assert!(
            regions
                .iter()
                .any(|r| (r[0]..r[2]).contains(&p[0]) && (r[1]..r[3]).contains(&p[1])),
            "{p:?}"
        );
    }
    // The same scenario prepared twice places the same robots (seeded).
    let again = scenario::prepare(scenario::load(&data("branch.json")).unwrap(), LIMIT).unwrap();
    assert_eq!(again.start, prep.start);
}

#[test]
fn a_scenario_from_text_with_changed_settings_runs_to_the_target() {
    let dir = tempfile::tempdir().unwrap();
    // A 12×5 corridor with the target at its left end.
    let row = "1".repeat(12).chars().map(String::from).collect::<Vec<_>>();
    let csv = vec![row.join(","); 5].join("\n");
    std::fs::write(dir.path().join("corridor.csv"), csv).unwrap();
    let text = r#"
        map = "corridor.csv"
        target = [0, 2]
        target_radius = 1
        max_steps = 10
        spawn.points = [[11, 2], [10, 1]]
        [policy]
        name = "farthest"
    "#;
    let mut sc = scenario::parse(text, Format::Toml, &dir.path().join("c.toml")).unwrap();
    assert_eq!(sc.sim.max_steps, 10);
    // A front end changes a setting and checks it with the core, as the CLI does.
    sc.sim.max_steps = 100;
    sc.sim.validate().unwrap();
    let prep = scenario::prepare(sc, LIMIT).unwrap();
    assert_eq!(prep.policy.name(), "farthest");
    let mut swarm = Swarm::new(&prep.field, prep.start.clone()).unwrap();
    let mut policy = prep.policy.build::<2>().unwrap();
    let outcome = simulate(
        &prep.field,
        &mut swarm,
        Driver::Policy(policy.as_mut()),
        &prep.sim,
        &mut ignore,
    )
    .unwrap();
    assert_eq!(outcome.reached, 2);
    assert!(outcome.steps.len() < 100, "{}", outcome.steps.len());
}

#[test]
fn what_needs_the_map_is_checked_by_prepare_with_the_key() {
    let load = |text: &str| {
        let sc = scenario::parse(text, Format::Json, &data("x.json")).unwrap();
        scenario::prepare(sc, LIMIT)
            .map(|_| ())
            .unwrap_err()
            .to_string()
    };
    // The target in a wall of the branch map, a robot in a wall, a region in a wall.
    let e = load(
        r#"{"map": "branch.png", "target": [0, 0], "max_steps": 5, "spawn": {"points": [[440, 45]]}}"#,
    );
    assert!(e.contains("key 'target'") && e.contains("obstacle"), "{e}");
    let e = load(
        r#"{"map": "branch.png", "target": [35, 160], "max_steps": 5, "spawn": {"points": [[440, 45], [1, 1]]}}"#,
    );
    assert!(
        e.contains("key 'spawn.points[1]'") && e.contains("robot 1"),
        "{e}"
    );
    let e = load(
        r#"{"map": "branch.png", "target": [35, 160], "max_steps": 5, "spawn": {"regions": [[0, 0, 2, 2]], "count": 3}}"#,
    );
    assert!(e.contains("key 'spawn'") && e.contains("region 0"), "{e}");
}

#[test]
fn a_run_too_large_for_the_limit_is_refused_before_the_map_is_read() {
    let sc = scenario::load(&data("channel.json")).unwrap();
    let e = scenario::prepare(sc, 1000).map(|_| ()).unwrap_err();
    assert!(matches!(e, swarmsteer_io::IoError::TooLarge(_)), "{e}");
    assert!(e.to_string().contains("300 robots"), "{e}");
}

#[test]
fn an_out_of_range_value_is_named_once_and_in_range_values_pass() {
    let text = |speed: &str| {
        format!(
            r#"{{"map": "m.png", "target": [1, 1], "max_steps": 5, "speed": {speed},
                "spawn": {{"points": [[2, 2]]}}}}"#
        )
    };
    let e = scenario::parse(&text("0"), Format::Json, Path::new("s.json"))
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "scenario 's.json': key 'speed': must be a finite number > 0, found 0"
    );
    let sc = scenario::parse(&text("2.5"), Format::Json, Path::new("s.json")).unwrap();
    assert_eq!(sc.sim.speed, 2.5);
}
