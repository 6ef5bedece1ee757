//! The files that place and draw the tools, `--rig`, `--camera`, `--tool` and the URDF options: one definition,
//! flattened into `kinseg render` and `kinseg ingest`, and the one place that loads them.

use std::path::PathBuf;
use std::sync::Arc;

use clap::Args;
use kinseg_kinematics::{ArmKinematics, Rig};
use kinseg_render::camera_files::split_camera_paths;
use kinseg_render::{Camera, StereoView, ToolModel};

use super::urdf_args::{instrument, UrdfToolArgs};

/// Where the arms stand, the endoscope and the instrument.
#[derive(Debug, Args)]
pub struct SceneFileArgs {
    /// Rig file (arm bases, scope): kinseg TOML, or dVRK JSON (console/system `base_frame`, suj-fixed.json,
    /// dvrk_camera_registration `PSMn-registration-*.json`); default: SPEC §2's simulated set-up joints.
    #[arg(long, value_name = "FILE")]
    pub rig: Option<PathBuf>,
    /// Camera file: kinseg TOML (fx, fy, cx, cy, width, height, optional [distortion], baseline_m), ROS camera_info
    /// YAML, OpenCV FileStorage YAML/XML; a stereo pair as `left.yaml,right.yaml` (ROS) or
    /// `intrinsics.yml,extrinsics.yml` (OpenCV); default: a 60° horizontal field of view (`render`: at 720×576;
    /// `ingest`: at the images' size, with a warning).
    #[arg(long, value_name = "FILE")]
    pub camera: Option<PathBuf>,
    /// Tool TOML with user meshes (STL/OBJ/DAE attached to DH frames); default: the procedural Large Needle Driver.
    #[arg(long, value_name = "FILE")]
    pub tool: Option<PathBuf>,
    #[command(flatten)]
    pub urdf: UrdfToolArgs,
}

impl SceneFileArgs {
    /// The rig of `--rig`, or the default.
    pub fn rig(&self) -> anyhow::Result<Rig> {
        Ok(match &self.rig {
            Some(p) => Rig::from_file(p)?,
            None => Rig::default(),
        })
    }

    /// The camera of `--camera` (`view`'s camera of a stereo pair), if given.
    pub fn camera(&self, view: StereoView) -> anyhow::Result<Option<Camera>> {
        Ok(match &self.camera {
            Some(p) => Some(Camera::from_files(&split_camera_paths(p), view)?),
            None => None,
        })
    }

    /// The arm's kinematics and the instrument drawn (see [`instrument`]).
    pub fn instrument(&self) -> anyhow::Result<(Arc<dyn ArmKinematics>, Arc<ToolModel>)> {
        instrument(&self.urdf, self.tool.as_deref())
    }
}

/// A comma-separated list of arm names (`PSM1,PSM2,ECM`), blanks dropped; `None`: every arm (empty).
pub fn arm_list(text: Option<&str>) -> Vec<String> {
    text.map(|l| {
        l.split(',')
            .map(|a| a.trim().to_string())
            .filter(|a| !a.is_empty())
            .collect()
    })
    .unwrap_or_default()
}
