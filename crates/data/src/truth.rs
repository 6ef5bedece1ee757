//! **Evaluation only**: the truth a synthetic dataset was drawn from, kept beside the files methods read.
//!
//! `kinseg synth` writes per video `<video>/rig_true.toml` ([`TRUE_RIG_FILE`]): the true rig the frames and the
//! ground truth were rendered with (each PSM base where it really stood) and, per arm, `joint_offsets` that undo
//! the recorded values' joint-zero bias (`recorded + joint_offsets = true`, up to the per-frame encoder noise and
//! clamping at the joint limits). It is not in `manifest.toml`, and no method, training or simulated-mask
//! source may read it: it exists so that an evaluation can score a calibration (a corrected `rig.toml`) against
//! what the calibration should have found. Real datasets have no such file ([`read_true_rig`] gives `None`).

use std::path::{Path, PathBuf};

use kinseg_kinematics::Rig;

use crate::error::DataError;

/// The file name of a synthetic video's true rig (inside the video's folder).
pub const TRUE_RIG_FILE: &str = "rig_true.toml";

/// Where a synthetic dataset keeps `video`'s true rig: `<dataset_root>/<video>/rig_true.toml`. Evaluation only.
pub fn true_rig_path(dataset_root: &Path, video: &str) -> PathBuf {
    dataset_root.join(video).join(TRUE_RIG_FILE)
}

/// `video`'s true rig (base poses and joint offsets, see the module docs), `None` when the dataset has none
/// (real data, or a synthetic dataset written before the file existed). Evaluation only: never feed it to a
/// method.
pub fn read_true_rig(dataset_root: &Path, video: &str) -> Result<Option<Rig>, DataError> {
    let path = true_rig_path(dataset_root, video);
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(kinseg_io::IoError::Read { path, source }.into()),
    };
    Ok(Some(Rig::from_toml_str(
        &text,
        &path.display().to_string(),
    )?))
}
