//! Output folders that never overwrite what is there without `--force`, the memory
//! limit, and lines on stdout that end the program quietly when stdout is closed.

use std::fmt;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{Context, Result, bail};

/// A folder that outputs are written into.
#[derive(Debug, Clone)]
pub struct OutputDir {
    path: PathBuf,
}

impl OutputDir {
    /// Check that `path` is a folder or can be one and that none of `files` exists in
    /// it (unless `force`). Nothing is created: [`OutputDir::create`] makes the folder
    /// when there is something to write.
    ///
    /// # Errors
    /// When the path is a file, or the folder holds one of `files` (or holds it as a
    /// folder, which even `--force` cannot replace).
    pub fn prepare(path: &Path, files: &[&str], force: bool) -> Result<Self> {
        if path.exists() && !path.is_dir() {
            bail!(
                "the output path '{}' exists and is not a folder",
                path.display()
            );
        }
        let folders: Vec<String> = files
            .iter()
            .map(|f| path.join(f))
            .filter(|p| p.is_dir())
            .map(|p| p.display().to_string())
            .collect();
        if !folders.is_empty() {
            bail!(
                "cannot write {}: a folder of that name is in the way",
                folders.join(", ")
            );
        }
        if !force {
            let existing: Vec<String> = files
                .iter()
                .map(|f| path.join(f))
                .filter(|p| p.exists())
                .map(|p| p.display().to_string())
                .collect();
            if !existing.is_empty() {
                bail!(
                    "refusing to overwrite existing output: {} (pass --force to overwrite, or choose another --out)",
                    existing.join(", ")
                );
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
        })
    }

    /// Create the folder (and its parents) if it is missing.
    ///
    /// # Errors
    /// When it cannot be created.
    pub fn create(&self) -> Result<()> {
        std::fs::create_dir_all(&self.path)
            .with_context(|| format!("cannot create the output folder '{}'", self.path.display()))
    }

    /// Path of `file` inside the folder.
    pub fn file(&self, file: &str) -> PathBuf {
        self.path.join(file)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Write one line on stdout. A closed stdout (`| head`) gives an error of kind
/// [`std::io::ErrorKind::BrokenPipe`], which `main` turns into a quiet exit.
///
/// # Errors
/// When stdout cannot be written.
pub fn stdout_line(args: fmt::Arguments<'_>) -> std::io::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_fmt(args)?;
    out.write_all(b"\n")?;
    out.flush()
}

/// Whether `e` comes from writing to a closed pipe.
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

static MEMORY_LIMIT: OnceLock<u64> = OnceLock::new();

/// Set the memory limit, bytes (once, from `--max-memory`).
pub fn set_memory_limit(bytes: u64) {
    let _ = MEMORY_LIMIT.set(bytes);
}

/// The memory limit, bytes.
pub fn memory_limit() -> u64 {
    *MEMORY_LIMIT
        .get()
        .unwrap_or(&swarmsteer_core::error::DEFAULT_MEMORY_LIMIT)
}

/// Refuse `what` when its estimated `bytes` exceed the memory limit; the message says
/// how to lift it.
///
/// # Errors
/// When the estimate is above the limit.
pub fn check_memory(what: impl FnOnce() -> String, bytes: u64) -> Result<()> {
    swarmsteer_core::error::check_memory(what, bytes, memory_limit())
        .map_err(|e| anyhow::anyhow!("{e}; pass --max-memory GB to raise the limit"))
}

/// A library error as the command line reports it: a request above the memory limit
/// says how to lift it.
pub fn lib_error(e: swarmsteer_io::IoError) -> anyhow::Error {
    if matches!(e, swarmsteer_io::IoError::TooLarge(_)) {
        anyhow::anyhow!("{e}; pass --max-memory GB to raise the limit")
    } else {
        e.into()
    }
}

/// A command line that is malformed in a way its flags alone do not show (e.g. two
/// flags that exclude each other): exit status 2.
#[derive(Debug)]
pub struct UsageError(pub String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}
