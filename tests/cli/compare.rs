//! `kinseg compare --quick` end to end: every report file, the numbers against `kinseg predict` + `kinseg eval`
//! on the same checkpoint, and the kinematic-noise study's re-rendered masks against the dataset's own.

#![allow(clippy::unwrap_used)]

use crate::common::{kinseg, predict_and_eval, s};
use kinseg_data::{read_gray, Dataset, Split};
use serde_json::Value;
use std::path::Path;

fn overall_median(tables: &Value, metric: &str, section: &str, method: &str) -> f64 {
    let table = tables
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["metric"] == metric)
        .unwrap();
    let sec = table["sections"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["label"] == section)
        .unwrap_or_else(|| panic!("no section {section}"));
    let row = sec["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["label"] == "overall")
        .unwrap();
    row["cells"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["method"] == method)
        .unwrap()["summary"]["median"]
        .as_f64()
        .unwrap()
}

#[test]
fn quick_compare_writes_every_report_file_and_agrees_with_predict_and_eval() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report");
    let (code, stdout, stderr) = kinseg(&[
        "compare",
        "--synth",
        "--quick",
        "--seed",
        "5",
        "--kinematic-noise",
        "0,5",
        "--out",
        &s(&out),
    ]);
    assert_eq!(code, 0, "stderr: {stderr}");
    // The table is printed at the end.
    assert!(stdout.contains("### iou (%): no smoke"), "{stdout}");
    assert!(stdout.contains("Paper's ordering"), "{stdout}");

    let ds = Dataset::open(&out.join("data")).unwrap();
    let test: Vec<_> = ds.split(Split::Test).collect();
    assert_eq!(test.len(), 1);
    let n_test = test[0].frames.len();
    assert_eq!(n_test, 6);

    // report.md: verdict, provenance, the three sections, every test video, the noise study, figure links.
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    for needle in [
        "Paper's ordering dual-vgg > rasnet > ternausnet11",
        "- commit `",
        "- machine: ",
        "### iou (%): no smoke",
        "### iou (%): smoke",
        "### dice (%): no smoke",
        "| overall |",
        &format!("| {} |", test[0].name),
        "p ternausnet11 vs dual-vgg",
        "## Kinematic-noise study",
        "against added base error: clean",
        "against added base error: smoke",
        "plots/iou_no_smoke.svg",
        "overlays/",
    ] {
        assert!(md.contains(needle), "report.md lacks {needle:?}:\n{md}");
    }

    // report.json: settings of the quick preset, four methods, training of three networks.
    let j: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert_eq!(j["settings"]["preset"], "quick");
    assert_eq!(j["settings"]["width"], 0.125);
    assert_eq!(j["settings"]["height_px"], 128);
    assert_eq!(j["settings"]["width_px"], 160);
    assert_eq!(j["settings"]["jitter_max_mm"], 6.0);
    for m in ["ternausnet11", "rasnet", "dual-vgg"] {
        assert_eq!(j["training"][m]["epochs_done"], 2, "{m}");
        let v = j["training"][m]["best_val_iou"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&v), "{m}: {v}");
    }
    let tables = &j["tables"];
    assert_eq!(tables.as_array().unwrap().len(), 2);
    assert_eq!(
        tables[0]["methods"],
        serde_json::json!(["ternausnet11", "rasnet", "dual-vgg", "sim-only", "oracle"])
    );
    assert_eq!(tables[0]["reference"], "dual-vgg");
    assert!(j["verdict"]["ordering_reproduced_clean"].is_boolean());
    assert!(j["provenance"]["cores"].as_u64().unwrap() >= 1);

    // report.csv: one line per (metric, section, row, method).
    let csv = std::fs::read_to_string(out.join("report.csv")).unwrap();
    let mut lines = csv.lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("metric,section,video,method,n,"));
    let body: Vec<&str> = lines.collect();
    let sections = tables[0]["sections"].as_array().unwrap().len();
    // 2 metrics × sections × (1 video + overall) × 5 rows (four methods and the oracle).
    assert_eq!(body.len(), 2 * sections * 2 * 5, "{csv}");
    assert_eq!(
        body.iter()
            .filter(|l| l.starts_with("iou,no smoke,overall,dual-vgg,"))
            .count(),
        1
    );

    // Figures: box plots (SVG + PNG), the noise plot, one overlay per test video and condition, a 2×2 grid.
    // The occluded section (no smoke, as the paper's row) has its plot exactly when it has frames.
    let occluded = md.contains("### iou (%): occluded frames, no smoke");
    assert_eq!(out.join("plots/iou_occluded.svg").is_file(), occluded);
    assert_eq!(!occluded, md.contains("No test frame is in the subset"));
    for f in ["iou_no_smoke", "iou_smoke", "kinematic_noise"] {
        let svg = std::fs::read_to_string(out.join("plots").join(format!("{f}.svg"))).unwrap();
        assert!(svg.starts_with("<svg"), "{f}");
        image::open(out.join("plots").join(format!("{f}.png"))).unwrap();
    }
    for cond in ["clean", "smoke"] {
        let img = image::open(
            out.join("overlays")
                .join(format!("{}_{cond}.png", test[0].name)),
        )
        .unwrap()
        .to_rgb8();
        // Four panels of 360×288 (half of 720×576) in two columns with 8 px gaps, under a 40 px title band.
        assert_eq!(img.width(), 2 * 360 + 3 * 8, "{cond}");
        assert_eq!(img.height(), 40 + 2 * 288 + 3 * 8, "{cond}");
    }

    // The kinematic-noise table: every method at both levels and conditions; image-only methods unchanged,
    // the sim-only baseline worse with 5 mm of base error than with none.
    let noise = &j["kinematic_noise"];
    assert_eq!(noise["levels_mm"], serde_json::json!([0.0, 5.0]));
    let rows = noise["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 2 * 2 * 5);
    let cell = |level: f64, cond: &str, m: &str| {
        rows.iter()
            .find(|r| r["base_error_mm"] == level && r["condition"] == cond && r["method"] == m)
            .unwrap()["summary"]["median"]
            .as_f64()
            .unwrap()
    };
    for m in ["ternausnet11", "rasnet"] {
        assert_eq!(cell(0.0, "clean", m), cell(5.0, "clean", m), "{m}");
    }
    assert_eq!(
        cell(0.0, "clean", "dual-vgg"),
        overall_median(tables, "iou", "no smoke", "dual-vgg")
    );
    assert!(
        cell(5.0, "clean", "sim-only") < cell(0.0, "clean", "sim-only"),
        "{noise}"
    );
    assert!(std::fs::read_to_string(out.join("kinematic_noise.csv"))
        .unwrap()
        .starts_with("base_error_mm,condition,method,"));

    // The oracle (the ground truth through the networks' 128×160 path and back, whole frame: synthetic data is
    // not cropped) keeps nearly every pixel; the networks' scores cannot exceed what it leaves.
    let oracle = overall_median(tables, "iou", "no smoke", "oracle");
    assert!(oracle > 0.9 && oracle < 1.0, "oracle {oracle}");

    // Mask reliance: every sim-mask method with zeroed and with shuffled masks. A blank mask gives sim-only an
    // empty prediction (IoU 0 on frames with tools); the shuffled masks are real masks of other frames.
    let rel = &j["mask_reliance"];
    assert_eq!(rel["methods"], serde_json::json!(["dual-vgg", "sim-only"]));
    let rel_rows = rel["rows"].as_array().unwrap();
    assert_eq!(rel_rows.len(), 2 * 2 * 2, "{rel}");
    let rel_cell = |control: &str, cond: &str, m: &str, key: &str| {
        rel_rows
            .iter()
            .find(|r| r["control"] == control && r["condition"] == cond && r["method"] == m)
            .unwrap()[key]["median"]
            .as_f64()
            .unwrap()
    };
    assert_eq!(
        rel_cell("zero mask", "clean", "sim-only", "controlled"),
        0.0
    );
    assert_eq!(
        rel_cell("zero mask", "clean", "dual-vgg", "recorded"),
        overall_median(tables, "iou", "no smoke", "dual-vgg")
    );
    assert!(
        rel_cell("shuffled mask", "clean", "sim-only", "controlled")
            < rel_cell("shuffled mask", "clean", "sim-only", "recorded")
    );
    assert!(md.contains("## Mask reliance"), "{md}");

    // summary.json: the seed, the medians by condition (as the table), the reliance rows, the noise levels.
    let sj: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(sj["seeds"], serde_json::json!([5]));
    let seed0 = &sj["per_seed"][0];
    assert_eq!(seed0["seed"], 5);
    assert_eq!(
        seed0["clean"]["dual-vgg"].as_f64().unwrap(),
        100.0 * overall_median(tables, "iou", "no smoke", "dual-vgg")
    );
    assert_eq!(seed0["zero_mask"]["clean"]["sim-only"], 0.0);
    assert_eq!(sj["oracle"]["clean"].as_f64().unwrap(), 100.0 * oracle);
    assert!(
        seed0["noise_mm"]["5"]["smoke"]["dual-vgg"].is_number(),
        "{sj}"
    );
    assert!(sj["verdict"]["clean"]["every_seed"].is_boolean());

    // At 0 mm the noise study's renderer reproduces the dataset's simulated masks exactly.
    let again = kinseg::perturbed_simulation(test[0], 0.0, 5).unwrap();
    for (rec, m) in test[0].frames.iter().zip(&again) {
        assert_eq!(
            &read_gray(rec.simulation.as_ref().unwrap()).unwrap(),
            m,
            "{}",
            rec.name
        );
    }

    // The same checkpoint through `kinseg predict` + `kinseg eval` gives the report's numbers.
    let pred = dir.path().join("pred");
    let (eval_median, stdout) = predict_and_eval(
        &out.join("models/dual-vgg/best.safetensors"),
        &out.join("data"),
        &pred,
        &dir.path().join("gt"),
        &dir.path().join("eval.json"),
    );
    assert_eq!(
        eval_median,
        overall_median(tables, "iou", "no smoke", "dual-vgg"),
        "{stdout}"
    );

    // `kinseg train` of `model` with the quick preset's settings (and the training seed, which is --seed here)
    // and `extra` arguments, into `name`: its best checkpoint's bytes.
    let train_alone = |model: &str, extra: &[&str], name: &str| {
        let run = dir.path().join(name);
        let data = s(&out.join("data"));
        let run_s = s(&run);
        let mut args = vec![
            "train", "--data", &data, "--model", model, "--width", "0.125", "--size", "128x160",
            "--epochs", "2", "--batch", "2", "--seed", "5", "--out", &run_s,
        ];
        args.extend_from_slice(extra);
        let (code, _, stderr) = kinseg(&args);
        assert_eq!(code, 0, "{stderr}");
        std::fs::read(run.join("best.safetensors")).unwrap()
    };
    let weights = |p: &Path| std::fs::read(p.join("best.safetensors")).unwrap();
    // It reproduces compare's image-only network byte for byte: the recipe draws the same for it whether or not a
    // network that reads masks trains beside it.
    assert!(
        train_alone("ternausnet11", &[], "ternausnet11_alone")
            == weights(&out.join("models/ternausnet11")),
        "ternausnet11 trained alone differs from compare's"
    );

    // `--jitter-mm` reaches compare's training as `kinseg train --jitter-mm` (the same bytes), and a wider range
    // than the default renders other training masks (other weights).
    let jittered = dir.path().join("jitter10");
    let (code, _, stderr) = kinseg(&[
        "compare",
        "--data",
        &s(&out.join("data")),
        "--quick",
        "--seed",
        "5",
        "--models",
        "dual-vgg",
        "--jitter-mm",
        "10",
        "--out",
        &s(&jittered),
    ]);
    assert_eq!(code, 0, "{stderr}");
    let md = std::fs::read_to_string(jittered.join("report.md")).unwrap();
    assert!(md.contains("perturbed by up to 10 mm"), "{md}");
    let alone = train_alone("dual-vgg", &["--jitter-mm", "10"], "dual_vgg_alone");
    assert!(
        alone == weights(&jittered.join("models/dual-vgg")),
        "dual-vgg trained alone with --jitter-mm 10 differs from compare's"
    );
    assert!(
        alone != weights(&out.join("models/dual-vgg")),
        "--jitter-mm 10 trained the same weights as the default 6 mm"
    );

    // Predict in two shards (as a Slurm array would): the union is the single run, byte for byte.
    let sharded = dir.path().join("pred_sharded");
    for i in ["0", "1"] {
        let (code, _, stderr) = kinseg(&[
            "predict",
            "--checkpoint",
            &s(&out.join("models/dual-vgg/best.safetensors")),
            "--data",
            &s(&out.join("data")),
            "--out",
            &s(&sharded),
            "--shard-index",
            i,
            "--num-shards",
            "2",
        ]);
        assert_eq!(code, 0, "{stderr}");
    }
    for rec in &test[0].frames {
        let name = format!("{}/{}.png", test[0].name, rec.name);
        assert_eq!(
            std::fs::read(pred.join(&name)).unwrap(),
            std::fs::read(sharded.join(&name)).unwrap(),
            "{name}"
        );
    }

    // A finished report is not overwritten without --resume; with it, nothing is retrained.
    let (code, _, stderr) = kinseg(&["compare", "--synth", "--quick", "--out", &s(&out)]);
    assert_eq!(code, 2);
    assert!(stderr.contains("--resume"), "{stderr}");
    // A --resume on other terms is refused before any epoch, naming what differs, and the report stays as it
    // was: another range of mask jitter (the dual network would continue on other training masks, so its
    // checkpoint refuses) and another --seed (the synthetic dataset on disk is not the one the run asks for).
    let report = std::fs::read(out.join("report.md")).unwrap();
    for (extra, expected) in [
        (
            &["--seed", "5", "--jitter-mm", "10"][..],
            &["last.safetensors", "other training or validation samples"][..],
        ),
        (
            &["--seed", "6"][..],
            &["\"kinseg synthetic dVRK (seed 5)\", this run asks for \"kinseg synthetic dVRK (seed 6)\""][..],
        ),
    ] {
        let o = s(&out);
        let mut a = vec!["compare", "--synth", "--quick", "--out", &o, "--resume"];
        a.extend_from_slice(extra);
        let (code, _, stderr) = kinseg(&a);
        assert_ne!(code, 0, "{extra:?}");
        for e in expected {
            assert!(stderr.contains(e), "{extra:?}: {stderr}");
        }
        assert!(std::fs::read(out.join("report.md")).unwrap() == report);
    }
}

#[test]
fn compare_rejects_bad_options_with_one_clear_message() {
    let dir = tempfile::tempdir().unwrap();
    let out = s(&dir.path().join("r"));
    for (args, needle) in [
        (vec!["compare", "--out", &out], "--data DIR"),
        (
            vec![
                "compare",
                "--synth",
                "--models",
                "ternausnet11,unet",
                "--out",
                &out,
            ],
            "unet",
        ),
        (
            vec!["compare", "--synth", "--models", "dual,dual", "--out", &out],
            "twice",
        ),
        (
            vec![
                "compare",
                "--synth",
                "--kinematic-noise",
                "0,x",
                "--out",
                &out,
            ],
            "\"x\"",
        ),
        (
            vec![
                "compare",
                "--synth",
                "--kinematic-noise",
                "-2",
                "--out",
                &out,
            ],
            "-2",
        ),
        (
            vec!["compare", "--synth", "--size", "100x160", "--out", &out],
            "100",
        ),
        (
            vec!["compare", "--synth", "--batch", "1", "--out", &out],
            "--batch 1",
        ),
        (
            vec!["compare", "--synth", "--videos", "2", "--out", &out],
            "2 videos",
        ),
        (
            vec!["compare", "--synth", "--quick", "--paper", "--out", &out],
            "--paper",
        ),
        (
            vec!["compare", "--synth", "--jitter-mm", "-1", "--out", &out],
            "--jitter-mm -1: expected a non-negative",
        ),
        (
            vec!["compare", "--synth", "--jitter-mm", "NaN", "--out", &out],
            "--jitter-mm NaN: expected",
        ),
        (
            vec![
                "compare",
                "--synth",
                "--jitter-mm",
                "8",
                "--no-recipe",
                "--out",
                &out,
            ],
            "--no-recipe",
        ),
        (
            vec!["compare", "--data", "/nonexistent/kinseg", "--out", &out],
            "/nonexistent/kinseg",
        ),
    ] {
        let (code, _, stderr) = kinseg(&args);
        assert_eq!(code, 2, "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    assert!(!dir.path().join("r").join("report.md").exists());
}

#[test]
fn calibrate_adds_the_calibrated_rows_and_a_refused_correction_changes_nothing() {
    // The quick preset's networks are untrained (2 epochs on 12 frames): their predictions do not look like the
    // tools, so every test-time calibration must be refused and the calibrated rows must equal the plain ones.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("report");
    let (code, _, stderr) = kinseg(&[
        "compare",
        "--synth",
        "--quick",
        "--calibrate",
        "--kinematic-noise",
        "0,5",
        "--out",
        &s(&out),
    ]);
    assert_eq!(code, 0, "stderr: {stderr}");
    let j: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let cal = &j["calibration"];
    let source = cal["predictions_of"].as_str().unwrap();
    assert!(["ternausnet11", "rasnet"].contains(&source), "{source}");
    // One record per test video (1), condition (2) and level (0 and 5 mm).
    let records = cal["videos"].as_array().unwrap();
    assert_eq!(records.len(), 4, "{cal}");
    let tables = &j["tables"];
    assert_eq!(
        tables[0]["methods"],
        serde_json::json!([
            "ternausnet11",
            "rasnet",
            "dual-vgg",
            "sim-only",
            "oracle",
            "dual-vgg (calibrated)",
            "sim-only (calibrated)"
        ])
    );
    for r in records {
        let level = r["base_error_mm"].as_f64().unwrap();
        assert!(level == 0.0 || level == 5.0, "{r}");
        if r["accepted"] == false {
            assert!(!r["warnings"].as_array().unwrap().is_empty(), "{r}");
            assert_eq!(r["correction"], serde_json::json!({}), "{r}");
        }
    }
    let refused = |condition: &str| {
        records
            .iter()
            .filter(|r| r["condition"] == condition && r["base_error_mm"] == 0.0)
            .all(|r| r["accepted"] == false)
    };
    for (condition, section) in [("clean", "no smoke"), ("smoke", "smoke")] {
        if refused(condition) {
            for m in ["sim-only", "dual-vgg"] {
                assert_eq!(
                    overall_median(tables, "iou", section, m),
                    overall_median(tables, "iou", section, &format!("{m} (calibrated)")),
                    "{m}, {section}"
                );
            }
        }
    }
    // The noise study has the calibrated methods at both levels, and report.md the calibration section.
    let methods = j["kinematic_noise"]["methods"].as_array().unwrap();
    assert!(
        methods.iter().any(|m| m == "dual-vgg (calibrated)"),
        "{methods:?}"
    );
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("## Test-time calibration"), "{md}");
    assert!(md.contains(&format!("{source}'s predictions")), "{md}");
}
