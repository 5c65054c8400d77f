//! `swarmsteer serve` and `swarmsteer control --viewer` as a user starts them: the
//! address printed when ready, the API answering, a clean stop on Ctrl-C (SIGINT).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data")
        .join(name)
}

/// GET `path` from `http://HOST:PORT/` (the base printed by the binary): status and
/// body.
fn get(base: &str, path: &str) -> (u16, String) {
    let host = base
        .trim_start_matches("http://")
        .trim_end_matches('/')
        .to_string();
    let mut s = TcpStream::connect(&host).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut raw = String::new();
    let _ = s.read_to_string(&mut raw);
    let status = raw
        .split_whitespace()
        .nth(1)
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let body = raw
        .split_once("\r\n\r\n")
        .map(|(_, b)| b.to_string())
        .unwrap_or_default();
    (status, body)
}

#[test]
fn serve_prints_its_address_answers_and_stops_on_ctrl_c() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarmsteer"))
        .args(["serve", "--port", "0", "--robots", "40"])
        .arg(data("channel.json"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let base = line
        .trim()
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("first line: {line:?}"))
        .to_string();
    assert!(
        base.starts_with("http://127.0.0.1:") && base.ends_with('/'),
        "{base}"
    );
    let (status, body) = get(&base, "/api/state?positions=false");
    assert_eq!(status, 200, "{body}");
    let state: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(
        (state["robots"].as_u64(), state["name"].as_str()),
        (Some(40), Some("channel"))
    );
    let (status, page) = get(&base, "/");
    assert!(status == 200 && page.contains("viewer.js"));
    #[cfg(unix)]
    {
        let killed = Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap();
        assert!(killed.success());
        let status = child.wait().unwrap();
        let mut err = String::new();
        child
            .stderr
            .take()
            .unwrap()
            .read_to_string(&mut err)
            .unwrap();
        assert!(status.success(), "{status:?}: {err}");
        assert!(err.contains("stopped"), "{err}");
    }
    #[cfg(not(unix))]
    {
        let _ = child.kill();
        let _ = child.wait();
    }
}

#[test]
fn serve_refuses_a_map_without_a_target_and_a_busy_port() {
    let o = Command::new(env!("CARGO_BIN_EXE_swarmsteer"))
        .args(["serve", "--map"])
        .arg(data("channel.png"))
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port().to_string();
    let o = Command::new(env!("CARGO_BIN_EXE_swarmsteer"))
        .args(["serve", "--robots", "10", "--port", &port])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot listen on 127.0.0.1:"), "{err}");
}

#[test]
fn control_with_a_viewer_shows_what_it_answers() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_swarmsteer"))
        .args(["control", "--map"])
        .arg(data("channel.png"))
        .args([
            "--target",
            "35,255",
            "--target-radius",
            "10",
            "--pde",
            "harmonic",
        ])
        .args(["--budget-ms", "0", "--viewer", "0"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let base = line
        .trim()
        .strip_prefix("viewer on ")
        .unwrap_or_else(|| panic!("first line on stderr: {line:?}"))
        .to_string();
    let mut stdin = child.stdin.take().unwrap();
    writeln!(stdin, r#"{{"positions": [[40, 45], [60, 50], [35, 255]]}}"#).unwrap();
    stdin.flush().unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut answer = String::new();
    out.read_line(&mut answer).unwrap();
    let answer: serde_json::Value = serde_json::from_str(&answer).unwrap();
    assert_eq!(answer["step"], 0);
    let (status, body) = get(&base, "/api/state");
    assert_eq!(status, 200, "{body}");
    let state: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(state["read_only"], true);
    assert_eq!(state["robots"], 3);
    assert_eq!(state["reached"], 1);
    let ux = answer["ux"].as_f64().unwrap();
    assert!((state["direction"][0].as_f64().unwrap() - ux).abs() < 1e-12);
    drop(stdin);
    assert!(child.wait().unwrap().success());
}
