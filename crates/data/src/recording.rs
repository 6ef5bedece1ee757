//! Reading a video's recorded joint values: the one place where kinematics files become a
//! [`Recording`] (the PSMs by name, the ECM as [`ECM_ARM`]), used by the CLI's `render`, the simulated-mask
//! sources and the noise study.

use kinseg_kinematics::readers::read_trajectory;
use kinseg_kinematics::{ArmKind, JointTrajectory, Recording};
use kinseg_render::ECM_ARM;

use crate::error::DataError;
use crate::manifest::{KinematicsFiles, Video};

impl KinematicsFiles {
    /// Every arm's file read with [`read_trajectory`] (the layout: [`KinematicsFiles::parsed_layout`]), PSMs
    /// first (PSM1, PSM2, PSM3), then the ECM as [`ECM_ARM`].
    fn read_arms(&self) -> Result<Vec<(&'static str, JointTrajectory)>, DataError> {
        let layout = self.parsed_layout()?;
        let mut arms = Vec::new();
        for (name, path) in self.psms() {
            arms.push((name, read_trajectory(path, ArmKind::Psm, layout)?));
        }
        if let Some(path) = &self.ecm {
            arms.push((ECM_ARM, read_trajectory(path, ArmKind::Ecm, layout)?));
        }
        Ok(arms)
    }

    /// The files' joint values as one recording: each PSM under its name (`PSM1`, …), the ECM as [`ECM_ARM`].
    /// Fails when a file does not read, or when the files differ in length (naming every file with its count).
    pub fn read_recording(&self) -> Result<Recording, DataError> {
        into_recording(self.read_arms()?)
    }
}

fn into_recording(arms: Vec<(&'static str, JointTrajectory)>) -> Result<Recording, DataError> {
    if let Some((_, first)) = arms.first() {
        if arms.iter().any(|(_, t)| t.num_steps() != first.num_steps()) {
            return Err(DataError::Invalid(format!(
                "the recordings have different lengths: {}",
                arms.iter()
                    .map(|(n, t)| format!("{n} {} ({} steps)", t.source, t.num_steps()))
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
    }
    let mut recording = Recording::new();
    for (name, t) in arms {
        recording.insert(name, t)?;
    }
    Ok(recording)
}

impl Video {
    /// The video's recorded joint values from its manifest's kinematics files
    /// ([`KinematicsFiles::read_recording`]), time step `i` being frame `i`. Fails when the manifest has no
    /// kinematics files, or when a file's number of time steps differs from the number of frames (naming the
    /// file and both counts).
    pub fn recording(&self) -> Result<Recording, DataError> {
        let files = self.kinematics.as_ref().ok_or_else(|| {
            DataError::Invalid(format!(
                "video {}: no kinematics files in the manifest",
                self.name
            ))
        })?;
        let arms = files.read_arms()?;
        for (_, t) in &arms {
            if t.num_steps() != self.frames.len() {
                return Err(DataError::Invalid(format!(
                    "{}: {} time steps for {} frames of video {}",
                    t.source,
                    t.num_steps(),
                    self.frames.len(),
                    self.name
                )));
            }
        }
        into_recording(arms)
    }
}
