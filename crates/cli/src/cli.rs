//! Command-line syntax.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

/// Steer a swarm of micro-robots with one global actuating field.
///
/// swarmsteer computes the governing field of a map (the direction every robot should
/// take to reach the target through the free space), and from it the one common
/// direction per time step that brings the whole swarm to the target.
#[derive(Debug, Parser)]
#[command(name = "swarmsteer", version, about, long_about = None, propagate_version = true)]
#[command(
    after_help = "Exit status: 0 on success (also when stdout is closed early, e.g. by `| head`), 1 when the input or a computation fails (the message says what and where), 2 for a malformed command line (checked before any work)."
)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// Refuse requests estimated to need more memory than this, in GB (maps, robots,
    /// coil samples; see the README's "Limits and errors").
    #[arg(long, global = true, value_name = "GB", default_value_t = 8.0, value_parser = parse::memory_gb)]
    pub max_memory: f64,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Compute the governing field of a map and write φ, δ, the directions and a picture.
    #[command(long_about = FIELD_HELP)]
    Field(FieldArgs),
    /// Simulate a scenario under one or all policies; write plan, report and pictures.
    Run(RunArgs),
    /// Apply a saved plan open loop to a scenario (optionally with noise).
    Replay(ReplayArgs),
    /// Closed-loop control over stdin/stdout, one JSON object per line.
    #[command(long_about = CONTROL_HELP)]
    Control(ControlArgs),
    /// Turn a plan into coil fields and currents for the rig (coils.csv).
    #[command(long_about = COILS_HELP)]
    Coils(CoilsArgs),
    /// Run the built-in demo (no input files needed) and write its pictures.
    Demo(DemoArgs),
    /// Time field solves and simulation steps on generated maps and print tables.
    Bench(BenchArgs),
    /// Generate a seeded vessel tree or maze map (PNG) and, optionally, a scenario.
    #[command(long_about = MAPS_HELP)]
    Maps(MapsArgs),
    /// Serve the live viewer: watch, steer and edit a swarm in the browser.
    #[command(long_about = SERVE_HELP)]
    Serve(ServeArgs),
}

const SERVE_HELP: &str = "Serve the live viewer: watch, steer and edit a swarm in the browser.

The page (embedded in the binary, no network needed) shows the map with φ as colour,
isocurves and direction arrows, the swarm moving live, the common direction and its
coil field, and the reach curve. Click to move the target (the field is re-solved on
the prepared map), drag to draw or erase walls (the map is prepared again), drag a
rectangle to place the robots; play, pause, step, speed, policy, noise and motion
model are on the right. The same JSON API is open to scripts (see the README).

Without a scenario: the built-in branch map with 1000 robots in its leaves.

Examples:
  swarmsteer serve ../shared/maps/obstacles.json --open
  swarmsteer serve --map tests/data/channel.png --target 35,255 --robots 10000
  swarmsteer serve --port 0          # any free port; the address is printed";

/// `swarmsteer serve`.
#[derive(Debug, Clone, Args)]
pub struct ServeArgs {
    /// Scenario file (.json interchange format or .toml) [default: the built-in
    /// branch map].
    #[arg(value_name = "SCENARIO", conflicts_with = "map")]
    pub scenario: Option<PathBuf>,
    /// A map (image or CSV grid) instead of a scenario; needs --target.
    #[arg(long, value_name = "MAP", requires = "target")]
    pub map: Option<PathBuf>,
    /// The target with --map, `X,Y` in pixels.
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true, requires = "map")]
    pub target: Option<Point>,
    /// The target radius with --map, pixels.
    #[arg(long, default_value_t = 5.0, value_name = "R", value_parser = parse::target_radius)]
    pub target_radius: f64,
    /// Number of robots: drawn over the free space with --map, in the leaves of the
    /// built-in map, in the scenario's regions (over the whole map when it lists
    /// points) [default: 1000, or the scenario's].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..=200_000))]
    pub robots: Option<u64>,
    /// Policy [default: the scenario's `[policy]`, else critical (gather under grid
    /// motion)].
    #[arg(long, value_name = "NAME", value_parser = parse::policy)]
    pub policy: Option<String>,
    /// Interior equation of the field [default: the scenario's, else biharmonic].
    #[arg(long, value_enum)]
    pub pde: Option<PdeArg>,
    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 8080)]
    pub port: u16,
    /// Address to listen on: 127.0.0.1 serves this machine only; 0.0.0.0 every
    /// network it is on.
    #[arg(long, default_value = "127.0.0.1", value_name = "ADDR")]
    pub host: std::net::IpAddr,
    /// Open the page in the default browser.
    #[arg(long)]
    pub open: bool,
    /// Start the simulation at once (it starts paused).
    #[arg(long)]
    pub play: bool,
}

const MAPS_HELP: &str =
    "Generate a seeded vessel tree or maze map (PNG) and, optionally, a scenario.

The map is a black-and-white PNG (white = free space) whose free pixels are all
4-connected to the target. The same size, seed and parameters always give the same
map.

  vessel   a vessel-like branching tree from a root at one edge (the target sits in
           the root vessel): bending vessels 12 down to 3 px wide, dead ends, side
           stubs and occasional loops
  maze     a maze on a lattice of square cells, corridors --corridor px wide, the
           target in the top-left cell; --loops removes walls (0 = a perfect maze)

With --scenario FILE a scenario in the JSON interchange format is written too, with
the map path relative to it and --count robots at the dead ends (--robots tips, the
default for vessel) or uniform over the free pixels (--robots uniform, the default
for maze).

Examples:
  swarmsteer maps vessel --seed 3 --size 200 --out vessel.png --scenario vessel.json
  swarmsteer maps maze --seed 3 --size 400 --corridor 4 --loops 0.05 --out maze.png";

/// `swarmsteer maps`.
#[derive(Debug, Clone, Args)]
pub struct MapsArgs {
    /// Which kind of map.
    #[command(subcommand)]
    pub kind: MapKind,
}

/// The generated map kinds.
#[derive(Debug, Clone, Subcommand)]
pub enum MapKind {
    /// A vessel-like branching tree.
    Vessel(VesselArgs),
    /// A maze with optional loops.
    Maze(MazeArgs),
}

/// `swarmsteer maps vessel`.
#[derive(Debug, Clone, Args)]
pub struct VesselArgs {
    /// Options shared by every map kind.
    #[command(flatten)]
    pub common: MapOutput,
}

/// `swarmsteer maps maze`.
#[derive(Debug, Clone, Args)]
pub struct MazeArgs {
    /// Corridor width, pixels (1–10).
    #[arg(long, default_value_t = 4, value_name = "PX")]
    pub corridor: usize,
    /// Probability that a wall of the perfect maze is removed (0–1).
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "P",
        allow_hyphen_values = true
    )]
    pub loops: f64,
    /// Options shared by every map kind.
    #[command(flatten)]
    pub common: MapOutput,
}

/// Where robots start in a generated scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum RobotsArg {
    /// Round-robin over the dead ends, with small offsets.
    Tips,
    /// Uniformly over all free pixels.
    Uniform,
}

/// Size, seed and outputs of `maps`.
#[derive(Debug, Clone, Args)]
pub struct MapOutput {
    /// Seed of the generator (and of the robots' positions).
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// Side of the square map, pixels (32–16384).
    #[arg(long, default_value_t = 200, value_name = "PX")]
    pub size: usize,
    /// The PNG to write.
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
    /// Also write a scenario (JSON interchange format) for the map.
    #[arg(long, value_name = "FILE.json")]
    pub scenario: Option<PathBuf>,
    /// Where the scenario's robots start [default: tips for vessel, uniform for maze].
    #[arg(long, value_enum)]
    pub robots: Option<RobotsArg>,
    /// Number of robots in the scenario.
    #[arg(long, default_value_t = 256, value_name = "N")]
    pub count: usize,
    /// The scenario's arrival radius, pixels.
    #[arg(
        long,
        default_value_t = 10.0,
        value_name = "R",
        allow_hyphen_values = true
    )]
    pub target_radius: f64,
    /// The scenario's step limit.
    #[arg(long, default_value_t = 3000, value_name = "N")]
    pub max_steps: usize,
    /// Overwrite existing files.
    #[arg(long)]
    pub force: bool,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

const FIELD_HELP: &str = "Compute the governing field of a map (Section III of the paper).

MAP is an image (PNG, BMP, PGM/PPM, TIFF) where free space is brighter than
--threshold (use --invert for dark free space), or a CSV grid of 0 (obstacle) and
1 (free). Coordinates are pixels: x = column, y = row, origin at the top-left pixel
centre.

The field: the intrinsic (geodesic) distance δ from the target is computed for every
free pixel; φ solves the harmonic (Δφ = 0) or biharmonic (Δ²φ = 0) equation with
φ = δ on the boundary (--boundary distance, Eq. 5) or φ = 1 (--boundary constant,
Eq. 4), and φ = 0 on the target; the direction at each pixel is −∇φ/‖∇φ‖.

Written into --out DIR (created if needed; existing files are kept unless --force):
  phi.npy        f64 H×W, NaN on obstacles and on pixels not connected to the target
  distance.npy   f64 H×W, δ in pixels (NaN likewise)
  direction.npy  f64 H×W×2, unit vector (ux, uy) per pixel (x right, y down);
                 (0, 0) on target pixels, NaN on obstacles
  field.png      colormap of φ with isocurves, arrows and the target

Example:
  swarmsteer field maze.png --target 35,160 --target-radius 5 --out out/ --json";

const CONTROL_HELP: &str = "Closed-loop steering for a rig with camera tracking, or a simulator in
another language.

Reads one JSON object per line on stdin:
  {\"positions\": [[x, y], ...]}                   the robots' current positions (pixels)
  {\"positions\": [...], \"target\": [x, y]}        also moves the target (field re-solved)
and answers each with one line on stdout (flushed):
  {\"step\": n, \"angle_rad\": a, \"ux\": u, \"uy\": v}
A malformed line is answered with {\"error\": \"...\"} and the loop goes on.

Python:
  import json, subprocess
  p = subprocess.Popen([\"swarmsteer\", \"control\", \"--map\", \"channel.png\",
                        \"--target\", \"35,255\", \"--target-radius\", \"10\"],
                       stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
  p.stdin.write(json.dumps({\"positions\": [[40, 45], [60, 50]]}) + \"\\n\"); p.stdin.flush()
  print(json.loads(p.stdout.readline()))   # {'step': 0, 'angle_rad': ..., 'ux': ..., 'uy': ...}";

const COILS_HELP: &str =
    "Turn a plan (plan.csv from `run`) into the commands of a three-axis coil set.

Each step's unit direction u (image plane, x right, y down) becomes
  B = quantise(amplitude · M · (ux, uy, 0) + (0, 0, A_osc · sin 2πft))   [mT]
  I = C⁻¹ · B                                                          [A]
with M the image-to-coil mapping, C the calibration (mT per ampere) and every coil
axis rounded to the resolution. A field beyond max_mt or a current beyond its limit is
an error naming the step and the axis; nothing is clipped.

COILS.toml (every key optional; these are the defaults):
  amplitude_mt = 3.0          # transport field
  max_mt = 10.0               # per coil axis
  resolution_mt = 0.1         # or [x, y, z]; 0 = no quantisation
  max_angle_error_deg = 10.0  # a step whose field points further off is an error
  [mapping]                   # coil = M · image
  flip_x = false
  flip_y = false              # true for a coil frame with y up
  rotation_deg = 0.0          # then rotate (coil x towards coil y)
  # matrix = [[1,0,0],[0,1,0],[0,0,1]]   instead of flips and rotation
  [oscillation]               # optional, against sticking
  amplitude_mt = 1.0
  frequency_hz = 10.0
  [calibration]
  mt_per_a = 1.0              # or [x, y, z], or matrix = [[...], [...], [...]] (B = C·I)
  current_limit_a = 5.0       # or [x, y, z]; raise it for stronger amplifiers
  [time]
  step_s = 1.0                # or robot_speed_um_s with pixel_size_um (and step_px)
  samples_per_step = 1        # with an oscillation: 16 samples per period by default

The output, one row per sample, time stamps in seconds from the start of the plan:
  t_s,bx_mT,by_mT,bz_mT,ix_A,iy_A,iz_A
A rig streams it row by row: at t_s, set the three coil currents (or fields).

Example:
  swarmsteer coils out/plan.csv --config coils.toml --out out/coils.csv";

/// `swarmsteer coils`.
#[derive(Debug, Clone, Args)]
pub struct CoilsArgs {
    /// The plan (plan.csv: step,angle_rad,ux,uy).
    #[arg(value_name = "PLAN")]
    pub plan: PathBuf,
    /// The coil configuration (TOML) [default: the paper's rig, 3 mT, 0.1 mT steps].
    #[arg(long, value_name = "COILS.toml")]
    pub config: Option<PathBuf>,
    /// The coil file to write.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Overwrite an existing file.
    #[arg(long)]
    pub force: bool,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Monte Carlo and robot-model options of `run` and `replay`.
#[derive(Debug, Clone, Args)]
pub struct TrialArgs {
    /// Run N seeded trials in parallel and report mean, std and 5th percentile
    /// (trial t uses a seed derived from --seed and t).
    #[arg(long, value_name = "N", value_parser = parse::at_least_one)]
    pub trials: Option<usize>,
    /// Robot model preset: ideal or paper-rig [default: the scenario's]. It sets the
    /// robot model and the Brownian noise σ (replacing the scenario's `noise`;
    /// --noise overrides it); the scenario's `[robots]` keys still apply.
    #[arg(long, value_name = "NAME", value_parser = parse::preset)]
    pub preset: Option<String>,
}

/// Arrival at the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ArrivalArg {
    /// Arrived robots stay and are counted.
    Absorb,
    /// Robots keep moving and may leave the target again.
    Continue,
}

/// Motion model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MotionArg {
    /// Continuous positions sliding along walls.
    Slide,
    /// The grid world: integer cells, one of 8 king moves per step (4 with
    /// --directions 4); a robot whose destination is a wall stays where it is.
    Grid,
}

// The flags' enums mirror the core's (clap's `ValueEnum` cannot be derived on types of
// a crate without clap); each converts in exactly one place, here.

impl From<ArrivalArg> for swarmsteer_core::sim::Arrival {
    fn from(a: ArrivalArg) -> Self {
        match a {
            ArrivalArg::Absorb => Self::Absorb,
            ArrivalArg::Continue => Self::Continue,
        }
    }
}

impl From<MotionArg> for swarmsteer_core::motion::Motion {
    fn from(m: MotionArg) -> Self {
        match m {
            MotionArg::Slide => Self::Slide,
            MotionArg::Grid => Self::Grid,
        }
    }
}

impl From<PdeArg> for swarmsteer_core::Pde {
    fn from(p: PdeArg) -> Self {
        match p {
            PdeArg::Harmonic => Self::Harmonic,
            PdeArg::Biharmonic => Self::Biharmonic,
        }
    }
}

impl From<BoundaryArg> for swarmsteer_core::Boundary {
    fn from(b: BoundaryArg) -> Self {
        match b {
            BoundaryArg::Distance => Self::Distance,
            BoundaryArg::Constant => Self::Constant,
        }
    }
}

impl From<SolverArg> for swarmsteer_core::SolverKind {
    fn from(s: SolverArg) -> Self {
        match s {
            SolverArg::Multigrid => Self::Multigrid,
            SolverArg::Direct => Self::Direct,
        }
    }
}

impl ArrivalArg {
    /// The core's arrival mode.
    pub fn arrival(self) -> swarmsteer_core::sim::Arrival {
        self.into()
    }
}

impl MotionArg {
    /// The core's motion model.
    pub fn motion(self) -> swarmsteer_core::motion::Motion {
        self.into()
    }
}

/// Settings of a run that the command line may override.
#[derive(Debug, Clone, Args)]
pub struct SimOverrides {
    /// Gaussian noise σ per step, pixels [default: the scenario's].
    #[arg(long, value_name = "SIGMA", allow_hyphen_values = true, value_parser = parse::noise)]
    pub noise: Option<f64>,
    /// Seed of the noise and the policies [default: the scenario's].
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// Arrival mode [default: the scenario's, else absorb].
    #[arg(long, value_enum)]
    pub arrival: Option<ArrivalArg>,
    /// The actuator can only produce N evenly spaced directions (angles k·2π/N;
    /// 2–3600).
    #[arg(long, value_name = "N", value_parser = parse::directions)]
    pub directions: Option<usize>,
    /// Motion model [default: the scenario's, else slide].
    #[arg(long, value_enum)]
    pub motion: Option<MotionArg>,
    /// Step limit [default: the scenario's].
    #[arg(long, value_name = "N", value_parser = parse::at_least_one)]
    pub max_steps: Option<usize>,
}

/// Where and how a run's results are written.
#[derive(Debug, Clone, Args)]
pub struct RunOutput {
    /// Output folder for plan.csv, report.json, reach.png, swarm.gif (one subfolder
    /// per policy with --policy all). Without it nothing is written.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    /// Do not write swarm.gif.
    #[arg(long)]
    pub no_gif: bool,
    /// Print the report(s) as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

/// `swarmsteer run`.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Scenario file (.json interchange format or .toml).
    #[arg(value_name = "SCENARIO")]
    pub scenario: PathBuf,
    /// Policy: critical, gather, shepherd, mean-shift, lookahead, average, farthest,
    /// mte, dsp, min-sum, or all [default: the scenario's `[policy]` section, else
    /// critical (gather under grid motion)].
    #[arg(long, value_name = "NAME", value_parser = parse::policy_or_all)]
    pub policy: Option<String>,
    /// Outputs.
    #[command(flatten)]
    pub output: RunOutput,
    /// Overrides.
    #[command(flatten)]
    pub sim: SimOverrides,
    /// Trials and robot model.
    #[command(flatten)]
    pub trials: TrialArgs,
}

/// `swarmsteer replay`.
#[derive(Debug, Clone, Args)]
pub struct ReplayArgs {
    /// Scenario file.
    #[arg(value_name = "SCENARIO")]
    pub scenario: PathBuf,
    /// Plan to apply (plan.csv from `run`: step,angle_rad,ux,uy).
    #[arg(value_name = "PLAN")]
    pub plan: PathBuf,
    /// Outputs (report.json, reach.png, swarm.gif).
    #[command(flatten)]
    pub output: RunOutput,
    /// Overrides.
    #[command(flatten)]
    pub sim: SimOverrides,
    /// Trials and robot model.
    #[command(flatten)]
    pub trials: TrialArgs,
}

/// The field options shared by `field` and `control`.
#[derive(Debug, Clone, Args)]
pub struct FieldOptions {
    /// Target position in pixels, `X,Y` (x = column, y = row).
    #[arg(long, value_name = "X,Y", allow_hyphen_values = true)]
    pub target: Point,
    /// Target radius in pixels: every free pixel within it has φ = 0 (0 = one pixel).
    #[arg(
        long,
        default_value_t = 0.0,
        value_name = "R",
        allow_hyphen_values = true,
        value_parser = parse::target_radius
    )]
    pub target_radius: f64,
    /// Interior equation.
    #[arg(long, value_enum, default_value_t = PdeArg::Biharmonic)]
    pub pde: PdeArg,
    /// Boundary values.
    #[arg(long, value_enum, default_value_t = BoundaryArg::Distance)]
    pub boundary: BoundaryArg,
    /// Linear solver.
    #[arg(long, value_enum, default_value_t = SolverArg::Multigrid)]
    pub solver: SolverArg,
    /// Relative residual at which the iterative solver stops [default: 1e-9
    /// harmonic, 1e-10 biharmonic; 0 < T < 1].
    #[arg(long, value_name = "T", allow_hyphen_values = true, value_parser = parse::tolerance)]
    pub tolerance: Option<f64>,
    /// Remedy for dead ends (not in the paper): limit the angle between the field
    /// and the geodesic descent direction to DEG degrees (0–90; 45 recommended).
    #[arg(long, value_name = "DEG", allow_hyphen_values = true, value_parser = parse::geodesic_guard)]
    pub geodesic_guard: Option<f64>,
    /// How to read the map.
    #[command(flatten)]
    pub map_args: MapArgs,
}

/// `swarmsteer control`.
#[derive(Debug, Clone, Args)]
pub struct ControlArgs {
    /// The map: an image or a CSV grid.
    #[arg(long, value_name = "MAP")]
    pub map: PathBuf,
    /// The field.
    #[command(flatten)]
    pub field: FieldOptions,
    /// Policy: critical, gather, mean-shift, lookahead, shepherd, average, farthest,
    /// mte, dsp or min-sum [default: gather under grid motion, else critical].
    #[arg(long, value_name = "NAME", value_parser = parse::policy)]
    pub policy: Option<String>,
    /// Distance the robots move per step, pixels (used by the look-ahead).
    #[arg(long, default_value_t = 1.0, value_name = "PX", allow_hyphen_values = true, value_parser = parse::positive)]
    pub speed: f64,
    /// Arrival mode: absorbed robots no longer take part.
    #[arg(long, value_enum, default_value_t = ArrivalArg::Absorb)]
    pub arrival: ArrivalArg,
    /// The actuator can only produce N evenly spaced directions (2–3600).
    #[arg(long, value_name = "N", value_parser = parse::directions)]
    pub directions: Option<usize>,
    /// Motion model of the robots (what the planners predict).
    #[arg(long, value_enum, default_value_t = MotionArg::Slide)]
    pub motion: MotionArg,
    /// Seed of the policies' randomness.
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// Answer every line within B milliseconds: a policy still planning by then is
    /// answered for by the farthest robot's direction (`"source": "fallback"`); 0 waits
    /// for every decision (answers then repeat exactly).
    #[arg(long, default_value_t = 20.0, value_name = "B", value_parser = non_negative_f64)]
    pub budget_ms: f64,
    /// Longest input line accepted, MiB; a longer one is answered with an error and
    /// skipped.
    #[arg(long, default_value_t = 64, value_name = "MIB", value_parser = clap::value_parser!(u64).range(1..=4096))]
    pub max_line_mib: u64,
    /// Serve a read-only live view of the loop (the positions received, the field,
    /// the directions answered) on http://127.0.0.1:PORT/ (0: any free port; the
    /// address goes to stderr).
    #[arg(long, value_name = "PORT")]
    pub viewer: Option<u16>,
}

/// A finite number ≥ 0.
fn non_negative_f64(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && *v >= 0.0)
        .ok_or_else(|| format!("'{s}' is not a finite number ≥ 0"))
}

/// A target position `X,Y`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point(pub [f64; 2]);

impl std::str::FromStr for Point {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        if parts.len() != 2 {
            return Err(format!(
                "expected X,Y (two numbers separated by a comma), found '{s}'"
            ));
        }
        let mut p = [0.0; 2];
        for (v, t) in p.iter_mut().zip(&parts) {
            *v = t
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("'{t}' is not a finite number (in '{s}')"))?;
        }
        Ok(Point(p))
    }
}

/// Interior equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PdeArg {
    /// Δφ = 0 (Eq. 1): fast, but has dead ends at convex wall corners.
    Harmonic,
    /// Δ²φ = 0 (Eq. 2/3): smoother, no dead ends (the paper's field).
    Biharmonic,
}

/// Boundary values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BoundaryArg {
    /// φ = intrinsic distance to the target on the boundary (Eq. 5).
    Distance,
    /// φ = 1 on the boundary (Eq. 4).
    Constant,
}

/// Linear solver.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SolverArg {
    /// Multigrid-preconditioned conjugate gradients (fast, linear in pixels).
    Multigrid,
    /// Sparse Cholesky (exact reference; slow on big maps).
    Direct,
}

/// How to read the map.
#[derive(Debug, Clone, Args)]
pub struct MapArgs {
    /// Grey level (0–255) above which an image pixel is free space.
    #[arg(long, default_value_t = 128, value_name = "LEVEL")]
    pub threshold: u8,
    /// Dark pixels (CSV: 0) are free space instead of bright ones (CSV: 1).
    #[arg(long)]
    pub invert: bool,
    /// Physical size of one pixel in µm, carried into the reports.
    #[arg(long, value_name = "UM", allow_hyphen_values = true, value_parser = parse::positive)]
    pub pixel_size: Option<f64>,
}

/// `swarmsteer field`.
#[derive(Debug, Clone, Args)]
pub struct FieldArgs {
    /// The map: an image or a CSV grid.
    #[arg(value_name = "MAP")]
    pub map: PathBuf,
    /// The field.
    #[command(flatten)]
    pub field: FieldOptions,
    /// Also trace streamlines from every N-th pixel (per axis) and report the fraction
    /// that reaches the target.
    #[arg(long, value_name = "N", value_parser = parse::at_least_one)]
    pub streamlines: Option<usize>,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
    /// Print a JSON report on stdout.
    #[arg(long)]
    pub json: bool,
    /// Picture: output pixels per map pixel, 1–16 [default: automatic, 1–4].
    #[arg(long, value_name = "S", value_parser = clap::value_parser!(u32).range(1..=16))]
    pub scale: Option<u32>,
    /// Picture: number of isocurves (0–1000).
    #[arg(long, default_value_t = 24, value_name = "N", value_parser = parse::isocurves)]
    pub isocurves: usize,
    /// Which files to write, comma-separated: phi (phi.npy), distance (distance.npy),
    /// direction (direction.npy), png (field.png) [default: all four].
    #[arg(long, value_name = "LIST", value_parser = parse::field_outputs)]
    pub outputs: Option<crate::commands::field::Outputs>,
}

/// `swarmsteer demo`.
#[derive(Debug, Clone, Args)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "swarmsteer-demo", value_name = "DIR")]
    pub out: PathBuf,
    /// Overwrite existing output files.
    #[arg(long)]
    pub force: bool,
}

/// `swarmsteer bench`.
#[derive(Debug, Clone, Args)]
pub struct BenchArgs {
    /// Grid sides to measure.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "256,512,1024",
        value_name = "N,..."
    )]
    pub sizes: Vec<usize>,
    /// Swarm sizes for the per-step timings (on the 1024² map).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1000,10000,100000",
        value_name = "N,..."
    )]
    pub robots: Vec<usize>,
    /// Runs per configuration (the fastest is reported).
    #[arg(long, default_value_t = 3, value_name = "N")]
    pub repeats: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Only the Monte Carlo benchmark: --trials seeded trials of --trial-robots robots
    /// for --trial-steps steps on the built-in serpentine channel, paper-rig robots,
    /// every robot simulated every step (arrival `continue`), one shared field.
    #[arg(long)]
    pub monte_carlo: bool,
    /// Monte Carlo: trials.
    #[arg(long, default_value_t = 100, value_name = "N")]
    pub trials: usize,
    /// Monte Carlo: robots per trial.
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub trial_robots: usize,
    /// Monte Carlo: steps per trial.
    #[arg(long, default_value_t = 3000, value_name = "N")]
    pub trial_steps: usize,
    /// Instead: the gathering table. Each benchmark map of tests/data/gather/ is
    /// generated anew (same seeds), --gather-robots robots uniform over its free
    /// pixels, grid motion, 8 directions, target radius 10, arrival `continue`; every
    /// policy of --gather-policies: steps until every robot is in the target at once,
    /// the lower bound, their ratio, ms per step and the slowest step.
    #[arg(long)]
    pub gather: bool,
    /// Gathering: the maps (names as in tests/data/gather/).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "vessel-100,maze-100-c2,vessel-200,maze-200-c4",
        value_name = "LIST"
    )]
    pub gather_maps: Vec<String>,
    /// Gathering: the policies.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "gather,min-sum,mte,dsp",
        value_name = "LIST"
    )]
    pub gather_policies: Vec<String>,
    /// Gathering: robots per map.
    #[arg(long, default_value_t = 256, value_name = "N")]
    pub gather_robots: usize,
    /// Gathering: step limit of a run [default: 100000 with grid motion, where the
    /// reference algorithms need up to about 32,000 steps; 3000 with slide].
    #[arg(long, value_name = "N")]
    pub gather_steps: Option<usize>,
    /// Gathering: the motion model (grid: 8 directions, arrival `continue`; slide:
    /// arrival `absorb`).
    #[arg(long, value_enum, default_value_t = MotionArg::Grid)]
    pub gather_motion: MotionArg,
    /// Gathering: where the robots start.
    #[arg(long, value_enum, default_value_t = RobotsArg::Uniform)]
    pub gather_start: RobotsArg,
    /// Gathering: noise σ, px per step (slide motion only).
    #[arg(long, default_value_t = 0.0, value_name = "SIGMA")]
    pub gather_noise: f64,
    /// Instead: the lower bounds of the gathering table. On each map of
    /// --gather-maps, --gather-robots robots uniform over it (as in --gather), grid
    /// motion with 8 directions: the lower bound, the pair bound (maps of up to about
    /// 32,000 free pixels) and the subset bound, the exact steps for the
    /// --bound-subset robots hardest to gather together, found by A* (a proven lower
    /// bound, marked ≥, when --bound-budget states are expanded first).
    #[arg(long)]
    pub gather_bounds: bool,
    /// Bounds: robots in the subset (2–7).
    #[arg(long, default_value_t = 3, value_name = "K")]
    pub bound_subset: usize,
    /// Bounds: states the subset's search may expand (about 100 bytes of memory each).
    #[arg(long, default_value_t = 30_000_000, value_name = "N")]
    pub bound_budget: usize,
    /// Instead: the closed loop's answer times. On each map of --gather-maps,
    /// --control-robots robots uniform over it are steered for --control-steps
    /// observations by `critical` (slide motion) and `gather` (grid motion) under the
    /// time budget --control-budget-ms; median, 99th percentile and slowest answer.
    #[arg(long)]
    pub control: bool,
    /// Closed loop: robots.
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub control_robots: usize,
    /// Closed loop: observations answered.
    #[arg(long, default_value_t = 1000, value_name = "N")]
    pub control_steps: usize,
    /// Closed loop: the time budget, ms (0: wait for every decision).
    #[arg(long, default_value_t = 20.0, value_name = "B")]
    pub control_budget_ms: f64,
}

/// Value parsers: a flag's value is checked when the command line is read (exit
/// status 2, before any work), by the same checks the library applies to the
/// parameter it sets.
pub mod parse {
    use swarmsteer_core::sim::SimParams;
    use swarmsteer_core::steer::PolicySpec;
    use swarmsteer_core::{CoreError, FieldParams};

    fn number(s: &str) -> Result<f64, String> {
        s.trim()
            .parse::<f64>()
            .map_err(|_| format!("'{s}' is not a number"))
    }

    fn checked<T>(v: T, check: Result<(), CoreError>) -> Result<T, String> {
        check.map(|()| v).map_err(|e| e.to_string())
    }

    /// A finite number > 0.
    pub fn positive(s: &str) -> Result<f64, String> {
        let v = number(s)?;
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(format!("must be a finite number > 0, found {s}"))
        }
    }

    /// A memory limit in GB.
    pub fn memory_gb(s: &str) -> Result<f64, String> {
        positive(s)
    }

    /// A whole number ≥ 1.
    pub fn at_least_one(s: &str) -> Result<usize, String> {
        match s.trim().parse::<usize>() {
            Ok(0) => Err("must be at least 1, found 0".into()),
            Ok(n) => Ok(n),
            Err(_) => Err(format!("'{s}' is not a whole number ≥ 1")),
        }
    }

    /// Isocurves in the field picture, at most [`MAX_ISOCURVES`].
    pub fn isocurves(s: &str) -> Result<usize, String> {
        let n: usize = s
            .trim()
            .parse()
            .map_err(|_| format!("'{s}' is not a whole number"))?;
        if n > MAX_ISOCURVES {
            return Err(format!("at most {MAX_ISOCURVES} isocurves, found {n}"));
        }
        Ok(n)
    }

    /// A list of field outputs (`phi,distance,direction,png`, any subset, no repeats).
    pub fn field_outputs(s: &str) -> Result<crate::commands::field::Outputs, String> {
        crate::commands::field::Outputs::parse(s)
    }

    /// The most isocurves a field picture draws (each costs a pass over the map).
    pub const MAX_ISOCURVES: usize = 1000;

    /// A target radius: finite, ≥ 0.
    pub fn target_radius(s: &str) -> Result<f64, String> {
        let v = number(s)?;
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(format!("must be a finite number ≥ 0, found {s}"))
        }
    }

    /// A solver tolerance, as [`FieldParams::validate`] accepts it.
    pub fn tolerance(s: &str) -> Result<f64, String> {
        let t = number(s)?;
        let p = FieldParams {
            tolerance: Some(t),
            ..FieldParams::default()
        };
        checked(t, p.validate())
    }

    /// A geodesic guard angle, as [`FieldParams::validate`] accepts it.
    pub fn geodesic_guard(s: &str) -> Result<f64, String> {
        let g = number(s)?;
        let p = FieldParams {
            geodesic_guard_deg: Some(g),
            ..FieldParams::default()
        };
        checked(g, p.validate())
    }

    /// A noise σ, as [`SimParams::validate`] accepts it.
    pub fn noise(s: &str) -> Result<f64, String> {
        let n = number(s)?;
        let p = SimParams {
            noise: n,
            ..SimParams::default()
        };
        checked(n, p.validate())
    }

    /// A number of actuator directions, as [`SimParams::validate`] accepts it.
    pub fn directions(s: &str) -> Result<usize, String> {
        let n: usize = s
            .trim()
            .parse()
            .map_err(|_| format!("'{s}' is not a whole number"))?;
        let p = SimParams {
            directions: Some(n),
            ..SimParams::default()
        };
        checked(n, p.validate())
    }

    /// A policy name.
    pub fn policy(s: &str) -> Result<String, String> {
        PolicySpec::from_name(s)
            .map(|_| s.to_string())
            .map_err(|e| e.to_string())
    }

    /// A policy name, or `all`.
    pub fn policy_or_all(s: &str) -> Result<String, String> {
        if s == "all" {
            return Ok(s.to_string());
        }
        PolicySpec::from_name(s)
            .map(|_| s.to_string())
            .map_err(|e| format!("{e}, or all"))
    }

    /// A robot-model preset name.
    pub fn preset(s: &str) -> Result<String, String> {
        swarmsteer_core::sim::Preset::named(s)
            .map(|_| s.to_string())
            .map_err(|e| e.to_string())
    }
}
