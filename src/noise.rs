//! The kinematic-noise study the paper left as future work: how each method degrades when the simulated
//! masks it is given at test time come from kinematics with extra base (hand-eye) error.
//!
//! For a level of `e` mm, every PSM base of a test video is moved by a translation of norm `e` mm in a
//! direction drawn once per (seed, video, arm), the same direction at every level, so the levels form a curve
//! rather than independent draws. The masks are rendered again from the video's recorded kinematics, rig and
//! camera with the default rasteriser (which reproduces `kinseg synth`'s `simulation/` exactly at 0 mm).
//! Image-only methods do not read the masks, so their scores are the same at every level.

use std::path::Path;

use image::GrayImage;
use kinseg_data::{frame_seed, RenderedSimulation, SimMaskSource, Video};
use kinseg_kinematics::{Rig, RigAdjustment};
use kinseg_metrics::{Curve, CurveStyle, LinePlotOptions, Panel, Report, Subset, Summary};
use nalgebra::{Translation3, Vector3};
use serde::Serialize;

use crate::experiment::{
    Condition, Experiment, ExperimentError, Result, SimSourceFn, StageProgress,
};

/// A unit vector uniform on the sphere, from two 64-bit hashes.
fn direction(seed: u64, key: &str) -> Vector3<f64> {
    let u1 = (frame_seed(seed, key) >> 11) as f64 / (1u64 << 53) as f64;
    let u2 = (frame_seed(seed ^ 0x9E37_79B9_7F4A_7C15, key) >> 11) as f64 / (1u64 << 53) as f64;
    let z = 2.0 * u1 - 1.0;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = std::f64::consts::TAU * u2;
    Vector3::new(r * phi.cos(), r * phi.sin(), z)
}

/// The study's added base (hand-eye) error as a [`RigAdjustment`]: every PSM base of a video's rig moved by a
/// translation of norm `base_error_mm` in a direction drawn once per (seed, video, arm), the same at every level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseError {
    base_error_mm: f64,
    seed: u64,
}

impl BaseError {
    /// `base_error_mm` (norm, mm) in directions drawn from `seed`. Fails unless the error is a non-negative number.
    pub fn new(base_error_mm: f64, seed: u64) -> Result<Self> {
        if !(base_error_mm.is_finite() && base_error_mm >= 0.0) {
            return Err(ExperimentError::Invalid(format!(
                "base error {base_error_mm} mm: expected a non-negative number"
            )));
        }
        Ok(Self {
            base_error_mm,
            seed,
        })
    }

    /// The norm of the added translation, mm.
    pub fn base_error_mm(&self) -> f64 {
        self.base_error_mm
    }

    /// The seed of the directions.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The translation (m) added to `arm`'s base in `video`.
    pub fn offset_m(&self, video: &str, arm: &str) -> Vector3<f64> {
        direction(self.seed, &format!("{video}/{arm}")) * (self.base_error_mm * 1e-3)
    }
}

impl RigAdjustment for BaseError {
    fn adjust(&self, video: &str, rig: &mut Rig) -> kinseg_kinematics::Result<()> {
        for (name, mount) in &mut rig.arms {
            mount.pose = Translation3::from(self.offset_m(video, name)) * mount.pose;
        }
        Ok(())
    }
}

/// The study's simulated masks: rendered again from each video's recording, rig and camera with the default
/// rasteriser ([`RenderedSimulation::new`]), every PSM base moved by [`BaseError`].
pub fn noise_simulation(base_error_mm: f64, seed: u64) -> Result<RenderedSimulation> {
    Ok(RenderedSimulation::new().with_adjustment(BaseError::new(base_error_mm, seed)?))
}

/// All of the video's masks of [`noise_simulation`] at once, one per frame in frame order (frame i = time step
/// i): for checks and figures; an experiment streams them per batch instead.
pub fn perturbed_simulation(
    video: &Video,
    base_error_mm: f64,
    seed: u64,
) -> Result<Vec<GrayImage>> {
    let source = noise_simulation(base_error_mm, seed)?;
    let mut masks = source.for_video(video)?;
    let mut out = Vec::with_capacity(masks.num_frames());
    masks.masks_into(0..masks.num_frames(), &mut out)?;
    Ok(out)
}

/// The simulated masks of a noise level (mm of added base error): a [`SimMaskSource`] per level.
pub type SimsAtLevel<'a> = dyn Fn(f64) -> Result<Box<dyn SimMaskSource>> + 'a;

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
    /// Runs the study of `metric` (one of `exp`'s metrics, e.g. "iou"): every method of `exp` that reads
    /// simulated masks is tested again on `videos` (of the dataset at `dataset_root`) with the masks of
    /// `sims_at(level)` at every level of `levels_mm`; the others keep their scores of `base` (the experiment's
    /// own reports of the same videos, whose `metric` report is the level-0 row: its masks are the recorded
    /// ones). `exp`'s methods and that metric are lent to the study and given back in their order, also on error.
    #[allow(clippy::too_many_arguments)] // the study's inputs, each named at the call
    pub fn run<P: StageProgress + ?Sized>(
        exp: &mut Experiment,
        metric: &str,
        base: &[Report],
        dataset_root: &Path,
        videos: &[&Video],
        levels_mm: &[f64],
        sims_at: &SimsAtLevel<'_>,
        progress: &mut P,
    ) -> Result<Self> {
        let iou = base.iter().find(|r| r.metric() == metric).ok_or_else(|| {
            ExperimentError::Invalid(format!("internal: the {metric} report is missing"))
        })?;
        let sources: Vec<(f64, Box<SimSourceFn<'_>>)> = levels_mm
            .iter()
            .filter(|&&l| l != 0.0)
            .map(|&l| (l, Box::new(move || sims_at(l)) as Box<SimSourceFn<'_>>))
            .collect();
        let runs: Vec<(String, &SimSourceFn<'_>)> = sources
            .iter()
            .map(|(l, f)| (format!("noise {l} mm"), f.as_ref()))
            .collect();
        let mut rerun = exp
            .rerun_sim_methods(metric, base, dataset_root, videos, &runs, progress)?
            .into_iter();
        let mut reports: Vec<(f64, Report)> = Vec::with_capacity(levels_mm.len());
        for &level in levels_mm {
            let r = if level == 0.0 {
                iou.clone()
            } else {
                rerun.next().ok_or_else(|| {
                    ExperimentError::Invalid("internal: a noise level was not run".into())
                })?
            };
            reports.push((level, r));
        }
        let refs: Vec<(f64, &Report)> = reports.iter().map(|(l, r)| (*l, r)).collect();
        Self::from_reports(&refs)
    }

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
                let idx = report.subset_indices(&subset);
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

    /// Adds the methods and rows of `other`, a study of the same metric at the same levels (e.g. the calibrated
    /// methods of `kinseg compare --calibrate`).
    pub fn extend(&mut self, other: NoiseStudy) -> Result<()> {
        if other.metric != self.metric || other.levels_mm != self.levels_mm {
            return Err(ExperimentError::Invalid(format!(
                "internal: a {} study at {:?} mm cannot extend a {} study at {:?} mm",
                other.metric, other.levels_mm, self.metric, self.levels_mm
            )));
        }
        for m in other.methods {
            if !self.methods.contains(&m) {
                self.methods.push(m);
            }
        }
        self.rows.extend(other.rows);
        Ok(())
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

    /// Whether `method`'s score is the same at every level in every condition: the image-only methods, whose
    /// scores the study copies from the main run rather than running them again (it takes two levels to tell).
    fn unaffected(&self, method: &str) -> bool {
        self.levels_mm.len() > 1
            && self.conditions().into_iter().all(|cond| {
                let mut cells = self.levels_mm.iter().map(|&l| self.cell(l, cond, method));
                let first = cells.next().flatten();
                first.is_some() && cells.all(|c| c == first)
            })
    }

    /// The figure: one panel per condition, one curve per method (median score in % against the added error)
    /// in the method's colour of the box plots (its place in [`Self::methods`]); methods the added error does
    /// not change (the image-only ones) as dashed references, the others solid with markers.
    pub fn panels(&self) -> Vec<Panel> {
        self.conditions()
            .into_iter()
            .map(|cond| Panel {
                title: cond.to_string(),
                curves: self
                    .methods
                    .iter()
                    .enumerate()
                    .filter_map(|(i, m)| {
                        let points: Vec<(f64, f64)> = self
                            .levels_mm
                            .iter()
                            .filter_map(|&l| self.cell(l, cond, m).map(|s| (l, s.median * 100.0)))
                            .collect();
                        let style = if self.unaffected(m) {
                            CurveStyle::DashedReference
                        } else {
                            CurveStyle::Solid
                        };
                        (!points.is_empty()).then(|| Curve {
                            name: m.clone(),
                            points,
                            style,
                            colour: i,
                        })
                    })
                    .collect(),
            })
            .collect()
    }

    /// Writes the figure (SVG or PNG by extension).
    pub fn write_plot(&self, path: &Path) -> Result<()> {
        let panels = self.panels();
        let dashed = panels
            .iter()
            .flat_map(|p| &p.curves)
            .any(|c| c.style == CurveStyle::DashedReference);
        let defaults = LinePlotOptions::default();
        let opts = LinePlotOptions {
            title: format!("median {} against added base error", self.metric),
            x_label: "added base (hand-eye) error (mm)".into(),
            y_label: format!("median {} (%)", self.metric),
            legend_title: if dashed {
                "dashed: image only".into()
            } else {
                String::new()
            },
            // Room for one legend line per method.
            height: defaults.height.max(160 + 24 * self.methods.len() as u32),
            ..defaults
        };
        Ok(kinseg_metrics::write_line_plot(path, &panels, &opts)?)
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use kinseg_data::{generate, read_gray, Dataset, SynthConfig, SynthJob};
    use kinseg_kinematics::readers::read_trajectory;
    use kinseg_kinematics::{ArmKind, Psm};
    use kinseg_render::{
        Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder,
        ToolModel,
    };

    use super::*;

    /// The study's masks as they were made before the masks became a pipeline stage (one function reading
    /// the files, moving the bases, rendering the whole video), kept as the oracle of [`perturbed_simulation`].
    fn perturbed_simulation_oracle(video: &Video, base_error_mm: f64, seed: u64) -> Vec<GrayImage> {
        let files = video.kinematics.as_ref().unwrap();
        let layout = files.parsed_layout().unwrap();
        let mut rig = Rig::from_file(video.rig.as_ref().unwrap()).unwrap();
        let camera = Camera::from_file(video.camera.as_ref().unwrap()).unwrap();
        let mut arms = Vec::new();
        for (name, path) in files.psms() {
            arms.push((name, read_trajectory(path, ArmKind::Psm, layout).unwrap()));
        }
        let ecm = files
            .ecm
            .as_ref()
            .map(|p| read_trajectory(p, ArmKind::Ecm, layout).unwrap());
        for (name, _) in &arms {
            let mount = rig.arms.get_mut(*name).unwrap();
            let d = direction(seed, &format!("{}/{name}", video.name)) * (base_error_mm * 1e-3);
            mount.pose = Translation3::from(d) * mount.pose;
        }
        let builder = SceneBuilder::new(
            rig,
            Psm::large_needle_driver(),
            Arc::new(ToolModel::large_needle_driver()),
        );
        let mut raster = Rasteriser::new(RasterOptions::default()).unwrap();
        let mut scene = Scene::default();
        let mut out = Vec::new();
        for step in 0..video.frames.len() {
            let qs: Vec<(&str, &[f64])> = arms
                .iter()
                .map(|(n, t)| (*n, t.step(step).unwrap()))
                .collect();
            let ecm_q = ecm
                .as_ref()
                .and_then(|t| t.step(step))
                .and_then(|q| <[f64; 4]>::try_from(q).ok());
            builder.build_into(&qs, ecm_q.as_ref(), &mut scene).unwrap();
            let mut mask = GrayImage::new(camera.width_px, camera.height_px);
            raster
                .render(&scene, &camera, &mut RenderTarget::mask_only(&mut mask))
                .unwrap();
            out.push(mask);
        }
        out
    }

    #[test]
    fn the_study_source_matches_the_oracle_and_synth_at_every_level() {
        let dir = tempfile::tempdir().unwrap();
        let cfg = SynthConfig {
            videos: 3,
            frames: 5,
            width: 96,
            height: 80,
            seed: 4,
            ..SynthConfig::default()
        };
        generate(dir.path(), &cfg, SynthJob::default(), &|| {}).unwrap();
        let ds = Dataset::open(dir.path()).unwrap();
        let video = &ds.videos[2];
        let files: Vec<GrayImage> = video
            .frames
            .iter()
            .map(|r| read_gray(r.simulation.as_ref().unwrap()).unwrap())
            .collect();
        assert!(files.iter().any(|m| m.iter().any(|&v| v != 0)));
        assert_eq!(perturbed_simulation(video, 0.0, 5).unwrap(), files);
        for level in [0.0, 3.0, 10.0] {
            let new = perturbed_simulation(video, level, 5).unwrap();
            assert_eq!(
                new,
                perturbed_simulation_oracle(video, level, 5),
                "{level} mm"
            );
        }
        assert_ne!(perturbed_simulation(video, 10.0, 5).unwrap(), files);
        let err = perturbed_simulation(video, -1.0, 5)
            .unwrap_err()
            .to_string();
        assert!(err.contains("-1 mm"), "{err}");
    }

    #[test]
    fn the_base_error_moves_each_base_by_its_norm() {
        let e_mm = 4.0;
        let adj = BaseError::new(e_mm, 11).unwrap();
        let before = Rig::default();
        let mut after = before.clone();
        adj.adjust("video07", &mut after).unwrap();
        for (name, m0) in &before.arms {
            let m1 = &after.arms[name];
            // By hand: the seeded unit direction scaled to 4 mm, added to the base's translation in its frame.
            let d = direction(11, &format!("video07/{name}")) * 0.004;
            assert_eq!(m1.pose.translation.vector, m0.pose.translation.vector + d);
            assert_eq!(m1.pose.rotation, m0.pose.rotation);
            assert_eq!(m1.frame, m0.frame);
            let moved = (m1.pose.translation.vector - m0.pose.translation.vector).norm();
            assert!((moved - 0.004).abs() < 1e-15, "{name}: {moved}");
        }
        // Another video, another direction; the same video at another level, the same direction.
        assert_ne!(
            adj.offset_m("video07", "PSM1"),
            adj.offset_m("video08", "PSM1")
        );
        let half = BaseError::new(2.0, 11).unwrap();
        assert_eq!(
            half.offset_m("video07", "PSM2") * 2.0,
            adj.offset_m("video07", "PSM2")
        );
    }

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
