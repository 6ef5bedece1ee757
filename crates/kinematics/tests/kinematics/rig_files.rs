//! Rigs from dVRK files: hand-eye registration results, console/system files, fixed set-up joints
//! (fixtures and the script that wrote them: `tests/fixtures/calibration/`).

use std::path::Path;

use kinseg_kinematics::rig_files::{rig_format, rig_from_dvrk_json_str, RigFormat};
use kinseg_kinematics::{MountFrame, Rig};
use nalgebra::Point3;

use crate::common::fixture;

fn assert_point(p: Point3<f64>, expected: [f64; 3], tol: f64) {
    for k in 0..3 {
        assert!(
            (p[k] - expected[k]).abs() < tol,
            "{p:?} vs expected {expected:?}"
        );
    }
}

/// SPEC §2 golden ECM joints (its tip pose is in `make_rig_files.py`).
const ECM_Q: [f64; 4] = [0.2, -0.3, 0.12, 0.4];

#[test]
fn registration_open_cv_puts_the_base_where_the_file_says() {
    let rig = Rig::from_file(&fixture("calibration/PSM1-registration-open-cv.json")).unwrap();
    assert_eq!(rig.arms["PSM1"].frame, MountFrame::Camera);
    // File: p_cv = RotZ(90°)·p + (0.02, −0.01, 0.12). By hand: (0.01, 0.02, 0.03) → (−0.02 + 0.02,
    // 0.01 − 0.01, 0.03 + 0.12) = (0, 0, 0.15); the base origin → the translation.
    for q in [None, Some(&ECM_Q)] {
        let t = rig.psm_base_in_camera_cv("PSM1", q).unwrap();
        assert_point(t * Point3::new(0.01, 0.02, 0.03), [0.0, 0.0, 0.15], 1e-12);
        assert_point(t * Point3::origin(), [0.02, -0.01, 0.12], 1e-12);
    }
    // In the dVRK camera frame (X left, Y up) the origin is (−0.02, 0.01, 0.12).
    let d = rig.psm_base_in_camera("PSM1", None).unwrap();
    assert_point(d * Point3::origin(), [-0.02, 0.01, 0.12], 1e-12);
}

#[test]
fn registration_dvrk_fragment_is_the_same_registration() {
    // The tool's dVRK file is `"base-frame": {…}` without braces, transform = diag(−1, −1, 1) · T_cv.
    let text = std::fs::read_to_string(fixture("calibration/PSM1-registration-dVRK.json")).unwrap();
    assert!(text.starts_with("\"base-frame\""));
    let rig = Rig::from_file(&fixture("calibration/PSM1-registration-dVRK.json")).unwrap();
    let t = rig.psm_base_in_camera_cv("PSM1", None).unwrap();
    assert_point(t * Point3::new(0.01, 0.02, 0.03), [0.0, 0.0, 0.15], 1e-12);
    assert_point(t * Point3::origin(), [0.02, -0.01, 0.12], 1e-12);
}

#[test]
fn registration_with_the_ecm_is_a_world_mount() {
    // measured_cp = ECM tip (SPEC golden pose at ECM_Q) · diag(−1, −1, 1) · T_cv: moving kinseg's ECM to ECM_Q
    // must give T_cv back (to the golden values' 6 decimals).
    let rig = Rig::from_file(&fixture("calibration/ecm/PSM2-registration-dVRK.json")).unwrap();
    assert_eq!(rig.arms["PSM2"].frame, MountFrame::World);
    let t = rig.psm_base_in_camera_cv("PSM2", Some(&ECM_Q)).unwrap();
    assert_point(t * Point3::new(0.01, 0.02, 0.03), [0.0, 0.0, 0.15], 2e-5);
    assert_point(t * Point3::origin(), [0.02, -0.01, 0.12], 2e-5);
}

#[test]
fn console_base_frames_relative_to_the_camera() {
    let rig = Rig::from_file(&fixture("calibration/console-fixed-camera.json")).unwrap();
    // PSM3 (base frame from the SUJ component) is skipped, MTMR is not a PSM.
    assert_eq!(rig.arms.keys().collect::<Vec<_>>(), ["PSM1", "PSM2"]);
    assert!(rig.arms.values().all(|m| m.frame == MountFrame::Camera));
    let p = Point3::new(0.01, 0.02, 0.03);
    // PSM1, by hand: R·p + t = (0.01 − 0.2, −0.866025404·0.02 + 0.5·0.03, −0.5·0.02 − 0.866025404·0.03)
    // = (−0.19, −0.00232050808, −0.03598076212) in the dVRK camera; OpenCV negates x and y.
    let t1 = rig.psm_base_in_camera_cv("PSM1", None).unwrap();
    assert_point(t1 * p, [0.19, 0.002_320_508_08, -0.035_980_762_12], 1e-9);
    // PSM2 ("left_camera"): (0.01 + 0.2, −0.866025404·0.02 − 0.5·0.03, 0.5·0.02 − 0.866025404·0.03)
    // = (0.21, −0.03232050808, −0.01598076212) → OpenCV (−0.21, 0.03232050808, −0.01598076212).
    let t2 = rig.psm_base_in_camera_cv("PSM2", Some(&ECM_Q)).unwrap();
    assert_point(t2 * p, [-0.21, 0.032_320_508_08, -0.015_980_762_12], 1e-9);
    // An MTM's base frame (here a 1.x one in millimetres) is not read at all.
    let text = "{\"arms\": [{\"name\": \"MTMR\", \"type\": \"MTM\", \"base-frame\": {\"reference-frame\": \"HRSV\", \
                \"transform\": [[1, 0, 0, 180], [0, 1, 0, 400], [0, 0, 1, 475], [0, 0, 0, 1]]}}, {\"name\": \"PSM1\", \
                \"base-frame\": {\"reference-frame\": \"ECM\", \"transform\": [[1, 0, 0, 0.1], [0, 1, 0, 0], [0, 0, 1, 0], \
                [0, 0, 0, 1]]}}]}";
    let rig = rig_from_dvrk_json_str(text, "c.json", None).unwrap();
    let t = rig.psm_base_in_camera_cv("PSM1", None).unwrap();
    assert_point(t * Point3::origin(), [-0.1, 0.0, 0.0], 1e-12);
}

#[test]
fn system_and_suj_fixed_files_equal_the_same_rig_in_toml() {
    let toml = r#"
[ecm_base_in_world]
rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
translation_m = [0.0, 0.5, 0.8]
[arms.PSM1]
frame = "world"
rotation = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
translation_m = [0.3, 0.4, 0.6]
"#;
    let expected = Rig::from_toml_str(toml, "same.toml").unwrap();
    for name in ["calibration/system-cart.json", "calibration/suj-fixed.json"] {
        let rig = Rig::from_file(&fixture(name)).unwrap();
        assert_eq!(rig.arms.len(), 1, "{name}");
        assert_eq!(rig.arms["PSM1"].frame, MountFrame::World, "{name}");
        for q in [[0.0; 4], ECM_Q] {
            let a = rig.psm_base_in_camera_cv("PSM1", Some(&q)).unwrap();
            let b = expected.psm_base_in_camera_cv("PSM1", Some(&q)).unwrap();
            assert!(
                (a.to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-12,
                "{name}"
            );
        }
    }
}

#[test]
fn bad_files_name_the_file_the_key_and_the_value() {
    let reg = |transform: &str| {
        format!(
            "{{\"base-frame\": {{\"reference-frame\": \"camera\", \"transform\": {transform}}}}}"
        )
    };
    let name = Some("PSM1-registration-open-cv.json");
    let cases: Vec<(String, Option<&str>, &[&str])> = vec![
        (
            reg("[[0, -1, 0, 20.0], [1, 0, 0, -10.0], [0, 0, 1, 120.0], [0, 0, 0, 1]]"),
            name,
            &["r.json", "transform", "120", "millimetres"],
        ),
        (
            reg("[[0, -1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]"),
            name,
            &["last row", "[0, 0, 0, 1]"],
        ),
        (
            reg("[[1, 1, 0, 0], [1, 0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]"),
            name,
            &["rotation matrix"],
        ),
        (reg("[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]"), name, &["4×4"]),
        (reg("[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, \"x\"], [0, 0, 0, 1]]"), name, &["[2][3]", "\"x\""]),
        (
            reg("[[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]"),
            Some("registration.json"),
            &["\"registration.json\"", "PSM1/PSM2/PSM3"],
        ),
        ("{\"base-frame\": {\"reference-frame\": \"camera\"}}".into(), name, &["base-frame", "missing \"transform\""]),
        (
            "{\"arms\": [{\"name\": \"PSM1\", \"type\": \"PSM\", \"base_frame\": {\"reference_frame\": \"HRSV\", \
             \"transform\": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}}]}"
                .into(),
            None,
            &["PSM1", "\"HRSV\"", "ECM"],
        ),
        (
            "{\"arms\": [{\"name\": \"PSM1\", \"base_frame\": {\"transform\": [[1, 0, 0, 0], [0, 1, 0, 0], \
             [0, 0, 1, 0], [0, 0, 0, 1]]}}]}"
                .into(),
            None,
            &["arms[0] (PSM1).base_frame", "reference_frame"],
        ),
        ("{\"arms\": [{\"name\": \"MTMR\", \"type\": \"MTM\"}]}".into(), None, &["no PSM"]),
        ("{\"arms\": [{\"type\": \"PSM\"}]}".into(), None, &["arms[0]", "\"name\""]),
        ("{\"arms\": [\n  {\"name\": \"PSM1\",, }]}".into(), None, &["r.json:2:", "invalid JSON"]),
        ("{\"io\": {}}".into(), None, &["no \"arms\""]),
        ("[1, 2]".into(), None, &["JSON object"]),
    ];
    for (text, file_name, needles) in cases {
        let err = rig_from_dvrk_json_str(&text, "r.json", file_name)
            .unwrap_err()
            .to_string();
        for n in needles {
            assert!(err.contains(n), "{n:?} not in {err:?}");
        }
    }
}

#[test]
fn formats_by_extension_and_content() {
    assert_eq!(rig_format(Path::new("r.toml"), "{"), RigFormat::Toml);
    assert_eq!(rig_format(Path::new("r.JSON"), ""), RigFormat::DvrkJson);
    assert_eq!(
        rig_format(Path::new("r"), "// c\n{\"arms\": []}"),
        RigFormat::DvrkJson
    );
    assert_eq!(
        rig_format(Path::new("r"), "\"base-frame\": {}"),
        RigFormat::DvrkJson
    );
    assert_eq!(
        rig_format(Path::new("r"), "scope = \"up\""),
        RigFormat::Toml
    );
}
