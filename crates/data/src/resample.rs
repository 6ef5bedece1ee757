//! Separable resampling of 8-bit images, bit for bit the result of `image::imageops::resize` (image 0.25) with
//! the `Triangle` and `CatmullRom` filters, several times faster.
//!
//! The experiment resizes every test frame to the networks' input and every network output back to the frame,
//! per method and per condition, and `image`'s generic per-pixel path (a `Pixel` trait call and a filter
//! evaluation for every tap of every pixel, a libm `roundf` for every channel) was the largest single cost of its
//! test phases. This module keeps `image`'s arithmetic exactly (the same tap weights, computed the same way; the
//! same f32 products summed in the same order; the same clamp and round-half-away-from-zero), so every score
//! stays what it was, and changes only the loops: tap weights computed once per output column or row, the
//! vertical pass vectorised over whole rows, no trait dispatch, and the source read in place through a crop
//! rectangle instead of a copied sub-image.

use image::{GrayImage, ImageBuffer, Pixel, RgbImage};

/// The resampling filters (those of `image::imageops::FilterType` that kinseg uses).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Filter {
    /// Linear (`FilterType::Triangle`), support 1.
    Triangle,
    /// Catmull–Rom cubic (`FilterType::CatmullRom`), support 2.
    CatmullRom,
}

impl Filter {
    fn support(self) -> f32 {
        match self {
            Self::Triangle => 1.0,
            Self::CatmullRom => 2.0,
        }
    }

    fn kernel(self, x: f32) -> f32 {
        match self {
            Self::Triangle => {
                if x.abs() < 1.0 {
                    1.0 - x.abs()
                } else {
                    0.0
                }
            }
            Self::CatmullRom => bc_cubic_spline(x, 0.0, 0.5),
        }
    }
}

/// Mitchell–Netravali's cubic, written as `image` writes it (the same operations in the same order).
fn bc_cubic_spline(x: f32, b: f32, c: f32) -> f32 {
    let a = x.abs();
    let k = if a < 1.0 {
        (12.0 - 9.0 * b - 6.0 * c) * a.powi(3)
            + (-18.0 + 12.0 * b + 6.0 * c) * a.powi(2)
            + (6.0 - 2.0 * b)
    } else if a < 2.0 {
        (-b - 6.0 * c) * a.powi(3)
            + (6.0 * b + 30.0 * c) * a.powi(2)
            + (-12.0 * b - 48.0 * c) * a
            + (8.0 * b + 24.0 * c)
    } else {
        0.0
    };
    k / 6.0
}

/// The taps of a 1-D resampling from `len` to `new_len` samples: output `o` reads the inputs
/// `first[o] .. first[o] + count[o]` with the weights `weights[offset[o] ..]`.
struct Taps {
    first: Vec<usize>,
    count: Vec<usize>,
    offset: Vec<usize>,
    weights: Vec<f32>,
}

impl Taps {
    /// `image`'s tap rule: centre `(o + 0.5)·ratio`, support scaled by the ratio when shrinking, weights
    /// normalised by their sum.
    fn new(len: u32, new_len: u32, filter: Filter) -> Self {
        let ratio = len as f32 / new_len as f32;
        let sratio = if ratio < 1.0 { 1.0 } else { ratio };
        let src_support = filter.support() * sratio;
        let n = new_len as usize;
        let mut taps = Self {
            first: Vec::with_capacity(n),
            count: Vec::with_capacity(n),
            offset: Vec::with_capacity(n),
            weights: Vec::new(),
        };
        for out in 0..new_len {
            let input = (out as f32 + 0.5) * ratio;
            let left = ((input - src_support).floor() as i64).clamp(0, i64::from(len) - 1);
            let right = ((input + src_support).ceil() as i64).clamp(left + 1, i64::from(len));
            let input = input - 0.5;
            let at = taps.weights.len();
            let mut sum = 0.0;
            for i in left..right {
                let w = filter.kernel((i as f32 - input) / sratio);
                taps.weights.push(w);
                sum += w;
            }
            for w in &mut taps.weights[at..] {
                *w /= sum;
            }
            taps.first.push(left as usize);
            taps.count.push((right - left) as usize);
            taps.offset.push(at);
        }
        taps
    }

    fn of(&self, o: usize) -> (usize, &[f32]) {
        let at = self.offset[o];
        (self.first[o], &self.weights[at..at + self.count[o]])
    }
}

/// `image`'s conversion of a sum to 8 bits: clamp to [0, 255], round half away from zero. Equal to
/// `t.round().clamp(0.0, 255.0) as u8` for every f32 (NaN gives 0, as `as u8` does), without libm's `roundf`
/// (not inlined on x86-64's baseline, and the largest cost of the synthetic frames' last step).
#[inline]
pub fn round_to_u8(t: f32) -> u8 {
    // `image`'s clamp: `if t < min { min } else if t > max { max } else { t }`, which is `f32::clamp` (NaN stays).
    let t = t.clamp(0.0, 255.0);
    // For t in [0, 255], the integer part and the fraction are exact, so this is `t.round()` without a libm call.
    let whole = t as u32;
    let frac = t - whole as f32;
    (whole + u32::from(frac >= 0.5)) as u8
}

/// Resamples the `C`-channel rectangle `(x0, y0, w, h)` of `src` (rows of `stride` pixels) to `out_w × out_h`:
/// vertically into f32 rows first, then horizontally into bytes, as `image` does.
#[allow(clippy::too_many_arguments)]
fn resample<const C: usize>(
    src: &[u8],
    stride: usize,
    (x0, y0, w, h): (u32, u32, u32, u32),
    out_w: u32,
    out_h: u32,
    filter: Filter,
    out: &mut [u8],
) {
    let (x0, y0, wu) = (x0 as usize, y0 as usize, w as usize);
    let row_len = wu * C;
    let vertical = Taps::new(h, out_h, filter);
    let horizontal = Taps::new(w, out_w, filter);
    let mut acc = vec![0.0f32; row_len];
    let vertical_row = |oy: usize, acc: &mut [f32]| {
        let (first, ws) = vertical.of(oy);
        acc.fill(0.0);
        for (i, &wt) in ws.iter().enumerate() {
            let start = ((y0 + first + i) * stride + x0) * C;
            let row = &src[start..start + row_len];
            for (a, &v) in acc.iter_mut().zip(row) {
                *a += f32::from(v) * wt;
            }
        }
    };
    if C == 1 {
        // One channel (network outputs going back to the frame): the vertical pass's rows are stored
        // transposed, so that the horizontal pass runs down whole columns, vectorised like the vertical one.
        // Every output is still `0 + Σ_i tmp·w_i` over the same taps in the same order.
        let oh = out_h as usize;
        let mut columns = vec![0.0f32; wu * oh];
        for oy in 0..oh {
            vertical_row(oy, &mut acc);
            for (x, &a) in acc.iter().enumerate() {
                columns[x * oh + oy] = a;
            }
        }
        let ow = out_w as usize;
        let mut col = vec![0.0f32; oh];
        let mut bytes = vec![0u8; oh];
        for ox in 0..ow {
            let (first, ws) = horizontal.of(ox);
            col.fill(0.0);
            for (i, &wt) in ws.iter().enumerate() {
                let from = &columns[(first + i) * oh..(first + i + 1) * oh];
                for (t, &v) in col.iter_mut().zip(from) {
                    *t += v * wt;
                }
            }
            for (b, &t) in bytes.iter_mut().zip(&col) {
                *b = round_to_u8(t);
            }
            for (y, &b) in bytes.iter().enumerate() {
                out[y * ow + ox] = b;
            }
        }
        return;
    }
    let out_row = out_w as usize * C;
    for (oy, dst) in out.chunks_exact_mut(out_row).enumerate() {
        vertical_row(oy, &mut acc);
        for (ox, px) in dst.chunks_exact_mut(C).enumerate() {
            let (first, ws) = horizontal.of(ox);
            let mut t = [0.0f32; C];
            for (i, &wt) in ws.iter().enumerate() {
                let p = &acc[(first + i) * C..(first + i) * C + C];
                for c in 0..C {
                    t[c] += p[c] * wt;
                }
            }
            for c in 0..C {
                px[c] = round_to_u8(t[c]);
            }
        }
    }
}

fn resize_rect<P: Pixel<Subpixel = u8>, const C: usize>(
    src: &ImageBuffer<P, Vec<u8>>,
    rect: (u32, u32, u32, u32),
    out_w: u32,
    out_h: u32,
    filter: Filter,
) -> ImageBuffer<P, Vec<u8>> {
    let (x0, y0, w, h) = rect;
    assert!(
        x0.checked_add(w).is_some_and(|r| r <= src.width())
            && y0.checked_add(h).is_some_and(|b| b <= src.height()),
        "resample: the rectangle {w}×{h} at ({x0}, {y0}) does not fit a {}×{} image",
        src.width(),
        src.height()
    );
    let mut out = ImageBuffer::new(out_w, out_h);
    if w == 0 || h == 0 || out_w == 0 || out_h == 0 {
        return out;
    }
    let stride = src.width() as usize;
    let raw: &[u8] = src.as_raw();
    if (w, h) == (out_w, out_h) {
        // `image` copies when the size does not change.
        let row = w as usize * C;
        for (y, dst) in out.chunks_exact_mut(row).enumerate() {
            let start = ((y0 as usize + y) * stride + x0 as usize) * C;
            dst.copy_from_slice(&raw[start..start + row]);
        }
        return out;
    }
    resample::<C>(raw, stride, rect, out_w, out_h, filter, &mut out);
    out
}

/// `image::imageops::resize(&crop_imm(src, x, y, w, h).to_image(), out_w, out_h, filter)`, bit for bit, without
/// copying the crop. Panics if the rectangle `(x, y, w, h)` does not fit `src` (callers check crops first).
pub fn resize_rgb(
    src: &RgbImage,
    rect: (u32, u32, u32, u32),
    out_w: u32,
    out_h: u32,
    filter: Filter,
) -> RgbImage {
    resize_rect::<_, 3>(src, rect, out_w, out_h, filter)
}

/// `image::imageops::resize(src, out_w, out_h, filter)` of a grey image, bit for bit.
pub fn resize_gray(src: &GrayImage, out_w: u32, out_h: u32, filter: Filter) -> GrayImage {
    resize_rect::<_, 1>(src, (0, 0, src.width(), src.height()), out_w, out_h, filter)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::imageops::{self, FilterType};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn image_filter(f: Filter) -> FilterType {
        match f {
            Filter::Triangle => FilterType::Triangle,
            Filter::CatmullRom => FilterType::CatmullRom,
        }
    }

    /// Smooth content with sharp edges and saturated pixels, so that the cubic overshoots and clamps.
    fn test_rgb(w: u32, h: u32, seed: u64) -> RgbImage {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        RgbImage::from_fn(w, h, |x, y| {
            let edge = if (x / 7 + y / 5) % 2 == 0 { 255 } else { 0 };
            let noise = rng.random::<u8>();
            image::Rgb([edge, noise, ((x * 3 + y * 11) % 256) as u8])
        })
    }

    #[test]
    fn rgb_resizes_match_image_bit_for_bit() {
        // Down and up, both filters, whole frames and crops (the dVRK crop of a 720×576 frame among them).
        // (frame size, crop rectangle, output size)
        type Case = ((u32, u32), (u32, u32, u32, u32), (u32, u32));
        let cases: [Case; 6] = [
            ((720, 576), (0, 0, 720, 576), (160, 128)),
            ((720, 576), (36, 29, 648, 518), (320, 256)),
            ((97, 61), (3, 2, 90, 57), (41, 200)),
            ((40, 30), (0, 0, 40, 30), (133, 77)),
            ((50, 50), (0, 0, 50, 50), (50, 17)),
            ((33, 20), (1, 1, 31, 18), (31, 18)),
        ];
        for (k, ((fw, fh), (x, y, w, h), (ow, oh))) in cases.into_iter().enumerate() {
            let src = test_rgb(fw, fh, k as u64);
            let cropped = imageops::crop_imm(&src, x, y, w, h).to_image();
            for f in [Filter::Triangle, Filter::CatmullRom] {
                let want = imageops::resize(&cropped, ow, oh, image_filter(f));
                let got = resize_rgb(&src, (x, y, w, h), ow, oh, f);
                assert_eq!(got.dimensions(), want.dimensions());
                let diff = got.iter().zip(want.iter()).filter(|(a, b)| a != b).count();
                assert_eq!(
                    diff, 0,
                    "case {k}, {f:?}: {diff} bytes differ from image's resize"
                );
            }
        }
    }

    #[test]
    fn gray_resizes_match_image_bit_for_bit() {
        // A network output at 160×128 back to a 720×576 frame, and to a dVRK crop, and a shrink.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let small = GrayImage::from_fn(160, 128, |x, _| {
            image::Luma([if x < 60 {
                0
            } else if x < 70 {
                rng.random::<u8>()
            } else {
                255
            }])
        });
        for (ow, oh) in [(720, 576), (648, 518), (61, 33), (160, 300)] {
            for f in [Filter::Triangle, Filter::CatmullRom] {
                let want = imageops::resize(&small, ow, oh, image_filter(f));
                let got = resize_gray(&small, ow, oh, f);
                assert_eq!(got.as_raw(), want.as_raw(), "{ow}×{oh} {f:?}");
            }
        }
    }

    #[test]
    fn rounding_is_half_away_from_zero_with_clamping() {
        for (t, want) in [
            (-3.0, 0),
            (0.0, 0),
            (0.49999997, 0),
            (0.5, 1),
            (2.5, 3),
            (254.5, 255),
            (254.49998, 254),
            (255.0, 255),
            (300.0, 255),
        ] {
            assert_eq!(round_to_u8(t), want, "{t}");
            let by_round = t.clamp(0.0f32, 255.0).round() as u8;
            assert_eq!(round_to_u8(t), by_round, "{t}");
        }
    }

    #[test]
    fn round_to_u8_is_round_then_clamp_for_every_kind_of_value() {
        // The synthetic frames' last step wrote `v.round().clamp(0.0, 255.0) as u8`: the same for every f32.
        let mut values = vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            -0.0,
            f32::MIN_POSITIVE,
        ];
        // Every half step in [-2, 258] and its two neighbours, and a dense sweep.
        for k in -4..=516 {
            let h = k as f32 * 0.5;
            values.extend([
                h,
                f32::from_bits(h.to_bits() + 1),
                f32::from_bits(h.to_bits().wrapping_sub(1)),
            ]);
        }
        values.extend((0..100_000).map(|i| -10.0 + i as f32 * 0.00277));
        for t in values {
            assert_eq!(round_to_u8(t), t.round().clamp(0.0, 255.0) as u8, "{t:e}");
        }
    }

    #[test]
    fn the_same_size_is_a_copy_of_the_rectangle() {
        let src = test_rgb(20, 10, 3);
        let got = resize_rgb(&src, (2, 3, 5, 4), 5, 4, Filter::CatmullRom);
        assert_eq!(got, imageops::crop_imm(&src, 2, 3, 5, 4).to_image());
    }
}
