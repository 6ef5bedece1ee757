//! ROS1 and ROS 2 recordings behind one reader, checked against the recording written by a ROS-independent tool
//! (the `rosbags` Python package with its own serialisers, `fixtures/bags/make_bags.py`) in three containers.
//! Expected values are the script's own record of every message (`two_arms.json`): joint values bit-exact per
//! message, resampled values from `numpy.interp`, image stamps and pattern bytes.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use kinseg_kinematics::readers::bag::{
    bag_topics, read_arm_messages, read_arm_series, read_image_messages, read_recording,
    BagOptions, ImageMessage, ImagePayload,
};
use kinseg_kinematics::readers::rosmsg::{
    decode_compressed_image, decode_image, decode_joint_state_as, Encoding,
};
use kinseg_kinematics::ArmKind;
use serde_json::Value;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bags")
}

fn expected() -> Value {
    let text = std::fs::read_to_string(dir().join("two_arms.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// The same recording as a ROS1 bag, ROS 2 folders and their storage files given directly.
fn containers() -> Vec<PathBuf> {
    let d = dir();
    vec![
        d.join("two_arms.bag"),
        d.join("two_arms_mcap"),
        d.join("two_arms_mcap/two_arms_mcap.mcap"),
        d.join("two_arms_mcap/metadata.yaml"),
        d.join("two_arms_db3"),
        d.join("two_arms_db3/two_arms_db3.db3"),
    ]
}

fn messages<'a>(json: &'a Value, topic: &str) -> &'a Vec<Value> {
    json["topics"][topic]["messages"].as_array().unwrap()
}

fn u64s(v: &Value) -> Vec<u64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_u64().unwrap())
        .collect()
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn every_container_reads_the_written_joint_values_bit_exact() {
    let json = expected();
    for path in containers() {
        let arms = read_arm_series(&path, &BagOptions::default()).unwrap();
        let names: Vec<&str> = arms.iter().map(|a| a.arm.as_str()).collect();
        assert_eq!(names, ["ECM", "PSM1", "PSM2"], "{}", path.display());
        for arm in &arms {
            for series in arm.topics() {
                let msgs = messages(&json, series.topic());
                assert_eq!(series.len(), msgs.len(), "{}", series.topic());
                for (i, m) in msgs.iter().enumerate() {
                    assert_eq!(series.times_ns()[i], m["stamp_ns"].as_u64().unwrap());
                    assert_eq!(
                        bits(series.values(i).unwrap()),
                        u64s(&m["position_bits"]),
                        "{} {} message {}",
                        path.display(),
                        series.topic(),
                        i + 1
                    );
                }
                // Gaps and ranges from the written stamps.
                let mut stamps: Vec<u64> = msgs
                    .iter()
                    .map(|m| m["stamp_ns"].as_u64().unwrap())
                    .collect();
                let ooo = stamps.windows(2).filter(|w| w[1] < w[0]).count();
                assert_eq!(series.out_of_order(), ooo);
                stamps.sort_unstable();
                let gap = stamps.windows(2).map(|w| w[1] - w[0]).max().unwrap();
                assert_eq!(series.max_gap_ns(), gap);
                assert_eq!(series.first_ns(), stamps[0]);
                assert_eq!(series.last_ns(), *stamps.last().unwrap());
            }
        }
        // The writer swapped two of PSM2's joint messages: exactly one is out of order.
        let psm2 = arms.iter().find(|a| a.arm == "PSM2").unwrap();
        assert_eq!(psm2.joints.out_of_order(), 1);
        assert_eq!(psm2.out_of_order(), 1);
        assert_eq!(
            arms.iter().map(|a| a.out_of_order()).sum::<usize>(),
            1,
            "{}",
            path.display()
        );
        // Sorting restores the written 10 ms spacing around the swapped pair.
        assert_eq!(psm2.joints.max_gap_ns(), 10_000_000);
    }
}

#[test]
fn resampled_values_equal_numpy_interp() {
    let json = expected();
    for path in containers() {
        for (case, period) in [("period_50ms_all", Some(0.05)), ("default_all", None)] {
            let exp = &json["resampled"][case];
            let rec = read_recording(
                &path,
                &BagOptions {
                    arms: vec![],
                    period_s: period,
                    use_record_time: false,
                },
            )
            .unwrap();
            let grid = u64s(&exp["time_ns"]);
            for arm in ["ECM", "PSM1", "PSM2"] {
                let t = rec.arm(arm).unwrap();
                let rows = exp["rows"][arm].as_array().unwrap();
                assert_eq!(t.num_steps(), grid.len(), "{} {case}", path.display());
                assert_eq!(rows.len(), grid.len());
                let times = t.time_s.as_ref().unwrap();
                for (s, row) in rows.iter().enumerate() {
                    assert!((times[s] - grid[s] as f64 * 1e-9).abs() < 1e-6);
                    let want: Vec<f64> = row
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|v| v.as_f64().unwrap())
                        .collect();
                    let got = t.step(s).unwrap();
                    assert_eq!(got.len(), want.len(), "{arm}");
                    for (g, w) in got.iter().zip(&want) {
                        assert!(
                            (g - w).abs() < 1e-12,
                            "{} {case} {arm} step {s}: {g} vs numpy {w}",
                            path.display()
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn topics_types_and_counts() {
    let json = expected();
    let written = json["topics"].as_object().unwrap();
    for path in containers() {
        let topics = bag_topics(&path).unwrap();
        assert_eq!(topics.len(), written.len(), "{}", path.display());
        for t in &topics {
            let w = &written[&t.topic];
            // ROS 2 spelling in the JSON, ROS1 spelling from the reader.
            let ty = w["type"].as_str().unwrap().replace("/msg/", "/");
            assert_eq!(t.msg_type, ty, "{}", t.topic);
            assert_eq!(
                t.message_count as usize,
                w["messages"].as_array().unwrap().len()
            );
        }
    }
}

#[test]
fn one_arm_in_message_order() {
    let json = expected();
    let psm2 = messages(&json, "/PSM2/measured_js");
    for path in containers() {
        // Two PSMs: the arm must be named, and the error lists them.
        let e = read_arm_messages(&path, ArmKind::Psm, None, false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("PSM1, PSM2"), "{e}");
        let (arm, t) = read_arm_messages(&path, ArmKind::Psm, Some("PSM2"), false).unwrap();
        assert_eq!(arm, "PSM2");
        assert_eq!(t.num_steps(), psm2.len());
        assert_eq!(t.num_joints(), 6);
        let times = t.time_s.as_ref().unwrap();
        for (i, m) in psm2.iter().enumerate() {
            assert_eq!(bits(t.step(i).unwrap()), u64s(&m["position_bits"]));
            let stamp = m["stamp_ns"].as_u64().unwrap();
            assert!((times[i] - stamp as f64 * 1e-9).abs() < 1e-6);
        }
        // Message 42 (1-based) is earlier than message 41 and stays after it.
        assert!(times[41] < times[40]);
        // Record times instead of stamps: monotonic, as written.
        let (_, r) = read_arm_messages(&path, ArmKind::Psm, Some("psm2"), true).unwrap();
        let rt = r.time_s.as_ref().unwrap();
        for (i, m) in psm2.iter().enumerate() {
            assert!((rt[i] - m["record_ns"].as_u64().unwrap() as f64 * 1e-9).abs() < 1e-6);
        }
        // The only ECM needs no name.
        let (arm, ecm) = read_arm_messages(&path, ArmKind::Ecm, None, false).unwrap();
        assert_eq!(arm, "ECM");
        assert_eq!(ecm.num_joints(), 4);
        assert_eq!(ecm.num_steps(), messages(&json, "/ECM/measured_js").len());
        assert!(read_arm_messages(&path, ArmKind::Ecm, Some("PSM1"), false).is_err());
    }
}

/// The documented pattern: every pixel (k, 255-k, 3k mod 256), the marker (row 2, column 5) (200, 100, 50).
fn left_pixels(k: usize) -> Vec<u8> {
    let mut v = Vec::new();
    for r in 0..12 {
        for c in 0..16 {
            if (r, c) == (2, 5) {
                v.extend([200, 100, 50]);
            } else {
                v.extend([k as u8, (255 - k) as u8, ((3 * k) % 256) as u8]);
            }
        }
    }
    v
}

fn collect(path: &Path, topic: Option<&str>, record: bool) -> (String, Vec<ImageMessage>) {
    let mut out = Vec::new();
    let t = read_image_messages(path, topic, record, &mut |m| {
        out.push(m);
        Ok(())
    })
    .unwrap();
    (t, out)
}

#[test]
fn image_messages_stamps_and_pattern_bytes() {
    let json = expected();
    for path in containers() {
        let (topic, left) = collect(&path, Some("/camera/left/image_raw"), false);
        assert_eq!(topic, "/camera/left/image_raw");
        let exp = messages(&json, &topic);
        assert_eq!(left.len(), exp.len());
        for (m, e) in left.iter().zip(exp) {
            let k = e["k"].as_u64().unwrap() as usize;
            assert_eq!(m.index, k);
            assert_eq!(m.topic, topic);
            assert_eq!(m.stamp_ns, e["stamp_ns"].as_u64().unwrap());
            assert_eq!(m.record_ns, e["record_ns"].as_u64().unwrap());
            match &m.payload {
                ImagePayload::Raw {
                    width,
                    height,
                    encoding,
                    is_bigendian,
                    step,
                    data,
                } => {
                    assert_eq!((*width, *height, *step), (16, 12, 48));
                    assert_eq!(encoding, "rgb8");
                    assert!(!is_bigendian);
                    assert_eq!(*data, left_pixels(k));
                }
                other => panic!("{other:?}"),
            }
        }
        let (_, right) = collect(&path, Some("/camera/right/image_raw/compressed"), true);
        let exp = messages(&json, "/camera/right/image_raw/compressed");
        assert_eq!(right.len(), exp.len());
        for (m, e) in right.iter().zip(exp) {
            // Record times asked for.
            assert_eq!(m.stamp_ns, e["record_ns"].as_u64().unwrap());
            match &m.payload {
                ImagePayload::Compressed { format, data } => {
                    assert_eq!(format, "png");
                    assert_eq!(*data, unhex(e["data_hex"].as_str().unwrap()));
                }
                other => panic!("{other:?}"),
            }
        }
        // mono8 with 2 padding bytes per row: pixel (r, c) of frame k is 10k + 8r + c.
        let (_, mono) = collect(&path, Some("/camera/mono/image_raw"), false);
        assert_eq!(mono.len(), 3);
        for m in &mono {
            let ImagePayload::Raw { step, data, .. } = &m.payload else {
                panic!("raw expected");
            };
            assert_eq!(*step, 10);
            for r in 0..6 {
                for c in 0..10 {
                    let want = if c < 8 {
                        (10 * m.index + 8 * r + c) as u8
                    } else {
                        0
                    };
                    assert_eq!(data[r * 10 + c], want);
                }
            }
        }
        // Three camera topics: none chosen is an error listing them.
        let e = read_image_messages(&path, None, false, &mut |_| Ok(()))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/camera/left/image_raw") && e.contains("/camera/mono/image_raw"),
            "{e}"
        );
        // A topic of the wrong type.
        let e = read_image_messages(&path, Some("/PSM1/measured_js"), false, &mut |_| Ok(()))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/PSM1/measured_js") && e.contains("sensor_msgs/JointState"),
            "{e}"
        );
    }
}

#[test]
fn images_outside_the_joint_messages_are_never_extrapolated() {
    let json = expected();
    let path = dir().join("two_arms_mcap");
    let arms = read_arm_series(&path, &BagOptions::default()).unwrap();
    let psm1 = arms.iter().find(|a| a.arm == "PSM1").unwrap();
    let psm2 = arms.iter().find(|a| a.arm == "PSM2").unwrap();
    let left = messages(&json, "/camera/left/image_raw");
    let first = left[0]["stamp_ns"].as_u64().unwrap();
    let last = left.last().unwrap()["stamp_ns"].as_u64().unwrap();
    let mut row = Vec::new();
    assert!(first < psm1.first_ns());
    let e = psm1.sample_at(first, &mut row).unwrap_err().to_string();
    assert!(
        e.contains("/PSM1/measured_js") && e.contains("extrapolated"),
        "{e}"
    );
    assert!(last > psm2.last_ns());
    assert!(psm2.sample_at(last, &mut row).is_err());
    // Inside: the interpolation of the two written messages around it (by hand from the JSON).
    let t = left[5]["stamp_ns"].as_u64().unwrap();
    row.clear();
    psm1.sample_at(t, &mut row).unwrap();
    assert_eq!(row.len(), 7);
    let joints = messages(&json, "/PSM1/measured_js");
    let (a, b) = joints
        .windows(2)
        .map(|w| (&w[0], &w[1]))
        .find(|(a, b)| a["stamp_ns"].as_u64().unwrap() <= t && t < b["stamp_ns"].as_u64().unwrap())
        .unwrap();
    let (ta, tb) = (
        a["stamp_ns"].as_u64().unwrap(),
        b["stamp_ns"].as_u64().unwrap(),
    );
    let f = (t - ta) as f64 / (tb - ta) as f64;
    let va = u64s(&a["position_bits"]);
    let vb = u64s(&b["position_bits"]);
    for j in 0..6 {
        let (x, y) = (f64::from_bits(va[j]), f64::from_bits(vb[j]));
        assert!((row[j] - (x + f * (y - x))).abs() < 1e-12);
    }
    assert_eq!(psm1.joints.gap_around_ns(t), tb - ta);
    // The arm's gap is its longest: the jaw's 20 ms (written every 20 ms).
    assert_eq!(psm1.gap_around_ns(t), 20_000_000);
}

#[test]
fn cdr_both_endiannesses() {
    let json = expected();
    let be = &json["cdr_be_joint_state"];
    let want = u64s(&be["position_bits"]);
    for key in ["hex", "le_hex"] {
        let bytes = unhex(be[key].as_str().unwrap());
        let m = decode_joint_state_as(Encoding::Cdr, &bytes, "m").unwrap();
        assert_eq!(bits(&m.position), want, "{key}");
        assert_eq!(m.stamp_ns(), be["stamp_ns"].as_u64().unwrap());
        let names: Vec<&str> = be["name"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_str().unwrap())
            .collect();
        assert_eq!(m.name, names);
        // Every truncation is an error.
        for len in 0..bytes.len() {
            assert!(decode_joint_state_as(Encoding::Cdr, &bytes[..len], "m").is_err());
        }
    }
}

fn copy_to(tmp: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = tmp.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn broken_containers_are_errors_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let mcap = std::fs::read(dir().join("two_arms_mcap/two_arms_mcap.mcap")).unwrap();
    for cut in [mcap.len() / 2, mcap.len() - 10, 20, 3] {
        let p = copy_to(tmp.path(), "cut.mcap", &mcap[..cut]);
        let e = read_recording(&p, &BagOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("cut.mcap"), "{cut}: {e}");
    }
    let p = copy_to(tmp.path(), "text.db3", b"this is not an sqlite database\n");
    let e = read_recording(&p, &BagOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("text.db3") && e.contains("SQLite"), "{e}");
    // A valid SQLite file without the bag tables.
    let db3 = std::fs::read(dir().join("two_arms_db3/two_arms_db3.db3")).unwrap();
    let p = copy_to(tmp.path(), "cut.db3", &db3[..db3.len() / 3]);
    assert!(read_recording(&p, &BagOptions::default()).is_err());
    // Folders: empty; metadata naming a missing file.
    let empty = tmp.path().join("empty_bag");
    std::fs::create_dir(&empty).unwrap();
    let e = read_recording(&empty, &BagOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("empty_bag") && e.contains("metadata.yaml"),
        "{e}"
    );
    let lonely = tmp.path().join("lonely");
    std::fs::create_dir(&lonely).unwrap();
    std::fs::copy(
        dir().join("two_arms_mcap/metadata.yaml"),
        lonely.join("metadata.yaml"),
    )
    .unwrap();
    let e = bag_topics(&lonely).unwrap_err().to_string();
    assert!(e.contains("two_arms_mcap.mcap"), "{e}");
    // An arm that is not there; a joint topic asked for as images.
    let e = read_recording(
        &dir().join("two_arms_db3"),
        &BagOptions {
            arms: vec!["PSM3".into()],
            ..BagOptions::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("PSM3") && e.contains("/PSM1/measured_js"), "{e}");
}

#[test]
fn malformed_image_messages_name_topic_and_index() {
    let json = expected();
    let samples = &json["message_samples"];
    let img = unhex(samples["cdr_image"].as_str().unwrap());
    assert!(decode_image(Encoding::Cdr, &img, "m").is_ok());
    // Cut the pixel data short but fix its length: step × height no longer fits.
    let n = img.len();
    let mut short = img[..n - 10].to_vec();
    let len_at = n - 576 - 4;
    short[len_at..len_at + 4].copy_from_slice(&566u32.to_le_bytes());
    let e = decode_image(Encoding::Cdr, &short, "f: topic t, message 3")
        .unwrap_err()
        .to_string();
    assert!(e.contains("message 3") && e.contains("step 48"), "{e}");
    let ros1 = unhex(samples["ros1_compressed_image"].as_str().unwrap());
    assert!(decode_compressed_image(Encoding::Ros1, &ros1, "m").is_ok());
    for len in 0..ros1.len() {
        assert!(decode_compressed_image(Encoding::Ros1, &ros1[..len], "m").is_err());
    }
}

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut v = seed.to_vec();
    for _ in 0..=rng.below(6) {
        match rng.below(4) {
            0 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] = rng.next() as u8;
            }
            1 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] = [0x00, 0xff, 0x7f, 0x80][rng.below(4)];
            }
            2 if !v.is_empty() => {
                let i = rng.below(v.len());
                v.truncate(i);
            }
            _ => {
                let i = rng.below(v.len() + 1);
                v.insert(i, rng.next() as u8);
            }
        }
    }
    v
}

#[test]
fn mutated_bytes_never_panic() {
    let json = expected();
    let samples = &json["message_samples"];
    let mut rng = Rng(7);
    for key in [
        "cdr_joint_state",
        "cdr_image",
        "cdr_compressed_image",
        "ros1_joint_state",
        "ros1_image",
        "ros1_compressed_image",
    ] {
        let seed = unhex(samples[key].as_str().unwrap());
        let enc = if key.starts_with("cdr") {
            Encoding::Cdr
        } else {
            Encoding::Ros1
        };
        for _ in 0..500 {
            let b = mutate(&mut rng, &seed);
            let r = std::panic::catch_unwind(|| {
                let _ = decode_joint_state_as(enc, &b, "m");
                let _ = decode_image(enc, &b, "m");
                let _ = decode_compressed_image(enc, &b, "m");
            });
            assert!(r.is_ok(), "{key}: panicked on {b:02x?}");
        }
    }
    let tmp = tempfile::tempdir().unwrap();
    let fuzz_seeds = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds");
    for (name, rounds) in [("ros2_mcap/small.mcap", 150), ("ros2_db3/small.db3", 40)] {
        let seed = std::fs::read(fuzz_seeds.join(name)).unwrap();
        let ext = Path::new(name).extension().unwrap().to_str().unwrap();
        let p = tmp.path().join(format!("m.{ext}"));
        for _ in 0..rounds {
            let b = mutate(&mut rng, &seed);
            std::fs::write(&p, &b).unwrap();
            let r = std::panic::catch_unwind(|| {
                let _ = bag_topics(&p);
                let _ = read_recording(&p, &BagOptions::default());
                let _ =
                    read_image_messages(&p, Some("/camera/left/image_raw"), false, &mut |_| Ok(()));
            });
            assert!(r.is_ok(), "{name}: panicked");
        }
    }
}

/// Inputs the `ros2_mcap` fuzz target found (`fixtures/fuzz/`): a schema whose name claims 4 GB (the `mcap`
/// crate's record parser reserved that much), an uncompressed chunk whose inner record overruns the chunk (an
/// arithmetic overflow inside the `mcap` crate's reader). Both are errors naming the file.
#[test]
fn fuzz_finds_are_errors() {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/fuzz");
    for name in [
        "mcap_huge_string_length.mcap",
        "mcap_chunk_record_overrun.mcap",
    ] {
        let p = d.join(name);
        let topics = bag_topics(&p);
        let rec = read_recording(&p, &BagOptions::default());
        assert!(topics.is_err() || rec.is_err(), "{name}");
        if let Err(e) = rec {
            assert!(e.to_string().contains(name), "{e}");
        }
    }
}
