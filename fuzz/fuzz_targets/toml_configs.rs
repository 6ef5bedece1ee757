//! Rig, camera and tool TOML files.
#![no_main]
#[path = "common.rs"]
mod common;
use kinseg_kinematics::Rig;
use kinseg_render::{Camera, ToolModel};
use libfuzzer_sys::fuzz_target;

/// A closed tetrahedron (ASCII STL) that tool files can name as `mesh.stl`.
const TETRA: &[u8] = b"solid t
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 0 1 0
vertex 1 0 0
endloop
endfacet
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 1 0 0
vertex 0 0 1
endloop
endfacet
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 0 0 1
vertex 0 1 0
endloop
endfacet
facet normal 0 0 1
outer loop
vertex 1 0 0
vertex 0 1 0
vertex 0 0 1
endloop
endfacet
endsolid t
";

static MESH: std::sync::Once = std::sync::Once::new();

fuzz_target!(|data: &[u8]| {
    MESH.call_once(|| {
        common::scratch_file("mesh.stl", TETRA);
    });
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = Rig::from_toml_str(text, "rig.toml");
    let _ = Camera::from_toml_str(text, "camera.toml");
    // Mesh paths resolve against an empty scratch folder: a missing mesh must be an error.
    let _ = ToolModel::from_toml_str(text, "tool.toml", &common::scratch_dir());
});
