//! The plan of a synthetic dataset: what to generate ([`SynthConfig`]) and the seeded per-video choices drawn
//! from it (the motions of both PSMs, the true rig's base errors, the recorded values' bias and noise, the
//! lighting, the tissue).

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
    VideoPlan {
        name: format!("video{:02}", index + 1),
        light,
        true_q,
        recorded_q,
        true_rig,
        bias,
        tissue,
        blood,
        seed,
    }
}
