//! The training recipe's corruptions (issue "kinematics that help"): make the image insufficient on part of the
//! training frames, and the simulated mask imperfect, so that a network given both learns to use each where the
//! other fails.
//!
//! On a *hard* sample ([`Recipe::hard_fraction`]) the frame gets a seeded selection of:
//! - **photometric jitter**: brightness, contrast, saturation and gamma;
//! - **blur**: a separable box blur applied twice (close to a Gaussian);
//! - **a smooth veil**: a light, greyish layer whose opacity is a sum of two or three broad Gaussian bumps and a
//!   linear ramp (smooth everywhere, no fractal octaves: it is *not* the fBm smoke of the test condition);
//! - **tissue over tools**: an elliptical patch cut from the frame's own tissue (pixels the label calls
//!   background) pasted over part of a tool, while the label still says tool;
//! - **tool-like distractors**: dark grey shaded bars on tissue, while the label still says background.
//!
//! Never smoke, never blood or kidney textures: those stay test-only.
//!
//! The simulated mask ([`perturb_mask`]) is replaced, with [`Recipe::misalign`], by one of the video's masks
//! re-rendered from perturbed kinematics (drawn per sample from those given), then dilated or eroded by up to
//! [`Recipe::morph_px`] pixels, and blanked with [`Recipe::dropout`] so that an image-only fallback is learned.
//! With [`Recipe::keep_mask`] (0 by default, a study's option) it is first kept as recorded, untouched.
//! Every draw comes from the caller's seeded generator: the same seed gives the same samples.

use image::{GrayImage, Luma, Rgb, RgbImage};
use kinseg_kinematics::{Rig, RigAdjustment};
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::smoke::frame_seed;

/// A random error of a video's kinematics, as a [`RigAdjustment`]: per (seed, variant, video, arm), the PSM's
/// base moved by a translation of norm uniform in [0, `max_mm`] and turned about its origin by an angle uniform
/// in [0, `max_deg`] (directions uniform), and each of the first three joint zeros shifted by up to
/// `max_joint_deg` (rotary joints) or `max_joint_mm` (the insertion). The training recipe renders each video
/// again with a few such draws: misaligned masks that come from the kinematics themselves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KinematicJitter {
    /// Run seed.
    pub seed: u64,
    /// Which draw (0, 1, …).
    pub variant: u32,
    /// Largest base translation, mm.
    pub max_mm: f64,
    /// Largest base rotation, degrees.
    pub max_deg: f64,
    /// Largest joint-zero shift of joints 1 and 2, degrees.
    pub max_joint_deg: f64,
    /// Largest joint-zero shift of the insertion (joint 3), mm.
    pub max_joint_mm: f64,
}

impl KinematicJitter {
    /// The recipe's default largest base translation, mm.
    pub const DEFAULT_MAX_MM: f64 = 6.0;

    /// Draw `variant` of `seed` with the recipe's default ranges: [`Self::DEFAULT_MAX_MM`], 2°, 1° and 2 mm.
    pub fn new(seed: u64, variant: u32) -> Self {
        Self {
            seed,
            variant,
            max_mm: Self::DEFAULT_MAX_MM,
            max_deg: 2.0,
            max_joint_deg: 1.0,
            max_joint_mm: 2.0,
        }
    }
}

fn unit_vector(rng: &mut impl Rng) -> Vector3<f64> {
    let z: f64 = rng.random_range(-1.0..1.0);
    let phi = rng.random_range(0.0..std::f64::consts::TAU);
    let r = (1.0 - z * z).max(0.0).sqrt();
    Vector3::new(r * phi.cos(), r * phi.sin(), z)
}

impl RigAdjustment for KinematicJitter {
    fn adjust(&self, video: &str, rig: &mut Rig) -> kinseg_kinematics::Result<()> {
        for (name, mount) in &mut rig.arms {
            if !name.starts_with("PSM") {
                continue;
            }
            let mut rng = ChaCha8Rng::seed_from_u64(frame_seed(
                self.seed ^ u64::from(self.variant).wrapping_mul(0x9E37_79B9_7F4A_7C15),
                &format!("{video}/{name}"),
            ));
            let t = unit_vector(&mut rng) * (rng.random_range(0.0..=1.0) * self.max_mm * 1e-3);
            let axis = nalgebra::Unit::new_normalize(unit_vector(&mut rng));
            let angle = (rng.random_range(0.0..=1.0) * self.max_deg).to_radians();
            let turn = UnitQuaternion::from_axis_angle(&axis, angle);
            mount.pose = Translation3::from(t) * mount.pose * turn;
            for j in 0..2 {
                mount.joint_offsets[j] +=
                    (rng.random_range(-1.0..=1.0) * self.max_joint_deg).to_radians();
            }
            mount.joint_offsets[2] += rng.random_range(-1.0..=1.0) * self.max_joint_mm * 1e-3;
        }
        Ok(())
    }
}

/// How often each corruption happens (probabilities in [0, 1]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Recipe {
    /// Fraction of samples whose frame is corrupted.
    pub hard_fraction: f64,
    /// Probability of each image corruption on a hard sample (photometric jitter is always applied there).
    pub corruption_p: f64,
    /// Probability that the simulated mask is one re-rendered from perturbed kinematics (when there are any).
    pub misalign: f64,
    /// Largest dilation or erosion of the simulated mask (px at the input size).
    pub morph_px: u32,
    /// Probability that the simulated mask is blank.
    pub dropout: f64,
    /// Probability that the simulated mask is kept as recorded, with no misalignment, dilation, erosion or
    /// dropout (drawn before those; at 0 nothing is drawn, so the other draws are those of a recipe without it).
    /// 0 by default: a study's option (`kinseg train --recipe-keep-mask`).
    #[serde(default)]
    pub keep_mask: f64,
    /// Which image corruptions a hard sample may get ([`Corruptions::ALL`]; fewer is an ablation).
    pub corruptions: Corruptions,
}

/// The image corruptions of a hard sample that the recipe uses (photometric jitter is always applied there).
/// Turning one off is an ablation (`kinseg train --recipe-without veil`): its draw still happens, so the other
/// corruptions of a sample are decided as with all on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Corruptions {
    /// Tissue pasted over part of a tool.
    pub tissue: bool,
    /// Dark tool-like bars on tissue.
    pub distractors: bool,
    /// The smooth veil.
    pub veil: bool,
    /// The box blur.
    pub blur: bool,
}

impl Corruptions {
    /// Every corruption.
    pub const ALL: Self = Self {
        tissue: true,
        distractors: true,
        veil: true,
        blur: true,
    };

    /// The names [`Corruptions::without`] accepts, in the order a hard sample gets them.
    pub const NAMES: [&'static str; 4] = ["tissue", "distractors", "veil", "blur"];

    /// Every corruption but those named in `list` (comma-separated [`Corruptions::NAMES`]).
    pub fn without(list: &str) -> Result<Self, DataError> {
        let mut c = Self::ALL;
        for name in list.split(',').map(str::trim) {
            let Some(i) = Self::NAMES.iter().position(|n| *n == name) else {
                return Err(DataError::Invalid(format!(
                    "recipe corruption {name:?} in {list:?}: expected a comma-separated list of {}",
                    Self::NAMES.join(", ")
                )));
            };
            let flags = c.flags_mut();
            let flag = &mut *flags[i];
            if !*flag {
                return Err(DataError::Invalid(format!(
                    "recipe corruption {name:?} appears twice in {list:?}"
                )));
            }
            *flag = false;
        }
        Ok(c)
    }

    /// The names of the corruptions turned off (empty with all on).
    pub fn off(&self) -> Vec<&'static str> {
        let on = [self.tissue, self.distractors, self.veil, self.blur];
        Self::NAMES
            .iter()
            .zip(on)
            .filter(|(_, on)| !on)
            .map(|(n, _)| *n)
            .collect()
    }

    /// The flags in the order of [`Corruptions::NAMES`].
    fn flags_mut(&mut self) -> [&mut bool; 4] {
        [
            &mut self.tissue,
            &mut self.distractors,
            &mut self.veil,
            &mut self.blur,
        ]
    }
}

impl Recipe {
    /// The default recipe: half the frames hard, each corruption with probability ½ there, half the masks
    /// from perturbed kinematics, ±2 px of dilation/erosion, 10 % blank masks, none kept as recorded on purpose.
    pub const DEFAULT: Self = Self {
        hard_fraction: 0.5,
        corruption_p: 0.5,
        misalign: 0.5,
        morph_px: 2,
        dropout: 0.1,
        keep_mask: 0.0,
        corruptions: Corruptions::ALL,
    };

    /// Fails unless every probability is in [0, 1].
    pub fn check(&self) -> Result<(), DataError> {
        for (name, p) in [
            ("hard_fraction", self.hard_fraction),
            ("corruption_p", self.corruption_p),
            ("misalign", self.misalign),
            ("dropout", self.dropout),
            ("keep_mask", self.keep_mask),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(DataError::Invalid(format!(
                    "recipe {name} = {p}: expected a probability in [0, 1]"
                )));
            }
        }
        Ok(())
    }
}

impl Default for Recipe {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// Corrupts `frame` in place as a hard sample of `recipe` (its label `label`, 0/255, same size).
pub fn corrupt_frame(
    frame: &mut RgbImage,
    label: &GrayImage,
    recipe: &Recipe,
    rng: &mut impl Rng,
) -> Result<(), DataError> {
    if frame.dimensions() != label.dimensions() {
        return Err(DataError::Invalid(format!(
            "frame {:?} and label {:?} differ in size",
            frame.dimensions(),
            label.dimensions()
        )));
    }
    // Content first (what is in the scene), then the camera's look. Each draw happens whether or not its
    // corruption is on.
    let on = recipe.corruptions;
    if rng.random_bool(recipe.corruption_p) && on.tissue {
        tissue_over_tool(frame, label, rng);
    }
    if rng.random_bool(recipe.corruption_p) && on.distractors {
        distractors(frame, label, rng);
    }
    if rng.random_bool(recipe.corruption_p) && on.veil {
        veil(frame, rng);
    }
    if rng.random_bool(recipe.corruption_p) && on.blur {
        let radius = rng.random_range(1..=2);
        box_blur(frame, radius);
        box_blur(frame, radius);
    }
    jitter(frame, rng);
    Ok(())
}

/// The simulated mask a training step sees: `recorded`, or with [`Recipe::misalign`] one of `variants` (masks of
/// the same frame rendered from perturbed kinematics), then dilated or eroded, or blank with [`Recipe::dropout`];
/// with [`Recipe::keep_mask`], `recorded` untouched.
pub fn perturb_mask(
    recorded: &GrayImage,
    variants: &[GrayImage],
    recipe: &Recipe,
    rng: &mut impl Rng,
) -> GrayImage {
    if recipe.keep_mask > 0.0 && rng.random_bool(recipe.keep_mask) {
        return recorded.clone();
    }
    let mut base = if !variants.is_empty() && rng.random_bool(recipe.misalign) {
        variants[rng.random_range(0..variants.len())].clone()
    } else {
        recorded.clone()
    };
    if recipe.morph_px > 0 {
        let r = rng.random_range(-(recipe.morph_px as i32)..=recipe.morph_px as i32);
        if r != 0 {
            base = morph(&base, r.unsigned_abs(), r > 0);
        }
    }
    if rng.random_bool(recipe.dropout) {
        base.pixels_mut().for_each(|p| p.0[0] = 0);
    }
    base
}

/// Dilation (`grow`) or erosion of a 0/255 mask by a square of half-width `radius` (separable min/max).
pub fn morph(mask: &GrayImage, radius: u32, grow: bool) -> GrayImage {
    let (w, h) = mask.dimensions();
    let r = radius as i64;
    let pick = |a: u8, b: u8| if grow { a.max(b) } else { a.min(b) };
    let mut tmp = GrayImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let mut v = mask.get_pixel(x, y).0[0];
            for dx in -r..=r {
                let xx = (i64::from(x) + dx).clamp(0, i64::from(w) - 1) as u32;
                v = pick(v, mask.get_pixel(xx, y).0[0]);
            }
            tmp.put_pixel(x, y, Luma([v]));
        }
    }
    let mut out = GrayImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let mut v = tmp.get_pixel(x, y).0[0];
            for dy in -r..=r {
                let yy = (i64::from(y) + dy).clamp(0, i64::from(h) - 1) as u32;
                v = pick(v, tmp.get_pixel(x, yy).0[0]);
            }
            out.put_pixel(x, y, Luma([v]));
        }
    }
    out
}

fn clamp_u8(v: f64) -> u8 {
    v.round().clamp(0.0, 255.0) as u8
}

/// Brightness ×[0.6, 1.4], contrast ×[0.6, 1.4] about the mean, saturation ×[0.4, 1.5], gamma [0.7, 1.4].
fn jitter(frame: &mut RgbImage, rng: &mut impl Rng) {
    let brightness = rng.random_range(0.6..1.4);
    let contrast = rng.random_range(0.6..1.4);
    let saturation = rng.random_range(0.4..1.5);
    let gamma: f64 = rng.random_range(0.7..1.4);
    let n = f64::from(frame.width()) * f64::from(frame.height());
    let mean = frame
        .pixels()
        .map(|p| p.0.iter().map(|&c| f64::from(c)).sum::<f64>() / 3.0)
        .sum::<f64>()
        / n.max(1.0);
    for p in frame.pixels_mut() {
        let [r, g, b] = p.0.map(f64::from);
        let grey = 0.299 * r + 0.587 * g + 0.114 * b;
        let c = [r, g, b].map(|v| {
            let v = grey + (v - grey) * saturation;
            let v = mean + (v - mean) * contrast;
            let v = (v * brightness / 255.0).clamp(0.0, 1.0).powf(gamma);
            v * 255.0
        });
        *p = Rgb(c.map(clamp_u8));
    }
}

/// A separable box blur of half-width `radius`, edges clamped.
fn box_blur(frame: &mut RgbImage, radius: u32) {
    let (w, h) = frame.dimensions();
    let r = radius as i64;
    let k = (2 * r + 1) as f64;
    let mut tmp = frame.clone();
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0.0f64; 3];
            for dx in -r..=r {
                let xx = (i64::from(x) + dx).clamp(0, i64::from(w) - 1) as u32;
                let p = frame.get_pixel(xx, y).0;
                for c in 0..3 {
                    acc[c] += f64::from(p[c]);
                }
            }
            tmp.put_pixel(x, y, Rgb(acc.map(|v| clamp_u8(v / k))));
        }
    }
    for y in 0..h {
        for x in 0..w {
            let mut acc = [0.0f64; 3];
            for dy in -r..=r {
                let yy = (i64::from(y) + dy).clamp(0, i64::from(h) - 1) as u32;
                let p = tmp.get_pixel(x, yy).0;
                for c in 0..3 {
                    acc[c] += f64::from(p[c]);
                }
            }
            frame.put_pixel(x, y, Rgb(acc.map(|v| clamp_u8(v / k))));
        }
    }
}

/// A light veil: colour near white-grey, opacity a ramp plus two or three broad Gaussian bumps, at most 0.75.
fn veil(frame: &mut RgbImage, rng: &mut impl Rng) {
    let (w, h) = frame.dimensions();
    let (wf, hf) = (f64::from(w), f64::from(h));
    let grey = rng.random_range(170.0..250.0);
    let tint = [0, 1, 2].map(|_| grey + rng.random_range(-12.0..12.0));
    let angle = rng.random_range(0.0..std::f64::consts::TAU);
    let (ca, sa) = (angle.cos(), angle.sin());
    let ramp = rng.random_range(0.0..0.35);
    let bumps: Vec<(f64, f64, f64, f64)> = (0..rng.random_range(2..=3))
        .map(|_| {
            (
                rng.random_range(0.0..wf),
                rng.random_range(0.0..hf),
                rng.random_range(0.2..0.5) * wf.max(hf),
                rng.random_range(0.25..0.6),
            )
        })
        .collect();
    let peak = rng.random_range(0.35..0.75);
    for (x, y, p) in frame.enumerate_pixels_mut() {
        let (xf, yf) = (f64::from(x), f64::from(y));
        let t = ((xf / wf - 0.5) * ca + (yf / hf - 0.5) * sa + 0.5).clamp(0.0, 1.0);
        let mut a = ramp * t;
        for &(cx, cy, s, amp) in &bumps {
            let d2 = (xf - cx).powi(2) + (yf - cy).powi(2);
            a += amp * (-d2 / (2.0 * s * s)).exp();
        }
        let a = a.min(peak);
        for (v, t) in p.0.iter_mut().zip(tint) {
            *v = clamp_u8(f64::from(*v) * (1.0 - a) + t * a);
        }
    }
}

/// Up to two elliptical patches of the frame's own tissue pasted over tool pixels (soft edges).
fn tissue_over_tool(frame: &mut RgbImage, label: &GrayImage, rng: &mut impl Rng) {
    let (w, h) = frame.dimensions();
    let tool: Vec<(u32, u32)> = label
        .enumerate_pixels()
        .filter(|(_, _, p)| p.0[0] >= 128)
        .map(|(x, y, _)| (x, y))
        .collect();
    let tissue: Vec<(u32, u32)> = label
        .enumerate_pixels()
        .filter(|(_, _, p)| p.0[0] < 128)
        .map(|(x, y, _)| (x, y))
        .collect();
    if tool.is_empty() || tissue.is_empty() {
        return;
    }
    let source = frame.clone();
    let scale = f64::from(w.min(h));
    for _ in 0..rng.random_range(1..=2) {
        let (tx, ty) = tool[rng.random_range(0..tool.len())];
        let (sx, sy) = tissue[rng.random_range(0..tissue.len())];
        let (ax, ay) = (
            rng.random_range(0.06..0.18) * scale,
            rng.random_range(0.06..0.18) * scale,
        );
        let rot = rng.random_range(0.0..std::f64::consts::PI);
        let (cr, sr) = (rot.cos(), rot.sin());
        let (x0, x1) = (
            (f64::from(tx) - ax.max(ay)).max(0.0) as u32,
            ((f64::from(tx) + ax.max(ay)) as u32).min(w - 1),
        );
        let (y0, y1) = (
            (f64::from(ty) - ax.max(ay)).max(0.0) as u32,
            ((f64::from(ty) + ax.max(ay)) as u32).min(h - 1),
        );
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (f64::from(x) - f64::from(tx), f64::from(y) - f64::from(ty));
                let (u, v) = (dx * cr + dy * sr, -dx * sr + dy * cr);
                let d = (u / ax).powi(2) + (v / ay).powi(2);
                if d >= 1.0 {
                    continue;
                }
                // Tissue from the same offset around the source point, mirrored at the frame's edges.
                let px = reflect(i64::from(sx) + dx as i64, w);
                let py = reflect(i64::from(sy) + dy as i64, h);
                let a = ((1.0 - d) * 3.0).min(1.0);
                let s = source.get_pixel(px, py).0;
                let p = frame.get_pixel_mut(x, y);
                for (v, t) in p.0.iter_mut().zip(s) {
                    *v = clamp_u8(f64::from(*v) * (1.0 - a) + f64::from(t) * a);
                }
            }
        }
    }
}

fn reflect(v: i64, n: u32) -> u32 {
    let n = i64::from(n);
    let period = 2 * n;
    let m = v.rem_euclid(period.max(1));
    (if m < n { m } else { period - 1 - m }) as u32
}

/// One to three dark, shaded, tool-like bars drawn on tissue pixels (the label says background there).
fn distractors(frame: &mut RgbImage, label: &GrayImage, rng: &mut impl Rng) {
    let (w, h) = frame.dimensions();
    let (wf, hf) = (f64::from(w), f64::from(h));
    for _ in 0..rng.random_range(1..=3) {
        let (cx, cy) = (rng.random_range(0.0..wf), rng.random_range(0.0..hf));
        let angle = rng.random_range(0.0..std::f64::consts::PI);
        let (ca, sa) = (angle.cos(), angle.sin());
        let half_len = rng.random_range(0.15..0.45) * wf;
        let half_w = rng.random_range(0.02..0.05) * wf;
        let tone = rng.random_range(40.0..140.0);
        let warm = rng.random_range(-10.0..10.0);
        for (x, y, p) in frame.enumerate_pixels_mut() {
            if label.get_pixel(x, y).0[0] >= 128 {
                continue;
            }
            let (dx, dy) = (f64::from(x) - cx, f64::from(y) - cy);
            let (u, v) = (dx * ca + dy * sa, -dx * sa + dy * ca);
            if u.abs() > half_len || v.abs() > half_w {
                continue;
            }
            // A cylinder's shading across the bar, a highlight off-centre.
            let t = v / half_w;
            let shade = (1.0 - t * t).sqrt();
            let highlight = (-(t - 0.35).powi(2) / 0.02).exp() * 90.0;
            let base = tone * (0.45 + 0.55 * shade) + highlight;
            let c = [base + warm, base, base - warm];
            *p = Rgb(c.map(clamp_u8));
        }
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;

    fn scene() -> (RgbImage, GrayImage) {
        // Pink tissue, a grey vertical tool at x in [20, 30).
        let label = GrayImage::from_fn(64, 48, |x, _| {
            Luma([if (20..30).contains(&x) { 255 } else { 0 }])
        });
        let frame = RgbImage::from_fn(64, 48, |x, y| {
            if (20..30).contains(&x) {
                Rgb([150, 150, 155])
            } else {
                Rgb([200, (90 + (x + y) % 20) as u8, 100])
            }
        });
        (frame, label)
    }

    #[test]
    fn morphology_grows_and_shrinks_a_square_by_its_radius() {
        // A 10×10 square at (10, 10): dilation by 2 gives 14×14 = 196 pixels, erosion by 2 gives 6×6 = 36.
        let m = GrayImage::from_fn(40, 40, |x, y| {
            Luma([if (10..20).contains(&x) && (10..20).contains(&y) {
                255
            } else {
                0
            }])
        });
        let count = |m: &GrayImage| m.pixels().filter(|p| p.0[0] == 255).count();
        assert_eq!(count(&morph(&m, 2, true)), 196);
        assert_eq!(count(&morph(&m, 2, false)), 36);
        assert_eq!(morph(&m, 0, true), m);
    }

    #[test]
    fn dropout_one_blanks_and_misalign_one_picks_a_variant() {
        let (_, label) = scene();
        let variant = GrayImage::from_pixel(64, 48, Luma([255]));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let blank = Recipe {
            dropout: 1.0,
            ..Recipe::DEFAULT
        };
        assert!(perturb_mask(&label, &[], &blank, &mut rng)
            .pixels()
            .all(|p| p.0[0] == 0));
        let always = Recipe {
            misalign: 1.0,
            morph_px: 0,
            dropout: 0.0,
            ..Recipe::DEFAULT
        };
        assert_eq!(
            perturb_mask(&label, std::slice::from_ref(&variant), &always, &mut rng),
            variant
        );
        let never = Recipe {
            misalign: 0.0,
            ..always
        };
        assert_eq!(perturb_mask(&label, &[variant], &never, &mut rng), label);
    }

    #[test]
    fn keep_mask_keeps_the_recorded_mask_that_share_of_the_time() {
        let (_, label) = scene();
        let variant = GrayImage::from_pixel(64, 48, Luma([255]));
        // Every mask not kept is a blanked variant, so the kept share is the share equal to `label`.
        let lossy = Recipe {
            misalign: 1.0,
            dropout: 1.0,
            ..Recipe::DEFAULT
        };
        let kept = |keep_mask: f64| {
            let r = Recipe { keep_mask, ..lossy };
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let n = 4000;
            let same = (0..n)
                .filter(|_| {
                    perturb_mask(&label, std::slice::from_ref(&variant), &r, &mut rng) == label
                })
                .count();
            same as f64 / n as f64
        };
        assert_eq!(kept(0.0), 0.0);
        assert_eq!(kept(1.0), 1.0);
        // Binomial(4000, 0.3): standard deviation 0.0072, so ±0.03 is over four of them.
        assert!((kept(0.3) - 0.3).abs() < 0.03, "{}", kept(0.3));
        let bad = Recipe {
            keep_mask: 1.5,
            ..Recipe::DEFAULT
        };
        let err = bad.check().unwrap_err().to_string();
        assert!(err.contains("keep_mask = 1.5"), "{err}");
    }

    #[test]
    fn tissue_covers_tool_pixels_and_distractors_stay_off_the_tool() {
        let (frame, label) = scene();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut covered = frame.clone();
        tissue_over_tool(&mut covered, &label, &mut rng);
        // Some tool pixels now carry tissue's red (tissue R = 200, tool R = 150); a patch reaches at most
        // 0.18 · 48 < 9 px from the tool pixel it is centred on, so tissue farther away is untouched.
        let reddened = (20..30)
            .flat_map(|x| (0..48).map(move |y| (x, y)))
            .filter(|&(x, y)| covered.get_pixel(x, y).0[0] > 170)
            .count();
        assert!(reddened > 10, "{reddened} tool pixels covered");
        for (x, y, p) in covered.enumerate_pixels() {
            if !(11..39).contains(&x) {
                assert_eq!(*p, *frame.get_pixel(x, y));
            }
        }
        let mut bars = frame.clone();
        distractors(&mut bars, &label, &mut rng);
        for y in 0..48 {
            for x in 20..30 {
                assert_eq!(bars.get_pixel(x, y), frame.get_pixel(x, y));
            }
        }
        assert_ne!(bars, frame);
    }

    #[test]
    fn corruption_is_seeded_and_the_recipe_is_checked() {
        let (frame, label) = scene();
        let run = |seed| {
            let mut f = frame.clone();
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            corrupt_frame(&mut f, &label, &Recipe::DEFAULT, &mut rng).unwrap();
            f
        };
        assert_eq!(run(7), run(7));
        assert_ne!(run(7), run(8));
        assert_ne!(run(7), frame);
        let bad = Recipe {
            dropout: 1.5,
            ..Recipe::DEFAULT
        };
        assert!(bad.check().unwrap_err().to_string().contains("dropout"));
        let mut f = frame.clone();
        let small = GrayImage::new(8, 8);
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert!(corrupt_frame(&mut f, &small, &Recipe::DEFAULT, &mut rng).is_err());
    }

    #[test]
    fn corruptions_turn_off_by_name() {
        let c = Corruptions::without("veil").unwrap();
        assert_eq!(
            c,
            Corruptions {
                veil: false,
                ..Corruptions::ALL
            }
        );
        assert_eq!(c.off(), ["veil"]);
        assert!(Corruptions::ALL.off().is_empty());
        let two = Corruptions::without("blur, tissue").unwrap();
        assert_eq!(two.off(), ["tissue", "blur"]);
        let e = Corruptions::without("veil,smoke").unwrap_err().to_string();
        assert!(
            e.contains("\"smoke\"") && e.contains("tissue, distractors, veil, blur"),
            "{e}"
        );
        let e = Corruptions::without("veil,veil").unwrap_err().to_string();
        assert!(e.contains("twice"), "{e}");
    }

    #[test]
    fn a_corruption_turned_off_is_skipped_and_its_draw_kept() {
        // With every corruption on each hard sample but all four off, the frame gets the photometric jitter that
        // follows the four draws, and nothing else.
        let (frame, label) = scene();
        let none = Recipe {
            corruption_p: 1.0,
            corruptions: Corruptions {
                tissue: false,
                distractors: false,
                veil: false,
                blur: false,
            },
            ..Recipe::DEFAULT
        };
        let mut f = frame.clone();
        corrupt_frame(&mut f, &label, &none, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
        let mut expected = frame.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..4 {
            assert!(rng.random_bool(1.0));
        }
        jitter(&mut expected, &mut rng);
        assert_eq!(f, expected);
        // Only the veil off: neither the full recipe's frame nor the jitter-only one.
        let no_veil = Recipe {
            corruptions: Corruptions::without("veil").unwrap(),
            ..none
        };
        let mut g = frame.clone();
        corrupt_frame(&mut g, &label, &no_veil, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
        let mut all = frame.clone();
        let full = Recipe {
            corruptions: Corruptions::ALL,
            ..none
        };
        corrupt_frame(&mut all, &label, &full, &mut ChaCha8Rng::seed_from_u64(5)).unwrap();
        assert_ne!(g, all);
        assert_ne!(g, f);
    }

    #[test]
    fn the_veil_is_smooth() {
        // Neighbouring pixels of a flat frame differ by at most a few levels after the veil (no fractal detail).
        let mut f = RgbImage::from_pixel(160, 128, Rgb([100, 60, 60]));
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        veil(&mut f, &mut rng);
        for y in 0..128 {
            for x in 1..160 {
                let (a, b) = (f.get_pixel(x, y).0[0], f.get_pixel(x - 1, y).0[0]);
                assert!(a.abs_diff(b) <= 6, "({x}, {y}): {a} vs {b}");
            }
        }
    }
}
