//! The plan of a synthetic dataset: what to generate ([`SynthConfig`]) and the seeded per-video choices drawn
//! from it (the motions of both PSMs, the true rig's base errors, the recorded values' bias and noise, the
//! lighting, the tissue, and for training and validation videos the tools' look and the frames with tissue over a
//! tool).

use std::sync::Arc;

use kinseg_kinematics::arm::clamp_to_limits as clamp_into_limits;
use kinseg_kinematics::{ArmKinematics, Psm, Rig};
use kinseg_render::ToolModel;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::texture::{tissue_texture, PALETTES};
use crate::error::DataError;
use crate::manifest::Split;
use crate::smoke::{fbm_noise, gaussian, splitmix64};

/// The misalignment between the true and the recorded kinematics (standard deviations).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicError {
    /// Base (hand-eye) translation error per axis, mm.
    pub base_translation_mm: f64,
    /// Base (hand-eye) rotation error per axis, degrees.
    pub base_rotation_deg: f64,
    /// Per-video joint-zero bias of the revolute joints, degrees.
    pub joint_bias_deg: f64,
    /// Per-video joint-zero bias of the insertion, mm.
    pub insertion_bias_mm: f64,
    /// Per-frame encoder noise of the revolute joints, degrees.
    pub encoder_noise_deg: f64,
    /// Per-frame encoder noise of the insertion, mm.
    pub encoder_noise_mm: f64,
}

impl Default for KinematicError {
    /// 1.2 mm and 0.4° per axis at the base (≈ 2 mm and 0.7° in all), 0.3° / 0.5 mm joint-zero bias,
    /// 0.02° / 0.05 mm encoder noise: the simulated masks overlap the ground truth with a median IoU of about
    /// 0.55–0.9 per video, as misaligned as real registrations (SPEC §2: good to 5–10 mm) make them, yet
    /// informative. Larger errors are one option away (`--base-error-mm`, `--base-error-deg`).
    fn default() -> Self {
        Self {
            base_translation_mm: 1.2,
            base_rotation_deg: 0.4,
            joint_bias_deg: 0.3,
            insertion_bias_mm: 0.5,
            encoder_noise_deg: 0.02,
            encoder_noise_mm: 0.05,
        }
    }
}

/// The arm kinematics and instrument geometry a dataset is drawn with.
#[derive(Debug, Clone)]
pub struct SynthRobot {
    /// Forward kinematics (the DH chain, a URDF arm, …).
    pub arm: Arc<dyn ArmKinematics>,
    /// The geometry drawn on it.
    pub model: Arc<ToolModel>,
}

impl Default for SynthRobot {
    /// The dVRK's DH chain with the procedural Large Needle Driver.
    fn default() -> Self {
        Self {
            arm: Arc::new(Psm::large_needle_driver()),
            model: Arc::new(ToolModel::large_needle_driver()),
        }
    }
}

/// What to generate.
#[derive(Debug, Clone)]
pub struct SynthConfig {
    /// Number of videos (≥ 3: at least one each for training, validation and test).
    pub videos: usize,
    /// Frames per video.
    pub frames: usize,
    /// Run seed.
    pub seed: u64,
    /// Frame width (px).
    pub width: u32,
    /// Frame height (px).
    pub height: u32,
    /// Time between frames (s).
    pub frame_period_s: f64,
    /// True-vs-recorded kinematic error.
    pub error: KinematicError,
    /// Sensor noise amplitude (8-bit levels, uniform ±).
    pub sensor_noise: f32,
    /// The robot drawn in the frames and the simulated masks.
    pub robot: SynthRobot,
}

impl Default for SynthConfig {
    /// The paper's scale: 14 videos × 300 frames of 720×576, every 150 ms.
    fn default() -> Self {
        Self {
            videos: 14,
            frames: 300,
            seed: 0,
            width: 720,
            height: 576,
            frame_period_s: 0.15,
            error: KinematicError::default(),
            sensor_noise: 3.0,
            robot: SynthRobot::default(),
        }
    }
}

impl SynthConfig {
    /// The name the generated dataset's manifest gets: it records the seed, so that a dataset found on disk
    /// can be told from one of another seed.
    pub fn dataset_name(&self) -> String {
        format!("kinseg synthetic dVRK (seed {})", self.seed)
    }

    /// Every setting that decides what is generated, one `key = value` line each (the content of the
    /// dataset's [`SYNTH_STAMP`]). The robot is its arm's and tool model's names and an FNV-1a fingerprint of
    /// both descriptions, so that another URDF or mesh shows as another value.
    pub fn stamp(&self) -> String {
        let e = &self.error;
        let robot = format!("{:?}{:?}", self.robot.arm, self.robot.model);
        let robot_fnv = crate::hash::fnv1a(crate::hash::FNV_OFFSET, robot.as_bytes());
        format!(
            "# What `kinseg synth` generated into this folder; a later synth into it, resumed or not, must match it.\n\
             videos = {}\nframes = {}\nseed = {}\nwidth_px = {}\nheight_px = {}\nframe_period_s = {}\n\
             base_translation_mm = {}\nbase_rotation_deg = {}\njoint_bias_deg = {}\ninsertion_bias_mm = {}\n\
             encoder_noise_deg = {}\nencoder_noise_mm = {}\nsensor_noise = {}\n\
             robot = {:?}\nrobot_fnv1a = \"{robot_fnv:016x}\"\n",
            self.videos,
            self.frames,
            self.seed,
            self.width,
            self.height,
            self.frame_period_s,
            e.base_translation_mm,
            e.base_rotation_deg,
            e.joint_bias_deg,
            e.insertion_bias_mm,
            e.encoder_noise_deg,
            e.encoder_noise_mm,
            self.sensor_noise,
            format!("{} / {}", self.robot.arm.name(), self.robot.model.name),
        )
    }
}

/// The file in a synthetic dataset's folder that records what generated it ([`SynthConfig::stamp`]).
pub const SYNTH_STAMP: &str = "synth_settings.toml";

/// Train / validation / test counts for `n` videos: 8/2/4 for 14, proportional otherwise, with at least one
/// validation and one test video (and at least one training video).
pub fn split_counts(n: usize) -> Result<(usize, usize, usize), DataError> {
    if n < 3 {
        return Err(DataError::Invalid(format!(
            "{n} videos: need at least 3 (one each for training, validation and test)"
        )));
    }
    let test = ((n as f64 * 4.0 / 14.0).round() as usize).max(1);
    let val = ((n as f64 * 2.0 / 14.0).round() as usize).max(1);
    Ok((n - test - val, val, test))
}

/// One joint's motion: a centre and three sinusoids.
#[derive(Debug, Clone, Copy)]
struct JointMotion {
    centre: f64,
    terms: [(f64, f64, f64); 3], // (amplitude, frequency Hz, phase)
}

impl JointMotion {
    fn at(&self, t: f64) -> f64 {
        self.centre
            + self
                .terms
                .iter()
                .map(|(a, f, p)| a * (std::f64::consts::TAU * f * t + p).sin())
                .sum::<f64>()
    }
}

/// A seed for sub-stream `k` of `seed`.
pub(super) fn mix(seed: u64, k: u64) -> u64 {
    splitmix64(seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Motions of one PSM: yaw centred in its in-view range, the rest around SPEC §2's values.
fn psm_motion(rng: &mut ChaCha8Rng, yaw_range: (f64, f64), pitch_centre: f64) -> [JointMotion; 7] {
    let mut joint = |lo: f64, hi: f64, amp: f64| {
        let centre = lo + (hi - lo) * rng.random::<f64>();
        let terms = [0, 1, 2].map(|k| {
            let a = amp * (0.25 + 0.75 * rng.random::<f64>()) / f64::from(k + 1);
            let f = 0.015 + 0.1 * rng.random::<f64>() * f64::from(k + 1);
            (a, f, std::f64::consts::TAU * rng.random::<f64>())
        });
        JointMotion { centre, terms }
    };
    [
        joint(yaw_range.0, yaw_range.1, 0.25),
        joint(pitch_centre - 0.15, pitch_centre + 0.15, 0.3),
        joint(0.135, 0.165, 0.03),
        joint(-1.0, 1.0, 1.2),
        joint(-0.3, 0.3, 0.7),
        joint(-0.3, 0.3, 0.7),
        joint(0.35, 0.6, 0.45),
    ]
}

/// A random rigid displacement with per-axis standard deviations.
fn displacement(rng: &mut ChaCha8Rng, translation_m: f64, rotation_rad: f64) -> Isometry3<f64> {
    let t = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * translation_m;
    let r = Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng)) * rotation_rad;
    Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_scaled_axis(r))
}

/// How a video's tools look: colour factors on the base colours and the specular highlight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ToolLook {
    /// Per-channel factor (R, G, B) on the metal parts' (wrist, jaws) base colour.
    pub(super) metal_tint: [f32; 3],
    /// Per-channel factor (R, G, B) on the black shaft's base colour.
    pub(super) shaft_tint: [f32; 3],
    /// Peak of the specular highlight, 8-bit levels (added to every channel).
    pub(super) specular: f32,
    /// Phong exponent of the highlight: `(n·v)^shininess`, larger is a smaller, sharper highlight.
    pub(super) shininess: i32,
}

impl ToolLook {
    /// The look of every tool before training videos varied, and of every test video's tools: untinted grey metal
    /// and black shaft, highlight 230 · (n·v)^30. Factors of exactly 1 keep the test frames bit for bit.
    pub(super) const NEUTRAL: Self = Self {
        metal_tint: [1.0; 3],
        shaft_tint: [1.0; 3],
        specular: 230.0,
        shininess: 30,
    };

    /// A training or validation video's look: a lightness `l` and a warmth `t ∈ [−1, 1]` (cool blue-grey to warm
    /// bronze-grey, never red: the red factor stays within 1.08 of the green one), and a gloss.
    fn draw(rng: &mut ChaCha8Rng) -> Self {
        let r = &LOOK_RANGES;
        let mut between = |(lo, hi): (f32, f32)| lo + (hi - lo) * rng.random::<f32>();
        let l = between(r.metal_lightness);
        let t = between((-1.0, 1.0));
        let s = between(r.shaft_lightness);
        let specular = between(r.specular);
        let (lo, hi) = r.shininess;
        let shininess = rng.random_range(lo..=hi);
        Self {
            metal_tint: [
                l * (1.0 + 0.08 * t),
                l * (1.0 + 0.01 * t),
                l * (1.0 - 0.12 * t),
            ],
            shaft_tint: [s * (1.0 + 0.05 * t), s, s * (1.0 - 0.08 * t)],
            specular,
            shininess,
        }
    }
}

/// The ranges a training or validation video's [`ToolLook`] is drawn from (uniformly).
struct LookRanges {
    /// Factor on the metal's lightness (0.65: dark, worn steel; 1.1: bright polish).
    metal_lightness: (f32, f32),
    /// Factor on the shaft's lightness (1 is the neutral near-black).
    shaft_lightness: (f32, f32),
    /// Peak of the highlight, 8-bit levels (neutral: 230).
    specular: (f32, f32),
    /// Phong exponent, inclusive (neutral: 30; 8 is a broad satin sheen, 60 a small sharp glint).
    shininess: (i32, i32),
}

const LOOK_RANGES: LookRanges = LookRanges {
    metal_lightness: (0.65, 1.1),
    shaft_lightness: (0.8, 1.6),
    specular: (110.0, 260.0),
    shininess: (8, 60),
};

/// The fraction of training and validation frames in which tissue covers part of a tool.
pub(super) const COVER_FRACTION: f64 = 0.25;

/// A blob of tissue in front of a tool in one frame (training and validation videos only). Its place depends on
/// where the tools are, so the frame renderer resolves it ([`TissueCover::shape`]); the plan holds the draws.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct TissueCover {
    /// Picks the blob's anchor among the frame's tool pixels in row-major order: the ⌊pick · n⌋-th of n.
    pub(super) pick: f64,
    /// Radius as a fraction of the image's shorter side, before the cap by the tool's size.
    pub(super) radius_frac: f32,
    /// Centre = anchor + `offset · radius` (each component in ±0.35), so the blob often sits on a tool's edge
    /// and always covers the anchor.
    pub(super) offset: (f32, f32),
    /// The outline's harmonics: radius × (1 + Σ a · sin(k θ + φ)) for k = 2, 3, 5, with Σ a ≤ 0.3.
    pub(super) lobes: [(f32, f32); 3],
    /// Where the blob's tissue is taken from: the video's tissue texture shifted by this fraction of the image,
    /// so that the blob shows tissue but not a copy of what lies behind it.
    pub(super) texture_shift: (f32, f32),
}

/// A resolved [`TissueCover`] in pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct CoverShape {
    /// Centre (px).
    pub(super) centre: (f32, f32),
    /// Base radius (px).
    pub(super) radius_px: f32,
    /// As [`TissueCover::lobes`].
    pub(super) lobes: [(f32, f32); 3],
    /// Texture shift (px).
    pub(super) shift_px: (usize, usize),
}

impl CoverShape {
    /// The blob's normalised radius at pixel centre `(x, y)`: below 1 inside.
    pub(super) fn rho(&self, x: f32, y: f32) -> f32 {
        let (dx, dy) = (x - self.centre.0, y - self.centre.1);
        let theta = dy.atan2(dx);
        let outline = self.radius_px
            * (1.0
                + self
                    .lobes
                    .iter()
                    .zip([2.0f32, 3.0, 5.0])
                    .map(|((a, p), k)| a * (k * theta + p).sin())
                    .sum::<f32>());
        (dx * dx + dy * dy).sqrt() / outline.max(1e-6)
    }

    /// The pixel bounding box `(x0, y0, x1, y1)` (exclusive ends) outside which no pixel is covered, clipped to
    /// `w × h`.
    pub(super) fn bounds(&self, w: usize, h: usize) -> (usize, usize, usize, usize) {
        let reach = self.radius_px * 1.3 + 1.0;
        let clip = |v: f32, n: usize| v.max(0.0).min(n as f32) as usize;
        (
            clip((self.centre.0 - reach).floor(), w),
            clip((self.centre.1 - reach).floor(), h),
            clip((self.centre.0 + reach).ceil() + 1.0, w),
            clip((self.centre.1 + reach).ceil() + 1.0, h),
        )
    }
}

impl TissueCover {
    fn draw(rng: &mut ChaCha8Rng) -> Self {
        let pick = rng.random::<f64>();
        let radius_frac = 0.05 + 0.07 * rng.random::<f32>();
        let offset = (
            0.7 * rng.random::<f32>() - 0.35,
            0.7 * rng.random::<f32>() - 0.35,
        );
        let lobes = [0.12f32, 0.1, 0.08].map(|a| {
            (
                a * rng.random::<f32>(),
                std::f32::consts::TAU * rng.random::<f32>(),
            )
        });
        let texture_shift = (
            0.2 + 0.6 * rng.random::<f32>(),
            0.2 + 0.6 * rng.random::<f32>(),
        );
        Self {
            pick,
            radius_frac,
            offset,
            lobes,
            texture_shift,
        }
    }

    /// The blob over the frame whose tool pixels are the non-zero `labels` (`w × h`, row-major) and whose tools'
    /// own masks are `per_tool`: anchored at the picked tool pixel, its radius capped so that its disc holds at
    /// most 40 % of that tool's pixels. `None` when the frame shows no tool.
    pub(super) fn shape(
        &self,
        labels: &[u8],
        per_tool: &[Vec<u8>; 2],
        w: usize,
        h: usize,
    ) -> Option<CoverShape> {
        let n = labels.iter().filter(|&&l| l != 0).count();
        if n == 0 || w == 0 || h == 0 {
            return None;
        }
        let k = ((self.pick * n as f64) as usize).min(n - 1);
        let anchor = labels
            .iter()
            .enumerate()
            .filter(|(_, &l)| l != 0)
            .nth(k)
            .map(|(i, _)| i)?;
        let tool = usize::from(per_tool[0].get(anchor).is_none_or(|&v| v == 0));
        let tool_px = per_tool[tool].iter().filter(|&&v| v != 0).count().max(1);
        let cap = (0.4 * tool_px as f32 / std::f32::consts::PI).sqrt();
        let radius_px = (self.radius_frac * w.min(h) as f32).min(cap).max(1.0);
        let (ax, ay) = ((anchor % w) as f32, (anchor / w) as f32);
        Some(CoverShape {
            centre: (
                ax + self.offset.0 * radius_px,
                ay + self.offset.1 * radius_px,
            ),
            radius_px,
            lobes: self.lobes,
            shift_px: (
                (self.texture_shift.0 * w as f32) as usize % w,
                (self.texture_shift.1 * h as f32) as usize % h,
            ),
        })
    }
}

pub(super) struct VideoPlan {
    pub(super) name: String,
    /// Global illumination level, vignetting strength.
    pub(super) light: (f32, f32),
    pub(super) true_q: Vec<[[f64; 7]; 2]>,
    pub(super) recorded_q: Vec<[[f64; 7]; 2]>,
    pub(super) true_rig: Rig,
    /// The recorded values' joint-zero bias per arm (PSM1, PSM2): `recorded = true + bias + noise` before
    /// clamping; joints 0..6, the jaw's is 0.
    pub(super) bias: [[f64; 7]; 2],
    pub(super) tissue: Vec<[f32; 3]>,
    pub(super) blood: Option<Vec<f32>>,
    /// The tools' look: drawn per training or validation video, [`ToolLook::NEUTRAL`] for test videos.
    pub(super) look: ToolLook,
    /// Per frame, the tissue in front of a tool, if any: in about [`COVER_FRACTION`] of the training and
    /// validation frames, never in a test video.
    pub(super) covers: Vec<Option<TissueCover>>,
    pub(super) seed: u64,
}

fn clamp_to_limits(arm: &dyn ArmKinematics, q: &mut [f64; 7]) {
    clamp_into_limits(arm, q);
    q[6] = q[6].max(0.0);
}

pub(super) fn plan_video(
    cfg: &SynthConfig,
    index: usize,
    split: Split,
    psm: &dyn ArmKinematics,
) -> VideoPlan {
    let seed = mix(cfg.seed, index as u64 + 1);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let palette = PALETTES[index % PALETTES.len()];
    let light = (
        0.55 + 0.5 * rng.random::<f32>(),
        0.15 + 0.45 * rng.random::<f32>(),
    );
    // Around SPEC §2's near-centre poses: PSM1 q ≈ [0.75, 0, 0.16], PSM2 q ≈ [−0.65, −0.05, 0.16].
    let motions = [
        psm_motion(&mut rng, (0.6, 0.85), 0.0),
        psm_motion(&mut rng, (-0.75, -0.5), -0.05),
    ];
    let e = cfg.error;
    let mut true_rig = Rig::default();
    for arm in ["PSM1", "PSM2"] {
        let d = displacement(
            &mut rng,
            e.base_translation_mm * 1e-3,
            e.base_rotation_deg.to_radians(),
        );
        if let Some(m) = true_rig.arms.get_mut(arm) {
            m.pose *= d;
        }
    }
    let bias: [[f64; 7]; 2] = [0, 1].map(|_| {
        let mut b = [0.0; 7];
        for (j, v) in b.iter_mut().enumerate().take(6) {
            *v = gaussian(&mut rng)
                * if j == 2 {
                    e.insertion_bias_mm * 1e-3
                } else {
                    e.joint_bias_deg.to_radians()
                };
        }
        b
    });
    let mut true_q = Vec::with_capacity(cfg.frames);
    let mut recorded_q = Vec::with_capacity(cfg.frames);
    for f in 0..cfg.frames {
        let t = f as f64 * cfg.frame_period_s;
        let mut qt = [[0.0; 7]; 2];
        let mut qr = [[0.0; 7]; 2];
        for a in 0..2 {
            for j in 0..7 {
                qt[a][j] = motions[a][j].at(t);
            }
            clamp_to_limits(psm, &mut qt[a]);
            for j in 0..7 {
                let noise = if j == 6 {
                    0.0
                } else if j == 2 {
                    e.encoder_noise_mm * 1e-3
                } else {
                    e.encoder_noise_deg.to_radians()
                };
                qr[a][j] = qt[a][j] + bias[a][j] + noise * gaussian(&mut rng);
            }
            clamp_to_limits(psm, &mut qr[a]);
        }
        true_q.push(qt);
        recorded_q.push(qr);
    }
    let (w, h) = (cfg.width as usize, cfg.height as usize);
    let tissue = tissue_texture(w, h, &palette, mix(seed, 101), split == Split::Test);
    let blood = (split == Split::Test).then(|| fbm_noise(h, w, mix(seed, 202)));
    // The look and the covers come from streams of their own, so every draw above is what it was before training
    // videos varied (test videos are bit for bit the same).
    let (look, covers) = if split == Split::Test {
        (ToolLook::NEUTRAL, vec![None; cfg.frames])
    } else {
        let look = ToolLook::draw(&mut ChaCha8Rng::seed_from_u64(mix(seed, 505)));
        let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, 606));
        let covers = (0..cfg.frames)
            .map(|_| {
                let covered = rng.random::<f64>() < COVER_FRACTION;
                let cover = TissueCover::draw(&mut rng);
                covered.then_some(cover)
            })
            .collect();
        (look, covers)
    };
    VideoPlan {
        name: format!("video{:02}", index + 1),
        light,
        true_q,
        recorded_q,
        true_rig,
        bias,
        tissue,
        blood,
        look,
        covers,
        seed,
    }
}
