//! The page in a real browser: headless Chromium driven over WebDriver
//! (chromedriver). It checks that the page loads without console errors, that the
//! canvas gets frames and draws the robots, that play and pause work, that a click
//! on a free pixel moves the target (the API's state follows) and the robots then
//! arrive, that a wall drawn with the mouse blocks the robots heading through it,
//! and that the layout holds at 200 % zoom.
//!
//! Needs Debian's `chromium` and `chromium-driver` (or `$CHROMIUM` and
//! `$CHROMEDRIVER`); without them the test says so and passes. Screenshots go to
//! the test's temporary folder, and also to `$SWARMSTEER_SCREENSHOTS` when set (the
//! README's `docs/viewer.png` is made that way).

mod util;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use swarmsteer_server::Live;
use util::webdriver::{Driver, Session, find_program};
use util::*;

fn tools() -> Option<(PathBuf, PathBuf)> {
    let driver = find_program("CHROMEDRIVER", &["chromedriver", "chromium-driver"])?;
    let chromium = find_program(
        "CHROMIUM",
        &[
            "chromium",
            "chromium-browser",
            "google-chrome",
            "google-chrome-stable",
        ],
    )?;
    Some((driver, chromium))
}

/// A 160×60 room: robots on the left, the target on the right.
fn room() -> (tempfile::TempDir, Live) {
    let dir = tempfile::tempdir().unwrap();
    let row = vec!["1"; 160].join(",");
    let map = format!("{row}\n").repeat(60);
    std::fs::write(dir.path().join("room.csv"), map).unwrap();
    let scenario = json!({
        "name": "room", "map": "room.csv", "target": [140, 30], "target_radius": 4,
        "spawn": {"regions": [[4, 4, 30, 56]], "count": 300, "seed": 1},
        "max_steps": 10000,
    });
    let path = dir.path().join("room.json");
    std::fs::write(&path, scenario.to_string()).unwrap();
    let s = swarmsteer_io::scenario::load(&path).unwrap();
    let live = Live::from_scenario(s, 1 << 32).unwrap();
    (dir, live)
}

/// Poll the API until `ok` holds for the state, at most `limit`.
fn until(
    addr: std::net::SocketAddr,
    what: &str,
    limit: Duration,
    ok: impl Fn(&Value) -> bool,
) -> Value {
    let t0 = Instant::now();
    loop {
        let s = get_json(addr, "/api/state?positions=false");
        if ok(&s) {
            return s;
        }
        assert!(t0.elapsed() < limit, "timed out waiting for {what}: {s}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn client_point(s: &Session, x: f64, y: f64) -> [f64; 2] {
    let v = s.eval(
        "return viewer.mapToClient(arguments[0], arguments[1]);",
        json!([x, y]),
    );
    [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()]
}

fn save_screenshot(png: &[u8], name: &str) {
    assert_eq!(&png[1..4], b"PNG", "a PNG screenshot");
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    std::fs::write(&tmp, png).unwrap();
    println!("screenshot: {}", tmp.display());
    if let Some(dir) = std::env::var_os("SWARMSTEER_SCREENSHOTS") {
        let p = PathBuf::from(dir).join(name);
        std::fs::write(&p, png).unwrap();
        println!("screenshot: {}", p.display());
    }
}

/// No error in the browser's console, and none caught by the page.
fn assert_no_errors(s: &Session) {
    let severe: Vec<(String, String)> = s
        .console()
        .into_iter()
        .filter(|(level, _)| level == "SEVERE")
        .collect();
    assert!(severe.is_empty(), "console errors: {severe:?}");
    let caught = s.eval("return viewer.errors;", json!([]));
    assert_eq!(caught, json!([]), "errors caught by the page");
}

const LOADED: &str = "return !!window.viewer && viewer.frames > 0 && viewer.fieldVersion > 0 \
                      && viewer.drawn > 0 && viewer.state !== null;";

#[test]
fn the_page_in_headless_chromium() {
    let Some((chromedriver, chromium)) = tools() else {
        println!(
            "skipping the browser test: chromium and chromedriver not found \
             (install Debian's chromium and chromium-driver, or set $CHROMIUM and $CHROMEDRIVER)"
        );
        return;
    };
    let (_dir, live) = room();
    let server = start(live);
    let a = server.local_addr();
    let driver = Driver::start(&chromedriver, &chromium);
    let s = driver.session(1280, 800, 1.0);
    s.goto(&server.url());
    s.wait_for("the page to load", LOADED, Duration::from_secs(60));
    s.wait_for(
        "the robots to be drawn",
        "return viewer.robotsDrawn === 300;",
        Duration::from_secs(10),
    );

    // The canvas is not blank: many colours, and the white of the robots.
    let pixels = s.eval(
        "const c = document.getElementById('map');
         const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
         const colours = new Set(); let white = 0;
         for (let i = 0; i < d.length; i += 4) {
           colours.add((d[i] << 16) | (d[i + 1] << 8) | d[i + 2]);
           if (d[i] === 255 && d[i + 1] === 255 && d[i + 2] === 255) white++;
         }
         return [colours.size, white];",
        json!([]),
    );
    assert!(pixels[0].as_u64().unwrap() > 50, "{pixels}");
    assert!(pixels[1].as_u64().unwrap() > 300, "{pixels}");

    // Play, then pause, with the page's button.
    s.click("#play");
    until(a, "running", Duration::from_secs(10), |s| {
        s["running"] == true
    });
    let frames0 = s.eval("return viewer.frames;", json!([])).as_u64().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let frames1 = s.eval("return viewer.frames;", json!([])).as_u64().unwrap();
    assert!(frames1 >= frames0 + 20, "frames {frames0} → {frames1}");
    assert!(s.eval("return viewer.step;", json!([])).as_u64().unwrap() > 0);
    s.click("#play");
    until(a, "paused", Duration::from_secs(10), |s| {
        s["running"] == false
    });
    std::thread::sleep(Duration::from_millis(300));
    let step = s.eval("return viewer.step;", json!([]));
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(
        s.eval("return viewer.step;", json!([])),
        step,
        "paused: no more steps"
    );
    let api_step = get_json(a, "/api/state?positions=false")["step"].clone();
    assert_eq!(api_step, step);

    // A click on a free pixel moves the target; the robots then arrive.
    post_ok(a, "/api/settings", r#"{"steps_per_s": 600}"#);
    s.click_at(client_point(&s, 120.0, 15.0));
    let st = until(a, "the new target", Duration::from_secs(30), |s| {
        s["target"] == json!([120.0, 15.0])
    });
    assert_eq!(st["field_version"], 2);
    s.wait_for(
        "the page to show the new field",
        "return viewer.fieldVersion === 2;",
        Duration::from_secs(10),
    );
    s.click("#play");
    until(a, "the robots to arrive", Duration::from_secs(120), |s| {
        s["reached"].as_u64().unwrap() * 10 >= s["agents"].as_u64().unwrap() * 9
    });
    s.click("#play");
    until(a, "paused", Duration::from_secs(10), |s| {
        s["running"] == false
    });

    // Back to the start; a wall drawn across the room, open at the bottom.
    s.click("#reset");
    until(a, "the reset", Duration::from_secs(10), |s| s["step"] == 0);
    s.click("input[name=tool][value=wall]");
    let from = client_point(&s, 80.0, 0.0);
    let to = client_point(&s, 80.0, 44.0);
    s.drag(from, &[to]);
    until(a, "the wall", Duration::from_secs(30), |s| {
        s["field_version"] == 3
    });
    let map = get(a, "/api/map.csv").text();
    let rows: Vec<Vec<&str>> = map
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| l.split(',').collect())
        .collect();
    assert!(
        (0..=44).all(|y| rows[y][80] == "0"),
        "the wall is in the map"
    );
    assert!((50..60).all(|y| rows[y][80] == "1"), "the gap is open");
    let wall_bottom = (0..60).filter(|&y| rows[y][80] == "0").max().unwrap() as f64;
    let wall_x: Vec<usize> = (0..160).filter(|&x| rows[10][x] == "0").collect();
    let (x_lo, x_hi) = (wall_x[0] as f64, *wall_x.last().unwrap() as f64);
    // The robots were heading straight for the target through where the wall now
    // is; they go round it through the gap, and never through it.
    s.click("#play");
    let t0 = Instant::now();
    loop {
        let st = get_json(a, "/api/state");
        let positions: Vec<[f64; 2]> = serde_json::from_value(st["positions"].clone()).unwrap();
        for p in &positions {
            if p[0] > x_lo - 0.5 && p[0] < x_hi + 0.5 {
                assert!(
                    p[1] > wall_bottom + 0.4,
                    "a robot at {p:?} in the wall's columns"
                );
            }
        }
        let (reached, agents) = (
            st["reached"].as_u64().unwrap(),
            st["agents"].as_u64().unwrap(),
        );
        if reached * 10 >= agents * 9 {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(180), "{st}");
        std::thread::sleep(Duration::from_millis(40));
    }
    s.click("#play");
    until(a, "paused", Duration::from_secs(10), |s| {
        s["running"] == false
    });
    assert_no_errors(&s);
    save_screenshot(&s.screenshot(), "viewer-room.png");

    // The page's TOML export link gives the scenario with the policy it runs.
    let export = s.eval(
        "const a = document.getElementById('export-scenario-toml');
         return fetch(a.href).then(r => r.text().then(t => [r.status, t, a.download !== undefined]));",
        json!([]),
    );
    assert_eq!(export[0], 200, "{export}");
    let toml_text = export[1].as_str().unwrap();
    let policy = get_json(a, "/api/state")["policy"].clone();
    assert!(
        toml_text.contains("[policy]")
            && toml_text.contains(&format!("name = {policy}"))
            && toml_text.contains("[field]"),
        "{toml_text}"
    );
    drop(s);

    // 200 % zoom on a 1280×720 window: the canvas at device resolution, the panel
    // inside the window, frames drawn, no errors.
    let s2 = driver.session(1280, 720, 2.0);
    s2.goto(&server.url());
    s2.wait_for("the page to load at 200 %", LOADED, Duration::from_secs(60));
    let layout = s2.eval(
        "const c = document.getElementById('map').getBoundingClientRect();
         const p = document.getElementById('panel').getBoundingClientRect();
         const m = document.getElementById('map');
         return [window.devicePixelRatio, m.width, Math.round(c.width * 2), p.right, window.innerWidth, c.width, c.height];",
        json!([]),
    );
    assert_eq!(layout[0], 2.0, "{layout}");
    assert_eq!(
        layout[1], layout[2],
        "the canvas at device resolution: {layout}"
    );
    assert!(
        layout[3].as_f64().unwrap() <= layout[4].as_f64().unwrap() + 1.0,
        "{layout}"
    );
    assert!(
        layout[5].as_f64().unwrap() > 600.0 && layout[6].as_f64().unwrap() > 500.0,
        "{layout}"
    );
    assert_no_errors(&s2);
    save_screenshot(&s2.screenshot(), "viewer-200.png");
    drop(s2);
    drop(driver);
    server.stop();
}

#[test]
fn a_screenshot_of_a_swarm_on_the_obstacles_map() {
    let Some((chromedriver, chromium)) = tools() else {
        println!("skipping the browser screenshot: chromium and chromedriver not found");
        return;
    };
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/obstacles.json");
    let scenario = swarmsteer_io::scenario::load(&path).unwrap();
    let mut live = Live::from_scenario(scenario, 1 << 32).unwrap();
    live.respawn(Some(3000), None, Some(2)).unwrap();
    live.step_n(120).unwrap();
    let server = start(live);
    let driver = Driver::start(&chromedriver, &chromium);
    let s = driver.session(1280, 900, 1.0);
    s.goto(&server.url());
    s.wait_for("the page to load", LOADED, Duration::from_secs(60));
    s.wait_for(
        "the robots to be drawn",
        "return viewer.robotsDrawn === 3000;",
        Duration::from_secs(10),
    );
    let a = server.local_addr();
    post_ok(a, "/api/control", r#"{"action": "step", "steps": 40}"#);
    s.wait_for(
        "the steps",
        "return viewer.step === 160;",
        Duration::from_secs(10),
    );
    std::thread::sleep(Duration::from_millis(400));
    assert_no_errors(&s);
    save_screenshot(&s.screenshot(), "viewer.png");
    drop(s);
    drop(driver);
    server.stop();
}

#[test]
fn ten_thousand_robots_in_the_page() {
    let Some((chromedriver, chromium)) = tools() else {
        println!("skipping the browser frame rate: chromium and chromedriver not found");
        return;
    };
    let server = start(branch(10_000));
    let a = server.local_addr();
    let driver = Driver::start(&chromedriver, &chromium);
    let s = driver.session(1280, 800, 1.0);
    s.goto(&server.url());
    s.wait_for("the page to load", LOADED, Duration::from_secs(60));
    post_ok(a, "/api/control", r#"{"action": "play"}"#);
    std::thread::sleep(Duration::from_secs(2));
    let count = |what: &str| {
        s.eval(&format!("return viewer.{what};"), json!([]))
            .as_f64()
            .unwrap()
    };
    let (received0, drawn0) = (count("frames"), count("drawn"));
    let t0 = Instant::now();
    std::thread::sleep(Duration::from_secs(3));
    let secs = t0.elapsed().as_secs_f64();
    let received = (count("frames") - received0) / secs;
    let drawn = (count("drawn") - drawn0) / secs;
    println!("10000 robots in the page: {received:.1} frames/s received, {drawn:.1} drawn");
    assert_eq!(count("robotsDrawn"), 10_000.0);
    // Headless Chromium paints without a display; an unoptimised server build on a
    // loaded machine gets slack.
    let need = if cfg!(debug_assertions) { 10.0 } else { 30.0 };
    assert!(
        received >= need && drawn >= need,
        "{received:.1} / {drawn:.1} frames/s"
    );
    assert_no_errors(&s);
    drop(s);
    drop(driver);
    server.stop();
}
