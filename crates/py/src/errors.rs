//! Rust errors as Python exceptions of the fitting type, with the same message,
//! and Rust work run with the GIL released and panics caught.

use std::panic::{AssertUnwindSafe, catch_unwind};

use glance_core::setup::SetupError;
use pyo3::exceptions::{
    PyFileNotFoundError, PyIsADirectoryError, PyOSError, PyPermissionError, PyRuntimeError,
    PyValueError,
};
use pyo3::prelude::*;

/// An I/O error as the matching `OSError` subclass, with `message`.
pub fn io_error(kind: std::io::ErrorKind, message: String) -> PyErr {
    use std::io::ErrorKind;
    match kind {
        ErrorKind::NotFound => PyFileNotFoundError::new_err(message),
        ErrorKind::PermissionDenied => PyPermissionError::new_err(message),
        ErrorKind::IsADirectory => PyIsADirectoryError::new_err(message),
        // Too large, not UTF-8: the file is there but its contents are wrong.
        ErrorKind::InvalidData => PyValueError::new_err(message),
        _ => PyOSError::new_err(message),
    }
}

/// A run that cannot be set up: a file that cannot be read is an `OSError`
/// (`FileNotFoundError` when missing); a bad value, map or rules file a `ValueError`.
pub fn setup_error(e: SetupError) -> PyErr {
    let message = e.to_string();
    match &e {
        SetupError::MapFile(_, io) | SetupError::RulesFile(_, io) => io_error(io.kind(), message),
        SetupError::Config(_)
        | SetupError::Map(_)
        | SetupError::Rules(_)
        | SetupError::Vision(_)
        | SetupError::Learner(_) => PyValueError::new_err(message),
    }
}

/// Run `work` with the GIL released; a panic becomes a `RuntimeError` instead
/// of taking the interpreter down.
pub fn detached<T, F>(py: Python<'_>, work: F) -> PyResult<T>
where
    T: Send,
    F: FnOnce() -> PyResult<T> + Send,
{
    py.detach(|| catch_unwind(AssertUnwindSafe(work)))
        .unwrap_or_else(|panic| Err(panic_error(panic)))
}

/// A caught panic as a `RuntimeError` naming it as a bug.
pub fn panic_error(panic: Box<dyn std::any::Any + Send>) -> PyErr {
    let what = panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    PyRuntimeError::new_err(format!(
        "internal error in glance (a bug; please report it): {what}"
    ))
}

/// Panic inside Rust on purpose, to show that it surfaces as a `RuntimeError`
/// (the package's tests call it).
#[pyfunction]
pub fn _panic_for_tests(py: Python<'_>) -> PyResult<()> {
    detached(py, || -> PyResult<()> {
        panic!("a deliberate panic from glance_rl._core._panic_for_tests")
    })
}
