//! Camera and tool files: user meshes (OBJ, STL, COLLADA) and the errors for bad input.

use std::path::Path;
use std::sync::Arc;

use kinseg_kinematics::PsmFrames;
use kinseg_render::{
    load_mesh, AttachFrame, Camera, MaskRenderer, PartLabel, RasterOptions, Rasteriser,
    RenderError, Scene, SceneTool, ToolModel,
};
use nalgebra::Isometry3;

/// A 1 × 2 × 3 box with corner at the origin, as OBJ (faces wound outward).
const BOX_OBJ: &str = "\
v 0 0 0\nv 1 0 0\nv 1 2 0\nv 0 2 0\nv 0 0 3\nv 1 0 3\nv 1 2 3\nv 0 2 3
f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8
";

/// A tetrahedron in millimetres, Z up: mesh-loader scales by `<unit meter>` and must not rotate.
const TETRA_DAE: &str = r##"<?xml version="1.0" encoding="utf-8"?>
<COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" version="1.4.1">
  <asset><unit name="millimeter" meter="0.001"/><up_axis>Z_UP</up_axis></asset>
  <library_geometries>
    <geometry id="tetra" name="tetra">
      <mesh>
        <source id="tetra-pos">
          <float_array id="tetra-pos-array" count="12">0 0 0 10 0 0 0 10 0 0 0 10</float_array>
          <technique_common>
            <accessor source="#tetra-pos-array" count="4" stride="3">
              <param name="X" type="float"/><param name="Y" type="float"/><param name="Z" type="float"/>
            </accessor>
          </technique_common>
        </source>
        <vertices id="tetra-vtx"><input semantic="POSITION" source="#tetra-pos"/></vertices>
        <triangles count="4">
          <input semantic="VERTEX" source="#tetra-vtx" offset="0"/>
          <p>0 2 1 0 1 3 0 3 2 1 2 3</p>
        </triangles>
      </mesh>
    </geometry>
  </library_geometries>
  <library_visual_scenes>
    <visual_scene id="scene"><node id="n"><instance_geometry url="#tetra"/></node></visual_scene>
  </library_visual_scenes>
  <scene><instance_visual_scene url="#scene"/></scene>
</COLLADA>
"##;

/// A binary STL of one triangle.
fn stl_triangle() -> Vec<u8> {
    let mut b = vec![0u8; 80];
    b.extend(1u32.to_le_bytes());
    for v in [
        [0.0f32, 0.0, 1.0],
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
    ] {
        for c in v {
            b.extend(c.to_le_bytes());
        }
    }
    b.extend([0u8, 0]);
    b
}

fn write(dir: &Path, name: &str, bytes: &[u8]) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn obj_stl_and_dae_load_in_metres() {
    let dir = tempfile::tempdir().unwrap();
    let obj = load_mesh(&write(dir.path(), "box.obj", BOX_OBJ.as_bytes())).unwrap();
    assert_eq!(obj.triangles.len(), 12);
    let part =
        kinseg_render::Part::new("box", PartLabel::Shaft, AttachFrame::Link(1), obj).unwrap();
    assert!(part.is_closed());
    assert_eq!(part.mesh().vertices_m.len(), 8);
    let stl = load_mesh(&write(dir.path(), "tri.stl", &stl_triangle())).unwrap();
    assert_eq!(stl.triangles.len(), 1);
    let dae = load_mesh(&write(dir.path(), "tetra.dae", TETRA_DAE.as_bytes())).unwrap();
    assert_eq!(dae.triangles.len(), 4);
    // 10 mm along z stays along z (no up-axis rotation) and becomes 0.01 m.
    let top = dae.vertices_m.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    assert!((top - 0.01).abs() < 1e-7, "{top}");
    assert!(dae
        .vertices_m
        .iter()
        .all(|p| p.x >= -1e-9 && p.y >= -1e-9 && p.x.max(p.y) <= 0.01 + 1e-7));
}

#[test]
fn tool_file_attaches_meshes_to_frames() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("meshes")).unwrap();
    write(&dir.path().join("meshes"), "box.obj", BOX_OBJ.as_bytes());
    write(
        &dir.path().join("meshes"),
        "tetra.dae",
        TETRA_DAE.as_bytes(),
    );
    let toml = r#"
name = "test tool"
[[parts]]
mesh = "meshes/box.obj"
frame = "link4"
label = "shaft"
scale = 0.01
[parts.transform]
rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
translation_m = [-0.005, -0.01, 0.1]
[[parts]]
mesh = "meshes/tetra.dae"
frame = "blade1"
label = "jaws"
"#;
    let path = write(dir.path(), "tool.toml", toml.as_bytes());
    let tool = ToolModel::from_toml_file(&path).unwrap();
    assert_eq!(tool.name, "test tool");
    assert_eq!(tool.parts().len(), 2);
    assert_eq!(tool.parts()[0].frame, AttachFrame::Link(4));
    assert_eq!(tool.parts()[1].label, PartLabel::Jaws);
    assert_eq!(tool.parts()[1].name, "tetra");
    assert!(tool.parts().iter().all(|p| p.is_closed()));
    // The box, 1 × 2 × 3 cm centred on the axis 10 … 13 cm ahead of a camera looking along link 4's z.
    let scene = Scene {
        tools: vec![SceneTool {
            model: Arc::new(tool),
            frames: PsmFrames {
                links: vec![Isometry3::identity(); 6],
                // The tetrahedron on blade 1 behind the camera: out of view.
                blades: [Isometry3::translation(0.0, 0.0, -1.0); 2],
                ..PsmFrames::default()
            },
        }],
    };
    let camera = Camera::default();
    let mask = Rasteriser::new(RasterOptions::default())
        .unwrap()
        .render_mask(&scene, &camera)
        .unwrap();
    // Front face at z = 0.1: 1 cm × 2 cm → 62.4 × 124.7 px centred on the principal point.
    let n = mask.iter().filter(|v| **v == 255).count() as f64;
    let expected = (camera.fx_px * 0.01 / 0.1) * (camera.fy_px * 0.02 / 0.1);
    assert!((n / expected - 1.0).abs() < 0.03, "{n} vs {expected}");
    assert_eq!(mask.get_pixel(360, 288).0[0], 255);
}

#[test]
fn bad_mesh_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    for (name, bytes) in [
        ("garbage.stl", &b"solid x\nfacet normal nonsense\n"[..]),
        ("garbage.obj", &b"v 1 2\nf 1 2 x\n"[..]),
        (
            "garbage.dae",
            &b"<COLLADA><library_geometries><geometry"[..],
        ),
        ("unknown.xyz", &b"hello"[..]),
    ] {
        let p = write(dir.path(), name, bytes);
        let err = load_mesh(&p).unwrap_err();
        assert!(matches!(err, RenderError::Mesh { .. }), "{name}: {err}");
        assert!(err.to_string().contains(name), "{err}");
    }
    // A tool file pointing at it fails with the mesh's path.
    write(
        dir.path(),
        "tool.toml",
        b"[[parts]]\nmesh = \"garbage.obj\"\nframe = \"link4\"\nlabel = \"shaft\"\n",
    );
    let err = ToolModel::from_toml_file(&dir.path().join("tool.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("garbage.obj"), "{err}");
    // A missing mesh too.
    write(
        dir.path(),
        "t2.toml",
        b"[[parts]]\nmesh = \"none.stl\"\nframe = \"link4\"\nlabel = \"shaft\"\n",
    );
    let err = ToolModel::from_toml_file(&dir.path().join("t2.toml"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("none.stl"), "{err}");
}

#[test]
fn bad_tool_files() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path(), "box.obj", BOX_OBJ.as_bytes());
    let cases = [
        (
            "[[parts]]\nmesh = \"box.obj\"\nframe = \"link0\"\nlabel = \"shaft\"\n",
            "link0",
        ),
        (
            "[[parts]]\nmesh = \"box.obj\"\nframe = \"link4\"\nlabel = \"handle\"\n",
            "handle",
        ),
        (
            "[[parts]]\nmesh = \"box.obj\"\nframe = \"link4\"\nlabel = \"shaft\"\nscale = 0\n",
            "scale",
        ),
        ("name = \"empty\"\n", "no [[parts]]"),
    ];
    for (text, needle) in cases {
        let err = ToolModel::from_toml_str(text, "t.toml", dir.path())
            .unwrap_err()
            .to_string();
        assert!(err.contains("t.toml") && err.contains(needle), "{err}");
    }
}

#[test]
fn camera_files() {
    let dir = tempfile::tempdir().unwrap();
    let good = write(
        dir.path(),
        "cam.toml",
        b"fx = 500\nfy = 510\ncx = 160\ncy = 128\nwidth = 320\nheight = 256\n[distortion]\nk1 = -0.1\n",
    );
    let c = Camera::from_toml_file(&good).unwrap();
    assert_eq!((c.width_px, c.height_px, c.fx_px), (320, 256, 500.0));
    assert_eq!(c.distortion.unwrap().k1, -0.1);
    let bad = write(
        dir.path(),
        "bad.toml",
        b"fx = -5\nfy = 510\ncx = 160\ncy = 128\nwidth = 320\nheight = 256\n",
    );
    let err = Camera::from_toml_file(&bad).unwrap_err().to_string();
    assert!(
        err.contains("bad.toml") && err.contains("`fx`") && err.contains("-5"),
        "{err}"
    );
}

#[test]
fn buffers_must_fit_the_camera() {
    let camera = Camera::default();
    let mut small = vec![0u8; 10];
    let err = Rasteriser::new(RasterOptions::default())
        .unwrap()
        .render(
            &Scene::default(),
            &camera,
            &mut kinseg_render::RenderTarget::mask_only(&mut small),
        )
        .unwrap_err()
        .to_string();
    assert!(err.contains("mask") && err.contains("414720"), "{err}");
    assert!(Rasteriser::new(RasterOptions {
        supersample: 0,
        ..RasterOptions::default()
    })
    .is_err());
    assert!(Rasteriser::new(RasterOptions {
        z_near_m: 0.0,
        ..RasterOptions::default()
    })
    .is_err());
}
