//! `kinseg calibrate`: per video and PSM, the correction of the base pose (and with `--dof base+joints` the zero
//! offsets of joints 2 and 3) whose rendered tool silhouettes agree best with target masks: the dataset's ground
//! truth or a folder of predictions `PRED_DIR/<video>/<frame>.png` (see `kinseg_calibrate`).
//!
//! Writes per video `CAL/<video>/rig.toml` (the video's rig with the correction; `kinseg render --rig` and a
//! manifest's `rig = …` read it) and `CAL/<video>/calibration.json` (the fit's report), and at the end
//! `CAL/summary.csv`, one row per video. A calibration the fit refuses (a target that does not look like the
//! kinematics' tools, a correction on the bounds) is printed as `warning: <video>: …`, still writes the
//! uncorrected rig.toml and is not an error.
//!
//! On a synthetic dataset (`rig_true.toml` beside each video: evaluation only, see `kinseg_data::truth`) the
//! summary also scores the corrected bases against the truth. Joint 1's zero offset turns the arm about its
//! base's z axis before anything else, so no image tells it from a base rotation: the corrected base is compared
//! with the *image-equivalent* true base `true_pose · L1(q + o1_true − o1_fit) · L1(q)⁻¹` (`L1` the arm's link-1
//! frame), and also, raw, with the true pose.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clap::Args;
use kinseg_calibrate::{
    median, prediction_file, truth_error, write_video_calibration, Dof, TargetSource, TruthError,
    VideoCalibration, VideoCalibrator,
};
use kinseg_data::{read_true_rig, RenderedSimulation, Split, Video};
use kinseg_kinematics::Rig;

use super::dataset_args::DatasetArgs;
use super::progress::progress_bar;

/// Arguments of `kinseg calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Dataset: a folder with `manifest.toml` (the videos need kinematics, rig and camera files).
    #[arg(long, value_name = "DIR")]
    pub data: PathBuf,
    #[command(flatten)]
    pub dataset: DatasetArgs,
    /// Only the videos of this split (train, val or test); default: every video.
    #[arg(long, value_name = "SPLIT", conflicts_with = "video")]
    pub split: Option<String>,
    /// Only this video (by name).
    #[arg(long, value_name = "NAME")]
    pub video: Option<String>,
    /// The masks to align to: `ground-truth` (the dataset's) or a folder of predictions
    /// `PRED_DIR/<video>/<frame>.png` (8-bit probabilities, as `kinseg predict` writes them).
    #[arg(long, value_name = "ground-truth|PRED_DIR")]
    pub target: String,
    /// What is fitted per arm: `base` (6 DoF) or `base+joints` (also the zero offsets of joints 2 and 3).
    #[arg(long, default_value = "base", value_name = "base|base+joints")]
    pub dof: String,
    /// The PSMs to fit, comma-separated (`psm1,psm2`, case-insensitive); default: every PSM of each video.
    #[arg(long, value_name = "LIST")]
    pub arms: Option<String>,
    /// Width of the working resolution of the fit (px; the height keeps the aspect; 0: the frames').
    #[arg(long, default_value_t = 320, value_name = "PX")]
    pub width_px: u32,
    /// Starts of the search at the coarsest level (the uncorrected rig and seeded random corrections).
    #[arg(long, default_value_t = 3)]
    pub starts: usize,
    /// Seed of the random starts.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Smallest fitted median IoU for a correction to be kept.
    #[arg(long, default_value_t = 0.5)]
    pub min_iou: f64,
    /// Largest plausible base translation (mm): a correction that ends on it is refused.
    #[arg(long, default_value_t = 25.0, value_name = "MM")]
    pub max_translation_mm: f64,
    /// Largest plausible base rotation (degrees): a correction that ends on it is refused.
    #[arg(long, default_value_t = 10.0, value_name = "DEG")]
    pub max_rotation_deg: f64,
    /// Weight of the prior on the correction's size (at 5 mm and 2°), subtracted from the mean IoU; 0: none.
    /// [default: 0.001 with --target ground-truth, 0.01 with predictions]
    #[arg(long, value_name = "W")]
    pub prior_weight: Option<f64>,
    /// Output folder: `<video>/rig.toml`, `<video>/calibration.json`, `summary.csv` (created).
    #[arg(long, value_name = "CAL")]
    pub out: PathBuf,
}

/// One video's outcome, for the summary.
struct Row {
    cal: VideoCalibration,
    /// Per calibrated arm, its error against the truth (synthetic datasets only).
    truth: Vec<(String, TruthError)>,
}

/// The videos `args` select, in dataset order.
fn selected_videos<'d>(
    args: &CalibrateArgs,
    videos: &'d [Video],
) -> anyhow::Result<Vec<&'d Video>> {
    if let Some(name) = &args.video {
        return match videos.iter().find(|v| &v.name == name) {
            Some(v) => Ok(vec![v]),
            None => bail!(
                "--video {name}: no such video in {} (it has {})",
                args.data.display(),
                videos
                    .iter()
                    .map(|v| v.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
    }
    let split: Option<Split> = args
        .split
        .as_deref()
        .map(|s| s.parse().with_context(|| format!("--split {s:?}")))
        .transpose()?;
    let out: Vec<&Video> = videos
        .iter()
        .filter(|v| split.is_none_or(|s| v.split == s))
        .collect();
    if out.is_empty() {
        bail!(
            "{}: no videos{} to calibrate",
            args.data.display(),
            args.split
                .as_deref()
                .map_or(String::new(), |s| format!(" in split {s}"))
        );
    }
    Ok(out)
}

/// Fails, before anything is fitted, when a prediction folder lacks a frame's mask of a selected video.
fn check_predictions(dir: &Path, videos: &[&Video]) -> anyhow::Result<()> {
    if !dir.is_dir() {
        bail!(
            "--target {}: not a folder of predictions <video>/<frame>.png (nor `ground-truth`)",
            dir.display()
        );
    }
    for video in videos {
        for rec in &video.frames {
            prediction_file(dir, video, rec)?;
        }
    }
    Ok(())
}

/// `--arms` as a list of names (`None`: every PSM).
fn arm_names(text: Option<&str>) -> anyhow::Result<Option<Vec<String>>> {
    let Some(text) = text else {
        return Ok(None);
    };
    let names: Vec<String> = text
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(str::to_ascii_uppercase)
        .collect();
    if names.is_empty() {
        bail!("--arms {text:?}: expected PSM names such as psm1,psm2");
    }
    Ok(Some(names))
}

/// The line printed for one video: IoU before → after (full resolution), the correction per arm, seconds.
fn video_line(cal: &VideoCalibration, dof: Dof) -> String {
    let c = &cal.calibration;
    let mut line = format!(
        "{}: median IoU {:.3} → {:.3}",
        cal.video, cal.before.median, cal.after.median
    );
    for arm in &cal.arms {
        let (t_mm, r_deg) = c
            .correction
            .arms
            .get(arm)
            .map_or((0.0, 0.0), |a| a.magnitude());
        let _ = write!(line, "; {arm} {t_mm:.2} mm {r_deg:.2}°");
        if dof == Dof::BaseJoints {
            if let Some(a) = c.correction.arms.get(arm) {
                let _ = write!(
                    line,
                    " (joint 2 {:+.3}°, joint 3 {:+.2} mm)",
                    a.joint_offsets[1].to_degrees(),
                    a.joint_offsets[2] * 1e3
                );
            }
        }
    }
    if !c.accepted {
        let fitted: Vec<String> = cal
            .arms
            .iter()
            .filter_map(|arm| c.fitted.arms.get(arm).map(|a| (arm, a.magnitude())))
            .map(|(arm, (t, r))| format!("{arm} {t:.2} mm {r:.2}°"))
            .collect();
        let _ = write!(line, "; refused (fitted {})", fitted.join(", "));
    }
    let _ = write!(line, "; {:.1} s", cal.elapsed_s);
    line
}

/// Median of finite values (NaN when none).
fn median_finite(values: impl IntoIterator<Item = f64>) -> f64 {
    median(
        &values
            .into_iter()
            .filter(|x| x.is_finite())
            .collect::<Vec<_>>(),
    )
}

/// `summary.csv`: one row per video; per arm (of any video) its correction and, with a truth, its errors.
fn summary_csv(rows: &[Row], dof: Dof) -> String {
    let arms: BTreeSet<&str> = rows
        .iter()
        .flat_map(|r| r.cal.arms.iter().map(String::as_str))
        .collect();
    let with_truth = rows.iter().any(|r| !r.truth.is_empty());
    let mut per_arm = vec!["correction_mm", "correction_deg"];
    if with_truth {
        per_arm.extend([
            "error_mm",
            "error_deg",
            "error_before_mm",
            "error_before_deg",
            "raw_error_mm",
            "raw_error_deg",
        ]);
        if dof == Dof::BaseJoints {
            per_arm.extend(["joint2_error_deg", "joint3_error_mm"]);
        }
    }
    let mut out = String::from("video,arms,median_iou_before,median_iou_after,accepted,seconds");
    for arm in &arms {
        for col in &per_arm {
            let _ = write!(out, ",{}_{col}", arm.to_ascii_lowercase());
        }
    }
    out.push('\n');
    for r in rows {
        let c = &r.cal;
        let _ = write!(
            out,
            "{},{},{:.4},{:.4},{},{:.2}",
            c.video,
            c.arms.len(),
            c.before.median,
            c.after.median,
            c.calibration.accepted,
            c.elapsed_s
        );
        for arm in &arms {
            let mut cells: Vec<String> = vec![String::new(); per_arm.len()];
            if let Some(a) = c.calibration.correction.arms.get(*arm) {
                let (t, d) = a.magnitude();
                cells[0] = format!("{t:.3}");
                cells[1] = format!("{d:.4}");
            } else if c.arms.iter().any(|x| x == arm) {
                cells[0] = "0.000".into();
                cells[1] = "0.0000".into();
            }
            if let Some((_, e)) = r.truth.iter().find(|(n, _)| n == arm) {
                let mut vals = vec![
                    format!("{:.3}", e.equivalent_mm),
                    format!("{:.4}", e.equivalent_deg),
                    format!("{:.3}", e.before_mm),
                    format!("{:.4}", e.before_deg),
                    format!("{:.3}", e.raw_mm),
                    format!("{:.4}", e.raw_deg),
                ];
                if let Some((j2, j3)) = e.joints {
                    vals.extend([format!("{j2:.4}"), format!("{j3:.3}")]);
                }
                for (cell, v) in cells[2..].iter_mut().zip(vals) {
                    *cell = v;
                }
            }
            for cell in cells {
                out.push(',');
                out.push_str(&cell);
            }
        }
        out.push('\n');
    }
    out
}

/// Runs `kinseg calibrate`.
pub fn run(args: &CalibrateArgs) -> anyhow::Result<()> {
    // Options first: a bad one fails before any file is read.
    let dof: Dof = args
        .dof
        .parse()
        .with_context(|| format!("--dof {:?}", args.dof))?;
    let mut calibrator = VideoCalibrator {
        working_width_px: args.width_px,
        arms: arm_names(args.arms.as_deref())?,
        ..VideoCalibrator::default()
    };
    calibrator.options.dof = dof;
    calibrator.options.starts = args.starts;
    calibrator.options.seed = args.seed;
    calibrator.options.min_iou = args.min_iou;
    calibrator.options.max_translation_mm = args.max_translation_mm;
    calibrator.options.max_rotation_deg = args.max_rotation_deg;
    let target = if args.target == "ground-truth" {
        TargetSource::GroundTruth
    } else {
        TargetSource::Predictions(PathBuf::from(&args.target))
    };
    calibrator.options.prior_weight = args
        .prior_weight
        .unwrap_or_else(|| target.default_prior_weight());
    calibrator.options.validate().context(
        "--starts, --min-iou, --max-translation-mm, --max-rotation-deg or --prior-weight",
    )?;

    let opened = args.dataset.open(&args.data)?;
    let videos = selected_videos(args, &opened.dataset.videos)?;
    match &target {
        TargetSource::GroundTruth => opened.require_ground_truth("--target ground-truth")?,
        TargetSource::Predictions(dir) => check_predictions(dir, &videos)?,
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create the output folder", args.out.display()))?;

    // The dataset's folder (`source` names its manifest file).
    let source = &opened.dataset.source;
    let root = if source.is_file() {
        source.parent().unwrap_or(Path::new("."))
    } else {
        source.as_path()
    };
    let sim = RenderedSimulation::new();
    let kin = sim.tool().0;
    let bar = progress_bar(videos.len() as u64, "calibrate");
    let mut rows = Vec::with_capacity(videos.len());
    for video in videos {
        bar.set_message(format!("calibrate {}", video.name));
        let (targets, region) = target
            .load(video)
            .with_context(|| format!("video {}: cannot load the target masks", video.name))?;
        let cal = calibrator
            .calibrate(&sim, video, &targets, region)
            .with_context(|| format!("video {}: calibration failed", video.name))?;
        write_video_calibration(&args.out, &cal).with_context(|| {
            format!(
                "video {}: cannot write its calibration into {}",
                video.name,
                args.out.display()
            )
        })?;
        let true_rig: Option<Rig> = read_true_rig(root, &video.name)
            .with_context(|| format!("video {}: cannot read its true rig", video.name))?;
        let mut truth = Vec::new();
        if let Some(true_rig) = &true_rig {
            for arm in &cal.arms {
                let (Some(t), Some(b), Some(a)) = (
                    true_rig.arms.get(arm),
                    cal.rig_before.arms.get(arm),
                    cal.rig.arms.get(arm),
                ) else {
                    continue;
                };
                let e = truth_error(&**kin, t, b, a, dof)
                    .with_context(|| format!("video {}: {arm} against its true rig", video.name))?;
                truth.push((arm.clone(), e));
            }
        }
        bar.suspend(|| {
            println!("{}", video_line(&cal, dof));
            for w in &cal.calibration.warnings {
                eprintln!("warning: {}: {w}", video.name);
            }
        });
        bar.inc(1);
        rows.push(Row { cal, truth });
    }
    bar.finish_and_clear();

    let summary = args.out.join("summary.csv");
    kinseg_io::write_atomic(&summary, summary_csv(&rows, dof).as_bytes())
        .with_context(|| format!("{}: cannot write the summary", summary.display()))?;
    let accepted = rows.iter().filter(|r| r.cal.calibration.accepted).count();
    println!(
        "{} of {} videos corrected; median IoU over videos {:.3} → {:.3}; wrote {}",
        accepted,
        rows.len(),
        median_finite(rows.iter().map(|r| r.cal.before.median)),
        median_finite(rows.iter().map(|r| r.cal.after.median)),
        summary.display()
    );
    let errors: Vec<&TruthError> = rows
        .iter()
        .flat_map(|r| r.truth.iter().map(|(_, e)| e))
        .collect();
    if !errors.is_empty() {
        let m = |f: fn(&TruthError) -> f64| median_finite(errors.iter().map(|e| f(e)));
        let mut line = format!(
            "against the true rigs ({} arms of {} videos, medians): base error {:.2} mm {:.3}° (uncorrected {:.2} mm {:.3}°; joint 1 folded into the base), raw {:.2} mm {:.3}°",
            errors.len(),
            rows.iter().filter(|r| !r.truth.is_empty()).count(),
            m(|e| e.equivalent_mm),
            m(|e| e.equivalent_deg),
            m(|e| e.before_mm),
            m(|e| e.before_deg),
            m(|e| e.raw_mm),
            m(|e| e.raw_deg),
        );
        if dof == Dof::BaseJoints {
            let _ = write!(
                line,
                "; |joint 2 offset error| {:.3}°, |joint 3 offset error| {:.2} mm",
                m(|e| e.joints.map_or(f64::NAN, |j| j.0.abs())),
                m(|e| e.joints.map_or(f64::NAN, |j| j.1.abs())),
            );
        }
        println!("{line}");
    }
    Ok(())
}
