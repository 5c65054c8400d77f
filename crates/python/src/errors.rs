//! Library errors as Python exceptions, with the library's messages.
//!
//! Files that cannot be read or written raise `OSError` (`FileNotFoundError`,
//! `IsADirectoryError`, `PermissionError` where the cause says so); bad input of any
//! other kind raises `ValueError`; a solve that fails raises `RuntimeError`.

use pyo3::PyErr;
use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError, PyRuntimeError,
    PyValueError,
};
use swarmsteer_core::CoreError;
use swarmsteer_io::IoError;

/// A core error as a Python exception.
pub fn core(e: CoreError) -> PyErr {
    match e {
        CoreError::SolverFailed { .. } => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// A core error about a map as a Python exception whose message names the map.
pub fn core_on(map: &str, e: CoreError) -> PyErr {
    let msg = format!("map '{map}': {e}");
    match e {
        CoreError::SolverFailed { .. } => PyRuntimeError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

/// An I/O error as a Python exception.
pub fn io(e: IoError) -> PyErr {
    let msg = e.to_string();
    match &e {
        IoError::Read { source, .. } | IoError::Write { source, .. } => match source.kind() {
            std::io::ErrorKind::NotFound => PyFileNotFoundError::new_err(msg),
            std::io::ErrorKind::PermissionDenied => PyPermissionError::new_err(msg),
            _ => PyOSError::new_err(msg),
        },
        IoError::IsFolder { .. } => PyIsADirectoryError::new_err(msg),
        IoError::ScenarioMapMissing { .. } => PyFileNotFoundError::new_err(msg),
        IoError::Encode { .. } => PyOSError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

/// A `ValueError` with `msg`.
pub fn value(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}
