//! Helpers of the server's integration tests: a small blocking HTTP/1.1 client, a
//! WebSocket client that reads binary messages, and servers on small maps.

#![allow(dead_code)]

pub mod webdriver;

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use serde_json::Value;
use swarmsteer_server::{Live, Server, ServerConfig};

/// An HTTP response.
#[derive(Debug)]
pub struct Reply {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Reply {
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| {
            panic!(
                "not JSON ({e}): {}",
                String::from_utf8_lossy(&self.body[..self.body.len().min(300)])
            )
        })
    }

    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }

    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
}

/// One request on a new connection (`Connection: close`), read to the end.
pub fn request(addr: SocketAddr, method: &str, path: &str, body: Option<&[u8]>) -> Reply {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut head =
        format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nAccept: */*\r\n");
    if let Some(b) = body {
        head.push_str(&format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n",
            b.len()
        ));
    }
    head.push_str("\r\n");
    s.write_all(head.as_bytes()).unwrap();
    if let Some(b) = body {
        // A server refusing a large body may close before reading all of it.
        let _ = s.write_all(b);
    }
    read_reply(&mut s)
}

/// Read one response: the head, then the body by its `Content-Length`, chunk by
/// chunk, or to the end of the stream (a server need not close the connection
/// after its answer).
fn read_reply(s: &mut TcpStream) -> Reply {
    let mut raw = Vec::new();
    let mut buf = [0u8; 65536];
    let complete = |raw: &[u8]| -> bool {
        let Some(end) = raw.windows(4).position(|w| w == b"\r\n\r\n") else {
            return false;
        };
        let head = String::from_utf8_lossy(&raw[..end]).to_ascii_lowercase();
        let body = &raw[end + 4..];
        if let Some(len) = head
            .lines()
            .find_map(|l| l.strip_prefix("content-length:"))
            .and_then(|v| v.trim().parse::<usize>().ok())
        {
            return body.len() >= len;
        }
        if head.contains("transfer-encoding: chunked") {
            return body.ends_with(b"0\r\n\r\n");
        }
        false
    };
    loop {
        match s.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => {
                raw.extend_from_slice(&buf[..n]);
                if complete(&raw) {
                    break;
                }
            }
        }
    }
    parse_reply(&raw)
}

/// A request whose body may be refused half-way (the server may close or reset the
/// connection while the body is still being sent): the answer is read on another
/// thread while this one writes.
pub fn request_large(addr: SocketAddr, path: &str, body: Vec<u8>) -> Option<Reply> {
    let s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut writer = s.try_clone().unwrap();
    let head = format!(
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\nContent-Type: application/json\r\nContent-Length: {}\r\n\r\n",
        body.len()
    );
    let t = std::thread::spawn(move || {
        let _ = writer.write_all(head.as_bytes());
        let _ = writer.write_all(&body);
    });
    let mut reader = s;
    let mut first = [0u8; 1];
    let got = matches!(reader.peek(&mut first), Ok(1));
    let reply = got.then(|| read_reply(&mut reader));
    let _ = t.join();
    reply
}

pub fn get(addr: SocketAddr, path: &str) -> Reply {
    request(addr, "GET", path, None)
}

pub fn post(addr: SocketAddr, path: &str, body: &str) -> Reply {
    request(addr, "POST", path, Some(body.as_bytes()))
}

/// POST, expecting 200 with JSON.
pub fn post_ok(addr: SocketAddr, path: &str, body: &str) -> Value {
    let r = post(addr, path, body);
    assert_eq!(r.status, 200, "POST {path} {body}: {}", r.text());
    r.json()
}

/// GET, expecting 200 with JSON.
pub fn get_json(addr: SocketAddr, path: &str) -> Value {
    let r = get(addr, path);
    assert_eq!(r.status, 200, "GET {path}: {}", r.text());
    r.json()
}

fn parse_reply(raw: &[u8]) -> Reply {
    let end = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .unwrap_or_else(|| panic!("no header end in {:?}", String::from_utf8_lossy(raw)));
    let head = String::from_utf8_lossy(&raw[..end]).into_owned();
    let mut lines = head.split("\r\n");
    let status_line = lines.next().unwrap();
    let status: u16 = status_line
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("bad status line {status_line:?}"));
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect();
    let mut body = raw[end + 4..].to_vec();
    if let Some(len) = headers
        .iter()
        .find(|(k, _)| k.eq_ignore_ascii_case("content-length"))
        .and_then(|(_, v)| v.parse::<usize>().ok())
    {
        body.truncate(len);
    }
    let chunked = headers.iter().any(|(k, v)| {
        k.eq_ignore_ascii_case("transfer-encoding") && v.eq_ignore_ascii_case("chunked")
    });
    if chunked {
        body = dechunk(&body);
    }
    Reply {
        status,
        headers,
        body,
    }
}

fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    while let Some(eol) = b.windows(2).position(|w| w == b"\r\n") {
        let size_text = String::from_utf8_lossy(&b[..eol]);
        let size =
            usize::from_str_radix(size_text.split(';').next().unwrap().trim(), 16).unwrap_or(0);
        b = &b[eol + 2..];
        if size == 0 || b.len() < size {
            break;
        }
        out.extend_from_slice(&b[..size]);
        b = &b[(size + 2).min(b.len())..];
    }
    out
}

/// A WebSocket client that reads the server's binary messages.
pub struct Ws {
    stream: TcpStream,
    pending: Vec<u8>,
}

impl Ws {
    pub fn connect(addr: SocketAddr, path: &str) -> Self {
        let mut stream = TcpStream::connect(addr).expect("connect");
        stream
            .set_read_timeout(Some(Duration::from_secs(10)))
            .unwrap();
        let req = format!(
            "GET {path} HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
             Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
        );
        stream.write_all(req.as_bytes()).unwrap();
        let mut raw = Vec::new();
        let mut byte = [0u8; 1];
        while !raw.ends_with(b"\r\n\r\n") {
            stream.read_exact(&mut byte).expect("handshake");
            raw.push(byte[0]);
        }
        let head = String::from_utf8_lossy(&raw);
        assert!(head.starts_with("HTTP/1.1 101"), "{head}");
        // The accept key of the RFC 6455 example key.
        assert!(head.contains("s3pPLMBiTxaQ9kYGzzhZRbK+xOo="), "{head}");
        Self {
            stream,
            pending: Vec::new(),
        }
    }

    fn fill(&mut self, n: usize) -> bool {
        let mut buf = [0u8; 65536];
        while self.pending.len() < n {
            match self.stream.read(&mut buf) {
                Ok(0) | Err(_) => return false,
                Ok(k) => self.pending.extend_from_slice(&buf[..k]),
            }
        }
        true
    }

    fn take(&mut self, n: usize) -> Vec<u8> {
        self.pending.drain(..n).collect()
    }

    /// The next binary message (`None` when the connection closes or a close frame
    /// comes).
    pub fn next_binary(&mut self) -> Option<Vec<u8>> {
        let mut message = Vec::new();
        loop {
            if !self.fill(2) {
                return None;
            }
            let h = self.take(2);
            let fin = h[0] & 0x80 != 0;
            let opcode = h[0] & 0x0f;
            let mut len = u64::from(h[1] & 0x7f);
            if len == 126 {
                if !self.fill(2) {
                    return None;
                }
                let b = self.take(2);
                len = u64::from(u16::from_be_bytes([b[0], b[1]]));
            } else if len == 127 {
                if !self.fill(8) {
                    return None;
                }
                let b = self.take(8);
                len = u64::from_be_bytes(b.try_into().unwrap());
            }
            if !self.fill(len as usize) {
                return None;
            }
            let payload = self.take(len as usize);
            match opcode {
                0x8 => return None,
                0x9 | 0xA => continue, // ping / pong
                _ => message.extend_from_slice(&payload),
            }
            if fin {
                return Some(message);
            }
        }
    }
}

/// Frames received within `window`, and the last one.
pub fn count_frames(ws: &mut Ws, window: Duration) -> (usize, Option<Vec<u8>>) {
    let t0 = Instant::now();
    let mut n = 0;
    let mut last = None;
    while t0.elapsed() < window {
        match ws.next_binary() {
            Some(f) => {
                n += 1;
                last = Some(f);
            }
            None => break,
        }
    }
    (n, last)
}

/// A server on any free port of the loopback.
pub fn start(live: Live) -> Server {
    let addr: SocketAddr = "127.0.0.1:0".parse().unwrap();
    Server::start_live(live, ServerConfig::new(addr)).expect("start the server")
}

/// The built-in branch map with `count` robots in its leaves.
pub fn branch(count: usize) -> Live {
    Live::builtin_branch(count).expect("the branch map")
}

/// Standard base64 (as WebDriver screenshots come).
pub fn base64_decode(text: &str) -> Vec<u8> {
    let value = |c: u8| -> Option<u32> {
        Some(match c {
            b'A'..=b'Z' => u32::from(c - b'A'),
            b'a'..=b'z' => u32::from(c - b'a') + 26,
            b'0'..=b'9' => u32::from(c - b'0') + 52,
            b'+' => 62,
            b'/' => 63,
            _ => return None,
        })
    };
    let mut out = Vec::with_capacity(text.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0);
    for v in text.bytes().filter_map(value) {
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
            acc &= (1 << bits) - 1;
        }
    }
    out
}
