//! Readers of recorded joint values: the paper's text matrices, dVRK CSV exports and ROS1 bags.

pub mod bag;
pub mod csv;
pub mod matrix;
mod names;

use std::path::Path;

use crate::error::{KinematicsError, Result};
use crate::source::{ArmKind, JointTrajectory};

/// Reads one arm's trajectory, choosing the reader by extension: `.csv` (any case) → [`csv::read_csv`], anything
/// else → [`matrix::read_matrix`] with `layout`. Bags hold several arms: read them with [`bag::read_bag`] (a `.bag`
/// path here is an error that says so).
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
        Some("csv") => csv::read_csv(path, kind),
        Some("bag") => Err(KinematicsError::invalid(
            path.display().to_string(),
            "a ROS bag holds several arms: read it with readers::bag::read_bag (a recording), not as one trajectory",
        )),
        _ => matrix::read_matrix(path, kind, layout),
    }
}
