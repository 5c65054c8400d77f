//! Input and output for swarmsteer: scenarios, maps, plans, arrays and pictures. It sits
//! above `swarmsteer-core` (whose parameter structs are a scenario's sections) and below
//! every front end (the `swarmsteer` binary, a Python module, a server).
//!
//! * [`load_map`] / [`parse_csv_map`] turn a PNG, BMP, PGM/PPM or TIFF image, or a CSV of
//!   `0`/`1`, into a [`MapImage`] of free/obstacle cells.
//! * [`write_npy_f64`] / [`read_npy_f64`] store `f64` arrays as NumPy `.npy` files.
//! * [`render_field`] draws a governing field (colormap of φ, isocurves, direction
//!   arrows, target, colour bar) into an [`image::RgbImage`]; [`save_png`] writes it.
//! * [`scenario::load`] / [`scenario::parse`] read a scenario file (JSON interchange
//!   format or TOML) into a checked [`Scenario`] of core parameter structs, and
//!   [`scenario::prepare`] loads its map, solves the field and places the robots; the
//!   formats are documented in [`scenario`].
//!
//! * [`read_plan`] / [`write_plan`] read and write plans (`plan.csv`), [`write_coils`]
//!   the coil file; [`write_atomic`] writes any file whole or not at all.
//!
//! * [`report::run`] and [`report::trials`] simulate a prepared scenario once or as a
//!   seeded Monte Carlo series and give the reports (`report.json`, `trials.json`)
//!   every front end prints.
//!
//! All fallible functions return [`IoError`], whose messages name the file involved.
//!
//! ```
//! use swarmsteer_io::{LoadOptions, parse_csv_map};
//!
//! let map = parse_csv_map("# a 3×2 map\n1,1,0\n1,0,0\n", "demo.csv", &LoadOptions::default())?;
//! assert_eq!((map.width, map.height), (3, 2));
//! assert_eq!(map.free, [true, true, false, true, false, false]);
//!
//! let err = parse_csv_map("1,1\n1,2\n", "bad.csv", &LoadOptions::default()).unwrap_err();
//! assert_eq!(err.to_string(), "CSV map 'bad.csv' line 2, column 3: expected 0 or 1, found '2'");
//! # Ok::<(), swarmsteer_io::IoError>(())
//! ```

mod atomic;
mod error;
mod map;
mod npy;
pub mod plan;
mod render;
pub mod report;
pub mod scenario;

pub use atomic::write_atomic;
pub use error::IoError;
/// The image types of the rendering API (`RgbImage`), re-exported so callers need no
/// direct dependency on `image`.
pub use image::RgbImage;
pub use map::{LoadOptions, MapImage, load_map, map_size, parse_csv_map, save_map_png};
pub use npy::{read_npy_f64, write_npy_f64, write_npy_f64_rows};
pub use plan::{
    COILS_HEADER, CoilRow, PLAN_HEADER, check_plan, parse_plan, read_plan, write_coils, write_plan,
};
pub use render::{
    ACTIVE_COLOUR, ARRIVED_COLOUR, AnimationOptions, BACKGROUND_COLOURS, COLORBAR_WIDTH, FieldView,
    LEFT_COLOUR, OBSTACLE_COLOUR, ROBOT_OUTLINE_COLOUR, RenderOptions, RobotMark, SERIES_COLOURS,
    STUCK_COLOUR, Segment, Series, SwarmFrame, SwarmPainter, UNREACHABLE_COLOUR, colormap,
    field_picture, font, isocurve_segments, isocurves_at_levels, render_field, render_reach_plot,
    save_png, write_swarm_gif,
};
pub use scenario::check_map_memory;
pub use scenario::{
    Format as ScenarioFormat, OutputOptions, Prepared, RobotSource, Scenario, ScenarioFile, Spawn,
    load as load_scenario, parse as parse_scenario,
};
