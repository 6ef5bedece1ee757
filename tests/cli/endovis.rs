//! `kinseg train` on a tiny EndoVis 2017 layout (`instrument_dataset_K/left_frames`,
//! `ground_truth/<Tool>_labels`, `Other_labels`): the dual network is refused before any frame is read (exit 2,
//! naming the dataset, its format and the methods that work), an image-only network trains; a bad `--format`
//! or `--endovis-split` exits 2 with its option named.

#![allow(clippy::unwrap_used)]

use crate::common::{kinseg, s};

use std::path::Path;

use image::{GrayImage, Luma, Rgb, RgbImage};

/// Two videos × two 96×64 frames; the left tool covers the left quarter, `Other_labels` the right quarter.
fn endovis2017(root: &Path) {
    for k in [1, 2] {
        let ds = root.join(format!("instrument_dataset_{k}"));
        for sub in [
            "left_frames",
            "ground_truth/Left_Prograsp_Forceps_labels",
            "ground_truth/Right_Prograsp_Forceps_labels",
            "ground_truth/Other_labels",
        ] {
            std::fs::create_dir_all(ds.join(sub)).unwrap();
        }
        for f in 0..2 {
            let name = format!("frame{f:03}.png");
            RgbImage::from_fn(96, 64, |x, y| {
                if x < 24 {
                    Rgb([200, 200, 210])
                } else {
                    Rgb([120 + (y as u8 % 8), 50, 40])
                }
            })
            .save(ds.join("left_frames").join(&name))
            .unwrap();
            let mask = |f: &dyn Fn(u32) -> bool, v: u8| {
                GrayImage::from_fn(96, 64, |x, _| Luma([if f(x) { v } else { 0 }]))
            };
            mask(&|x| x < 24, 10)
                .save(
                    ds.join("ground_truth/Left_Prograsp_Forceps_labels")
                        .join(&name),
                )
                .unwrap();
            mask(&|_| false, 0)
                .save(
                    ds.join("ground_truth/Right_Prograsp_Forceps_labels")
                        .join(&name),
                )
                .unwrap();
            mask(&|x| x >= 72, 255)
                .save(ds.join("ground_truth/Other_labels").join(&name))
                .unwrap();
        }
    }
}

#[test]
fn train_on_endovis2017() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("endovis");
    endovis2017(&data);
    let run = dir.path().join("run");
    let args = |model: &str| -> Vec<String> {
        [
            "train",
            "--data",
            &s(&data),
            "--model",
            model,
            "--endovis-split",
            "train=1;val=2",
            "--width",
            "0.125",
            "--size",
            "64x96",
            "--epochs",
            "1",
            "--batch",
            "2",
            "--out",
            &s(&run),
        ]
        .map(String::from)
        .into()
    };
    let run_kinseg = |v: &[String]| kinseg(&v.iter().map(String::as_str).collect::<Vec<_>>());

    // The dual network needs simulated masks, which EndoVis does not have.
    let (code, _, err) = run_kinseg(&args("dual"));
    assert_eq!(code, 2, "{err}");
    for wanted in [
        "\"EndoVis 2017\"",
        "format endovis2017",
        "no simulated masks",
        "dual",
        "ternausnet11, rasnet",
    ] {
        assert!(err.contains(wanted), "{wanted}: {err}");
    }
    assert!(!run.exists(), "nothing is written");

    // An image-only network trains on it: one training and one validation video of two frames.
    let (code, out, err) = run_kinseg(&args("rasnet"));
    assert_eq!(code, 0, "{err}");
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(summary["model"], "rasnet");
    assert_eq!(summary["epochs_done"], 1);
    assert_eq!(summary["train_frames"], 2);
    assert_eq!(summary["val_frames"], 2);
    assert!(run.join("best.safetensors").is_file());

    // predict reads the same layout; the ground truth it writes is the union of the tool labels: the left
    // quarter, without Other_labels' right quarter.
    let pred = dir.path().join("pred");
    let gt = dir.path().join("gt");
    let (code, _, err) = kinseg(&[
        "predict",
        "--checkpoint",
        &s(&run.join("best.safetensors")),
        "--data",
        &s(&data),
        "--format",
        "endovis2017",
        "--endovis-split",
        "train=1;val=2",
        "--split",
        "val",
        "--out",
        &s(&pred),
        "--gt-out",
        &s(&gt),
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(pred.join("instrument_dataset_2/frame001.png").is_file());
    let mask = image::open(gt.join("instrument_dataset_2/frame000.png"))
        .unwrap()
        .into_luma8();
    assert_eq!(mask.dimensions(), (96, 64));
    let row: Vec<u8> = (0..96).map(|x| mask.get_pixel(x, 10).0[0]).collect();
    let expected: Vec<u8> = (0..96).map(|x| if x < 24 { 255 } else { 0 }).collect();
    assert_eq!(row, expected);

    // compare's default methods include the dual network and sim-only: refused on EndoVis.
    let (code, _, err) = kinseg(&[
        "compare",
        "--data",
        &s(&data),
        "--endovis-split",
        "train=1;val=2",
        "--quick",
        "--out",
        &s(&dir.path().join("report")),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("which dual-vgg, sim-only need(s)") && err.contains("ternausnet11, rasnet"),
        "{err}"
    );

    // Bad options name themselves.
    let mut bad = args("rasnet");
    bad.extend(["--format".into(), "endovis2019".into()]);
    let (code, _, err) = run_kinseg(&bad);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--format \"endovis2019\"")
            && err.contains("expected kinseg, endovis2017 or endovis2018"),
        "{err}"
    );
    let mut bad = args("rasnet");
    let at = bad.iter().position(|a| a == "train=1;val=2").unwrap();
    bad[at] = "train=1;val=3".into();
    let (code, _, err) = run_kinseg(&bad);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("the split names instrument_dataset 3, which is not there"),
        "{err}"
    );
}
