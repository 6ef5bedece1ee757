//! `kinseg compare --calibrate`: a test-time correction of each test video's kinematics computed from an
//! image-only network's predictions on that video (never its ground truth), the simulated masks re-rendered with
//! it, and the sim-mask methods tested again on them: the rows "sim-only (calibrated)" and, for example,
//! "dual-vgg (calibrated)".
//!
//! Each condition is calibrated from the frames as that condition shows them: the clean rows from the network's
//! predictions on the clean frames, the smoke rows from its predictions on the smoky frames. In the
//! kinematic-noise study the rig with the added base error is what gets calibrated, so the rows show how much of
//! the added error the correction recovers.

use std::collections::BTreeMap;
use std::path::Path;

use image::{GrayImage, RgbImage};
use kinseg_calibrate::{prediction_region, VideoCalibrator, VideoCorrections};
use kinseg_data::{add_smoke, frame_seed, read_rgb, RenderedSimulation, Video};
use kinseg_metrics::Report;
use kinseg_model::Segmenter;
use serde::Serialize;

use crate::experiment::{
    predict_at_ground_truth, Condition, Experiment, ExperimentError, Result, SmokeSpec,
};

/// What a calibrated method is called in the report.
pub fn calibrated_name(method: &str) -> String {
    format!("{method} (calibrated)")
}

/// One video's calibration at one noise level and condition, as `report.json` lists it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationRecord {
    /// The test video.
    pub video: String,
    /// Clean or smoke: which predictions it was fitted to.
    pub condition: &'static str,
    /// Added base error of the rig it corrected (mm).
    pub base_error_mm: f64,
    /// Median IoU of the simulated masks with the predictions (full resolution, inside the crop), before.
    pub median_iou_before: f64,
    /// The same after the correction.
    pub median_iou_after: f64,
    /// Whether the correction was kept.
    pub accepted: bool,
    /// Why not, when it was not.
    pub warnings: Vec<String>,
    /// Per arm: the correction's translation (mm) and rotation (degrees).
    pub correction: BTreeMap<String, (f64, f64)>,
    /// Seconds.
    pub seconds: f64,
}

/// The targets of the calibration: `seg`'s probability maps of every frame of every video under every condition
/// of `smoke` (clean, and smoky when given), at the ground truth's resolution, by (video, condition).
pub fn predict_targets(
    seg: &dyn Segmenter,
    videos: &[&Video],
    smoke: Option<SmokeSpec>,
    batch: usize,
    progress: &dyn Fn(u64),
) -> Result<BTreeMap<(String, Condition), Vec<GrayImage>>> {
    let mut out = BTreeMap::new();
    for video in videos {
        let mut clean_preds = Vec::with_capacity(video.frames.len());
        let mut smoke_preds = Vec::with_capacity(video.frames.len());
        for chunk in video.frames.chunks(batch.max(1)) {
            let clean: Vec<RgbImage> = chunk
                .iter()
                .map(|r| read_rgb(&r.frame))
                .collect::<std::result::Result<_, _>>()?;
            let size = clean[0].dimensions();
            clean_preds.extend(predict_at_ground_truth(
                seg, &clean, None, size, video.crop,
            )?);
            if let Some(s) = smoke {
                let mut f = clean;
                for (img, rec) in f.iter_mut().zip(chunk) {
                    add_smoke(img, frame_seed(s.seed, &rec.name), s.alpha)?;
                }
                smoke_preds.extend(predict_at_ground_truth(seg, &f, None, size, video.crop)?);
            }
            progress(chunk.len() as u64);
        }
        out.insert((video.name.clone(), Condition::Clean), clean_preds);
        if smoke.is_some() {
            out.insert((video.name.clone(), Condition::Smoke), smoke_preds);
        }
    }
    Ok(out)
}

/// Calibrates every video of `videos` as `sim` draws it against `targets` of `condition`; returns the corrections
/// (refused ones are none) and the records.
pub fn calibrate_videos(
    calibrator: &VideoCalibrator,
    sim: &RenderedSimulation,
    videos: &[&Video],
    targets: &BTreeMap<(String, Condition), Vec<GrayImage>>,
    condition: Condition,
    base_error_mm: f64,
) -> Result<(VideoCorrections, Vec<CalibrationRecord>)> {
    let mut corrections = BTreeMap::new();
    let mut records = Vec::new();
    for video in videos {
        let t = targets
            .get(&(video.name.clone(), condition))
            .ok_or_else(|| {
                ExperimentError::Invalid(format!("internal: no targets of {}", video.name))
            })?;
        let cal = calibrator
            .calibrate(sim, video, t, prediction_region(video))
            .map_err(|e| {
                ExperimentError::Invalid(format!("calibrating video {}: {e}", video.name))
            })?;
        records.push(CalibrationRecord {
            video: video.name.clone(),
            condition: condition.as_str(),
            base_error_mm,
            median_iou_before: cal.before.median,
            median_iou_after: cal.after.median,
            accepted: cal.calibration.accepted,
            warnings: cal.calibration.warnings.clone(),
            correction: cal
                .calibration
                .correction
                .arms
                .iter()
                .map(|(k, c)| (k.clone(), c.magnitude()))
                .collect(),
            seconds: cal.elapsed_s,
        });
        corrections.insert(video.name.clone(), cal.calibration.correction.clone());
    }
    Ok((VideoCorrections(corrections), records))
}

/// The calibrated rows at one noise level: `exp`'s methods (the sim-mask ones) run on `videos` with masks of
/// `make_sim()` corrected per condition (each condition run alone, with its own corrections), their scores renamed
/// with [`calibrated_name`]; one report per metric of `exp`, with the frames of `frames_like` (the main run's:
/// every clean frame, then every smoky one).
#[allow(clippy::too_many_arguments)] // the stage's inputs, each named at the call
pub fn calibrated_reports(
    exp: &mut Experiment,
    calibrator: &VideoCalibrator,
    make_sim: &dyn Fn() -> Result<RenderedSimulation>,
    dataset_root: &Path,
    videos: &[&Video],
    targets: &BTreeMap<(String, Condition), Vec<GrayImage>>,
    base_error_mm: f64,
    frames_like: &[Report],
    progress: &dyn Fn(u64),
) -> Result<(Vec<Report>, Vec<CalibrationRecord>)> {
    let mut records = Vec::new();
    let mut runs: Vec<Vec<Report>> = Vec::new();
    let only = exp.only;
    let result = (|| -> Result<()> {
        for condition in exp.conditions() {
            let sim = make_sim()?;
            let (corrections, recs) =
                calibrate_videos(calibrator, &sim, videos, targets, condition, base_error_mm)?;
            records.extend(recs);
            let sim = make_sim()?.with_adjustment(corrections);
            exp.only = Some(condition);
            runs.push(exp.run(dataset_root, videos, &sim, progress)?.reports);
        }
        Ok(())
    })();
    exp.only = only;
    result?;
    let internal = |what: String| ExperimentError::Invalid(format!("internal: {what}"));
    let mut reports = Vec::new();
    for main in frames_like {
        let metric = main.metric();
        // The runs' frames, in condition order, are the main run's.
        let per_run: Vec<&Report> = runs
            .iter()
            .map(|r| {
                r.iter()
                    .find(|r| r.metric() == metric)
                    .ok_or_else(|| internal(format!("no {metric} report")))
            })
            .collect::<Result<_>>()?;
        let frames: Vec<_> = per_run
            .iter()
            .flat_map(|r| r.frames().iter().cloned())
            .collect();
        if frames != main.frames() {
            return Err(internal(
                "the calibrated runs saw other frames than the main run".into(),
            ));
        }
        let mut merged = Report::new(metric, frames);
        for m in &exp.methods {
            let mut scores = Vec::with_capacity(main.frames().len());
            for r in &per_run {
                scores.extend_from_slice(
                    r.scores(m.name())
                        .ok_or_else(|| internal(format!("no scores of {}", m.name())))?,
                );
            }
            merged.add_method(calibrated_name(m.name()), scores)?;
        }
        reports.push(merged);
    }
    Ok((reports, records))
}

/// Adds the methods of `extra` (same metric and frames) to `report`.
pub fn add_methods(report: &mut Report, extra: &Report) -> Result<()> {
    if report.frames() != extra.frames() {
        return Err(ExperimentError::Invalid(
            "internal: reports of other frames cannot be merged".into(),
        ));
    }
    for name in extra.method_names() {
        let scores = extra.scores(name).unwrap_or_default().to_vec();
        report.add_method(name.to_string(), scores)?;
    }
    Ok(())
}
