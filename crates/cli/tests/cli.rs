//! Drives the real `swarmsteer` binary in temporary folders.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use swarmsteer_io::read_npy_f64;
use swarmsteer_io::scenario::{self, Spawn};

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(name)
}

fn swarmsteer(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_swarmsteer"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Run and expect failure with exit code 1 and a message containing every `needle`.
fn fails_with(args: &[&str], needles: &[&str]) {
    let o = swarmsteer(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: expected '{n}' in: {err}");
    }
}

/// Run and expect a malformed command line: exit code 2, before any work, with a
/// message containing every `needle`.
fn usage_error(args: &[&str], needles: &[&str]) {
    let o = swarmsteer(args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: expected '{n}' in: {err}");
    }
}

#[test]
fn field_writes_arrays_picture_and_json() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let map = data("branch.png");
    let o = swarmsteer(&[
        "field",
        map.to_str().unwrap(),
        "--target",
        "35,160",
        "--target-radius",
        "4",
        "--pixel-size",
        "2.5",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_slice(&o.stdout).expect("stdout is one JSON object");
    for key in [
        "nodes",
        "free_nodes",
        "unknowns",
        "unreachable_nodes",
        "residual",
    ] {
        assert!(v[key].is_number(), "{key} missing: {v}");
    }
    for key in ["load_s", "distance_s", "solve_s", "total_s"] {
        assert!(v["timings"][key].as_f64().unwrap() >= 0.0, "timings.{key}");
    }
    assert_eq!(v["nodes"], 480 * 320);
    assert_eq!(v["unreachable_nodes"], 0);
    assert!(v["residual"].as_f64().unwrap() < 1e-8);
    assert_eq!(v["pde"], "biharmonic");
    assert!(
        (v["max_distance_um"].as_f64().unwrap() / v["max_distance_px"].as_f64().unwrap() - 2.5)
            .abs()
            < 1e-12
    );

    let (shape, phi) = read_npy_f64(&out.join("phi.npy")).unwrap();
    assert_eq!(shape, vec![320, 480]);
    let (_, dist) = read_npy_f64(&out.join("distance.npy")).unwrap();
    let (dshape, dir) = read_npy_f64(&out.join("direction.npy")).unwrap();
    assert_eq!(dshape, vec![320, 480, 2]);
    let free = v["free_nodes"].as_u64().unwrap() as usize;
    assert_eq!(phi.iter().filter(|x| x.is_finite()).count(), free);
    assert_eq!(dist.iter().filter(|x| x.is_finite()).count(), free);
    // Target pixel: φ = 0, direction (0, 0); corner pixel (0, 0) is an obstacle: NaN.
    let i = 160 * 480 + 35;
    assert_eq!(phi[i], 0.0);
    assert_eq!((dir[2 * i], dir[2 * i + 1]), (0.0, 0.0));
    assert!(phi[0].is_nan() && dir[0].is_nan());
    // Far end of the top leaf: the direction points back towards the trunk (left).
    let j = 45 * 480 + 440;
    assert!(dir[2 * j] < -0.8, "({}, {})", dir[2 * j], dir[2 * j + 1]);
    let img = image_size(&out.join("field.png"));
    assert!(img.0 >= 480 && img.1 >= 320);
}

#[test]
fn field_outputs_writes_only_the_files_asked_for_with_the_same_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let map = data("channel.png");
    let run = |out: &Path, extra: &[&str]| {
        let mut args = vec![
            "field",
            map.to_str().unwrap(),
            "--target",
            "35,255",
            "--pde",
            "harmonic",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(extra);
        let o = swarmsteer(&args);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["outputs"].as_array().unwrap().len()
    };
    let (all, some) = (dir.path().join("all"), dir.path().join("some"));
    assert_eq!(run(&all, &[]), 4);
    assert_eq!(run(&some, &["--outputs", "png, phi"]), 2);
    let mut names: Vec<String> = std::fs::read_dir(&some)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["field.png", "phi.npy"]);
    for f in ["phi.npy", "field.png"] {
        assert_eq!(
            std::fs::read(all.join(f)).unwrap(),
            std::fs::read(some.join(f)).unwrap(),
            "{f}"
        );
    }
    // Only the files to be written need --force.
    let only = dir.path().join("only");
    assert_eq!(run(&only, &["--outputs", "distance"]), 1);
    assert_eq!(run(&only, &["--outputs", "direction"]), 1);
    let out = some.to_str().unwrap();
    for (list, needle) in [
        ("phi,phi", "listed twice"),
        ("phi,curl", "unknown output 'curl'"),
        ("", "empty name"),
    ] {
        usage_error(
            &[
                "field",
                map.to_str().unwrap(),
                "--target",
                "35,255",
                "--out",
                out,
                "--outputs",
                list,
            ],
            &[needle],
        );
    }
}

fn image_size(p: &Path) -> (u32, u32) {
    let bytes = std::fs::read(p).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

#[test]
fn existing_outputs_are_not_overwritten_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    std::fs::write(dir.path().join("phi.npy"), b"precious").unwrap();
    let map = data("obstacles.png");
    let args = [
        "field",
        map.to_str().unwrap(),
        "--target",
        "290,160",
        "--out",
        out,
    ];
    fails_with(&args, &["refusing to overwrite", "phi.npy", "--force"]);
    assert_eq!(
        std::fs::read(dir.path().join("phi.npy")).unwrap(),
        b"precious"
    );
    let mut forced = args.to_vec();
    forced.push("--force");
    let o = swarmsteer(&forced);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("residual"));
}

#[test]
fn csv_maps_and_inverted_maps_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("room.csv");
    let mut text = String::new();
    for y in 0..12 {
        let row: Vec<&str> = (0..20)
            .map(|x| if x == 10 && y < 8 { "0" } else { "1" })
            .collect();
        text += &row.join(",");
        text += "\n";
    }
    std::fs::write(&csv, &text).unwrap();
    let out = dir.path().join("a");
    let o = swarmsteer(&[
        "field",
        csv.to_str().unwrap(),
        "--target",
        "17,2",
        "--pde",
        "harmonic",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["free_nodes"], 240 - 8);
    // Inverted, the wall becomes the only free space and the target is an obstacle.
    let out = dir.path().join("b");
    fails_with(
        &[
            "field",
            csv.to_str().unwrap(),
            "--invert",
            "--target",
            "17,2",
            "--out",
            out.to_str().unwrap(),
        ],
        &["inside an obstacle"],
    );
}

#[test]
fn unreachable_pixels_are_reported_and_nan() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("two.csv");
    // Two rooms separated by a full wall at x = 5.
    let text: String = (0..6).map(|_| "1,1,1,1,1,0,1,1,1\n").collect();
    std::fs::write(&csv, text).unwrap();
    let out = dir.path().join("o");
    let o = swarmsteer(&[
        "field",
        csv.to_str().unwrap(),
        "--target",
        "1,1",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("18 free pixels are not connected"));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["unreachable_nodes"], 18);
    let (_, phi) = read_npy_f64(&out.join("phi.npy")).unwrap();
    assert!(phi[8].is_nan() && phi[0].is_finite());
}

#[test]
fn bad_inputs_give_clear_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    let map = data("channel.png");
    let map = map.to_str().unwrap();
    fails_with(
        &["field", "no/such/map.png", "--target", "1,1", "--out", out],
        &["no/such/map.png"],
    );
    let fake = dir.path().join("fake.png");
    std::fs::write(&fake, "this is not an image").unwrap();
    fails_with(
        &[
            "field",
            fake.to_str().unwrap(),
            "--target",
            "1,1",
            "--out",
            out,
        ],
        &["fake.png"],
    );
    let empty = dir.path().join("empty.csv");
    std::fs::write(&empty, "").unwrap();
    fails_with(
        &[
            "field",
            empty.to_str().unwrap(),
            "--target",
            "0,0",
            "--out",
            out,
        ],
        &["empty.csv"],
    );
    let walls = dir.path().join("walls.csv");
    std::fs::write(&walls, "0,0,0\n0,0,0\n").unwrap();
    fails_with(
        &[
            "field",
            walls.to_str().unwrap(),
            "--target",
            "0,0",
            "--out",
            out,
        ],
        &["no free space"],
    );
    fails_with(
        &["field", map, "--target", "400,10", "--out", out],
        &["outside the map"],
    );
    fails_with(
        &["field", map, "--target", "0,0", "--out", out],
        &["inside an obstacle"],
    );
    usage_error(
        &[
            "field",
            map,
            "--target",
            "35,255",
            "--target-radius",
            "-2",
            "--out",
            out,
        ],
        &["target-radius"],
    );
    usage_error(
        &[
            "field",
            map,
            "--target",
            "35,255",
            "--tolerance",
            "-1",
            "--out",
            out,
        ],
        &["tolerance"],
    );
    usage_error(
        &[
            "field",
            map,
            "--target",
            "35,255",
            "--geodesic-guard",
            "120",
            "--out",
            out,
        ],
        &["geodesic_guard"],
    );
    // Nothing was created for the failed runs.
    assert!(!Path::new(out).join("phi.npy").exists());
    // Malformed command lines: exit code 2 from the parser.
    let o = swarmsteer(&["field", map, "--target", "3;4", "--out", out]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("X,Y"));
    let o = swarmsteer(&["field", map, "--target", "nan,4", "--out", out]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn help_explains_the_field_command() {
    let o = swarmsteer(&["field", "--help"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "--target",
        "--pde",
        "--boundary",
        "phi.npy",
        "direction.npy",
        "x = column",
    ] {
        assert!(text.contains(needle), "help lacks {needle}");
    }
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A small scenario on a copy of the branch map, with explicit robots.
fn small_scenario(dir: &Path, extra: &str) -> PathBuf {
    std::fs::copy(data("branch.png"), dir.join("branch.png")).unwrap();
    write(
        dir,
        "small.toml",
        &format!(
            "map = \"branch.png\"\ntarget = [35, 160]\ntarget_radius = 10\nmax_steps = 900\n{extra}\n[spawn]\npoints = [[440, 45], [440, 130], [300, 100], [200, 125], [90, 160]]\n"
        ),
    )
}

#[test]
fn run_writes_plan_report_and_pictures_and_replay_reproduces_it() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small_scenario(dir.path(), "");
    let out = dir.path().join("run");
    let o = swarmsteer(&[
        "run",
        sc.to_str().unwrap(),
        "--policy",
        "mean-shift",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in [
        "policy",
        "agents",
        "reached",
        "reached_fraction",
        "steps",
        "steps_to_50",
        "steps_to_90",
        "steps_to_100",
        "wall_time_s",
        "per_step_ms",
    ] {
        assert!(
            !r[key].is_null() || key.starts_with("steps_to"),
            "{key} missing: {r}"
        );
    }
    assert_eq!(r["agents"], 5);
    assert_eq!(r["policy"], "mean-shift");
    let plan = std::fs::read_to_string(out.join("plan.csv")).unwrap();
    let mut lines = plan.lines();
    assert_eq!(lines.next(), Some("step,angle_rad,ux,uy"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), r["steps"].as_u64().unwrap() as usize);
    for (i, row) in rows.iter().enumerate() {
        assert_eq!(row[0], i as f64);
        let n = row[2].hypot(row[3]);
        assert!(n == 0.0 || (n - 1.0).abs() < 1e-9, "step {i}: |u| = {n}");
        assert!(
            (row[3].atan2(row[2]) - row[1]).abs() < 1e-9,
            "angle = atan2(uy, ux)"
        );
    }
    assert_eq!(image_size(&out.join("reach.png")).0, 900);
    let gif = std::fs::read(out.join("swarm.gif")).unwrap();
    assert_eq!(&gif[..3], b"GIF");
    // Replaying the plan without noise lands exactly where the run did.
    let o = swarmsteer(&[
        "replay",
        sc.to_str().unwrap(),
        out.join("plan.csv").to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(rep["reached"], r["reached"]);
    assert_eq!(rep["steps_to_100"], r["steps_to_100"]);
    // The same seed gives the same noisy outcome; the report says which.
    let noisy = |seed: &str| {
        let o = swarmsteer(&[
            "replay",
            sc.to_str().unwrap(),
            out.join("plan.csv").to_str().unwrap(),
            "--noise",
            "0.5",
            "--seed",
            seed,
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        (
            v["reached"].clone(),
            v["steps_to_50"].clone(),
            v["noise"].clone(),
        )
    };
    assert_eq!(noisy("7"), noisy("7"));
    assert_eq!(noisy("7").2, 0.5);
}

#[test]
fn run_all_policies_on_a_shared_scenario() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("all");
    let sc = data("branch.json");
    let o = swarmsteer(&[
        "run",
        sc.to_str().unwrap(),
        "--policy",
        "all",
        "--out",
        out.to_str().unwrap(),
        "--no-gif",
        "--json",
        "--max-steps",
        "1200",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let reports = v.as_array().unwrap();
    let names =
        swarmsteer_core::steer::PolicySpec::names_for(swarmsteer_core::motion::Motion::Slide);
    assert_eq!(reports.len(), names.len());
    assert!(
        names
            .iter()
            .all(|n| reports.iter().any(|r| r["policy"] == *n))
    );
    let by = |name: &str| {
        reports
            .iter()
            .find(|r| r["policy"] == name)
            .unwrap()
            .clone()
    };
    assert_eq!(by("lookahead")["reached_fraction"], 1.0);
    assert_eq!(by("mean-shift")["reached_fraction"], 1.0);
    // Both are faster than on the pixel staircase (lookahead 921 → 807 steps,
    // mean-shift 1011 → 526): sliding along the branch's inclined walls helps the
    // paper's policy most.
    assert!(by("lookahead")["steps_to_100"].as_u64() < Some(900));
    assert!(by("mean-shift")["steps_to_100"].as_u64() < Some(900));
    assert!(
        by("average")["reached_fraction"].as_f64() < Some(0.05),
        "the paper's straw man (10 of 400 slide home along the walls)"
    );
    for p in names {
        assert!(out.join(p).join("plan.csv").exists());
        assert!(!out.join(p).join("swarm.gif").exists(), "--no-gif");
    }
    assert!(out.join("reach.png").exists());
}

#[test]
fn control_answers_each_line_and_survives_bad_ones() {
    use std::io::{BufRead, BufReader, Write};
    let map = data("branch.png");
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarmsteer"))
        .args([
            "control",
            "--map",
            map.to_str().unwrap(),
            "--target",
            "35,160",
            "--target-radius",
            "10",
            "--directions",
            "8",
            "--policy",
            "mean-shift",
        ])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut ask = |line: &str| -> serde_json::Value {
        writeln!(stdin, "{line}").unwrap();
        stdin.flush().unwrap();
        let mut s = String::new();
        out.read_line(&mut s).unwrap();
        serde_json::from_str(&s).unwrap()
    };
    let a = ask(r#"{"positions": [[440, 45], [440, 130]]}"#);
    assert_eq!(a["step"], 0);
    let angle = a["angle_rad"].as_f64().unwrap();
    let k = angle / (std::f64::consts::TAU / 8.0);
    assert!(
        (k - k.round()).abs() < 1e-9,
        "one of the 8 directions: {angle}"
    );
    assert!(a["ux"].as_f64().unwrap() < 0.0, "towards the trunk: {a}");
    assert!(ask("not json")["error"].is_string());
    assert!(ask(r#"{"positions": [[1, 2, 3]]}"#)["error"].is_string());
    let b = ask(r#"{"positions": [[440, 45]], "target": [455, 45]}"#);
    assert_eq!(b["step"], 1, "the loop went on");
    drop(stdin);
    assert!(child.wait().unwrap().success());
}

#[test]
fn bad_scenarios_name_the_key_or_the_robot() {
    let dir = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str]); 5] = [
        ("speed = -1", &["speed"]),
        (
            "[policy]\nname = \"mean-shift\"\nwindow = 30",
            &["policy", "window"],
        ),
        ("[field]\npde = \"quartic\"", &["field", "quartic"]),
        ("[policy]\nname = \"teleport\"", &["policy", "teleport"]),
        ("arrival = \"bounce\"", &["arrival"]),
    ];
    for (extra, needles) in cases {
        let sc = small_scenario(dir.path(), extra);
        fails_with(&["run", sc.to_str().unwrap()], needles);
    }
    // A robot inside an obstacle is named by its index.
    std::fs::copy(data("branch.png"), dir.path().join("branch.png")).unwrap();
    let sc = write(
        dir.path(),
        "wall.json",
        r#"{"map": "branch.png", "target": [35, 160], "target_radius": 10, "max_steps": 10, "spawn": {"points": [[440, 45], [5, 5]]}}"#,
    );
    fails_with(&["run", sc.to_str().unwrap()], &["robot 1"]);
    let sc = write(
        dir.path(),
        "none.json",
        r#"{"map": "branch.png", "target": [35, 160], "max_steps": 10, "spawn": {"points": []}}"#,
    );
    fails_with(&["run", sc.to_str().unwrap()], &["spawn"]);
    let sc = write(
        dir.path(),
        "t.json",
        r#"{"map": "branch.png", "target": [0, 0], "max_steps": 10, "spawn": {"points": [[440, 45]]}}"#,
    );
    fails_with(&["run", sc.to_str().unwrap()], &["target", "obstacle"]);
    fails_with(&["run", "missing.json"], &["missing.json"]);
    let plan = write(dir.path(), "plan.csv", "step,angle_rad,ux,uy\n0,0,2,0\n");
    let sc = small_scenario(dir.path(), "");
    fails_with(
        &["replay", sc.to_str().unwrap(), plan.to_str().unwrap()],
        &["plan.csv", "line 2"],
    );
}

fn csv_rows(path: &Path, header: &str) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some(header), "{}", path.display());
    lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect()
}

#[test]
fn run_writes_a_coil_file_that_follows_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small_scenario(
        dir.path(),
        "[actuator]\namplitude_mt = 3.0\nresolution_mt = 0.1\n[actuator.mapping]\nflip_y = true\n[actuator.calibration]\nmt_per_a = [2.0, 2.0, 1.0]\ncurrent_limit_a = 2.0\n[actuator.time]\nstep_s = 0.5\n",
    );
    let out = dir.path().join("run");
    let o = swarmsteer(&[
        "run",
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-gif",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let plan = csv_rows(&out.join("plan.csv"), "step,angle_rad,ux,uy");
    let coils = csv_rows(
        &out.join("coils.csv"),
        "t_s,bx_mT,by_mT,bz_mT,ix_A,iy_A,iz_A",
    );
    assert_eq!(coils.len(), plan.len());
    let steps = plan.len() as f64;
    assert!((r["duration_s"].as_f64().unwrap() - 0.5 * steps).abs() < 1e-9);
    assert!(r["coils"]["angle_error_max_deg"].as_f64().unwrap() < 1.36);
    for (k, (c, p)) in coils.iter().zip(&plan).enumerate() {
        assert!(
            (c[0] - 0.5 * k as f64).abs() < 1e-9,
            "time stamp of step {k}"
        );
        // On the 0.1 mT lattice, within half a step of 3 mT · (ux, −uy).
        for (b, exact) in [(c[1], 3.0 * p[2]), (c[2], -3.0 * p[3])] {
            assert!((b * 10.0 - (b * 10.0).round()).abs() < 1e-6, "{c:?}");
            assert!((b - exact).abs() <= 0.05 + 1e-6, "step {k}: {b} vs {exact}");
        }
        assert_eq!(c[3], 0.0);
        assert!((c[4] - c[1] / 2.0).abs() < 1e-6 && (c[5] - c[2] / 2.0).abs() < 1e-6);
    }
}

#[test]
fn coils_command_checks_limits_and_config() {
    let dir = tempfile::tempdir().unwrap();
    let plan = write(
        dir.path(),
        "plan.csv",
        "step,angle_rad,ux,uy\n0,0,1,0\n1,1.5707963267948966,0,1\n",
    );
    let plan = plan.to_str().unwrap();
    let out = dir.path().join("coils.csv");
    let out_s = out.to_str().unwrap();
    let ok = write(
        dir.path(),
        "ok.toml",
        "amplitude_mt = 3.0\n[mapping]\nrotation_deg = 90\n[oscillation]\namplitude_mt = 1.0\nfrequency_hz = 2.0\n[time]\nstep_s = 0.25\n",
    );
    let o = swarmsteer(&[
        "coils",
        plan,
        "--config",
        ok.to_str().unwrap(),
        "--out",
        out_s,
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["steps"], 2);
    assert_eq!(
        v["samples"], 16,
        "8 samples per step resolve 2 Hz at 0.25 s per step"
    );
    assert_eq!(v["duration_s"], 0.5);
    let rows = csv_rows(&out, "t_s,bx_mT,by_mT,bz_mT,ix_A,iy_A,iz_A");
    // Image x turned by 90° is coil y; image y is coil −x.
    assert!(rows[0][1].abs() < 1e-9 && (rows[0][2] - 3.0).abs() < 1e-9);
    assert!((rows[8][1] + 3.0).abs() < 1e-9 && rows[8][2].abs() < 1e-9);
    let peak = rows.iter().map(|r| r[3].abs()).fold(0.0, f64::max);
    assert!((peak - 1.0).abs() < 1e-9, "out-of-plane amplitude {peak}");
    // Never overwritten without --force.
    fails_with(
        &[
            "coils",
            plan,
            "--config",
            ok.to_str().unwrap(),
            "--out",
            out_s,
        ],
        &["refusing to overwrite", "--force"],
    );
    // A current beyond its limit names the step and the axis, and writes nothing.
    let limited = write(
        dir.path(),
        "limited.toml",
        "[calibration]\nmt_per_a = [1.0, 0.5, 1.0]\ncurrent_limit_a = 5.0\n",
    );
    let other = dir.path().join("limited.csv");
    fails_with(
        &[
            "coils",
            plan,
            "--config",
            limited.to_str().unwrap(),
            "--out",
            other.to_str().unwrap(),
        ],
        &["step 1", "axis y", "current", "6.0000 A", "limit 5 A"],
    );
    assert!(!other.exists());
    let bad = write(dir.path(), "bad.toml", "amplitude_mt = 3.0\ncolis = 1\n");
    fails_with(
        &[
            "coils",
            plan,
            "--config",
            bad.to_str().unwrap(),
            "--out",
            other.to_str().unwrap(),
        ],
        &["bad.toml", "colis"],
    );
    let big = write(dir.path(), "big.toml", "amplitude_mt = 12.0\n");
    fails_with(
        &[
            "coils",
            plan,
            "--config",
            big.to_str().unwrap(),
            "--out",
            other.to_str().unwrap(),
        ],
        &["amplitude_mt", "max_mt"],
    );
}

#[test]
fn trials_are_seeded_summarised_and_thread_independent() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small_scenario(dir.path(), "");
    let out = dir.path().join("mc");
    let trials = |threads: &str, out: Option<&Path>| {
        let mut args = vec![
            "run",
            sc.to_str().unwrap(),
            "--trials",
            "12",
            "--preset",
            "paper-rig",
            "--seed",
            "5",
            "--json",
        ];
        if let Some(o) = out {
            args.extend(["--out", o.to_str().unwrap()]);
        }
        let o = Command::new(env!("CARGO_BIN_EXE_swarmsteer"))
            .args(&args)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let a = trials("1", Some(&out));
    let b = trials("3", None);
    assert_eq!(
        a["per_trial"], b["per_trial"],
        "same seeds, any thread count"
    );
    assert_eq!(a["trials"], 12);
    assert_eq!(a["per_trial"].as_array().unwrap().len(), 12);
    let f = &a["reached_fraction"];
    let values: Vec<f64> = a["per_trial"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["reached_fraction"].as_f64().unwrap())
        .collect();
    let mean = values.iter().sum::<f64>() / 12.0;
    assert!((f["mean"].as_f64().unwrap() - mean).abs() < 1e-12);
    assert!(f["p5"].as_f64().unwrap() <= mean && f["std"].as_f64().unwrap() >= 0.0);
    let seeds: std::collections::HashSet<u64> = a["per_trial"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds.len(), 12, "every trial has its own seed");
    assert_eq!(a["robots"]["speed_cv"], 0.2, "the preset was applied");
    assert!(out.join("trials.json").is_file());
    assert_eq!(image_size(&out.join("reach.png")).0, 900);
}

#[test]
fn sticky_robots_are_lost_and_counted() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small_scenario(dir.path(), "[robots]\nstick_wall = 1.0\n");
    let o = swarmsteer(&["run", sc.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (stuck, reached) = (r["stuck"].as_u64().unwrap(), r["reached"].as_u64().unwrap());
    assert!(stuck > 0, "a robot that touches a wall sticks: {r}");
    assert_eq!(stuck + reached, 5, "the run ends when nobody can move: {r}");
    // Without stiction the same scenario brings everyone home.
    let sc = small_scenario(dir.path(), "");
    let o = swarmsteer(&["run", sc.to_str().unwrap(), "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (r["stuck"].as_u64(), r["reached"].as_u64()),
        (Some(0), Some(5))
    );
}

#[test]
fn bad_robot_models_and_actuators_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small_scenario(dir.path(), "");
    usage_error(
        &["run", sc.to_str().unwrap(), "--preset", "lab"],
        &["unknown preset 'lab'", "paper-rig"],
    );
    usage_error(
        &["run", sc.to_str().unwrap(), "--trials", "0"],
        &["--trials"],
    );
    let sc = small_scenario(dir.path(), "[robots]\nstick_wall = 2.0\n");
    fails_with(
        &["run", sc.to_str().unwrap()],
        &["key 'robots.stick_wall'", "probability"],
    );
    let sc = small_scenario(dir.path(), "[robots]\nspeed_spread = 0.1\n");
    fails_with(
        &["run", sc.to_str().unwrap()],
        &["key 'robots.speed_spread'", "unknown field"],
    );
    let sc = small_scenario(dir.path(), "preset = \"fast\"\n");
    fails_with(&["run", sc.to_str().unwrap()], &["key 'preset'", "fast"]);
    let sc = small_scenario(dir.path(), "[actuator]\nmax_mt = -1\n");
    fails_with(
        &["run", sc.to_str().unwrap()],
        &["key 'actuator.max_mt'", "> 0"],
    );
    let sc = small_scenario(
        dir.path(),
        "[actuator]\n[actuator.time]\nrobot_speed_um_s = 10\n",
    );
    fails_with(&["run", sc.to_str().unwrap()], &["key 'actuator'", "pixel"]);
}

#[test]
fn maps_vessel_writes_a_map_and_a_scenario_that_runs() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("maps/vessel.png");
    let sc = dir.path().join("vessel.json");
    let o = swarmsteer(&[
        "maps",
        "vessel",
        "--seed",
        "3",
        "--size",
        "120",
        "--out",
        png.to_str().unwrap(),
        "--scenario",
        sc.to_str().unwrap(),
        "--count",
        "20",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(summary["name"], "vessel-120-s3");
    assert!(summary["tips"].as_u64().unwrap() >= 4, "{summary}");
    assert_eq!(image_size(&png), (120, 120));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sc).unwrap()).unwrap();
    assert_eq!(v["map"], "maps/vessel.png");
    assert_eq!(v["name"], "vessel");
    assert_eq!(v["spawn"]["points"].as_array().unwrap().len(), 20);
    assert_eq!(
        (v["target_radius"].as_f64(), v["max_steps"].as_u64()),
        (Some(10.0), Some(3000))
    );
    // The same seed gives the same files.
    let again = dir.path().join("again.png");
    let o = swarmsteer(&[
        "maps",
        "vessel",
        "--seed",
        "3",
        "--size",
        "120",
        "--out",
        again.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(&png).unwrap(), std::fs::read(&again).unwrap());
    // `run` accepts the scenario: every robot starts on free space.
    let o = swarmsteer(&[
        "run",
        sc.to_str().unwrap(),
        "--policy",
        "mean-shift",
        "--max-steps",
        "300",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["agents"], 20);
}

#[test]
fn maps_maze_scenario_spreads_robots_uniformly() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("maze.png");
    let sc = dir.path().join("out/maze.json");
    let o = swarmsteer(&[
        "maps",
        "maze",
        "--seed",
        "1",
        "--size",
        "100",
        "--corridor",
        "4",
        "--loops",
        "0.1",
        "--out",
        png.to_str().unwrap(),
        "--scenario",
        sc.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("maze-100-c4-s1-l0.1") && text.contains("256 robots uniform"),
        "{text}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&sc).unwrap()).unwrap();
    assert_eq!(v["map"], "../maze.png");
    let points = v["spawn"]["points"].as_array().unwrap();
    assert_eq!(points.len(), 256);
    let s = swarmsteer_io::load_scenario(&sc).unwrap();
    let map = swarmsteer_io::load_map(&s.map, &swarmsteer_io::LoadOptions::default()).unwrap();
    let swarmsteer_io::Spawn::Points(points) = s.spawn else {
        panic!("points expected")
    };
    assert!(
        points
            .iter()
            .all(|p| map.is_free(p[0] as usize, p[1] as usize))
    );
}

#[test]
fn maps_refuses_to_overwrite_and_rejects_bad_arguments() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("m.png");
    let sc = dir.path().join("m.json");
    std::fs::write(&sc, b"precious").unwrap();
    let args = [
        "maps",
        "maze",
        "--size",
        "64",
        "--out",
        png.to_str().unwrap(),
        "--scenario",
        sc.to_str().unwrap(),
    ];
    fails_with(&args, &["refusing to overwrite", "m.json", "--force"]);
    assert!(!png.exists(), "nothing is written when an output exists");
    assert_eq!(std::fs::read(&sc).unwrap(), b"precious");
    let mut forced = args.to_vec();
    forced.push("--force");
    let o = swarmsteer(&forced);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::fs::read_to_string(&sc).unwrap().contains("\"spawn\""));

    let out = dir.path().join("x.png");
    let out = out.to_str().unwrap();
    fails_with(
        &["maps", "vessel", "--size", "20", "--out", out],
        &["cannot generate the map", "size", "20", "32"],
    );
    fails_with(
        &["maps", "maze", "--corridor", "0", "--out", out],
        &["corridor", "from 1 to 10"],
    );
    fails_with(
        &[
            "maps",
            "maze",
            "--size",
            "40",
            "--corridor",
            "10",
            "--out",
            out,
        ],
        &["corridor", "too wide"],
    );
    fails_with(
        &["maps", "maze", "--loops", "1.5", "--out", out],
        &["loops", "1.5"],
    );
    fails_with(
        &["maps", "maze", "--loops", "NaN", "--out", out],
        &["loops"],
    );
    assert!(!Path::new(out).exists());
}

#[test]
fn the_committed_gathering_benchmarks_are_valid_and_reproducible() {
    let dir = data("gather");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|e| e == "json") {
            names.push(p.file_stem().unwrap().to_string_lossy().into_owned());
            let s = swarmsteer_io::load_scenario(&p).unwrap();
            let map =
                swarmsteer_io::load_map(&s.map, &swarmsteer_io::LoadOptions::default()).unwrap();
            assert!(map.is_free(s.target.position[0] as usize, s.target.position[1] as usize));
            assert_eq!((s.target.radius, s.sim.max_steps), (10.0, 3000));
            let swarmsteer_io::Spawn::Points(points) = s.spawn else {
                panic!("{}: points expected", p.display())
            };
            assert_eq!(points.len(), 256);
            assert!(
                points
                    .iter()
                    .all(|q| map.is_free(q[0] as usize, q[1] as usize))
            );
        }
    }
    assert!(names.len() >= 8, "{names:?}");
    // The README's command gives the committed map again.
    let tmp = tempfile::tempdir().unwrap();
    let png = tmp.path().join("v.png");
    let o = swarmsteer(&[
        "maps",
        "vessel",
        "--seed",
        "1",
        "--size",
        "200",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let opts = swarmsteer_io::LoadOptions::default();
    assert_eq!(
        swarmsteer_io::load_map(&png, &opts).unwrap(),
        swarmsteer_io::load_map(&dir.join("vessel-200.png"), &opts).unwrap()
    );
}

#[test]
fn grid_motion_gathers_a_dispersed_swarm_and_reports_the_lower_bound() {
    let sc = data("gather/vessel-100.json");
    let run = |policy: &str| -> serde_json::Value {
        let o = swarmsteer(&[
            "run",
            sc.to_str().unwrap(),
            "--motion",
            "grid",
            "--arrival",
            "continue",
            "--policy",
            policy,
            "--max-steps",
            "20000",
            "--json",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let dsp = run("dsp");
    assert_eq!(dsp["motion"], "grid");
    assert_eq!(dsp["in_target_final"], dsp["agents"], "{dsp}");
    let steps = dsp["steps_to_all_in_target"].as_u64().expect("dsp gathers");
    let bound = dsp["lower_bound"].as_u64().unwrap();
    assert!(bound > 50 && steps >= bound, "{dsp}");
    // A continue run ends when every robot is in the target at once.
    assert_eq!(dsp["steps"].as_u64(), Some(steps));
    let ratio = dsp["ratio_to_lower_bound"].as_f64().unwrap();
    assert!((ratio - steps as f64 / bound as f64).abs() < 1e-9);
    // The default under grid motion is gather, which is never worse than DSP.
    let o = swarmsteer(&[
        "run",
        sc.to_str().unwrap(),
        "--motion",
        "grid",
        "--arrival",
        "continue",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let g: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(g["policy"], "gather");
    assert!(
        g["steps_to_all_in_target"].as_u64().unwrap() <= steps,
        "{g}"
    );
    assert!(g["worst_step_ms"].as_f64().unwrap() >= 0.0);
}

#[test]
fn grid_motion_refuses_noise_and_unknown_motion_models() {
    let dir = tempfile::tempdir().unwrap();
    let sc = data("gather/vessel-100.json");
    usage_error(
        &[
            "run",
            sc.to_str().unwrap(),
            "--motion",
            "grid",
            "--noise",
            "0.3",
        ],
        &["noise", "grid motion"],
    );
    usage_error(
        &[
            "run",
            sc.to_str().unwrap(),
            "--motion",
            "grid",
            "--directions",
            "6",
        ],
        &["directions", "8"],
    );
    let bad = small_scenario(dir.path(), "motion = \"hover\"");
    fails_with(&["run", bad.to_str().unwrap()], &["motion", "hover"]);
    let good = small_scenario(dir.path(), "motion = \"grid\"\narrival = \"continue\"");
    let o = swarmsteer(&[
        "run",
        good.to_str().unwrap(),
        "--policy",
        "dsp",
        "--max-steps",
        "20000",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["motion"], "grid");
    assert_eq!(v["reached_fraction"], 1.0, "{v}");
}

#[test]
fn control_in_the_grid_world_answers_king_moves() {
    use std::io::{BufRead, BufReader, Write};
    let map = data("gather/vessel-100.png");
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarmsteer"))
        .args([
            "control",
            "--map",
            map.to_str().unwrap(),
            "--target",
            "36,91",
            "--target-radius",
            "10",
            "--motion",
            "grid",
            "--arrival",
            "continue",
        ])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let scenario: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data("gather/vessel-100.json")).unwrap())
            .unwrap();
    let points = &scenario["spawn"]["points"];
    writeln!(stdin, "{}", serde_json::json!({ "positions": points })).unwrap();
    stdin.flush().unwrap();
    let mut s = String::new();
    out.read_line(&mut s).unwrap();
    let a: serde_json::Value = serde_json::from_str(&s).unwrap();
    let angle = a["angle_rad"].as_f64().expect("an answer, not an error");
    let k = angle / (std::f64::consts::TAU / 8.0);
    assert!((k - k.round()).abs() < 1e-9, "a king move: {a}");
    drop(stdin);
    assert!(child.wait().unwrap().success());
}

/// Run with stdout a pipe whose reading end is closed at once, as `| head -0` does.
fn with_closed_stdout(args: &[&str]) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarmsteer"))
        .args(args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("the binary runs");
    drop(child.stdout.take());
    child.wait_with_output().expect("it ends")
}

#[test]
fn a_closed_stdout_ends_every_command_quietly() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small_scenario(dir.path(), "max_steps = 50\n".trim_start());
    let sc = write(
        dir.path(),
        "short.toml",
        &std::fs::read_to_string(&sc)
            .unwrap()
            .replace("max_steps = 900\n", ""),
    );
    let sc = sc.to_str().unwrap();
    let plan = write(
        dir.path(),
        "plan.csv",
        "step,angle_rad,ux,uy\n0,0,1,0\n1,0,1,0\n",
    );
    let plan = plan.to_str().unwrap();
    let map = data("channel.png");
    let field_out = dir.path().join("field");
    let coils_out = dir.path().join("coils.csv");
    let maze_out = dir.path().join("maze.png");
    let commands: Vec<Vec<&str>> = vec![
        vec![
            "field",
            map.to_str().unwrap(),
            "--target",
            "35,255",
            "--out",
            field_out.to_str().unwrap(),
            "--json",
        ],
        vec!["run", sc, "--policy", "average", "--json"],
        vec!["run", sc, "--policy", "average", "--trials", "2", "--json"],
        vec!["replay", sc, plan, "--json"],
        vec![
            "coils",
            plan,
            "--out",
            coils_out.to_str().unwrap(),
            "--json",
        ],
        vec![
            "maps",
            "maze",
            "--size",
            "64",
            "--out",
            maze_out.to_str().unwrap(),
            "--json",
        ],
    ];
    for args in commands {
        let o = with_closed_stdout(&args);
        let err = stderr(&o);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert_eq!(o.status.code(), Some(0), "{args:?}: {err}");
        assert!(err.is_empty(), "{args:?} printed: {err}");
    }
}

#[test]
fn requests_too_large_for_memory_are_refused_with_the_number() {
    let dir = tempfile::tempdir().unwrap();
    // A 20000² image, refused from its header alone (the pixels are not even there).
    let huge = dir.path().join("huge.pgm");
    std::fs::write(&huge, b"P5 20000 20000 255\n\xff\xff").unwrap();
    let out = dir.path().join("out");
    fails_with(
        &[
            "field",
            huge.to_str().unwrap(),
            "--target",
            "5,5",
            "--out",
            out.to_str().unwrap(),
        ],
        &["20000×20000", "100.0 GB", "limit of 8.0 GB", "--max-memory"],
    );
    assert!(!out.exists());
    // A billion robots.
    let many = small_scenario(dir.path(), "");
    let text = std::fs::read_to_string(&many).unwrap().replace(
        "points = [[440, 45], [440, 130], [300, 100], [200, 125], [90, 160]]",
        "regions = [[400, 30, 470, 60]]\ncount = 1000000000",
    );
    let many = write(dir.path(), "many.toml", &text);
    fails_with(
        &["run", many.to_str().unwrap()],
        &["1000000000 robots", "GB", "--max-memory"],
    );
    let sc = small_scenario(dir.path(), "");
    fails_with(
        &["run", sc.to_str().unwrap(), "--trials", "1000000000"],
        &["1000000000 trials of up to 900 steps", "--max-memory"],
    );
    // The limit can be lifted: a smaller one refuses the usual scenario too.
    let sc = small_scenario(dir.path(), "");
    fails_with(
        &["run", sc.to_str().unwrap(), "--max-memory", "0.001"],
        &["the field of the 480×320 map", "limit of 1.0 MB"],
    );
    // An oscillation sampled a million times a step, under `coils` and under `run`
    // (refused before the simulation, not after it).
    let plan = write(dir.path(), "plan.csv", "step,angle_rad,ux,uy\n0,0,1,0\n");
    let fast = write(
        dir.path(),
        "fast.toml",
        "[oscillation]\namplitude_mt = 1.0\nfrequency_hz = 1e5\n[time]\nstep_s = 1.0\nsamples_per_step = 1000000000\n",
    );
    fails_with(
        &[
            "coils",
            plan.to_str().unwrap(),
            "--config",
            fast.to_str().unwrap(),
            "--out",
            dir.path().join("c.csv").to_str().unwrap(),
        ],
        &["1000000000 samples per step", "GB", "--max-memory"],
    );
    let sc = small_scenario(
        dir.path(),
        "[actuator]\n[actuator.oscillation]\namplitude_mt = 1.0\nfrequency_hz = 1e5\n",
    );
    fails_with(
        &["run", sc.to_str().unwrap()],
        &["coil plan of up to 900 steps", "1600000 samples per step"],
    );
}

#[test]
fn unbounded_counts_are_malformed_command_lines() {
    let dir = tempfile::tempdir().unwrap();
    let map = data("channel.png");
    let map = map.to_str().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    usage_error(
        &[
            "field",
            map,
            "--target",
            "35,255",
            "--isocurves",
            "100000000",
            "--out",
            out,
        ],
        &["at most 1000 isocurves"],
    );
    let sc = small_scenario(dir.path(), "");
    usage_error(
        &["run", sc.to_str().unwrap(), "--directions", "1000000000"],
        &["at most 3600 directions"],
    );
    let sc = small_scenario(dir.path(), "directions = 1000000000");
    fails_with(&["run", sc.to_str().unwrap()], &["at most 3600 directions"]);
    assert!(!Path::new(out).exists());
}

#[test]
fn nothing_is_written_when_an_option_is_bad_and_writes_are_whole() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let map = data("channel.png");
    usage_error(
        &[
            "field",
            map.to_str().unwrap(),
            "--target",
            "35,255",
            "--scale",
            "0",
            "--out",
            out.to_str().unwrap(),
        ],
        &["--scale"],
    );
    assert!(!out.exists(), "no folder, no arrays");
    // A folder where a file goes is found before anything is written.
    std::fs::create_dir_all(out.join("field.png")).unwrap();
    fails_with(
        &[
            "field",
            map.to_str().unwrap(),
            "--target",
            "35,255",
            "--out",
            out.to_str().unwrap(),
            "--force",
        ],
        &["field.png", "folder of that name is in the way"],
    );
    assert!(!out.join("phi.npy").exists());
    // A successful run leaves only its files: no temporary files beside them.
    let sc = small_scenario(dir.path(), "");
    let run = dir.path().join("run");
    let o = swarmsteer(&[
        "run",
        sc.to_str().unwrap(),
        "--policy",
        "farthest",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut names: Vec<String> = std::fs::read_dir(&run)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["plan.csv", "reach.png", "report.json", "swarm.gif"]);
}

#[test]
fn a_plan_the_coils_cannot_play_keeps_plan_and_report_and_says_why() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small_scenario(
        dir.path(),
        "max_steps = 40\n[actuator]\n[actuator.calibration]\ncurrent_limit_a = 0.5\n",
    );
    let sc = write(
        dir.path(),
        "limited.toml",
        &std::fs::read_to_string(&sc)
            .unwrap()
            .replace("max_steps = 900\n", ""),
    );
    let out = dir.path().join("runs");
    let o = swarmsteer(&[
        "run",
        sc.to_str().unwrap(),
        "--policy",
        "all",
        "--no-gif",
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    for n in [
        "cannot be played on the rig",
        "plan.csv and report.json were written",
        "exceeds the limit 0.5 A",
    ] {
        assert!(err.contains(n), "expected '{n}' in: {err}");
    }
    for policy in ["critical", "mean-shift", "farthest"] {
        let d = out.join(policy);
        assert!(d.join("plan.csv").is_file(), "{policy}");
        assert!(!d.join("coils.csv").exists(), "{policy}");
        let report: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("report.json")).unwrap()).unwrap();
        assert!(
            report["coils_error"].as_str().unwrap().contains("current"),
            "{report}"
        );
    }
    // A run that fails before simulating leaves no folders behind.
    let bad = small_scenario(dir.path(), "");
    let text = std::fs::read_to_string(&bad)
        .unwrap()
        .replace("target = [35, 160]", "target = [0, 0]");
    let bad = write(dir.path(), "bad.toml", &text);
    let empty = dir.path().join("none");
    fails_with(
        &[
            "run",
            bad.to_str().unwrap(),
            "--policy",
            "all",
            "--out",
            empty.to_str().unwrap(),
        ],
        &["inside an obstacle"],
    );
    assert!(!empty.exists());
}

#[test]
fn coils_refuses_to_overwrite_its_input_or_a_folder() {
    let dir = tempfile::tempdir().unwrap();
    let text = "step,angle_rad,ux,uy\n0,0,1,0\n";
    let plan = write(dir.path(), "p.csv", text);
    let p = plan.to_str().unwrap();
    fails_with(
        &["coils", p, "--out", p, "--force"],
        &["is the plan it is made from"],
    );
    // Also when spelled differently.
    let other = format!("{}/./p.csv", dir.path().display());
    fails_with(&["coils", p, "--out", &other, "--force"], &["is the plan"]);
    assert_eq!(std::fs::read_to_string(&plan).unwrap(), text);
    let cfg = write(dir.path(), "c.toml", "amplitude_mt = 3.0\n");
    fails_with(
        &[
            "coils",
            p,
            "--config",
            cfg.to_str().unwrap(),
            "--out",
            cfg.to_str().unwrap(),
            "--force",
        ],
        &["is the coil configuration"],
    );
    fails_with(
        &["coils", p, "--out", dir.path().to_str().unwrap(), "--force"],
        &["is a folder", "coils.csv"],
    );
}

#[test]
fn coil_limits_and_matrices_that_would_lie_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let plan = write(
        dir.path(),
        "p.csv",
        "step,angle_rad,ux,uy\n0,0,1,0\n1,1.5707963267948966,0,1\n",
    );
    let p = plan.to_str().unwrap();
    let out = dir.path().join("c.csv");
    let o = out.to_str().unwrap();
    let cases = [
        // 6 mT at 1 mT/A is 6 A: beyond the documented 5 A default.
        ("amplitude_mt = 6.0\n", "exceeds the limit 5 A"),
        (
            "[calibration]\nmatrix = [[1.0, 1.0, 0.0], [1.0, 1.0000000001, 0.0], [0.0, 0.0, 1.0]]\n",
            "badly conditioned",
        ),
        (
            "[mapping]\nmatrix = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]\n",
            "no field",
        ),
        ("resolution_mt = 100.0\n", "zero after quantisation"),
    ];
    for (cfg, needle) in cases {
        let c = write(dir.path(), "cfg.toml", cfg);
        fails_with(
            &["coils", p, "--config", c.to_str().unwrap(), "--out", o],
            &[needle],
        );
        assert!(!out.exists(), "{cfg}");
    }
}

#[test]
fn plans_are_checked_column_by_column() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("c.csv");
    let cases = [
        ("0,0,1,0\n0,0,1,0\n", "line 3: step 0 out of order"),
        ("-1,0,1,0\n", "step '-1'"),
        ("abc,0,1,0\n", "step 'abc'"),
        ("0,NaN,1,0\n", "angle_rad 'NaN'"),
        ("0,2.0,1,0\n", "disagrees"),
        ("0,0,0.5,0\n", "length 0.5"),
        ("0,0.7853981633974483,0.7071067811865476,0.7\n", "length"),
    ];
    for (body, needle) in cases {
        let plan = write(
            dir.path(),
            "p.csv",
            &format!("step,angle_rad,ux,uy\n{body}"),
        );
        fails_with(
            &[
                "coils",
                plan.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            &["p.csv", needle],
        );
    }
}

#[test]
fn json_scenarios_with_duplicate_keys_or_a_bom() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(data("branch.png"), dir.path().join("branch.png")).unwrap();
    let body = r#""map": "branch.png", "target": [35, 160], "target_radius": 10,
        "spawn": {"points": [[90, 160]]}"#;
    let dup = write(
        dir.path(),
        "dup.json",
        &format!("{{{body}, \"max_steps\": 10, \"max_steps\": 900}}"),
    );
    fails_with(
        &["run", dup.to_str().unwrap()],
        &["dup.json", "duplicate key 'max_steps'"],
    );
    let bom = write(
        dir.path(),
        "bom.json",
        &format!("\u{feff}{{{body}, \"max_steps\": 900}}"),
    );
    let o = swarmsteer(&[
        "run",
        bom.to_str().unwrap(),
        "--policy",
        "farthest",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let csv = write(dir.path(), "bom.csv", "\u{feff}1,1,1\n1,1,1\n");
    let o = swarmsteer(&[
        "field",
        csv.to_str().unwrap(),
        "--target",
        "0,0",
        "--out",
        dir.path().join("f").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn robots_all_cut_off_from_the_target_are_an_error() {
    let dir = tempfile::tempdir().unwrap();
    // Two rooms, no door: the target in the left one, the robots in the right one.
    let mut text = String::new();
    for _ in 0..10 {
        text.push_str("1,1,1,1,0,1,1,1,1\n");
    }
    write(dir.path(), "rooms.csv", &text);
    let sc = write(
        dir.path(),
        "cut.json",
        r#"{"map": "rooms.csv", "target": [1, 5], "max_steps": 50,
            "spawn": {"points": [[7, 2], [7, 8]]}}"#,
    );
    for extra in [&[][..], &["--trials", "3"][..]] {
        let mut args = vec!["run", sc.to_str().unwrap()];
        args.extend(extra);
        fails_with(&args, &["none of the 2 robots is connected to the target"]);
    }
}

#[test]
fn replay_stops_at_the_scenarios_step_limit() {
    let dir = tempfile::tempdir().unwrap();
    let sc = small_scenario(dir.path(), "max_steps = 5\n");
    let sc = write(
        dir.path(),
        "five.toml",
        &std::fs::read_to_string(&sc)
            .unwrap()
            .replace("max_steps = 900\n", ""),
    );
    let mut plan = String::from("step,angle_rad,ux,uy\n");
    for k in 0..20 {
        plan.push_str(&format!("{k},0,1,0\n"));
    }
    let plan = write(dir.path(), "plan.csv", &plan);
    let o = swarmsteer(&[
        "replay",
        sc.to_str().unwrap(),
        plan.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("only the first 5 are replayed"),
        "{}",
        stderr(&o)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["steps"], 5, "{v}");
    let o = swarmsteer(&[
        "replay",
        sc.to_str().unwrap(),
        plan.to_str().unwrap(),
        "--max-steps",
        "12",
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["steps"], 12, "{v}");
}

#[test]
fn an_unmet_tolerance_is_a_warning_and_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let map = data("channel.png");
    let out = dir.path().join("out");
    let o = swarmsteer(&[
        "field",
        map.to_str().unwrap(),
        "--target",
        "35,255",
        "--tolerance",
        "1e-30",
        "--out",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("short of the tolerance 1.0e-30"),
        "{}",
        stderr(&o)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["converged"], false);
    assert!(v["timings"]["load_s"].is_number() && v["timings"]["solve_s"].is_number());
    for t in ["1", "0", "5"] {
        usage_error(
            &[
                "field",
                map.to_str().unwrap(),
                "--target",
                "35,255",
                "--tolerance",
                t,
                "--out",
                out.to_str().unwrap(),
            ],
            &["tolerance"],
        );
    }
}

#[test]
fn folders_and_exit_codes_follow_the_readme() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let out = dir.path().join("out");
    let out = out.to_str().unwrap();
    fails_with(
        &["field", d, "--target", "1,1", "--out", out],
        &["is a folder, not a file"],
    );
    let map = data("channel.png");
    let map = map.to_str().unwrap();
    let field = |extra: &[&'static str]| {
        let mut a = vec!["field", map, "--target", "35,255", "--out", out];
        a.extend_from_slice(extra);
        a
    };
    usage_error(&field(&["--target-radius", "-1"]), &["--target-radius"]);
    usage_error(&field(&["--tolerance", "0"]), &["--tolerance"]);
    usage_error(&field(&["--threshold", "300"]), &["--threshold"]);
    usage_error(&field(&["--streamlines", "0"]), &["--streamlines"]);
    usage_error(&field(&["--pixel-size", "-2"]), &["--pixel-size"]);
    let sc = small_scenario(dir.path(), "");
    let sc = sc.to_str().unwrap();
    usage_error(
        &["run", sc, "--policy", "bogus"],
        &["unknown policy 'bogus'", "min-sum", "all"],
    );
    usage_error(&["run", sc, "--trials", "0"], &["--trials"]);
    usage_error(&["run", sc, "--noise", "-1"], &["--noise"]);
    usage_error(&["run", sc, "--max-steps", "0"], &["--max-steps"]);
    usage_error(
        &[
            "control", "--map", map, "--target", "35,255", "--policy", "bogus",
        ],
        &["unknown policy 'bogus'"],
    );
    assert!(!Path::new(out).exists());
}

#[test]
fn the_committed_2048_maze_is_the_one_maps_draws_and_its_scenario_spreads_10000_robots() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("maze.png");
    let o = swarmsteer(&[
        "maps",
        "maze",
        "--seed",
        "3",
        "--size",
        "2048",
        "--corridor",
        "8",
        "--loops",
        "0.05",
        "--out",
        png.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let committed = data("gather/slide/maze-2048-c8.png");
    assert!(
        std::fs::read(&png).unwrap() == std::fs::read(&committed).unwrap(),
        "tests/data/gather/slide/maze-2048-c8.png is not what `maps` draws"
    );
    let sc = scenario::load(&data("gather/slide/maze-2048-c8.json")).unwrap();
    let Spawn::Regions { regions, count, .. } = &sc.spawn else {
        panic!("the maze scenario draws its robots in a region");
    };
    assert_eq!(
        (regions.as_slice(), *count),
        (&[[0.0, 0.0, 400.0, 400.0]][..], 10_000)
    );
    assert_eq!(sc.target.position, [8.0, 8.0]);
    assert_eq!((sc.sim.speed, sc.sim.max_steps), (2.0, 3310));
    assert_eq!(sc.sim.motion, swarmsteer_core::motion::Motion::Slide);
}

#[test]
fn the_bounds_table_orders_its_bounds_and_refuses_a_bad_subset() {
    let o = swarmsteer(&[
        "bench",
        "--gather-bounds",
        "--gather-maps",
        "vessel-100",
        "--gather-robots",
        "64",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rows: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let row = &rows[0];
    assert_eq!(row["map"], "vessel-100");
    let (lower, pair, subset) = (
        row["lower_bound"].as_u64().unwrap(),
        row["pair_bound"].as_u64().unwrap(),
        row["subset_bound"].as_u64().unwrap(),
    );
    // Each bound holds for more robots at once than the one before.
    assert!(lower <= pair && pair <= subset, "{row}");
    assert_eq!(
        row["exact"], true,
        "three robots on a 100² tree fit the budget"
    );
    usage_error(
        &["bench", "--gather-bounds", "--bound-subset", "x"],
        &["bound-subset"],
    );
    fails_with(
        &["bench", "--gather-bounds", "--bound-subset", "9"],
        &["--bound-subset", "2 to 7"],
    );
}
