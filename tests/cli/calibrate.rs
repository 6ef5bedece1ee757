//! `kinseg calibrate` end to end on small synthetic datasets: fitting to the ground truth raises every video's
//! IoU and writes a rig that `kinseg render` draws in agreement with the ground truth; targets no base error can
//! explain (empty masks, another video's masks) are refused with a warning and leave the rig uncorrected; missing
//! files and bad options are clear errors; the same seed gives the same rig.toml byte for byte.

#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::Path;

use kinseg_kinematics::Rig;

use crate::common::{kinseg, s, synth_dataset};

/// The small dataset of these tests: 3 videos × 8 frames of 320×256 (seed 5).
fn dataset(dir: &Path) -> std::path::PathBuf {
    let data = dir.join("data");
    synth_dataset(&data, 3, 8, "320x256", 5);
    data
}

/// `kinseg calibrate --data DATA --target TARGET --out OUT extra…`: (exit code, stdout, stderr).
fn calibrate(data: &Path, target: &str, out: &Path, extra: &[&str]) -> (i32, String, String) {
    let (data, out) = (s(data), s(out));
    let mut args = vec![
        "calibrate",
        "--data",
        &data,
        "--target",
        target,
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    kinseg(&args)
}

/// `summary.csv` as rows of column → cell.
fn summary(out: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            assert_eq!(cells.len(), header.len(), "{l}");
            header
                .iter()
                .zip(cells)
                .map(|(h, c)| (h.to_string(), c.to_string()))
                .collect()
        })
        .collect()
}

/// Asserts that two rigs place every arm at the same pose with the same joint offsets (to rounding: a rig
/// written and read again keeps its poses to about 1e-15).
fn assert_same_rig(a: &Rig, b: &Rig, what: &str) {
    assert_eq!(
        a.arms.keys().collect::<Vec<_>>(),
        b.arms.keys().collect::<Vec<_>>(),
        "{what}"
    );
    for (name, ma) in &a.arms {
        let mb = &b.arms[name];
        assert_eq!(ma.frame, mb.frame, "{what}: {name}");
        let dt = (ma.pose.translation.vector - mb.pose.translation.vector).norm();
        let dr = ma.pose.rotation.angle_to(&mb.pose.rotation);
        assert!(
            dt < 1e-12 && dr < 1e-12,
            "{what}: {name} moved by {dt} m, {dr} rad"
        );
        for (x, y) in ma.joint_offsets.iter().zip(&mb.joint_offsets) {
            assert!(
                (x - y).abs() < 1e-12,
                "{what}: {name} joint offsets {:?} vs {:?}",
                ma.joint_offsets,
                mb.joint_offsets
            );
        }
    }
}

/// Binary IoU of two masks (non-zero = tool); `None` when both are empty.
fn iou(a: &image::GrayImage, b: &image::GrayImage) -> Option<f64> {
    assert_eq!(a.dimensions(), b.dimensions());
    let (mut i, mut u) = (0usize, 0usize);
    for (x, y) in a.as_raw().iter().zip(b.as_raw()) {
        i += usize::from(*x != 0 && *y != 0);
        u += usize::from(*x != 0 || *y != 0);
    }
    (u > 0).then(|| i as f64 / u as f64)
}

/// `kinseg render` of video `v`'s recorded kinematics and camera with `rig` into `out`.
fn render_with_rig(v: &Path, rig: &Path, out: &Path) {
    let files = [
        s(&v.join("kinematics/psm1.txt")),
        s(&v.join("kinematics/psm2.txt")),
        s(&v.join("kinematics/ecm.txt")),
        s(rig),
        s(&v.join("camera.toml")),
        s(out),
    ];
    let (code, _, err) = kinseg(&[
        "render",
        "--psm1",
        &files[0],
        "--psm2",
        &files[1],
        "--ecm",
        &files[2],
        "--rig",
        &files[3],
        "--camera",
        &files[4],
        "--layout",
        "joints-by-rows",
        "--out",
        &files[5],
    ]);
    assert_eq!(code, 0, "{}: {err}", rig.display());
}

fn median(v: Vec<f64>) -> f64 {
    kinseg_calibrate::median(&v)
}

const VIDEOS: [&str; 3] = ["video01", "video02", "video03"];

#[test]
fn fitting_the_ground_truth_raises_every_video_and_render_draws_the_corrected_rig() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path());
    let cal = dir.path().join("cal");
    let (code, out, err) = calibrate(&data, "ground-truth", &cal, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("warning"), "{err}");
    // A synthetic dataset: the corrected bases are scored against the true rigs.
    assert!(out.contains("against the true rigs"), "{out}");
    let rows = summary(&cal);
    assert_eq!(rows.len(), 3);
    for (row, video) in rows.iter().zip(VIDEOS) {
        assert_eq!(row["video"], video);
        assert_eq!(row["arms"], "2");
        assert_eq!(row["accepted"], "true", "{row:?}");
        let before: f64 = row["median_iou_before"].parse().unwrap();
        let after: f64 = row["median_iou_after"].parse().unwrap();
        assert!(
            after >= 0.95 && after > before,
            "{video}: {before} → {after}"
        );
        for col in ["psm1_error_mm", "psm2_raw_error_deg"] {
            assert!(
                row[col].parse::<f64>().unwrap().is_finite(),
                "{video} {col}: {row:?}"
            );
        }
        assert!(out.contains(&format!("{video}: median IoU")), "{out}");

        // The corrected rig reads, moved its bases, and kinseg render draws it in agreement with the ground
        // truth (the IoU computed here from the rendered PNGs, not taken from the command).
        let v = data.join(video);
        let rig_path = cal.join(video).join("rig.toml");
        let fitted = Rig::from_file(&rig_path).unwrap();
        let original = Rig::from_file(&v.join("rig.toml")).unwrap();
        let moved = fitted.arms["PSM1"].pose.translation.vector
            - original.arms["PSM1"].pose.translation.vector;
        assert!(moved.norm() > 1e-5, "{video}: PSM1 not corrected");
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(cal.join(video).join("calibration.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(json["calibration"]["accepted"], true);
        // The ground truth's prior weight, recorded with the other settings.
        assert_eq!(
            json["options"]["prior_weight"],
            kinseg_calibrate::PRIOR_WEIGHT_GROUND_TRUTH
        );
        assert_eq!(json["options"]["dof"], "base");
        let rendered = dir.path().join(format!("render_{video}"));
        render_with_rig(&v, &rig_path, &rendered);
        let (mut ious_after, mut ious_before) = (Vec::new(), Vec::new());
        for f in 0..8 {
            let name = format!("{f:03}.png");
            let gt = image::open(v.join("ground_truth").join(&name))
                .unwrap()
                .into_luma8();
            let r = image::open(rendered.join(&name)).unwrap().into_luma8();
            let sim = image::open(v.join("simulation").join(&name))
                .unwrap()
                .into_luma8();
            ious_after.extend(iou(&r, &gt));
            ious_before.extend(iou(&sim, &gt));
        }
        let (b, a) = (median(ious_before), median(ious_after));
        assert!(
            a >= 0.95 && a > b,
            "{video}: rendered with the corrected rig {b} → {a}"
        );
        // The command's own full-resolution median is the same computation.
        assert!(
            (a - after).abs() < 1e-3,
            "{video}: {a} vs the summary's {after}"
        );
    }
}

#[test]
fn the_same_seed_gives_the_same_rig_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path());
    let mut rigs = Vec::new();
    for run in ["a", "b"] {
        let cal = dir.path().join(run);
        let (code, _, err) = calibrate(
            &data,
            "ground-truth",
            &cal,
            &[
                "--video",
                "video02",
                "--width-px",
                "160",
                "--dof",
                "base+joints",
                "--seed",
                "7",
            ],
        );
        assert_eq!(code, 0, "{err}");
        assert!(
            !cal.join("video01").exists(),
            "--video calibrates only that video"
        );
        rigs.push(std::fs::read(cal.join("video02").join("rig.toml")).unwrap());
    }
    assert!(
        rigs[0] == rigs[1],
        "two runs with seed 7 wrote different rig.toml files"
    );
    let text = String::from_utf8(rigs.swap_remove(0)).unwrap();
    assert!(
        text.contains("joint_offsets"),
        "base+joints writes the fitted joint offsets:\n{text}"
    );
}

#[test]
fn targets_no_base_error_explains_are_refused_and_leave_the_rig_uncorrected() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path());

    // All-zero masks: nothing to align to.
    let zeros = dir.path().join("zeros");
    let empty = image::GrayImage::new(320, 256);
    for video in VIDEOS {
        std::fs::create_dir_all(zeros.join(video)).unwrap();
        for f in 0..8 {
            empty
                .save(zeros.join(video).join(format!("{f:03}.png")))
                .unwrap();
        }
    }
    // Each video's target is another video's ground truth: tools where these kinematics put none.
    let swapped = dir.path().join("swapped");
    for (video, other) in VIDEOS.iter().zip(["video02", "video03", "video01"]) {
        std::fs::create_dir_all(swapped.join(video)).unwrap();
        for f in 0..8 {
            let name = format!("{f:03}.png");
            std::fs::copy(
                data.join(other).join("ground_truth").join(&name),
                swapped.join(video).join(&name),
            )
            .unwrap();
        }
    }

    for (target, what) in [
        (&zeros, "all-zero masks"),
        (&swapped, "another video's ground truth"),
    ] {
        let cal = dir.path().join(format!(
            "cal_{}",
            target.file_name().unwrap().to_string_lossy()
        ));
        let (code, _, err) = calibrate(&data, &s(target), &cal, &["--width-px", "160"]);
        assert_eq!(
            code, 0,
            "{what}: a refused calibration is not an error: {err}"
        );
        for (row, video) in summary(&cal).iter().zip(VIDEOS) {
            assert!(
                err.contains(&format!("warning: {video}: ")),
                "{what}: no warning for {video}: {err}"
            );
            assert_eq!(row["accepted"], "false", "{what}: {row:?}");
            let written = Rig::from_file(&cal.join(video).join("rig.toml")).unwrap();
            let original = Rig::from_file(&data.join(video).join("rig.toml")).unwrap();
            assert_same_rig(&written, &original, &format!("{what}: {video}"));
            // What the search found stays inside the bounds (25 mm, 10°), kept or not.
            let json: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(cal.join(video).join("calibration.json")).unwrap(),
            )
            .unwrap();
            // Predictions (a folder of masks): the stronger prior.
            assert_eq!(
                json["options"]["prior_weight"],
                kinseg_calibrate::PRIOR_WEIGHT
            );
            let arms = json["calibration"]["fitted"]["arms"].as_object().unwrap();
            for (arm, c) in arms {
                let norm = |key: &str| {
                    c[key]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|v| v.as_f64().unwrap().powi(2))
                        .sum::<f64>()
                        .sqrt()
                };
                let (t_mm, r_deg) = (norm("translation_mm"), norm("rotation_deg"));
                assert!(
                    t_mm <= 25.0 + 1e-9 && r_deg <= 10.0 + 1e-9,
                    "{what}: {video} {arm}: {t_mm} mm {r_deg}°"
                );
            }
        }
        if target == &zeros {
            assert!(err.contains("no tool pixels"), "{err}");
        }
    }
}

#[test]
fn a_missing_target_or_a_bad_option_is_a_clear_error() {
    let dir = tempfile::tempdir().unwrap();
    let data = dataset(dir.path());
    let pred = dir.path().join("pred");
    for video in VIDEOS {
        let d = pred.join(video);
        std::fs::create_dir_all(&d).unwrap();
        for f in 0..8 {
            let name = format!("{f:03}.png");
            std::fs::copy(
                data.join(video).join("ground_truth").join(&name),
                d.join(&name),
            )
            .unwrap();
        }
    }
    let missing = pred.join("video03").join("005.png");
    std::fs::remove_file(&missing).unwrap();
    let cal = dir.path().join("cal");
    let (code, _, err) = calibrate(&data, &s(&pred), &cal, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains(&s(&missing)) && err.contains("video03"),
        "{err}"
    );
    // Checked before anything is fitted.
    assert!(!cal.join("video01").exists());

    let (code, _, err) = calibrate(&data, "ground-truth", &cal, &["--dof", "nonsense"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("nonsense") && err.contains("base+joints"),
        "{err}"
    );

    let (code, _, err) = calibrate(&data, "ground-truth", &cal, &["--video", "video09"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("video09") && err.contains("video01, video02, video03"),
        "{err}"
    );

    let (code, _, err) = calibrate(&data, "ground-truth", &cal, &["--arms", "psm7"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("PSM7") && err.contains("video01"), "{err}");

    let (code, _, err) = calibrate(&data, &s(&dir.path().join("nowhere")), &cal, &[]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("nowhere"), "{err}");

    let (code, _, err) = calibrate(&data, "ground-truth", &cal, &["--prior-weight=-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("prior weight -1") && err.contains("non-negative"),
        "{err}"
    );
    assert!(!cal.join("video01").exists());
}

/// Issue 16's acceptance on the README's dataset (`kinseg synth --videos 4 --frames 40`, 720×576, seed 0), from the
/// ground truth with `--dof base+joints`: every video's median IoU ≥ 0.95, the true base recovered to < 1 mm and
/// < 0.3° (median over the 8 arms, and over the videos of each video's mean of its two arms), and the joint-zero
/// offsets closer to the truth than the recorded zeros are (median absolute error below the median true offset).
/// About 2 minutes with the test profile: `cargo test --test cli -- --ignored calibrate::`.
#[test]
#[ignore = "end to end on 4 videos × 40 frames at 720×576 (about 2 minutes)"]
fn from_the_ground_truth_base_and_joints_recover_the_true_rig() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    synth_dataset(&data, 4, 40, "720x576", 0);
    let cal = dir.path().join("cal");
    let (code, _, err) = calibrate(&data, "ground-truth", &cal, &["--dof", "base+joints"]);
    assert_eq!(code, 0, "{err}");
    let rows = summary(&cal);
    assert_eq!(rows.len(), 4);
    let cell = |row: &BTreeMap<String, String>, col: &str| -> f64 { row[col].parse().unwrap() };
    let (mut mm, mut deg, mut video_mm, mut video_deg) = (vec![], vec![], vec![], vec![]);
    let (mut j2_err, mut j3_err, mut j2_true, mut j3_true) = (vec![], vec![], vec![], vec![]);
    for row in &rows {
        let video = &row["video"];
        assert!(cell(row, "median_iou_after") >= 0.95, "{row:?}");
        let truth = Rig::from_file(&data.join(video).join("rig_true.toml")).unwrap();
        for (i, arm) in ["psm1", "psm2"].iter().enumerate() {
            mm.push(cell(row, &format!("{arm}_error_mm")));
            deg.push(cell(row, &format!("{arm}_error_deg")));
            j2_err.push(cell(row, &format!("{arm}_joint2_error_deg")).abs());
            j3_err.push(cell(row, &format!("{arm}_joint3_error_mm")).abs());
            let o = truth.arms[["PSM1", "PSM2"][i]].joint_offsets;
            j2_true.push(o[1].to_degrees().abs());
            j3_true.push((o[2] * 1e3).abs());
        }
        video_mm.push((mm[mm.len() - 2] + mm[mm.len() - 1]) / 2.0);
        video_deg.push((deg[deg.len() - 2] + deg[deg.len() - 1]) / 2.0);
    }
    let (mm, deg, video_mm, video_deg) =
        (median(mm), median(deg), median(video_mm), median(video_deg));
    assert!(
        mm < 1.0 && video_mm < 1.0,
        "base translation error {mm} mm (per video {video_mm} mm)"
    );
    assert!(
        deg < 0.3 && video_deg < 0.3,
        "base rotation error {deg}° (per video {video_deg}°)"
    );
    let (j2_err, j2_true) = (median(j2_err), median(j2_true));
    let (j3_err, j3_true) = (median(j3_err), median(j3_true));
    assert!(
        j2_err < j2_true,
        "joint 2: error {j2_err}° against true offsets of {j2_true}°"
    );
    assert!(
        j3_err < j3_true,
        "joint 3: error {j3_err} mm against true offsets of {j3_true} mm"
    );
}
