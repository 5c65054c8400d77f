//! `swarmsteer control`: closed-loop steering over standard input/output.
//!
//! One JSON object per line in: `{"positions": [[x, y], ...]}`, optionally with
//! `"target": [x, y]` (moves the target; the field is re-solved on the prepared map).
//! Exactly one JSON object per line out, flushed:
//! `{"step": n, "angle_rad": a, "ux": u, "uy": v, "source": ..., "ignored": k,
//! "arrived": m, "replanned": b}`, or `{"line": n, "error": "..."}` for a line that
//! cannot be used (malformed, blank, not UTF-8, too long); the loop goes on, and end
//! of input ends it. The steering itself is [`swarmsteer_core::control::Controller`].
//! With `--viewer PORT` a read-only page ([`swarmsteer_server`]) shows what the
//! controller sees.

use std::io::{BufRead, ErrorKind, Write};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Result;
use serde::Deserialize;
use swarmsteer_core::control::{Answer, Controller};
use swarmsteer_core::sim::SimParams;
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_core::{FieldSolver, Target};
use swarmsteer_server::{Server, ServerConfig, WatchHandle, Watched};

use crate::cli::ControlArgs;
use crate::commands::field::{params, read_map};

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Request {
    positions: Vec<[f64; 2]>,
    #[serde(default)]
    target: Option<[f64; 2]>,
}

/// Prepare the map, the first field and the policy.
pub fn controller(args: &ControlArgs) -> Result<Controller<2>> {
    let grid = read_map(&args.map, &args.field.map_args)?;
    let solver = FieldSolver::new(grid, params(&args.field))?;
    let target = Target {
        position: args.field.target.0,
        radius: args.field.target_radius,
    };
    let spec = policy_spec(args)?;
    let sim = sim_params(args)?;
    let budget = (args.budget_ms > 0.0).then(|| Duration::from_secs_f64(args.budget_ms / 1e3));
    Controller::new(solver, target, spec.build::<2>()?, sim, budget)
        .map_err(|e| anyhow::anyhow!("map '{}': {e}", args.map.display()))
}

/// The policy the flags name.
fn policy_spec(args: &ControlArgs) -> Result<PolicySpec> {
    let spec = match args.policy.as_deref() {
        Some(name) => PolicySpec::from_name(name)?,
        None => PolicySpec::default_for(args.motion.motion()),
    };
    Ok(spec.within_memory(crate::output::memory_limit()))
}

/// The simulation settings the flags give.
fn sim_params(args: &ControlArgs) -> Result<SimParams> {
    let sim = SimParams {
        speed: args.speed,
        arrival: args.arrival.arrival(),
        directions: args.directions,
        seed: args.seed,
        motion: args.motion.motion(),
        ..SimParams::default()
    };
    sim.validate()?;
    Ok(sim)
}

/// What is told of every answered line: the controller, the positions it was
/// given, its answer (`--viewer` shows them).
pub type OnAnswer<'a> = &'a mut dyn FnMut(&Controller<2>, &[[f64; 2]], &Answer<2>);

/// The answer to one line of input.
pub fn answer(c: &mut Controller<2>, line: &[u8]) -> Result<serde_json::Value> {
    answer_with(c, line, &mut |_, _, _| {})
}

/// [`answer`], telling `on_answer` of a line that was answered.
pub fn answer_with(
    c: &mut Controller<2>,
    line: &[u8],
    on_answer: OnAnswer<'_>,
) -> Result<serde_json::Value> {
    let text = std::str::from_utf8(line)
        .map_err(|e| anyhow::anyhow!("the line is not valid UTF-8 ({e})"))?;
    if text.trim().is_empty() {
        anyhow::bail!("the line is blank: expected {{\"positions\": [[x, y], ...]}}");
    }
    let req: Request = serde_json::from_str(text)?;
    let a = c.answer(&req.positions, req.target)?;
    on_answer(c, &req.positions, &a);
    let Answer {
        step,
        direction: [ux, uy],
        source,
        ignored,
        arrived,
        replanned,
    } = a;
    Ok(serde_json::json!({
        "step": step,
        "angle_rad": uy.atan2(ux),
        "ux": ux,
        "uy": uy,
        "source": source,
        "ignored": ignored,
        "arrived": arrived,
        "replanned": replanned,
    }))
}

/// One line of input, at most `limit` bytes.
enum Line {
    /// The line's bytes (without the end of line) are in the buffer.
    Read,
    /// The line was longer than the limit: its length, skipped.
    TooLong(usize),
    /// End of input.
    End,
}

/// Read one line into `buf`, skipping (not storing) lines longer than `limit`.
fn read_line(input: &mut impl BufRead, buf: &mut Vec<u8>, limit: usize) -> std::io::Result<Line> {
    buf.clear();
    let (mut len, mut any) = (0, false);
    loop {
        let chunk = match input.fill_buf() {
            Ok(c) => c,
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if chunk.is_empty() {
            break;
        }
        any = true;
        let (part, done) = match chunk.iter().position(|&b| b == b'\n') {
            Some(i) => (&chunk[..i], Some(i + 1)),
            None => (chunk, None),
        };
        len += part.len();
        if len <= limit {
            buf.extend_from_slice(part);
        }
        let used = done.unwrap_or(part.len());
        input.consume(used);
        if done.is_some() {
            break;
        }
    }
    if buf.last() == Some(&b'\r') {
        buf.pop();
    }
    Ok(match (any, len > limit) {
        (false, _) => Line::End,
        (true, true) => Line::TooLong(len),
        (true, false) => Line::Read,
    })
}

/// Answer every line of `input` on `output` until the end of input (or until
/// `output` is closed).
pub fn serve(
    c: &mut Controller<2>,
    input: &mut impl BufRead,
    output: &mut impl Write,
    limit: usize,
) -> Result<()> {
    serve_with(c, input, output, limit, &mut |_, _, _| {})
}

/// [`serve`], telling `on_answer` of every answered line.
pub fn serve_with(
    c: &mut Controller<2>,
    input: &mut impl BufRead,
    output: &mut impl Write,
    limit: usize,
    on_answer: OnAnswer<'_>,
) -> Result<()> {
    let mut buf = Vec::new();
    for number in 1.. {
        let v = match read_line(input, &mut buf, limit)? {
            Line::End => return Ok(()),
            Line::TooLong(len) => serde_json::json!({
                "line": number,
                "error": format!("the line is {len} bytes long, more than the limit of {limit} (--max-line-mib)"),
            }),
            Line::Read => answer_with(c, &buf, on_answer).unwrap_or_else(
                |e| serde_json::json!({ "line": number, "error": format!("{e:#}") }),
            ),
        };
        let written = writeln!(output, "{v}").and_then(|()| output.flush());
        match written {
            Err(e) if e.kind() == ErrorKind::BrokenPipe => return Ok(()),
            other => other?,
        }
    }
    Ok(())
}

/// Start the read-only viewer of `--viewer PORT` (its address goes to stderr:
/// stdout carries the answers).
fn viewer(args: &ControlArgs, c: &Controller<2>, port: u16) -> Result<(Server, WatchHandle)> {
    let name = args
        .map
        .file_stem()
        .map_or_else(|| "map".into(), |s| s.to_string_lossy().into_owned());
    let watched = Watched::new(
        name,
        policy_spec(args)?.name(),
        sim_params(args)?,
        Arc::clone(c.field()),
    );
    let addr = SocketAddr::from(([127, 0, 0, 1], port));
    let (server, handle) = Server::start_watch(watched, ServerConfig::new(addr))?;
    eprintln!("viewer on {}", server.url());
    Ok((server, handle))
}

/// Run the loop on stdin/stdout.
pub fn run(args: &ControlArgs) -> Result<()> {
    let mut c = controller(args)?;
    let limit = usize::try_from(args.max_line_mib << 20).unwrap_or(usize::MAX);
    let watch = args.viewer.map(|port| viewer(args, &c, port)).transpose()?;
    let mut on_answer = |c: &Controller<2>, positions: &[[f64; 2]], a: &Answer<2>| {
        if let Some((_, handle)) = &watch {
            handle.observe(c.field(), positions, a.direction, a.step);
        }
    };
    serve_with(
        &mut c,
        &mut std::io::stdin().lock(),
        &mut std::io::stdout().lock(),
        limit,
        &mut on_answer,
    )
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use proptest::prelude::*;
    use swarmsteer_core::{FieldParams, Pde, maps};

    use super::*;

    /// A controller on the generated 100² vessel tree, and robots spread over it.
    fn vessel(budget: Option<Duration>) -> (Controller<2>, Vec<[f64; 2]>) {
        let m = maps::vessel(100, 1).unwrap();
        let robots = m.robots_uniform(50, 1, m.target_radius);
        let target = Target {
            position: m.target,
            radius: m.target_radius,
        };
        let params = FieldParams {
            pde: Pde::Harmonic,
            ..FieldParams::default()
        };
        let solver = FieldSolver::new(m.canvas.into_grid(), params).unwrap();
        let policy = PolicySpec::from_name("critical").unwrap().build().unwrap();
        let c = Controller::new(solver, target, policy, SimParams::default(), budget).unwrap();
        (c, robots)
    }

    fn positions_line(robots: &[[f64; 2]]) -> String {
        serde_json::json!({ "positions": robots }).to_string()
    }

    fn answers(output: &[u8]) -> Vec<serde_json::Value> {
        std::str::from_utf8(output)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    }

    #[test]
    fn every_line_gets_exactly_one_answer() {
        let (mut c, robots) = vessel(None);
        let valid = positions_line(&robots);
        let mut input = Vec::new();
        input.extend_from_slice(format!("{valid}\n\n   \nnot json\n").as_bytes());
        input.extend_from_slice(b"{\"positions\": [[1, \xff]]}\n");
        input.extend_from_slice(format!("{}\r\n", "x".repeat(5000)).as_bytes());
        input.extend_from_slice(valid.as_bytes()); // no end of line
        let mut out = Vec::new();
        serve(&mut c, &mut Cursor::new(input), &mut out, 4096).unwrap();
        let a = answers(&out);
        assert_eq!(a.len(), 7, "{a:?}");
        assert_eq!(a[0]["step"], 0);
        assert_eq!(a[0]["source"], "policy");
        for (i, needle) in [
            (1, "blank"),
            (2, "blank"),
            (3, "expected"),
            (4, "UTF-8"),
            (5, "more than the limit of 4096"),
        ] {
            assert_eq!(a[i]["line"], i + 1, "{}", a[i]);
            let e = a[i]["error"].as_str().unwrap();
            assert!(e.contains(needle), "line {}: {e}", i + 1);
        }
        assert_eq!(a[6]["step"], 1, "the loop went on: {}", a[6]);
    }

    #[test]
    fn ten_thousand_bad_lines_among_good_ones_are_all_answered() {
        let budget = Duration::from_millis(20);
        let (mut c, robots) = vessel(Some(budget));
        let valid = positions_line(&robots);
        let bad = [
            "",
            "{",
            "[]",
            "{\"positions\": 3}",
            "{\"positions\": [[1]]}",
            "{\"positions\": [[1, 2]], \"extra\": 1}",
            "{\"positions\": [[1e400, 2]]}",
            "{\"positions\": [], \"target\": [0, 0]}",
            "\u{feff}null",
            "{\"positions\": [[\"a\", 2]]}",
        ];
        let mut input = String::new();
        let mut valid_lines = 0;
        for i in 0..10_000 {
            input.push_str(bad[i % bad.len()]);
            input.push('\n');
            if i % 50 == 49 {
                input.push_str(&valid);
                input.push('\n');
                valid_lines += 1;
            }
        }
        // Line by line, timing the valid ones.
        let mut a = Vec::new();
        let mut slowest = Duration::ZERO;
        for line in input.lines() {
            let t = std::time::Instant::now();
            let v = answer(&mut c, line.as_bytes())
                .unwrap_or_else(|e| serde_json::json!({ "error": format!("{e:#}") }));
            if v["step"].is_u64() {
                slowest = slowest.max(t.elapsed());
            }
            a.push(v);
        }
        // Within the budget, with a wide margin for a loaded machine (a policy that
        // is waited for would take its whole decision).
        assert!(slowest < budget + Duration::from_millis(200), "{slowest:?}");
        assert_eq!(a.len(), 10_000 + valid_lines);
        let steps: Vec<u64> = a.iter().filter_map(|v| v["step"].as_u64()).collect();
        assert_eq!(steps, (0..valid_lines as u64).collect::<Vec<_>>());
        assert_eq!(a.iter().filter(|v| v["error"].is_string()).count(), 10_000);
    }

    /// A small open room with a wall, for many quick controllers.
    fn room() -> Controller<2> {
        let (w, h) = (24, 16);
        let free: Vec<bool> = (0..w * h).map(|i| !(i % w == 12 && i / w < 10)).collect();
        let grid = swarmsteer_core::Grid2::new([w, h], &free).unwrap();
        let solver = FieldSolver::new(grid, FieldParams::default()).unwrap();
        let policy = PolicySpec::from_name("critical").unwrap().build().unwrap();
        Controller::new(
            solver,
            Target::point([20.0, 4.0]),
            policy,
            SimParams::default(),
            None,
        )
        .unwrap()
    }

    fn number() -> impl Strategy<Value = f64> {
        prop_oneof![
            -40.0..40.0f64,
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(-1e300),
            any::<f64>(),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn arbitrary_bytes_get_one_answer_per_line(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
            let mut c = room();
            let mut out = Vec::new();
            serve(&mut c, &mut Cursor::new(bytes.clone()), &mut out, 64).unwrap();
            let lines = bytes.split(|&b| b == b'\n').count() - usize::from(bytes.is_empty() || bytes.ends_with(b"\n"));
            let a = answers(&out);
            prop_assert_eq!(a.len(), lines);
            for v in a {
                prop_assert!(v["step"].is_u64() || v["error"].is_string(), "{}", v);
            }
        }

        #[test]
        fn arbitrary_positions_and_targets_never_panic(
            positions in prop::collection::vec((number(), number()), 0..12),
            target in prop::option::of((number(), number())),
        ) {
            let mut c = room();
            let positions: Vec<[f64; 2]> = positions.into_iter().map(|(x, y)| [x, y]).collect();
            for _ in 0..3 {
                match c.answer(&positions, target.map(|(x, y)| [x, y])) {
                    Ok(a) => {
                        let n = a.direction[0].hypot(a.direction[1]);
                        prop_assert!(n == 0.0 || (n - 1.0).abs() < 1e-9, "{:?}", a);
                        prop_assert!(a.ignored + a.arrived <= positions.len());
                    }
                    Err(e) => prop_assert!(!e.to_string().is_empty()),
                }
            }
        }
    }

    /// A writer whose reader has gone.
    struct Closed;

    impl Write for Closed {
        fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
            Err(std::io::Error::from(ErrorKind::BrokenPipe))
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn a_closed_output_ends_the_loop_quietly() {
        let (mut c, robots) = vessel(None);
        let input = format!("{}\n", positions_line(&robots)).repeat(3);
        assert!(serve(&mut c, &mut Cursor::new(input), &mut Closed, 1 << 20).is_ok());
    }
}
