//! `report.md` of a comparison: the verdict, the run (provenance, settings, training, stage times), the tables
//! in the paper's Table 1 layout, the kinematic-noise study, links to the figures.

use std::fmt::Write as _;

use serde_json::json;

use crate::comparison::{report_subsets, ComparisonOutcome, PLOT_STEMS};
use crate::provenance::Provenance;
use crate::verdict::Verdict;

/// The Markdown report of `result`, with its training records as `report.json` has them (`training`, see
/// [`ComparisonOutcome::training_json`]), `provenance` and `verdict`.
pub fn markdown(
    result: &ComparisonOutcome,
    training: &serde_json::Map<String, serde_json::Value>,
    provenance: &Provenance,
    verdict: &Verdict,
) -> String {
    let s = &result.settings;
    let provenance = serde_json::to_value(provenance).unwrap_or(serde_json::Value::Null);
    let mut md = String::new();
    let p = |k: &str| match &provenance[k] {
        serde_json::Value::Null => "unknown".to_string(),
        serde_json::Value::String(v) => v.clone(),
        v => v.to_string(),
    };
    let _ = writeln!(
        md,
        "# kinseg compare: TernausNet-11 vs RASNet vs the dual-branch network\n"
    );
    let _ = writeln!(md, "{}\n", verdict.text);
    let _ = writeln!(md, "## Run\n");
    let _ = writeln!(
        md,
        "- commit `{}`{}; kinseg {}\n- machine: {} ({} cores, {} GiB, vector unit {}), {} {}\n- date (UTC): {}\n- command: `{}`\n- dataset: `{}`",
        p("commit"),
        if provenance["worktree_modified"] == json!(true) { " (with uncommitted changes)" } else { "" },
        p("kinseg_version"),
        p("cpu"),
        p("cores"),
        p("memory_gib"),
        p("vector_unit"),
        p("os"),
        p("arch"),
        p("date_utc"),
        p("command"),
        result.data_dir.display()
    );
    let _ = writeln!(
        md,
        "- settings: preset {}, {} videos × {} frames, network width {}, input {}×{}, {} epochs, batch {}{}, seed {} (data, smoke, noise directions), training seed {}, training recipe {}, smoke α {}, threshold {}",
        s.preset,
        s.videos,
        s.frames,
        s.width,
        s.height_px,
        s.width_px,
        s.epochs,
        s.batch,
        s.max_minutes.map(|m| format!(", at most {m} min per network")).unwrap_or_default(),
        s.seed,
        s.train_seed,
        if s.recipe {
            format!("on (corrupted frames, masks from kinematics perturbed by up to {} mm, dilated, eroded or dropped; selection on clean + corrupted validation)", s.jitter_max_mm)
        } else {
            "off (flips only)".to_string()
        },
        s.smoke_alpha,
        s.threshold
    );
    let _ = writeln!(
        md,
        "- protocol: every method is scored on each video's crop (none for synthetic frames) through the networks' \
         path (resized to {}×{} and back, 8 bits, the threshold): sim-only too; the oracle is the ground truth \
         sent through that path, the ceiling of the protocol\n- networks: `dual` is the paper's dual network plus a \
         direct path from the mask to the output (a learned gain times 2·mask − 1 added to the logits) and at least \
         16 sim-stem channels; `dual-paper`, when listed, is the paper's design as published; `dual-vgg` is `dual`'s \
         sim branch, fusion and mask path on TernausNet-11's VGG-11 encoder and decoder instead of RASNet's",
        s.height_px, s.width_px
    );
    if !training.is_empty() {
        let _ = writeln!(
            md,
            "\n| network | epochs | best validation IoU | training (s) |\n|:---|---:|---:|---:|"
        );
        for (name, t) in training {
            let _ = writeln!(
                md,
                "| {name} | {} | {:.4} | {:.0} |",
                t["epochs_done"],
                t["best_val_iou"].as_f64().unwrap_or(f64::NAN),
                t["seconds"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    let _ = writeln!(md, "\n| stage | seconds |\n|:---|---:|");
    for (k, v) in result.timings.stages() {
        let _ = writeln!(md, "| {k} | {v:.1} |");
    }
    let _ = writeln!(md, "\n## Results (Table 1 layout)\n");
    for t in &result.tables {
        let _ = writeln!(md, "{}", t.to_markdown());
    }
    if let Some(n) = &result.noise {
        let _ = writeln!(md, "## Kinematic-noise study\n");
        let _ = writeln!(
            md,
            "Every PSM base of each test video moved by the given translation (norm) in a seeded direction, masks \
             rendered again from the recorded kinematics; image-only networks do not read the masks.\n"
        );
        let _ = writeln!(md, "{}", n.to_markdown());
        let _ = writeln!(md, "![kinematic noise](plots/kinematic_noise.svg)\n");
    }
    if let Some(r) = &result.reliance {
        let _ = writeln!(md, "## Mask reliance\n");
        let _ = writeln!(
            md,
            "Every method that reads the simulated masks, tested again with every mask blanked (zero mask) and with \
             every frame given the mask of the frame half its video away (shuffled mask, the negative control). \
             Median IoU (%), the change from the recorded masks in parentheses.\n"
        );
        let _ = writeln!(md, "{}", r.to_markdown());
    }
    if let Some((source, records)) = &result.calibration {
        let _ = writeln!(md, "## Test-time calibration\n");
        let _ = writeln!(
            md,
            "Each test video's PSM bases corrected (6 DoF per arm) so that the rendered masks agree with {source}'s \
             predictions on that video (clean frames for the clean rows, smoky frames for the smoke rows; never the \
             ground truth), then the masks drawn again: the \"(calibrated)\" methods above and in the noise study. \
             IoU of the simulated masks with the predictions, inside the crop, median over frames.\n"
        );
        let _ = writeln!(
            md,
            "| video | condition | added error (mm) | IoU before | IoU after | kept | correction per arm (mm, °) |\n|:---|:---|---:|---:|---:|:---|:---|"
        );
        for r in records {
            let corr: Vec<String> = r
                .correction
                .iter()
                .map(|(arm, (t, a))| format!("{arm} {t:.2} mm {a:.2}°"))
                .collect();
            let _ = writeln!(
                md,
                "| {} | {} | {} | {:.3} | {:.3} | {} | {} |",
                r.video,
                r.condition,
                r.base_error_mm,
                r.median_iou_before,
                r.median_iou_after,
                if r.accepted { "yes" } else { "no" },
                if corr.is_empty() {
                    r.warnings.join("; ")
                } else {
                    corr.join(", ")
                }
            );
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(md, "## Figures\n");
    let iou = result.outcome.report("iou");
    for (subset, stem) in report_subsets().into_iter().zip(PLOT_STEMS) {
        if iou.is_some_and(|r| !r.groups(&subset).is_empty()) {
            let _ = writeln!(md, "![IoU, {}](plots/{stem}.svg)\n", subset.label);
        } else {
            let _ = writeln!(md, "No test frame is in the subset \"{}\".\n", subset.label);
        }
    }
    for (video, cond) in result.outcome.overlays.keys() {
        let c = cond.as_str();
        let _ = writeln!(md, "![{video}, {c}](overlays/{video}_{c}.png)\n");
    }
    md
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use std::collections::BTreeMap;
    use std::path::PathBuf;

    use kinseg_metrics::{FrameInfo, Report};

    use super::*;
    use crate::comparison::{report_subsets, CompareSettings, Timings, TrainingRecord, QUICK};
    use crate::experiment::Outcome;
    use crate::verdict::{verdict, VerdictSpec};

    fn outcome() -> ComparisonOutcome {
        let mut r = Report::new(
            "iou",
            vec![
                FrameInfo::new("video_9", "0"),
                FrameInfo::new("video_9", "0").with_smoke(true),
            ],
        );
        r.add_method("dual", vec![0.5, 0.25]).unwrap();
        let tables = vec![r.table(&report_subsets()).unwrap()];
        let mut timings = Timings::start();
        timings.record_s("test (clean + smoke)", 2.5);
        timings.record_s("total", 3.0);
        ComparisonOutcome {
            settings: CompareSettings { seed: 5, ..QUICK },
            data_dir: PathBuf::from("/data/set"),
            training: vec![(
                "dual".into(),
                TrainingRecord {
                    epochs_done: 2,
                    best_val_iou: 0.06931,
                    stopped_by_time: false,
                    seconds: 3.4,
                    train_frames: 12,
                    val_frames: 6,
                },
            )],
            outcome: Outcome {
                reports: vec![r],
                overlays: BTreeMap::new(),
            },
            tables,
            noise: None,
            reliance: None,
            calibration: None,
            timings,
        }
    }

    fn provenance(commit: Option<&str>, modified: Option<bool>) -> Provenance {
        Provenance {
            commit: commit.map(str::to_string),
            worktree_modified: modified,
            kinseg_version: "0.1.0".into(),
            cpu: None,
            cores: Some(2),
            memory_gib: Some(7.5),
            os: "linux".into(),
            arch: "x86_64".into(),
            vector_unit: Some("avx2".into()),
            date_utc: Some("2026-12-24T00:00:00Z".into()),
            command: "kinseg compare --quick".into(),
        }
    }

    #[test]
    fn the_run_section_and_figure_links_by_hand() {
        let result = outcome();
        let v = verdict(&result.tables[0], &VerdictSpec::paper());
        let md = markdown(
            &result,
            &result.training_json(),
            &provenance(None, None),
            &v,
        );
        let expected_run = "## Run\n\n\
            - commit `unknown`; kinseg 0.1.0\n\
            - machine: unknown (2 cores, 7.5 GiB, vector unit avx2), linux x86_64\n\
            - date (UTC): 2026-12-24T00:00:00Z\n\
            - command: `kinseg compare --quick`\n\
            - dataset: `/data/set`\n\
            - settings: preset quick, 4 videos × 6 frames, network width 0.125, input 128×160, 2 epochs, batch 2, \
            seed 5 (data, smoke, noise directions), training seed 0, training recipe on (corrupted frames, masks \
            from kinematics perturbed by up to 6 mm, dilated, eroded or dropped; selection on clean + corrupted validation), \
            smoke α 0.5, threshold 0.3\n\
            - protocol: every method is scored on each video's crop (none for synthetic frames) through the \
            networks' path (resized to 128×160 and back, 8 bits, the threshold): sim-only too; the oracle is the \
            ground truth sent through that path, the ceiling of the protocol\n\
            - networks: `dual` is the paper's dual network plus a direct path from the mask to the output (a \
            learned gain times 2·mask − 1 added to the logits) and at least 16 sim-stem channels; `dual-paper`, \
            when listed, is the paper's design as published; `dual-vgg` is `dual`'s sim branch, fusion and mask \
            path on TernausNet-11's VGG-11 encoder and decoder instead of RASNet's\n\n\
            | network | epochs | best validation IoU | training (s) |\n\
            |:---|---:|---:|---:|\n\
            | dual | 2 | 0.0693 | 3 |\n\n\
            | stage | seconds |\n\
            |:---|---:|\n\
            | test (clean + smoke) | 2.5 |\n\
            | total | 3.0 |\n";
        assert!(md.contains(expected_run), "{md}");
        assert!(md.starts_with(
            "# kinseg compare: TernausNet-11 vs RASNet vs the dual-branch network\n\n\
             The paper's ordering is not assessed: it needs ternausnet11, rasnet and dual.\n\n"
        ));
        assert!(md.contains("![IoU, no smoke](plots/iou_no_smoke.svg)\n"));
        assert!(md.contains("![IoU, smoke](plots/iou_smoke.svg)\n"));
        assert!(md.contains("No test frame is in the subset \"occluded frames, no smoke\".\n"));
        assert!(!md.contains("## Kinematic-noise study"));

        let md = markdown(
            &result,
            &result.training_json(),
            &provenance(Some("abc123"), Some(true)),
            &v,
        );
        assert!(md.contains("- commit `abc123` (with uncommitted changes); kinseg 0.1.0\n"));
    }
}
