//! ROS1 bag reader against the fixtures of `tests/fixtures/make_bags.py`: dVRK 2.x, 1.5–1.7 and 1.4 topic
//! conventions, name keying, zero stamps, resampling (values computed independently with numpy.interp in
//! `expected_bags.json`), and every bad input (wrong count, undecodable message, NaN / inf, no common time, wrong
//! type, missing names, unknown arm or topic, not a bag, empty, truncated).

// Tests fail loudly on purpose; the workspace's unwrap lint is for library code.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use kinseg_kinematics::readers::bag::{
    decode_joint_state, read_bag, BagOptions, JointStateMsg, PAPER_PERIOD_S,
};
use kinseg_kinematics::{ArmKind, KinematicSource, KinematicsError, Psm, Recording};
use serde_json::Value;

use crate::common::fixture;

fn expected() -> Value {
    let text = std::fs::read_to_string(fixture("expected_bags.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn options(arms: &[&str], period_s: Option<f64>) -> BagOptions {
    BagOptions {
        arms: arms.iter().map(|a| a.to_string()).collect(),
        period_s,
        ..BagOptions::default()
    }
}

fn read(bag: &str, arms: &[&str], period_s: Option<f64>) -> Recording {
    read_bag(&fixture(bag), &options(arms, period_s)).unwrap_or_else(|e| panic!("{bag}: {e}"))
}

fn read_err(bag: &str, arms: &[&str], period_s: Option<f64>) -> KinematicsError {
    match read_bag(&fixture(bag), &options(arms, period_s)) {
        Ok(r) => panic!(
            "{bag} {arms:?}: expected an error, read arms {:?}",
            r.arm_names()
        ),
        Err(e) => e,
    }
}

fn secs(ns: u64) -> f64 {
    (ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 * 1e-9
}

/// Compares a recording with one case of expected_bags.json: same arms, grid and values (1e-12).
fn assert_matches(rec: &Recording, case: &Value, what: &str) {
    let grid: Vec<u64> = case["time_ns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_u64().unwrap())
        .collect();
    assert!(!grid.is_empty(), "{what}: empty expected grid");
    assert_eq!(rec.num_steps(), grid.len(), "{what}: steps");
    let arms = case["arms"].as_object().unwrap();
    let mut names: Vec<&str> = arms.keys().map(String::as_str).collect();
    names.sort_unstable();
    assert_eq!(rec.arm_names(), names, "{what}: arms");
    for (s, &t) in grid.iter().enumerate() {
        let got = rec.time_s(s).unwrap();
        assert!(
            (got - secs(t)).abs() < 1e-6,
            "{what}: time of step {s}: {got} vs {}",
            secs(t)
        );
    }
    for (arm, rows) in arms {
        let traj = rec.arm(arm).unwrap();
        let rows = rows.as_array().unwrap();
        for (s, row) in rows.iter().enumerate() {
            let want: Vec<f64> = row
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let got = traj.step(s).unwrap();
            assert_eq!(got.len(), want.len(), "{what}: {arm} joints");
            for (j, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (g - w).abs() < 1e-12,
                    "{what}: {arm} step {s} joint {j}: {g} vs {w}"
                );
            }
        }
    }
}

#[test]
fn dvrk2x_resampled_to_the_paper_period() {
    let exp = expected();
    let rec = read("dvrk2x.bag", &[], Some(PAPER_PERIOD_S));
    assert_matches(&rec, &exp["dvrk2x.bag"]["period_0.15"], "2.x 150 ms");
    // The MTM and the pose topic are not arms to read.
    assert_eq!(rec.arm_names(), ["ECM", "PSM1"]);
    let psm1 = rec.arm("PSM1").unwrap();
    assert_eq!(psm1.num_joints(), 7);
    assert_eq!(psm1.kind, ArmKind::Psm);
    assert_eq!(rec.arm("ECM").unwrap().num_joints(), 4);
    assert!(
        psm1.source.ends_with("dvrk2x.bag (PSM1)"),
        "{}",
        psm1.source
    );
    psm1.check_psm(&Psm::large_needle_driver(), false).unwrap();
    let joints = rec.joints("PSM1", 9).unwrap();
    assert_eq!(joints, psm1.step(9).unwrap());
    assert!(rec.joints("PSM1", 10).is_none());
}

#[test]
fn dvrk2x_finer_than_the_messages() {
    let exp = expected();
    let rec = read("dvrk2x.bag", &["PSM1", "ECM"], Some(0.04));
    assert_matches(&rec, &exp["dvrk2x.bag"]["period_0.04"], "2.x 40 ms");
}

#[test]
fn dvrk2x_on_the_first_arms_own_times() {
    let exp = expected();
    let rec = read("dvrk2x.bag", &["PSM1", "ECM"], None);
    assert_matches(
        &rec,
        &exp["dvrk2x.bag"]["period_none_PSM1_first"],
        "2.x PSM1 times",
    );
    // Without a list the first arm is the first in sorted order: the ECM.
    let rec = read("dvrk2x.bag", &[], None);
    assert_matches(
        &rec,
        &exp["dvrk2x.bag"]["period_none_ECM_first"],
        "2.x ECM times",
    );
}

#[test]
fn dvrk2x_one_arm_keeps_its_messages_keyed_by_name() {
    let exp = expected();
    // Arm names are matched case-insensitively; the recording uses the topic's spelling.
    let rec = read("dvrk2x.bag", &["psm1"], None);
    let case = &exp["dvrk2x.bag"]["psm1_only_period_none"];
    assert_matches(&rec, case, "2.x PSM1 alone");
    // The first grid time is a PSM1 message: its joint values are the message's, reordered from the shuffled names
    // (the message lists outer_roll, outer_yaw, outer_wrist_yaw, outer_insertion, outer_pitch, outer_wrist_pitch).
    // (serde_json's default float parsing may be 1 ulp off the JSON text, hence the tolerance of a few ulps.)
    let row = rec.arm("PSM1").unwrap().step(0).unwrap();
    let want = &case["arms"]["PSM1"][0];
    for (j, g) in row.iter().take(6).enumerate() {
        let w = want[j].as_f64().unwrap();
        assert!(
            (g - w).abs() <= 4.0 * f64::EPSILON * w.abs(),
            "joint {j}: {g} vs {w}"
        );
    }
}

#[test]
fn record_time_instead_of_stamps() {
    let exp = expected();
    let by_stamp = exp["dvrk2x.bag"]["period_0.15"]["time_ns"][0]
        .as_u64()
        .unwrap();
    let rec = read_bag(
        &fixture("dvrk2x.bag"),
        &BagOptions {
            period_s: Some(0.15),
            use_record_time: true,
            ..BagOptions::default()
        },
    )
    .unwrap();
    // The fixture records every message 2 ms after its stamp.
    let t0 = rec.time_s(0).unwrap();
    assert!((t0 - secs(by_stamp + 2_000_000)).abs() < 1e-6, "{t0}");
}

#[test]
fn dvrk16_state_joint_current_and_jaw() {
    let exp = expected();
    let rec = read("dvrk16.bag", &[], Some(0.15));
    assert_matches(&rec, &exp["dvrk16.bag"]["period_0.15"], "1.6");
    assert_eq!(rec.arm("PSM1").unwrap().num_joints(), 7);
    // PSM2 has no names and no jaw topic: 6 joints by position.
    assert_eq!(rec.arm("PSM2").unwrap().num_joints(), 6);
}

#[test]
fn dvrk14_seven_values() {
    let exp = expected();
    let rec = read("dvrk14.bag", &[], Some(0.15));
    assert_matches(&rec, &exp["dvrk14.bag"]["period_0.15"], "1.4");
    let rec = read("dvrk14.bag", &["PSM2", "PSM1"], None);
    assert_matches(
        &rec,
        &exp["dvrk14.bag"]["period_none_PSM2_first"],
        "1.4 PSM2 times",
    );
}

fn bad(arm: &str) -> KinematicsError {
    read_err("bad.bag", &[arm], Some(0.1))
}

#[test]
fn wrong_joint_count() {
    let e = bad("PSM1");
    assert!(
        matches!(e, KinematicsError::JointCount { got: 5, .. }),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(
        e.contains("bad.bag: topic /PSM1/measured_js, message 1"),
        "{e}"
    );
    assert!(e.contains("6 or 7"), "{e}");
    // Every arm of a bag with a broken one fails.
    let e = read_err("bad.bag", &[], None).to_string();
    assert!(e.contains("bad.bag"), "{e}");
}

#[test]
fn message_that_does_not_decode() {
    let e = bad("PSM2").to_string();
    assert!(
        e.contains("bad.bag: topic /PSM2/measured_js, message 3: truncated JointState"),
        "{e}"
    );
}

#[test]
fn nan_and_infinity() {
    let e = bad("PSM3");
    assert!(
        matches!(&e, KinematicsError::NotFinite { index: 5, name, value, .. } if name == "outer_wrist_pitch" && value.is_nan()),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("bad.bag: topic /PSM3/measured_js, message 2, position[4]"),
        "{e}"
    );
    let e = bad("PSM4");
    assert!(
        matches!(&e, KinematicsError::NotFinite { index: 3, value, .. } if *value == f64::INFINITY),
        "{e:?}"
    );
    assert!(
        e.to_string()
            .contains("topic /PSM4/measured_js, message 3, position[2]"),
        "{e}"
    );
}

#[test]
fn topics_without_common_time() {
    let e = bad("PSM5").to_string();
    assert!(e.contains("no time in common"), "{e}");
    assert!(
        e.contains("/PSM5/measured_js") && e.contains("/PSM5/jaw/measured_js"),
        "{e}"
    );
}

#[test]
fn topic_of_another_type() {
    let e = bad("PSM6").to_string();
    assert!(e.contains("topic /PSM6/measured_js holds std_msgs/String messages, expected sensor_msgs/JointState"), "{e}");
}

#[test]
fn names_without_a_joint_and_names_without_values() {
    let e = bad("PSM7").to_string();
    assert!(
        e.contains("topic /PSM7/measured_js, message 1")
            && e.contains("no joint named outer_wrist_yaw"),
        "{e}"
    );
    let e = bad("PSM8").to_string();
    assert!(
        e.contains("topic /PSM8/measured_js, message 1")
            && e.contains("6 joint names but 5 positions"),
        "{e}"
    );
}

#[test]
fn unknown_arm_or_missing_topic() {
    let e = read_err("dvrk2x.bag", &["PSM3"], None).to_string();
    assert!(
        e.contains("dvrk2x.bag") && e.contains("no joint topic for PSM3"),
        "{e}"
    );
    assert!(
        e.contains("topics found: /ECM/measured_js, /MTML/measured_js, /PSM1/jaw/measured_js"),
        "{e}"
    );
    let e = read_err("dvrk2x.bag", &["MTML"], None).to_string();
    assert!(
        e.contains("unknown arm \"MTML\"") && e.contains("/PSM1/measured_cp"),
        "{e}"
    );
}

fn tmp(name: &str, bytes: &[u8]) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("kinseg-kinematics-{name}"));
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn not_a_bag_and_empty_file() {
    let e = read_bag(&fixture("csv/ecm_named.csv"), &BagOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("ecm_named.csv") && e.contains("not a ROS1 bag"),
        "{e}"
    );
    let p = tmp("empty.bag", b"");
    let e = read_bag(&p, &BagOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("empty.bag") && e.contains("empty file"), "{e}");
    let p = tmp("v12.bag", b"#ROSBAG V1.2\nold");
    let e = read_bag(&p, &BagOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("unsupported bag format"), "{e}");
    let e = read_bag(&fixture("no_such.bag"), &BagOptions::default()).unwrap_err();
    assert!(matches!(e, KinematicsError::Io { .. }), "{e:?}");
}

#[test]
fn truncated_bag() {
    let bytes = std::fs::read(fixture("dvrk2x.bag")).unwrap();
    let p = tmp("half.bag", &bytes[..bytes.len() / 2]);
    let e = read_bag(&p, &BagOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("half.bag") && e.contains("truncated or corrupt bag"),
        "{e}"
    );
    // Cut inside the index: the connections are found in the chunks, the values are the same.
    let p = tmp("cut-index.bag", &bytes[..bytes.len() - 20]);
    let opts = options(&[], Some(0.15));
    let cut = read_bag(&p, &opts).unwrap();
    let whole = read_bag(&fixture("dvrk2x.bag"), &opts).unwrap();
    assert_eq!(cut.arm_names(), whole.arm_names());
    for ((_, a), (_, b)) in cut.arms().zip(whole.arms()) {
        assert_eq!((a.positions(), &a.time_s), (b.positions(), &b.time_s));
    }
}

#[test]
fn cut_and_flipped_bags_never_panic() {
    for bag in ["dvrk2x.bag", "dvrk16.bag", "dvrk14.bag"] {
        let bytes = std::fs::read(fixture(bag)).unwrap();
        for len in (0..bytes.len()).step_by(97) {
            let p = tmp(&format!("cut-{bag}"), &bytes[..len]);
            let _ = read_bag(&p, &BagOptions::default());
        }
    }
    // Byte flips in the uncompressed bag (records, lengths, index, message bytes).
    let bytes = std::fs::read(fixture("dvrk14.bag")).unwrap();
    for at in (0..bytes.len()).step_by(41) {
        let mut b = bytes.clone();
        b[at] ^= 0xA5;
        let p = tmp("flip.bag", &b);
        let _ = read_bag(&p, &options(&[], Some(0.15)));
    }
}

#[test]
fn bad_periods() {
    for p in [0.0, -0.15, f64::NAN, f64::INFINITY, 1e-12] {
        let e = read_err("dvrk2x.bag", &[], Some(p));
        assert!(matches!(e, KinematicsError::Invalid { .. }), "{p}: {e:?}");
    }
    let e = read_err("dvrk2x.bag", &[], Some(1e-9)).to_string();
    assert!(e.contains("time steps, more than"), "{e}");
    // A period longer than the recording: one step at t0.
    let rec = read("dvrk2x.bag", &[], Some(100.0));
    assert_eq!(rec.num_steps(), 1);
}

fn joint_state_bytes(msg: &JointStateMsg) -> Vec<u8> {
    let mut b = Vec::new();
    let string = |b: &mut Vec<u8>, s: &str| {
        b.extend((s.len() as u32).to_le_bytes());
        b.extend(s.as_bytes());
    };
    b.extend(msg.seq.to_le_bytes());
    b.extend(msg.stamp_sec.to_le_bytes());
    b.extend(msg.stamp_nsec.to_le_bytes());
    string(&mut b, &msg.frame_id);
    b.extend((msg.name.len() as u32).to_le_bytes());
    for n in &msg.name {
        string(&mut b, n);
    }
    for v in [&msg.position, &msg.velocity, &msg.effort] {
        b.extend((v.len() as u32).to_le_bytes());
        for x in v {
            b.extend(x.to_le_bytes());
        }
    }
    b
}

#[test]
fn joint_state_decoding() {
    let msg = JointStateMsg {
        seq: 7,
        stamp_sec: 1_600_000_000,
        stamp_nsec: 123_456_789,
        frame_id: "PSM1_base".into(),
        name: vec!["outer_yaw".into(), "jaw".into()],
        position: vec![0.25, -1.5],
        velocity: vec![0.0, 0.1],
        effort: vec![],
    };
    let bytes = joint_state_bytes(&msg);
    assert_eq!(decode_joint_state(&bytes, "m").unwrap(), msg);
    assert_eq!(msg.stamp_ns(), 1_600_000_000_123_456_789);
    // Every truncation is an error, never a panic.
    for len in 0..bytes.len() {
        let e = decode_joint_state(&bytes[..len], "here")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("here: truncated JointState"), "{len}: {e}");
    }
    // Trailing bytes.
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(decode_joint_state(&longer, "t")
        .unwrap_err()
        .to_string()
        .contains("1 bytes left"));
    // Absurd counts.
    let mut huge = bytes[..16 + 9].to_vec();
    huge.extend(u32::MAX.to_le_bytes());
    assert!(decode_joint_state(&huge, "h").is_err());
}

/// Fuzz regression (`fuzz/fuzz_targets/bag.rs`): a chunk that declares 4 GiB uncompressed is refused with the
/// chunk's offset before `rosbag` reserves the memory (`fixtures/fuzz/make_huge_chunk.py`).
#[test]
fn a_chunk_declaring_4_gib_is_refused_before_allocating() {
    let err = read_err("fuzz/huge_chunk.bag", &[], None).to_string();
    assert!(
        err.contains("huge_chunk.bag")
            && err.contains("declares 4294967280 bytes uncompressed")
            && err.contains("lz4"),
        "{err}"
    );
}
