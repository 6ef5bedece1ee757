//! URDF robots: the tree, forward kinematics checked by hand, the SurRoL PSM against the dVRK's DH chain, the
//! dVRK joint map, and every malformed-file class refused with a message naming it.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use kinseg_kinematics::{ArmKinematics, DvrkJointMap, Psm, UrdfArm, UrdfRobot};
use nalgebra::{Isometry3, Matrix3, Vector3};

fn surrol_psm_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/data/surrol/psm/psm.urdf")
}

fn surrol_psm() -> UrdfRobot {
    UrdfRobot::from_file(&surrol_psm_path()).unwrap()
}

fn parse(text: &str) -> Result<UrdfRobot, String> {
    UrdfRobot::from_urdf_str(text, "test.urdf", PathBuf::from(".")).map_err(|e| e.to_string())
}

/// A two-joint robot: base → (revolute about z at x = 1) → l1 → (prismatic along x, origin rpy yaw 90°) → l2, and a
/// mimic joint following the revolute with ×2 + 0.1.
const TWO_JOINTS: &str = r#"<robot name="two">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="m"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="1 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.5" rpy="0 0 1.5707963267948966"/><axis xyz="1 0 0"/><limit lower="0" upper="2" effort="1" velocity="1"/></joint>
  <joint name="jm" type="revolute"><parent link="base"/><child link="m"/>
    <axis xyz="0 0 1"/><limit lower="-9" upper="9" effort="1" velocity="1"/><mimic joint="j1" multiplier="2" offset="0.1"/></joint>
</robot>"#;

#[test]
fn forward_kinematics_by_hand() {
    let r = parse(TWO_JOINTS).unwrap();
    assert_eq!(r.actuated_names(), ["j1", "j2"]);
    let (q1, q2) = (0.3_f64, 0.7_f64);
    let l2 = r.link_pose(&[q1, q2], r.link_index("l2").unwrap()).unwrap();
    // l1 = Trans(1,0,0)·Rz(q1); l2 = l1·Trans(0,0,0.5)·Rz(π/2)·Trans(q2,0,0): the slide runs along l1's y.
    let expected = Vector3::new(1.0 - q2 * q1.sin(), q2 * q1.cos(), 0.5);
    assert!((l2.translation.vector - expected).norm() < 1e-12, "{l2}");
    let yaw = l2.rotation.euler_angles().2;
    assert!((yaw - (q1 + std::f64::consts::FRAC_PI_2)).abs() < 1e-12);
    let m = r.link_pose(&[q1, q2], r.link_index("m").unwrap()).unwrap();
    assert!((m.rotation.angle() - (2.0 * q1 + 0.1)).abs() < 1e-12);
    // By name gives the same vector.
    let q = r
        .q_from_names(&[("j2".into(), q2), ("j1".into(), q1)])
        .unwrap();
    assert_eq!(q, vec![q1, q2]);
    let e = r
        .q_from_names(&[("j1".into(), q1)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("\"j2\" has no value"), "{e}");
    let e = r
        .q_from_names(&[("jm".into(), 0.0)])
        .unwrap_err()
        .to_string();
    assert!(e.contains("not actuated"), "{e}");
    // Limits: j2 = 2.5 m is outside [0, 2].
    let e = r
        .check_q(&[0.0, 2.5], false, &|i| format!("q[{i:?}]"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("j2") && e.contains("outside its limits"), "{e}");
}

#[test]
fn surrol_psm_tree_and_mimics() {
    let r = surrol_psm();
    assert_eq!(r.name, "psm");
    assert_eq!(r.links().len(), 17);
    assert_eq!(r.links()[r.root()].name, "psm_base_link");
    // The parallelogram's and the second blade's joints are mimics: 7 actuated joints remain.
    assert_eq!(
        r.actuated_names(),
        [
            "psm_yaw_joint",
            "psm_main_insertion_joint",
            "psm_tool_roll_joint",
            "psm_tool_pitch_joint",
            "psm_tool_yaw_joint",
            "psm_tool_gripper2_joint",
            "psm_pitch_back_joint"
        ]
    );
    let map = DvrkJointMap::detect(&r).unwrap();
    let names: Vec<&str> = map
        .arm
        .iter()
        .map(|&(j, _)| r.joints()[j].name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "psm_yaw_joint",
            "psm_pitch_back_joint",
            "psm_main_insertion_joint",
            "psm_tool_roll_joint",
            "psm_tool_pitch_joint",
            "psm_tool_yaw_joint"
        ]
    );
    let (jaw, factor) = map.jaw.unwrap();
    assert_eq!(
        (r.joints()[jaw].name.as_str(), factor),
        ("psm_tool_gripper2_joint", 0.5)
    );
    // The pitch-end link follows the pitch-back joint one to one; gripper 1 mirrors gripper 2.
    let mut q = vec![0.0; 7];
    q[6] = 0.4; // pitch back
    q[5] = 0.25; // gripper 2
    let end = r.joint_index("psm_pitch_end_joint").unwrap();
    let g1 = r.joint_index("psm_tool_gripper1_joint").unwrap();
    let bottom = r.joint_index("psm_pitch_bottom_joint").unwrap();
    assert_eq!(r.joint_value(end, &q), 0.4);
    assert_eq!(r.joint_value(bottom, &q), -0.4);
    assert_eq!(r.joint_value(g1, &q), -0.25);
}

/// A deterministic uniform draw in [0, 1) (xorshift64*): the test needs no random-number crate.
struct Draw(u64);
impl Draw {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn rotation_angle(a: &Isometry3<f64>, b: &Isometry3<f64>) -> f64 {
    a.rotation.angle_to(&b.rotation)
}

/// The SurRoL PSM's URDF against the dVRK's DH chain (Large Needle Driver) over 200 random joint vectors within
/// the joint limits: `tip_link(q) = A · measured_cp(q) · B` with two constant transforms read off the files:
/// `A`, the DH base (the remote centre of motion) in `psm_base_link`: 0.4864 m along its y axis, same orientation;
/// and `B`, the URDF's tip link being the jaw tip:
/// 10.2 mm along the tip's z beyond `measured_cp` (the DH chain's `jaw_tip_m`), turned by π about that z (SurRoL's
/// tip link has x and y opposite to the dVRK's tool-tip offset).
#[test]
fn surrol_urdf_equals_the_dh_chain_up_to_two_fixed_transforms() {
    let r = surrol_psm();
    let map = DvrkJointMap::detect(&r).unwrap();
    let raw = UrdfArm::new(Arc::new(r.clone()), map, Isometry3::identity()).unwrap();
    let dh = Psm::large_needle_driver();
    let yaw_link = r.link_index("psm_yaw_link").unwrap();
    let tip_link = r.link_index("psm_tool_tip_link").unwrap();
    assert_eq!(raw.tip_link, tip_link);

    // A and B from q = 0.
    let q0 = [0.0; 6];
    let urdf_q0 = raw.urdf_q(&q0).unwrap();
    let a = r.link_pose(&urdf_q0, yaw_link).unwrap() * dh.chain.links()[0].transform(0.0).inverse();
    let b = (a * dh.tip(&q0).unwrap()).inverse() * raw.tip(&q0).unwrap();

    // A: the RCM 0.4864 m along the base's y (the URDF's own psm_remote_center_link), DH frame 0 oriented as
    // psm_base_link (to the 3.7e-6 rad by which the dVRK's 1.5708 misses π/2).
    assert!(
        (a.translation.vector - Vector3::new(0.0, 0.4864, 0.0)).norm() < 1e-12,
        "{a}"
    );
    let a_rot = a.rotation.to_rotation_matrix().into_inner();
    let a_expected = Matrix3::identity();
    assert!((a_rot - a_expected).amax() < 1e-5, "A rotation {a_rot}");
    // B: 10.2 mm along tip z, and the tip link's x and y point the other way (RotZ(π)).
    assert!(
        (b.translation.vector - Vector3::new(0.0, 0.0, 0.0102)).norm() < 1e-6,
        "{b}"
    );
    let rz_pi = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI);
    assert!(
        b.rotation.angle_to(&rz_pi) < 1e-5,
        "B rotation {}",
        b.rotation
    );

    let mut draw = Draw(0x5eed_1234_abcd_0001);
    let (mut max_t, mut max_r) = (0.0_f64, 0.0_f64);
    for _ in 0..200 {
        let q: Vec<f64> = (0..6)
            .map(|k| {
                let j = dh.chain.joints().nth(k).unwrap();
                j.lower + (j.upper - j.lower) * draw.next()
            })
            .collect();
        let urdf_tip = raw.tip(&q).unwrap();
        let dh_tip = a * dh.tip(&q).unwrap() * b;
        max_t = max_t.max((urdf_tip.translation.vector - dh_tip.translation.vector).norm());
        max_r = max_r.max(rotation_angle(&urdf_tip, &dh_tip));
    }
    // The residual: the URDF writes π/2 as 1.57079632679, the dVRK's files as 1.5708 (cisst snaps alpha, keeps the
    // offsets literal); the 7.3e-6 rad offset differences give a few micrometres at the tip.
    println!("SurRoL URDF vs DH over 200 joint vectors: max {max_t:.3e} m, {max_r:.3e} rad");
    assert!(max_t < 3.0e-6, "tip position residual {max_t} m");
    assert!(max_r < 3.0e-5, "tip orientation residual {max_r} rad");

    // dvrk_psm places the root so that the rig's base is the DH base: then tip = measured_cp · B directly.
    let arm = UrdfArm::dvrk_psm(Arc::new(r)).unwrap();
    let q = [0.3, -0.2, 0.15, 0.5, -0.4, 0.6];
    let t = arm.tip(&q).unwrap();
    let d = dh.tip(&q).unwrap() * b;
    assert!((t.translation.vector - d.translation.vector).norm() < 1e-5);
    // The dVRK's joint limits as the URDF gives them.
    assert_eq!(arm.joint(2).unwrap().name, "outer_insertion");
    assert_eq!(
        (arm.joint(2).unwrap().lower, arm.joint(2).unwrap().upper),
        (0.0, 0.24)
    );
    assert_eq!(
        (arm.joint(6).unwrap().lower, arm.joint(6).unwrap().upper),
        (-2.0, 2.0)
    );
    let e = arm
        .check_joints(&[0.0, 0.0, 0.3, 0.0, 0.0, 0.0], false, &|_| "--q".into())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("outer_insertion") && e.contains("outside its limits"),
        "{e}"
    );
}

#[test]
fn joint_map_by_hand() {
    let r = surrol_psm();
    let text = "outer_yaw=psm_yaw_joint,outer_pitch=psm_pitch_back_joint,outer_insertion=psm_main_insertion_joint,\
                outer_roll=psm_tool_roll_joint,outer_wrist_pitch=psm_tool_pitch_joint,\
                outer_wrist_yaw=psm_tool_yaw_joint,jaw=psm_tool_gripper2_joint*0.5";
    assert_eq!(
        DvrkJointMap::parse(&r, text).unwrap(),
        DvrkJointMap::detect(&r).unwrap()
    );
    for (bad, expected) in [
        ("outer_yaw=nope", "no joint \"nope\""),
        ("outer_yaw=psm_pitch_end_joint", "fixed or a mimic"),
        ("elbow=psm_yaw_joint", "not a dVRK joint"),
        (
            "outer_yaw=psm_yaw_joint",
            "no URDF joint given for outer_pitch",
        ),
        ("outer_yaw=psm_yaw_joint*zero", "not a number"),
        ("outer_yaw", "expected DVRK_NAME=URDF_JOINT"),
    ] {
        let e = DvrkJointMap::parse(&r, bad).unwrap_err().to_string();
        assert!(e.contains(expected), "{bad}: {e}");
    }
    let e = DvrkJointMap::detect(&parse(TWO_JOINTS).unwrap())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("outer_yaw") && e.contains("--urdf-joints"),
        "{e}"
    );
}

#[test]
fn malformed_descriptions_are_refused_with_their_reason() {
    let joint = |name: &str, ty: &str, parent: &str, child: &str, extra: &str| {
        format!(
            r#"<joint name="{name}" type="{ty}"><parent link="{parent}"/><child link="{child}"/>{extra}<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
        )
    };
    let robot = |body: String| format!(r#"<robot name="r">{body}</robot>"#);
    let links = r#"<link name="a"/><link name="b"/><link name="c"/>"#;
    let cases: Vec<(String, &str)> = vec![
        ("<robot".into(), "not a valid URDF"),
        ("<robot name=\"r\"></robot>".into(), "no <link>"),
        (
            robot(format!("{links}{}{}{}", joint("ab", "revolute", "a", "b", ""), joint("bc", "revolute", "b", "c", ""), joint("ca", "revolute", "c", "a", ""))),
            "cycle",
        ),
        (
            robot(format!("{links}{}", joint("ab", "floating", "a", "b", ""))),
            "type floating",
        ),
        (
            robot(format!("{links}{}", joint("ab", "planar", "a", "b", ""))),
            "type planar",
        ),
        (
            robot(format!("{links}{}", joint("ax", "revolute", "a", "x", ""))),
            "child link \"x\" is not defined",
        ),
        (
            robot(format!("{links}{}", joint("xb", "revolute", "x", "b", ""))),
            "parent link \"x\" is not defined",
        ),
        (
            robot(format!("{links}{}", joint("ab", "revolute", "a", "b", r#"<origin xyz="nan 0 0"/>"#))),
            "not finite",
        ),
        (
            robot(format!("{links}{}", joint("ab", "revolute", "a", "b", r#"<origin xyz="0 0 0" rpy="0 inf 0"/>"#))),
            "not finite",
        ),
        (
            robot(format!("{links}{}", joint("ab", "revolute", "a", "b", r#"<origin xyz="5000 0 0"/>"#))),
            "more than 1000 m",
        ),
        (
            robot(format!("{links}{}", joint("ab", "revolute", "a", "b", r#"<axis xyz="0 0 0"/>"#))),
            "has no direction",
        ),
        (
            robot(format!("{links}{}{}", joint("ab", "revolute", "a", "b", ""), joint("ac", "revolute", "a", "c", r#"<mimic joint="zz"/>"#))),
            "mimics \"zz\", which is not defined",
        ),
        (
            robot(format!("{links}{}{}", joint("ab", "revolute", "a", "b", r#"<mimic joint="ac"/>"#), joint("ac", "revolute", "a", "c", r#"<mimic joint="ab"/>"#))),
            "form a cycle",
        ),
        (
            robot(format!("{links}{}{}", joint("ab", "revolute", "a", "b", ""), joint("cb", "revolute", "c", "b", ""))),
            "child of two joints",
        ),
        (
            robot(format!("{links}{}", joint("ab", "revolute", "a", "b", ""))),
            "2 root links",
        ),
        (
            robot(r#"<link name="a"/><link name="a"/>"#.into()),
            "defined twice",
        ),
        (
            robot(r#"<link name="a"><visual><geometry><mesh filename="m.stl" scale="1e9 1 1"/></geometry></visual></link>"#.into()),
            "scale",
        ),
        (
            robot(r#"<link name="a"><visual><geometry><box size="0 1 1"/></geometry></visual></link>"#.into()),
            "box size 0",
        ),
        (
            robot(r#"<link name="a"><visual><geometry><sphere radius="nan"/></geometry></visual></link>"#.into()),
            "sphere radius NaN",
        ),
    ];
    for (text, expected) in cases {
        let e = parse(&text).unwrap_err();
        assert!(e.contains(expected), "{text}\n→ {e}");
        assert!(e.starts_with("test.urdf"), "{e}");
    }
}
