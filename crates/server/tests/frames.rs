//! The WebSocket stream of a running swarm of 10 000 robots: frames per second,
//! measured by a client (a test binary of its own, so no other test shares the
//! cores while it measures).

mod util;

use std::time::{Duration, Instant};

use swarmsteer_server::frame;
use util::*;

#[test]
fn ten_thousand_robots_stream_at_interactive_rate() {
    let server = start(branch(10_000));
    let a = server.local_addr();
    post_ok(a, "/api/settings", r#"{"steps_per_s": 60}"#);
    let mut ws = Ws::connect(a, "/api/ws");
    let (h, p, _) = frame::decode(&ws.next_binary().unwrap()).unwrap();
    assert_eq!((h.step, p.len()), (0, 10_000));
    post_ok(a, "/api/control", r#"{"action": "play"}"#);
    // Warm up, then measure.
    count_frames(&mut ws, Duration::from_millis(500));
    let window = Duration::from_secs(3);
    let t0 = Instant::now();
    let (frames, last) = count_frames(&mut ws, window);
    let fps = frames as f64 / t0.elapsed().as_secs_f64();
    let (h, p, states) = frame::decode(&last.unwrap()).unwrap();
    println!(
        "10000 robots: {fps:.1} frames/s over {:.1} s (step {}, {} bytes per frame)",
        t0.elapsed().as_secs_f64(),
        h.step,
        frame::HEADER_BYTES + 5 * p.len()
    );
    assert_eq!((p.len(), states.len()), (10_000, 10_000));
    assert!(h.running && h.step > 0);
    // At least 30 frames/s in an optimised build (60 are sent when the steps keep
    // up); unoptimised builds on a loaded machine get slack.
    let need = if cfg!(debug_assertions) { 15.0 } else { 30.0 };
    assert!(fps >= need, "{fps:.1} frames/s");
    server.stop();
}
