//! What the rendered silhouettes are fitted to: one soft mask per frame (ground truth, a green-screen take, or a
//! network's probability map), at the calibration's working resolution, with the region of the image that counts.

use image::{imageops, GrayImage};

use crate::error::{CalibrationError, Result};

/// A rectangle of a frame as (x, y, width, height), px.
pub type PixelRect = (u32, u32, u32, u32);

/// A pixel rectangle `[x0, x1) × [y0, y1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Region {
    /// Left edge (inclusive).
    pub x0: usize,
    /// Top edge (inclusive).
    pub y0: usize,
    /// Right edge (exclusive).
    pub x1: usize,
    /// Bottom edge (exclusive).
    pub y1: usize,
}

impl Region {
    /// The whole `width × height` image.
    pub fn full(width: usize, height: usize) -> Self {
        Self {
            x0: 0,
            y0: 0,
            x1: width,
            y1: height,
        }
    }

    /// The region `(x, y, width, height)` of a `from` image (width, height) in an image of size `to`: edges scaled
    /// and rounded outward-in (a pixel counts when its centre lies inside the scaled rectangle).
    pub fn scaled(rect: PixelRect, from: (u32, u32), to: (u32, u32)) -> Self {
        let sx = f64::from(to.0) / f64::from(from.0.max(1));
        let sy = f64::from(to.1) / f64::from(from.1.max(1));
        let edge = |v: u32, s: f64, max: u32| {
            ((f64::from(v) * s).round().max(0.0) as usize).min(max as usize)
        };
        Self {
            x0: edge(rect.0, sx, to.0),
            y0: edge(rect.1, sy, to.1),
            x1: edge(rect.0 + rect.2, sx, to.0),
            y1: edge(rect.1 + rect.3, sy, to.1),
        }
    }

    /// Number of pixels.
    pub fn area(&self) -> usize {
        self.x1.saturating_sub(self.x0) * self.y1.saturating_sub(self.y0)
    }
}

/// The target masks of one video at the working resolution: soft values 0 … 255 (255 = tool) per frame.
#[derive(Debug, Clone)]
pub struct Target {
    /// Working width (px).
    pub width: usize,
    /// Working height (px).
    pub height: usize,
    /// One mask per frame, row-major `width × height`.
    pub masks: Vec<Vec<u8>>,
    /// The pixels that count (outside: neither rendered nor target pixels are scored), e.g. the crop a network
    /// predicted inside.
    pub region: Region,
}

impl Target {
    /// The target from full-resolution masks (any 8-bit values: binary ground truth or probabilities), resized to
    /// `width × height` by area averaging (soft edges), scored inside `region` (of the working image).
    pub fn from_images(
        images: &[GrayImage],
        width: u32,
        height: u32,
        region: Region,
    ) -> Result<Self> {
        let Some(first) = images.first() else {
            return Err(CalibrationError::Invalid(
                "a calibration target needs at least one frame".into(),
            ));
        };
        let size = first.dimensions();
        if let Some(i) = images.iter().position(|m| m.dimensions() != size) {
            return Err(CalibrationError::Invalid(format!(
                "target frame {} is {}×{}, frame 1 is {}×{}",
                i + 1,
                images[i].width(),
                images[i].height(),
                size.0,
                size.1
            )));
        }
        if region.x1 > width as usize || region.y1 > height as usize || region.area() == 0 {
            return Err(CalibrationError::Invalid(format!(
                "target region {region:?} is empty or outside the {width}×{height} working image"
            )));
        }
        let masks = images
            .iter()
            .map(|m| {
                if m.dimensions() == (width, height) {
                    m.as_raw().clone()
                } else {
                    imageops::resize(m, width, height, imageops::FilterType::Triangle).into_raw()
                }
            })
            .collect();
        Ok(Self {
            width: width as usize,
            height: height as usize,
            masks,
            region,
        })
    }

    /// Number of frames.
    pub fn num_frames(&self) -> usize {
        self.masks.len()
    }

    /// The target's tool area inside the region per frame (px, soft values summed / 255).
    pub fn tool_area_px(&self) -> Vec<f64> {
        self.masks
            .iter()
            .map(|m| region_sum(m, self.width, self.region))
            .collect()
    }

    /// The same target blurred by a Gaussian of `sigma_px` (working pixels, > 0): the coarse levels of the fit,
    /// whose wider edges let misaligned silhouettes feel the target from further away.
    pub fn blurred(&self, sigma_px: f64) -> Self {
        let kernel = gaussian_kernel(sigma_px);
        Self {
            width: self.width,
            height: self.height,
            masks: self
                .masks
                .iter()
                .map(|m| blur(m, self.width, self.region, &kernel))
                .collect(),
            region: self.region,
        }
    }
}

/// Sum of `mask / 255` inside `region`.
pub(crate) fn region_sum(mask: &[u8], width: usize, region: Region) -> f64 {
    let mut s = 0u64;
    for y in region.y0..region.y1 {
        let row = &mask[y * width + region.x0..y * width + region.x1];
        s += row.iter().map(|&v| u64::from(v)).sum::<u64>();
    }
    s as f64 / 255.0
}

/// A normalised Gaussian of standard deviation `sigma` cut at 3 σ.
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let r = (3.0 * sigma).ceil() as i64;
    let mut k: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let s: f64 = k.iter().sum();
    k.iter_mut().for_each(|v| *v /= s);
    k.into_iter().map(|v| v as f32).collect()
}

/// Separable blur of the `region` of a `width`-wide mask, clamped at the region's edges (pixels outside it are
/// never read, so what lies outside cannot leak in), rounded back to 8 bits; outside the region the mask is kept.
fn blur(mask: &[u8], width: usize, region: Region, kernel: &[f32]) -> Vec<u8> {
    let r = (kernel.len() / 2) as i64;
    let Region { x0, y0, x1, y1 } = region;
    let (rw, rh) = (x1 - x0, y1 - y0);
    let clamp = |v: i64, lo: usize, hi: usize| v.clamp(lo as i64, hi as i64 - 1) as usize;
    let mut tmp = vec![0f32; rw * rh];
    for y in y0..y1 {
        let row = &mask[y * width..(y + 1) * width];
        for x in x0..x1 {
            let mut acc = 0f32;
            for (k, w) in kernel.iter().enumerate() {
                acc += w * f32::from(row[clamp(x as i64 + k as i64 - r, x0, x1)]);
            }
            tmp[(y - y0) * rw + (x - x0)] = acc;
        }
    }
    let mut out = mask.to_vec();
    for y in y0..y1 {
        for x in x0..x1 {
            let mut acc = 0f32;
            for (k, w) in kernel.iter().enumerate() {
                let yy = clamp(y as i64 + k as i64 - r, y0, y1) - y0;
                acc += w * tmp[yy * rw + (x - x0)];
            }
            out[y * width + x] = acc.round().clamp(0.0, 255.0) as u8;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blur_keeps_mass_and_symmetry() {
        // A centred 9×9 square of 255 in 41×41: blurring keeps its sum (no mass reaches the edges at σ = 2,
        // up to rounding each pixel to 8 bits) and its four-fold symmetry.
        let (w, h) = (41usize, 41usize);
        let mut m = vec![0u8; w * h];
        for y in 16..25 {
            for x in 16..25 {
                m[y * w + x] = 255;
            }
        }
        let b = blur(&m, w, Region::full(w, h), &gaussian_kernel(2.0));
        let before: f64 = m.iter().map(|&v| f64::from(v)).sum();
        let after: f64 = b.iter().map(|&v| f64::from(v)).sum();
        assert!(
            (after - before).abs() < 0.5 * (w * h) as f64,
            "{before} vs {after}"
        );
        for y in 0..h {
            for x in 0..w {
                assert_eq!(b[y * w + x], b[y * w + (w - 1 - x)]);
                assert_eq!(b[y * w + x], b[(h - 1 - y) * w + x]);
            }
        }
        // The square's first column (x = 16) at its middle row, by hand: the discrete kernel is
        // g(k) = e^(−k²/8) / Σ_{|j|≤6} e^(−j²/8) (Σ = 5.0133); across, Σ_{k=0}^{8} g(k) = 0.5 + g(0)/2 = 0.59973; along
        // the column, Σ_{|k|≤4} g(k) = 1 − 2 (e^(−25/8) + e^(−36/8)) / 5.0133 = 0.97805; 255 · 0.59973 · 0.97805 = 149.6.
        assert_eq!(b[20 * w + 16], 150);
    }

    #[test]
    fn blurring_never_reads_outside_the_region() {
        // Garbage outside a region changes nothing inside it.
        let (w, h) = (30usize, 20usize);
        let region = Region {
            x0: 5,
            y0: 4,
            x1: 25,
            y1: 16,
        };
        let mut a = vec![0u8; w * h];
        for y in 6..10 {
            for x in 8..20 {
                a[y * w + x] = 255;
            }
        }
        let mut b = a.clone();
        for y in 0..h {
            for x in 0..w {
                if !(5..25).contains(&x) || !(4..16).contains(&y) {
                    b[y * w + x] = 200;
                }
            }
        }
        let k = gaussian_kernel(3.0);
        let (ba, bb) = (blur(&a, w, region, &k), blur(&b, w, region, &k));
        for y in 4..16 {
            assert_eq!(ba[y * w + 5..y * w + 25], bb[y * w + 5..y * w + 25]);
        }
    }

    #[test]
    fn scaled_region_of_the_dvrk_crop() {
        // 720×576 with the dVRK crop (36, 29, 648, 518) at 320×256: 36·4/9 = 16, 29·4/9 = 12.9 → 13,
        // (36 + 648)·4/9 = 304, (29 + 518)·4/9 = 243.1 → 243.
        let r = Region::scaled((36, 29, 648, 518), (720, 576), (320, 256));
        assert_eq!(
            r,
            Region {
                x0: 16,
                y0: 13,
                x1: 304,
                y1: 243
            }
        );
    }
}
