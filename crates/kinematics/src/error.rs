//! The one error type of the kinematics crate. Every variant names where the bad value came from (a file with
//! line and column, or a command-line option), the value and what was expected.

use std::path::PathBuf;

/// Errors of kinematic models, rigs and recording readers.
#[derive(Debug, thiserror::Error)]
pub enum KinematicsError {
    /// A file could not be opened or read.
    #[error("{}: cannot read", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file's content is malformed at a known place.
    #[error("{location}: {message}")]
    Parse {
        /// `file:line:column`, `file:line` or `file`.
        location: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A joint vector has the wrong number of values.
    #[error("{location}: expected {expected} joint values for the {arm}, got {got}")]
    JointCount {
        /// Where the vector came from.
        location: String,
        /// The arm (PSM, ECM or a chain's name).
        arm: String,
        /// The accepted counts, in words (e.g. "6 or 7").
        expected: String,
        /// The count found.
        got: usize,
    },
    /// A joint value is NaN or infinite.
    #[error("{location}: joint {index} ({name}) is {value}, expected a finite number")]
    NotFinite {
        /// Where the value came from.
        location: String,
        /// 1-based joint index.
        index: usize,
        /// Joint name.
        name: String,
        /// The value.
        value: f64,
    },
    /// A joint value lies outside the joint's limits.
    #[error(
        "{location}: joint {index} ({name}) = {value} {unit} is outside its limits [{lower}, {upper}] {unit} \
         (pass --allow-out-of-limits to accept it)"
    )]
    OutOfLimits {
        /// Where the value came from.
        location: String,
        /// 1-based joint index.
        index: usize,
        /// Joint name.
        name: String,
        /// The value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
        /// `rad` or `m`.
        unit: &'static str,
    },
    /// A matrix file's shape does not tell joints from time steps.
    #[error("{location}: {message}")]
    Layout {
        /// The file.
        location: String,
        /// What the shape was and how to resolve it.
        message: String,
    },
    /// A rig, scope or model description is invalid.
    #[error("{location}: {message}")]
    Invalid {
        /// The file or option.
        location: String,
        /// What is wrong.
        message: String,
    },
}

impl KinematicsError {
    pub(crate) fn parse(location: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Parse {
            location: location.into(),
            message: message.into(),
        }
    }

    pub(crate) fn invalid(location: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Invalid {
            location: location.into(),
            message: message.into(),
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result alias of this crate.
pub type Result<T, E = KinematicsError> = std::result::Result<T, E>;
