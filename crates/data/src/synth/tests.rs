//! `rig_true.toml`: the truth a calibration should recover, checked by rendering the recorded kinematics with it.

use std::sync::Arc;

use kinseg_kinematics::{Psm, Rig};
use kinseg_render::ToolModel;
use kinseg_render::{
    Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder,
};

use crate::manifest::{read_gray, Dataset};
use crate::truth::{read_true_rig, true_rig_path, TRUE_RIG_FILE};
use crate::{generate, SynthConfig, SynthJob};

/// Per-frame IoU of masks rendered from `video`'s recorded kinematics with `rig` against its ground truth
/// (frames where either mask has tool pixels).
fn ious_with(ds: &Dataset, video: usize, rig: &Rig) -> Vec<f64> {
    let v = &ds.videos[video];
    let recording = v.recording().unwrap();
    let cam = Camera::from_toml_file(v.camera.as_ref().unwrap()).unwrap();
    let builder = SceneBuilder::new(
        rig.clone(),
        Psm::large_needle_driver(),
        Arc::new(ToolModel::large_needle_driver()),
    );
    let mut raster = Rasteriser::new(RasterOptions::default()).unwrap();
    let mut scene = Scene::default();
    let (w, h) = v.frame_size;
    let mut mask = vec![0u8; (w * h) as usize];
    let mut ious = Vec::new();
    for (f, record) in v.frames.iter().enumerate() {
        builder
            .build_step_into(&recording, f, &["PSM1", "PSM2"], &mut scene)
            .unwrap();
        raster
            .render(&scene, &cam, &mut RenderTarget::mask_only(&mut mask))
            .unwrap();
        let gt = read_gray(&record.ground_truth[0]).unwrap();
        let (mut inter, mut union) = (0usize, 0usize);
        for (a, b) in mask.iter().zip(gt.iter()) {
            inter += usize::from(*a != 0 && *b != 0);
            union += usize::from(*a != 0 || *b != 0);
        }
        if union > 0 {
            ious.push(inter as f64 / union as f64);
        }
    }
    ious
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn the_true_rig_aligns_the_recorded_kinematics_with_the_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = SynthConfig {
        videos: 3,
        frames: 16,
        width: 320,
        height: 256,
        ..SynthConfig::default()
    };
    generate(dir.path(), &cfg, SynthJob::default(), &|| {}).unwrap();
    let ds = Dataset::open(dir.path()).unwrap();
    let manifest = std::fs::read_to_string(dir.path().join("manifest.toml")).unwrap();
    assert!(
        !manifest.contains(TRUE_RIG_FILE),
        "methods must not find the truth through the manifest"
    );
    for (i, v) in ds.videos.iter().enumerate() {
        assert!(true_rig_path(dir.path(), &v.name).is_file());
        let truth = read_true_rig(dir.path(), &v.name).unwrap().unwrap();
        let nominal = Rig::from_toml_file(v.rig.as_ref().unwrap()).unwrap();
        // Every arm has offsets (the bias of joints 1–6 is a draw, never exactly 0) and the bases differ.
        for arm in ["PSM1", "PSM2"] {
            assert!(truth.arms[arm].has_joint_offsets(), "{}: {arm}", v.name);
            assert!(!nominal.arms[arm].has_joint_offsets());
            assert_ne!(truth.arms[arm].pose, nominal.arms[arm].pose);
        }
        let with_truth = ious_with(&ds, i, &truth);
        let with_nominal = ious_with(&ds, i, &nominal);
        assert!(!with_truth.is_empty(), "{}: no tool in any frame", v.name);
        // Measured (seed 0, 3 videos × 16 frames of 320×256), per video min / median IoU over frames:
        //   rig_true.toml: 0.9834 / 0.9924, 0.9876 / 0.9921, 0.9796 / 0.9934 (not 1: the ground truth is the
        //     green-screen pass, and the recorded values keep their encoder noise);
        //   rig.toml:      0.6154 / 0.6530, 0.8820 / 0.9307, 0.5228 / 0.5450 (the known misalignment).
        let worst = with_truth.iter().copied().fold(f64::INFINITY, f64::min);
        let m = median(with_nominal);
        assert!(
            worst >= 0.97,
            "{}: a frame's IoU with the true rig is {worst}",
            v.name
        );
        assert!(
            (0.5..=0.95).contains(&m) && m < worst,
            "{}: median IoU with rig.toml {m}, worst frame with the true rig {worst}",
            v.name
        );
    }
}

#[test]
fn no_true_rig_is_none() {
    let dir = tempfile::tempdir().unwrap();
    assert!(read_true_rig(dir.path(), "video01").unwrap().is_none());
    std::fs::create_dir_all(dir.path().join("video01")).unwrap();
    std::fs::write(true_rig_path(dir.path(), "video01"), "scope = 3\n").unwrap();
    let e = read_true_rig(dir.path(), "video01")
        .unwrap_err()
        .to_string();
    assert!(e.contains("rig_true.toml:1:"), "{e}");
}
