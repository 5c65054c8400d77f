//! Writing a file whole or not at all.
//!
//! [`write_atomic`] writes into a temporary file in the destination's folder and
//! renames it into place once everything is written, so a failure (disk full, a file
//! size limit, an encoder error) never leaves a truncated file under the final name,
//! and a reader never sees a half-written one. Every error names the destination.
//! The data is not forced to the disk (`fsync`): like `numpy.save` or an image
//! editor, the file is left to the operating system's write-back, which costs a
//! program nothing; only a crash of the whole machine within seconds of the write
//! could lose it.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::IoError;

/// Write `path` by calling `write` on a buffered temporary file next to it, then
/// rename the temporary file to `path` (replacing an existing file).
///
/// # Errors
/// [`IoError::Write`] naming `path` when `path` is a folder, the temporary file cannot
/// be created or written, `write` fails, or the rename fails; the temporary file is
/// removed in every case.
///
/// # Example
/// ```
/// use std::io::Write;
/// let dir = tempfile::tempdir().unwrap();
/// let path = dir.path().join("hello.txt");
/// swarmsteer_io::write_atomic(&path, |w| writeln!(w, "hello")).unwrap();
/// assert_eq!(std::fs::read_to_string(&path).unwrap(), "hello\n");
/// // A failing writer leaves nothing behind, not even the temporary file.
/// let other = dir.path().join("other.txt");
/// let e = swarmsteer_io::write_atomic(&other, |_| Err(std::io::Error::other("full"))).unwrap_err();
/// assert!(e.to_string().contains("other.txt"), "{e}");
/// assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
/// ```
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<(), IoError> {
    let err = |source| IoError::Write {
        path: path.to_path_buf(),
        source,
    };
    if path.is_dir() {
        return Err(err(std::io::Error::other("it is a folder, not a file")));
    }
    let (tmp, file) = create_temporary(path).map_err(err)?;
    let result = (|| {
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        drop(w.into_inner().map_err(|e| e.into_error())?);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(err)
}

/// A new file `.NAME.PID-N.tmp` beside `path`.
fn create_temporary(path: &Path) -> std::io::Result<(PathBuf, File)> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .ok_or_else(|| std::io::Error::other("not a file name"))?
        .to_string_lossy();
    let pid = std::process::id();
    for n in 0..1000 {
        let tmp = dir.join(format!(".{name}.{pid}-{n}.tmp"));
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => return Ok((tmp, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("cannot find a free temporary name"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_an_existing_file_whole() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        std::fs::write(&p, "old contents that are longer").unwrap();
        write_atomic(&p, |w| w.write_all(b"new")).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
    }

    #[test]
    fn a_failed_write_keeps_the_old_file_and_names_the_new_one() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("plan.csv");
        std::fs::write(&p, "precious").unwrap();
        let e = write_atomic(&p, |w| {
            w.write_all(b"half a pl")?;
            Err(std::io::Error::other("no space left on device"))
        })
        .unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("plan.csv") && msg.contains("no space"),
            "{msg}"
        );
        assert_eq!(std::fs::read(&p).unwrap(), b"precious");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_folder_is_not_overwritten() {
        let dir = tempfile::tempdir().unwrap();
        let e = write_atomic(dir.path(), |w| w.write_all(b"x")).unwrap_err();
        assert!(e.to_string().contains("folder"), "{e}");
    }
}
