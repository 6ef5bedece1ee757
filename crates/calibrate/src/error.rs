//! Errors of the calibration.

use std::path::PathBuf;

use thiserror::Error;

/// What can go wrong in a calibration.
#[derive(Debug, Error)]
pub enum CalibrationError {
    /// Inconsistent inputs (sizes, frame counts, options), with what was expected.
    #[error("{0}")]
    Invalid(String),
    /// A file could not be read or written.
    #[error(transparent)]
    Io(#[from] kinseg_io::IoError),
    /// A dataset problem (manifest, kinematics files, camera).
    #[error(transparent)]
    Data(#[from] kinseg_data::DataError),
    /// The kinematics (rig, forward kinematics).
    #[error(transparent)]
    Kinematics(#[from] kinseg_kinematics::KinematicsError),
    /// The renderer.
    #[error(transparent)]
    Render(#[from] kinseg_render::RenderError),
    /// A target folder lacks a frame's mask.
    #[error(
        "{path}: no target mask for frame {frame} of video {video} (expected a PNG of that name)"
    )]
    MissingTarget {
        /// The file looked for.
        path: PathBuf,
        /// The video.
        video: String,
        /// The frame.
        frame: String,
    },
}

/// Result of the calibration crate.
pub type Result<T> = std::result::Result<T, CalibrationError>;
