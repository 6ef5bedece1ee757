//! `kinseg smoke` end to end: determinism, the blend's effect, and bad inputs.

#![allow(clippy::unwrap_used)]

use crate::common::{kinseg, s};

use image::{Rgb, RgbImage};

#[test]
fn same_seed_same_bytes_and_smoke_only_brightens() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("in")).unwrap();
    for i in 0..3 {
        RgbImage::from_pixel(64, 48, Rgb([40, 20 + 10 * i, 10]))
            .save(d.join(format!("in/{i:03}.png")))
            .unwrap();
    }
    for out in ["a", "b"] {
        let (code, _, err) = kinseg(&[
            "smoke",
            "--in",
            &s(&d.join("in")),
            "--out",
            &s(&d.join(out)),
            "--seed",
            "5",
        ]);
        assert_eq!(code, 0, "{err}");
    }
    let (code, _, _) = kinseg(&[
        "smoke",
        "--in",
        &s(&d.join("in")),
        "--out",
        &s(&d.join("c")),
        "--seed",
        "6",
    ]);
    assert_eq!(code, 0);
    for i in 0..3 {
        let name = format!("{i:03}.png");
        let a = std::fs::read(d.join("a").join(&name)).unwrap();
        assert_eq!(a, std::fs::read(d.join("b").join(&name)).unwrap(), "{name}");
        assert_ne!(a, std::fs::read(d.join("c").join(&name)).unwrap(), "{name}");
        let clean = image::open(d.join("in").join(&name)).unwrap().into_rgb8();
        let smoky = image::open(d.join("a").join(&name)).unwrap().into_rgb8();
        // I' = I·(1 − aS) + aS ≥ I for I ≤ 1: smoke never darkens; somewhere it brightens by at least a/2.
        let mut most = 0;
        for (c, m) in clean.pixels().zip(smoky.pixels()) {
            for k in 0..3 {
                assert!(m.0[k] >= c.0[k]);
                most = most.max(m.0[k] - c.0[k]);
            }
        }
        assert!(most > 64, "largest brightening {most}");
    }
}

#[test]
fn bad_inputs_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("in")).unwrap();
    let (code, _, err) = kinseg(&[
        "smoke",
        "--in",
        &s(&d.join("in")),
        "--out",
        &s(&d.join("o")),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("no PNG frames found"), "{err}");
    std::fs::write(d.join("in/000.png"), b"nope").unwrap();
    let (code, _, err) = kinseg(&[
        "smoke",
        "--in",
        &s(&d.join("in")),
        "--out",
        &s(&d.join("o")),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("000.png: not a readable PNG image"), "{err}");
    assert!(!d.join("o/000.png").exists());
    let (code, _, err) = kinseg(&[
        "smoke",
        "--in",
        &s(&d.join("in")),
        "--out",
        &s(&d.join("o")),
        "--alpha",
        "2",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("--alpha 2"), "{err}");
    let (code, _, err) = kinseg(&[
        "smoke",
        "--in",
        &s(&d.join("in")),
        "--out",
        &s(&d.join("in")),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("is the input folder"), "{err}");
}
