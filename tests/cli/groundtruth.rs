//! `kinseg groundtruth` and `kinseg agreement` end to end.

#![allow(clippy::unwrap_used)]

use crate::common::{kinseg, s};

use std::path::Path;

use image::{GrayImage, Luma, Rgb, RgbImage};

/// Background: flat green. Frames: a grey bar whose length grows with the frame index.
fn capture(dir: &Path, frames: usize) {
    let bg = RgbImage::from_pixel(64, 48, Rgb([20, 200, 30]));
    bg.save(dir.join("bg.png")).unwrap();
    std::fs::create_dir_all(dir.join("frames")).unwrap();
    for i in 0..frames {
        let mut f = bg.clone();
        for y in 20..28 {
            for x in 0..(10 + 5 * i as u32) {
                f.put_pixel(x, y, Rgb([120, 120, 125]));
            }
        }
        f.save(dir.join(format!("frames/{i:03}.png"))).unwrap();
    }
}

#[test]
fn masks_are_exact_for_a_clean_capture_and_agreement_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    capture(d, 3);
    let (code, _, err) = kinseg(&[
        "groundtruth",
        "--background",
        &s(&d.join("bg.png")),
        "--frames",
        &s(&d.join("frames")),
        "--out",
        &s(&d.join("gt")),
    ]);
    assert_eq!(code, 0, "{err}");
    for i in 0..3u32 {
        let m = image::open(d.join(format!("gt/{i:03}.png")))
            .unwrap()
            .into_luma8();
        let expected = GrayImage::from_fn(64, 48, |x, y| {
            Luma([if (20..28).contains(&y) && x < 10 + 5 * i {
                255
            } else {
                0
            }])
        });
        assert_eq!(m, expected, "frame {i}");
    }
    // Agreement of the masks with a copy where frame 1 lost one column of 8 tool pixels.
    let b = d.join("gt_b");
    std::fs::create_dir(&b).unwrap();
    for i in 0..3 {
        let name = format!("{i:03}.png");
        let mut m = image::open(d.join("gt").join(&name)).unwrap().into_luma8();
        if i == 1 {
            for y in 20..28 {
                m.put_pixel(14, y, Luma([0]));
            }
        }
        m.save(b.join(&name)).unwrap();
    }
    let (code, out, err) = kinseg(&["agreement", "--a", &s(&d.join("gt")), "--b", &s(&b)]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["n"], 3);
    // Frame 1: 15 columns × 8 rows vs 14 × 8 → IoU 14/15; numpy: median([1, 14/15, 1]) = 1, q1 = 0.9666…
    assert_eq!(v["median"], 1.0);
    assert!((v["q1"].as_f64().unwrap() - (1.0 + 14.0 / 15.0) / 2.0).abs() < 1e-15);
    assert!((v["per_frame"][1]["iou"].as_f64().unwrap() - 14.0 / 15.0).abs() < 1e-15);
    assert_eq!(v["per_frame"][1]["frame"], "001.png");
}

#[test]
fn bad_inputs_exit_2_with_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    capture(d, 2);
    let gt = |bg: &Path, frames: &Path, out: &Path| {
        kinseg(&[
            "groundtruth",
            "--background",
            &s(bg),
            "--frames",
            &s(frames),
            "--out",
            &s(out),
        ])
    };
    // A background of another size than the frames.
    let small = d.join("small.png");
    RgbImage::new(8, 8).save(&small).unwrap();
    let (code, _, err) = gt(&small, &d.join("frames"), &d.join("o1"));
    assert_eq!(code, 2);
    assert!(
        err.contains("000.png: size 64×48 differs from") && err.contains("small.png (8×8)"),
        "{err}"
    );
    assert!(!d.join("o1/000.png").exists());
    // A corrupt PNG among the frames.
    std::fs::write(d.join("frames/001.png"), b"garbage").unwrap();
    let (code, _, err) = gt(&d.join("bg.png"), &d.join("frames"), &d.join("o2"));
    assert_eq!(code, 2);
    assert!(err.contains("001.png: not a readable PNG image"), "{err}");
    assert!(!d.join("o2/001.png").exists());
    // An output folder that cannot be created (a file is in the way).
    std::fs::write(d.join("blocker"), b"x").unwrap();
    let (code, _, err) = gt(&d.join("bg.png"), &d.join("frames"), &d.join("blocker/out"));
    assert_eq!(code, 2);
    assert!(err.contains("blocker/out: cannot write"), "{err}");
    // A missing frames folder, a threshold out of range.
    let (code, _, err) = gt(&d.join("bg.png"), &d.join("nope"), &d.join("o3"));
    assert_eq!(code, 2);
    assert!(err.contains("nope: cannot read"), "{err}");
    let (code, _, err) = kinseg(&[
        "groundtruth",
        "--background",
        &s(&d.join("bg.png")),
        "--frames",
        &s(&d.join("frames")),
        "--out",
        &s(&d.join("o4")),
        "--threshold",
        "900",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("threshold = 900"), "{err}");
    // Agreement of folders with different frame sets names every unmatched file.
    let (a, b) = (d.join("a"), d.join("b"));
    std::fs::create_dir(&a).unwrap();
    std::fs::create_dir(&b).unwrap();
    GrayImage::new(4, 4).save(a.join("x.png")).unwrap();
    GrayImage::new(4, 4).save(b.join("y.png")).unwrap();
    let (code, _, err) = kinseg(&["agreement", "--a", &s(&a), "--b", &s(&b)]);
    assert_eq!(code, 2);
    assert!(err.contains("x.png") && err.contains("y.png"), "{err}");
}
