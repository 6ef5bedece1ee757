//! The fit: per arm, the correction whose rendered silhouettes agree best with the target over a video's frames.
//!
//! # Objective
//! Per frame `f`, the soft IoU of the rendered mask `R_f` (every arm, binary) with the target `t_f` (0 … 1) inside
//! the target's region: `I_f / (|R_f| + Σ t_f − I_f)` with `I_f = Σ_{p ∈ R_f} t_f(p)`. The fit maximises the
//! weighted mean over frames minus a prior on the correction's size,
//! `w_p · ((|t| / 5 mm)² + (|θ| / 2°)²)` (with joints: + (δ₂ / 1°)² + (δ₃ / 2 mm)²), on the scales of dVRK
//! registrations (SPEC §2: good to 5–10 mm). Its weight depends on how far the target can be trusted:
//! - [`PRIOR_WEIGHT`] = 0.01 (the default, for a network's predictions): a 2 mm, 0.7° correction costs 0.003 of IoU,
//!   a 20 mm one 0.16, so a target that pins the pose down wins over the prior and one that does not (a tool barely
//!   in view, a network that misses half of it, another video's masks) cannot drag the base away;
//! - [`PRIOR_WEIGHT_GROUND_TRUTH`] = 0.001 (for exact masks such as a green-screen take): ten times weaker, so the
//!   directions the silhouettes hardly see (a turn about a shaft's own axis, joint 2 against a base rotation) are
//!   still pulled to the truth. Chosen on two development datasets (synthetic seeds 1 and 2, never the evaluated
//!   seed 0) as the weight that recovers the true base best with [`Dof::BaseJoints`] (`docs/calibration_prior.sh`,
//!   table in `docs/calibration-prior.md`). It is not the default for predictions because it lets a wrong target
//!   through: on the CLI tests' small dataset (3 videos × 8 frames, seed 5, 160 px wide) another video's masks are
//!   matched by an 18 mm, 2.5° correction at a median IoU of 0.53, above the refusal threshold, where the default
//!   weight ends at 0.48 and the correction is refused.
//!
//! Each frame counts at most 1, so a frame the target gets wrong (smoke hiding the tool, a false detection) pulls with bounded force; frames far below the
//! median are down-weighted further at every level (`w = 1 / (1 + ((median − IoU) / s)²)`, `s` = 1.4826 · MAD,
//! at least 0.05).
//!
//! # Search
//! Coarse to fine over targets blurred by a Gaussian of 8, 4, 2, 1 and 0 working pixels (blurred edges reach
//! silhouettes that do not overlap yet); at each level one Nelder–Mead search per arm with the other arms fixed
//! (their union is rendered once per search), two rounds over the arms at the coarsest level. Several starts at the
//! coarsest level: the current estimate and seeded random corrections inside the bounds. Parameters are scaled so
//! that one unit moves the tool about 1 mm: translation in mm, rotation in radians × 50 mm (about the tool's mean
//! tip position), joint 2 in radians × 100 mm, the insertion in mm. Evaluations are parallel over frames (one
//! renderer per worker); per-frame scores are summed in frame order, so results do not depend on the thread count.
//!
//! # What it fits
//! Per arm the base pose (6 DoF), and with [`Dof::BaseJoints`] the zero offsets of joints 2 (pitch) and 3
//! (insertion). Joint 1's offset is not fitted: it turns the arm about the base's own z axis before anything else
//! (`base · Rz(q₁ + δ) = (base · Rz(δ)) · Rz(q₁)`), so no image can tell it from a base rotation, and the base
//! absorbs it.
//!
//! # Refusal
//! An arm whose correction ends on the bounds ([`CalibrationOptions::max_translation_mm`],
//! [`CalibrationOptions::max_rotation_deg`]) is left uncorrected with a warning; the others keep theirs. The
//! correction is then kept only when the target has tool pixels, the median IoU with what is kept reaches
//! [`CalibrationOptions::min_iou`] and is not below the uncorrected median; otherwise the uncorrected rig is
//! returned with a warning saying why.

use std::sync::Arc;

use kinseg_kinematics::{
    dvrk_camera_to_opencv, ArmKinematics, KinematicSource, MountFrame, PsmFrames, Rig,
};
use kinseg_render::{
    Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneTool, ToolModel,
    ECM_ARM,
};
use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::correction::{ArmCorrection, Correction};
use crate::error::{CalibrationError, Result};
use crate::optimise::{nelder_mead, SearchSettings};
use crate::target::Target;

/// The prior's default weight, for targets that may be wrong (a network's predictions): see the module docs.
pub const PRIOR_WEIGHT: f64 = 0.01;

/// The prior's weight for exact targets (ground truth, a green-screen take), chosen on development data: see the
/// module docs.
pub const PRIOR_WEIGHT_GROUND_TRUTH: f64 = 0.001;

/// Which parameters are fitted per arm.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Dof {
    /// The base pose: 6 DoF.
    #[default]
    #[serde(rename = "base")]
    Base,
    /// The base pose and the zero offsets of joints 2 and 3 (joint 1's is a base rotation; see the module docs).
    #[serde(rename = "base+joints")]
    BaseJoints,
}

impl Dof {
    /// Parameters per arm.
    pub fn count(self) -> usize {
        match self {
            Self::Base => 6,
            Self::BaseJoints => 8,
        }
    }

    /// "base" or "base+joints".
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Base => "base",
            Self::BaseJoints => "base+joints",
        }
    }
}

impl std::str::FromStr for Dof {
    type Err = CalibrationError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "base" => Ok(Self::Base),
            "base+joints" => Ok(Self::BaseJoints),
            other => Err(CalibrationError::Invalid(format!(
                "degrees of freedom {other:?}: expected base or base+joints"
            ))),
        }
    }
}

/// Settings of a calibration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationOptions {
    /// What is fitted.
    pub dof: Dof,
    /// Starts at the coarsest level (the uncorrected rig and `starts − 1` seeded random corrections).
    pub starts: usize,
    /// Seed of the random starts.
    pub seed: u64,
    /// Largest accepted base translation (mm).
    pub max_translation_mm: f64,
    /// Largest accepted base rotation (degrees).
    pub max_rotation_deg: f64,
    /// Smallest fitted median IoU for the correction to be kept.
    pub min_iou: f64,
    /// Target blur per level (working pixels), coarse to fine.
    pub blur_levels_px: Vec<f64>,
    /// Evaluations per search at most.
    pub max_evaluations: usize,
    /// Weight of the prior on the correction's size, subtracted from the mean IoU (0: none).
    pub prior_weight: f64,
    /// Scale of the prior on the base translation (mm): a correction of this size costs `prior_weight`.
    pub prior_translation_mm: f64,
    /// Scale of the prior on the base rotation (degrees).
    pub prior_rotation_deg: f64,
}

impl Default for CalibrationOptions {
    /// Base only, 3 starts, seed 0, within 25 mm and 10° (dVRK registrations are good to 5–10 mm), kept from a median
    /// IoU of 0.5, levels 8, 4, 2, 1, 0 px, 400 evaluations per search, a prior of weight [`PRIOR_WEIGHT`] at 5 mm and 2°
    /// (joint 2: 1°, insertion: 2 mm).
    fn default() -> Self {
        Self {
            dof: Dof::Base,
            starts: 3,
            seed: 0,
            max_translation_mm: 25.0,
            max_rotation_deg: 10.0,
            min_iou: 0.5,
            blur_levels_px: vec![8.0, 4.0, 2.0, 1.0, 0.0],
            max_evaluations: 400,
            prior_weight: PRIOR_WEIGHT,
            prior_translation_mm: 5.0,
            prior_rotation_deg: 2.0,
        }
    }
}

impl CalibrationOptions {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str, v: String, want: &str| {
            Err(CalibrationError::Invalid(format!(
                "{what} {v}: expected {want}"
            )))
        };
        if self.starts == 0 {
            return bad("starts", "0".into(), "at least 1");
        }
        if !(self.max_translation_mm.is_finite() && self.max_translation_mm > 0.0) {
            return bad(
                "max translation",
                format!("{} mm", self.max_translation_mm),
                "a positive number of mm",
            );
        }
        if !(self.max_rotation_deg.is_finite()
            && self.max_rotation_deg > 0.0
            && self.max_rotation_deg < 90.0)
        {
            return bad(
                "max rotation",
                format!("{}°", self.max_rotation_deg),
                "an angle in (0, 90) degrees",
            );
        }
        if !(0.0..=1.0).contains(&self.min_iou) {
            return bad(
                "minimum IoU",
                self.min_iou.to_string(),
                "a fraction in [0, 1]",
            );
        }
        if self.blur_levels_px.is_empty()
            || self
                .blur_levels_px
                .iter()
                .any(|s| !(s.is_finite() && *s >= 0.0))
        {
            return bad(
                "blur levels",
                format!("{:?}", self.blur_levels_px),
                "one or more non-negative widths in px",
            );
        }
        if !(self.prior_weight.is_finite() && self.prior_weight >= 0.0) {
            return bad(
                "prior weight",
                self.prior_weight.to_string(),
                "a non-negative number",
            );
        }
        for (what, v) in [
            ("prior translation scale", self.prior_translation_mm),
            ("prior rotation scale", self.prior_rotation_deg),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(what, v.to_string(), "a positive number");
            }
        }
        if self.max_evaluations < 20 {
            return bad(
                "evaluations per search",
                self.max_evaluations.to_string(),
                "at least 20",
            );
        }
        Ok(())
    }
}

/// Makes one renderer per worker.
pub type WorkerRenderer =
    Arc<dyn Fn() -> kinseg_render::Result<Box<dyn MaskRenderer + Send>> + Send + Sync>;

/// The result of [`Calibrator::calibrate`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// The correction to use: the fitted one when kept, else none.
    pub correction: Correction,
    /// What the search found, kept or not.
    pub fitted: Correction,
    /// Whether the fitted correction was kept.
    pub accepted: bool,
    /// Why it was not, or what looked doubtful.
    pub warnings: Vec<String>,
    /// Per frame, the soft IoU at the working resolution of the uncorrected rig (`None`: neither tool nor target).
    pub iou_before: Vec<Option<f64>>,
    /// The same with the fitted correction.
    pub iou_after: Vec<Option<f64>>,
    /// Median of `iou_before`.
    pub median_before: f64,
    /// Median of `iou_after`.
    pub median_after: f64,
    /// Per-frame weights of the last level.
    pub frame_weights: Vec<f64>,
    /// Renders of one arm over all frames, summed: the cost of the fit.
    pub evaluations: usize,
}

/// Fits per-arm corrections of a rig to a target (see the module docs). Any [`KinematicSource`] supplies the joint
/// values and any [`MaskRenderer`] draws.
pub struct Calibrator {
    rig: Rig,
    arm: Arc<dyn ArmKinematics>,
    model: Arc<ToolModel>,
    camera: Camera,
    renderer: WorkerRenderer,
    arms: Vec<String>,
    workers: usize,
}

impl std::fmt::Debug for Calibrator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Calibrator")
            .field("arms", &self.arms)
            .field("camera", &(self.camera.width_px, self.camera.height_px))
            .field("workers", &self.workers)
            .finish_non_exhaustive()
    }
}

/// Per arm and frame: what does not change during the fit.
struct ArmData {
    /// Recorded joint values plus the rig's offsets.
    q: Vec<Vec<f64>>,
    /// The base in the OpenCV camera frame.
    base: Vec<Isometry3<f64>>,
    /// `A_f` (see [`Correction`]): the reference camera pose seen from frame f's; identity for camera mounts.
    a: Vec<Isometry3<f64>>,
    /// Frames in the base frame at `q` (for base-only fits).
    links: Vec<PsmFrames>,
    /// Pivot of the rotation (mean tool tip in the camera frame at the reference pose).
    pivot: [f64; 3],
}

struct Worker {
    renderer: Box<dyn MaskRenderer + Send>,
    scene: Scene,
    /// Forward kinematics and joint values of the frame being placed.
    scratch: (PsmFrames, Vec<f64>),
    mask: Vec<u8>,
    frames: std::ops::Range<usize>,
    out: Vec<Option<f64>>,
}

/// One arm's parameters → its correction.
fn correction_of(u: &[f64], pivot: [f64; 3]) -> ArmCorrection {
    let rot = |v: f64| (v / 50.0).to_degrees();
    ArmCorrection {
        translation_mm: [u[0], u[1], u[2]],
        rotation_deg: [rot(u[3]), rot(u[4]), rot(u[5])],
        pivot_m: pivot,
        joint_offsets: if u.len() >= 8 {
            [0.0, u[6] / 100.0, u[7] * 1e-3]
        } else {
            [0.0; 3]
        },
    }
}

/// The median of `v` (the mean of the two middle values for an even count; NaN when empty).
pub fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    }
}

/// The median of the frames that have a value.
pub fn median_iou(per_frame: &[Option<f64>]) -> f64 {
    median(&per_frame.iter().flatten().copied().collect::<Vec<_>>())
}

impl Calibrator {
    /// A calibrator of `arms` (`PSM1`, …; each must be placed by `rig`) drawn with `arm`'s kinematics and `model`'s
    /// geometry as `camera` sees them (the working resolution: the target must have its size), with the default
    /// rasteriser and one worker per thread of rayon's pool.
    pub fn new(
        rig: Rig,
        arm: Arc<dyn ArmKinematics>,
        model: Arc<ToolModel>,
        camera: Camera,
        arms: Vec<String>,
    ) -> Result<Self> {
        camera.validate("calibration camera")?;
        for a in &arms {
            rig.psm_base_in_camera_cv(a, None)?;
        }
        if arms.is_empty() {
            return Err(CalibrationError::Invalid("no arms to calibrate".into()));
        }
        Ok(Self {
            rig,
            arm,
            model,
            camera,
            renderer: Arc::new(|| {
                Ok(Box::new(Rasteriser::new(RasterOptions::default())?)
                    as Box<dyn MaskRenderer + Send>)
            }),
            arms,
            workers: rayon::current_num_threads().max(1),
        })
    }

    /// Draws with renderers made by `make` instead.
    pub fn with_renderer(mut self, make: WorkerRenderer) -> Self {
        self.renderer = make;
        self
    }

    /// Uses `n` workers (≥ 1; results are the same for any number).
    pub fn with_workers(mut self, n: usize) -> Self {
        self.workers = n.max(1);
        self
    }

    /// The rig being corrected.
    pub fn rig(&self) -> &Rig {
        &self.rig
    }

    fn ecm_q(&self, source: &dyn KinematicSource, step: usize) -> Result<[f64; 4]> {
        match source.joints(ECM_ARM, step) {
            Some(q) => <[f64; 4]>::try_from(q).map_err(|_| {
                CalibrationError::Invalid(format!(
                    "ECM at time step {}: {} joint values, expected 4",
                    step + 1,
                    q.len()
                ))
            }),
            None => Ok(self.rig.ecm_q),
        }
    }

    fn arm_data(
        &self,
        source: &dyn KinematicSource,
        reference_q: &[f64; 4],
    ) -> Result<Vec<ArmData>> {
        let n = source.num_steps();
        let flip = dvrk_camera_to_opencv();
        let cam0 = self.rig.camera_in_world(reference_q);
        let mut out = Vec::with_capacity(self.arms.len());
        for name in &self.arms {
            let mount = self.rig.arms[name];
            let mut d = ArmData {
                q: Vec::with_capacity(n),
                base: Vec::with_capacity(n),
                a: Vec::with_capacity(n),
                links: Vec::with_capacity(n),
                pivot: [0.0; 3],
            };
            let mut tip_sum = Vector3::zeros();
            for f in 0..n {
                let q = source.joints(name, f).ok_or_else(|| {
                    CalibrationError::Invalid(format!(
                        "{name} has no joint values at time step {}",
                        f + 1
                    ))
                })?;
                let mut q = q.to_vec();
                for (v, o) in q.iter_mut().zip(mount.joint_offsets) {
                    *v += o;
                }
                let ecm = self.ecm_q(source, f)?;
                let base = self.rig.psm_base_in_camera_cv(name, Some(&ecm))?;
                let a = match mount.frame {
                    MountFrame::Camera => Isometry3::identity(),
                    MountFrame::World => {
                        flip * self.rig.camera_in_world(&ecm).inverse() * cam0 * flip.inverse()
                    }
                };
                let mut links = PsmFrames::default();
                self.arm.frames_into(&q, &mut links)?;
                // The tip at the reference pose: A_f⁻¹ · base_f · tip.
                tip_sum += (a.inverse() * base * links.tip).translation.vector;
                d.q.push(q);
                d.base.push(base);
                d.a.push(a);
                d.links.push(links);
            }
            let p = tip_sum / n.max(1) as f64;
            d.pivot = [p.x, p.y, p.z];
            out.push(d);
        }
        Ok(out)
    }

    /// Fits the corrections of every arm to `target` (one mask per time step of `source`).
    pub fn calibrate(
        &self,
        source: &dyn KinematicSource,
        target: &Target,
        options: &CalibrationOptions,
    ) -> Result<Calibration> {
        options.validate()?;
        let n = source.num_steps();
        if n == 0 {
            return Err(CalibrationError::Invalid(
                "the kinematics have no time steps".into(),
            ));
        }
        if target.num_frames() != n {
            return Err(CalibrationError::Invalid(format!(
                "{} target masks for {n} time steps of the kinematics",
                target.num_frames()
            )));
        }
        let (w, h) = (
            self.camera.width_px as usize,
            self.camera.height_px as usize,
        );
        if (target.width, target.height) != (w, h) {
            return Err(CalibrationError::Invalid(format!(
                "target {}×{} but the calibration camera is {w}×{h}",
                target.width, target.height
            )));
        }
        let reference_q = self.ecm_q(source, 0)?;
        let data = self.arm_data(source, &reference_q)?;
        let mut workers = self.workers(n, w * h)?;
        let mut fit = Fit {
            cal: self,
            data: &data,
            dof: options.dof,
            workers: &mut workers,
            others: vec![vec![0u8; w * h]; n],
            other_sums: vec![(0, 0); n],
            evaluations: 0,
        };
        let np = options.dof.count();
        let mut est: Vec<Vec<f64>> = vec![vec![0.0; np]; self.arms.len()];
        let zero = est.clone();
        let raw_sums = target.tool_area_px();
        let mut warnings = Vec::new();
        let mut weights = vec![1.0; n];
        let mut rng = ChaCha8Rng::seed_from_u64(options.seed);
        let bounds = Bounds {
            t_mm: options.max_translation_mm,
            rot_units: options.max_rotation_deg.to_radians() * 50.0,
        };
        // The prior: (t / σ_t)² + (θ / σ_θ)² (+ joint 2 in units of 1°, the insertion in units of 2 mm), weighted.
        let prior = |u: &[f64]| -> f64 {
            if options.prior_weight == 0.0 {
                return 0.0;
            }
            let t2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2];
            let r_deg = (u[3] * u[3] + u[4] * u[4] + u[5] * u[5]).sqrt() / 50.0
                * (180.0 / std::f64::consts::PI);
            let mut p = t2 / options.prior_translation_mm.powi(2)
                + (r_deg / options.prior_rotation_deg).powi(2);
            if u.len() >= 8 {
                p += ((u[6] / 100.0).to_degrees()).powi(2) + (u[7] / 2.0).powi(2);
            }
            options.prior_weight * p
        };
        if raw_sums.iter().all(|&s| s < 1.0) {
            warnings.push("the target has no tool pixels in any frame: nothing to align to; the rig is left uncorrected".into());
        } else {
            for (li, &sigma) in options.blur_levels_px.iter().enumerate() {
                // Level 0 px is the target itself (no copy).
                let blurred;
                let level = if sigma > 0.0 {
                    blurred = target.blurred(sigma);
                    &blurred
                } else {
                    target
                };
                let sums = level.tool_area_px();
                if li > 0 {
                    let per = fit.union_ious(&est, level, &sums)?;
                    weights = robust_weights(&per);
                }
                let step = 3.0 * 0.5f64.powi(li as i32);
                let rounds = if li == 0 { 2 } else { 1 };
                for round in 0..rounds {
                    for a in 0..self.arms.len() {
                        fit.render_others(&est, a, level)?;
                        let mut starts = vec![est[a].clone()];
                        if li == 0 && round == 0 {
                            for _ in 1..options.starts {
                                let mut u = vec![0.0; np];
                                for (k, v) in u.iter_mut().enumerate().take(6) {
                                    let r = if k < 3 { bounds.t_mm } else { bounds.rot_units };
                                    *v = 0.3 * r * (2.0 * rng.random::<f64>() - 1.0);
                                }
                                starts.push(u);
                            }
                        }
                        let budget = if starts.len() > 1 {
                            options.max_evaluations / 2
                        } else {
                            options.max_evaluations
                        };
                        let mut best: Option<(Vec<f64>, f64)> = None;
                        for s in &starts {
                            let mut failure = None;
                            let r = nelder_mead(
                                |u| {
                                    if !bounds.inside(u) {
                                        return f64::INFINITY;
                                    }
                                    match fit.arm_score(a, u, level, &sums, &weights) {
                                        Ok(v) => prior(u) - v,
                                        Err(e) => {
                                            failure.get_or_insert(e);
                                            f64::INFINITY
                                        }
                                    }
                                },
                                s,
                                SearchSettings {
                                    initial_step: step,
                                    tolerance: step / 30.0,
                                    max_evaluations: budget,
                                },
                            );
                            if let Some(e) = failure {
                                return Err(e);
                            }
                            if best.as_ref().is_none_or(|(_, v)| r.value < *v) {
                                best = Some((r.x, r.value));
                            }
                        }
                        if let Some((x, _)) = best {
                            est[a] = x;
                        }
                    }
                }
            }
        }
        let fitted = self.correction(&est, &data, reference_q);
        // An arm whose correction ends on the bounds is left uncorrected (its target is not explained by a
        // plausible base error: a tool barely in view, a prediction that misses it); the others keep theirs.
        let mut kept = est.clone();
        if warnings.is_empty() {
            for ((name, u), k) in self.arms.iter().zip(&est).zip(&mut kept) {
                if bounds.on_edge(u) {
                    let (t, r) = fitted.arms[name].magnitude();
                    warnings.push(format!(
                        "{name}: the fitted correction ({t:.1} mm, {r:.2}°) ends on the bounds ({} mm, {}°): the target cannot be explained by a plausible base error; {name} is left uncorrected",
                        options.max_translation_mm, options.max_rotation_deg
                    ));
                    k.iter_mut().for_each(|v| *v = 0.0);
                }
            }
        }
        let iou_before = fit.union_ious(&zero, target, &raw_sums)?;
        let iou_after = fit.union_ious(&kept, target, &raw_sums)?;
        let (median_before, median_after) = (median_iou(&iou_before), median_iou(&iou_after));
        let any_arm = kept.iter().any(|u| u.iter().any(|&v| v != 0.0));
        let mut accepted = any_arm && raw_sums.iter().any(|&s| s >= 1.0);
        if accepted {
            if median_after.is_nan() || median_after < options.min_iou {
                accepted = false;
                warnings.push(format!(
                    "the best correction reaches a median IoU of {median_after:.3} with the target (uncorrected {median_before:.3}), below the {:.2} asked for: the target does not look like these kinematics' tools (another video? an empty or wrong prediction?); the rig is left uncorrected",
                    options.min_iou
                ));
            } else if median_after < median_before {
                accepted = false;
                warnings.push(format!(
                    "the fit lowered the median IoU ({median_before:.3} → {median_after:.3}); the rig is left uncorrected"
                ));
            }
        } else if raw_sums.iter().any(|&s| s >= 1.0) {
            warnings.push("no arm's correction is plausible; the rig is left uncorrected".into());
        }
        let correction = if accepted {
            let mut c = self.correction(&kept, &data, reference_q);
            c.arms.retain(|name, _| {
                let i = self.arms.iter().position(|a| a == name).unwrap_or(0);
                kept[i].iter().any(|&v| v != 0.0)
            });
            c
        } else {
            Correction::none(reference_q)
        };
        Ok(Calibration {
            correction,
            fitted,
            accepted,
            warnings,
            iou_before,
            iou_after,
            median_before,
            median_after,
            frame_weights: weights,
            evaluations: fit.evaluations,
        })
    }

    fn correction(&self, est: &[Vec<f64>], data: &[ArmData], reference_q: [f64; 4]) -> Correction {
        Correction {
            reference_ecm_q: reference_q,
            arms: self
                .arms
                .iter()
                .zip(est)
                .zip(data)
                .map(|((name, u), d)| (name.clone(), correction_of(u, d.pivot)))
                .collect(),
        }
    }

    fn workers(&self, n: usize, pixels: usize) -> Result<Vec<Worker>> {
        let k = self.workers.min(n).max(1);
        let chunk = n.div_ceil(k);
        (0..k)
            .map(|i| {
                Ok(Worker {
                    renderer: (self.renderer)()?,
                    scene: Scene::default(),
                    scratch: (PsmFrames::default(), Vec::new()),
                    mask: vec![0; pixels],
                    frames: (i * chunk).min(n)..((i + 1) * chunk).min(n),
                    out: Vec::new(),
                })
            })
            .collect()
    }
}

struct Bounds {
    t_mm: f64,
    rot_units: f64,
}

impl Bounds {
    fn inside(&self, u: &[f64]) -> bool {
        let t = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        let r = (u[3] * u[3] + u[4] * u[4] + u[5] * u[5]).sqrt();
        // Joint offsets: 3° of pitch (5.2 units), 5 mm of insertion.
        let joints_ok =
            u.len() < 8 || (u[6].abs() <= 100.0 * 3f64.to_radians() && u[7].abs() <= 5.0);
        t <= self.t_mm && r <= self.rot_units && joints_ok
    }

    fn on_edge(&self, u: &[f64]) -> bool {
        let t = (u[0] * u[0] + u[1] * u[1] + u[2] * u[2]).sqrt();
        let r = (u[3] * u[3] + u[4] * u[4] + u[5] * u[5]).sqrt();
        t >= 0.98 * self.t_mm || r >= 0.98 * self.rot_units
    }
}

/// Per-frame weights: 1 near and above the median, falling off (Cauchy) below it.
fn robust_weights(per: &[Option<f64>]) -> Vec<f64> {
    let vals: Vec<f64> = per.iter().flatten().copied().collect();
    let m = median(&vals);
    let dev: Vec<f64> = vals.iter().map(|v| (v - m).abs()).collect();
    let s = (1.4826 * median(&dev)).max(0.05);
    per.iter()
        .map(|v| match v {
            Some(v) => {
                let d = ((m - v) / s).max(0.0);
                1.0 / (1.0 + d * d)
            }
            None => 0.0,
        })
        .collect()
}

struct Fit<'a> {
    cal: &'a Calibrator,
    data: &'a [ArmData],
    dof: Dof,
    workers: &'a mut Vec<Worker>,
    /// Per frame, the union of the arms not being fitted.
    others: Vec<Vec<u8>>,
    /// Per frame, [`other_sums`] of `others` against the level of the last [`Fit::render_others`].
    other_sums: Vec<(u64, u64)>,
    evaluations: usize,
}

impl Fit<'_> {
    /// Places arm `a`'s tool of frame `f` with parameters `u` into `tool` (FK again when joints are fitted).
    fn place(
        cal: &Calibrator,
        d: &ArmData,
        dof: Dof,
        f: usize,
        (c, cv): (&ArmCorrection, &Isometry3<f64>),
        scratch: &mut (PsmFrames, Vec<f64>),
        tool: &mut SceneTool,
    ) -> Result<()> {
        let m = d.a[f] * cv * d.a[f].inverse() * d.base[f];
        let (fk, q) = scratch;
        let src: &PsmFrames = if dof == Dof::BaseJoints {
            q.clear();
            q.extend_from_slice(&d.q[f]);
            for (v, o) in q.iter_mut().zip(c.joint_offsets) {
                *v += o;
            }
            cal.arm.frames_into(q, fk)?;
            fk
        } else {
            &d.links[f]
        };
        let out = &mut tool.frames;
        out.links.clear();
        out.links.extend(src.links.iter().map(|l| m * l));
        out.blades = [m * src.blades[0], m * src.blades[1]];
        out.tip = m * src.tip;
        Ok(())
    }

    fn set_tools(scene: &mut Scene, model: &Arc<ToolModel>, k: usize) {
        scene.tools.truncate(k);
        while scene.tools.len() < k {
            scene.tools.push(SceneTool {
                model: Arc::clone(model),
                frames: PsmFrames::default(),
            });
        }
    }

    /// Renders the union of every arm but `skip` at `est` into `others`, and its sums against `level` (what
    /// [`Fit::arm_ious`] scores against until the next call).
    fn render_others(&mut self, est: &[Vec<f64>], skip: usize, level: &Target) -> Result<()> {
        let (cal, data, dof) = (self.cal, self.data, self.dof);
        let camera = &cal.camera;
        let arms: Vec<usize> = (0..data.len()).filter(|&a| a != skip).collect();
        let placements: Vec<(ArmCorrection, Isometry3<f64>)> = arms
            .iter()
            .map(|&a| {
                let c = correction_of(&est[a], data[a].pivot);
                let cv = c.transform_cv();
                (c, cv)
            })
            .collect();
        let chunks: Vec<&mut [Vec<u8>]> = split_by(&mut self.others, self.workers);
        self.workers
            .par_iter_mut()
            .zip(chunks)
            .try_for_each(|(wk, masks)| -> Result<()> {
                Self::set_tools(&mut wk.scene, &cal.model, arms.len());
                for (f, mask) in wk.frames.clone().zip(masks.iter_mut()) {
                    if arms.is_empty() {
                        mask.fill(0);
                        continue;
                    }
                    for (t, (&a, c)) in arms.iter().zip(&placements).enumerate() {
                        Self::place(
                            cal,
                            &data[a],
                            dof,
                            f,
                            (&c.0, &c.1),
                            &mut wk.scratch,
                            &mut wk.scene.tools[t],
                        )?;
                    }
                    wk.renderer
                        .render(&wk.scene, camera, &mut RenderTarget::mask_only(mask))?;
                }
                Ok(())
            })?;
        self.evaluations += arms.len();
        let others = &self.others;
        self.other_sums = others
            .par_iter()
            .zip(&level.masks)
            .map(|(o, t)| other_sums(o, t, level))
            .collect();
        Ok(())
    }

    /// Per-frame soft IoU of arm `a` at `u` united with `others`, against `level`.
    fn arm_ious(
        &mut self,
        a: usize,
        u: &[f64],
        level: &Target,
        sums: &[f64],
    ) -> Result<Vec<Option<f64>>> {
        let (cal, d, dof) = (self.cal, &self.data[a], self.dof);
        let (others, osums) = (&self.others, &self.other_sums);
        let c = correction_of(u, d.pivot);
        let cv = c.transform_cv();
        self.workers
            .par_iter_mut()
            .try_for_each(|wk| -> Result<()> {
                Self::set_tools(&mut wk.scene, &cal.model, 1);
                wk.out.clear();
                for f in wk.frames.clone() {
                    Self::place(
                        cal,
                        d,
                        dof,
                        f,
                        (&c, &cv),
                        &mut wk.scratch,
                        &mut wk.scene.tools[0],
                    )?;
                    wk.renderer.render(
                        &wk.scene,
                        &cal.camera,
                        &mut RenderTarget::mask_only(&mut wk.mask),
                    )?;
                    wk.out.push(soft_iou(
                        &wk.mask,
                        &others[f],
                        osums[f],
                        &level.masks[f],
                        level,
                        sums[f],
                    ));
                }
                Ok(())
            })?;
        self.evaluations += 1;
        Ok(self
            .workers
            .iter()
            .flat_map(|w| w.out.iter().copied())
            .collect())
    }

    fn arm_score(
        &mut self,
        a: usize,
        u: &[f64],
        level: &Target,
        sums: &[f64],
        weights: &[f64],
    ) -> Result<f64> {
        let per = self.arm_ious(a, u, level, sums)?;
        let (mut s, mut wsum) = (0.0, 0.0);
        for (v, w) in per.iter().zip(weights) {
            if let Some(v) = v {
                s += w * v;
                wsum += w;
            }
        }
        Ok(if wsum > 0.0 { s / wsum } else { 0.0 })
    }

    /// Per-frame soft IoU of every arm at `est`.
    fn union_ious(
        &mut self,
        est: &[Vec<f64>],
        level: &Target,
        sums: &[f64],
    ) -> Result<Vec<Option<f64>>> {
        let last = est.len() - 1;
        self.render_others(est, last, level)?;
        self.arm_ious(last, &est[last], level, sums)
    }
}

/// Splits `v` into the workers' frame ranges.
fn split_by<'v>(v: &'v mut [Vec<u8>], workers: &[Worker]) -> Vec<&'v mut [Vec<u8>]> {
    let mut out = Vec::with_capacity(workers.len());
    let mut rest = v;
    for w in workers {
        let (a, b) = rest.split_at_mut(w.frames.len());
        out.push(a);
        rest = b;
    }
    out
}

/// Per frame, the pixel count and the summed target values (0 … 255) of `other` inside the target's region.
fn other_sums(other: &[u8], target: &[u8], level: &Target) -> (u64, u64) {
    let r = level.region;
    let w = level.width;
    let (mut count, mut inter) = (0u64, 0u64);
    for y in r.y0..r.y1 {
        let span = y * w + r.x0..y * w + r.x1;
        let o = &other[span.clone()];
        if o.iter().fold(0u8, |acc, &v| acc | v) == 0 {
            continue;
        }
        let (mut c, mut i) = (0u32, 0u32);
        for (&b, &t) in o.iter().zip(&target[span]) {
            let m = u32::from(b >> 7);
            c += m;
            i += m * u32::from(t);
        }
        count += u64::from(c);
        inter += u64::from(i);
    }
    (count, inter)
}

/// Soft IoU of `render ∪ other` (binary) with `target` (0 … 255) inside the target's region, given `other`'s own
/// sums ([`other_sums`]); `None` when both are empty there. Rows the render leaves empty are skipped.
fn soft_iou(
    render: &[u8],
    other: &[u8],
    other_sums: (u64, u64),
    target: &[u8],
    level: &Target,
    target_sum: f64,
) -> Option<f64> {
    let r = level.region;
    let w = level.width;
    let (mut count, mut inter) = other_sums;
    for y in r.y0..r.y1 {
        let span = y * w + r.x0..y * w + r.x1;
        let a = &render[span.clone()];
        if a.iter().fold(0u8, |acc, &v| acc | v) == 0 {
            continue;
        }
        let (mut c, mut i) = (0u32, 0u32);
        for ((&a, &b), &t) in a.iter().zip(&other[span.clone()]).zip(&target[span]) {
            let m = u32::from((a & !b) >> 7);
            c += m;
            i += m * u32::from(t);
        }
        count += u64::from(c);
        inter += u64::from(i);
    }
    let inter = inter as f64 / 255.0;
    let union = count as f64 + target_sum - inter;
    (union > 0.5).then(|| inter / union)
}
