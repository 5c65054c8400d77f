//! The JSON API over real HTTP: every endpoint, bad requests answered with JSON
//! errors while the server keeps serving, wall edits, and stepped runs that repeat
//! and match the simulation.

mod util;

use std::sync::Arc;
use std::time::Duration;

use serde_json::json;
use swarmsteer_core::sim::{Driver, SimParams, Swarm, simulate, spawn_in_regions};
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_core::{FieldParams, FieldSolver, Grid2, Target, maps};
use swarmsteer_server::frame;
use swarmsteer_server::{Server, ServerConfig, Watched};
use util::*;

/// A free pixel in the trunk of the branch map, and one in its solid corner.
const TRUNK: [f64; 2] = [100.0, 160.0];

#[test]
fn every_endpoint_answers() {
    let server = start(branch(100));
    let a = server.local_addr();
    for (path, kind) in [
        ("/", "text/html"),
        ("/viewer.js", "text/javascript"),
        ("/viewer.css", "text/css"),
        ("/favicon.svg", "image/svg+xml"),
    ] {
        let r = get(a, path);
        assert_eq!(r.status, 200, "{path}");
        assert!(
            r.header("content-type").unwrap().starts_with(kind),
            "{path}: {:?}",
            r.headers
        );
        assert!(!r.body.is_empty());
    }
    assert!(get(a, "/").text().contains("/viewer.js"));

    // The state, with and without the positions.
    let s = get_json(a, "/api/state");
    for key in [
        "step",
        "running",
        "policy",
        "target",
        "target_radius",
        "robots",
        "reached",
        "positions",
        "direction",
    ] {
        assert!(s.get(key).is_some(), "no '{key}' in {s}");
    }
    assert_eq!(s["robots"], 100);
    assert_eq!(s["positions"].as_array().unwrap().len(), 100);
    assert_eq!(s["target"], json!([35.0, 160.0]));
    assert_eq!(
        (s["step"].as_u64(), s["running"].as_bool()),
        (Some(0), Some(false))
    );
    let s = get_json(a, "/api/state?positions=false");
    assert!(s.get("positions").is_none());

    // The field picture.
    let f = get_json(a, "/api/field");
    assert_eq!(
        (f["width"].as_u64(), f["height"].as_u64()),
        (Some(480), Some(320))
    );
    assert!(!f["arrows"].as_array().unwrap().is_empty());
    let b = get(a, "/api/field.bin");
    assert_eq!(&b.body[..4], b"SWP1");
    assert!(b.body.len() >= 20 + 2 * 480 * 320);

    // Steps, the reach curve and the exports.
    let s = post_ok(a, "/api/control", r#"{"action": "step", "steps": 5}"#);
    assert_eq!(
        (s["steps_taken"].as_u64(), s["step"].as_u64()),
        (Some(5), Some(5))
    );
    let r = get_json(a, "/api/reach");
    assert_eq!(r["steps"], 5);
    assert_eq!(r["reached"].as_array().unwrap().len(), 5);
    let plan = get(a, "/api/plan.csv");
    assert_eq!(plan.status, 200);
    assert!(
        plan.header("content-disposition")
            .unwrap()
            .contains("plan.csv")
    );
    let plan = swarmsteer_io::parse_plan(&plan.text(), "plan.csv".as_ref()).unwrap();
    assert_eq!(plan.len(), 5);
    let sc = get(a, "/api/scenario.json").json();
    assert_eq!(
        (sc["name"].as_str(), sc["map"].as_str()),
        (Some("branch"), Some("branch-map.csv"))
    );
    let map = get(a, "/api/map.csv").text();
    assert_eq!(map.lines().filter(|l| !l.starts_with('#')).count(), 320);
    let toml = get(a, "/api/scenario.toml");
    assert!(
        toml.header("content-disposition")
            .unwrap()
            .contains("scenario.toml")
    );
    let parsed = swarmsteer_io::scenario::parse(
        &toml.text(),
        swarmsteer_io::scenario::Format::Toml,
        "scenario.toml".as_ref(),
    )
    .unwrap();
    let policy = get_json(a, "/api/state")["policy"].clone();
    assert_eq!(
        parsed.policy.map(|p| p.name().to_string()),
        policy.as_str().map(str::to_string)
    );

    // Target, walls, policy, settings, spawn, play/pause/reset.
    let t = post_ok(
        a,
        "/api/target",
        r#"{"target": [100, 160], "target_radius": 6}"#,
    );
    assert!(t["solve_ms"].as_f64().unwrap() > 0.0, "{t}");
    assert_eq!(t["target"], json!(TRUNK));
    let s = get_json(a, "/api/state?positions=false");
    assert_eq!(
        (s["target"].clone(), s["target_radius"].as_f64()),
        (json!(TRUNK), Some(6.0))
    );
    let w = post_ok(a, "/api/walls", r#"{"add": [[60, 150, 64, 158]]}"#);
    assert!(w["prepare_ms"].as_f64().unwrap() > 0.0 && w["solve_ms"].as_f64().unwrap() > 0.0);
    assert!(w["changed"].as_u64().unwrap() > 0, "{w}");
    let p = post_ok(a, "/api/policy", r#"{"name": "mean-shift"}"#);
    assert_eq!(p["policy"], "mean-shift");
    let s = post_ok(a, "/api/settings", r#"{"noise": 0.2, "steps_per_s": 120}"#);
    assert_eq!(
        (s["noise"].as_f64(), s["steps_per_s"].as_f64()),
        (Some(0.2), Some(120.0))
    );
    let s = post_ok(
        a,
        "/api/spawn",
        r#"{"count": 50, "regions": [[360, 30, 466, 80]], "seed": 4}"#,
    );
    assert_eq!(
        (s["robots"].as_u64(), s["step"].as_u64()),
        (Some(50), Some(0))
    );
    assert_eq!(
        post_ok(a, "/api/control", r#"{"action": "play"}"#)["running"],
        true
    );
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(
        post_ok(a, "/api/control", r#"{"action": "pause"}"#)["running"],
        false
    );
    assert!(get_json(a, "/api/state")["step"].as_u64().unwrap() > 0);
    assert_eq!(
        post_ok(a, "/api/control", r#"{"action": "reset"}"#)["step"],
        0
    );

    // The WebSocket: the current frame at once.
    let mut ws = Ws::connect(a, "/api/ws");
    let (h, positions, states) = frame::decode(&ws.next_binary().unwrap()).unwrap();
    assert_eq!((h.step, positions.len(), states.len()), (0, 50, 50));
    assert_eq!(h.size, [480, 320]);
    server.stop();
}

#[test]
fn bad_requests_get_json_errors_and_the_server_keeps_serving() {
    let server = start(branch(30));
    let a = server.local_addr();
    let cases = [
        ("/api/control", "{", 400, "bad JSON"),
        ("/api/control", "", 400, "empty"),
        ("/api/control", "\u{1}\u{2}", 400, "bad JSON"),
        (
            "/api/control",
            r#"{"action": "jump"}"#,
            400,
            "unknown variant `jump`",
        ),
        (
            "/api/control",
            r#"{"action": "play", "x": 1}"#,
            400,
            "unknown field `x`",
        ),
        (
            "/api/control",
            r#"{"action": "play", "steps": 3}"#,
            400,
            "steps",
        ),
        (
            "/api/control",
            r#"{"action": "step", "steps": 0}"#,
            400,
            "between 1 and",
        ),
        (
            "/api/control",
            r#"{"action": "step", "steps": 100000}"#,
            400,
            "between 1 and",
        ),
        ("/api/control", "[1, 2]", 400, "bad JSON"),
        ("/api/target", r#"{"target": [5, 5]}"#, 400, "obstacle"),
        (
            "/api/target",
            r#"{"target": [-40, 5]}"#,
            400,
            "outside the map",
        ),
        (
            "/api/target",
            r#"{"target": [479.6, 160]}"#,
            400,
            "outside the map",
        ),
        (
            "/api/target",
            r#"{"target": [100, 160], "target_radius": -1}"#,
            400,
            "target_radius",
        ),
        ("/api/target", r#"{"target": "here"}"#, 400, "'target'"),
        ("/api/target", r#"{"target": [1e400, 1]}"#, 400, "bad JSON"),
        ("/api/target", r#"{}"#, 400, "missing field `target`"),
        ("/api/walls", r#"{"add": [[1, 2, 3]]}"#, 400, "'add[0]'"),
        ("/api/walls", r#"{"add": [[9, 2, 3, 4]]}"#, 400, "x1 > x0"),
        (
            "/api/walls",
            r#"{"add": [[30, 150, 40, 170]]}"#,
            400,
            "target",
        ),
        (
            "/api/walls",
            r#"{"add": [[0, 0, 480, 320]]}"#,
            400,
            "target",
        ),
        (
            "/api/walls",
            r#"{"paint": []}"#,
            400,
            "unknown field `paint`",
        ),
        ("/api/policy", r#"{"name": "nope"}"#, 400, "critical"),
        ("/api/settings", r#"{"noise": -1}"#, 400, "noise"),
        (
            "/api/settings",
            r#"{"motion": "grid", "noise": 0.5}"#,
            400,
            "noise",
        ),
        (
            "/api/settings",
            r#"{"motion": "teleport"}"#,
            400,
            "unknown variant",
        ),
        ("/api/settings", r#"{"steps_per_s": 0}"#, 400, "steps_per_s"),
        ("/api/spawn", r#"{"count": 0}"#, 400, "count"),
        (
            "/api/spawn",
            r#"{"count": 5, "regions": [[0, 0, 3, 3]]}"#,
            400,
            "region",
        ),
        ("/api/nope", "{}", 404, "no such endpoint"),
    ];
    for (path, body, status, needle) in cases {
        let r = post(a, path, body);
        assert_eq!(r.status, status, "POST {path} {body}: {}", r.text());
        assert_eq!(
            r.header("content-type"),
            Some("application/json"),
            "{path} {body}"
        );
        let e = r.json();
        let msg = e["error"]
            .as_str()
            .unwrap_or_else(|| panic!("no error in {e}"));
        assert!(msg.contains(needle), "POST {path} {body}: {msg}");
    }
    let r = get(a, "/api/target");
    assert_eq!(r.status, 405);
    assert!(r.json()["error"].as_str().unwrap().contains("GET"));
    let r = get(a, "/no/such/page");
    assert_eq!((r.status, r.json()["error"].is_string()), (404, true));

    // A body over the limit: 413, or the connection closed before all of it was
    // sent; the server goes on either way.
    let huge = format!(
        "{{\"add\": [{}[0, 0, 1, 1]]}}",
        "[0, 0, 1, 1], ".repeat(200_000)
    );
    assert!(huge.len() > 2 * swarmsteer_server::DEFAULT_BODY_LIMIT);
    if let Some(r) = request_large(a, "/api/walls", huge.into_bytes()) {
        assert_eq!(r.status, 413, "{}", r.text());
        assert!(
            r.json()["error"]
                .as_str()
                .unwrap()
                .contains("larger than the limit")
        );
    }
    // Nothing changed, and the server answers as before.
    let s = get_json(a, "/api/state?positions=false");
    assert_eq!(
        (s["step"].as_u64(), s["field_version"].as_u64()),
        (Some(0), Some(1))
    );
    assert_eq!(s["target"], json!([35.0, 160.0]));
    assert_eq!(
        post_ok(a, "/api/control", r#"{"action": "step"}"#)["steps_taken"],
        1
    );
}

#[test]
fn a_wall_cuts_the_swarm_off_and_erasing_it_frees_it() {
    let server = start(branch(40));
    let a = server.local_addr();
    // Across the trunk, between the leaves and the target.
    let w = post_ok(a, "/api/walls", r#"{"add": [[100, 100, 110, 220]]}"#);
    assert!(w["changed"].as_u64().unwrap() >= 200, "{w}");
    let s = get_json(a, "/api/state?positions=false");
    assert_eq!(
        (s["agents"].as_u64(), s["field_version"].as_u64()),
        (Some(0), Some(2))
    );
    assert_eq!(
        post_ok(a, "/api/control", r#"{"action": "step"}"#)["steps_taken"],
        0
    );
    let map = get(a, "/api/map.csv").text();
    let rows: Vec<&str> = map.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(rows[160].split(',').nth(105), Some("0"));
    assert_eq!(rows[160].split(',').nth(95), Some("1"));
    let bin = get(a, "/api/field.bin").body;
    let class = |x: usize, y: usize| bin[20 + y * 480 + x];
    assert_eq!((class(105, 160), class(95, 160), class(400, 55)), (0, 1, 2));
    // Erased: every robot takes part again and moves.
    post_ok(a, "/api/walls", r#"{"remove": [[100, 100, 110, 220]]}"#);
    let s = get_json(a, "/api/state?positions=false");
    assert_eq!(s["agents"], 40);
    assert_eq!(
        post_ok(a, "/api/control", r#"{"action": "step"}"#)["steps_taken"],
        1
    );
}

/// The positions after `steps` steps of a server on the branch map with 60 robots,
/// noise 0.3 and seed 5.
fn stepped_positions(steps: usize) -> Vec<[f64; 2]> {
    let server = start(branch(60));
    let a = server.local_addr();
    post_ok(a, "/api/settings", r#"{"noise": 0.3, "seed": 5}"#);
    post_ok(a, "/api/control", r#"{"action": "reset"}"#);
    let mut done = 0;
    while done < steps {
        let n = (steps - done).min(40);
        let body = json!({"action": "step", "steps": n}).to_string();
        assert_eq!(post_ok(a, "/api/control", &body)["steps_taken"], n);
        done += n;
    }
    serde_json::from_value(get_json(a, "/api/state")["positions"].clone()).unwrap()
}

#[test]
fn stepped_runs_repeat_and_are_the_simulation() {
    let steps = 150;
    let first = stepped_positions(steps);
    assert_eq!(first, stepped_positions(steps), "two servers, the same run");
    // The same run through the core's simulate.
    let m = maps::branch();
    let field = FieldSolver::new(m.canvas.into_grid(), FieldParams::default())
        .unwrap()
        .solve(&Target {
            position: m.target,
            radius: m.target_radius,
        })
        .unwrap();
    let regions = [
        [360.0, 30.0, 466.0, 80.0],
        [360.0, 100.0, 466.0, 150.0],
        [360.0, 170.0, 466.0, 220.0],
        [360.0, 240.0, 466.0, 290.0],
    ];
    let start = spawn_in_regions(&field, &regions, 60, 1).unwrap();
    let params = SimParams {
        noise: 0.3,
        seed: 5,
        max_steps: steps,
        ..SimParams::default()
    };
    let mut swarm = Swarm::new(&field, start).unwrap();
    let mut policy = PolicySpec::default().build::<2>().unwrap();
    let outcome = simulate(
        &field,
        &mut swarm,
        Driver::Policy(&mut *policy),
        &params,
        |_, _, _| {},
    )
    .unwrap();
    assert_eq!(outcome.steps.len(), steps);
    // (The JSON numbers are parsed back within an ulp or so.)
    assert_eq!(first.len(), swarm.positions.len());
    for (a, b) in first.iter().zip(&swarm.positions) {
        assert!(
            (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
            "{a:?} {b:?}"
        );
    }
}

#[test]
fn a_watch_server_shows_observations_and_refuses_changes() {
    let (w, h) = (40, 20);
    let free: Vec<bool> = (0..w * h).map(|i| !(i % w == 20 && i / w < 14)).collect();
    let solver =
        FieldSolver::new(Grid2::new([w, h], &free).unwrap(), FieldParams::default()).unwrap();
    let field = Arc::new(solver.solve(&Target::point([35.0, 5.0])).unwrap());
    let watched = Watched::new("room", "critical", SimParams::default(), Arc::clone(&field));
    let addr = "127.0.0.1:0".parse().unwrap();
    let (server, handle) = Server::start_watch(watched, ServerConfig::new(addr)).unwrap();
    let a = server.local_addr();
    let mut ws = Ws::connect(a, "/api/ws");
    let (h0, p0, _) = frame::decode(&ws.next_binary().unwrap()).unwrap();
    assert!(h0.read_only && p0.is_empty());
    handle.observe(
        &field,
        &[[5.0, 5.0], [10.0, 17.0], [35.0, 5.0]],
        [0.0, 1.0],
        0,
    );
    let (h1, p1, codes) = frame::decode(&ws.next_binary().unwrap()).unwrap();
    assert_eq!((p1.len(), h1.reached, codes[2]), (3, 1, 1));
    assert_eq!(h1.direction, [0.0, 1.0]);
    let s = get_json(a, "/api/state");
    assert_eq!(
        (s["read_only"].as_bool(), s["robots"].as_u64()),
        (Some(true), Some(3))
    );
    for (path, body) in [
        ("/api/control", r#"{"action": "play"}"#),
        ("/api/target", r#"{"target": [5, 5]}"#),
        ("/api/walls", r#"{"add": []}"#),
    ] {
        let r = post(a, path, body);
        assert_eq!(r.status, 403, "{path}");
        assert!(r.json()["error"].as_str().unwrap().contains("read-only"));
    }
    assert_eq!(get(a, "/api/plan.csv").status, 403);
    assert_eq!(get_json(a, "/api/field")["width"], 40);
    server.stop();
}

#[test]
fn a_map_without_a_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("room.csv");
    let mut text = String::new();
    for y in 0..30 {
        let row: Vec<&str> = (0..50)
            .map(|x| if x == 25 && y < 20 { "0" } else { "1" })
            .collect();
        text.push_str(&row.join(","));
        text.push('\n');
    }
    std::fs::write(&map, text).unwrap();
    let scenario = swarmsteer_server::scenario_for_map(&map, [45.0, 5.0], 3.0, 200).unwrap();
    let live = swarmsteer_server::Live::from_scenario(scenario, 1 << 32).unwrap();
    let server = start(live);
    let a = server.local_addr();
    let s = get_json(a, "/api/state");
    assert_eq!(
        (s["robots"].as_u64(), s["name"].as_str()),
        (Some(200), Some("room"))
    );
    // Run it to the end: every robot arrives, and the run pauses by itself.
    post_ok(a, "/api/settings", r#"{"steps_per_s": 2000}"#);
    post_ok(a, "/api/control", r#"{"action": "play"}"#);
    let t0 = std::time::Instant::now();
    loop {
        let s = get_json(a, "/api/state?positions=false");
        if s["reached"] == 200 {
            assert_eq!(s["running"], false);
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(60), "{s}");
        std::thread::sleep(Duration::from_millis(50));
    }
    let e = swarmsteer_server::scenario_for_map(&map, [25.0, 5.0], 0.0, 10).unwrap();
    let err = swarmsteer_server::Live::from_scenario(e, 1 << 32).unwrap_err();
    assert!(err.to_string().contains("target"), "{err}");
}
