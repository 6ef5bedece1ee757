//! Masks from a URDF's own meshes: the SurRoL PSM's instrument links drawn with the URDF arm, against the
//! procedural Large Needle Driver on the DH chain for the example recording; mesh paths, part labels,
//! simplification bounds and bad meshes.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use kinseg_kinematics::readers::matrix::Layout;
use kinseg_kinematics::readers::read_trajectory;
use kinseg_kinematics::{ArmKind, DvrkJointMap, JointTrajectory, Psm, Rig, UrdfArm, UrdfRobot};
use kinseg_render::{
    instrument_links, parse_link_selection, urdf_tool_model, Camera, MaskRenderer, PartLabel,
    RasterOptions, Rasteriser, RenderTarget, SceneBuilder, ToolModel,
};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn surrol() -> UrdfRobot {
    UrdfRobot::from_file(&repo().join("examples/data/surrol/psm/psm.urdf")).unwrap()
}

/// The instrument links of a dVRK description, its joints recognised by name.
fn tool_links(robot: &UrdfRobot) -> kinseg_render::LinkSelection {
    instrument_links(robot, DvrkJointMap::detect(robot).ok().as_ref())
}

fn recording(name: &str) -> JointTrajectory {
    read_trajectory(
        &repo().join("examples/data").join(name),
        ArmKind::Psm,
        Some(Layout::JointsByRows),
    )
    .unwrap()
}

fn iou(a: &[u8], b: &[u8]) -> f64 {
    let (mut inter, mut union) = (0usize, 0usize);
    for (x, y) in a.iter().zip(b) {
        inter += usize::from(*x != 0 && *y != 0);
        union += usize::from(*x != 0 || *y != 0);
    }
    if union == 0 {
        1.0
    } else {
        inter as f64 / union as f64
    }
}

#[test]
fn instrument_links_and_labels_of_the_surrol_psm() {
    let robot = surrol();
    let links = tool_links(&robot);
    let named: Vec<(&str, PartLabel)> = links
        .iter()
        .map(|&(i, l)| (robot.links()[i].name.as_str(), l))
        .collect();
    assert_eq!(
        named,
        [
            ("psm_main_insertion_link", PartLabel::Shaft),
            ("psm_tool_roll_link", PartLabel::Shaft),
            ("psm_tool_pitch_link", PartLabel::Wrist),
            ("psm_tool_yaw_link", PartLabel::Wrist),
            ("psm_tool_gripper1_link", PartLabel::Jaws),
            ("psm_tool_gripper2_link", PartLabel::Jaws),
            ("psm_main_insertion_link_2", PartLabel::Shaft),
            ("psm_main_insertion_link_3", PartLabel::Shaft),
        ]
    );
    let model = urdf_tool_model(&robot, &links, None, 0.0).unwrap();
    assert_eq!(model.parts().len(), 8);
    // The shaft is psm_main_insertion_link_3: a cylinder of radius 5.7 mm ending 9.6 mm before the roll axis.
    let shaft = &model.parts()[7];
    let r_max = shaft
        .mesh()
        .vertices_m
        .iter()
        .map(|v| v.x.hypot(v.y))
        .fold(0.0, f64::max);
    assert!((r_max - 0.0057).abs() < 2e-5, "{r_max}");
    let picked =
        parse_link_selection(&robot, "psm_tool_roll_link=wrist, psm_tool_yaw_link").unwrap();
    assert_eq!(picked[0].1, PartLabel::Wrist);
    assert_eq!(picked[1].1, PartLabel::Wrist);
    for (bad, expected) in [
        ("nope", "no link \"nope\""),
        ("psm_tool_roll_link=blade", "not one of shaft, wrist, jaws"),
        ("psm_tool_roll_link,psm_tool_roll_link", "listed twice"),
        ("", "no link named"),
    ] {
        let e = parse_link_selection(&robot, bad).unwrap_err().to_string();
        assert!(e.contains(expected), "{bad}: {e}");
    }
    // psm_tool_tip_link has no visual.
    let tip = robot.link_index("psm_tool_tip_link").unwrap();
    let e = urdf_tool_model(&robot, &[(tip, PartLabel::Jaws)], None, 0.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("psm_tool_tip_link") && e.contains("no <visual>"),
        "{e}"
    );
}

/// The URDF's meshes and the procedural tool for the example recording (60 steps, both arms, default rig and
/// camera at 320×256): the two descriptions agree on where the tools are (mutual IoU), and simplification at
/// 0.1 mm changes the URDF masks by less than its bound allows.
#[test]
fn urdf_masks_beside_the_procedural_tool() {
    let robot = Arc::new(surrol());
    let links = tool_links(&robot);
    let camera = Camera::default().resized(320, 256).unwrap();
    let urdf_model = Arc::new(urdf_tool_model(&robot, &links, None, 0.0).unwrap());
    let simple_model = Arc::new(urdf_tool_model(&robot, &links, None, 1e-4).unwrap());
    let arm = UrdfArm::dvrk_psm(Arc::clone(&robot)).unwrap();
    let urdf = SceneBuilder::new(Rig::default(), arm.clone(), urdf_model);
    let simple = SceneBuilder::new(Rig::default(), arm, simple_model);
    let dh = SceneBuilder::new(
        Rig::default(),
        Psm::large_needle_driver(),
        Arc::new(ToolModel::large_needle_driver()),
    );
    let (p1, p2) = (recording("psm1.txt"), recording("psm2.txt"));
    let mut r = Rasteriser::new(RasterOptions::default()).unwrap();
    let n = camera.pixel_count();
    let (mut a, mut b, mut c) = (vec![0u8; n], vec![0u8; n], vec![0u8; n]);
    let mut ious = Vec::new();
    let mut worst_simplified = 1.0_f64;
    for s in 0..p1.num_steps() {
        let arms: [(&str, &[f64]); 2] =
            [("PSM1", p1.step(s).unwrap()), ("PSM2", p2.step(s).unwrap())];
        for (builder, out) in [(&urdf, &mut a), (&dh, &mut b), (&simple, &mut c)] {
            let scene = builder.build(&arms, None).unwrap();
            r.render(&scene, &camera, &mut RenderTarget::mask_only(out))
                .unwrap();
        }
        assert!(
            a.iter().any(|&v| v != 0),
            "step {s}: the URDF tools are not in view"
        );
        ious.push(iou(&a, &b));
        worst_simplified = worst_simplified.min(iou(&a, &c));
    }
    ious.sort_by(f64::total_cmp);
    let median = ious[ious.len() / 2];
    println!(
        "URDF meshes vs procedural LND, {} steps at 320×256: IoU median {median:.3}, min {:.3}, max {:.3}; \
         simplified (0.1 mm) vs full: min IoU {worst_simplified:.4}",
        ious.len(),
        ious[0],
        ious[ious.len() - 1]
    );
    // SurRoL's shaft is 5.7 mm in radius, the procedural one 4.2 mm (SPEC §3): most of the difference.
    assert!(median > 0.88, "median IoU {median}");
    assert!(
        worst_simplified > 0.97,
        "simplified masks min IoU {worst_simplified}"
    );
}

#[test]
fn simplification_moves_no_vertex_past_its_bound() {
    let robot = surrol();
    let links = tool_links(&robot);
    let full = urdf_tool_model(&robot, &links, None, 0.0).unwrap();
    for cell_m in [5e-5, 1e-4, 2e-4] {
        let simple = urdf_tool_model(&robot, &links, None, cell_m).unwrap();
        let bound = 3f64.sqrt() * cell_m;
        for (pf, ps) in full.parts().iter().zip(simple.parts()) {
            assert!(ps.mesh().triangles.len() <= pf.mesh().triangles.len());
            // Every original vertex has a simplified vertex within the bound (its cluster's mean).
            for v in &pf.mesh().vertices_m {
                let d = ps
                    .mesh()
                    .vertices_m
                    .iter()
                    .map(|w| (w - v).norm())
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    d <= bound + 1e-12,
                    "{}: vertex moved {d} > {bound}",
                    pf.name
                );
            }
        }
        let tris = |m: &ToolModel| {
            m.parts()
                .iter()
                .map(|p| p.mesh().triangles.len())
                .sum::<usize>()
        };
        println!(
            "simplify {cell_m} m: {} → {} triangles",
            tris(&full),
            tris(&simple)
        );
    }
}

#[test]
fn mesh_paths_and_missing_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let pkg = dir.path().join("pkgs/my_robot/meshes");
    std::fs::create_dir_all(&pkg).unwrap();
    std::fs::copy(
        repo().join("examples/data/surrol/psm/meshes/visual/tool_yaw_link.STL"),
        pkg.join("yaw.stl"),
    )
    .unwrap();
    let urdf = |filename: &str| {
        format!(
            r#"<robot name="r"><link name="a"><visual><origin xyz="0 0 0.01"/><geometry><mesh filename="{filename}" scale="1 1 1"/></geometry></visual></link></robot>"#
        )
    };
    let root = dir.path().join("pkgs");
    let load = |text: String, package_root: Option<&Path>| {
        let path = dir.path().join("robot.urdf");
        std::fs::write(&path, text).unwrap();
        let robot = UrdfRobot::from_file(&path).unwrap();
        urdf_tool_model(&robot, &[(0, PartLabel::Shaft)], package_root, 0.0)
            .map_err(|e| e.to_string())
    };
    // package:// with a package root, found without one (the URDF's folder holds pkgs/…? no: searched by name),
    // relative and absolute paths all give the same mesh.
    let a = load(urdf("package://my_robot/meshes/yaw.stl"), Some(&root)).unwrap();
    let b = load(urdf("pkgs/my_robot/meshes/yaw.stl"), None).unwrap();
    let c = load(
        urdf(&format!("file://{}", pkg.join("yaw.stl").display())),
        None,
    )
    .unwrap();
    assert_eq!(a.parts()[0].mesh(), b.parts()[0].mesh());
    assert_eq!(a.parts()[0].mesh(), c.parts()[0].mesh());
    // The visual origin moved it 1 cm along z.
    let min_z = a.parts()[0]
        .mesh()
        .vertices_m
        .iter()
        .map(|v| v.z)
        .fold(f64::INFINITY, f64::min);
    assert!(min_z > 0.0, "{min_z}");
    let e = load(urdf("package://my_robot/meshes/gone.stl"), Some(&root)).unwrap_err();
    assert!(
        e.contains("robot.urdf")
            && e.contains("link \"a\"")
            && e.contains("gone.stl")
            && e.contains("does not exist"),
        "{e}"
    );
    let e = load(urdf("package://other_pkg/x.stl"), None).unwrap_err();
    assert!(e.contains("--package-root"), "{e}");
    let e = load(urdf("package://nopath"), None).unwrap_err();
    assert!(e.contains("package://PACKAGE/path"), "{e}");
    // A file that is not a mesh.
    std::fs::write(pkg.join("junk.stl"), b"solid junk\nendsolid").unwrap();
    let e = load(urdf("pkgs/my_robot/meshes/junk.stl"), None).unwrap_err();
    assert!(e.contains("junk.stl"), "{e}");
}

/// mesh-loader 0.1.13 asserts on a COLLADA accessor whose `count × stride` overruns its `float_array`; the loader
/// boundary turns that into an error naming the file (the input found by fuzzing, kept as a regression test).
#[test]
fn a_mesh_that_trips_the_loader_is_an_error_not_a_panic() {
    let path = repo().join("crates/render/tests/fixtures/collada-accessor-overrun.dae");
    let e = kinseg_render::load_mesh(&path).unwrap_err().to_string();
    assert!(
        e.contains("collada-accessor-overrun.dae") && e.contains("mesh loader failed"),
        "{e}"
    );
}

/// With joint names the dVRK does not use, `--urdf-joints` maps them, and the default link selection follows that
/// map (the instrument's 8 visuals), not every link of the robot.
#[test]
fn the_default_links_follow_a_given_joint_map() {
    let dir = tempfile::tempdir().unwrap();
    let base = repo().join("examples/data/surrol/psm");
    let mut text = std::fs::read_to_string(base.join("psm.urdf"))
        .unwrap()
        .replace("\"meshes/", &format!("\"{}/meshes/", base.display()));
    let renamed = [
        ("psm_yaw_joint", "a1"),
        ("psm_pitch_back_joint", "a2"),
        ("psm_main_insertion_joint\"", "a3\""),
        ("psm_tool_roll_joint", "a4"),
        ("psm_tool_pitch_joint", "a5"),
        ("psm_tool_yaw_joint", "a6"),
        ("psm_tool_gripper2_joint", "a7"),
    ];
    for (from, to) in renamed {
        text = text.replace(from, to);
    }
    let path = dir.path().join("renamed.urdf");
    std::fs::write(&path, text).unwrap();
    let robot = UrdfRobot::from_file(&path).unwrap();
    assert!(DvrkJointMap::detect(&robot).is_err());
    assert_eq!(
        instrument_links(&robot, None).len(),
        16,
        "every link with a visual"
    );
    let options = kinseg_render::UrdfToolOptions {
        joints: Some(
            "outer_yaw=a1,outer_pitch=a2,outer_insertion=a3,outer_roll=a4,outer_wrist_pitch=a5,outer_wrist_yaw=a6,\
             jaw=a7*0.5"
                .into(),
        ),
        ..Default::default()
    };
    let tool = kinseg_render::UrdfTool::load(&path, &options).unwrap();
    assert_eq!(tool.model.parts().len(), 8);
}
