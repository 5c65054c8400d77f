//! Loading scenario files: which map, where the target is, where the robots start, and
//! how the simulation runs.
//!
//! [`load_scenario`] reads a file and picks the format from its extension, `.json` or
//! `.toml` (any case); [`parse_scenario`] does the same from text already in memory. Both
//! return a [`Scenario`] whose values have been checked here (types, ranges, required
//! keys); what needs the map — whether the target and the robots lie on free cells — is
//! left to the caller, which loads the map with [`load_map`](crate::load_map).
//!
//! # The JSON interchange format
//!
//! The format of the example scenarios shared with other implementations: one JSON object
//! with these keys (any other key is an error).
//!
//! | key | type | default | meaning |
//! |---|---|---|---|
//! | `name` | string | file stem | name of the scenario, for titles and output names |
//! | `map` | string | *required* | map image (or `.csv` map), relative to the scenario file's folder (an absolute path is used as is) |
//! | `target` | `[x, y]` | *required* | target position in pixels; `x` = column, `y` = row, pixel centres at integer coordinates |
//! | `target_radius` | number ≥ 0 | `0` | a robot within this distance of the target (pixels) has arrived |
//! | `spawn` | object | *required* | initial robots, see below |
//! | `speed` | number > 0 | `1` | robot displacement per step, pixels |
//! | `max_steps` | integer ≥ 1 | *required* | number of steps after which the run stops |
//! | `noise` | number ≥ 0 | `0` (or the preset's) | σ of the Gaussian position noise (Brownian motion) per step, pixels |
//! | `dt` | number > 0 | `1` | seconds per step (time stamps only) |
//! | `seed` | integer ≥ 0 | `0` | seed of the noise and of any other randomness of the run |
//! | `arrival` | `"absorb"` or `"continue"` | none (the caller's default, absorb) | whether an arrived robot stops and leaves the swarm, or keeps moving (then success is every robot inside the target at once) |
//! | `directions` | integer ≥ 2 | none (any direction; 8 under grid motion) | the actuator can only produce this many evenly spaced directions |
//! | `motion` | `"slide"` or `"grid"` | none (the caller's default, slide) | continuous positions sliding along walls, or the grid world: integer cells, one king move per step, a blocked robot stays put |
//!
//! `spawn` has exactly one of two forms:
//!
//! * `{"points": [[x, y], ...]}` — explicit robots (at least one), each with finite
//!   coordinates; or
//! * `{"regions": [[x0, y0, x1, y1], ...], "count": N, "seed": S}` — `N ≥ 1` robots drawn
//!   at random (by the caller) in half-open rectangles `x0 ≤ x < x1`, `y0 ≤ y < y1`, each
//!   with `x1 > x0` and `y1 > y0`; `seed` defaults to `0`. `count` and `seed` are not
//!   allowed with `points`.
//!
//! Integers may be written as integral floats (`4000.0`); a `null` value counts as a
//! missing key. A key given twice in one object is an error (the TOML parser says so
//! too), and a UTF-8 byte-order mark before the document is ignored.
//!
//! ```json
//! {"name": "channel", "map": "channel.png", "target": [35, 255], "target_radius": 10,
//!  "spawn": {"regions": [[20, 33, 200, 58]], "count": 300, "seed": 1},
//!  "speed": 1.0, "max_steps": 4000, "noise": 0.0, "dt": 1.0, "seed": 0}
//! ```
//!
//! # The TOML format
//!
//! The same keys at the top level, with `spawn` as a `[spawn]` table, plus keys that only
//! a TOML scenario accepts (they are errors in a JSON scenario):
//!
//! | key | type | default | meaning |
//! |---|---|---|---|
//! | `threshold` | integer 0–255 | `128` | map image threshold: a pixel is free when its luma is greater (see [`LoadOptions`](crate::LoadOptions)) |
//! | `invert` | boolean | `false` | swap free and obstacle when loading the map |
//! | `pixel_size_um` | number > 0 | none | physical size of one pixel, µm (for labels) |
//! | `[field]` | table | none | governing-field settings (`pde`, `boundary`, `solver`, `tolerance`, ...) |
//! | `[policy]` | table | none | steering policy: `name = "..."` plus that policy's parameters |
//! | `[output]` | table | none | what to write (`gif = true`, `frames = 200`, ...) |
//! | `preset` | string | none | a named robot model with its noise, e.g. `"paper-rig"` |
//! | `[robots]` | table | none | robot model (`response`, `speed_cv`, `stick_wall`, `stick_anywhere`); keys given override the preset's |
//! | `[actuator]` | table | none | coil set (`amplitude_mt`, `max_mt`, `resolution_mt`, `[actuator.mapping]`, ...): `run` then also writes `coils.csv` |
//!
//! `[field]`, `[policy]`, `[output]`, `[robots]` and `[actuator]` are not interpreted here: they are handed over as
//! [`serde_json::Value`] objects (TOML date-times become strings) for the caller to
//! deserialize into its own types and to validate. TOML floats must be finite everywhere
//! (`nan` and `inf` are errors naming the key), since JSON cannot hold them.
//!
//! ```toml
//! name = "channel"
//! map = "channel.png"          # relative to this file
//! threshold = 128
//! target = [35, 255]
//! target_radius = 10
//! max_steps = 4000
//! arrival = "absorb"
//! directions = 8
//!
//! [spawn]                      # points = [[x, y], ...]  or  regions + count + seed
//! regions = [[20, 33, 200, 58]]
//! count = 300
//! seed = 1
//!
//! [field]
//! pde = "biharmonic"
//!
//! [policy]
//! name = "mean-shift"
//! window_deg = 60.0
//!
//! [output]
//! gif = true
//! ```
//!
//! # Errors
//!
//! Every error names the scenario file. Syntax errors give the parser's line and column
//! ([`IoError::ScenarioSyntax`]); bad values name the key as a dotted path with 0-based
//! indices, e.g. `speed`, `spawn.count`, `spawn.points[3]` (robot 3) or
//! `spawn.regions[0]` ([`IoError::ScenarioKey`]). [`load_scenario`] also checks that the
//! map file exists ([`IoError::ScenarioMapMissing`]); [`parse_scenario`] does not touch
//! the file system.
//!
//! ```
//! use std::path::Path;
//! use swarmsteer_io::{ScenarioFormat, Spawn, parse_scenario};
//!
//! let text = r#"
//!     map = "maps/room.png"
//!     target = [10, 20]
//!     max_steps = 500
//!     spawn.points = [[1, 2], [3, 4.5]]
//! "#;
//! let s = parse_scenario(text, ScenarioFormat::Toml, Path::new("runs/room.toml"))?;
//! assert_eq!(s.name, "room");
//! assert_eq!(s.map, Path::new("runs/maps/room.png"));
//! assert_eq!(s.spawn, Spawn::Points(vec![[1.0, 2.0], [3.0, 4.5]]));
//! assert_eq!((s.speed, s.dt, s.threshold), (1.0, 1.0, 128));
//!
//! let err = parse_scenario(
//!     r#"{"map": "m.png", "target": [0, 0], "max_steps": 10, "speed": -1,
//!         "spawn": {"points": [[1, 1]]}}"#,
//!     ScenarioFormat::Json,
//!     Path::new("bad.json"),
//! )
//! .unwrap_err();
//! assert_eq!(
//!     err.to_string(),
//!     "scenario 'bad.json': key 'speed': must be greater than 0, found -1"
//! );
//! # Ok::<(), swarmsteer_io::IoError>(())
//! ```

mod values;

#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::IoError;
use values::Cx;

/// Where the robots start.
#[derive(Debug, Clone, PartialEq)]
pub enum Spawn {
    /// Explicit robot positions `[x, y]` in pixels (at least one, all finite).
    Points(Vec<[f64; 2]>),
    /// `count` robots drawn at random among the free positions inside the half-open
    /// rectangles `[x0, y0, x1, y1]` (`x0 ≤ x < x1`, `y0 ≤ y < y1`).
    Regions {
        /// The rectangles (at least one, each with `x1 > x0` and `y1 > y0`).
        regions: Vec<[f64; 4]>,
        /// Number of robots (at least 1).
        count: usize,
        /// Seed of the random draw.
        seed: u64,
    },
}

impl Spawn {
    /// Number of robots this spawn produces.
    pub fn robot_count(&self) -> usize {
        match self {
            Spawn::Points(points) => points.len(),
            Spawn::Regions { count, .. } => *count,
        }
    }
}

/// A validated scenario; see the [module docs](self) for the meaning of each field.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Scenario name (default: the file stem of `source`).
    pub name: String,
    /// The scenario file (as given to [`load_scenario`] / [`parse_scenario`]).
    pub source: PathBuf,
    /// The map file, resolved against the folder of `source`.
    pub map: PathBuf,
    /// Map image threshold (default 128; TOML only).
    pub threshold: u8,
    /// Swap free and obstacle when loading the map (default `false`; TOML only).
    pub invert: bool,
    /// Physical pixel size in µm (TOML only).
    pub pixel_size_um: Option<f64>,
    /// Target position `[x, y]` in pixels.
    pub target: [f64; 2],
    /// Arrival radius in pixels (≥ 0, default 0).
    pub target_radius: f64,
    /// Initial robots.
    pub spawn: Spawn,
    /// Pixels per step (> 0, default 1).
    pub speed: f64,
    /// Number of steps (≥ 1).
    pub max_steps: usize,
    /// σ of the position noise (Brownian motion) per step, pixels (≥ 0); `None` when
    /// not given (0, or the preset's).
    pub noise: Option<f64>,
    /// Seconds per step (> 0, default 1).
    pub dt: f64,
    /// Seed of the run's randomness (default 0).
    pub seed: u64,
    /// `"absorb"` or `"continue"` when given.
    pub arrival: Option<String>,
    /// Number of evenly spaced actuator directions (≥ 2) when given.
    pub directions: Option<usize>,
    /// `"slide"` or `"grid"` when given.
    pub motion: Option<String>,
    /// The `[field]` table as a JSON object, unvalidated (TOML only).
    pub field: Option<Value>,
    /// The `[policy]` table as a JSON object, unvalidated (TOML only).
    pub policy: Option<Value>,
    /// The `[output]` table as a JSON object, unvalidated (TOML only).
    pub output: Option<Value>,
    /// The name of a robot-model preset, unvalidated (TOML only).
    pub preset: Option<String>,
    /// The `[robots]` table as a JSON object, unvalidated (TOML only).
    pub robots: Option<Value>,
    /// The `[actuator]` table as a JSON object, unvalidated (TOML only).
    pub actuator: Option<Value>,
}

/// The syntax of a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScenarioFormat {
    /// The JSON interchange format.
    Json,
    /// The TOML format (interchange keys plus map options and passthrough tables).
    Toml,
}

impl ScenarioFormat {
    /// The format of `path` from its extension: `.json` or `.toml`, any case.
    pub fn from_path(path: &Path) -> Result<Self, IoError> {
        let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("");
        if ext.eq_ignore_ascii_case("json") {
            Ok(Self::Json)
        } else if ext.eq_ignore_ascii_case("toml") {
            Ok(Self::Toml)
        } else {
            Err(IoError::ScenarioExtension {
                path: path.to_path_buf(),
            })
        }
    }

    fn label(self) -> &'static str {
        match self {
            Self::Json => "JSON",
            Self::Toml => "TOML",
        }
    }
}

/// Keys of the interchange format (accepted in both formats).
const COMMON_KEYS: [&str; 13] = [
    "name",
    "map",
    "target",
    "target_radius",
    "spawn",
    "speed",
    "max_steps",
    "noise",
    "dt",
    "seed",
    "arrival",
    "directions",
    "motion",
];

/// Keys only a TOML scenario accepts.
const TOML_KEYS: [&str; 9] = [
    "threshold",
    "invert",
    "pixel_size_um",
    "field",
    "policy",
    "output",
    "preset",
    "robots",
    "actuator",
];

const SPAWN_KEYS: [&str; 4] = ["points", "regions", "count", "seed"];

/// Loads and validates the scenario file `path` (format from the extension), and checks
/// that its map file exists.
pub fn load_scenario(path: &Path) -> Result<Scenario, IoError> {
    let format = ScenarioFormat::from_path(path)?;
    if path.is_dir() {
        return Err(IoError::IsFolder {
            what: "scenario",
            path: path.to_path_buf(),
        });
    }
    let text = std::fs::read_to_string(path).map_err(|source| IoError::Read {
        what: "scenario",
        path: path.to_path_buf(),
        source,
    })?;
    let scenario = parse_scenario(&text, format, path)?;
    if scenario.map.is_dir() {
        return Err(IoError::IsFolder {
            what: "map",
            path: scenario.map,
        });
    }
    if !scenario.map.is_file() {
        return Err(IoError::ScenarioMapMissing {
            path: path.to_path_buf(),
            map: scenario.map,
        });
    }
    Ok(scenario)
}

/// Parses and validates a scenario from `text`.
///
/// `source` is the scenario file's path: it names the file in errors, gives the default
/// name (its stem) and the folder that a relative `map` is resolved against. Nothing is
/// read from disk; in particular the map's existence is not checked (see
/// [`load_scenario`]).
pub fn parse_scenario(
    text: &str,
    format: ScenarioFormat,
    source: &Path,
) -> Result<Scenario, IoError> {
    let cx = Cx { path: source };
    // A byte-order mark (as some editors write) is not part of the document.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let root = match format {
        ScenarioFormat::Json => values::parse_json(text, &cx)?,
        ScenarioFormat::Toml => values::parse_toml(text, &cx)?,
    };
    build(root, format, &cx)
}

fn build(
    mut root: Map<String, Value>,
    format: ScenarioFormat,
    cx: &Cx,
) -> Result<Scenario, IoError> {
    for key in root.keys() {
        let toml_only = TOML_KEYS.contains(&key.as_str());
        if COMMON_KEYS.contains(&key.as_str()) || (toml_only && format == ScenarioFormat::Toml) {
            continue;
        }
        let reason = if toml_only {
            format!(
                "not accepted in a {} scenario (only in TOML scenarios)",
                format.label()
            )
        } else {
            let mut accepted = COMMON_KEYS.to_vec();
            if format == ScenarioFormat::Toml {
                accepted.extend(TOML_KEYS);
            }
            format!("unknown key (accepted: {})", accepted.join(", "))
        };
        return Err(cx.err(key, reason));
    }
    let mut take = |key: &str| root.remove(key).filter(|v| !v.is_null());

    let name = match take("name") {
        Some(v) => cx.non_empty_string("name", &v)?,
        None => cx.path.file_stem().map_or_else(
            || "scenario".to_string(),
            |s| s.to_string_lossy().into_owned(),
        ),
    };
    let map_name = cx.non_empty_string("map", &cx.required("map", take("map"))?)?;
    let map = match cx.path.parent() {
        Some(dir) => dir.join(&map_name),
        None => PathBuf::from(&map_name),
    };
    let threshold = match take("threshold") {
        Some(v) => {
            let t = cx.integer("threshold", &v)?;
            u8::try_from(t)
                .map_err(|_| cx.err("threshold", format!("must be 0 to 255, found {t}")))?
        }
        None => 128,
    };
    let invert = take("invert")
        .map(|v| cx.boolean("invert", &v))
        .transpose()?
        .unwrap_or(false);
    let pixel_size_um = take("pixel_size_um")
        .map(|v| cx.positive("pixel_size_um", &v))
        .transpose()?;
    let target = cx.point("target", &cx.required("target", take("target"))?)?;
    let target_radius = take("target_radius")
        .map(|v| cx.non_negative("target_radius", &v))
        .transpose()?
        .unwrap_or(0.0);
    let spawn = parse_spawn(cx, cx.required("spawn", take("spawn"))?)?;
    let speed = take("speed")
        .map(|v| cx.positive("speed", &v))
        .transpose()?
        .unwrap_or(1.0);
    let max_steps = cx.count_at_least(
        "max_steps",
        &cx.required("max_steps", take("max_steps"))?,
        1,
    )?;
    let noise = take("noise")
        .map(|v| cx.non_negative("noise", &v))
        .transpose()?;
    let dt = take("dt")
        .map(|v| cx.positive("dt", &v))
        .transpose()?
        .unwrap_or(1.0);
    let seed = take("seed")
        .map(|v| cx.integer("seed", &v))
        .transpose()?
        .unwrap_or(0);
    let arrival = take("arrival")
        .map(|v| cx.one_of("arrival", &v, ["absorb", "continue"]))
        .transpose()?;
    let motion = take("motion")
        .map(|v| cx.one_of("motion", &v, ["slide", "grid"]))
        .transpose()?;
    let directions = take("directions")
        .map(|v| cx.count_at_least("directions", &v, 2))
        .transpose()?;
    let field = take("field").map(|v| cx.table("field", v)).transpose()?;
    let policy = take("policy").map(|v| cx.table("policy", v)).transpose()?;
    let output = take("output").map(|v| cx.table("output", v)).transpose()?;
    let preset = take("preset")
        .map(|v| cx.non_empty_string("preset", &v))
        .transpose()?;
    let robots = take("robots").map(|v| cx.table("robots", v)).transpose()?;
    let actuator = take("actuator")
        .map(|v| cx.table("actuator", v))
        .transpose()?;

    Ok(Scenario {
        name,
        source: cx.path.to_path_buf(),
        map,
        threshold,
        invert,
        pixel_size_um,
        target,
        target_radius,
        spawn,
        speed,
        max_steps,
        noise,
        dt,
        seed,
        arrival,
        directions,
        motion,
        field,
        policy,
        output,
        preset,
        robots,
        actuator,
    })
}

fn parse_spawn(cx: &Cx, value: Value) -> Result<Spawn, IoError> {
    let Value::Object(mut spawn) = value else {
        return Err(cx.err(
            "spawn",
            format!(
                "expected a table with `points` or `regions`, found {}",
                values::describe(&value)
            ),
        ));
    };
    if let Some(key) = spawn.keys().find(|k| !SPAWN_KEYS.contains(&k.as_str())) {
        return Err(cx.err(
            &format!("spawn.{key}"),
            format!("unknown key (accepted: {})", SPAWN_KEYS.join(", ")),
        ));
    }
    let mut take = |key: &str| spawn.remove(key).filter(|v| !v.is_null());
    let (points, regions, count, seed) =
        (take("points"), take("regions"), take("count"), take("seed"));
    match (points, regions) {
        (Some(_), Some(_)) => Err(cx.err("spawn", "give either `points` or `regions`, not both")),
        (None, None) => Err(cx.err(
            "spawn",
            "needs `points` (explicit robots) or `regions` with `count`",
        )),
        (Some(points), None) => {
            for (key, given) in [("spawn.count", &count), ("spawn.seed", &seed)] {
                if given.is_some() {
                    return Err(cx.err(key, "only allowed with `regions`, not with `points`"));
                }
            }
            let list = cx.array("spawn.points", &points)?;
            if list.is_empty() {
                return Err(cx.err("spawn.points", "no robots: the list is empty"));
            }
            let points = list
                .iter()
                .enumerate()
                .map(|(i, p)| cx.point(&format!("spawn.points[{i}]"), p))
                .collect::<Result<_, _>>()?;
            Ok(Spawn::Points(points))
        }
        (None, Some(regions)) => {
            let list = cx.array("spawn.regions", &regions)?;
            if list.is_empty() {
                return Err(cx.err("spawn.regions", "must list at least one region"));
            }
            let regions = list
                .iter()
                .enumerate()
                .map(|(i, r)| cx.region(&format!("spawn.regions[{i}]"), r))
                .collect::<Result<_, _>>()?;
            let count = cx.required("spawn.count", count)?;
            let count = cx.integer("spawn.count", &count)?;
            if count == 0 {
                return Err(cx.err("spawn.count", "no robots: must be at least 1, found 0"));
            }
            let count = usize::try_from(count)
                .map_err(|_| cx.err("spawn.count", format!("too large: {count}")))?;
            let seed = seed
                .map(|v| cx.integer("spawn.seed", &v))
                .transpose()?
                .unwrap_or(0);
            Ok(Spawn::Regions {
                regions,
                count,
                seed,
            })
        }
    }
}
