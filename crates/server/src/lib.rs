//! # swarmsteer-server
//!
//! The live browser viewer of swarmsteer: an HTTP server (axum on tokio) that steps a
//! swarm simulation and shows it on a page embedded in the binary, where a person
//! watches the swarm, moves the target with a click, draws walls and changes the
//! policy while it runs. The same page watches a real rig's closed loop, read-only.
//!
//! The principal types:
//! * [`Live`] — a prepared scenario stepped live (the steps of
//!   [`swarmsteer_core::sim::simulate`], bit for bit), whose target, walls, policy
//!   and settings change while it runs; no HTTP in it, so it is tested and scripted
//!   directly;
//! * [`Watched`] — what a closed-loop [`Controller`](swarmsteer_core::control::Controller)
//!   has seen (positions, field, answers), for a read-only viewer;
//! * [`Server`] — binds, serves the page and the JSON API on a thread of its own,
//!   and for a live run steps the simulation [`server::TICKS_PER_S`] times a second;
//!   [`WatchHandle`] is how a closed loop publishes what it sees;
//! * [`frame`] — the binary WebSocket frames (positions as u16), [`picture`] — the
//!   field as the page draws it.
//!
//! The JSON API (documented in the README, used by the page itself): `GET
//! /api/state`, `GET /api/field`, `GET /api/field.bin`, `GET /api/reach`, `GET
//! /api/plan.csv`, `GET /api/scenario.json`, `GET /api/map.csv`, `POST /api/target`,
//! `POST /api/walls`, `POST /api/control`, `POST /api/policy`, `POST /api/settings`,
//! `POST /api/spawn`, and the WebSocket `GET /api/ws`. Every error is a 4xx/5xx
//! status with `{"error": "..."}`.
//!
//! ```
//! use swarmsteer_core::maps;
//! use swarmsteer_core::sim::Spawn;
//! use swarmsteer_io::scenario::builtin;
//! use swarmsteer_server::Live;
//!
//! let regions = vec![[360.0, 30.0, 466.0, 80.0]];
//! let prepared = builtin(maps::branch(), &regions, 50, 1, 4000)?;
//! let mut live = Live::new(prepared, Spawn::Regions { regions, count: 50, seed: 1 })?;
//! live.step_n(100)?;
//! // Move the target into the lower leaves: the field is re-solved on the prepared map.
//! let r = live.set_target([347.0, 253.0], Some(8.0))?;
//! assert!(r.solve_ms > 0.0);
//! assert_eq!(live.state(false).target, [347.0, 253.0]);
//! // A target in a wall is refused with a 400 and changes nothing.
//! let e = live.set_target([5.0, 5.0], None).unwrap_err();
//! assert_eq!(e.status(), 400);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod api;
pub mod assets;
mod error;
pub mod frame;
pub mod live;
pub mod picture;
pub mod server;
pub mod watch;

pub use error::ServerError;
pub use live::{Live, Retarget, Settings, State, WallEdit, scenario_for_map};
pub use server::{DEFAULT_BODY_LIMIT, Server, ServerConfig, WatchHandle};
pub use watch::Watched;
