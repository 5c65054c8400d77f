//! Scenario files: which map, where the target is, where the robots start, and how the
//! simulation runs — read, checked and prepared for a run, the same way for the
//! command line, a Python module or a server.
//!
//! * [`load`] reads a file and picks the format from its extension, `.json` or `.toml`
//!   (any case); [`parse`] does the same from text already in memory. The text is
//!   deserialized into the typed document [`ScenarioFile`] (serde,
//!   `deny_unknown_fields`), whose sections are the core's own parameter structs, and
//!   turned into a [`Scenario`]: every value checked once, by the `validate` of the
//!   type that defines it ([`SimParams::validate`], [`FieldParams::validate`],
//!   [`Spawn::validate`], [`Target::validate`], the policy's and the actuator's
//!   constructors), the error naming the key.
//! * [`prepare`] then does what needs the map: it checks the memory, loads the map,
//!   solves the field and places the robots, giving a [`Prepared`] run; [`builtin`]
//!   makes one from a built-in map.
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
//! | `arrival` | `"absorb"` or `"continue"` | `"absorb"` | whether an arrived robot stops and leaves the swarm, or keeps moving (then success is every robot inside the target at once) |
//! | `directions` | integer 2–3600 | none (any direction; 8 under grid motion) | the actuator can only produce this many evenly spaced directions |
//! | `motion` | `"slide"` or `"grid"` | `"slide"` | continuous positions sliding along walls, or the grid world: integer cells, one king move per step, a blocked robot stays put |
//!
//! `spawn` has exactly one of two forms:
//!
//! * `{"points": [[x, y], ...]}` — explicit robots (at least one), each with finite
//!   coordinates; or
//! * `{"regions": [[x0, y0, x1, y1], ...], "count": N, "seed": S}` — `N ≥ 1` robots drawn
//!   at random (by [`prepare`]) in half-open rectangles `x0 ≤ x < x1`, `y0 ≤ y < y1`, each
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
//! | `threshold` | integer 0–255 | `128` | map image threshold: a pixel is free when its luma is greater (see [`LoadOptions`]) |
//! | `invert` | boolean | `false` | swap free and obstacle when loading the map |
//! | `pixel_size_um` | number > 0 | none | physical size of one pixel, µm (for labels) |
//! | `[field]` | table | the paper's field | governing-field settings (`pde`, `boundary`, `solver`, `tolerance`, ...) |
//! | `[policy]` | table | none | steering policy: `name = "..."` plus that policy's parameters |
//! | `[output]` | table | none | what to write (`gif = true`, `frames = 200`, ...) |
//! | `preset` | string | none | a named robot model with its noise, e.g. `"paper-rig"` |
//! | `[robots]` | table | none | robot model (`response`, `speed_cv`, `stick_wall`, `stick_anywhere`); keys given override the preset's |
//! | `[actuator]` | table | none | coil set (`amplitude_mt`, `max_mt`, `resolution_mt`, `[actuator.mapping]`, ...): `run` then also writes `coils.csv` |
//!
//! The sections are the core's parameter structs, with their own keys and defaults:
//! `[field]` is [`FieldParams`], `[policy]` a [`PolicySpec`] (`name` plus that
//! policy's parameters), `[output]` [`OutputOptions`], `[actuator]`
//! [`ActuatorParams`]; `[robots]` holds keys of [`RobotModel`] that override the
//! preset's model (or the ideal robot's). TOML floats must be finite everywhere (`nan`
//! and `inf` are errors naming the key).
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
//! indices, e.g. `speed`, `spawn.count`, `spawn.points[3]` (robot 3),
//! `spawn.regions[0]` or `policy.window_deg` ([`IoError::ScenarioKey`]). [`load`] also
//! checks that the map file exists ([`IoError::ScenarioMapMissing`]); [`parse`] does
//! not touch the file system.
//!
//! ```
//! use std::path::Path;
//! use swarmsteer_io::scenario::{Format, Spawn, parse};
//!
//! let text = r#"
//!     map = "maps/room.png"
//!     target = [10, 20]
//!     max_steps = 500
//!     spawn.points = [[1, 2], [3, 4.5]]
//!     [policy]
//!     name = "mean-shift"
//! "#;
//! let s = parse(text, Format::Toml, Path::new("runs/room.toml"))?;
//! assert_eq!(s.name, "room");
//! assert_eq!(s.map, Path::new("runs/maps/room.png"));
//! assert_eq!(s.spawn, Spawn::Points(vec![[1.0, 2.0], [3.0, 4.5]]));
//! assert_eq!((s.sim.speed, s.dt, s.load.threshold), (1.0, 1.0, 128));
//! assert_eq!(s.policy().name(), "mean-shift");
//!
//! let err = parse(
//!     r#"{"map": "m.png", "target": [0, 0], "max_steps": 10, "speed": -1,
//!         "spawn": {"points": [[1, 1]]}}"#,
//!     Format::Json,
//!     Path::new("bad.json"),
//! )
//! .unwrap_err();
//! assert_eq!(
//!     err.to_string(),
//!     "scenario 'bad.json': key 'speed': must be a finite number > 0, found -1"
//! );
//! # Ok::<(), swarmsteer_io::IoError>(())
//! ```

mod prepare;
mod values;

#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::{Map, Value};
use swarmsteer_core::actuation::{Actuator, ActuatorParams, TimeContext};
use swarmsteer_core::motion::{Arrival, Motion};
use swarmsteer_core::sim::{Preset, RobotModel, SimParams};
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_core::{CoreError, FieldParams, Target};

pub use prepare::{Prepared, builtin, check_map_memory, prepare};
pub use swarmsteer_core::sim::Spawn;

use crate::{IoError, LoadOptions};
use values::Cx;

/// A scenario document as written: the keys of the file, typed, before any range is
/// checked ([`Scenario::from_file`] checks them). Sections are the core's own
/// parameter structs; any key not listed here is an error.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Scenario name (default: the file stem).
    pub name: Option<String>,
    /// The map file, relative to the scenario file's folder.
    pub map: String,
    /// Target position `[x, y]`, pixels.
    pub target: [f64; 2],
    /// Arrival radius, pixels (default 0).
    pub target_radius: Option<f64>,
    /// Where the robots start.
    pub spawn: SpawnFile,
    /// Pixels per step (default 1).
    pub speed: Option<f64>,
    /// Step limit.
    pub max_steps: usize,
    /// Brownian σ per step, pixels (default 0, or the preset's).
    pub noise: Option<f64>,
    /// Seconds per step (default 1).
    pub dt: Option<f64>,
    /// Seed of the run (default 0).
    pub seed: Option<u64>,
    /// Behaviour at the target (default absorb).
    pub arrival: Option<Arrival>,
    /// Number of evenly spaced actuator directions.
    pub directions: Option<usize>,
    /// Motion model (default slide).
    pub motion: Option<Motion>,
    /// Map image threshold (TOML only; default 128).
    pub threshold: Option<u8>,
    /// Swap free and obstacle (TOML only).
    pub invert: Option<bool>,
    /// µm per pixel (TOML only).
    pub pixel_size_um: Option<f64>,
    /// `[field]` (TOML only).
    pub field: Option<FieldParams>,
    /// `[policy]` (TOML only).
    pub policy: Option<PolicySpec>,
    /// `[output]` (TOML only).
    pub output: Option<OutputOptions>,
    /// Robot-model preset (TOML only).
    pub preset: Option<String>,
    /// `[robots]`: keys of [`RobotModel`] over the preset's (TOML only).
    pub robots: Option<Map<String, Value>>,
    /// `[actuator]` (TOML only).
    pub actuator: Option<ActuatorParams>,
}

/// The `spawn` table as written: `points`, or `regions` with `count` and `seed`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpawnFile {
    /// Explicit robots.
    pub points: Option<Vec<[f64; 2]>>,
    /// Rectangles `[x0, y0, x1, y1]` to draw robots in.
    pub regions: Option<Vec<[f64; 4]>>,
    /// Robots to draw (with `regions`).
    pub count: Option<usize>,
    /// Seed of the draw (with `regions`; default 0).
    pub seed: Option<u64>,
}

/// Output options: the `[output]` section.
#[derive(Debug, Clone, PartialEq, Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputOptions {
    /// Write `swarm.gif`.
    pub gif: bool,
    /// Most frames in the animation.
    pub frames: usize,
}

impl Default for OutputOptions {
    fn default() -> Self {
        Self {
            gif: true,
            frames: 200,
        }
    }
}

/// Where the robot model comes from, kept so that another preset can be applied later
/// (the command line's `--preset`) with the scenario's `[robots]` keys still on top.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RobotSource {
    /// The scenario's `preset`.
    pub preset: Option<String>,
    /// The scenario's `[robots]` keys.
    pub section: Option<Map<String, Value>>,
    /// The scenario's `noise`, when given.
    pub noise: Option<f64>,
}

impl RobotSource {
    /// The robot model and Brownian σ: the preset (`preset` if given, else the
    /// scenario's, else ideal robots), overlaid key by key with the `[robots]`
    /// section; the noise is the scenario's if given, else the preset's. The model
    /// is checked with the settings ([`SimParams::validate`]).
    ///
    /// # Errors
    /// An unknown preset (`key 'preset'` when it is the scenario's), or `[robots]`
    /// keys that [`RobotModel`] does not have or whose values have the wrong type.
    pub fn resolve(&self, preset: Option<&str>, file: &Path) -> Result<(RobotModel, f64), IoError> {
        let cx = Cx { path: file };
        let base = match (preset, &self.preset) {
            (Some(n), _) => Some(Preset::named(n).map_err(|e| IoError::Core {
                context: "--preset".into(),
                source: e,
            })?),
            (None, Some(n)) => Some(Preset::named(n).map_err(|e| cx.err("preset", e.to_string()))?),
            (None, None) => None,
        };
        let mut model = base.map_or_else(RobotModel::default, |p| p.robots);
        if let Some(section) = &self.section {
            let mut merged = serde_json::to_value(model).unwrap_or_default();
            if let Some(m) = merged.as_object_mut() {
                m.extend(section.clone());
            }
            model = values::typed(&cx, "robots", merged)?;
        }
        let noise = self.noise.or(base.map(|p| p.noise)).unwrap_or(0.0);
        Ok((model, noise))
    }
}

/// A checked scenario: every value typed and in range, with the core's own parameter
/// structs; see the [module docs](self) for each key. What needs the map (the target
/// and the robots on free space) is checked by [`prepare`].
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Scenario name (default: the file stem of `source`).
    pub name: String,
    /// The scenario file (as given to [`load`] / [`parse`]).
    pub source: PathBuf,
    /// The map file, resolved against the folder of `source`.
    pub map: PathBuf,
    /// How to read the map (`threshold`, `invert`; TOML only).
    pub load: LoadOptions,
    /// Physical pixel size in µm (TOML only).
    pub pixel_size_um: Option<f64>,
    /// The target and its arrival radius.
    pub target: Target<2>,
    /// Initial robots.
    pub spawn: Spawn,
    /// Simulation settings: `speed`, `noise`, `seed`, `max_steps`, `arrival`,
    /// `directions`, `motion` and the robot model (preset and `[robots]`).
    pub sim: SimParams,
    /// Seconds per step (> 0, default 1).
    pub dt: f64,
    /// The `[field]` section.
    pub field: FieldParams,
    /// The `[policy]` section, when given (see [`Scenario::policy`]).
    pub policy: Option<PolicySpec>,
    /// The `[output]` section.
    pub output: OutputOptions,
    /// Where the robot model came from (for applying another preset).
    pub robots: RobotSource,
    /// The `[actuator]` section, checked against `dt`, `pixel_size_um` and `speed`.
    pub actuator: Option<ActuatorParams>,
}

/// The syntax of a scenario file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// The JSON interchange format.
    Json,
    /// The TOML format (interchange keys plus map options and sections).
    Toml,
}

impl Format {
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

/// Loads and checks the scenario file `path` (format from the extension), and checks
/// that its map file exists.
///
/// # Errors
/// A file that cannot be read, a syntax error, a bad key or value (named), a missing
/// map.
pub fn load(path: &Path) -> Result<Scenario, IoError> {
    let format = Format::from_path(path)?;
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
    let scenario = parse(&text, format, path)?;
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

/// Parses and checks a scenario from `text`.
///
/// `source` is the scenario file's path: it names the file in errors, gives the default
/// name (its stem) and the folder that a relative `map` is resolved against. Nothing is
/// read from disk; in particular the map's existence is not checked (see [`load`]).
///
/// # Errors
/// A syntax error, or a bad key or value (named).
pub fn parse(text: &str, format: Format, source: &Path) -> Result<Scenario, IoError> {
    let cx = Cx { path: source };
    // A byte-order mark (as some editors write) is not part of the document.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut root = match format {
        Format::Json => values::parse_json(text, &cx)?,
        Format::Toml => values::parse_toml(text, &cx)?,
    };
    if format == Format::Json {
        if let Some(key) = root.keys().find(|k| TOML_KEYS.contains(&k.as_str())) {
            return Err(cx.err(
                key,
                format!(
                    "not accepted in a {} scenario (only in TOML scenarios)",
                    format.label()
                ),
            ));
        }
    }
    // `null` counts as a missing key, at the top and in `spawn`.
    root.retain(|_, v| !v.is_null());
    match root.get_mut("spawn") {
        Some(Value::Object(spawn)) => spawn.retain(|_, v| !v.is_null()),
        // (serde would read a list as the table's fields in order)
        Some(other) => {
            return Err(cx.err(
                "spawn",
                format!(
                    "expected a table with `points` or `regions`, found {}",
                    values::describe(other)
                ),
            ));
        }
        None => {}
    }
    let file: ScenarioFile = values::typed(&cx, "", Value::Object(root))?;
    Scenario::from_file(file, source)
}

impl Scenario {
    /// Check a scenario document and resolve its defaults: every value is checked by
    /// the type that defines it, the error naming the key. `source` names the file
    /// in errors and resolves a relative `map`.
    ///
    /// # Errors
    /// [`IoError::ScenarioKey`] naming the first bad key.
    pub fn from_file(file: ScenarioFile, source: &Path) -> Result<Self, IoError> {
        let cx = Cx { path: source };
        let name = match file.name {
            Some(n) if n.is_empty() => return Err(cx.err("name", "must not be empty")),
            Some(n) => n,
            None => source.file_stem().map_or_else(
                || "scenario".to_string(),
                |s| s.to_string_lossy().into_owned(),
            ),
        };
        if file.map.is_empty() {
            return Err(cx.err("map", "must not be empty"));
        }
        let map = match source.parent() {
            Some(dir) => dir.join(&file.map),
            None => PathBuf::from(&file.map),
        };
        let pixel_size_um = file
            .pixel_size_um
            .map(|p| positive(&cx, "pixel_size_um", p))
            .transpose()?;
        let dt = file
            .dt
            .map(|d| positive(&cx, "dt", d))
            .transpose()?
            .unwrap_or(1.0);
        let target = Target {
            position: file.target,
            radius: file.target_radius.unwrap_or(0.0),
        };
        target.validate().map_err(|e| core_key(&cx, "", e))?;
        let spawn = spawn(&cx, file.spawn)?;
        spawn.validate().map_err(|e| core_key(&cx, "", e))?;
        let robots = RobotSource {
            preset: file.preset,
            section: file.robots,
            noise: file.noise,
        };
        let (model, noise) = robots.resolve(None, source)?;
        let sim = SimParams {
            speed: file.speed.unwrap_or(1.0),
            noise,
            robots: model,
            seed: file.seed.unwrap_or(0),
            max_steps: file.max_steps,
            arrival: file.arrival.unwrap_or_default(),
            directions: file.directions,
            motion: file.motion.unwrap_or_default(),
            ..SimParams::default()
        };
        sim.validate().map_err(|e| core_key(&cx, "", e))?;
        let field = file.field.unwrap_or_default();
        field.validate().map_err(|e| core_key(&cx, "field", e))?;
        if let Some(p) = &file.policy {
            p.build::<2>().map_err(|e| core_key(&cx, "policy", e))?;
        }
        let scenario = Self {
            name,
            source: source.to_path_buf(),
            map,
            load: LoadOptions {
                threshold: file.threshold.unwrap_or(128),
                invert: file.invert.unwrap_or(false),
            },
            pixel_size_um,
            target,
            spawn,
            sim,
            dt,
            field,
            policy: file.policy,
            output: file.output.unwrap_or_default(),
            robots,
            actuator: file.actuator,
        };
        scenario.actuator()?;
        Ok(scenario)
    }

    /// The policy to run: the `[policy]` section, else the motion model's default
    /// (`critical`, or `gather` in the grid world).
    pub fn policy(&self) -> PolicySpec {
        self.policy
            .clone()
            .unwrap_or_else(|| PolicySpec::default_for(self.sim.motion))
    }

    /// The actuator of the `[actuator]` section, made for this scenario's `dt`,
    /// `pixel_size_um` and `speed` (so call it again after changing them).
    ///
    /// # Errors
    /// `key 'actuator'` with what the actuator cannot work with.
    pub fn actuator(&self) -> Result<Option<Actuator>, IoError> {
        let Some(a) = &self.actuator else {
            return Ok(None);
        };
        Actuator::new(
            a,
            TimeContext {
                dt: self.dt,
                pixel_size_um: self.pixel_size_um,
                speed_px: self.sim.speed,
            },
        )
        .map(Some)
        .map_err(|e| core_key(&Cx { path: &self.source }, "actuator", e))
    }

    /// Apply a robot-model preset (its model and Brownian σ, which replaces the
    /// scenario's `noise`), with the scenario's `[robots]` keys still on top. The
    /// settings are not checked here: call [`SimParams::validate`] after any other
    /// change.
    ///
    /// # Errors
    /// An unknown preset, or `[robots]` keys that do not fit.
    pub fn apply_preset(&mut self, preset: &str) -> Result<(), IoError> {
        let (model, _) = self.robots.resolve(Some(preset), &self.source)?;
        self.sim.robots = model;
        self.sim.noise = Preset::named(preset)
            .map_err(|e| IoError::Core {
                context: "--preset".into(),
                source: e,
            })?
            .noise;
        Ok(())
    }
}

/// A number > 0 for a key the scenario itself owns (`dt`, `pixel_size_um`).
fn positive(cx: &Cx, key: &str, x: f64) -> Result<f64, IoError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(cx.err(key, format!("must be a finite number > 0, found {x}")))
    }
}

/// A core error about a parameter, as an error naming its key under `section`.
pub(crate) fn core_key(cx: &Cx, section: &str, e: CoreError) -> IoError {
    let join = |key: &str| match (section.is_empty(), key.is_empty()) {
        (true, _) => key.to_string(),
        (false, true) => section.to_string(),
        (false, false) => format!("{section}.{key}"),
    };
    match e {
        CoreError::InvalidParameter {
            name,
            value,
            reason,
        } => cx.err(&join(name), format!("{reason}, found {value}")),
        CoreError::InvalidSpawn { key, reason } => {
            let key = if key.is_empty() {
                "spawn".to_string()
            } else {
                format!("spawn.{key}")
            };
            cx.err(&key, reason)
        }
        CoreError::Actuator(reason) => cx.err(&join(""), reason),
        other => cx.err(&join(""), other.to_string()),
    }
}

/// The spawn as written, as one of its two forms.
fn spawn(cx: &Cx, s: SpawnFile) -> Result<Spawn, IoError> {
    match (s.points, s.regions) {
        (Some(_), Some(_)) => Err(cx.err("spawn", "give either `points` or `regions`, not both")),
        (None, None) => Err(cx.err(
            "spawn",
            "needs `points` (explicit robots) or `regions` with `count`",
        )),
        (Some(points), None) => {
            for (key, given) in [
                ("spawn.count", s.count.is_some()),
                ("spawn.seed", s.seed.is_some()),
            ] {
                if given {
                    return Err(cx.err(key, "only allowed with `regions`, not with `points`"));
                }
            }
            Ok(Spawn::Points(points))
        }
        (None, Some(regions)) => Ok(Spawn::Regions {
            regions,
            count: s
                .count
                .ok_or_else(|| cx.err("spawn.count", "missing (required with `regions`)"))?,
            seed: s.seed.unwrap_or(0),
        }),
    }
}
