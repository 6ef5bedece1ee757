//! Masks per second, one core: two procedural Large Needle Drivers (default rig, PSM1 and PSM2 near the image
//! centre with the jaws open), binary mask; plus the labels + depth path and 2× supersampling for reference.
//! Scene building (forward kinematics) is measured separately.
//!
//! Run: `cargo bench -p kinseg-render`. Targets (issue 3): ≥ 2,000 masks/s at 320×256, ≥ 500/s at 720×576.
//!
//! # Past runs
//! Release (`cargo bench`), one thread, 2-core AMD EPYC VM shared with other builds (load average 2–3, so
//! expect ±15 %). Masks per second, two tools (mean of criterion's estimate):
//!
//! | run | mask 320×256 | mask 720×576 | +labels+depth 320×256 / 720×576 | supersample 2: 320×256 / 720×576 | scene build |
//! |---|---|---|---|---|---|
//! | first scanline version | 2,580 | 1,850 | 2,900 / 1,090 | 250 / 35 | — |
//! | + back faces only inside the near-plane cut | 6,180 | 3,190 | 4,360 / 1,560 | 775 / 176 | 1.6 µs |
//! | + exact integer DDA spans, box-count resolve (quiet machine) | 7,230 | 3,740 | 4,950 / 1,670 | 1,570 / 439 | 1.9 µs |
//! | same code, loaded machine | 6,030 | 3,620 | 4,450 / 1,740 | 1,480 / 398 | 1.6 µs |
//!
//! Targets met with margin: ×3.0–3.6 at 320×256, ×7.2–7.5 at 720×576.
//!
//! URDF instrument (issue 18, target ≥ 2,000 masks/s at 320×256 on one core): the SurRoL PSM's instrument links
//! (`instrument_links`: 8 visuals, 6,870 triangles per arm; the tool's back end, 1,638 of them, lies behind the camera and is culled) on
//! both arms, release, one thread, 2-core AMD EPYC. Masks per second (criterion's estimate and interval):
//!
//! | run | full meshes | simplified 0.1 mm | 0.15 mm | 0.2 mm | URDF scene build |
//! |---|---|---|---|---|---|
//! | quiet machine (load 0.1) | 2,944 (2,830–3,049) | 3,149 | 2,431 | 3,018 | 1.12 µs |
//! | loaded machine (load 3, a wheel build beside it) | 859 | 1,574 | — | — | 3.0 µs |
//! | same session, load ≈ 1.4 | 3,247 | 3,047 | 1,732 | 2,044 | 1.18 µs |
//!
//! The procedural two-tool mask at 320×256 measured 15,200 masks/s in the quiet run. Simplification (vertex
//! clustering) does not pay on these meshes: it opens closed meshes, whose back faces must then be drawn too.
//! The target is met with the meshes as shipped.

use std::hint::black_box;
use std::sync::Arc;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use kinseg_kinematics::{Psm, Rig, UrdfArm, UrdfRobot};
use kinseg_render::{
    instrument_links, urdf_tool_model, Camera, MaskRenderer, RasterOptions, Rasteriser,
    RenderTarget, Scene, SceneBuilder, ToolModel,
};

const PSM1_Q: [f64; 7] = [0.75, 0.0, 0.16, 0.3, 0.2, -0.1, 0.5];
const PSM2_Q: [f64; 7] = [-0.65, -0.05, 0.16, -0.3, -0.2, 0.1, 0.3];

fn builder() -> SceneBuilder {
    SceneBuilder::new(
        Rig::default(),
        Psm::large_needle_driver(),
        Arc::new(ToolModel::large_needle_driver()),
    )
}

fn scene() -> Scene {
    let arms: &[(&str, &[f64])] = &[("PSM1", &PSM1_Q), ("PSM2", &PSM2_Q)];
    match builder().build(arms, None) {
        Ok(s) => s,
        Err(e) => panic!("scene: {e}"),
    }
}

fn bench_masks(c: &mut Criterion) {
    let scene = scene();
    let mut group = c.benchmark_group("two_tools");
    group.throughput(Throughput::Elements(1));
    for (w, h) in [(320u32, 256u32), (720, 576)] {
        let camera = match Camera::default().resized(w, h) {
            Ok(c) => c,
            Err(e) => panic!("camera: {e}"),
        };
        let n = camera.pixel_count();
        let mut mask = vec![0u8; n];
        let mut labels = vec![0u8; n];
        let mut depth = vec![0f32; n];
        let mut r = match Rasteriser::new(RasterOptions::default()) {
            Ok(r) => r,
            Err(e) => panic!("rasteriser: {e}"),
        };
        group.bench_function(format!("mask_{w}x{h}"), |b| {
            b.iter(|| {
                let mut t = RenderTarget::mask_only(&mut mask);
                let _ = r.render(black_box(&scene), &camera, &mut t);
            })
        });
        group.bench_function(format!("mask_labels_depth_{w}x{h}"), |b| {
            b.iter(|| {
                let mut t = RenderTarget {
                    mask: &mut mask,
                    labels: Some(&mut labels),
                    depth_m: Some(&mut depth),
                };
                let _ = r.render(black_box(&scene), &camera, &mut t);
            })
        });
        let mut ss = match Rasteriser::new(RasterOptions {
            supersample: 2,
            ..RasterOptions::default()
        }) {
            Ok(r) => r,
            Err(e) => panic!("rasteriser: {e}"),
        };
        group.bench_function(format!("mask_supersample2_{w}x{h}"), |b| {
            b.iter(|| {
                let mut t = RenderTarget::mask_only(&mut mask);
                let _ = ss.render(black_box(&scene), &camera, &mut t);
            })
        });
    }
    group.finish();

    let b = builder();
    let mut s = Scene::default();
    let arms: &[(&str, &[f64])] = &[("PSM1", &PSM1_Q), ("PSM2", &PSM2_Q)];
    c.bench_function("scene_build_two_tools", |bench| {
        bench.iter(|| {
            let _ = b.build_into(black_box(arms), None, &mut s);
        })
    });
}

/// The SurRoL PSM's URDF (`examples/data/surrol`): its instrument links' own meshes on both arms, as shipped
/// and simplified at 0.1 mm (vertex clustering, no vertex moves by more than 0.17 mm), plus the URDF scene build
/// (forward kinematics of all 17 links per arm).
fn bench_urdf(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../examples/data/surrol/psm/psm.urdf");
    let robot = match UrdfRobot::from_file(&path) {
        Ok(r) => Arc::new(r),
        Err(e) => panic!("urdf: {e}"),
    };
    let arm = match UrdfArm::dvrk_psm(Arc::clone(&robot)) {
        Ok(a) => a,
        Err(e) => panic!("arm: {e}"),
    };
    let links = instrument_links(&robot, Some(&arm.map));
    let camera = match Camera::default().resized(320, 256) {
        Ok(c) => c,
        Err(e) => panic!("camera: {e}"),
    };
    let mut mask = vec![0u8; camera.pixel_count()];
    let mut r = match Rasteriser::new(RasterOptions::default()) {
        Ok(r) => r,
        Err(e) => panic!("rasteriser: {e}"),
    };
    let arms: &[(&str, &[f64])] = &[("PSM1", &PSM1_Q), ("PSM2", &PSM2_Q)];
    let mut group = c.benchmark_group("urdf_two_tools");
    group.throughput(Throughput::Elements(1));
    for (label, simplify_m) in [
        ("full", 0.0),
        ("simplified_0.1mm", 1e-4),
        ("simplified_0.15mm", 1.5e-4),
        ("simplified_0.2mm", 2e-4),
    ] {
        let model = match urdf_tool_model(&robot, &links, None, simplify_m) {
            Ok(m) => Arc::new(m),
            Err(e) => panic!("model: {e}"),
        };
        let builder = SceneBuilder::new(Rig::default(), arm.clone(), model);
        let scene = match builder.build(arms, None) {
            Ok(s) => s,
            Err(e) => panic!("scene: {e}"),
        };
        group.bench_function(format!("mask_320x256_{label}"), |b| {
            b.iter(|| {
                let mut t = RenderTarget::mask_only(&mut mask);
                let _ = r.render(black_box(&scene), &camera, &mut t);
            })
        });
        if simplify_m == 0.0 {
            let mut s = Scene::default();
            group.bench_function("scene_build", |bench| {
                bench.iter(|| {
                    let _ = builder.build_into(black_box(arms), None, &mut s);
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_masks, bench_urdf);
criterion_main!(benches);
