//! The synthetic dVRK dataset: everything the paper's method needs, without the real recordings.
//!
//! Per video (all draws seeded by the run seed and the video's index):
//! - **Motion**: smooth random motions of PSM1 and PSM2 (sums of three slow sinusoids per joint, clamped to the
//!   joint limits) around the in-view joint ranges of SPEC §2, so the tools stay mostly in view, sometimes
//!   overlap and sometimes leave the image. Frames every 150 ms, as the paper sampled.
//! - **True and recorded kinematics**: the frames are rendered at the TRUE pose, with each PSM base displaced
//!   from the nominal rig by a per-video hand-eye/base error ([`KinematicError`]). The kinematics files hold
//!   the RECORDED values: the true joint values plus a per-video joint-zero bias and per-frame encoder noise.
//!   `rig.toml` is the nominal rig, so simulated masks drawn from the files are informative but misaligned,
//!   as in real data.
//! - **Frames**: procedural tissue in five palettes (the paper's chicken breast and back, lamb and pork loin,
//!   beef sirloin), with fibres, varied global illumination, vignetting and moving specular highlights, and
//!   shaded metallic tools. Test videos add blood on tools and tissue and kidney-like shapes never seen in
//!   training.
//! - **Ground truth, the paper's way**: the same motion rendered over a green screen, and one tool-free green
//!   capture; [`kinseg_groundtruth`] turns them into masks.
//! - **Simulated masks**: rendered from the recorded values with the video's own `rig.toml` and
//!   `camera.toml`, exactly as `kinseg render` does with the same files.
//!
//! The layout is [`crate::manifest`]'s, plus `meta.csv` per video (per frame: tools overlapping, a tool cut by
//! the image border, tool pixels). Every file is written atomically and `manifest.toml` last: a folder without
//! one is an interrupted run.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use image::{GrayImage, RgbImage};
use kinseg_groundtruth::{
    write_gray_atomic, write_rgb_atomic, FolderJob, GreenScreen, GreenScreenParams,
};
use kinseg_kinematics::arm::clamp_to_limits as clamp_into_limits;
use kinseg_kinematics::readers::matrix::{parse_matrix, Layout};
use kinseg_kinematics::{ArmKind, ArmKinematics, Psm, Rig};
use kinseg_render::{
    Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder, ToolModel,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::error::DataError;
use crate::manifest::{KinematicsFiles, Manifest, Split, VideoEntry};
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

/// Which part of a dataset one run generates: groundtruth's [`FolderJob`] with videos as the items (videos `v`
/// with `v mod num_shards == shard_index` are this run's). `skip_existing` does not rewrite frames whose three
/// images exist; they are still computed, so `meta.csv` and the summary stay exact and the output is
/// byte-identical to an uninterrupted run.
pub type SynthJob = FolderJob;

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

/// Per-video figures of a generated dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoSummary {
    /// Video name.
    pub name: String,
    /// Split.
    pub split: Split,
    /// Median IoU between the simulated mask and the ground truth (frames where either is non-empty).
    pub median_sim_iou: f64,
    /// Frames with the two tools overlapping in the image.
    pub overlap_frames: usize,
    /// Frames with a tool cut by the image border.
    pub cut_frames: usize,
    /// Frames without any tool pixel.
    pub empty_frames: usize,
}

/// The per-video palette of tissue colours (dark, light, fibre), sRGB 0–255.
#[derive(Debug, Clone, Copy)]
struct Palette {
    name: &'static str,
    dark: [f32; 3],
    light: [f32; 3],
    fibre: [f32; 3],
}

const PALETTES: [Palette; 5] = [
    Palette {
        name: "chicken breast",
        dark: [170.0, 105.0, 95.0],
        light: [235.0, 185.0, 170.0],
        fibre: [250.0, 215.0, 200.0],
    },
    Palette {
        name: "chicken back",
        dark: [165.0, 110.0, 70.0],
        light: [230.0, 190.0, 140.0],
        fibre: [245.0, 225.0, 180.0],
    },
    Palette {
        name: "lamb loin",
        dark: [110.0, 30.0, 35.0],
        light: [185.0, 70.0, 70.0],
        fibre: [235.0, 210.0, 200.0],
    },
    Palette {
        name: "pork loin",
        dark: [160.0, 80.0, 80.0],
        light: [225.0, 150.0, 145.0],
        fibre: [245.0, 230.0, 220.0],
    },
    Palette {
        name: "beef sirloin",
        dark: [90.0, 20.0, 25.0],
        light: [160.0, 45.0, 45.0],
        fibre: [230.0, 205.0, 190.0],
    },
];

const GREEN: [f32; 3] = [30.0, 190.0, 60.0];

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
fn mix(seed: u64, k: u64) -> u64 {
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

struct VideoPlan {
    name: String,
    /// Global illumination level, vignetting strength.
    light: (f32, f32),
    true_q: Vec<[[f64; 7]; 2]>,
    recorded_q: Vec<[[f64; 7]; 2]>,
    true_rig: Rig,
    tissue: Vec<[f32; 3]>,
    blood: Option<Vec<f32>>,
    seed: u64,
}

fn clamp_to_limits(arm: &dyn ArmKinematics, q: &mut [f64; 7]) {
    clamp_into_limits(arm, q);
    q[6] = q[6].max(0.0);
}

fn plan_video(cfg: &SynthConfig, index: usize, split: Split, psm: &dyn ArmKinematics) -> VideoPlan {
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
        tissue,
        blood,
        seed,
    }
}

fn lerp3(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// The tissue of one video, linear 0–255 colours before illumination: fBm mottling between the palette's dark
/// and light colours, fibres along a random direction, and (test videos) blood pools and kidneys.
fn tissue_texture(w: usize, h: usize, p: &Palette, seed: u64, test: bool) -> Vec<[f32; 3]> {
    let mottle = fbm_noise(h, w, seed);
    let detail = fbm_noise(h, w, mix(seed, 1));
    let mut rng = ChaCha8Rng::seed_from_u64(mix(seed, 2));
    let angle = std::f32::consts::PI * rng.random::<f32>();
    let (dx, dy) = (angle.cos(), angle.sin());
    let period = 9.0 + 10.0 * rng.random::<f32>();
    let kidneys: Vec<(f32, f32, f32, f32)> = if test {
        (0..2)
            .map(|_| {
                (
                    w as f32 * rng.random::<f32>(),
                    h as f32 * rng.random::<f32>(),
                    (0.12 + 0.08 * rng.random::<f32>()) * w as f32,
                    std::f32::consts::PI * rng.random::<f32>(),
                )
            })
            .collect()
    } else {
        Vec::new()
    };
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let m = mottle[i];
            let mut c = lerp3(p.dark, p.light, (m * 1.4 - 0.2).clamp(0.0, 1.0));
            let along = (x as f32 * dx + y as f32 * dy) / period + 6.0 * detail[i];
            let fibre = ((along * std::f32::consts::TAU).sin() * 0.5 + 0.5).powi(8)
                * (detail[i] * 1.5 - 0.3).clamp(0.0, 1.0);
            c = lerp3(c, p.fibre, 0.6 * fibre);
            for &(kx, ky, size, rot) in &kidneys {
                // A bean: an ellipse with a notch cut by a second, smaller one.
                let (ux, uy) = (x as f32 - kx, y as f32 - ky);
                let (rx, ry) = (
                    ux * rot.cos() + uy * rot.sin(),
                    -ux * rot.sin() + uy * rot.cos(),
                );
                let e = (rx / size).powi(2) + (ry / (0.6 * size)).powi(2);
                let notch = ((rx / (0.35 * size)).powi(2)
                    + ((ry - 0.55 * size) / (0.3 * size)).powi(2))
                    < 1.0;
                if e < 1.0 && !notch {
                    let shade = 1.0 - 0.5 * e;
                    c = lerp3(
                        [70.0, 25.0, 30.0],
                        [140.0, 55.0, 60.0],
                        shade * (0.7 + 0.3 * detail[i]),
                    );
                }
            }
            out.push(c);
        }
    }
    out
}

#[inline]
fn hash_noise(seed: u64, i: u64) -> f32 {
    let h = mix(seed, i);
    ((h >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

/// Rendered buffers of one frame, reused by a worker.
struct Work {
    raster: Rasteriser,
    scene: Scene,
    labels: Vec<u8>,
    depth: Vec<f32>,
    mask: Vec<u8>,
    per_tool: [Vec<u8>; 2],
    single: Scene,
    green_screen: GreenScreen,
}

struct FrameResult {
    sim_iou: Option<f64>,
    overlap: bool,
    cut: bool,
    tool_px: usize,
}

/// Shades tool pixels from depth (normals by finite differences) with a light at the camera.
fn shade_tool(depth: &[f32], w: usize, h: usize, x: usize, y: usize, cam: &Camera) -> (f32, f32) {
    let i = y * w + x;
    let z = depth[i];
    let at = |xx: usize, yy: usize| {
        let d = depth[yy * w + xx];
        if d > 0.0 {
            d
        } else {
            z
        }
    };
    let (xl, xr) = (x.saturating_sub(1), (x + 1).min(w - 1));
    let (yu, yd) = (y.saturating_sub(1), (y + 1).min(h - 1));
    let dzdx = (at(xr, y) - at(xl, y)) / (xr - xl).max(1) as f32;
    let dzdy = (at(x, yd) - at(x, yu)) / (yd - yu).max(1) as f32;
    // Surface normal in the camera frame from the depth gradient (pixel units scaled by z/f).
    let sx = z / cam.fx_px as f32;
    let sy = z / cam.fy_px as f32;
    let n = Vector3::new(-dzdx / sx.max(1e-9), -dzdy / sy.max(1e-9), 1.0).normalize();
    let ray = Vector3::new(
        (x as f32 - cam.cx_px as f32) / cam.fx_px as f32,
        (y as f32 - cam.cy_px as f32) / cam.fy_px as f32,
        1.0,
    )
    .normalize();
    let ndotv = n.dot(&ray).abs();
    (0.3 + 0.7 * ndotv, ndotv.powi(30))
}

/// What every frame of a video shares.
struct VideoCtx<'a> {
    plan: &'a VideoPlan,
    cfg: &'a SynthConfig,
    cam: &'a Camera,
    true_builder: &'a SceneBuilder,
    sim_builder: &'a SceneBuilder,
    green_capture: &'a RgbImage,
    /// frames/, ground_truth/, simulation/.
    out_dirs: (PathBuf, PathBuf, PathBuf),
}

fn render_frame(
    ctx: &VideoCtx<'_>,
    f: usize,
    work: &mut Work,
    skip_existing: bool,
) -> Result<FrameResult, DataError> {
    let VideoCtx {
        plan,
        cfg,
        cam,
        true_builder,
        sim_builder,
        green_capture,
        out_dirs,
    } = ctx;
    let (cam, green_capture) = (*cam, *green_capture);
    let (w, h) = (cfg.width as usize, cfg.height as usize);
    let qt = &plan.true_q[f];
    let qr = &plan.recorded_q[f];
    true_builder.build_into(
        &[("PSM1", &qt[0][..]), ("PSM2", &qt[1][..])],
        None,
        &mut work.scene,
    )?;
    {
        let mut target = RenderTarget {
            mask: &mut work.mask,
            labels: Some(&mut work.labels),
            depth_m: Some(&mut work.depth),
        };
        work.raster.render(&work.scene, cam, &mut target)?;
    }
    for k in 0..2 {
        work.single.tools.clear();
        work.single.tools.push(work.scene.tools[k].clone());
        work.raster.render(
            &work.single,
            cam,
            &mut RenderTarget::mask_only(&mut work.per_tool[k]),
        )?;
    }
    let overlap = work.per_tool[0]
        .iter()
        .zip(&work.per_tool[1])
        .any(|(a, b)| *a != 0 && *b != 0);
    let border = |m: &[u8], hit: &dyn Fn(u8) -> bool| {
        (0..w).any(|x| hit(m[x]) || hit(m[(h - 1) * w + x]))
            || (0..h).any(|y| hit(m[y * w]) || hit(m[y * w + w - 1]))
    };
    // A tool is cut when its wrist or jaws touch the border, or its jaw tip projects outside while the tool shows.
    let mut cut = false;
    for (k, tool) in work.scene.tools.iter().enumerate() {
        let visible = work.per_tool[k].iter().any(|&v| v != 0);
        let tip = true_builder.arm.jaw_tip_point(&tool.frames.tip);
        let tip_out = match cam.project(&tip) {
            Some([u, v]) => u < 0.0 || v < 0.0 || u >= w as f64 || v >= h as f64,
            None => true,
        };
        cut |= visible && tip_out;
    }
    cut |= border(&work.labels, &|l| l >= 20);

    // Tissue frame and green-screen frame.
    let t = f as f32 * cfg.frame_period_s as f32;
    let frame_seed = mix(plan.seed, 1000 + f as u64);
    let mut rng = ChaCha8Rng::seed_from_u64(frame_seed);
    let highlights: Vec<(f32, f32, f32)> = (0..4)
        .map(|k| {
            let phase = k as f32 * 1.7;
            (
                w as f32 * (0.5 + 0.4 * (0.07 * t + phase).sin()),
                h as f32 * (0.5 + 0.4 * (0.05 * t + 2.0 * phase).cos()),
                6.0 + 8.0 * rng.random::<f32>(),
            )
        })
        .collect();
    let level = plan.light.0 * (1.0 + 0.06 * (0.3 * t).sin());
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    let rmax2 = cx * cx + cy * cy;
    let tips: Vec<(f32, f32)> = work
        .scene
        .tools
        .iter()
        .filter_map(|tool| {
            cam.project(&tool.frames.tip.translation.vector)
                .map(|[u, v]| (u as f32, v as f32))
        })
        .collect();
    let mut frame = RgbImage::new(cfg.width, cfg.height);
    let mut green = RgbImage::new(cfg.width, cfg.height);
    let noise_amp = cfg.sensor_noise;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let (fx, fy) = (x as f32, y as f32);
            let r2 = ((fx - cx).powi(2) + (fy - cy).powi(2)) / rmax2;
            let vignette = 1.0 - plan.light.1 * r2;
            let label = work.labels[i];
            let (tissue_c, green_c) = if label != 0 {
                let (diffuse, spec) = shade_tool(&work.depth, w, h, x, y, cam);
                let base: [f32; 3] = if label == 10 {
                    [38.0, 38.0, 42.0]
                } else {
                    [170.0, 172.0, 176.0]
                };
                let mut c = base.map(|b| b * diffuse + 230.0 * spec);
                if let Some(blood) = &plan.blood {
                    // Stains that follow the nearest tool tip.
                    if let Some(&(u, v)) = tips.iter().min_by(|a, b| {
                        let da = (a.0 - fx).powi(2) + (a.1 - fy).powi(2);
                        let db = (b.0 - fx).powi(2) + (b.1 - fy).powi(2);
                        da.total_cmp(&db)
                    }) {
                        let sx = (fx - u + 3.0 * w as f32) as usize % w;
                        let sy = (fy - v + 3.0 * h as f32) as usize % h;
                        let b = blood[sy * w + sx];
                        if b > 0.62 {
                            c = lerp3(c, [110.0, 10.0, 15.0], ((b - 0.62) * 8.0).min(0.9));
                        }
                    }
                }
                let lit = c.map(|v| v * level * vignette);
                let spill = [c[0] * 0.95, c[1] * 0.95 + 18.0, c[2] * 0.95];
                (lit, spill)
            } else {
                let mut c = plan.tissue[i];
                if let Some(blood) = &plan.blood {
                    let b = blood[i];
                    if b > 0.7 {
                        c = lerp3(c, [95.0, 8.0, 12.0], ((b - 0.7) * 6.0).min(0.85));
                    }
                }
                let mut lit = c.map(|v| v * level * vignette);
                for &(hx, hy, hr) in &highlights {
                    let d2 = ((fx - hx).powi(2) + (fy - hy).powi(2)) / (hr * hr);
                    if d2 < 9.0 {
                        let s = 200.0 * (-d2).exp();
                        lit = lit.map(|v| v + s);
                    }
                }
                let g = green_capture.get_pixel(x as u32, y as u32).0;
                (lit, [f32::from(g[0]), f32::from(g[1]), f32::from(g[2])])
            };
            let base_i = (i as u64) * 3;
            let px = frame.get_pixel_mut(x as u32, y as u32);
            for (c, (out, v)) in px.0.iter_mut().zip(tissue_c).enumerate() {
                let n = noise_amp * hash_noise(frame_seed, base_i + c as u64);
                *out = (v + n).round().clamp(0.0, 255.0) as u8;
            }
            let gp = green.get_pixel_mut(x as u32, y as u32);
            for (c, (out, v)) in gp.0.iter_mut().zip(green_c).enumerate() {
                let n = if label != 0 {
                    noise_amp * hash_noise(frame_seed ^ 0x5555, base_i + c as u64)
                } else {
                    0.0
                };
                *out = (v + n).round().clamp(0.0, 255.0) as u8;
            }
        }
    }
    // Ground truth the paper's way: the green-screen frame against the tool-free green capture.
    let mut gt = GrayImage::new(cfg.width, cfg.height);
    work.green_screen
        .mask_into(&green, green_capture, &mut gt)?;
    // Simulated mask from the recorded values (as written to the kinematics files) and the nominal rig.
    let mut sim = GrayImage::new(cfg.width, cfg.height);
    sim_builder.build_into(
        &[("PSM1", &qr[0][..]), ("PSM2", &qr[1][..])],
        None,
        &mut work.scene,
    )?;
    work.raster
        .render(&work.scene, cam, &mut RenderTarget::mask_only(&mut sim))?;
    let (mut inter, mut union) = (0usize, 0usize);
    for (a, b) in sim.iter().zip(gt.iter()) {
        inter += usize::from(*a != 0 && *b != 0);
        union += usize::from(*a != 0 || *b != 0);
    }
    let name = format!("{f:03}.png");
    let paths = [
        out_dirs.0.join(&name),
        out_dirs.1.join(&name),
        out_dirs.2.join(&name),
    ];
    if !(skip_existing && paths.iter().all(|p| p.is_file())) {
        write_rgb_atomic(&paths[0], &frame)?;
        write_gray_atomic(&paths[1], &gt)?;
        write_gray_atomic(&paths[2], &sim)?;
    }
    Ok(FrameResult {
        sim_iou: (union > 0).then(|| inter as f64 / union as f64),
        overlap,
        cut,
        tool_px: gt.iter().filter(|&&v| v != 0).count(),
    })
}

fn video_entry(name: &str, split: Split) -> VideoEntry {
    let rel = |p: &str| PathBuf::from(name).join(p);
    VideoEntry {
        name: name.to_string(),
        split,
        frames: rel("frames"),
        ground_truth: Some(rel("ground_truth")),
        simulation: Some(rel("simulation")),
        ground_truth_name: None,
        simulation_name: None,
        kinematics: Some(KinematicsFiles {
            psm1: Some(rel("kinematics/psm1.txt")),
            psm2: Some(rel("kinematics/psm2.txt")),
            psm3: None,
            ecm: Some(rel("kinematics/ecm.txt")),
            layout: Some("joints-by-rows".into()),
        }),
        rig: Some(rel("rig.toml")),
        camera: Some(rel("camera.toml")),
    }
}

/// A joint matrix in the paper's layout (rows = joints, columns = time steps: the first `joints` values of each
/// step), values in Rust's shortest round-trip form so that reading the file gives back the exact `f64`s that were
/// rendered.
pub(crate) fn matrix_text<S: AsRef<[f64]>>(header: &str, steps: &[S], joints: usize) -> String {
    let mut s = format!("# {header}\n");
    for j in 0..joints {
        let row: Vec<String> = steps
            .iter()
            .filter_map(|q| q.as_ref().get(j))
            .map(|v| format!("{v}"))
            .collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    s
}

pub(crate) fn write_text_atomic(path: &Path, text: &str) -> Result<(), DataError> {
    kinseg_groundtruth::write_bytes_atomic(path, text.as_bytes()).map_err(DataError::from)
}

pub(crate) fn mkdir(path: &Path) -> Result<(), DataError> {
    std::fs::create_dir_all(path).map_err(|source| DataError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Generates the dataset under `out` (this `job`'s videos); `progress` is called once per finished frame.
/// `manifest.toml` is written last, and only once every video of the dataset is complete (its `meta.csv`
/// exists), so a dataset that opens is whole.
pub fn generate(
    out: &Path,
    cfg: &SynthConfig,
    job: SynthJob,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<VideoSummary>, DataError> {
    if job.num_shards == 0 || job.shard_index >= job.num_shards {
        return Err(DataError::Invalid(format!(
            "shard {} of {}: expected 0 ≤ shard index < number of shards",
            job.shard_index, job.num_shards
        )));
    }
    let (n_train, n_val, _) = split_counts(cfg.videos)?;
    if cfg.frames == 0 {
        return Err(DataError::Invalid(
            "--frames 0: need at least one frame per video".into(),
        ));
    }
    if cfg.width < 32 || cfg.height < 32 {
        return Err(DataError::Invalid(format!(
            "size {}×{}: need at least 32×32",
            cfg.width, cfg.height
        )));
    }
    mkdir(out)?;
    let psm = Arc::clone(&cfg.robot.arm);
    let model = Arc::clone(&cfg.robot.model);
    let cam = Camera::from_hfov(cfg.width, cfg.height, 60f64.to_radians())?;
    let mut entries = Vec::with_capacity(cfg.videos);
    let mut summaries = Vec::with_capacity(cfg.videos);
    for v in 0..cfg.videos {
        let split = if v < n_train {
            Split::Train
        } else if v < n_train + n_val {
            Split::Val
        } else {
            Split::Test
        };
        let name = format!("video{:02}", v + 1);
        entries.push(video_entry(&name, split));
        if !job.owns(v) {
            continue;
        }
        let plan = plan_video(cfg, v, split, &*psm);
        let dir = out.join(&plan.name);
        let dirs = (
            dir.join("frames"),
            dir.join("ground_truth"),
            dir.join("simulation"),
        );
        for d in [&dirs.0, &dirs.1, &dirs.2, &dir.join("kinematics")] {
            mkdir(d)?;
        }
        // Files first, then render the simulated masks from what the files say (exact reproduction).
        let rig_text = Rig::default().to_toml_string();
        write_text_atomic(&dir.join("rig.toml"), &rig_text)?;
        let cam_text = cam.to_toml_string();
        write_text_atomic(&dir.join("camera.toml"), &cam_text)?;
        let nominal_rig = Rig::from_toml_str(&rig_text, "rig.toml")?;
        let file_cam = Camera::from_toml_str(&cam_text, "camera.toml")?;
        let mut recorded_back = plan.recorded_q.clone();
        for (a, arm) in ["psm1", "psm2"].iter().enumerate() {
            let steps: Vec<[f64; 7]> = plan.recorded_q.iter().map(|q| q[a]).collect();
            let text = matrix_text(
                &format!(
                    "{} recorded joint values, 7 × {} (rad, rad, m, rad, rad, rad, rad)",
                    arm.to_uppercase(),
                    cfg.frames
                ),
                &steps,
                7,
            );
            write_text_atomic(&dir.join("kinematics").join(format!("{arm}.txt")), &text)?;
            let back = parse_matrix(&text, arm, ArmKind::Psm, Some(Layout::JointsByRows))?;
            for (f, q) in recorded_back.iter_mut().enumerate() {
                if let Some(step) = back.step(f) {
                    q[a].copy_from_slice(step);
                }
            }
        }
        let ecm_steps = vec![[0.0; 7]; cfg.frames];
        write_text_atomic(
            &dir.join("kinematics/ecm.txt"),
            &matrix_text(
                &format!("ECM recorded joint values, 4 × {}, still", cfg.frames),
                &ecm_steps,
                4,
            ),
        )?;
        let plan = VideoPlan {
            recorded_q: recorded_back,
            ..plan
        };
        let true_builder =
            SceneBuilder::with_arm(plan.true_rig.clone(), Arc::clone(&psm), Arc::clone(&model));
        let sim_builder = SceneBuilder::with_arm(nominal_rig, Arc::clone(&psm), Arc::clone(&model));
        let mut rng = ChaCha8Rng::seed_from_u64(mix(plan.seed, 303));
        let green_capture = RgbImage::from_fn(cfg.width, cfg.height, |_, _| {
            image::Rgb(GREEN.map(|g| {
                (g + cfg.sensor_noise * (2.0 * rng.random::<f32>() - 1.0))
                    .round()
                    .clamp(0.0, 255.0) as u8
            }))
        });
        let npx = (cfg.width * cfg.height) as usize;
        let gs_params = GreenScreenParams {
            min_area_px: 20,
            ..GreenScreenParams::default()
        };
        let raster = Rasteriser::new(RasterOptions::default())?;
        let green_screen = GreenScreen::new(gs_params)?;
        let ctx = VideoCtx {
            plan: &plan,
            cfg,
            cam: &file_cam,
            true_builder: &true_builder,
            sim_builder: &sim_builder,
            green_capture: &green_capture,
            out_dirs: dirs,
        };
        let results: Vec<Result<FrameResult, DataError>> = (0..cfg.frames)
            .into_par_iter()
            .map_init(
                || Work {
                    raster: raster.clone(),
                    scene: Scene::default(),
                    labels: vec![0; npx],
                    depth: vec![0.0; npx],
                    mask: vec![0; npx],
                    per_tool: [vec![0; npx], vec![0; npx]],
                    single: Scene::default(),
                    green_screen: green_screen.clone(),
                },
                |work, f| {
                    let r = render_frame(&ctx, f, work, job.skip_existing);
                    progress();
                    r
                },
            )
            .collect();
        let mut frames = Vec::with_capacity(results.len());
        for r in results {
            frames.push(r?);
        }
        let mut meta = String::from("frame,tools_overlap,cut_by_border,tool_pixels\n");
        for (f, r) in frames.iter().enumerate() {
            meta.push_str(&format!(
                "{f:03},{},{},{}\n",
                u8::from(r.overlap),
                u8::from(r.cut),
                r.tool_px
            ));
        }
        write_text_atomic(&dir.join("meta.csv"), &meta)?;
        let mut ious: Vec<f64> = frames.iter().filter_map(|r| r.sim_iou).collect();
        ious.sort_by(f64::total_cmp);
        let median = if ious.is_empty() {
            f64::NAN
        } else if ious.len() % 2 == 1 {
            ious[ious.len() / 2]
        } else {
            0.5 * (ious[ious.len() / 2 - 1] + ious[ious.len() / 2])
        };
        summaries.push(VideoSummary {
            name: plan.name.clone(),
            split,
            median_sim_iou: median,
            overlap_frames: frames.iter().filter(|r| r.overlap).count(),
            cut_frames: frames.iter().filter(|r| r.cut).count(),
            empty_frames: frames.iter().filter(|r| r.tool_px == 0).count(),
        });
    }
    let complete = entries
        .iter()
        .all(|e| out.join(&e.name).join("meta.csv").is_file());
    if !complete {
        return Ok(summaries);
    }
    let manifest = Manifest {
        name: format!("kinseg synthetic dVRK (seed {})", cfg.seed),
        frame_width: Some(cfg.width),
        frame_height: Some(cfg.height),
        videos: entries,
    };
    let text = toml::to_string_pretty(&manifest)
        .map_err(|e| DataError::Invalid(format!("manifest: {e}")))?;
    write_text_atomic(
        &out.join("manifest.toml"),
        &format!(
            "# Written by kinseg synth. Palettes by video: {}\n{text}",
            (0..cfg.videos)
                .map(|v| PALETTES[v % PALETTES.len()].name)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    )?;
    Ok(summaries)
}
