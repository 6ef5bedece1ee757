//! The rig: default PSM bases (SPEC §2), ECM motion, TOML files and the dVRK → OpenCV flip.

use kinseg_kinematics::{dvrk_camera_to_opencv, MountFrame, Psm, Rig, Scope};
use nalgebra::{Point3, Vector3};

use crate::common::{assert_pose, fixture, matrix4, max_diff, vec_f64};

#[test]
fn default_rig_puts_the_psm_bases_where_spec_says() {
    let rig = Rig::default();
    let b1 = rig.psm_base_in_camera("PSM1", None).unwrap();
    assert_pose(
        &b1,
        [-0.0877, -0.0060, 0.0429],
        Some([
            [0.6000, 0.7690, -0.2205],
            [0.7004, -0.3717, 0.6094],
            [0.3867, -0.5201, -0.7616],
        ]),
        1e-4,
    );
    let b2 = rig.psm_base_in_camera("PSM2", Some(&[0.0; 4])).unwrap();
    assert_pose(
        &b2,
        [0.1266, 0.0201, 0.0476],
        Some([
            [0.8406, -0.3689, 0.3965],
            [-0.5386, -0.6467, 0.5401],
            [0.0572, -0.6676, -0.7423],
        ]),
        1e-4,
    );
}

#[test]
fn ecm_motion_moves_the_bases_as_the_numpy_reference() {
    let text = std::fs::read_to_string(fixture("fk/fk_reference.json")).unwrap();
    let reference: serde_json::Value = serde_json::from_str(&text).unwrap();
    let rig = Rig::default();
    for case in reference["rig"].as_array().unwrap() {
        let q = vec_f64(&case["ecm_q"]);
        let q: [f64; 4] = [q[0], q[1], q[2], q[3]];
        for (arm, key) in [
            ("PSM1", "psm1_base_in_camera"),
            ("PSM2", "psm2_base_in_camera"),
        ] {
            let b = rig.psm_base_in_camera(arm, Some(&q)).unwrap();
            assert!(
                max_diff(&b, &matrix4(&case[key])) < 1e-9,
                "{arm} at ecm q = {q:?}"
            );
        }
    }
}

#[test]
fn opencv_flip_negates_x_and_y() {
    let f = dvrk_camera_to_opencv();
    let p = f * Point3::new(0.01, 0.02, 0.1);
    assert!((p - Point3::new(-0.01, -0.02, 0.1)).norm() < 1e-15);
    let rig = Rig::default();
    let cv = rig.psm_base_in_camera_cv("PSM1", None).unwrap();
    let dvrk = rig.psm_base_in_camera("PSM1", None).unwrap();
    let d = cv.translation.vector;
    let e = dvrk.translation.vector;
    assert!((d - Vector3::new(-e.x, -e.y, e.z)).norm() < 1e-15);
}

#[test]
fn in_view_poses_from_spec_land_in_front_of_the_camera_near_the_centre() {
    // SPEC §2: PSM1 near the image centre at q ≈ [0.75, 0, 0.16], PSM2 at q ≈ [−0.65, −0.05, 0.16]
    // (720×576, 60° horizontal field of view → fx = fy ≈ 623.5, cx = 360, cy = 288).
    let rig = Rig::default();
    let psm = Psm::large_needle_driver();
    let f = 360.0 / 30f64.to_radians().tan();
    for (arm, q) in [
        ("PSM1", [0.75, 0.0, 0.16, 0.0, 0.0, 0.0]),
        ("PSM2", [-0.65, -0.05, 0.16, 0.0, 0.0, 0.0]),
    ] {
        let tip = rig.psm_base_in_camera_cv(arm, None).unwrap() * psm.tip(&q).unwrap();
        let p = tip.translation.vector;
        assert!(
            p.z > 0.05,
            "{arm} tip at {p:?} is not in front of the camera"
        );
        let (u, v) = (f * p.x / p.z + 360.0, f * p.y / p.z + 288.0);
        assert!(
            (u - 360.0).abs() < 120.0 && (v - 288.0).abs() < 120.0,
            "{arm} projects to ({u:.0}, {v:.0})"
        );
    }
}

#[test]
fn toml_round_trip_and_camera_mounts() {
    let rig = Rig::default();
    let text = rig.to_toml_string();
    let back = Rig::from_toml_str(&text, "rig.toml").unwrap();
    for arm in ["PSM1", "PSM2"] {
        let a = rig
            .psm_base_in_camera(arm, Some(&[0.3, 0.1, 0.05, 0.2]))
            .unwrap();
        let b = back
            .psm_base_in_camera(arm, Some(&[0.3, 0.1, 0.05, 0.2]))
            .unwrap();
        assert!(max_diff(&a, &b.to_homogeneous()) < 1e-12);
    }
    let text = r#"
scope = "down"
[arms.PSM3]
frame = "camera"
rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
translation_m = [0.01, 0.0, 0.1]
"#;
    let rig = Rig::from_toml_str(text, "rig.toml").unwrap();
    assert_eq!(rig.scope, Scope::Down);
    assert_eq!(rig.arms["PSM3"].frame, MountFrame::Camera);
    // A camera-fixed base ignores the ECM.
    let a = rig
        .psm_base_in_camera("PSM3", Some(&[0.5, 0.2, 0.1, 0.3]))
        .unwrap();
    assert!((a.translation.vector - Vector3::new(0.01, 0.0, 0.1)).norm() < 1e-15);
}

#[test]
fn bad_rigs_name_file_and_field() {
    let e = Rig::from_toml_str("scope = \"sideways\"", "r.toml")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("r.toml:1:"), "{e}");
    let bad_rot = "[arms.PSM1]\nframe = \"world\"\nrotation = [[1, 0, 0], [0, 2, 0], [0, 0, 1]]\ntranslation_m = [0, 0, 0]\n";
    let e = Rig::from_toml_str(bad_rot, "r.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("r.toml: arms.PSM1") && e.contains("not a rotation matrix"),
        "{e}"
    );
    let e = Rig::from_toml_str("[arms.PSM1]\nframe = \"world\"\n", "r.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing field"), "{e}");
    let e = Rig::from_toml_str("colour = 3", "r.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field"), "{e}");
    let e = Rig::default()
        .psm_base_in_camera("PSM3", None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no arm \"PSM3\" (it has PSM1, PSM2)"), "{e}");
    let e = Rig::from_toml_file(&fixture("missing-rig.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing-rig.toml: cannot read"), "{e}");
}
