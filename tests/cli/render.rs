//! `kinseg render` end to end: file naming, byte-identical reruns, labels and depth, exit code 2 with a clear
//! message for bad inputs.

#![allow(clippy::unwrap_used)]

use crate::common::{kinseg, write};

use std::path::Path;

/// A 7×N PSM matrix (rows = joints, columns = time steps) around `q`, the yaw swept by `step_rad`.
fn psm_matrix(q: [f64; 7], n: usize, step_rad: f64) -> String {
    let mut s = String::from("# 7×N: yaw, pitch, insertion, roll, wrist pitch, wrist yaw, jaw\n");
    for (j, v) in q.iter().enumerate() {
        let row: Vec<String> = (0..n)
            .map(|k| format!("{}", if j == 0 { v + step_rad * k as f64 } else { *v }))
            .collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    s
}

const PSM1: [f64; 7] = [0.7, 0.0, 0.16, 0.2, 0.3, -0.2, 0.4];
const PSM2: [f64; 7] = [-0.6, -0.05, 0.15, -0.2, -0.3, 0.2, 0.2];
const SMALL_CAMERA: &str =
    "fx = 138.56\nfy = 138.56\ncx = 80\ncy = 64\nwidth = 160\nheight = 128\n";

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn renders_one_png_per_step_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    let psm1 = write(dir.path(), "psm1.txt", &psm_matrix(PSM1, 5, 0.02));
    let psm2 = write(dir.path(), "psm2.txt", &psm_matrix(PSM2, 5, -0.02));
    let ecm = write(
        dir.path(),
        "ecm.txt",
        "0 0.01 0.02 0.03 0.04\n0 0 0 0 0\n0 0 0 0 0\n0 0 0 0 0\n",
    );
    let out1 = dir.path().join("a").display().to_string();
    let out2 = dir.path().join("b").display().to_string();
    for out in [&out1, &out2] {
        let (code, stdout, err) = kinseg(&[
            "render", "--psm1", &psm1, "--psm2", &psm2, "--ecm", &ecm, "--parts", "--depth",
            "--out", out,
        ]);
        assert_eq!(code, 0, "{err}");
        assert!(stdout.contains("5 time steps"), "{stdout}");
    }
    let a = Path::new(&out1);
    assert_eq!(
        names(a),
        ["000.png", "001.png", "002.png", "003.png", "004.png", "depth", "parts"]
    );
    assert_eq!(
        names(&a.join("parts")),
        ["000.png", "001.png", "002.png", "003.png", "004.png"]
    );
    for sub in ["", "parts", "depth"] {
        for f in ["000.png", "004.png"] {
            let x = std::fs::read(a.join(sub).join(f)).unwrap();
            let y = std::fs::read(Path::new(&out2).join(sub).join(f)).unwrap();
            assert_eq!(x, y, "{sub}/{f} differs between runs");
        }
    }
    let mask = image::open(a.join("000.png")).unwrap().into_luma8();
    let labels = image::open(a.join("parts/000.png")).unwrap().into_luma8();
    let depth = image::open(a.join("depth/000.png")).unwrap().into_luma16();
    assert_eq!(mask.dimensions(), (720, 576));
    assert!(mask.iter().all(|v| *v == 0 || *v == 255));
    assert!(mask.iter().filter(|v| **v == 255).count() > 5_000);
    for ((m, l), d) in mask.iter().zip(labels.iter()).zip(depth.iter()) {
        assert_eq!(*m == 255, *l != 0);
        assert_eq!(*m == 255, *d != 0);
        assert!(matches!(*l, 0 | 10 | 20 | 30));
    }
    // Depth in 0.1 mm: the tools are 5 … 40 cm away.
    assert!(depth
        .iter()
        .filter(|d| **d != 0)
        .all(|d| (500..4000).contains(d)));
    // The ECM moved: the last frame differs from the same arms without it.
    let out3 = dir.path().join("c").display().to_string();
    let (code, _, err) = kinseg(&["render", "--psm1", &psm1, "--psm2", &psm2, "--out", &out3]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read(a.join("000.png")).unwrap(),
        std::fs::read(Path::new(&out3).join("000.png")).unwrap()
    );
    assert_ne!(
        std::fs::read(a.join("004.png")).unwrap(),
        std::fs::read(Path::new(&out3).join("004.png")).unwrap()
    );
    assert!(!names(Path::new(&out3)).iter().any(|n| n.ends_with(".tmp")));
}

#[test]
fn long_runs_get_more_digits() {
    let dir = tempfile::tempdir().unwrap();
    let psm1 = write(dir.path(), "psm1.txt", &psm_matrix(PSM1, 1001, 0.0));
    let camera = write(dir.path(), "camera.toml", SMALL_CAMERA);
    let out = dir.path().join("out").display().to_string();
    let (code, _, err) = kinseg(&[
        "render", "--psm1", &psm1, "--camera", &camera, "--out", &out,
    ]);
    assert_eq!(code, 0, "{err}");
    let n = names(Path::new(&out));
    assert_eq!(n.len(), 1001);
    assert_eq!((n[0].as_str(), n[1000].as_str()), ("0000.png", "1000.png"));
    let mask = image::open(Path::new(&out).join("0500.png"))
        .unwrap()
        .into_luma8();
    assert_eq!(mask.dimensions(), (160, 128));
}

#[test]
fn bad_camera_exits_2_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let psm1 = write(dir.path(), "psm1.txt", &psm_matrix(PSM1, 2, 0.0));
    let out = dir.path().join("out").display().to_string();
    for (name, text, field) in [
        (
            "zero.toml",
            "fx = 0\nfy = 600\ncx = 360\ncy = 288\nwidth = 720\nheight = 576\n",
            "`fx`",
        ),
        (
            "neg.toml",
            "fx = 600\nfy = -600\ncx = 360\ncy = 288\nwidth = 720\nheight = 576\n",
            "`fy`",
        ),
        (
            "size.toml",
            "fx = 600\nfy = 600\ncx = 360\ncy = 288\nwidth = 0\nheight = 576\n",
            "`width`",
        ),
    ] {
        let camera = write(dir.path(), name, text);
        let (code, _, err) = kinseg(&[
            "render", "--psm1", &psm1, "--camera", &camera, "--out", &out,
        ]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(name) && err.contains(field), "{err}");
    }
}

#[test]
fn rig_without_the_arm_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let psm2 = write(dir.path(), "psm2.txt", &psm_matrix(PSM2, 2, 0.0));
    let rig = write(
        dir.path(),
        "rig.toml",
        "[arms.PSM1]\nframe = \"camera\"\nrotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\ntranslation_m = [0, 0, 0]\n",
    );
    let out = dir.path().join("out").display().to_string();
    let (code, _, err) = kinseg(&["render", "--psm2", &psm2, "--rig", &rig, "--out", &out]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("PSM2") && err.contains("PSM1"), "{err}");
    assert!(
        !Path::new(&out).exists(),
        "nothing is written before the inputs are checked"
    );
}

#[test]
fn bad_mesh_exits_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let psm1 = write(dir.path(), "psm1.txt", &psm_matrix(PSM1, 2, 0.0));
    write(
        dir.path(),
        "broken.stl",
        "solid nothing\n  facet normal oops\n",
    );
    let tool = write(
        dir.path(),
        "tool.toml",
        "[[parts]]\nmesh = \"broken.stl\"\nframe = \"link4\"\nlabel = \"shaft\"\n",
    );
    let out = dir.path().join("out").display().to_string();
    let (code, _, err) = kinseg(&["render", "--psm1", &psm1, "--tool", &tool, "--out", &out]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("broken.stl"), "{err}");
}

#[test]
fn other_bad_inputs_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let psm1 = write(dir.path(), "psm1.txt", &psm_matrix(PSM1, 3, 0.0));
    let psm2 = write(dir.path(), "psm2.txt", &psm_matrix(PSM2, 2, 0.0));
    let out = dir.path().join("out").display().to_string();
    // Different lengths.
    let (code, _, err) = kinseg(&["render", "--psm1", &psm1, "--psm2", &psm2, "--out", &out]);
    assert_eq!(code, 2);
    assert!(
        err.contains("different lengths") && err.contains("3 steps") && err.contains("2 steps"),
        "{err}"
    );
    // No arm at all.
    let (code, _, err) = kinseg(&["render", "--out", &out]);
    assert_eq!(code, 2);
    assert!(err.contains("--psm1"), "{err}");
    // Out of limits (insertion 0.3 m > 0.24 m), accepted with --allow-out-of-limits.
    let far = write(
        dir.path(),
        "far.txt",
        &psm_matrix([0.7, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0], 2, 0.0),
    );
    let (code, _, err) = kinseg(&["render", "--psm1", &far, "--out", &out]);
    assert_eq!(code, 2);
    assert!(
        err.contains("far.txt") && err.contains("--allow-out-of-limits"),
        "{err}"
    );
    let (code, _, err) = kinseg(&[
        "render",
        "--psm1",
        &far,
        "--allow-out-of-limits",
        "--out",
        &out,
    ]);
    assert_eq!(code, 0, "{err}");
    // An output folder that cannot be created (a file is in the way).
    let blocker = write(dir.path(), "blocker", "");
    let bad_out = Path::new(&blocker).join("masks").display().to_string();
    let (code, _, err) = kinseg(&["render", "--psm1", &psm1, "--out", &bad_out]);
    assert_eq!(code, 2);
    assert!(err.contains("blocker"), "{err}");
    // The right view needs a baseline.
    let (code, _, err) = kinseg(&["render", "--psm1", &psm1, "--view", "right", "--out", &out]);
    assert_eq!(code, 2);
    assert!(err.contains("baseline_m"), "{err}");
}

/// `render --urdf`: the SurRoL PSM's own meshes, with part labels from the link names (shaft 10, wrist 20,
/// jaws 30), byte-identical reruns, and a link selection that draws only the jaws.
#[test]
fn renders_a_urdf_robot_with_part_labels() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let urdf = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("examples/data/surrol/psm/psm.urdf")
        .display()
        .to_string();
    let p1 = write(d, "psm1.txt", &psm_matrix(PSM1, 3, 0.02));
    let p2 = write(d, "psm2.txt", &psm_matrix(PSM2, 3, -0.02));
    let camera = write(d, "camera.toml", SMALL_CAMERA);
    let run = |out: &str, extra: &[&str]| {
        let o = d.join(out).display().to_string();
        let mut args = vec![
            "render", "--psm1", &p1, "--psm2", &p2, "--camera", &camera, "--urdf", &urdf, "--out",
            &o,
        ];
        args.extend_from_slice(extra);
        let (code, _, err) = kinseg(&args);
        assert_eq!(code, 0, "{err}");
        d.join(out)
    };
    let a = run("a", &["--parts"]);
    let b = run("b", &["--parts"]);
    let jaws = run(
        "jaws",
        &["--links", "psm_tool_gripper1_link,psm_tool_gripper2_link"],
    );
    for k in 0..3 {
        let name = format!("{k:03}.png");
        assert_eq!(
            std::fs::read(a.join(&name)).unwrap(),
            std::fs::read(b.join(&name)).unwrap()
        );
        let labels = image::open(a.join("parts").join(&name))
            .unwrap()
            .into_luma8();
        for value in [10u8, 20, 30] {
            assert!(
                labels.pixels().any(|p| p.0[0] == value),
                "{name}: no label {value}"
            );
        }
        let mask = image::open(a.join(&name)).unwrap().into_luma8();
        let jaw_mask = image::open(jaws.join(&name)).unwrap().into_luma8();
        let count = |m: &image::GrayImage| m.pixels().filter(|p| p.0[0] == 255).count();
        // Only the jaws: a strict, non-empty subset of the whole tool's pixels.
        assert!(count(&jaw_mask) > 0 && count(&jaw_mask) < count(&mask) / 4);
        assert!(jaw_mask
            .pixels()
            .zip(mask.pixels())
            .all(|(j, m)| j.0[0] == 0 || m.0[0] == 255));
    }
}
