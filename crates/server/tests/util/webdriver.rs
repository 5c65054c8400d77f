//! A small W3C WebDriver client over the HTTP client of [`super`]: enough to drive
//! headless Chromium through chromedriver (sessions, navigation, scripts, pointer
//! actions, clicks, screenshots, the browser's console log).

use std::net::{SocketAddr, TcpListener};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};

use super::{Reply, base64_decode, request};

/// Where a program is: `$VAR` if set, else the first of `names` on the `PATH`.
pub fn find_program(var: &str, names: &[&str]) -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(var) {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for n in names {
            let candidate = dir.join(n);
            if candidate.is_file() {
                return Some(candidate);
            }
        }
    }
    None
}

/// A running chromedriver, ended on drop.
pub struct Driver {
    child: Child,
    addr: SocketAddr,
    chromium: PathBuf,
}

impl Driver {
    /// Start `chromedriver` on a free port of the loopback and wait until it is ready.
    pub fn start(chromedriver: &Path, chromium: &Path) -> Self {
        let port = TcpListener::bind("127.0.0.1:0")
            .unwrap()
            .local_addr()
            .unwrap()
            .port();
        let child = Command::new(chromedriver)
            .arg(format!("--port={port}"))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver");
        let addr: SocketAddr = format!("127.0.0.1:{port}").parse().unwrap();
        let driver = Self {
            child,
            addr,
            chromium: chromium.to_path_buf(),
        };
        let t0 = Instant::now();
        loop {
            if std::net::TcpStream::connect(addr).is_ok() {
                let r = request(addr, "GET", "/status", None);
                if r.status == 200 && r.json()["value"]["ready"] == true {
                    break;
                }
            }
            assert!(
                t0.elapsed() < Duration::from_secs(30),
                "chromedriver did not start"
            );
            std::thread::sleep(Duration::from_millis(100));
        }
        driver
    }

    /// A new headless browser session with a window of `width × height` CSS pixels
    /// at `scale` device pixels per CSS pixel.
    pub fn session(&self, width: u32, height: u32, scale: f64) -> Session {
        let args = vec![
            "--headless=new".to_string(),
            "--no-sandbox".into(),
            "--disable-gpu".into(),
            "--disable-dev-shm-usage".into(),
            "--hide-scrollbars".into(),
            "--no-first-run".into(),
            "--no-default-browser-check".into(),
            format!("--window-size={width},{height}"),
            format!("--force-device-scale-factor={scale}"),
        ];
        let caps = json!({
            "capabilities": {
                "alwaysMatch": {
                    "browserName": "chrome",
                    "goog:chromeOptions": {
                        "binary": self.chromium,
                        "args": args,
                    },
                    "goog:loggingPrefs": { "browser": "ALL" },
                }
            }
        });
        let r = call(self.addr, "POST", "/session", Some(&caps));
        let id = r["value"]["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session: {r}"))
            .to_string();
        Session {
            addr: self.addr,
            id,
        }
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn call(addr: SocketAddr, method: &str, path: &str, body: Option<&Value>) -> Value {
    let bytes = body.map(|b| b.to_string().into_bytes());
    let r: Reply = request(addr, method, path, bytes.as_deref());
    let v = if r.body.is_empty() {
        Value::Null
    } else {
        r.json()
    };
    assert!(
        r.status == 200,
        "WebDriver {method} {path}: {} {v}",
        r.status
    );
    v
}

/// One browser session; closed on drop.
pub struct Session {
    addr: SocketAddr,
    id: String,
}

impl Session {
    fn path(&self, tail: &str) -> String {
        format!("/session/{}{tail}", self.id)
    }

    /// Open `url`.
    pub fn goto(&self, url: &str) {
        call(
            self.addr,
            "POST",
            &self.path("/url"),
            Some(&json!({ "url": url })),
        );
    }

    /// Run `script` (a function body; `arguments` are `args`) and return its value.
    pub fn eval(&self, script: &str, args: Value) -> Value {
        let body = json!({ "script": script, "args": args });
        call(self.addr, "POST", &self.path("/execute/sync"), Some(&body))["value"].clone()
    }

    /// Poll `script` until it returns `true`, at most `limit`.
    pub fn wait_for(&self, what: &str, script: &str, limit: Duration) {
        let t0 = Instant::now();
        loop {
            if self.eval(script, json!([])) == Value::Bool(true) {
                return;
            }
            assert!(t0.elapsed() < limit, "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// Click the element matched by the CSS `selector`.
    pub fn click(&self, selector: &str) {
        let r = call(
            self.addr,
            "POST",
            &self.path("/element"),
            Some(&json!({ "using": "css selector", "value": selector })),
        );
        let element = r["value"]
            .as_object()
            .and_then(|o| o.values().next())
            .and_then(Value::as_str)
            .unwrap_or_else(|| panic!("no element {selector}: {r}"))
            .to_string();
        call(
            self.addr,
            "POST",
            &self.path(&format!("/element/{element}/click")),
            Some(&json!({})),
        );
    }

    /// Press the mouse at the viewport point `from`, move through `path`, release.
    pub fn drag(&self, from: [f64; 2], path: &[[f64; 2]]) {
        let mut actions = vec![
            json!({"type": "pointerMove", "duration": 0, "origin": "viewport",
                   "x": from[0].round() as i64, "y": from[1].round() as i64}),
            json!({"type": "pointerDown", "button": 0}),
        ];
        for p in path {
            actions.push(
                json!({"type": "pointerMove", "duration": 50, "origin": "viewport",
                                "x": p[0].round() as i64, "y": p[1].round() as i64}),
            );
        }
        actions.push(json!({"type": "pointerUp", "button": 0}));
        let body = json!({ "actions": [{
            "type": "pointer", "id": "mouse",
            "parameters": { "pointerType": "mouse" },
            "actions": actions,
        }]});
        call(self.addr, "POST", &self.path("/actions"), Some(&body));
        call(self.addr, "DELETE", &self.path("/actions"), None);
    }

    /// A click at the viewport point `p`.
    pub fn click_at(&self, p: [f64; 2]) {
        self.drag(p, &[]);
    }

    /// A screenshot of the viewport, PNG.
    pub fn screenshot(&self) -> Vec<u8> {
        let v = call(self.addr, "GET", &self.path("/screenshot"), None);
        base64_decode(v["value"].as_str().expect("a screenshot"))
    }

    /// The browser console's entries since the last call: `(level, message)`.
    pub fn console(&self) -> Vec<(String, String)> {
        let v = call(
            self.addr,
            "POST",
            &self.path("/se/log"),
            Some(&json!({ "type": "browser" })),
        );
        v["value"]
            .as_array()
            .map(|entries| {
                entries
                    .iter()
                    .map(|e| {
                        (
                            e["level"].as_str().unwrap_or("").to_string(),
                            e["message"].as_str().unwrap_or("").to_string(),
                        )
                    })
                    .collect()
            })
            .unwrap_or_default()
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        let _ = request(self.addr, "DELETE", &self.path(""), None);
    }
}
