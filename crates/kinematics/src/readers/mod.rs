//! Readers of recorded joint values: the paper's text matrices, dVRK CSV exports and ROS1 / ROS 2 bags (joint
//! states and camera images).

pub mod bag;
pub mod csv;
pub mod matrix;
mod names;
pub mod ros2;
pub mod rosmsg;
pub mod series;

use std::path::Path;

use crate::error::{KinematicsError, Result};
use crate::source::{ArmKind, JointTrajectory};

pub use bag::is_recording;

/// Reads one arm's trajectory, choosing the reader by extension and content: a `.csv` or `.tsv` file (any case)
/// whose first value line is all numbers is a headerless matrix (MATLAB `writematrix` / `csvwrite`,
/// `numpy.savetxt`) → [`matrix::parse_matrix`] with `layout`; one with a header row → [`csv::parse_csv`]; anything
/// else → [`matrix::read_matrix`] with `layout`. Bags hold several arms: read them with [`bag::read_recording`] or
/// [`bag::read_arm_messages`] (a bag here, see [`is_recording`], is an error that says so).
pub fn read_trajectory(
    path: &Path,
    kind: ArmKind,
    layout: Option<matrix::Layout>,
) -> Result<JointTrajectory> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("csv" | "tsv") => {
            let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
            let source = path.display().to_string();
            if matrix::is_headerless_matrix(&text) {
                matrix::parse_matrix(&text, &source, kind, layout)
            } else {
                csv::parse_csv(&text, &source, kind)
            }
        }
        _ if is_recording(path) => Err(KinematicsError::invalid(
            path.display().to_string(),
            "a bag holds every arm of a recording: read one arm's messages with bag::read_arm_messages \
             (`kinseg fk --file BAG --bag-arm PSM2`) or every arm on one time grid with bag::read_recording \
             (`kinseg render --bag BAG`)",
        )),
        _ => matrix::read_matrix(path, kind, layout),
    }
}
