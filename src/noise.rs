//! The kinematic-noise study the paper left as future work: how each method degrades when the simulated
//! masks it is given at test time come from kinematics with extra base (hand-eye) error.
//!
//! For a level of `e` mm, every PSM base of a test video is moved by a translation of norm `e` mm in a
//! direction drawn once per (seed, video, arm), the same direction at every level, so the levels form a curve
//! rather than independent draws. The masks are rendered again from the video's recorded kinematics, rig and
//! camera with the default rasteriser (which reproduces `kinseg synth`'s `simulation/` exactly at 0 mm).
//! Image-only methods do not read the masks, so their scores are the same at every level.

use std::path::Path;
use std::sync::Arc;

use image::GrayImage;
use kinseg_data::{frame_seed, Video};
use kinseg_kinematics::readers::read_trajectory;
use kinseg_kinematics::{ArmKind, Psm, Rig};
use kinseg_metrics::{Curve, LinePlotOptions, Report, Subset, Summary};
use kinseg_render::{
    Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder, ToolModel,
};
use nalgebra::{Translation3, Vector3};
use serde::Serialize;

use crate::experiment::{Condition, ExperimentError, Result};

/// A unit vector uniform on the sphere, from two 64-bit hashes.
fn direction(seed: u64, key: &str) -> Vector3<f64> {
    let u1 = (frame_seed(seed, key) >> 11) as f64 / (1u64 << 53) as f64;
    let u2 = (frame_seed(seed ^ 0x9E37_79B9_7F4A_7C15, key) >> 11) as f64 / (1u64 << 53) as f64;
    let z = 2.0 * u1 - 1.0;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = std::f64::consts::TAU * u2;
    Vector3::new(r * phi.cos(), r * phi.sin(), z)
}

/// The video's simulated masks rendered from its recorded kinematics with every PSM base moved by
/// `base_error_mm` (norm, mm) in a seeded direction; one mask per frame, in frame order (frame i = time step i).
pub fn perturbed_simulation(
    video: &Video,
    base_error_mm: f64,
    seed: u64,
) -> Result<Vec<GrayImage>> {
    if !(base_error_mm.is_finite() && base_error_mm >= 0.0) {
        return Err(ExperimentError::Invalid(format!(
            "base error {base_error_mm} mm: expected a non-negative number"
        )));
    }
    let missing = |what: &str| {
        ExperimentError::Invalid(format!(
            "video {}: the kinematic-noise study needs its {what} (none in the manifest)",
            video.name
        ))
    };
    let files = video
        .kinematics
        .as_ref()
        .ok_or_else(|| missing("kinematics files"))?;
    let layout = files.parsed_layout()?;
    let mut rig = match &video.rig {
        Some(p) => Rig::from_file(p)?,
        None => Rig::default(),
    };
    let camera = match &video.camera {
        Some(p) => Camera::from_file(p)?,
        None => return Err(missing("camera file")),
    };
    if (camera.width_px, camera.height_px) != video.frame_size {
        return Err(ExperimentError::Invalid(format!(
            "video {}: camera {}×{} but frames {}×{}",
            video.name, camera.width_px, camera.height_px, video.frame_size.0, video.frame_size.1
        )));
    }
    let psm = Psm::large_needle_driver();
    let mut arms = Vec::new();
    for (name, path) in files.psms() {
        let t = read_trajectory(path, ArmKind::Psm, layout)?;
        if t.num_steps() != video.frames.len() {
            return Err(ExperimentError::Invalid(format!(
                "{}: {} time steps for {} frames of video {}",
                path.display(),
                t.num_steps(),
                video.frames.len(),
                video.name
            )));
        }
        arms.push((name, t));
    }
    if arms.is_empty() {
        return Err(missing("PSM recordings"));
    }
    let ecm = match &files.ecm {
        Some(p) => Some(read_trajectory(p, ArmKind::Ecm, layout)?),
        None => None,
    };
    for (name, _) in &arms {
        let Some(mount) = rig.arms.get_mut(*name) else {
            return Err(ExperimentError::Invalid(format!(
                "video {}: the rig does not place {name}",
                video.name
            )));
        };
        let d = direction(seed, &format!("{}/{name}", video.name)) * (base_error_mm * 1e-3);
        mount.pose = Translation3::from(d) * mount.pose;
    }
    let builder = SceneBuilder::new(rig, psm, Arc::new(ToolModel::large_needle_driver()));
    let mut raster = Rasteriser::new(RasterOptions::default())?;
    let mut scene = Scene::default();
    let mut out = Vec::with_capacity(video.frames.len());
    for step in 0..video.frames.len() {
        let qs: Vec<(&str, &[f64])> = arms
            .iter()
            .map(|(n, t)| (*n, t.step(step).unwrap_or_default()))
            .collect();
        let ecm_q = ecm
            .as_ref()
            .and_then(|t| t.step(step))
            .and_then(|q| <[f64; 4]>::try_from(q).ok());
        builder.build_into(&qs, ecm_q.as_ref(), &mut scene)?;
        let mut mask = GrayImage::new(camera.width_px, camera.height_px);
        raster.render(&scene, &camera, &mut RenderTarget::mask_only(&mut mask))?;
        out.push(mask);
    }
    Ok(out)
}

/// One cell of the study: a method's overall score at one level and condition.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseRow {
    /// Added base error, mm.
    pub base_error_mm: f64,
    /// Clean or smoke.
    pub condition: &'static str,
    /// Method name.
    pub method: String,
    /// Overall per-frame score summary (fractions).
    pub summary: Summary,
}

/// The study: every method at every level, overall over the test frames.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseStudy {
    /// Metric name.
    pub metric: String,
    /// Levels, mm, in the order given.
    pub levels_mm: Vec<f64>,
    /// Methods, in report order.
    pub methods: Vec<String>,
    /// Cells.
    pub rows: Vec<NoiseRow>,
}

impl NoiseStudy {
    /// The study from one report per level (same methods and frames in each).
    pub fn from_reports(levels: &[(f64, &Report)]) -> Result<Self> {
        let Some((_, first)) = levels.first() else {
            return Err(ExperimentError::Invalid(
                "the kinematic-noise study needs at least one level".into(),
            ));
        };
        let methods: Vec<String> = first.method_names().iter().map(|s| s.to_string()).collect();
        let mut rows = Vec::new();
        for &(level, report) in levels {
            for (cond, subset) in [
                (Condition::Clean, Subset::clean()),
                (Condition::Smoke, Subset::smoke()),
            ] {
                let idx: Vec<usize> = report
                    .frames()
                    .iter()
                    .enumerate()
                    .filter(|(_, f)| subset.contains(f))
                    .map(|(i, _)| i)
                    .collect();
                if idx.is_empty() {
                    continue;
                }
                for m in &methods {
                    let scores = report.scores(m).ok_or_else(|| {
                        ExperimentError::Invalid(format!("level {level} mm has no method {m}"))
                    })?;
                    let s: Vec<f64> = idx.iter().map(|&i| scores[i]).collect();
                    rows.push(NoiseRow {
                        base_error_mm: level,
                        condition: cond.as_str(),
                        method: m.clone(),
                        summary: Summary::of(&s)?,
                    });
                }
            }
        }
        Ok(Self {
            metric: first.metric().to_string(),
            levels_mm: levels.iter().map(|l| l.0).collect(),
            methods,
            rows,
        })
    }

    fn cell(&self, level: f64, condition: &str, method: &str) -> Option<&Summary> {
        self.rows
            .iter()
            .find(|r| r.base_error_mm == level && r.condition == condition && r.method == method)
            .map(|r| &r.summary)
    }

    fn conditions(&self) -> Vec<&'static str> {
        let mut c: Vec<&'static str> = Vec::new();
        for r in &self.rows {
            if !c.contains(&r.condition) {
                c.push(r.condition);
            }
        }
        c
    }

    /// One Markdown table per condition: rows = added error, columns = methods, cells median / IQR in %.
    pub fn to_markdown(&self) -> String {
        let mut out = String::new();
        for cond in self.conditions() {
            out.push_str(&format!(
                "### {} (%) against added base error: {cond}\n\n| added base error (mm) | {} |\n|---:|{}\n",
                self.metric,
                self.methods.join(" | "),
                "---:|".repeat(self.methods.len())
            ));
            for &level in &self.levels_mm {
                let cells: Vec<String> = self
                    .methods
                    .iter()
                    .map(|m| {
                        self.cell(level, cond, m)
                            .map_or_else(|| "n/a".into(), kinseg_metrics::format_median_iqr)
                    })
                    .collect();
                out.push_str(&format!("| {level} | {} |\n", cells.join(" | ")));
            }
            out.push('\n');
        }
        out
    }

    /// Long-format CSV: level, condition, method, n, median, q1, q3, iqr, mean (fractions).
    pub fn to_csv(&self) -> String {
        let mut out = String::from("base_error_mm,condition,method,n,median,q1,q3,iqr,mean\n");
        for r in &self.rows {
            let s = &r.summary;
            out.push_str(&format!(
                "{},{},{},{},{},{},{},{},{}\n",
                r.base_error_mm, r.condition, r.method, s.n, s.median, s.q1, s.q3, s.iqr, s.mean
            ));
        }
        out
    }

    /// Median score (%) against the added error, one curve per (method, condition).
    pub fn curves(&self) -> Vec<Curve> {
        let mut curves = Vec::new();
        for cond in self.conditions() {
            for m in &self.methods {
                let points: Vec<(f64, f64)> = self
                    .levels_mm
                    .iter()
                    .filter_map(|&l| self.cell(l, cond, m).map(|s| (l, s.median * 100.0)))
                    .collect();
                if !points.is_empty() {
                    curves.push(Curve {
                        name: format!("{m} ({cond})"),
                        points,
                    });
                }
            }
        }
        curves
    }

    /// Writes the figure (SVG or PNG by extension).
    pub fn write_plot(&self, path: &Path) -> Result<()> {
        let opts = LinePlotOptions {
            title: format!("median {} against added base error", self.metric),
            x_label: "added base (hand-eye) error (mm)".into(),
            y_label: format!("median {} (%)", self.metric),
            ..LinePlotOptions::default()
        };
        Ok(kinseg_metrics::write_line_plot(
            path,
            &self.curves(),
            &opts,
        )?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_are_unit_seeded_and_spread() {
        let a = direction(1, "video11/PSM1");
        assert!((a.norm() - 1.0).abs() < 1e-12);
        assert_eq!(a, direction(1, "video11/PSM1"));
        assert_ne!(a, direction(1, "video11/PSM2"));
        assert_ne!(a, direction(2, "video11/PSM1"));
        // Uniform on the sphere: the mean of many directions is near the origin (|mean| ~ 1/sqrt(3n)).
        let n = 4000;
        let mean: Vector3<f64> = (0..n)
            .map(|i| direction(7, &format!("v{i}")))
            .sum::<Vector3<f64>>()
            / n as f64;
        assert!(mean.norm() < 0.05, "{mean:?}");
    }
}
