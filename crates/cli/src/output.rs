//! Output folders that never overwrite what is there without `--force`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

/// A folder that outputs are written into.
#[derive(Debug, Clone)]
pub struct OutputDir {
    path: PathBuf,
}

impl OutputDir {
    /// Create `path` if needed and check that none of `files` exists in it (unless
    /// `force`).
    ///
    /// # Errors
    /// When the folder cannot be created, is a file, or holds one of `files`.
    pub fn prepare(path: &Path, files: &[&str], force: bool) -> Result<Self> {
        if path.exists() && !path.is_dir() {
            bail!(
                "the output path '{}' exists and is not a folder",
                path.display()
            );
        }
        std::fs::create_dir_all(path)
            .with_context(|| format!("cannot create the output folder '{}'", path.display()))?;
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

    /// Path of `file` inside the folder.
    pub fn file(&self, file: &str) -> PathBuf {
        self.path.join(file)
    }

    /// The folder.
    pub fn path(&self) -> &Path {
        &self.path
    }
}
