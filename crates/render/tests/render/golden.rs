//! Golden images: part-label renders (0/10/20/30) of a few poses at 320×256, compared with the PNGs committed in
//! `tests/golden/`. Regenerate them only on purpose: `KINSEG_BLESS=1 cargo test -p kinseg-render --test render
//! golden`, then look at the new images before committing.

use std::path::PathBuf;
use std::sync::Arc;

use image::GrayImage;
use kinseg_kinematics::{Psm, Rig};
use kinseg_render::{
    Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, SceneBuilder, ToolModel,
};

struct Pose {
    name: &'static str,
    arms: &'static [(&'static str, &'static [f64])],
    ecm_q: Option<[f64; 4]>,
    supersample: u32,
}

const POSES: &[Pose] = &[
    Pose {
        name: "psm1_centre",
        arms: &[("PSM1", &[0.75, 0.0, 0.16, 0.0, 0.0, 0.0])],
        ecm_q: None,
        supersample: 1,
    },
    Pose {
        name: "psm2_centre",
        arms: &[("PSM2", &[-0.65, -0.05, 0.16, 0.0, 0.0, 0.0])],
        ecm_q: None,
        supersample: 1,
    },
    Pose {
        name: "both_wrists_jaws_open",
        arms: &[
            ("PSM1", &[0.5, 0.3, 0.13, 1.0, 0.6, -0.5, 0.9]),
            ("PSM2", &[-0.4, -0.3, 0.11, -0.7, -0.5, 0.8, 0.4]),
        ],
        ecm_q: None,
        supersample: 1,
    },
    Pose {
        name: "ecm_moved_supersampled",
        arms: &[
            ("PSM1", &[0.7, -0.1, 0.15, 0.3, 0.2, 0.2, 0.3]),
            ("PSM2", &[-0.6, 0.1, 0.14, -0.3, -0.2, -0.4, 0.0]),
        ],
        ecm_q: Some([0.05, -0.1, 0.02, 0.2]),
        supersample: 2,
    },
];

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("golden")
}

#[test]
fn golden_label_images() {
    let bless = std::env::var_os("KINSEG_BLESS").is_some_and(|v| v == "1");
    let camera = Camera::default().resized(320, 256).unwrap();
    let builder = SceneBuilder::new(
        Rig::default(),
        Psm::large_needle_driver(),
        Arc::new(ToolModel::large_needle_driver()),
    );
    let mut failures = Vec::new();
    for pose in POSES {
        let scene = builder.build(pose.arms, pose.ecm_q.as_ref()).unwrap();
        let options = RasterOptions {
            supersample: pose.supersample,
            ..RasterOptions::default()
        };
        let mut renderer = Rasteriser::new(options).unwrap();
        let mut mask = GrayImage::new(camera.width_px, camera.height_px);
        let mut labels = GrayImage::new(camera.width_px, camera.height_px);
        renderer
            .render(
                &scene,
                &camera,
                &mut RenderTarget {
                    mask: &mut mask,
                    labels: Some(&mut labels),
                    depth_m: None,
                },
            )
            .unwrap();
        assert!(
            mask.iter()
                .zip(labels.iter())
                .all(|(m, l)| (*m == 255) == (*l != 0)),
            "{}",
            pose.name
        );
        assert!(
            labels.iter().any(|v| *v != 0),
            "{}: empty render",
            pose.name
        );
        let path = golden_dir().join(format!("{}.png", pose.name));
        if bless {
            std::fs::create_dir_all(golden_dir()).unwrap();
            labels.save(&path).unwrap();
            println!("blessed {}", path.display());
            continue;
        }
        let expected = match image::open(&path) {
            Ok(img) => img.into_luma8(),
            Err(e) => {
                failures.push(format!(
                    "{}: {e} (run with KINSEG_BLESS=1 to create it)",
                    path.display()
                ));
                continue;
            }
        };
        assert_eq!(
            expected.dimensions(),
            labels.dimensions(),
            "{}",
            path.display()
        );
        let differ = expected
            .iter()
            .zip(labels.iter())
            .filter(|(a, b)| a != b)
            .count();
        println!("{}: {differ} pixels differ", pose.name);
        // Exact on one platform; a few pixels of slack for libm differences in sin/cos elsewhere.
        if differ > 8 {
            let actual = std::env::temp_dir().join(format!("kinseg-golden-{}.png", pose.name));
            let _ = labels.save(&actual);
            failures.push(format!(
                "{}: {differ} pixels differ (actual written to {})",
                path.display(),
                actual.display()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "golden images differ:\n{}",
        failures.join("\n")
    );
}
