//! The single error type of this crate.

use std::path::PathBuf;

/// Everything that can go wrong while loading maps, writing arrays or rendering.
///
/// Every message names the file involved (and, for CSV maps, the line and column),
/// so it can be shown to a user as is.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// The file could not be opened or read (missing, permission denied, ...).
    #[error("cannot read {what} '{}': {source}", path.display())]
    Read {
        /// What kind of file it was meant to be ("map", "NPY file", ...).
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// A folder was given where a file was expected.
    #[error("{what} '{}' is a folder, not a file", path.display())]
    IsFolder {
        /// What kind of file it was meant to be ("map", "scenario", ...).
        what: &'static str,
        /// The folder.
        path: PathBuf,
    },

    /// A plan file (`step,angle_rad,ux,uy`) is malformed.
    #[error("plan '{}'{}: {reason}", path.display(), line.map_or(String::new(), |l| format!(" line {l}")))]
    Plan {
        /// The plan file.
        path: PathBuf,
        /// 1-based line of the error, if it concerns one line.
        line: Option<usize>,
        /// What is wrong.
        reason: String,
    },

    /// The file exists but is not an image in a supported format (PNG, BMP, PGM/PPM, TIFF)
    /// or a CSV map.
    #[error(
        "cannot read map '{}': not a PNG, BMP, PGM/PPM or TIFF image (CSV maps need the extension .csv)",
        path.display()
    )]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },

    /// The image decoder failed.
    #[error("cannot read map '{}': {source}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's error.
        #[source]
        source: image::ImageError,
    },

    /// The image (or CSV) has no pixels.
    #[error("map '{name}' is empty ({width}×{height} pixels)")]
    EmptyMap {
        /// The file or source name.
        name: String,
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },

    /// A CSV cell is not `0` or `1`.
    #[error("CSV map '{name}' line {line}, column {column}: expected 0 or 1, found '{found}'")]
    CsvCell {
        /// The file or source name.
        name: String,
        /// 1-based line number in the text.
        line: usize,
        /// 1-based character column where the cell starts.
        column: usize,
        /// The offending cell text.
        found: String,
    },

    /// A CSV row has a different number of cells than the first row.
    #[error(
        "CSV map '{name}' line {line}: row has {found} cells but the first row (line {first_line}) has {expected}"
    )]
    CsvRagged {
        /// The file or source name.
        name: String,
        /// 1-based line number of the offending row.
        line: usize,
        /// Number of cells in the offending row.
        found: usize,
        /// Number of cells in the first row.
        expected: usize,
        /// 1-based line number of the first row.
        first_line: usize,
    },

    /// A CSV map contains no rows (only blank lines and comments).
    #[error("CSV map '{name}' contains no rows")]
    CsvEmpty {
        /// The file or source name.
        name: String,
    },

    /// A file could not be created or written.
    #[error("cannot write '{}': {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// A PNG could not be encoded or written.
    #[error("cannot write image '{}': {source}", path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// The encoder's error.
        #[source]
        source: image::ImageError,
    },

    /// The shape given to [`write_npy_f64`](crate::write_npy_f64) does not match the data.
    #[error(
        "cannot write '{}': shape {shape:?} holds {expected} values but {found} were given",
        path.display()
    )]
    NpyShape {
        /// The file.
        path: PathBuf,
        /// The requested shape.
        shape: Vec<usize>,
        /// Product of the shape.
        expected: usize,
        /// Length of the data.
        found: usize,
    },

    /// A `.npy` file is malformed or uses an unsupported layout.
    #[error("NPY file '{}': {reason}", path.display())]
    NpyFormat {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },

    /// The input of a swarm frame picture is inconsistent.
    #[error("cannot draw swarm frames: {reason}")]
    Frame {
        /// What is wrong.
        reason: String,
    },

    /// The input of [`render_field`](crate::render_field) is inconsistent.
    #[error("cannot render field: {reason}")]
    Render {
        /// What is wrong.
        reason: String,
    },

    /// The input of [`write_swarm_gif`](crate::write_swarm_gif) is inconsistent.
    #[error("cannot write animation '{}': {reason}", path.display())]
    Animation {
        /// The GIF file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },

    /// The input of [`render_reach_plot`](crate::render_reach_plot) is inconsistent.
    #[error("cannot draw plot: {reason}")]
    Plot {
        /// What is wrong.
        reason: String,
    },

    /// A scenario file's extension is neither `.json` nor `.toml`.
    #[error(
        "cannot read scenario '{}': unsupported extension (accepted: .json, .toml)",
        path.display()
    )]
    ScenarioExtension {
        /// The file.
        path: PathBuf,
    },

    /// A scenario file is not valid JSON or TOML.
    #[error("scenario '{}' line {line}, column {column}: {format} syntax error: {message}", path.display())]
    ScenarioSyntax {
        /// The scenario file.
        path: PathBuf,
        /// `"JSON"` or `"TOML"`.
        format: &'static str,
        /// 1-based line of the error.
        line: usize,
        /// 1-based character column of the error.
        column: usize,
        /// The parser's message.
        message: String,
    },

    /// A scenario key is missing, unknown, of the wrong type or out of range.
    ///
    /// `key` is a dotted path with 0-based indices, e.g. `speed`, `spawn.count` or
    /// `spawn.points[3]` (robot 3).
    #[error("scenario '{}': key '{key}': {reason}", path.display())]
    ScenarioKey {
        /// The scenario file.
        path: PathBuf,
        /// The offending key.
        key: String,
        /// What is wrong.
        reason: String,
    },

    /// A coil configuration (TOML) is malformed or has an unknown or mistyped key.
    #[error("coil configuration '{}': {reason}", path.display())]
    CoilConfig {
        /// The configuration file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },

    /// The core refused an input or a computation failed; `context` says which input.
    #[error("{context}: {source}")]
    Core {
        /// The file, key or stage involved.
        context: String,
        /// The core's error.
        #[source]
        source: swarmsteer_core::CoreError,
    },

    /// A request needs more memory than the limit allows (the core's
    /// [`CoreError::TooLarge`](swarmsteer_core::CoreError::TooLarge), with the
    /// estimate and the limit).
    #[error(transparent)]
    TooLarge(swarmsteer_core::CoreError),

    /// The map named by a scenario does not exist (or is not a file).
    #[error(
        "scenario '{}': map file '{}' not found",
        path.display(),
        map.display()
    )]
    ScenarioMapMissing {
        /// The scenario file.
        path: PathBuf,
        /// The map path, resolved against the scenario file's folder.
        map: PathBuf,
    },
}
