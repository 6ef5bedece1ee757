//! Synthetic surgical smoke: fractional Brownian motion noise (nullprogram.com, 2007-11-20; as used by Du et al.
//! 2018 and the paper) blended over a frame. SPEC §4:
//!
//! ```text
//! m = max(H, W); noise = 0; w = m; i = 0
//! while w > 3 { i += 1; d = cubic-upsample(gaussian(w×w), factor 2^(i−1)); noise += i·d[0..m, 0..m]; w −= ceil(w/2 − 1) }
//! crop to H×W, normalise to [0, 1]
//! ```
//! Blend: `I' = clamp(I·(1 − a·S) + a·S)` per channel, images in [0, 1], `a` = 0.5 by default.
//!
//! **Cubic upsampling chosen here:** separable Keys cubic convolution with a = −0.5 (Catmull–Rom), half-pixel
//! centres (output pixel `o` samples input coordinate `(o + 0.5)/f − 0.5`), edges clamped. Only the H×W region
//! that survives the crop is computed. Gaussian samples: Box–Muller on a ChaCha8 stream seeded by the caller.

use image::RgbImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::DataError;

/// Default smoke intensity `a`.
pub const DEFAULT_ALPHA: f64 = 0.5;

fn keys_weights(t: f64) -> [f64; 4] {
    // Keys (1981) cubic convolution, a = −0.5, for the samples at offsets −1, 0, 1, 2 from floor(x).
    const A: f64 = -0.5;
    let w = |x: f64| {
        let x = x.abs();
        if x <= 1.0 {
            (A + 2.0) * x * x * x - (A + 3.0) * x * x + 1.0
        } else if x < 2.0 {
            A * x * x * x - 5.0 * A * x * x + 8.0 * A * x - 4.0 * A
        } else {
            0.0
        }
    };
    [w(t + 1.0), w(t), w(1.0 - t), w(2.0 - t)]
}

/// Precomputed taps of a 1-D cubic upsampling of `n` samples by `factor`, for output positions `0..out_len`.
fn taps(n: usize, factor: usize, out_len: usize) -> Vec<([usize; 4], [f64; 4])> {
    let last = n as isize - 1;
    (0..out_len)
        .map(|o| {
            let x = (o as f64 + 0.5) / factor as f64 - 0.5;
            let x0 = x.floor();
            let t = x - x0;
            let i0 = x0 as isize;
            let idx = [i0 - 1, i0, i0 + 1, i0 + 2].map(|i| i.clamp(0, last) as usize);
            (idx, keys_weights(t))
        })
        .collect()
}

/// Cubic upsampling (Keys, a = −0.5, half-pixel centres, clamped edges) of the `n × n` grid `src` (row-major) by
/// `factor`, keeping the top-left `out_h × out_w` of the result, into `out`; `rows` is scratch. Separable:
/// columns of every input row first, then rows.
pub fn cubic_upsample_into(
    src: &[f64],
    n: usize,
    factor: usize,
    out_h: usize,
    out_w: usize,
    rows: &mut Vec<f64>,
    out: &mut Vec<f64>,
) {
    let tx = taps(n, factor, out_w);
    let ty = taps(n, factor, out_h);
    rows.clear();
    rows.resize(n * out_w, 0.0);
    for r in 0..n {
        let line = &src[r * n..(r + 1) * n];
        for (c, (idx, wt)) in tx.iter().enumerate() {
            rows[r * out_w + c] = wt[0] * line[idx[0]]
                + wt[1] * line[idx[1]]
                + wt[2] * line[idx[2]]
                + wt[3] * line[idx[3]];
        }
    }
    out.clear();
    out.resize(out_h * out_w, 0.0);
    for (y, (idx, wt)) in ty.iter().enumerate() {
        let o = &mut out[y * out_w..(y + 1) * out_w];
        let r = |k: usize| &rows[idx[k] * out_w..(idx[k] + 1) * out_w];
        let (r0, r1, r2, r3) = (r(0), r(1), r(2), r(3));
        for c in 0..out_w {
            o[c] = wt[0] * r0[c] + wt[1] * r1[c] + wt[2] * r2[c] + wt[3] * r3[c];
        }
    }
}

/// The fBm field of SPEC §4 for an image of `height × width`, normalised to [0, 1], row-major.
pub fn fbm_noise(height: usize, width: usize, seed: u64) -> Vec<f32> {
    let m = height.max(width);
    let mut noise = vec![0f64; height * width];
    if m == 0 {
        return Vec::new();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut w = m;
    let mut i = 0u32;
    let mut grid = Vec::new();
    let mut rows = Vec::new();
    let mut up = Vec::new();
    while w > 3 {
        i += 1;
        let factor = 1usize << (i - 1);
        grid.clear();
        grid.extend((0..w * w).map(|_| gaussian(&mut rng)));
        cubic_upsample_into(&grid, w, factor, height, width, &mut rows, &mut up);
        let weight = f64::from(i);
        for (n, u) in noise.iter_mut().zip(&up) {
            *n += weight * u;
        }
        // w −= ceil(w/2 − 1), in integers: ceil(w/2) − 1.
        w -= w.div_ceil(2) - 1;
    }
    let (lo, hi) = noise
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let span = hi - lo;
    noise
        .iter()
        .map(|&v| {
            if span > 0.0 {
                ((v - lo) / span) as f32
            } else {
                0.0
            }
        })
        .collect()
}

/// One standard normal sample (Box–Muller, the cosine branch).
pub(crate) fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Blends smoke `s` (row-major, [0, 1], same size) into `frame` in place with intensity `alpha`.
pub fn blend_smoke(frame: &mut RgbImage, s: &[f32], alpha: f64) -> Result<(), DataError> {
    let (w, h) = frame.dimensions();
    if s.len() != (w as usize) * (h as usize) {
        return Err(DataError::Invalid(format!(
            "smoke field has {} values for a {w}×{h} frame",
            s.len()
        )));
    }
    if !(0.0..=1.0).contains(&alpha) {
        return Err(DataError::Invalid(format!(
            "smoke alpha {alpha}: expected a value in [0, 1]"
        )));
    }
    let a = alpha as f32;
    for (px, &sv) in frame.pixels_mut().zip(s) {
        let as_ = a * sv;
        for c in px.0.iter_mut() {
            let v = f32::from(*c) / 255.0;
            let out = (v * (1.0 - as_) + as_).clamp(0.0, 1.0);
            *c = (out * 255.0).round() as u8;
        }
    }
    Ok(())
}

/// A per-frame seed from a run seed and the frame's name (FNV-1a of the name, mixed by SplitMix64): the same
/// frame gets the same smoke whatever order, shard or subset it is processed in.
pub fn frame_seed(seed: u64, name: &str) -> u64 {
    splitmix64(seed ^ crate::hash::fnv1a(crate::hash::FNV_OFFSET, name.as_bytes()))
}

/// SplitMix64's output step: a well-mixed 64-bit value from any input (the crate's one seed mixer).
pub(crate) fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Adds seeded smoke to a frame: the fBm field for its size, blended with `alpha`.
pub fn add_smoke(frame: &mut RgbImage, seed: u64, alpha: f64) -> Result<(), DataError> {
    let (w, h) = frame.dimensions();
    let s = fbm_noise(h as usize, w as usize, seed);
    blend_smoke(frame, &s, alpha)
}
