//! Tool descriptions in TOML: user meshes (STL, OBJ, COLLADA `.dae`) attached to DH frames, so the dVRK's own
//! meshes (dvrk-ros `dvrk_model/meshes/psm/*.dae`) or any instrument can be rendered.
//!
//! ```toml
//! name = "LND from dVRK meshes"          # optional
//! [[parts]]
//! mesh = "meshes/tool_main_link.dae"      # relative to this file
//! frame = "link4"                         # link1 … link9, blade1, blade2
//! label = "shaft"                         # shaft | wrist | jaws
//! name = "shaft"                          # optional, default: the mesh file's stem
//! scale = 1.0                             # optional: a number or [sx, sy, sz] (mesh units → m)
//! [parts.transform]                       # optional: mesh frame → attach frame
//! rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
//! translation_m = [0, 0, 0]
//! ```
//!
//! Mesh units: STL and OBJ carry none and are taken as metres (use `scale = 0.001` for millimetres). COLLADA
//! files are scaled by their `<unit meter=…>` and their node transforms applied; the `<up_axis>` is **not**
//! applied (the dVRK's files are in metres in their link frames, and rotating Z-up files would misplace them).

use std::path::{Path, PathBuf};

use kinseg_kinematics::dh::isometry_from_rows;
use kinseg_kinematics::guard::contain_panic;
use nalgebra::{Isometry3, Point3, Vector3};
use serde::Deserialize;

use crate::error::{toml_error, RenderError, Result};
use crate::geometry::{AttachFrame, Part, PartLabel, ToolModel, TriMesh};

/// Loads every mesh of a file (STL, OBJ or DAE, detected by extension and content) into one mesh, metres.
pub fn load_mesh(path: &Path) -> Result<TriMesh> {
    let bytes = std::fs::read(path).map_err(|e| RenderError::io(path, e))?;
    let mesh_err = |message: String| RenderError::Mesh {
        path: path.to_path_buf(),
        message,
    };
    // mesh-loader asserts on some malformed files (a COLLADA accessor whose count × stride overruns its
    // float_array panics in 0.1.13): contained here, so a bad mesh is an error naming the file, never a crash.
    let scene = contain_panic(|| mesh_loader::Loader::default().load_from_slice(&bytes, path))
        .map_err(|panic| mesh_err(format!("the mesh loader failed on this file ({panic})")))?
        .map_err(|e| mesh_err(e.to_string()))?;
    let mut out = TriMesh::default();
    for m in &scene.meshes {
        let offset = out.vertices_m.len() as u32;
        out.vertices_m.extend(
            m.vertices
                .iter()
                .map(|v| Point3::new(f64::from(v[0]), f64::from(v[1]), f64::from(v[2]))),
        );
        let n = m.vertices.len();
        for f in &m.faces {
            if f.iter().any(|&i| i as usize >= n) {
                return Err(mesh_err(format!(
                    "a face {f:?} indexes past the mesh's {n} vertices"
                )));
            }
            out.triangles
                .push([f[0] + offset, f[1] + offset, f[2] + offset]);
        }
    }
    if out.triangles.is_empty() {
        return Err(mesh_err("no triangles found (is it a mesh file?)".into()));
    }
    TriMesh::new(out.vertices_m, out.triangles).map_err(|e| mesh_err(e.to_string()))
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ToolFile {
    name: Option<String>,
    #[serde(default)]
    parts: Vec<PartFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PartFile {
    mesh: PathBuf,
    frame: String,
    label: PartLabel,
    name: Option<String>,
    scale: Option<Scale>,
    transform: Option<TransformFile>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum Scale {
    Uniform(f64),
    PerAxis([f64; 3]),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TransformFile {
    rotation: [[f64; 3]; 3],
    translation_m: [f64; 3],
}

impl ToolModel {
    /// Reads a tool description (see [`crate::tool_file`]) and loads its meshes (paths relative to the file).
    pub fn from_toml_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| RenderError::io(path, e))?;
        let base = path.parent().unwrap_or_else(|| Path::new("."));
        Self::from_toml_str(&text, &path.display().to_string(), base)
    }

    /// Parses a tool description; `source` names it in errors and mesh paths are relative to `base_dir`.
    pub fn from_toml_str(text: &str, source: &str, base_dir: &Path) -> Result<Self> {
        let file: ToolFile = toml::from_str(text).map_err(|e| toml_error(text, source, &e))?;
        if file.parts.is_empty() {
            return Err(RenderError::tool(
                source,
                "no [[parts]]; a tool needs at least one mesh part",
            ));
        }
        let mut parts = Vec::with_capacity(file.parts.len());
        for (i, p) in file.parts.iter().enumerate() {
            let location = format!("{source}: parts[{i}]");
            let frame = AttachFrame::parse(&p.frame).ok_or_else(|| {
                RenderError::tool(
                    &location,
                    format!(
                        "frame {:?} is not one of link1 … link9, blade1, blade2",
                        p.frame
                    ),
                )
            })?;
            let scale = match p.scale {
                None => Vector3::repeat(1.0),
                Some(Scale::Uniform(s)) => Vector3::repeat(s),
                Some(Scale::PerAxis(s)) => Vector3::from(s),
            };
            if scale.iter().any(|s| !(s.is_finite() && *s != 0.0)) {
                return Err(RenderError::tool(
                    &location,
                    format!("scale {scale:?} must be finite and non-zero"),
                ));
            }
            let pose = match &p.transform {
                None => Isometry3::identity(),
                Some(t) => isometry_from_rows(
                    &t.rotation,
                    &t.translation_m,
                    &format!("{location}.transform"),
                )?,
            };
            let mesh_path = base_dir.join(&p.mesh);
            let mesh = load_mesh(&mesh_path)?.transformed(&pose, &scale);
            let name = p.name.clone().unwrap_or_else(|| {
                p.mesh
                    .file_stem()
                    .map_or_else(|| format!("part {i}"), |s| s.to_string_lossy().into_owned())
            });
            parts.push(Part::new(name, p.label, frame, mesh).map_err(|e| {
                RenderError::tool(&location, format!("{} ({})", e, mesh_path.display()))
            })?);
        }
        let name = file.name.unwrap_or_else(|| source.to_string());
        Self::from_parts(name, parts)
    }
}
