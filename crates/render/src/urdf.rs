//! Tool geometry from a URDF's visuals: every `<visual>` of the chosen links (mesh STL/OBJ/DAE with its scale,
//! box, cylinder, capsule, sphere), placed at its visual origin and attached to its link, with a part label per
//! link. Drawn with a [`kinseg_kinematics::UrdfArm`], whose [`kinseg_kinematics::PsmFrames::links`] holds every
//! link's pose in file order: a visual of link `i` attaches to [`AttachFrame::Link`]`(i + 1)`.
//!
//! Mesh paths: `package://PKG/…` under `package_root/PKG/…` (or found next to the URDF), `file://` and absolute
//! paths as they are, anything else relative to the URDF's folder ([`kinseg_kinematics::urdf::resolve_mesh_path`]).
//! A missing or unreadable mesh is an error naming the URDF, the link and the file.
//!
//! Simplification: with `simplify_m > 0` every mesh is simplified by vertex clustering
//! ([`TriMesh::simplified`]): no vertex moves by more than `√3 · simplify_m`.

use std::path::Path;

use kinseg_kinematics::urdf::resolve_mesh_path;
use kinseg_kinematics::{DvrkJointMap, UrdfGeometry, UrdfRobot};
use nalgebra::{Isometry3, Vector3};
use parry3d::math::Vector as ParryVector;
use parry3d::shape::{Ball, Capsule, Cuboid};

use crate::error::{RenderError, Result};
use crate::geometry::{from_parry, AttachFrame, Part, PartLabel, ToolModel, TriMesh};
use crate::tool_file::load_mesh;

/// Sides of the polygons that approximate URDF cylinders, capsules and spheres.
const ROUND_SEGMENTS: u32 = 24;

/// Which links to draw, each with its part label.
pub type LinkSelection = Vec<(usize, PartLabel)>;

/// The part label a link's name suggests: `gripper`/`jaw` → jaws, `wrist`/`tool_pitch`/`tool_yaw`/`clevis` → wrist,
/// anything else → shaft.
pub fn label_for_link(name: &str) -> PartLabel {
    let n = name.to_ascii_lowercase();
    if n.contains("gripper") || n.contains("jaw") || n.contains("blade") {
        PartLabel::Jaws
    } else if n.contains("wrist")
        || n.contains("tool_pitch")
        || n.contains("tool_yaw")
        || n.contains("clevis")
    {
        PartLabel::Wrist
    } else {
        PartLabel::Shaft
    }
}

/// The instrument's links for tool masks: for a dVRK PSM description (its joints mapped by `map`, e.g. the arm's
/// [`kinseg_kinematics::UrdfArm::map`] or [`DvrkJointMap::detect`]) every link with a visual that `outer_insertion`
/// moves (the instrument: its shaft, which
/// the dVRK's descriptions attach to the insertion stage since a cylinder does not show its roll, the wrist, the
/// jaws, and the tool's back end outside the patient, which the near plane cuts away); for any other robot every
/// link with a visual (`map` is `None`). Labels by [`label_for_link`].
pub fn instrument_links(robot: &UrdfRobot, map: Option<&DvrkJointMap>) -> LinkSelection {
    let with_visuals = |i: usize| !robot.links()[i].visuals.is_empty();
    let chosen: Vec<usize> = match map {
        Some(map) => {
            let insertion = map.arm[2].0;
            (0..robot.links().len())
                .filter(|&i| robot.path_to(i).contains(&insertion))
                .filter(|&i| with_visuals(i))
                .collect()
        }
        None => (0..robot.links().len())
            .filter(|&i| with_visuals(i))
            .collect(),
    };
    chosen
        .into_iter()
        .map(|i| (i, label_for_link(&robot.links()[i].name)))
        .collect()
}

/// Parses `--links NAME[=shaft|wrist|jaws],…` against the robot (a label defaults to [`label_for_link`]).
pub fn parse_link_selection(robot: &UrdfRobot, text: &str) -> Result<LinkSelection> {
    let mut out = LinkSelection::new();
    for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (name, label) = match item.split_once('=') {
            Some((n, l)) => {
                let label = match l.trim() {
                    "shaft" => PartLabel::Shaft,
                    "wrist" => PartLabel::Wrist,
                    "jaws" => PartLabel::Jaws,
                    other => {
                        return Err(RenderError::tool(
                            "--links",
                            format!("{item:?}: label {other:?} is not one of shaft, wrist, jaws"),
                        ))
                    }
                };
                (n.trim(), label)
            }
            None => (item, label_for_link(item)),
        };
        let index = robot
            .require_link(name)
            .map_err(|e| RenderError::tool("--links", e.to_string()))?;
        if out.iter().any(|(i, _)| *i == index) {
            return Err(RenderError::tool(
                "--links",
                format!("link {name:?} is listed twice"),
            ));
        }
        out.push((index, label));
    }
    if out.is_empty() {
        return Err(RenderError::tool("--links", "no link named"));
    }
    Ok(out)
}

/// The tool model of the selected links' visuals (see the module doc). Fails on a link without visuals, a mesh
/// that cannot be found or read, or a robot with more than 255 links (the attach index is a byte).
pub fn urdf_tool_model(
    robot: &UrdfRobot,
    links: &[(usize, PartLabel)],
    package_root: Option<&Path>,
    simplify_m: f64,
) -> Result<ToolModel> {
    let mut parts = Vec::new();
    for &(index, label) in links {
        let link = robot.links().get(index).ok_or_else(|| {
            RenderError::tool(&robot.source, format!("link index {index} out of range"))
        })?;
        let at = format!("{}: link {:?}", robot.source, link.name);
        if link.visuals.is_empty() {
            return Err(RenderError::tool(&at, "has no <visual> to draw"));
        }
        let frame = u8::try_from(index + 1)
            .map(AttachFrame::Link)
            .map_err(|_| {
                RenderError::tool(
                    &at,
                    "is past the 255th link; kinseg draws the first 255 links of a URDF",
                )
            })?;
        for (k, v) in link.visuals.iter().enumerate() {
            let (mesh, scale) = visual_mesh(&v.geometry, robot, package_root, &at)?;
            let mut mesh = mesh.transformed(&v.origin, &scale);
            if simplify_m > 0.0 {
                mesh = mesh.simplified(simplify_m);
            }
            let name = match &v.name {
                Some(n) => format!("{}/{n}", link.name),
                None if link.visuals.len() == 1 => link.name.clone(),
                None => format!("{}/visual{}", link.name, k + 1),
            };
            parts.push(
                Part::new(name, label, frame, mesh)
                    .map_err(|e| RenderError::tool(&at, format!("visual {}: {e}", k + 1)))?,
            );
        }
    }
    ToolModel::from_parts(robot.name.clone(), parts)
}

/// The geometry's mesh in its own frame, with the scale still to apply (the mesh file's, or 1).
fn visual_mesh(
    geometry: &UrdfGeometry,
    robot: &UrdfRobot,
    package_root: Option<&Path>,
    at: &str,
) -> Result<(TriMesh, Vector3<f64>)> {
    let identity = Isometry3::identity();
    let unscaled = |mesh: Result<TriMesh>| mesh.map(|m| (m, Vector3::repeat(1.0)));
    match geometry {
        UrdfGeometry::Mesh { filename, scale } => {
            let path = resolve_mesh_path(filename, &robot.base_dir, package_root)
                .map_err(|m| RenderError::tool(at, format!("mesh {m}")))?;
            if !path.is_file() {
                return Err(RenderError::tool(
                    at,
                    format!("mesh {filename:?}: {} does not exist", path.display()),
                ));
            }
            let mesh = load_mesh(&path).map_err(|e| RenderError::tool(at, e.to_string()))?;
            Ok((mesh, *scale))
        }
        UrdfGeometry::Box { size_m } => {
            let h = size_m * 0.5;
            let (v, t) =
                Cuboid::new(ParryVector::new(h.x as f32, h.y as f32, h.z as f32)).to_trimesh();
            unscaled(from_parry(&v, t, &identity))
        }
        UrdfGeometry::Cylinder { radius_m, length_m } => unscaled(TriMesh::cylinder_z(
            *radius_m,
            [-0.5 * length_m, 0.5 * length_m],
            ROUND_SEGMENTS,
        )),
        UrdfGeometry::Capsule { radius_m, length_m } => {
            let half = (0.5 * length_m) as f32;
            let capsule = Capsule::new(
                ParryVector::new(0.0, 0.0, -half),
                ParryVector::new(0.0, 0.0, half),
                *radius_m as f32,
            );
            let (v, t) = capsule.to_trimesh(ROUND_SEGMENTS, ROUND_SEGMENTS / 2);
            unscaled(from_parry(&v, t, &identity))
        }
        UrdfGeometry::Sphere { radius_m } => {
            let (v, t) = Ball::new(*radius_m as f32).to_trimesh(ROUND_SEGMENTS, ROUND_SEGMENTS / 2);
            unscaled(from_parry(&v, t, &identity))
        }
    }
}

/// How to turn a URDF file into an arm and its tool geometry ([`UrdfTool::load`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UrdfToolOptions {
    /// The folder holding the ROS packages that `package://` paths name (default: searched next to the URDF).
    pub package_root: Option<std::path::PathBuf>,
    /// The links to draw, `NAME[=shaft|wrist|jaws],…` (default: [`instrument_links`]).
    pub links: Option<String>,
    /// The dVRK-to-URDF joint map, `outer_yaw=NAME,…` (default: [`DvrkJointMap::detect`]).
    pub joints: Option<String>,
    /// Mesh simplification cell (m); 0 keeps the meshes as they are.
    pub simplify_m: f64,
}

/// A URDF arm with the geometry of its chosen links: what `kinseg render --urdf` and `kinseg synth --urdf` draw.
#[derive(Debug, Clone)]
pub struct UrdfTool {
    /// The kinematics, placed as the DH chain is ([`kinseg_kinematics::UrdfArm::aligned_to_dh`]).
    pub arm: kinseg_kinematics::UrdfArm,
    /// The chosen links' visuals.
    pub model: std::sync::Arc<ToolModel>,
}

impl UrdfTool {
    /// Reads the URDF, maps its joints to the dVRK's, and loads the chosen links' meshes.
    pub fn load(path: &Path, options: &UrdfToolOptions) -> Result<Self> {
        if !(options.simplify_m.is_finite() && options.simplify_m >= 0.0) {
            return Err(RenderError::tool(
                "--simplify-mm",
                format!("{} mm: expected a length ≥ 0", options.simplify_m * 1e3),
            ));
        }
        let robot = std::sync::Arc::new(UrdfRobot::from_file(path)?);
        let map = match &options.joints {
            Some(text) => DvrkJointMap::parse(&robot, text)?,
            None => DvrkJointMap::detect(&robot)?,
        };
        let arm = kinseg_kinematics::UrdfArm::aligned_to_dh(std::sync::Arc::clone(&robot), map)?;
        let links = match &options.links {
            Some(text) => parse_link_selection(&robot, text)?,
            None => instrument_links(&robot, Some(&arm.map)),
        };
        let model = urdf_tool_model(
            &robot,
            &links,
            options.package_root.as_deref(),
            options.simplify_m,
        )?;
        Ok(Self {
            arm,
            model: std::sync::Arc::new(model),
        })
    }
}
