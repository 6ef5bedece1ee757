//! Rust errors → Python exceptions, one rule for every binding.
//!
//! - An error whose chain holds an [`std::io::Error`] (a file that cannot be read or written) becomes an
//!   `OSError` subclass chosen by its kind (`FileNotFoundError`, `PermissionError`, `OSError`);
//! - every other library error (bad values, shapes, file contents, parameters) becomes a `ValueError`;
//! - wrong Python types and dtypes are `TypeError`s, raised where the argument is read ([`crate::arrays`]).
//!
//! The message is the error with its whole chain of causes, each once (as the CLI prints it), so a file error
//! names the file, line and column exactly as `kinseg` does.

use std::error::Error;
use std::io::ErrorKind;

use pyo3::exceptions::{
    PyFileNotFoundError, PyOSError, PyPermissionError, PyRuntimeError, PyValueError,
};
use pyo3::PyErr;

/// The message of `e` followed by each cause that it does not already spell out.
pub fn chain_message(e: &(dyn Error + 'static)) -> String {
    let mut message = e.to_string();
    let mut source = e.source();
    while let Some(cause) = source {
        let text = cause.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        source = cause.source();
    }
    message
}

/// Which exception an error becomes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Value,
    NotFound,
    Permission,
    Os,
}

fn kind_of(e: &(dyn Error + 'static)) -> Kind {
    let mut cause: Option<&(dyn Error + 'static)> = Some(e);
    while let Some(c) = cause {
        if let Some(io) = c.downcast_ref::<std::io::Error>() {
            return match io.kind() {
                ErrorKind::NotFound => Kind::NotFound,
                ErrorKind::PermissionDenied => Kind::Permission,
                _ => Kind::Os,
            };
        }
        cause = c.source();
    }
    Kind::Value
}

fn raise(kind: Kind, message: String) -> PyErr {
    match kind {
        Kind::Value => PyValueError::new_err(message),
        Kind::NotFound => PyFileNotFoundError::new_err(message),
        Kind::Permission => PyPermissionError::new_err(message),
        Kind::Os => PyOSError::new_err(message),
    }
}

/// The Python exception for a library error (see the module docs).
pub fn to_py_err(e: &(dyn Error + 'static)) -> PyErr {
    raise(kind_of(e), chain_message(e))
}

/// `?`-friendly conversion of library results.
pub trait PyResultExt<T> {
    /// The result with its error as a Python exception.
    fn py(self) -> pyo3::PyResult<T>;
    /// The same, the message prefixed with `what: ` (the argument the error is about).
    fn py_for(self, what: &str) -> pyo3::PyResult<T>;
}

impl<T, E: Error + 'static> PyResultExt<T> for Result<T, E> {
    fn py(self) -> pyo3::PyResult<T> {
        self.map_err(|e| to_py_err(&e))
    }

    fn py_for(self, what: &str) -> pyo3::PyResult<T> {
        self.map_err(|e| raise(kind_of(&e), format!("{what}: {}", chain_message(&e))))
    }
}

/// A `ValueError` with `message`.
pub fn value_error(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// A `RuntimeError` for a failure of the machinery itself (a worker pool that cannot start).
pub fn runtime_error(message: impl Into<String>) -> PyErr {
    PyRuntimeError::new_err(message.into())
}
