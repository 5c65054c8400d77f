//! `swarmsteer serve`: the live viewer. Everything it serves is
//! [`swarmsteer_server`]; this only reads the flags, prepares the run, prints the
//! address and waits for Ctrl-C.

use std::net::SocketAddr;

use anyhow::{Context, Result};
use swarmsteer_core::sim::Spawn;
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_io::scenario;
use swarmsteer_server::{Live, Server, ServerConfig, scenario_for_map};

use crate::cli::ServeArgs;
use crate::output::memory_limit;

/// Robots without a scenario.
const DEFAULT_ROBOTS: usize = 1000;

/// The live run the flags ask for.
pub fn live(args: &ServeArgs) -> Result<Live> {
    let robots = args.robots.map(|n| n as usize);
    let loaded = match (&args.scenario, &args.map) {
        (Some(path), _) => Some(scenario::load(path)?),
        (None, Some(map)) => {
            let target = args.target.context("--map needs --target X,Y")?;
            Some(scenario_for_map(
                map,
                target.0,
                args.target_radius,
                robots.unwrap_or(DEFAULT_ROBOTS),
            )?)
        }
        (None, None) => None,
    };
    let mut live = match loaded {
        Some(mut s) => {
            if let Some(pde) = args.pde {
                s.field.pde = pde.into();
            }
            if let Some(name) = &args.policy {
                s.policy = Some(PolicySpec::from_name(name)?);
            }
            let regions = match &s.spawn {
                Spawn::Regions { regions, seed, .. } => Some((regions.clone(), *seed)),
                Spawn::Points(_) => None,
            };
            let mut live = Live::from_scenario(s, memory_limit())?;
            if let (Some(n), None) = (robots, &args.map) {
                match regions {
                    Some((r, seed)) => live.respawn(Some(n), Some(r), Some(seed))?,
                    None => live.respawn(Some(n), None, None)?,
                }
            }
            live
        }
        None => {
            if args.pde.is_some() {
                anyhow::bail!(
                    "--pde needs a scenario or --map (the built-in map uses the paper's field)"
                );
            }
            let mut live = Live::builtin_branch(robots.unwrap_or(DEFAULT_ROBOTS))?;
            if let Some(name) = &args.policy {
                live.set_policy(name)?;
            }
            live
        }
    };
    live.set_running(args.play);
    Ok(live)
}

/// Open `url` in the desktop's browser (best effort: a failure is reported, not fatal).
fn open_browser(url: &str) {
    let mut command = if cfg!(target_os = "macos") {
        std::process::Command::new("open")
    } else if cfg!(windows) {
        let mut c = std::process::Command::new("cmd");
        c.args(["/C", "start", ""]);
        c
    } else {
        std::process::Command::new("xdg-open")
    };
    command
        .arg(url)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    if let Err(e) = command.spawn() {
        eprintln!("note: could not open a browser ({e}); open {url} yourself");
    }
}

/// Run the server until Ctrl-C.
pub fn run(args: &ServeArgs) -> Result<()> {
    let live = live(args)?;
    let config = ServerConfig {
        stop_on_ctrl_c: true,
        ..ServerConfig::new(SocketAddr::new(args.host, args.port))
    };
    let server = Server::start_live(live, config)?;
    outln!("listening on {}", server.url());
    if args.open {
        open_browser(&server.url());
    }
    server.wait();
    eprintln!("stopped");
    Ok(())
}
