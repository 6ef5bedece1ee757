//! Errors of the data crate.

use std::path::PathBuf;

/// Everything that can go wrong reading, preparing or writing datasets.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A file's content is malformed.
    #[error("{location}: {message}")]
    Parse {
        /// `file`, or `file:line:column`.
        location: String,
        /// What is wrong.
        message: String,
    },
    /// A dataset has problems; every one is listed.
    #[error("{} problem(s) in {}:\n{}", problems.len(), root.display(), problems.iter().map(|p| format!("  - {p}")).collect::<Vec<_>>().join("\n"))]
    Dataset {
        /// The dataset folder or manifest.
        root: PathBuf,
        /// Each problem, naming its path.
        problems: Vec<String>,
    },
    /// A parameter or value is out of range.
    #[error("{0}")]
    Invalid(String),
    /// Kinematics could not be read or are invalid.
    #[error(transparent)]
    Kinematics(#[from] kinseg_kinematics::KinematicsError),
    /// Rendering failed.
    #[error(transparent)]
    Render(#[from] kinseg_render::RenderError),
    /// Ground truth could not be built.
    #[error(transparent)]
    GroundTruth(#[from] kinseg_groundtruth::GroundTruthError),
    /// A file could not be listed, read, decoded or written (the error names it).
    #[error(transparent)]
    Io(#[from] kinseg_io::IoError),
}
