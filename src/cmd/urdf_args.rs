//! The options that select a URDF robot for `kinseg render` and `kinseg synth`: one definition, flattened into
//! both.

use std::path::PathBuf;

use clap::Args;
use kinseg_render::{UrdfTool, UrdfToolOptions};

/// Draw the tools from a robot description instead of the procedural Large Needle Driver on the DH chain.
#[derive(Debug, Args)]
pub struct UrdfToolArgs {
    /// A URDF of the PSM and its instrument (e.g. the dVRK's `psm.urdf`, SurRoL's): its joints drive the
    /// kinematics and its links' visual meshes are drawn.
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<PathBuf>,
    /// The links to draw, `NAME[=shaft|wrist|jaws],…` (default: the instrument: every link with a visual that the
    /// insertion joint moves, labelled by name).
    #[arg(long, value_name = "LIST", requires = "urdf")]
    pub links: Option<String>,
    /// The folder that holds the ROS packages named by `package://PKG/…` mesh paths (default: searched next to
    /// the URDF).
    #[arg(long, value_name = "DIR", requires = "urdf")]
    pub package_root: Option<PathBuf>,
    /// Which URDF joint each dVRK joint drives, `outer_yaw=NAME,…,jaw=NAME*0.5` (default: the dVRK's own
    /// descriptions' names are recognised).
    #[arg(long, value_name = "MAP", requires = "urdf")]
    pub urdf_joints: Option<String>,
    /// Simplify every mesh by vertex clustering on a grid of this size (mm): no vertex moves by more than
    /// √3 × this. 0 keeps the meshes as they are.
    #[arg(
        long,
        value_name = "MM",
        default_value_t = 0.0,
        requires = "urdf",
        allow_hyphen_values = true
    )]
    pub simplify_mm: f64,
}

impl UrdfToolArgs {
    /// The URDF tool, if `--urdf` was given.
    pub fn load(&self) -> anyhow::Result<Option<UrdfTool>> {
        let Some(path) = &self.urdf else {
            return Ok(None);
        };
        let options = UrdfToolOptions {
            package_root: self.package_root.clone(),
            links: self.links.clone(),
            joints: self.urdf_joints.clone(),
            simplify_m: self.simplify_mm * 1e-3,
        };
        Ok(Some(UrdfTool::load(path, &options)?))
    }
}
