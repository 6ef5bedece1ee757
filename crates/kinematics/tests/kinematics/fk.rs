//! Forward kinematics against SPEC §2's golden values and the independent numpy reference
//! (`tests/fixtures/fk/make_fk_fixture.py` → `fk_reference.json`).

use kinseg_kinematics::{ecm, JointKind, KinematicsError, Psm, PsmFrames, Scope};

use crate::common::{assert_pose, fixture, matrix4, max_diff, vec_f64};

fn reference() -> serde_json::Value {
    let text = std::fs::read_to_string(fixture("fk/fk_reference.json")).expect("fixture");
    serde_json::from_str(&text).expect("json")
}

#[test]
fn psm_golden_values_from_spec() {
    let psm = Psm::large_needle_driver();
    let tip = psm.tip(&[0.0; 6]).unwrap();
    assert_pose(&tip, [0.0, 0.0, 0.0065], None, 1e-5);
    // SPEC's q = 0 rotation is the ideal (π/2) one; with cisst's snapped alpha and the literal 1.5708 offsets,
    // entries (1,2) and (2,0) are 7.346e-6 (numpy, fixtures/cisst_fk/cisst_fk.json, case q = 0).
    assert_pose(
        &tip,
        [0.0, 0.0, 0.0065],
        Some([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
        1e-5,
    );
    let tip = psm.tip(&[0.0, 0.0, 0.12, 0.0, 0.0, 0.0]).unwrap();
    assert_pose(&tip, [0.0, 0.0, -0.1135], None, 1e-5);
    let tip = psm.tip(&[0.3, -0.2, 0.15, 0.5, -0.4, 0.6]).unwrap();
    assert_pose(
        &tip,
        [0.042795, 0.031415, -0.132593],
        Some([
            [0.261610, 0.475175, 0.840100],
            [0.714825, -0.680242, 0.162158],
            [0.648525, 0.558103, -0.517625],
        ]),
        1e-5,
    );
}

#[test]
fn ecm_golden_value_from_spec() {
    let cam = ecm(Scope::Straight)
        .forward(&[0.2, -0.3, 0.12, 0.4])
        .unwrap();
    assert_pose(
        &cam,
        [0.022909, 0.035670, -0.113010],
        Some([
            [0.925564, -0.327578, 0.189799],
            [-0.372025, -0.879922, 0.295524],
            [0.070202, -0.344136, -0.936292],
        ]),
        1e-5,
    );
}

#[test]
fn psm_matches_numpy_reference_tip_frames_and_blades() {
    let reference = reference();
    let cases = reference["psm"].as_array().unwrap();
    assert!(cases.len() >= 20);
    let psm = Psm::large_needle_driver();
    let mut frames = PsmFrames::default();
    for case in cases {
        let mut q = vec_f64(&case["q"]);
        let tip = psm.tip(&q).unwrap();
        assert!(
            max_diff(&tip, &matrix4(&case["tip"])) < 1e-9,
            "tip at q = {q:?}"
        );
        // The jaw is accepted as a 7th value and does not move the tip.
        q.push(case["jaw"].as_f64().unwrap());
        assert!(max_diff(&psm.tip(&q).unwrap(), &matrix4(&case["tip"])) < 1e-9);
        psm.frames_into(&q, &mut frames).unwrap();
        assert_eq!(frames.links.len(), 6);
        for (k, f) in frames.links.iter().enumerate() {
            assert!(
                max_diff(f, &matrix4(&case["frames"][k])) < 1e-9,
                "frame {} at q = {q:?}",
                k + 1
            );
        }
        assert!(max_diff(&frames.tip, &matrix4(&case["tip"])) < 1e-9);
        assert!(max_diff(&frames.blades[0], &matrix4(&case["blade1"])) < 1e-9);
        assert!(max_diff(&frames.blades[1], &matrix4(&case["blade2"])) < 1e-9);
    }
}

#[test]
fn ecm_matches_numpy_reference_for_every_scope() {
    let reference = reference();
    for scope in [Scope::Straight, Scope::Up, Scope::Down] {
        let chain = ecm(scope);
        let cases: Vec<_> = reference["ecm"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| c["scope"] == scope.name())
            .collect();
        assert!(
            cases.len() >= 20,
            "{} cases for scope {}",
            cases.len(),
            scope.name()
        );
        for case in cases {
            let q = vec_f64(&case["q"]);
            let tip = chain.forward(&q).unwrap();
            assert!(
                max_diff(&tip, &matrix4(&case["tip"])) < 1e-9,
                "{} scope at q = {q:?}",
                scope.name()
            );
            let m = chain.forward_matrix(&q).unwrap();
            assert!((m - matrix4(&case["tip"])).abs().max() < 1e-9);
        }
    }
}

#[test]
fn thirty_degree_scopes_tilt_the_view_by_thirty_degrees() {
    let q = [0.1, 0.2, 0.05, -0.3];
    let straight = ecm(Scope::Straight).forward(&q).unwrap();
    for scope in [Scope::Up, Scope::Down] {
        let tilted = ecm(scope).forward(&q).unwrap();
        let angle = straight.rotation.angle_to(&tilted.rotation);
        assert!(
            (angle - 30f64.to_radians()).abs() < 1e-12,
            "{}: {angle}",
            scope.name()
        );
        assert!((straight.translation.vector - tilted.translation.vector).norm() < 1e-15);
    }
}

#[test]
fn jaw_opening_is_symmetric_about_the_last_frame() {
    let psm = Psm::large_needle_driver();
    let mut f = PsmFrames::default();
    psm.frames_into(&[0.2, 0.1, 0.1, 0.3, 0.2, -0.1, 0.8], &mut f)
        .unwrap();
    let between = f.blades[0].rotation.angle_to(&f.blades[1].rotation);
    assert!((between - 0.8).abs() < 1e-12);
    // Blade 1 (+jaw/2) swings the blade direction (+y of the last frame) towards −x.
    let last = f.links[5];
    let dir = f.blades[0].rotation * nalgebra::Vector3::y();
    let local = last.rotation.inverse() * dir;
    assert!(
        local.x < 0.0,
        "blade 1 should be on the −x side, got {local:?}"
    );
    // A negative (squeezing) jaw renders closed.
    psm.frames_into(&[0.2, 0.1, 0.1, 0.3, 0.2, -0.1, -0.5], &mut f)
        .unwrap();
    assert!(f.blades[0].rotation.angle_to(&f.blades[1].rotation) < 1e-12);
    // The jaw tip lies 10.2 mm from measured_cp.
    let tip_point = psm.jaw_tip_point(&f.tip);
    assert!(((tip_point - f.tip.translation.vector).norm() - 0.0102).abs() < 1e-12);
}

#[test]
fn joint_metadata_and_checks() {
    let psm = Psm::large_needle_driver();
    let names: Vec<_> = psm.chain.joints().map(|j| j.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "outer_yaw",
            "outer_pitch",
            "outer_insertion",
            "outer_roll",
            "outer_wrist_pitch",
            "outer_wrist_yaw"
        ]
    );
    assert_eq!(psm.chain.links()[2].joint.kind, JointKind::Prismatic);
    let loc = |i: Option<usize>| format!("v{i:?}");
    assert!(psm
        .check_joints(&[0.0, 0.0, 0.1, 0.0, 0.0, 0.0], false, &loc)
        .is_ok());
    let err = psm
        .check_joints(&[0.0, 0.0, 0.25, 0.0, 0.0, 0.0], false, &loc)
        .unwrap_err();
    assert!(
        matches!(err, KinematicsError::OutOfLimits { index: 3, .. }),
        "{err}"
    );
    assert!(
        err.to_string()
            .contains("0.25 m is outside its limits [0, 0.24] m"),
        "{err}"
    );
    assert!(psm
        .check_joints(&[0.0, 0.0, 0.25, 0.0, 0.0, 0.0], true, &loc)
        .is_ok());
    let err = psm
        .check_joints(&[0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 2.0], false, &loc)
        .unwrap_err();
    assert!(err.to_string().contains("joint 7 (jaw)"), "{err}");
    let err = psm
        .check_joints(&[0.0, f64::INFINITY, 0.1, 0.0, 0.0, 0.0], true, &loc)
        .unwrap_err();
    assert!(
        matches!(err, KinematicsError::NotFinite { index: 2, .. }),
        "{err}"
    );
    let err = psm.check_joints(&[0.0; 5], false, &loc).unwrap_err();
    assert!(
        err.to_string().starts_with("vNone: expected 6 or 7"),
        "{err}"
    );
    let err = ecm(Scope::Straight)
        .check_joints(&[0.0; 5], false, &loc)
        .unwrap_err();
    assert!(
        matches!(err, KinematicsError::JointCount { got: 5, .. }),
        "{err}"
    );
    assert!(psm.tip(&[0.0; 8]).is_err());
    assert!(ecm(Scope::Straight).forward(&[0.0; 3]).is_err());
}
