//! `kinseg train` → `kinseg predict` → `kinseg eval` on a tiny synthetic dataset, and the refusals: a
//! checkpoint of another model kind, a truncated checkpoint, an input size not divisible by 32, each exiting 2
//! with a clear message and touching nothing.

#![allow(clippy::unwrap_used)]

use crate::common::{kinseg, predict_and_eval, s, synth_dataset};

use std::path::Path;

fn listing(dir: &Path) -> Vec<(String, u64)> {
    let mut v = Vec::new();
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                v.extend(listing(&p));
            } else {
                v.push((s(&p), std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0)));
            }
        }
    }
    v.sort();
    v
}

#[test]
fn train_predict_eval_and_refusals() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    synth_dataset(&data, 3, 4, "160x128", 1);

    let run = dir.path().join("run");
    let (code, out, err) = kinseg(&[
        "train",
        "--data",
        &s(&data),
        "--model",
        "dual",
        "--width",
        "0.125",
        "--size",
        "64x96",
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
    let summary: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(summary["epochs_done"], 1);
    assert_eq!(summary["recipe"]["without"], serde_json::json!([]));
    assert_eq!(summary["recipe"]["jitter_mm"], 6.0);
    let best = run.join("best.safetensors");
    assert!(best.is_file() && run.join("last.safetensors").is_file());
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("best.json")).unwrap()).unwrap();
    assert_eq!(meta["model"], "dual");
    assert_eq!(meta["width"], 0.125);
    assert_eq!(
        (meta["input_height"].as_u64(), meta["input_width"].as_u64()),
        (Some(64), Some(96))
    );
    assert_eq!(meta["epoch"], 0);
    assert_eq!(meta["seed"], 3);
    assert!(meta["val_iou"].as_f64().unwrap() >= 0.0);

    // `predict` of the test split into `out` with `extra` arguments: the files' bytes in name order.
    let predict = |out: &Path, extra: &[&str]| {
        let (b, d, o) = (s(&best), s(&data), s(out));
        let mut a = vec![
            "predict",
            "--checkpoint",
            &b,
            "--data",
            &d,
            "--split",
            "test",
            "--out",
            &o,
        ];
        a.extend_from_slice(extra);
        let (code, _, err) = kinseg(&a);
        assert_eq!(code, 0, "{extra:?}: {err}");
        listing(out)
            .into_iter()
            .map(|(f, _)| std::fs::read(f).unwrap())
            .collect::<Vec<_>>()
    };
    let pred = dir.path().join("pred");
    let gt = dir.path().join("gt");
    let recorded = predict(&pred, &["--gt-out", &s(&gt)]);
    let files = listing(&pred);
    assert_eq!(files.len(), 4, "{files:?}");
    for (f, _) in &files {
        let img = image::open(f).unwrap();
        assert_eq!((img.width(), img.height()), (160, 128), "{f}");
        assert_eq!(img.color(), image::ColorType::L8);
    }
    let (code, _, err) = kinseg(&["eval", "--pred", &s(&pred), "--gt", &s(&gt)]);
    assert_eq!(code, 0, "{err}");

    // Masks rendered again with 0 mm of base error are synth's own masks, so the predictions are the same bytes;
    // 10 mm moves the masks, and the dual network's direct mask path moves its output with them.
    let with_error = |mm: &str, out: &str| {
        predict(
            &dir.path().join(out),
            &["--base-error-mm", mm, "--base-error-seed", "0"],
        )
    };
    assert!(recorded == with_error("0", "pred0"));
    assert!(recorded != with_error("10", "pred10"));

    // Refusals: nothing under pred/ or run/ changes.
    let before = (listing(&pred), listing(&run));
    let (code, _, err) = kinseg(&[
        "predict",
        "--checkpoint",
        &s(&best),
        "--model",
        "rasnet",
        "--data",
        &s(&data),
        "--out",
        &s(&pred),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("dual checkpoint, not rasnet"), "{err}");
    let (code, _, err) = kinseg(&[
        "train",
        "--data",
        &s(&data),
        "--model",
        "ternausnet11",
        "--width",
        "0.125",
        "--size",
        "64x96",
        "--epochs",
        "2",
        "--batch",
        "2",
        "--out",
        &s(&run),
        "--resume",
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("not ternausnet11"), "{err}");
    // Resuming the run with anything that changes its training stream is refused, naming what differs and
    // leaving its `last` checkpoint as it was: the seed, the batch, the recipe (its share of masks kept as
    // recorded too), the range of the recipe's mask jitter (which changes its misaligned masks) and the data
    // (another data seed, same names and sizes).
    let other_data = dir.path().join("other_data");
    synth_dataset(&other_data, 3, 4, "160x128", 2);
    let last = std::fs::read(run.join("last.safetensors")).unwrap();
    for (data_dir, extra, expected) in [
        (
            &data,
            &["--seed", "4", "--batch", "2"][..],
            "seed 3, this run asks for seed 4",
        ),
        (
            &data,
            &["--seed", "3", "--batch", "3"][..],
            "batch size 2, this run asks for batch size 3",
        ),
        (
            &data,
            &["--seed", "3", "--batch", "2", "--no-recipe"][..],
            "this run asks for recipe none",
        ),
        (
            &data,
            &["--seed", "3", "--batch", "2", "--jitter-mm", "7"][..],
            "other training or validation samples",
        ),
        (
            &data,
            &["--seed", "3", "--batch", "2", "--recipe-keep-mask", "0.5"][..],
            "keep_mask: 0.5",
        ),
        (
            &other_data,
            &["--seed", "3", "--batch", "2"][..],
            "other training or validation samples",
        ),
    ] {
        let (d, out) = (s(data_dir), s(&run));
        let mut a = vec![
            "train", "--data", &d, "--model", "dual", "--width", "0.125", "--size", "64x96",
            "--epochs", "2", "--out", &out, "--resume",
        ];
        a.extend_from_slice(extra);
        let (code, _, err) = kinseg(&a);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains("last.safetensors"), "{extra:?}: {err}");
        assert!(err.contains(expected), "{extra:?}: {err}");
        assert!(std::fs::read(run.join("last.safetensors")).unwrap() == last);
    }
    let cut_dir = dir.path().join("cut");
    std::fs::create_dir_all(&cut_dir).unwrap();
    let bytes = std::fs::read(&best).unwrap();
    std::fs::write(
        cut_dir.join("best.safetensors"),
        &bytes[..bytes.len() * 2 / 3],
    )
    .unwrap();
    std::fs::copy(run.join("best.json"), cut_dir.join("best.json")).unwrap();
    let (code, _, err) = kinseg(&[
        "predict",
        "--checkpoint",
        &s(&cut_dir.join("best.safetensors")),
        "--data",
        &s(&data),
        "--out",
        &s(&pred),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("not a valid safetensors file"), "{err}");
    let (code, _, err) = kinseg(&[
        "train",
        "--data",
        &s(&data),
        "--model",
        "rasnet",
        "--size",
        "100x96",
        "--out",
        &s(&run),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("divisible by 32"), "{err}");
    for (extra, expected) in [
        (&["--recipe-without", "veil,smoke"][..], "\"smoke\""),
        (
            &["--recipe-without", "veil", "--no-recipe"][..],
            "cannot be used with",
        ),
        (&["--jitter-mm", "-1"][..], "--jitter-mm -1: expected"),
        (&["--jitter-mm", "NaN"][..], "--jitter-mm NaN: expected"),
        (
            &["--jitter-mm", "5", "--no-recipe"][..],
            "cannot be used with",
        ),
        (
            &["--recipe-keep-mask", "1.5"][..],
            "keep_mask = 1.5: expected a probability in [0, 1]",
        ),
        (&["--recipe-keep-mask", "NaN"][..], "--recipe-keep-mask NaN"),
        (
            &["--recipe-keep-mask", "0.5", "--no-recipe"][..],
            "cannot be used with",
        ),
    ] {
        let (d, out) = (s(&data), s(&run));
        let mut a = vec![
            "train",
            "--data",
            &d,
            "--model",
            "ternausnet11",
            "--out",
            &out,
        ];
        a.extend_from_slice(extra);
        let (code, _, err) = kinseg(&a);
        assert_eq!(code, 2, "{extra:?}");
        assert!(err.contains(expected), "{extra:?}: {err}");
    }
    let (code, _, err) = kinseg(&[
        "predict",
        "--checkpoint",
        &s(&best),
        "--data",
        &s(&data),
        "--base-error-mm",
        "-2",
        "--out",
        &s(&pred),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("base error -2 mm: expected a non-negative"),
        "{err}"
    );
    assert_eq!(before, (listing(&pred), listing(&run)));
}

#[test]
fn encoder_writes_stage_outputs_and_refuses_bad_weights() {
    let dir = tempfile::tempdir().unwrap();
    let fx = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/model/tests/fixtures");
    for (arch, stages) in [
        (
            "resnet50",
            &["stem", "layer1", "layer2", "layer3", "layer4"][..],
        ),
        ("vgg11", &["conv1", "conv2", "conv3", "conv4", "conv5"][..]),
    ] {
        let out = dir.path().join(format!("{arch}.safetensors"));
        let (code, _, err) = kinseg(&[
            "encoder",
            "--arch",
            arch,
            "--weights",
            &s(&fx.join(format!("{arch}_weights.safetensors"))),
            "--input",
            &s(&fx.join(format!("{arch}_io.safetensors"))),
            "--out",
            &s(&out),
        ]);
        assert_eq!(code, 0, "{err}");
        // The safetensors header (8-byte length, then JSON) names every stage.
        let bytes = std::fs::read(&out).unwrap();
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let header = String::from_utf8_lossy(&bytes[8..8 + n]).into_owned();
        for st in stages {
            assert!(header.contains(&format!("\"{st}\"")), "{arch}: {header}");
        }
    }
    // VGG weights for a ResNet: the missing key is named; no output written.
    let out = dir.path().join("bad.safetensors");
    let (code, _, err) = kinseg(&[
        "encoder",
        "--arch",
        "resnet50",
        "--weights",
        &s(&fx.join("vgg11_weights.safetensors")),
        "--input",
        &s(&fx.join("resnet50_io.safetensors")),
        "--out",
        &s(&out),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("conv1.weight"), "{err}");
    assert!(!out.exists());
}

/// The dual network picks its mask up fast: on `synth --videos 4 --frames 16 --seed 9` (two training videos of 16
/// frames), width 0.125, 128×160, 4 epochs, batch 4, seed 1 (32 steps: too few to learn the image), train →
/// predict (best checkpoint) → eval gives dual and dual-vgg (compare's proposed method) a test median IoU ≥ 0.5,
/// the simulated masks being 0.6–0.9 right; the paper's design (`dual-paper`, no direct mask path) does not.
/// About a minute and a half in release:
/// `cargo test --release --test cli -- --ignored train::the_dual`.
#[test]
#[ignore = "trains three networks: about a minute and a half in release"]
fn the_dual_network_picks_its_mask_up_in_32_steps() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    synth_dataset(&data, 4, 16, "720x576", 9);
    let median = |model: &str| {
        let run = dir.path().join(model);
        let (code, _, err) = kinseg(&[
            "train",
            "--data",
            &s(&data),
            "--model",
            model,
            "--width",
            "0.125",
            "--size",
            "128x160",
            "--epochs",
            "4",
            "--batch",
            "4",
            "--seed",
            "1",
            "--out",
            &s(&run),
        ]);
        assert_eq!(code, 0, "{err}");
        predict_and_eval(
            &run.join("best.safetensors"),
            &data,
            &dir.path().join(format!("pred_{model}")),
            &dir.path().join("gt"),
            &dir.path().join(format!("eval_{model}.json")),
        )
        .0
    };
    let dual = median("dual");
    assert!(dual >= 0.5, "dual {dual}");
    let dual_vgg = median("dual-vgg");
    assert!(dual_vgg >= 0.5, "dual-vgg {dual_vgg}");
    let paper = median("dual-paper");
    assert!(paper < 0.5, "dual-paper {paper}");
}
