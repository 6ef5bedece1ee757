//! Tool meshes (STL, OBJ, COLLADA) through `kinseg_render::load_mesh`; the first byte picks the extension.
#![no_main]
#[path = "common.rs"]
mod common;
use kinseg_render::load_mesh;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, body)) = data.split_first() else {
        return;
    };
    let ext = ["stl", "obj", "dae"][usize::from(pick % 3)];
    let path = common::scratch_file(&format!("mesh.{ext}"), body);
    let _ = load_mesh(&path);
});
