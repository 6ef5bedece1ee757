//! The options that select a URDF robot for `kinseg render`, `kinseg ingest` and `kinseg synth`: one definition,
//! flattened into each, and the one place that picks the instrument from them.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::bail;
use clap::Args;
use kinseg_kinematics::{ArmKinematics, Psm};
use kinseg_render::{ToolModel, UrdfTool, UrdfToolOptions};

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

/// The arm's kinematics and the instrument drawn: the URDF's (`--urdf`), the DH chain with a tool file's meshes
/// (`--tool`), or the DH chain with the procedural Large Needle Driver.
pub fn instrument(
    urdf: &UrdfToolArgs,
    tool: Option<&Path>,
) -> anyhow::Result<(Arc<dyn ArmKinematics>, Arc<ToolModel>)> {
    if urdf.urdf.is_some() && tool.is_some() {
        bail!("--urdf and --tool both describe the instrument: give one");
    }
    Ok(match (urdf.load()?, tool) {
        (Some(urdf), _) => (Arc::new(urdf.arm), urdf.model),
        (None, Some(p)) => (
            Arc::new(Psm::large_needle_driver()),
            Arc::new(ToolModel::from_toml_file(p)?),
        ),
        (None, None) => (
            Arc::new(Psm::large_needle_driver()),
            Arc::new(ToolModel::large_needle_driver()),
        ),
    })
}
