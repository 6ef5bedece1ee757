//! The calibration on a small synthetic dataset (3 videos × 8 frames at 320×256, the default kinematic error):
//! from the ground truth every video's simulated masks line up (median IoU ≥ 0.95, against 0.5–0.9 before);
//! impossible targets are refused with a warning and no correction; results do not depend on the worker count.

#![allow(clippy::unwrap_used)]

use std::sync::OnceLock;

use image::GrayImage;
use std::sync::Arc;

use kinseg_calibrate::{
    agreement, CalibrationOptions, Region, TargetSource, VideoCalibration, VideoCalibrator,
};
use kinseg_data::{generate, read_true_rig, Dataset, RenderedSimulation, SynthConfig, SynthJob};
use kinseg_render::SceneBuilder;

fn dataset() -> &'static (tempfile::TempDir, Dataset) {
    static DS: OnceLock<(tempfile::TempDir, Dataset)> = OnceLock::new();
    DS.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let cfg = SynthConfig {
            videos: 3,
            frames: 8,
            width: 320,
            height: 256,
            ..SynthConfig::default()
        };
        generate(dir.path(), &cfg, SynthJob::default(), &|| {}).unwrap();
        let ds = Dataset::open(dir.path()).unwrap();
        (dir, ds)
    })
}

fn calibrate(
    video: usize,
    targets: &[GrayImage],
    region: (u32, u32, u32, u32),
    workers: usize,
) -> VideoCalibration {
    let (_, ds) = dataset();
    let vc = VideoCalibrator {
        workers,
        ..VideoCalibrator::default()
    };
    vc.calibrate(
        &RenderedSimulation::new(),
        &ds.videos[video],
        targets,
        region,
    )
    .unwrap()
}

#[test]
fn from_the_ground_truth_every_video_lines_up() {
    let (dir, ds) = dataset();
    for (i, v) in ds.videos.iter().enumerate() {
        let (targets, region) = TargetSource::GroundTruth.load(v).unwrap();
        let c = calibrate(i, &targets, region, 0);
        assert!(
            c.calibration.accepted,
            "{}: {:?}",
            v.name, c.calibration.warnings
        );
        assert!(
            c.after.median >= 0.95 && c.after.median > c.before.median,
            "{}: {:.3} → {:.3}",
            v.name,
            c.before.median,
            c.after.median
        );
        // About as good as the true rig itself (the ground truth comes from a green-screen pass, so even the truth
        // is not 1): within 0.01 of its median IoU.
        let truth = read_true_rig(dir.path(), &v.name).unwrap().unwrap();
        let sim = RenderedSimulation::new();
        let (arm, model) = sim.tool();
        let builder = SceneBuilder::with_arm(truth, Arc::clone(arm), Arc::clone(model));
        let source = v.recording().unwrap();
        let camera = RenderedSimulation::camera_of(v).unwrap();
        let (w, h) = v.frame_size;
        let best = agreement(
            &builder,
            &source,
            &["PSM1", "PSM2"],
            &camera,
            &targets,
            Region::full(w as usize, h as usize),
        )
        .unwrap();
        assert!(
            c.after.median >= best.median - 0.01,
            "{}: {:.3} after calibration, {:.3} with the true rig",
            v.name,
            c.after.median,
            best.median
        );
        // The corrected rig file reads back to the same masks.
        let back =
            kinseg_kinematics::Rig::from_toml_str(&c.rig.to_toml_string(), "rig.toml").unwrap();
        for (arm, m) in &back.arms {
            let d = m.pose.inverse() * c.rig.arms[arm].pose;
            assert!(d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9);
        }
    }
}

#[test]
fn the_worker_count_does_not_change_the_result() {
    let (_, ds) = dataset();
    let (targets, region) = TargetSource::GroundTruth.load(&ds.videos[1]).unwrap();
    let a = calibrate(1, &targets, region, 1);
    let b = calibrate(1, &targets, region, 3);
    assert_eq!(a.calibration, b.calibration);
    assert_eq!(a.after, b.after);
}

#[test]
fn an_empty_target_is_refused() {
    let (_, ds) = dataset();
    let v = &ds.videos[0];
    let (w, h) = v.frame_size;
    let empty = vec![GrayImage::new(w, h); v.frames.len()];
    let c = calibrate(0, &empty, (0, 0, w, h), 0);
    assert!(!c.calibration.accepted);
    assert!(c.calibration.correction.arms.is_empty());
    assert!(
        c.calibration.warnings[0].contains("no tool pixels"),
        "{:?}",
        c.calibration.warnings
    );
    assert_eq!(c.rig, c.rig_before);
}

#[test]
fn another_videos_target_is_refused_and_never_wild() {
    let (_, ds) = dataset();
    let (targets, region) = TargetSource::GroundTruth.load(&ds.videos[2]).unwrap();
    let c = calibrate(0, &targets, region, 0);
    assert!(!c.calibration.accepted, "{:?}", c.calibration);
    assert!(!c.calibration.warnings.is_empty());
    assert_eq!(c.rig, c.rig_before);
    let o = CalibrationOptions::default();
    for f in c.calibration.fitted.arms.values() {
        let (t, r) = f.magnitude();
        assert!(
            t <= o.max_translation_mm + 1e-9 && r <= o.max_rotation_deg + 1e-9,
            "{t} mm {r}°"
        );
    }
}

#[test]
fn predictions_outside_the_region_do_not_count() {
    // A target that is the ground truth inside a region and garbage (all tool) outside it fits as the ground
    // truth does when only the region is scored.
    let (_, ds) = dataset();
    let v = &ds.videos[0];
    let (mut targets, _) = TargetSource::GroundTruth.load(v).unwrap();
    let (w, h) = v.frame_size;
    let region = (16, 12, w - 32, h - 24);
    let clean = calibrate(0, &targets, region, 0);
    for t in &mut targets {
        for (x, y, p) in t.enumerate_pixels_mut() {
            if x < 16 || y < 12 || x >= w - 16 || y >= h - 12 {
                p.0[0] = 255;
            }
        }
    }
    let noisy = calibrate(0, &targets, region, 0);
    assert_eq!(clean.calibration.fitted, noisy.calibration.fitted);
}
