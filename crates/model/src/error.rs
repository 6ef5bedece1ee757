//! The crate's error type: every variant names the offending value, shape, key or path.

use std::path::PathBuf;

/// Errors of kinseg-model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A tensor operation failed inside candle.
    #[error("tensor operation failed: {0}")]
    Candle(#[from] candle_core::Error),
    /// Input height or width not divisible by 32 (five stride-2 stages).
    #[error("input size {height}×{width} (H×W) is not divisible by 32 in both dimensions; every network halves the resolution five times")]
    InputSize {
        /// Height (px).
        height: usize,
        /// Width (px).
        width: usize,
    },
    /// A width multiplier outside (0, 4].
    #[error("width multiplier {0} is outside (0, 4]")]
    Width(f64),
    /// A weight in a file has a different shape from the network's.
    #[error("weight {key:?} in {path}: file has shape {file:?}, the network expects {expected:?}")]
    ShapeMismatch {
        /// File.
        path: PathBuf,
        /// Key (as in the file).
        key: String,
        /// Shape in the file.
        file: Vec<usize>,
        /// Shape the network expects.
        expected: Vec<usize>,
    },
    /// A weight the network needs is missing from a file.
    #[error("weight {key:?} missing from {path}")]
    MissingKey {
        /// File.
        path: PathBuf,
        /// Key.
        key: String,
    },
    /// A file that is not a readable safetensors file (truncated, corrupt, wrong format).
    #[error("{path} is not a valid safetensors file: {reason}")]
    BadFile {
        /// File.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A checkpoint of another model kind, width or size than asked for, or an unreadable sidecar.
    #[error("checkpoint {path}: {reason}")]
    Checkpoint {
        /// Checkpoint file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A frame, mask or batch with inconsistent sizes.
    #[error("bad input: {0}")]
    Input(String),
    /// An I/O failure on a path.
    #[error("{path}: {source}")]
    Io {
        /// Path.
        path: PathBuf,
        /// Cause.
        source: std::io::Error,
    },
    /// A training step that would not fit in the available memory (estimated before starting).
    #[error("batch {batch} at {height}×{width} needs about {needed_gib:.1} GiB for a {model} training step at width {multiplier}, but only {available_gib:.1} GiB of memory is available; lower --batch, --size or --width")]
    OutOfMemory {
        /// Estimated need (GiB).
        needed_gib: f64,
        /// Available (GiB).
        available_gib: f64,
        /// Batch size.
        batch: usize,
        /// Input height (px).
        height: usize,
        /// Input width (px).
        width: usize,
        /// Network (its name).
        model: String,
        /// Width multiplier.
        multiplier: f64,
    },
    /// The threads of a training could not be started.
    #[error("cannot start {threads} training thread(s) for {model}: {reason}")]
    Threads {
        /// Threads asked for.
        threads: usize,
        /// Network (its name).
        model: String,
        /// What the system said.
        reason: String,
    },
    /// Dataset reading or preprocessing failed.
    #[error(transparent)]
    Data(#[from] kinseg_data::DataError),
    /// A metric failed.
    #[error(transparent)]
    Metrics(#[from] kinseg_metrics::MetricsError),
    /// An atomic write (checkpoint, sidecar) failed.
    #[error(transparent)]
    Output(#[from] kinseg_io::IoError),
}

/// Result with [`ModelError`].
pub type Result<T> = std::result::Result<T, ModelError>;
