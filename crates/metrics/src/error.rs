//! The crate's error type: every variant carries the offending value, size or path.

use std::fmt;
use std::path::PathBuf;

/// Errors of `kinseg-metrics`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MetricsError {
    /// A probability threshold outside `[0, 1]` (or NaN).
    #[error("threshold {0} is not a probability in [0, 1]")]
    InvalidThreshold(f64),
    /// A quantile outside `[0, 1]` (or NaN).
    #[error("quantile {0} is not in [0, 1]")]
    InvalidQuantile(f64),
    /// Prediction and ground truth of different sizes.
    #[error("prediction is {pred_width}x{pred_height} pixels but ground truth is {gt_width}x{gt_height}")]
    SizeMismatch {
        /// Prediction width in pixels.
        pred_width: u32,
        /// Prediction height in pixels.
        pred_height: u32,
        /// Ground-truth width in pixels.
        gt_width: u32,
        /// Ground-truth height in pixels.
        gt_height: u32,
    },
    /// Two sequences that must be paired element by element have different lengths.
    #[error("{what}: {left} values vs {right} values")]
    LengthMismatch {
        /// What was being paired.
        what: String,
        /// Length of the first sequence.
        left: usize,
        /// Length of the second sequence.
        right: usize,
    },
    /// A statistic of no values.
    #[error("{0}: no values")]
    Empty(String),
    /// A NaN or infinite score where a finite one is required.
    #[error("{what}: value {value} at index {index} is not finite")]
    NonFinite {
        /// Which sequence.
        what: String,
        /// Position of the value.
        index: usize,
        /// The value itself.
        value: f64,
    },
    /// A method name that is not in the report.
    #[error("no method named {0:?} in the report")]
    UnknownMethod(String),
    /// A method added twice to a report.
    #[error("method {0:?} is already in the report")]
    DuplicateMethod(String),
    /// A metric name that is not in the registry (or not in an evaluation).
    #[error("unknown metric {name:?}; known metrics: {}", known.join(", "))]
    UnknownMetric {
        /// The name asked for.
        name: String,
        /// The names that would have been accepted.
        known: Vec<String>,
    },
    /// A metric asked for twice where each must appear once.
    #[error("metric {0:?} is given more than once")]
    DuplicateMetric(String),
    /// A metric that implements neither `score_images` nor `score_counts`.
    #[error("metric {0:?} implements neither score_images nor score_counts")]
    MetricWithoutScore(String),
    /// Filesystem failure.
    #[error("{path}: {source}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// An image that cannot be decoded or encoded.
    #[error("{path}: {source}")]
    Image {
        /// The image file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: image::ImageError,
    },
    /// A file that cannot be listed, read, decoded or written (kinseg-io; the error names it).
    #[error(transparent)]
    File(#[from] kinseg_io::IoError),
    /// Predictions and ground truths that cannot be paired; lists every offending file.
    #[error("{} file(s) cannot be paired:\n{}", problems.len(), PairProblems(problems))]
    Unpaired {
        /// One entry per offending file (pair).
        problems: Vec<PairProblem>,
    },
    /// Neither folder holds any `<video>/<frame>.png`.
    #[error("no `<video>/<frame>.png` frames under {pred} and {gt}")]
    NoFrames {
        /// The prediction folder.
        pred: PathBuf,
        /// The ground-truth folder.
        gt: PathBuf,
    },
    /// The plotting backend failed.
    #[error("plotting {what}: {message}")]
    Plot {
        /// Which figure.
        what: String,
        /// The backend's message.
        message: String,
    },
    /// A figure or image requested with an extension other than `.svg` / `.png`.
    #[error("{0}: unsupported figure format (use .svg or .png)")]
    UnsupportedFormat(PathBuf),
    /// JSON serialisation failed.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// Why a prediction or ground-truth file cannot be paired.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PairProblem {
    /// A prediction with no ground truth of the same `<video>/<frame>`.
    MissingGroundTruth {
        /// The prediction file.
        pred: PathBuf,
    },
    /// A ground truth with no prediction of the same `<video>/<frame>`.
    MissingPrediction {
        /// The ground-truth file.
        gt: PathBuf,
    },
    /// A pair of different sizes.
    SizeMismatch {
        /// The prediction file.
        pred: PathBuf,
        /// The ground-truth file.
        gt: PathBuf,
        /// Prediction (width, height).
        pred_size: (u32, u32),
        /// Ground-truth (width, height).
        gt_size: (u32, u32),
    },
}

impl fmt::Display for PairProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::MissingGroundTruth { pred } => {
                write!(f, "{}: prediction without ground truth", pred.display())
            }
            Self::MissingPrediction { gt } => {
                write!(f, "{}: ground truth without prediction", gt.display())
            }
            Self::SizeMismatch {
                pred,
                gt,
                pred_size,
                gt_size,
            } => write!(
                f,
                "{}: prediction is {}x{} but ground truth {} is {}x{}",
                pred.display(),
                pred_size.0,
                pred_size.1,
                gt.display(),
                gt_size.0,
                gt_size.1
            ),
        }
    }
}

struct PairProblems<'a>(&'a [PairProblem]);

impl fmt::Display for PairProblems<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "  {p}")?;
        }
        Ok(())
    }
}

/// Short alias used throughout the crate.
pub type Result<T, E = MetricsError> = std::result::Result<T, E>;
