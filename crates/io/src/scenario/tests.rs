use std::path::{Path, PathBuf};

use serde_json::json;
use swarmsteer_core::steer::MeanShiftParams;
use swarmsteer_core::{Boundary, Pde};

use super::{Format as ScenarioFormat, load as load_scenario, parse as parse_scenario, *};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

/// A minimal valid JSON scenario with `extra` merged into (or, for `null`, removed from)
/// the top-level object.
fn json_with(extra: Value) -> String {
    let mut base = json!({
        "map": "m.png",
        "target": [10, 20],
        "max_steps": 100,
        "spawn": {"points": [[1, 2], [3, 4]]},
    });
    for (k, v) in extra.as_object().unwrap() {
        if v.is_null() {
            base.as_object_mut().unwrap().remove(k);
        } else {
            base[k] = v.clone();
        }
    }
    base.to_string()
}

const TOML_BASE: &str = "map = \"m.png\"\ntarget = [10, 20]\nmax_steps = 100\n";

fn parse_json(text: &str) -> Result<Scenario, IoError> {
    parse_scenario(text, ScenarioFormat::Json, Path::new("dir/s.json"))
}

fn parse_toml(text: &str) -> Result<Scenario, IoError> {
    parse_scenario(text, ScenarioFormat::Toml, Path::new("dir/s.toml"))
}

/// Asserts that `result` is an error whose message contains every one of `needles`.
#[track_caller]
fn assert_err(result: Result<Scenario, IoError>, needles: &[&str]) {
    let msg = match result {
        Ok(s) => panic!("expected an error containing {needles:?}, got {s:?}"),
        Err(e) => e.to_string(),
    };
    for needle in needles {
        assert!(msg.contains(needle), "{msg:?} does not contain {needle:?}");
    }
}

#[test]
fn shared_channel_json() {
    let s = load_scenario(&data("channel.json")).unwrap();
    assert_eq!(s.name, "channel");
    assert_eq!(s.source, data("channel.json"));
    assert_eq!(s.map, data("channel.png"));
    assert_eq!(s.target.position, [35.0, 255.0]);
    assert_eq!(s.target.radius, 10.0);
    assert_eq!(
        s.spawn,
        Spawn::Regions {
            regions: vec![[20.0, 33.0, 200.0, 58.0]],
            count: 300,
            seed: 1
        }
    );
    assert_eq!(s.spawn.robot_count(), 300);
    assert_eq!(
        (s.sim.speed, s.sim.max_steps, s.sim.noise, s.dt, s.sim.seed),
        (1.0, 4000, 0.0, 1.0, 0)
    );
    assert_eq!(
        (s.load.threshold, s.load.invert, s.pixel_size_um),
        (128, false, None)
    );
    assert_eq!((s.sim.arrival, s.sim.directions), (Arrival::Absorb, None));
    assert_eq!(s.field, FieldParams::default());
    assert_eq!(s.output, OutputOptions::default());
    assert!(s.policy.is_none() && s.actuator.is_none());
    assert_eq!(s.policy(), PolicySpec::default());
}

#[test]
fn shared_branch_json() {
    let s = load_scenario(&data("branch.json")).unwrap();
    assert_eq!(s.name, "branch");
    assert_eq!(s.map, data("branch.png"));
    assert_eq!(s.target.position, [35.0, 160.0]);
    assert_eq!(s.target.radius, 10.0);
    assert_eq!(
        s.spawn,
        Spawn::Regions {
            regions: vec![
                [360.0, 30.0, 466.0, 80.0],
                [360.0, 100.0, 466.0, 150.0],
                [360.0, 170.0, 466.0, 220.0],
                [360.0, 240.0, 466.0, 290.0],
            ],
            count: 400,
            seed: 2
        }
    );
    assert_eq!(
        (s.sim.speed, s.sim.max_steps, s.sim.noise, s.dt, s.sim.seed),
        (1.0, 3000, 0.0, 1.0, 0)
    );
}

#[test]
fn shared_obstacles_json() {
    let s = load_scenario(&data("obstacles.json")).unwrap();
    assert_eq!(s.name, "obstacles");
    assert_eq!(s.map, data("obstacles.png"));
    assert_eq!(s.target.position, [290.0, 160.0]);
    assert_eq!(
        s.spawn,
        Spawn::Regions {
            regions: vec![[5.0, 5.0, 70.0, 315.0]],
            count: 400,
            seed: 3
        }
    );
    assert_eq!(
        (s.sim.speed, s.sim.max_steps, s.sim.noise, s.dt, s.sim.seed),
        (1.0, 1500, 0.0, 1.0, 0)
    );
}

#[test]
fn toml_equals_json_except_toml_only_fields() {
    let json = load_scenario(&data("channel.json")).unwrap();
    let toml = load_scenario(&data("channel.toml")).unwrap();
    assert_eq!(toml.source, data("channel.toml"));
    assert_eq!(toml.load.threshold, 100);
    assert_eq!(toml.pixel_size_um, Some(2.5));
    assert_eq!(toml.sim.arrival, Arrival::Continue);
    assert_eq!(toml.sim.directions, Some(8));
    assert!(toml.policy.is_some());
    let stripped = Scenario {
        source: json.source.clone(),
        load: json.load.clone(),
        pixel_size_um: None,
        sim: SimParams {
            arrival: Arrival::Absorb,
            directions: None,
            ..toml.sim.clone()
        },
        field: FieldParams::default(),
        policy: None,
        ..toml
    };
    assert_eq!(stripped, json);
}

#[test]
fn sections_are_the_cores_parameter_structs() {
    let s = load_scenario(&data("channel.toml")).unwrap();
    assert_eq!(
        s.field,
        FieldParams {
            pde: Pde::Biharmonic,
            boundary: Boundary::Distance,
            tolerance: Some(1e-8),
            ..FieldParams::default()
        }
    );
    assert_eq!(
        s.policy,
        Some(PolicySpec::MeanShift(MeanShiftParams {
            window_deg: 60.0,
            ..MeanShiftParams::default()
        }))
    );
    assert_eq!(
        s.output,
        OutputOptions {
            gif: true,
            frames: 200
        }
    );

    // A key a section's struct does not have is named with its section.
    assert_err(
        parse_toml(&format!(
            "{TOML_BASE}spawn.points = [[1, 1]]\n[output]\nstamp = 1979-05-27T07:32:00Z\n"
        )),
        &["'output.stamp'", "unknown field"],
    );
    assert_err(
        parse_toml(&format!("{TOML_BASE}spawn.points = [[1, 1]]\npolicy = 3\n")),
        &["'policy'", "dir/s.toml"],
    );
    assert_err(
        parse_toml(&format!(
            "{TOML_BASE}spawn.points = [[1, 1]]\n[field]\ntolerance = nan\n"
        )),
        &["field.tolerance", "finite"],
    );
    // Types come from serde, ranges from the core's validate, both with the key.
    assert_err(
        parse_toml(&format!(
            "{TOML_BASE}spawn.points = [[1, 1]]\n[field]\npde = \"quartic\"\n"
        )),
        &["'field.pde'", "quartic"],
    );
    assert_err(
        parse_toml(&format!(
            "{TOML_BASE}spawn.points = [[1, 1]]\n[field]\ntolerance = 2.0\n"
        )),
        &["'field.tolerance'", "below 1", "found 2"],
    );
    assert_err(
        parse_toml(&format!(
            "{TOML_BASE}spawn.points = [[1, 1]]\n[policy]\nname = \"mean-shift\"\nwindow_deg = -5\n"
        )),
        &["'policy.window_deg'", "found -5"],
    );
    assert_err(
        parse_toml(&format!(
            "{TOML_BASE}spawn.points = [[1, 1]]\n[robots]\nstick_wall = 1.5\n"
        )),
        &["'robots.stick_wall'", "probability", "found 1.5"],
    );
    assert_err(
        parse_toml(&format!(
            "{TOML_BASE}spawn.points = [[1, 1]]\n[robots]\nspeed_spread = 0.1\n"
        )),
        &["'robots.speed_spread'", "unknown field"],
    );
    assert_err(
        parse_toml(&format!(
            "{TOML_BASE}spawn.points = [[1, 1]]\npreset = \"fast\"\n"
        )),
        &["'preset'", "unknown preset 'fast'", "paper-rig"],
    );
}

#[test]
fn a_preset_and_robots_keys_combine() {
    let s = parse_toml(&format!(
        "{TOML_BASE}spawn.points = [[1, 1]]\npreset = \"paper-rig\"\n[robots]\nstick_wall = 0.5\n"
    ))
    .unwrap();
    let rig = swarmsteer_core::sim::Preset::named("paper-rig").unwrap();
    assert_eq!(s.sim.robots.stick_wall, 0.5);
    assert_eq!(s.sim.robots.speed_cv, rig.robots.speed_cv);
    assert_eq!(s.sim.noise, rig.noise);
    // Another preset keeps the scenario's [robots] keys on top.
    let mut ideal = s.clone();
    ideal.apply_preset("ideal").unwrap();
    assert_eq!(
        (
            ideal.sim.robots.stick_wall,
            ideal.sim.robots.speed_cv,
            ideal.sim.noise
        ),
        (0.5, 0.0, 0.0)
    );
}

#[test]
fn an_out_of_range_value_is_reported_once_with_its_key() {
    for (extra, key, reason) in [
        (
            json!({"speed": -1}),
            "speed",
            "must be a finite number > 0, found -1",
        ),
        (json!({"noise": -0.5}), "noise", "found -0.5"),
        (
            json!({"max_steps": 0}),
            "max_steps",
            "must be at least 1, found 0",
        ),
        (json!({"directions": 5000}), "directions", "at most 3600"),
        (json!({"target_radius": -2}), "target_radius", "found -2"),
    ] {
        let msg = parse_json(&json_with(extra)).unwrap_err().to_string();
        assert!(
            msg.starts_with(&format!("scenario 'dir/s.json': key '{key}': ")),
            "{msg}"
        );
        assert!(msg.contains(reason), "{msg}");
        // Checked once: one key named, not wrapped by a second check's message.
        assert_eq!(msg.matches("key '").count(), 1, "{msg}");
        assert!(!msg.contains("invalid parameter"), "{msg}");
    }
}

#[test]
fn defaults_and_points() {
    let s = parse_json(&json_with(json!({}))).unwrap();
    assert_eq!(s.name, "s");
    assert_eq!(s.map, Path::new("dir/m.png"));
    assert_eq!(s.spawn, Spawn::Points(vec![[1.0, 2.0], [3.0, 4.0]]));
    assert_eq!(s.spawn.robot_count(), 2);
    assert_eq!(
        (s.target.radius, s.sim.speed, s.sim.noise, s.dt, s.sim.seed),
        (0.0, 1.0, 0.0, 1.0, 0)
    );
    assert_eq!((s.load.threshold, s.load.invert), (128, false));
    assert_eq!(
        (s.sim.motion, s.sim.arrival),
        (Motion::Slide, Arrival::Absorb)
    );

    // null counts as missing; integral floats are integers; regions seed defaults to 0.
    let s = parse_json(&json_with(json!({
        "speed": null, "max_steps": 4000.0,
        "spawn": {"regions": [[0, 0, 5, 5]], "count": 3}
    })))
    .unwrap();
    assert_eq!((s.sim.speed, s.sim.max_steps), (1.0, 4000));
    assert_eq!(
        s.spawn,
        Spawn::Regions {
            regions: vec![[0.0, 0.0, 5.0, 5.0]],
            count: 3,
            seed: 0
        }
    );
}

#[test]
fn relative_and_absolute_map_paths() {
    let text = json_with(json!({"map": "../maps/a.png"}));
    let s = parse_scenario(&text, ScenarioFormat::Json, Path::new("/x/runs/s.json")).unwrap();
    assert_eq!(s.map, Path::new("/x/runs/../maps/a.png"));

    let s = parse_scenario(&text, ScenarioFormat::Json, Path::new("s.json")).unwrap();
    assert_eq!(s.map, Path::new("../maps/a.png"));

    let abs = std::env::temp_dir().join("a.png");
    let text = json_with(json!({"map": abs.to_str().unwrap()}));
    let s = parse_scenario(&text, ScenarioFormat::Json, Path::new("/x/runs/s.json")).unwrap();
    assert_eq!(s.map, abs);
}

#[test]
fn load_resolves_against_the_file_folder() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("maps")).unwrap();
    std::fs::copy(data("channel.png"), dir.path().join("maps/c.png")).unwrap();
    std::fs::create_dir(dir.path().join("runs")).unwrap();
    let file = dir.path().join("runs/Run.TOML");
    std::fs::write(
        &file,
        "map = \"../maps/c.png\"\ntarget = [1, 1]\nmax_steps = 5\nspawn.points = [[2, 2]]\n",
    )
    .unwrap();
    let s = load_scenario(&file).unwrap();
    assert_eq!(s.name, "Run");
    assert_eq!(s.map, dir.path().join("runs/../maps/c.png"));
    assert!(s.map.is_file());

    // The same file with a missing map.
    std::fs::write(
        &file,
        "map = \"nope.png\"\ntarget = [1, 1]\nmax_steps = 5\nspawn.points = [[2, 2]]\n",
    )
    .unwrap();
    let missing = dir.path().join("runs/nope.png");
    let err = load_scenario(&file).unwrap_err();
    assert!(matches!(&err, IoError::ScenarioMapMissing { map, .. } if *map == missing));
    let msg = err.to_string();
    assert!(msg.contains(&missing.display().to_string()), "{msg}");
    assert!(msg.contains(&file.display().to_string()), "{msg}");
}

#[test]
fn extension_and_read_errors() {
    let err = load_scenario(Path::new("runs/s.yaml")).unwrap_err();
    assert!(matches!(err, IoError::ScenarioExtension { .. }));
    let msg = err.to_string();
    assert!(
        msg.contains("runs/s.yaml") && msg.contains(".json") && msg.contains(".toml"),
        "{msg}"
    );
    assert!(load_scenario(Path::new("runs/noext")).is_err());
    assert_eq!(
        ScenarioFormat::from_path(Path::new("a.JsOn")).unwrap(),
        ScenarioFormat::Json
    );
    assert_eq!(
        ScenarioFormat::from_path(Path::new("a.Toml")).unwrap(),
        ScenarioFormat::Toml
    );

    let err = load_scenario(Path::new("/nonexistent/s.json")).unwrap_err();
    assert!(matches!(
        err,
        IoError::Read {
            what: "scenario",
            ..
        }
    ));
    assert!(err.to_string().contains("/nonexistent/s.json"));
}

#[test]
fn syntax_errors_have_line_and_column() {
    let err = parse_json("{\n  \"map\": \"m.png\",\n  \"target\": [1, 2\n}").unwrap_err();
    match &err {
        IoError::ScenarioSyntax {
            format,
            line,
            column,
            ..
        } => {
            assert_eq!(*format, "JSON");
            assert_eq!(*line, 4);
            assert!(*column >= 1);
        }
        other => panic!("{other:?}"),
    }
    assert!(
        err.to_string()
            .starts_with("scenario 'dir/s.json' line 4, column "),
        "{err}"
    );

    let err = parse_toml("map = \"m.png\"\ntarget = [1, 2\nmax_steps = 3\n").unwrap_err();
    match &err {
        IoError::ScenarioSyntax { format, line, .. } => {
            assert_eq!(*format, "TOML");
            assert!(*line >= 2, "{err}");
        }
        other => panic!("{other:?}"),
    }
    let err = parse_toml("a = 1\nb = = 2\n").unwrap_err();
    assert!(
        matches!(
            err,
            IoError::ScenarioSyntax {
                line: 2,
                column: 5,
                ..
            }
        ),
        "{err}"
    );
    assert_err(parse_json("[1, 2]"), &["dir/s.json", "expected an object"]);
}

#[test]
fn unknown_keys() {
    assert_err(
        parse_json(&json_with(json!({"sped": 1}))),
        &["'sped'", "unknown field", "dir/s.json"],
    );
    assert_err(
        parse_json(&json_with(json!({"threshold": 100}))),
        &["'threshold'", "only in TOML"],
    );
    assert_err(
        parse_toml(&format!("{TOML_BASE}colour = 1\nspawn.points = [[1, 1]]\n")),
        &["'colour'", "unknown field", "dir/s.toml"],
    );
    assert_err(
        parse_json(&json_with(json!({"spawn": {"points": [[1, 1]], "cnt": 3}}))),
        &["'spawn.cnt'", "unknown field"],
    );
}

#[test]
fn missing_required_keys() {
    for key in ["map", "target", "spawn", "max_steps"] {
        assert_err(
            parse_json(&json_with(json!({ key: null }))),
            &[&format!("'{key}'"), "missing"],
        );
    }
    assert_err(
        parse_json(&json_with(json!({"spawn": {"regions": [[0, 0, 1, 1]]}}))),
        &["'spawn.count'", "missing"],
    );
}

#[test]
fn bad_numbers() {
    let cases = [
        (json!({"speed": 0}), "'speed'"),
        (json!({"speed": -1.5}), "'speed'"),
        (json!({"dt": 0.0}), "'dt'"),
        (json!({"noise": -0.1}), "'noise'"),
        (json!({"target_radius": -1}), "'target_radius'"),
        (json!({"max_steps": 0}), "'max_steps'"),
        (json!({"max_steps": 10.5}), "'max_steps'"),
        (json!({"max_steps": -3}), "'max_steps'"),
        (json!({"seed": -1}), "'seed'"),
        (json!({"speed": "fast"}), "'speed'"),
        (json!({"target": [1]}), "'target'"),
        (json!({"target": [1, "y"]}), "'target[1]'"),
        (json!({"name": ""}), "'name'"),
        (json!({"map": 3}), "'map'"),
    ];
    for (extra, key) in cases {
        assert_err(parse_json(&json_with(extra)), &[key, "dir/s.json"]);
    }
    // NaN and infinities can only be written in TOML.
    for (line, key) in [
        ("speed = nan", "'speed'"),
        ("dt = inf", "'dt'"),
        ("noise = -inf", "'noise'"),
        ("target_radius = nan", "'target_radius'"),
        ("pixel_size_um = 0.0", "'pixel_size_um'"),
        ("threshold = 256", "'threshold'"),
        ("invert = 1", "'invert'"),
    ] {
        assert_err(
            parse_toml(&format!("{TOML_BASE}{line}\nspawn.points = [[1, 1]]\n")),
            &[key, "dir/s.toml"],
        );
    }
    assert_err(
        parse_toml("map = \"m.png\"\ntarget = [nan, 2]\nmax_steps = 1\nspawn.points = [[1, 1]]\n"),
        &["'target[0]'", "finite"],
    );
}

#[test]
fn bad_spawn() {
    let cases = [
        (json!({"points": []}), "'spawn.points'"),
        (
            json!({"regions": [[0, 0, 5, 5]], "count": 0}),
            "'spawn.count'",
        ),
        (json!({"regions": [], "count": 3}), "'spawn.regions'"),
        (
            json!({"regions": [[0, 0, 5, 5], [5, 0, 5, 5]], "count": 3}),
            "'spawn.regions[1]'",
        ),
        (
            json!({"regions": [[0, 6, 5, 5]], "count": 3}),
            "'spawn.regions[0]'",
        ),
        (
            json!({"regions": [[0, 0, 5]], "count": 3}),
            "'spawn.regions[0]'",
        ),
        (json!({"points": [[1, 1], [2]]}), "'spawn.points[1]'"),
        (
            json!({"points": [[1, 1]], "regions": [[0, 0, 5, 5]]}),
            "'spawn'",
        ),
        (json!({}), "'spawn'"),
        (json!({"points": [[1, 1]], "count": 4}), "'spawn.count'"),
        (json!({"points": [[1, 1]], "seed": 4}), "'spawn.seed'"),
        (json!([[1, 1]]), "'spawn'"),
    ];
    for (spawn, key) in cases {
        assert_err(parse_json(&json_with(json!({ "spawn": spawn }))), &[key]);
    }
    assert_err(
        parse_toml(&format!(
            "{TOML_BASE}[spawn]\npoints = [[1, 1], [2, nan]]\n"
        )),
        &["'spawn.points[1][1]'", "finite"],
    );
    assert_err(
        parse_toml(&format!(
            "{TOML_BASE}[spawn]\nregions = [[0, 0, inf, 5]]\ncount = 2\n"
        )),
        &["'spawn.regions[0][2]'", "finite"],
    );
}

#[test]
fn arrival_and_directions() {
    let ok = parse_toml(&format!(
        "{TOML_BASE}arrival = \"continue\"\ndirections = 4\nmotion = \"grid\"\nspawn.points = [[1, 1]]\n"
    ))
    .unwrap();
    assert_eq!(
        (ok.sim.arrival, ok.sim.directions, ok.sim.motion),
        (Arrival::Continue, Some(4), Motion::Grid)
    );
    // Under grid motion the default policy gathers.
    assert_eq!(ok.policy().name(), "gather");
    for (line, key) in [
        ("motion = \"hover\"", "'motion'"),
        ("motion = 3", "'motion'"),
        ("arrival = \"bounce\"", "'arrival'"),
        ("arrival = 1", "'arrival'"),
        ("directions = 1", "'directions'"),
        ("directions = -4", "'directions'"),
        ("motion = \"grid\"\ndirections = 6", "'directions'"),
    ] {
        assert_err(
            parse_toml(&format!("{TOML_BASE}{line}\nspawn.points = [[1, 1]]\n")),
            &[key],
        );
    }
}

#[test]
fn duplicate_json_keys_are_errors_at_any_depth() {
    let dup = r#"{"map": "m.png", "target": [1, 1], "max_steps": 10, "max_steps": 20,
        "spawn": {"points": [[1, 1]]}}"#;
    let e = parse_json(dup).unwrap_err().to_string();
    assert!(
        e.contains("duplicate key 'max_steps'") && e.contains("line 1"),
        "{e}"
    );
    let nested = r#"{"map": "m.png", "target": [1, 1], "max_steps": 10,
        "spawn": {"points": [[1, 1]], "points": [[2, 2]]}}"#;
    let e = parse_json(nested).unwrap_err().to_string();
    assert!(
        e.contains("duplicate key 'points'") && e.contains("line 2"),
        "{e}"
    );
}

#[test]
fn a_byte_order_mark_is_accepted_in_json_and_toml() {
    let text = format!("\u{feff}{}", json_with(json!({})));
    assert_eq!(parse_json(&text).unwrap().sim.max_steps, 100);
    let toml = format!("\u{feff}{TOML_BASE}spawn.points = [[1, 2]]\n");
    assert_eq!(parse_toml(&toml).unwrap().sim.max_steps, 100);
}

#[test]
fn a_folder_as_scenario_or_map_says_it_is_a_folder() {
    let dir = tempfile::tempdir().unwrap();
    let sub = dir.path().join("maps.json");
    std::fs::create_dir(&sub).unwrap();
    let e = load_scenario(&sub).unwrap_err().to_string();
    assert!(e.contains("is a folder"), "{e}");
    let s = dir.path().join("s.json");
    std::fs::write(
        &s,
        r#"{"map": ".", "target": [1, 1], "max_steps": 10, "spawn": {"points": [[1, 1]]}}"#,
    )
    .unwrap();
    let e = load_scenario(&s).unwrap_err().to_string();
    assert!(e.contains("map") && e.contains("is a folder"), "{e}");
}
