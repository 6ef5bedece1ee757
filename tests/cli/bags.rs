//! Recordings from the command line: `kinseg fk --file BAG`, `kinseg render --bag` and `kinseg ingest`, on the
//! fixture recording written by a ROS-independent tool (the `rosbags` Python package, in ROS1, ROS 2 MCAP and
//! ROS 2 sqlite3 containers: `crates/kinematics/tests/fixtures/bags/make_bags.py`). Expected values come from that
//! script's own record of every message (`two_arms.json`).

#![allow(clippy::unwrap_used)]

use crate::common;

use std::path::{Path, PathBuf};

use crate::common::{kinseg, s};
use kinseg_kinematics::Psm;
use serde_json::Value;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/kinematics/tests/fixtures/bags")
}

/// The three containers of the same recording.
fn containers() -> Vec<PathBuf> {
    let d = fixtures();
    vec![
        d.join("two_arms.bag"),
        d.join("two_arms_mcap"),
        d.join("two_arms_mcap/two_arms_mcap.mcap"),
        d.join("two_arms_db3"),
        d.join("two_arms_db3/two_arms_db3.db3"),
    ]
}

fn record() -> Value {
    let text = std::fs::read_to_string(fixtures().join("two_arms.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// Each message of a joint topic: (header stamp ns, values).
fn joint_messages(rec: &Value, topic: &str) -> Vec<(u64, Vec<f64>)> {
    rec["topics"][topic]["messages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            let q = m["position_bits"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| f64::from_bits(b.as_u64().unwrap()))
                .collect();
            (m["stamp_ns"].as_u64().unwrap(), q)
        })
        .collect()
}

/// numpy.interp of one topic's messages (sorted by stamp, stable) at `t_ns`, per value.
fn interp(messages: &[(u64, Vec<f64>)], t_ns: u64) -> Vec<f64> {
    let mut sorted: Vec<&(u64, Vec<f64>)> = messages.iter().collect();
    sorted.sort_by_key(|m| m.0);
    let k = sorted.partition_point(|m| m.0 <= t_ns);
    assert!(
        k > 0 && (k < sorted.len() || sorted[k - 1].0 == t_ns),
        "{t_ns} outside"
    );
    let (a, b) = (sorted[k - 1], sorted[k.min(sorted.len() - 1)]);
    if a.0 == t_ns || b.0 == a.0 {
        return a.1.clone();
    }
    let w = (t_ns - a.0) as f64 / (b.0 - a.0) as f64;
    a.1.iter().zip(&b.1).map(|(x, y)| x + w * (y - x)).collect()
}

fn poses(out: &str) -> Vec<[[f64; 4]; 4]> {
    serde_json::from_str(out).unwrap()
}

#[test]
fn fk_file_bag_gives_one_pose_per_message_in_message_order() {
    let rec = record();
    let psm = Psm::large_needle_driver();
    for topic_arm in ["PSM1", "PSM2"] {
        let messages = joint_messages(&rec, &format!("/{topic_arm}/measured_js"));
        let expected: Vec<[[f64; 4]; 4]> = messages
            .iter()
            .map(|(_, q)| kinseg_kinematics::dh::isometry_to_rows(&psm.tip(q).unwrap()))
            .collect();
        for bag in containers() {
            let (code, out, err) = kinseg(&[
                "fk",
                "--arm",
                "psm",
                "--file",
                &s(&bag),
                "--bag-arm",
                topic_arm,
            ]);
            assert_eq!(code, 0, "{}: {err}", bag.display());
            let got = poses(&out);
            assert_eq!(got.len(), messages.len(), "{}", bag.display());
            // Bit-exact: the same values through the same chain, printed in shortest round-trip form.
            assert_eq!(got, expected, "{} {topic_arm}", bag.display());
        }
    }
    // A bag under another name is recognised by its first bytes, as the reader itself does.
    let dir = tempfile::tempdir().unwrap();
    for (src, name) in [
        (containers()[0].clone(), "take.dat"),
        (containers()[2].clone(), "take.ros2"),
        (containers()[4].clone(), "take.sqlite"),
    ] {
        let renamed = dir.path().join(name);
        std::fs::copy(&src, &renamed).unwrap();
        let (code, out, err) = kinseg(&[
            "fk",
            "--arm",
            "psm",
            "--file",
            &s(&renamed),
            "--bag-arm",
            "PSM1",
        ]);
        assert_eq!(code, 0, "{name}: {err}");
        let messages = joint_messages(&rec, "/PSM1/measured_js");
        assert_eq!(poses(&out).len(), messages.len(), "{name}");
    }
    // The ECM is the only arm of its kind: no --bag-arm needed.
    let ecm = kinseg_kinematics::ecm(kinseg_kinematics::Scope::Straight);
    let messages = joint_messages(&rec, "/ECM/measured_js");
    let (code, out, err) = kinseg(&["fk", "--arm", "ecm", "--file", &s(&containers()[0])]);
    assert_eq!(code, 0, "{err}");
    let got = poses(&out);
    let expected: Vec<[[f64; 4]; 4]> = messages
        .iter()
        .map(|(_, q)| kinseg_kinematics::dh::isometry_to_rows(&ecm.forward(q).unwrap()))
        .collect();
    assert_eq!(got, expected);
}

#[test]
fn fk_file_bag_with_two_psms_asks_which() {
    let bag = containers()[0].clone();
    let (code, _, err) = kinseg(&["fk", "--arm", "psm", "--file", &s(&bag)]);
    assert_eq!(code, 2);
    assert!(err.contains("PSM1") && err.contains("PSM2"), "{err}");
    assert!(
        err.contains("--bag-arm") || err.contains("bag-arm"),
        "{err}"
    );
    let (code, _, err) = kinseg(&[
        "fk",
        "--arm",
        "psm",
        "--file",
        &s(&bag),
        "--bag-arm",
        "PSM3",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("PSM3"), "{err}");
    // --bag-arm on a matrix file is a usage error.
    let dir = tempfile::tempdir().unwrap();
    let m = common::write(dir.path(), "m.txt", "0 0 0.1 0 0 0 0\n");
    let (code, _, err) = kinseg(&["fk", "--arm", "psm", "--file", &m, "--bag-arm", "PSM1"]);
    assert_eq!(code, 2);
    assert!(err.contains("--bag-arm"), "{err}");
}

#[test]
fn render_bag_draws_every_arm_on_one_grid_like_the_matrices() {
    let dir = tempfile::tempdir().unwrap();
    for bag in [
        containers()[0].clone(),
        containers()[1].clone(),
        containers()[3].clone(),
    ] {
        let out = dir.path().join(bag.file_name().unwrap());
        let (code, stdout, err) = kinseg(&[
            "render",
            "--bag",
            &s(&bag),
            "--period-ms",
            "50",
            "--out",
            &s(&out),
        ]);
        assert_eq!(code, 0, "{}: {err}", bag.display());
        assert!(stdout.contains("rendered"), "{stdout}");
    }
    // The three containers give the same masks.
    let names: Vec<String> = {
        let mut v: Vec<String> = std::fs::read_dir(dir.path().join("two_arms.bag"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert!(names.len() > 10, "{names:?}");
    for other in ["two_arms_mcap", "two_arms_db3"] {
        for n in &names {
            assert_eq!(
                std::fs::read(dir.path().join("two_arms.bag").join(n)).unwrap(),
                std::fs::read(dir.path().join(other).join(n)).unwrap(),
                "{other}/{n}"
            );
        }
    }
}

/// The rows of a written joint matrix (joints by rows), as frames × joints.
fn read_matrix(path: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let rows: Vec<Vec<f64>> = text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    (0..rows[0].len())
        .map(|f| rows.iter().map(|r| r[f]).collect())
        .collect()
}

#[test]
fn ingest_lines_up_frames_kinematics_and_masks_by_stamp() {
    let rec = record();
    let left = &rec["topics"]["/camera/left/image_raw"]["messages"];
    let psm1 = joint_messages(&rec, "/PSM1/measured_js");
    let psm2 = joint_messages(&rec, "/PSM2/measured_js");
    let psm1_jaw = joint_messages(&rec, "/PSM1/jaw/measured_js");
    let psm2_jaw = joint_messages(&rec, "/PSM2/jaw/measured_js");
    let ecm = joint_messages(&rec, "/ECM/measured_js");
    let dir = tempfile::tempdir().unwrap();
    for bag in [
        containers()[0].clone(),
        containers()[1].clone(),
        containers()[4].clone(),
    ] {
        let out = dir
            .path()
            .join(format!("ds-{}", bag.file_name().unwrap().to_string_lossy()));
        let (code, stdout, err) = kinseg(&[
            "ingest",
            "--bag",
            &s(&bag),
            "--image-topic",
            "/camera/left/image_raw",
            "--video",
            "take1",
            "--out",
            &s(&out),
        ]);
        assert_eq!(code, 0, "{}: {err}", bag.display());
        assert!(stdout.contains("ingested 9 frames"), "{stdout}");
        // The first image (before PSM1's first joint message) and the last (after PSM2's last) are reported.
        assert!(err.contains("2 of 11 images left out"), "{err}");
        assert!(
            err.contains("before the first joint message of PSM1"),
            "{err}"
        );
        assert!(
            err.contains("after the last joint message of PSM2"),
            "{err}"
        );
        assert!(
            err.contains("PSM2: 1 joint message(s) out of stamp order"),
            "{err}"
        );
        let video = out.join("take1");
        // Frame f is image k = f + 1: every pixel (k, 255 - k, 3k mod 256) but the marker (row 2, column 5).
        let stamps = std::fs::read_to_string(video.join("kinematics/stamps.txt")).unwrap();
        let stamps: Vec<(u64, usize)> = stamps
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| {
                let f: Vec<&str> = l.split_whitespace().collect();
                (f[1].parse().unwrap(), f[2].parse().unwrap())
            })
            .collect();
        assert_eq!(stamps.len(), 9);
        for (f, (stamp, index)) in stamps.iter().enumerate() {
            let k = f + 1;
            let msg = &left[k];
            assert_eq!(msg["k"].as_u64().unwrap() as usize, k);
            assert_eq!(*stamp, msg["stamp_ns"].as_u64().unwrap());
            assert_eq!(*index, k + 1);
            let img = image::open(video.join(format!("frames/{f:04}.png")))
                .unwrap()
                .to_rgb8();
            assert_eq!(img.dimensions(), (16, 12));
            let k8 = k as u8;
            assert_eq!(img.get_pixel(0, 0).0, [k8, 255 - k8, (3 * k % 256) as u8]);
            assert_eq!(img.get_pixel(5, 2).0, [200, 100, 50]);
        }
        // Joint values at each image's stamp: numpy.interp of the writer's values.
        for (file, joints, jaw) in [("psm1", &psm1, &psm1_jaw), ("psm2", &psm2, &psm2_jaw)] {
            let m = read_matrix(&video.join(format!("kinematics/{file}.txt")));
            assert_eq!(m.len(), 9);
            for (row, (t, _)) in m.iter().zip(&stamps) {
                let mut want = interp(joints, *t);
                want.extend(interp(jaw, *t));
                assert_eq!(row.len(), 7);
                for (a, b) in row.iter().zip(&want) {
                    assert!(
                        (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                        "{file} at {t}: {row:?} vs {want:?}"
                    );
                }
            }
        }
        let m = read_matrix(&video.join("kinematics/ecm.txt"));
        for (row, (t, _)) in m.iter().zip(&stamps) {
            let want = interp(&ecm, *t);
            for (a, b) in row.iter().zip(&want) {
                assert!((a - b).abs() <= 1e-12, "ecm at {t}");
            }
        }
        // The manifest opens as a dataset with kinematics and simulated masks and no ground truth.
        let ds = kinseg_data::Dataset::open(&out).unwrap();
        assert_eq!(ds.videos.len(), 1);
        assert_eq!(ds.videos[0].frames.len(), 9);
        assert!(ds.videos[0].kinematics.is_some());
        assert!(ds.videos[0]
            .frames
            .iter()
            .all(|f| f.simulation.is_some() && f.ground_truth.is_empty()));
    }
}

#[test]
fn ingest_masks_are_those_render_draws_from_the_written_values() {
    // Without the ECM (whose recorded motion turns the camera away from the tools) the PSMs are in view.
    let dir = tempfile::tempdir().unwrap();
    let bag = containers()[3].clone();
    let out = dir.path().join("ds");
    let (code, _, err) = kinseg(&[
        "ingest",
        "--bag",
        &s(&bag),
        "--image-topic",
        "/camera/right/image_raw/compressed",
        "--arms",
        "PSM1,PSM2",
        "--video",
        "v",
        "--out",
        &s(&out),
    ]);
    assert_eq!(code, 0, "{err}");
    let video = out.join("v");
    assert!(!video.join("kinematics/ecm.txt").exists());
    let masks = dir.path().join("render");
    let (code, _, err) = kinseg(&[
        "render",
        "--psm1",
        &s(&video.join("kinematics/psm1.txt")),
        "--psm2",
        &s(&video.join("kinematics/psm2.txt")),
        "--layout",
        "joints-by-rows",
        "--rig",
        &s(&video.join("rig.toml")),
        "--camera",
        &s(&video.join("camera.toml")),
        "--out",
        &s(&masks),
    ]);
    assert_eq!(code, 0, "{err}");
    // The compressed topic's first image is 20 ms after the left one, inside both PSMs' joint states: ten
    // frames, the last image left out.
    for f in 0..10 {
        let a = image::open(video.join(format!("simulation/{f:04}.png")))
            .unwrap()
            .to_luma8();
        let b = image::open(masks.join(format!("{f:03}.png")))
            .unwrap()
            .to_luma8();
        assert!(a.iter().any(|&v| v != 0), "frame {f}: no tool in view");
        assert_eq!(a, b, "frame {f}");
        // The PNG pattern decodes as the raw one does: frame f is image k = f (the first lies inside every arm's
        // joint states here).
        let img = image::open(video.join(format!("frames/{f:04}.png")))
            .unwrap()
            .to_rgb8();
        let k = f as u8;
        assert_eq!(img.get_pixel(1, 1).0, [k, 255 - k, 3 * k]);
    }
    assert!(!video.join("frames/0010.png").exists());

    // `predict` reads the ingested dataset as is: the dual network takes its simulated masks, and the maps come
    // out at the frames' resolution (there is no ground truth to take it from).
    let data = dir.path().join("synth");
    common::synth_dataset(&data, 3, 2, "64x64", 1);
    let run = dir.path().join("run");
    let (code, _, err) = kinseg(&[
        "train",
        "--data",
        &s(&data),
        "--model",
        "dual",
        "--width",
        "0.125",
        "--size",
        "32x32",
        "--epochs",
        "1",
        "--batch",
        "2",
        "--seed",
        "3",
        "--out",
        &s(&run),
    ]);
    assert_eq!(code, 0, "{err}");
    let pred = dir.path().join("pred");
    let (code, _, err) = kinseg(&[
        "predict",
        "--checkpoint",
        &s(&run.join("best.safetensors")),
        "--data",
        &s(&out),
        "--split",
        "test",
        "--out",
        &s(&pred),
    ]);
    assert_eq!(code, 0, "{err}");
    for f in 0..10 {
        let p = image::open(pred.join(format!("v/{f:04}.png"))).unwrap();
        assert_eq!((p.width(), p.height()), (16, 12));
    }
    // Training on it asks for ground truth first.
    let (code, _, err) = kinseg(&[
        "train",
        "--data",
        &s(&out),
        "--model",
        "rasnet",
        "--width",
        "0.125",
        "--size",
        "32x32",
        "--epochs",
        "1",
        "--out",
        &s(&dir.path().join("run2")),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("no ground truth") && err.contains("kinseg groundtruth"),
        "{err}"
    );
}

#[test]
fn ingest_refuses_what_it_cannot_line_up() {
    let dir = tempfile::tempdir().unwrap();
    let bag = containers()[0].clone();
    // Several image topics: the message lists them.
    let (code, _, err) = kinseg(&[
        "ingest",
        "--bag",
        &s(&bag),
        "--out",
        &s(&dir.path().join("a")),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("/camera/left/image_raw") && err.contains("/camera/mono/image_raw"),
        "{err}"
    );
    assert!(!dir.path().join("a/manifest.toml").exists());
    // A gap tolerance below the joint period leaves every image out: an error, and no manifest.
    let (code, _, err) = kinseg(&[
        "ingest",
        "--bag",
        &s(&bag),
        "--image-topic",
        "/camera/left/image_raw",
        "--max-gap-ms",
        "1",
        "--out",
        &s(&dir.path().join("b")),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("gap"), "{err}");
    assert!(!dir.path().join("b/manifest.toml").exists());
    // A non-empty output folder is refused.
    let (code, _, err) = kinseg(&[
        "ingest",
        "--bag",
        &s(&bag),
        "--image-topic",
        "/camera/left/image_raw",
        "--out",
        &s(&fixtures()),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("not empty"), "{err}");
}
