//! End-to-end tests of `kinseg eval`: the JSON schema, the Markdown output, and exit code 2 naming every
//! unpaired or mis-sized file.

#![allow(clippy::unwrap_used)] // tests may panic

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Command, Output};

use image::{GrayImage, Luma};
use serde_json::Value;

fn kinseg() -> Command {
    Command::new(env!("CARGO_BIN_EXE_kinseg"))
}

/// A `w`×`h` mask with value `v` on columns `x0..x1`.
fn band(w: u32, h: u32, x0: u32, x1: u32, v: u8) -> GrayImage {
    GrayImage::from_fn(w, h, |x, _| {
        Luma([if (x0..x1).contains(&x) { v } else { 0 }])
    })
}

fn save(img: &GrayImage, path: &Path) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    img.save(path).unwrap();
}

/// `kinseg eval --pred PRED --gt GT EXTRA…`.
fn eval(pred: &Path, gt: &Path, extra: &[&dyn AsRef<std::ffi::OsStr>]) -> Output {
    let mut cmd = kinseg();
    cmd.arg("eval").arg("--pred").arg(pred).arg("--gt").arg(gt);
    for a in extra {
        cmd.arg(a);
    }
    cmd.output().unwrap()
}

/// `out`, after checking that the command succeeded.
fn succeeded(out: Output) -> Output {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn keys(v: &Value) -> BTreeSet<&str> {
    v.as_object().unwrap().keys().map(String::as_str).collect()
}

fn set<'a>(k: &[&'a str]) -> BTreeSet<&'a str> {
    k.iter().copied().collect()
}

#[test]
fn json_schema_is_exact_and_values_are_right() {
    let dir = tempfile::tempdir().unwrap();
    let (pred, gt) = (dir.path().join("pred"), dir.path().join("gt"));
    // video_a/0: gt cols 0..4, pred cols 0..4 as probabilities 200 (> 0.3): IoU 1
    // video_a/1: gt cols 0..4, pred cols 2..6 with value 77 (> 0.3): tp 2, fp 2, fn 2 -> IoU 1/3, Dice 1/2
    // video_b/0: both empty: 1
    save(&band(8, 2, 0, 4, 255), &gt.join("video_a/0.png"));
    save(&band(8, 2, 0, 4, 200), &pred.join("video_a/0.png"));
    save(&band(8, 2, 0, 4, 255), &gt.join("video_a/1.png"));
    save(&band(8, 2, 2, 6, 77), &pred.join("video_a/1.png"));
    save(&band(8, 2, 0, 0, 0), &gt.join("video_b/0.png"));
    save(&band(8, 2, 0, 8, 76), &pred.join("video_b/0.png")); // 76/255 <= 0.3: empty
    let json_path = dir.path().join("out/eval.json");
    std::fs::create_dir_all(json_path.parent().unwrap()).unwrap();
    let md_path = dir.path().join("out/eval.md");
    let out = succeeded(eval(
        &pred,
        &gt,
        &[&"--json", &json_path, &"--markdown", &md_path],
    ));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("3 frames in 2 videos"), "{stdout}");
    // Overall medians: IoU of [1, 1/3, 1] and Dice of [1, 1/2, 1] are both 1; IQRs 1 − (1 + 1/3) / 2 and
    // 1 − (1 + 1/2) / 2.
    assert!(
        stdout.contains("iou median 100.00 % (IQR 33.33 %), dice median 100.00 % (IQR 25.00 %)"),
        "{stdout}"
    );

    let text = std::fs::read_to_string(&json_path).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(
        keys(&v),
        set(&["threshold", "per_video", "overall", "per_frame"])
    );
    assert_eq!(v["threshold"], 0.3);
    let s_keys = set(&["n", "mean", "std", "median", "q1", "q3", "iqr"]);
    assert_eq!(keys(&v["per_video"]), set(&["video_a", "video_b"]));
    for video in ["video_a", "video_b"] {
        assert_eq!(keys(&v["per_video"][video]), set(&["iou", "dice"]));
        for m in ["iou", "dice"] {
            assert_eq!(keys(&v["per_video"][video][m]), s_keys);
        }
    }
    assert_eq!(keys(&v["overall"]), set(&["iou", "dice"]));
    for m in ["iou", "dice"] {
        assert_eq!(keys(&v["overall"][m]), s_keys);
    }
    // S keys in the documented order.
    let order: Vec<usize> = [
        "\"n\"",
        "\"mean\"",
        "\"std\"",
        "\"median\"",
        "\"q1\"",
        "\"q3\"",
        "\"iqr\"",
    ]
    .iter()
    .map(|k| text.find(k).unwrap())
    .collect();
    assert!(order.windows(2).all(|w| w[0] < w[1]), "S key order");

    let frames = v["per_frame"].as_array().unwrap();
    assert_eq!(frames.len(), 3);
    for f in frames {
        assert_eq!(keys(f), set(&["video", "frame", "iou", "dice"]));
    }
    let row = |i: usize| {
        (
            frames[i]["video"].as_str().unwrap(),
            frames[i]["frame"].as_str().unwrap(),
            frames[i]["iou"].as_f64().unwrap(),
            frames[i]["dice"].as_f64().unwrap(),
        )
    };
    assert_eq!(row(0), ("video_a", "0", 1.0, 1.0));
    assert_eq!(row(1), ("video_a", "1", 1.0 / 3.0, 0.5));
    assert_eq!(row(2), ("video_b", "0", 1.0, 1.0));
    let a = &v["per_video"]["video_a"]["iou"];
    assert_eq!(a["n"], 2);
    assert_eq!(a["median"].as_f64().unwrap(), (1.0 + 1.0 / 3.0) / 2.0);
    // np.std([1.0, 1/3]) == 0.33333333333333337 (not the nearest double to 1/3).
    assert_eq!(
        a["std"].as_f64().unwrap(),
        f64::from_bits(0x3FD5_5555_5555_5556)
    );
    assert_eq!(v["overall"]["dice"]["n"], 3);
    assert_eq!(v["overall"]["dice"]["median"], 1.0);
    assert_eq!(v["overall"]["dice"]["q1"], 0.75);

    let md = std::fs::read_to_string(&md_path).unwrap();
    // Headings spell the metrics as `kinseg compare`'s report does.
    assert!(md.contains("### iou (%): all frames"), "{md}");
    assert!(md.contains("### dice (%): all frames"), "{md}");
    assert!(md.contains("| video_a | 2 | 66.67 / 33.33 |"), "{md}");
    assert!(md.contains("| overall | 3 | 100.00 / 33.33 |"), "{md}");
    // No temporary files left next to the outputs.
    let left: Vec<_> = std::fs::read_dir(json_path.parent().unwrap())
        .unwrap()
        .collect();
    assert_eq!(left.len(), 2);
}

#[test]
fn unpaired_and_mis_sized_files_exit_2_naming_each() {
    let dir = tempfile::tempdir().unwrap();
    let (pred, gt) = (dir.path().join("pred"), dir.path().join("gt"));
    let m = band(8, 4, 0, 4, 255);
    save(&m, &pred.join("v1/0.png"));
    save(&m, &gt.join("v1/0.png"));
    save(&m, &pred.join("v1/orphan_pred.png"));
    save(&m, &gt.join("v1/orphan_gt.png"));
    save(&m, &pred.join("v3/only_pred.png"));
    save(&m, &pred.join("v1/size.png"));
    save(&band(4, 8, 0, 4, 255), &gt.join("v1/size.png"));
    let json_path = dir.path().join("eval.json");
    let out = kinseg()
        .args(["eval", "--pred"])
        .arg(&pred)
        .arg("--gt")
        .arg(&gt)
        .arg("--json")
        .arg(&json_path)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    for name in [
        "orphan_pred.png",
        "orphan_gt.png",
        "only_pred.png",
        "size.png",
        "8x4",
        "4x8",
    ] {
        assert!(stderr.contains(name), "{name} named in:\n{stderr}");
    }
    assert!(stderr.contains("4 file(s) cannot be paired"), "{stderr}");
    assert!(!json_path.exists(), "no output on failure");
}

#[test]
fn bad_threshold_and_missing_folder_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = kinseg()
        .args(["eval", "--pred"])
        .arg(dir.path())
        .arg("--gt")
        .arg(dir.path())
        .args(["--threshold", "1.5"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("threshold 1.5"));
    let missing = dir.path().join("nope");
    let out = kinseg()
        .args(["eval", "--pred"])
        .arg(&missing)
        .arg("--gt")
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nope"));
}

#[test]
fn metrics_are_chosen_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let (pred, gt) = (dir.path().join("pred"), dir.path().join("gt"));
    // gt cols 0..4, pred cols 2..6 of an 8×2 image: tp 4, fp 4, fn 4 -> precision 1/2, recall 1/2.
    save(&band(8, 2, 0, 4, 255), &gt.join("v/0.png"));
    save(&band(8, 2, 2, 6, 255), &pred.join("v/0.png"));
    let json_path = dir.path().join("eval.json");
    let out = succeeded(eval(
        &pred,
        &gt,
        &[&"--metrics", &"recall,precision", &"--json", &json_path],
    ));
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    assert_eq!(keys(&v["overall"]), set(&["recall", "precision"]));
    assert_eq!(
        keys(&v["per_frame"][0]),
        set(&["video", "frame", "recall", "precision"])
    );
    assert_eq!(v["per_frame"][0]["recall"], 0.5);
    assert_eq!(v["per_frame"][0]["precision"], 0.5);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains(": recall median 50.00 % (IQR 0.00 %), precision median 50.00 %"),
        "{stdout}"
    );

    let out = eval(&pred, &gt, &[&"--metrics", &"iou,IoU"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(
            "unknown metric \"IoU\"; known metrics: iou, dice, precision, recall, boundary-f1"
        ),
        "{stderr}"
    );
}
