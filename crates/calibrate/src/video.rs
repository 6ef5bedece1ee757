//! Calibrating a dataset's video: its kinematics, rig, camera and tool from a [`RenderedSimulation`] (so the
//! rig already carries that source's adjustments, e.g. an added base error), a target per frame, the fit at a
//! working resolution, and the agreement before and after at the frames' own resolution.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use image::GrayImage;
use kinseg_data::{load_ground_truth, read_gray, FrameRecord, RenderedSimulation, Video};
use kinseg_kinematics::{KinematicSource, Rig};
use kinseg_render::{
    psm_arms, Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder,
};
use rayon::prelude::*;
use serde::Serialize;

use crate::calibrator::{
    median_iou, Calibration, CalibrationOptions, Calibrator, PRIOR_WEIGHT,
    PRIOR_WEIGHT_GROUND_TRUTH,
};
use crate::error::{CalibrationError, Result};
use crate::target::{PixelRect, Region, Target};

/// Where a video's target masks come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TargetSource {
    /// The dataset's ground truth (e.g. a green-screen take), scored over the whole frame.
    GroundTruth,
    /// Probability maps `DIR/<video>/<frame>.png` (as `kinseg predict` writes them), scored inside the crop the
    /// network saw (the dataset's preprocessing crop for the frame size; the whole frame without one).
    Predictions(PathBuf),
}

impl TargetSource {
    /// The prior's weight for this kind of target: [`PRIOR_WEIGHT_GROUND_TRUTH`] for the ground truth (exact
    /// masks), [`PRIOR_WEIGHT`] for predictions (which can be wrong).
    pub fn default_prior_weight(&self) -> f64 {
        match self {
            Self::GroundTruth => PRIOR_WEIGHT_GROUND_TRUTH,
            Self::Predictions(_) => PRIOR_WEIGHT,
        }
    }

    /// `video`'s target masks in frame order, and the region of the frame that counts (x, y, width, height).
    pub fn load(&self, video: &Video) -> Result<(Vec<GrayImage>, PixelRect)> {
        let (w, h) = video.frame_size;
        match self {
            Self::GroundTruth => {
                let masks = video
                    .frames
                    .iter()
                    .map(load_ground_truth)
                    .collect::<std::result::Result<Vec<_>, _>>()?;
                Ok((masks, (0, 0, w, h)))
            }
            Self::Predictions(dir) => {
                let mut masks = Vec::with_capacity(video.frames.len());
                for rec in &video.frames {
                    masks.push(read_gray(&prediction_file(dir, video, rec)?)?);
                }
                Ok((masks, prediction_region(video)))
            }
        }
    }
}

/// The prediction of `rec` (a frame of `video`) in `dir`: `dir/<video>/<frame>.png`; fails naming the file when it
/// is not there.
pub fn prediction_file(dir: &Path, video: &Video, rec: &FrameRecord) -> Result<PathBuf> {
    let path = dir.join(&video.name).join(format!("{}.png", rec.name));
    if !path.is_file() {
        return Err(CalibrationError::MissingTarget {
            path,
            video: video.name.clone(),
            frame: rec.name.clone(),
        });
    }
    Ok(path)
}

/// The region of `video`'s frames a network's prediction covers (x, y, width, height): the video's crop.
pub fn prediction_region(video: &Video) -> PixelRect {
    match video.crop {
        Some(c) => (c.x, c.y, c.width, c.height),
        None => (0, 0, video.frame_size.0, video.frame_size.1),
    }
}

/// Per-frame agreement of rendered masks with the target at the frames' resolution (binary: target ≥ 128).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Agreement {
    /// IoU per frame inside the region (`None`: neither tool nor target there).
    pub per_frame: Vec<Option<f64>>,
    /// Their median.
    pub median: f64,
}

/// One video's calibration.
#[derive(Debug, Clone, Serialize)]
pub struct VideoCalibration {
    /// The video.
    pub video: String,
    /// The arms fitted.
    pub arms: Vec<String>,
    /// The settings of the fit (the prior's weight among them: its default depends on the target).
    pub options: CalibrationOptions,
    /// The fit (working resolution).
    pub calibration: Calibration,
    /// The corrected rig (the source's rig with the correction; uncorrected when refused).
    #[serde(skip)]
    pub rig: Rig,
    /// The rig before correction.
    #[serde(skip)]
    pub rig_before: Rig,
    /// Agreement with the target at the frames' resolution, uncorrected.
    pub before: Agreement,
    /// The same, corrected.
    pub after: Agreement,
    /// Working resolution (width, height).
    pub working_size: (u32, u32),
    /// Seconds spent.
    pub elapsed_s: f64,
}

/// Calibrates videos: the options, the working width and which arms.
#[derive(Debug, Clone)]
pub struct VideoCalibrator {
    /// The fit's settings.
    pub options: CalibrationOptions,
    /// Width of the working resolution (px; the height keeps the frame's aspect; never above the frame's).
    pub working_width_px: u32,
    /// Arms to fit (`None`: every PSM of the video's kinematics).
    pub arms: Option<Vec<String>>,
    /// Workers (0: one per thread of rayon's pool).
    pub workers: usize,
}

impl Default for VideoCalibrator {
    /// Default options at 320 px wide, every PSM.
    fn default() -> Self {
        Self {
            options: CalibrationOptions::default(),
            working_width_px: 320,
            arms: None,
            workers: 0,
        }
    }
}

impl VideoCalibrator {
    /// The working size for frames of `frame_size`.
    pub fn working_size(&self, frame_size: (u32, u32)) -> (u32, u32) {
        let (w, h) = frame_size;
        if self.working_width_px >= w || self.working_width_px == 0 {
            return (w, h);
        }
        let ww = self.working_width_px;
        let wh = ((f64::from(h) * f64::from(ww) / f64::from(w)).round() as u32).max(1);
        (ww, wh)
    }

    /// Calibrates `video`'s rig as `sim` draws it (its kinematics, rig with adjustments, camera, tool) to
    /// `targets` (one per frame, the frames' size), scored inside `region` (x, y, width, height of the frame).
    pub fn calibrate(
        &self,
        sim: &RenderedSimulation,
        video: &Video,
        targets: &[GrayImage],
        region: PixelRect,
    ) -> Result<VideoCalibration> {
        let t0 = Instant::now();
        let camera = RenderedSimulation::camera_of(video)?;
        let source = sim.kinematics_of(video)?;
        if source.num_steps() != video.frames.len() || targets.len() != video.frames.len() {
            return Err(CalibrationError::Invalid(format!(
                "video {}: {} frames, {} time steps of kinematics, {} targets",
                video.name,
                video.frames.len(),
                source.num_steps(),
                targets.len()
            )));
        }
        let all = psm_arms(&*source);
        let arms = match &self.arms {
            Some(list) => {
                for a in list {
                    if !all.iter().any(|b| b.eq_ignore_ascii_case(a)) {
                        return Err(CalibrationError::Invalid(format!(
                            "video {}: arm {a} is not in its kinematics (they have {})",
                            video.name,
                            all.join(", ")
                        )));
                    }
                }
                all.iter()
                    .filter(|b| list.iter().any(|a| a.eq_ignore_ascii_case(b)))
                    .cloned()
                    .collect()
            }
            None => all.clone(),
        };
        let rig = sim.video_rig(video, &all)?;
        let (arm, model) = sim.tool();
        let (ww, wh) = self.working_size(video.frame_size);
        let working = camera.resized(ww, wh)?;
        let region_w = Region::scaled(region, video.frame_size, (ww, wh));
        let target = Target::from_images(targets, ww, wh, region_w)?;
        let mut cal = Calibrator::new(
            rig.clone(),
            Arc::clone(arm),
            Arc::clone(model),
            working,
            arms.clone(),
        )?;
        if self.workers > 0 {
            cal = cal.with_workers(self.workers);
        }
        let calibration = cal.calibrate(&*source, &target, &self.options)?;
        let corrected = calibration.correction.apply(&rig);
        let full = Region::scaled(region, video.frame_size, video.frame_size);
        let builder =
            |r: &Rig| SceneBuilder::with_arm(r.clone(), Arc::clone(arm), Arc::clone(model));
        let all_refs: Vec<&str> = all.iter().map(String::as_str).collect();
        let before = agreement(&builder(&rig), &*source, &all_refs, &camera, targets, full)?;
        let after = agreement(
            &builder(&corrected),
            &*source,
            &all_refs,
            &camera,
            targets,
            full,
        )?;
        Ok(VideoCalibration {
            video: video.name.clone(),
            arms,
            options: self.options.clone(),
            calibration,
            rig: corrected,
            rig_before: rig,
            before,
            after,
            working_size: (ww, wh),
            elapsed_s: t0.elapsed().as_secs_f64(),
        })
    }
}

/// Binary IoU per frame of the masks `builder` draws of `arms` with the targets (≥ 128) inside `region`.
pub fn agreement(
    builder: &SceneBuilder,
    source: &dyn KinematicSource,
    arms: &[&str],
    camera: &Camera,
    targets: &[GrayImage],
    region: Region,
) -> Result<Agreement> {
    let n = targets.len();
    let w = camera.width_px as usize;
    // Scenes are built in order (the source need not be Sync), masks drawn and scored in parallel.
    let mut scenes = Vec::with_capacity(n);
    for f in 0..n {
        let mut scene = Scene::default();
        builder.build_step_into(source, f, arms, &mut scene)?;
        scenes.push(scene);
    }
    let per_frame = scenes
        .par_iter()
        .zip(targets)
        .map_init(
            || {
                (
                    Rasteriser::new(RasterOptions::default()),
                    vec![0u8; camera.pixel_count()],
                )
            },
            |(r, mask), (scene, t)| -> Result<Option<f64>> {
                let r = r
                    .as_mut()
                    .map_err(|e| CalibrationError::Invalid(e.to_string()))?;
                r.render(scene, camera, &mut RenderTarget::mask_only(mask))?;
                let (mut i, mut u) = (0usize, 0usize);
                for y in region.y0..region.y1 {
                    for x in region.x0..region.x1 {
                        let a = mask[y * w + x] != 0;
                        let b = t.as_raw()[y * w + x] >= 128;
                        i += usize::from(a && b);
                        u += usize::from(a || b);
                    }
                }
                Ok((u > 0).then(|| i as f64 / u as f64))
            },
        )
        .collect::<Result<Vec<_>>>()?;
    let median = median_iou(&per_frame);
    Ok(Agreement { per_frame, median })
}

/// Writes `CAL/<video>/rig.toml` (the corrected rig) and `CAL/<video>/calibration.json` (the report), atomically.
pub fn write_video_calibration(dir: &Path, cal: &VideoCalibration) -> Result<PathBuf> {
    let out = dir.join(&cal.video);
    std::fs::create_dir_all(&out).map_err(|source| kinseg_io::IoError::Write {
        path: out.clone(),
        source,
    })?;
    kinseg_io::write_atomic(&out.join("rig.toml"), cal.rig.to_toml_string().as_bytes())?;
    let json = serde_json::to_string_pretty(cal)
        .map_err(|e| CalibrationError::Invalid(format!("calibration report: {e}")))?;
    kinseg_io::write_atomic(&out.join("calibration.json"), json.as_bytes())?;
    Ok(out)
}
