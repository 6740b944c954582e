//! The exceptions of dqmr, and the one mapping of the core's [`dqmr::Error`] to them.
//!
//! ```text
//! ValueError
//! └── DqmrError            anything dqmr refuses or cannot do
//!     ├── ScenarioError    a bad scenario, vehicle, path or argument value (the field named)
//!     ├── InfeasibleError  a valid request the vehicle cannot serve (not fully actuated,
//!     │                    cannot hover, no TOPP profile, attitude at the singularity)
//!     └── DivergedError    a computation that left the finite numbers (a diverged step)
//! ```
//!
//! Every one is a `ValueError`, as every error of the bindings was before they existed, so that
//! `except ValueError` still catches them. A file that cannot be read is an `OSError`:
//! `FileNotFoundError`, `PermissionError` (see [`io_error`]). A flight that diverges or crashes
//! raises nothing: it stops with the reason in the flight's `error`, the log kept.

use pyo3::create_exception;
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyPermissionError, PyValueError};
use pyo3::prelude::*;

create_exception!(dqmr, DqmrError, PyValueError, "Base class of dqmr's errors (a ValueError): the message names what was wrong and what was expected.");
create_exception!(dqmr, ScenarioError, DqmrError, "A bad scenario, vehicle, path or argument value: the message names the field, the value and what was expected.");
create_exception!(
    dqmr,
    InfeasibleError,
    DqmrError,
    "A valid request the vehicle cannot serve: it is not fully actuated, cannot hover or produce the wrench, no TOPP profile exists, or the attitude is at the feedback linearization's singularity."
);
create_exception!(
    dqmr,
    DivergedError,
    DqmrError,
    "A computation that left the finite numbers: a controller's step that diverged. A flight that diverges raises nothing: its `error` says why it stopped."
);

/// The Python exception of a core error, with the core's message (which names the field).
pub(crate) fn core_error(e: dqmr::Error) -> PyErr {
    use dqmr::Error;
    let message = e.to_string();
    match e {
        // The user's value: a field out of its domain, a file or text that does not parse.
        Error::InvalidField { .. } | Error::Parse(_) => ScenarioError::new_err(message),
        // A valid request the vehicle cannot serve. Singular is the linearization refused at a
        // requested attitude; inside a flight the loop reports it as Diverged instead.
        Error::NotFullyActuated { .. } | Error::Infeasible(_) | Error::Singular { .. } => InfeasibleError::new_err(message),
        // Numbers that stopped being finite. The bindings refuse non-finite arguments before the
        // core sees them, so NotFinite is a computed value: a step that diverged.
        Error::Diverged { .. } | Error::Crashed { .. } | Error::NotFinite(_) => DivergedError::new_err(message),
    }
}

/// The Python exception of a file that could not be read: `FileNotFoundError`,
/// `PermissionError`, `ScenarioError` for a file that is not UTF-8 text, else `OSError`; the
/// path in the message and in the exception's `filename`.
pub(crate) fn io_error(path: &std::path::Path, e: std::io::Error) -> PyErr {
    use std::io::ErrorKind;
    let file = path.display().to_string();
    if e.kind() == ErrorKind::InvalidData {
        return ScenarioError::new_err(format!("{file}: not UTF-8 text ({e})"));
    }
    // (errno, strerror, filename), as Python's own open() raises them: "[Errno 2] No such file
    // or directory: 'x.toml'".
    let Some(errno) = e.raw_os_error() else {
        return PyOSError::new_err(format!("{file}: {e}"));
    };
    let text = e.to_string();
    let strerror = text.strip_suffix(&format!(" (os error {errno})")).unwrap_or(&text).to_string();
    let args = (errno, strerror, file);
    match e.kind() {
        ErrorKind::NotFound => PyFileNotFoundError::new_err(args),
        ErrorKind::PermissionDenied => PyPermissionError::new_err(args),
        // OSError picks its subclass from the errno (IsADirectoryError, ...).
        _ => PyOSError::new_err(args),
    }
}

/// Adds the exception classes to the module.
pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("DqmrError", py.get_type::<DqmrError>())?;
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("InfeasibleError", py.get_type::<InfeasibleError>())?;
    m.add("DivergedError", py.get_type::<DivergedError>())?;
    Ok(())
}
