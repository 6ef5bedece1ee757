//! A direct (im2col-free) forward convolution for stride-1 layers with few output channels, on x86-64 CPUs
//! with AVX2 and FMA, giving the same bits as the im2col + GEMM path.
//!
//! The GEMM of [`super::kernels::conv_forward`] computes every output element as one chain of fused
//! multiply-adds over the patch index `k = (ci·kh + ky)·kw + kx` in increasing order, starting from +0, when
//! the patch has at most [`MAX_KDIM`] elements (one block of the `gemm` crate's k-blocking, whose blocks are
//! never shorter). This kernel computes the same chain for each element, reading the input through a
//! zero-padded copy instead of writing the patches out: nine times less memory traffic for a 3×3
//! convolution, which is what a layer with few output channels is bound by. The tests compare it with the
//! GEMM path bit for bit.

use rayon::prelude::*;

use super::kernels::ConvGeom;
use crate::ops::Scratch;

/// The longest patch (`cin·k·k`) the direct kernel takes: one block of the GEMM's k-loop.
pub(crate) const MAX_KDIM: usize = 512;

/// The most output channels a layer may have for the direct kernel (more, and the GEMM's reuse of each
/// patch across channels wins).
pub(crate) const MAX_COUT: usize = 16;

/// Output channels per register tile.
const CO: usize = 4;

/// Whether [`conv_forward_direct`] computes this geometry, on this CPU: stride 1; at least 3 and at most
/// [`MAX_KDIM`] patch elements; a multiple of [`CO`] output channels, at most [`MAX_COUT`]; output rows of
/// at least 2 pixels (and a non-empty input); not a 1×1 convolution without padding (a plain matrix product, no im2col to save).
/// Outside these, the GEMM takes other paths for some chunks (its vector-times-matrix
/// kernels for a single pixel or channel, its outer-product kernel for patches of 1 or 2, k-blocks for
/// longer patches), whose sums are ordered differently.
pub(crate) fn takes(g: &ConvGeom) -> bool {
    let kdim = g.cin * g.k * g.k;
    g.stride == 1
        && !(g.k == 1 && g.pad == 0)
        && (3..=MAX_KDIM).contains(&kdim)
        && g.cout >= CO
        && g.cout <= MAX_COUT
        && g.cout % CO == 0
        && g.h > 0
        && g.w > 0
        && g.ho > 0
        && g.wo >= 2
        && cpu_has_fma()
}

/// Whether the CPU has AVX2 and FMA, and every other feature for which the `gemm` crate picks its FMA
/// kernels (its `V3` level: SSE3 to SSE4.2, AVX, AVX2, FMA, F16C), so that the GEMM path's sums are the
/// fused ones this kernel reproduces.
fn cpu_has_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
        *ON.get_or_init(|| {
            has!("sse3")
                && has!("ssse3")
                && has!("sse4.1")
                && has!("sse4.2")
                && has!("avx")
                && has!("avx2")
                && has!("fma")
                && has!("f16c")
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `y = conv(x, w)` (no bias) for a geometry that [`takes`]: x n×cin×h×w, w cout×cin×k×k, y n×cout×ho×wo
/// (overwritten). In parallel over (image, block of [`CO`] output channels); each element is computed by
/// one task, so the result does not depend on the thread count.
pub(crate) fn conv_forward_direct(g: &ConvGeom, x: &[f32], w: &[f32], y: &mut [f32]) {
    assert!(takes(g), "conv_forward_direct called for {g:?}");
    let (hp, wp) = (g.h + 2 * g.pad, g.w + 2 * g.pad);
    let plane_p = hp * wp;
    let kdim = g.cin * g.k * g.k;
    assert!(
        x.len() == g.n * g.cin * g.h * g.w
            && w.len() == g.cout * kdim
            && y.len() == g.n * g.cout * g.ho * g.wo,
        "conv_forward_direct: operand sizes"
    );
    // Offsets of the patch elements in a padded image, in the GEMM's k order.
    let mut offs = Vec::with_capacity(kdim);
    for ci in 0..g.cin {
        for ky in 0..g.k {
            for kx in 0..g.k {
                offs.push(ci * plane_p + ky * wp + kx);
            }
        }
    }
    // The weights of each channel block, k-major: wt[b][k·CO + c] = w[b·CO + c][k].
    let blocks = g.cout / CO;
    let mut wt = vec![0f32; blocks * kdim * CO];
    for (b, wb) in wt.chunks_mut(kdim * CO).enumerate() {
        for k in 0..kdim {
            for c in 0..CO {
                wb[k * CO + c] = w[(b * CO + c) * kdim + k];
            }
        }
    }
    let po = g.ho * g.wo;
    // The zero-padded image, plus 8 zeros of slack for the last row's partial tile: each element written
    // once (the image's rows, the padding around them).
    let pad_image = |xi: &[f32], xp: &mut [f32]| {
        let (planes, slack) = xp.split_at_mut(g.cin * plane_p);
        slack.fill(0.0);
        let border = g.pad * wp;
        for (src, dst) in xi.chunks(g.h * g.w).zip(planes.chunks_mut(plane_p)) {
            dst[..border + g.pad].fill(0.0);
            for (r, row) in src.chunks(g.w).enumerate() {
                let at = (r + g.pad) * wp + g.pad;
                dst[at..at + g.w].copy_from_slice(row);
                // The right padding of this row and the left padding of the next.
                dst[at + g.w..at + g.w + 2 * g.pad].fill(0.0);
            }
            dst[plane_p - border + g.pad..].fill(0.0);
        }
    };
    // Output rows oy0..oy1 of channel block b into dst (plane stride ps, rows from oy0).
    let rows = |xp: &[f32], b: usize, oy0: usize, oy1: usize, dst: &mut [f32], ps: usize| {
        let wb = &wt[b * kdim * CO..][..kdim * CO];
        let last = offs[kdim - 1];
        for oy in oy0..oy1 {
            let (row, rest) = (oy * wp, (oy - oy0) * g.wo);
            let mut ox = 0;
            macro_rules! tiles {
                ($v:literal) => {
                    while ox + 8 * $v <= g.wo {
                        let mut out = [[[0f32; 8]; $v]; CO];
                        tile::<$v>(xp, row + ox, last + 8 * $v, &offs, wb, &mut out);
                        for (c, o) in out.iter().enumerate() {
                            for (v, lanes) in o.iter().enumerate() {
                                dst[c * ps + rest + ox + 8 * v..][..8].copy_from_slice(lanes);
                            }
                        }
                        ox += 8 * $v;
                    }
                };
            }
            tiles!(3);
            tiles!(1);
            if ox < g.wo {
                // The last columns: a tile that reads past the row (into the next row, or the slack at
                // the end of the buffer); its lanes are independent, and only the row's are kept.
                let mut out = [[[0f32; 8]; 1]; CO];
                tile::<1>(xp, row + ox, last + 8, &offs, wb, &mut out);
                let m = g.wo - ox;
                for (c, o) in out.iter().enumerate() {
                    dst[c * ps + rest + ox..][..m].copy_from_slice(&o[0][..m]);
                }
            }
        }
    };
    let threads = crate::ops::threads();
    let image = |xi: &[f32], yi: &mut [f32]| {
        let mut xp = Scratch::<f32>::take(g.cin * plane_p + 8);
        let xp = xp.as_mut_slice();
        pad_image(xi, xp);
        let xp: &[f32] = xp;
        if g.n * blocks >= threads || g.ho < 2 {
            // One task per image (the caller's) or per channel block.
            let block = |(b, yb): (usize, &mut [f32])| rows(xp, b, 0, g.ho, yb, po);
            if g.n < threads {
                yi.par_chunks_mut(CO * po).enumerate().for_each(block);
            } else {
                yi.chunks_mut(CO * po).enumerate().for_each(block);
            }
            return;
        }
        // Fewer images and blocks than threads (a single frame): bands of rows, each computed into its
        // own buffer and copied into place.
        let band = g.ho.div_ceil(threads.div_ceil(g.n * blocks)).max(1);
        let parts: Vec<(usize, usize, Vec<f32>)> = (0..blocks)
            .flat_map(|b| (0..g.ho).step_by(band).map(move |oy0| (b, oy0)))
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(|(b, oy0)| {
                let oy1 = (oy0 + band).min(g.ho);
                let ps = (oy1 - oy0) * g.wo;
                let mut dst = vec![0f32; CO * ps];
                rows(xp, b, oy0, oy1, &mut dst, ps);
                (b, oy0, dst)
            })
            .collect();
        for (b, oy0, dst) in parts {
            let ps = dst.len() / CO;
            for (c, plane) in dst.chunks(ps).enumerate() {
                yi[(b * CO + c) * po + oy0 * g.wo..][..ps].copy_from_slice(plane);
            }
        }
    };
    let (xl, yl) = (g.cin * g.h * g.w, g.cout * po);
    y.par_chunks_mut(yl)
        .zip(x.par_chunks(xl))
        .for_each(|(yi, xi)| image(xi, yi));
}

/// The [`CO`] × `8·V` outputs whose first pixel is at `base` of the padded image: for each, the chain
/// `acc = fma(w[k], x[base + offs[k] + j], acc)` over k from +0. `reach` is the largest offset plus `8·V`
/// (the offsets increase with k).
fn tile<const V: usize>(
    xp: &[f32],
    base: usize,
    reach: usize,
    offs: &[usize],
    wb: &[f32],
    out: &mut [[[f32; 8]; V]; CO],
) {
    assert!(
        offs.last().is_some_and(|&o| o + 8 * V <= reach)
            && base + reach <= xp.len()
            && wb.len() == offs.len() * CO,
        "direct conv tile out of bounds"
    );
    #[cfg(target_arch = "x86_64")]
    {
        // SAFETY: `takes` (asserted by the caller) found AVX2 and FMA on this CPU; every offset is at most
        // the last (they increase with k), so the assert above keeps every load inside `xp` and `wb`.
        #[allow(unsafe_code)]
        unsafe {
            tile_avx2::<V>(xp, base, offs, wb, out)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        unreachable!("the direct conv runs on x86-64 only")
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
#[target_feature(enable = "avx2,fma")]
unsafe fn tile_avx2<const V: usize>(
    xp: &[f32],
    base: usize,
    offs: &[usize],
    wb: &[f32],
    out: &mut [[[f32; 8]; V]; CO],
) {
    use std::arch::x86_64::{
        __m256, _mm256_fmadd_ps, _mm256_loadu_ps, _mm256_set1_ps, _mm256_setzero_ps,
        _mm256_storeu_ps,
    };
    let mut acc: [[__m256; V]; CO] = [[_mm256_setzero_ps(); V]; CO];
    let xb = xp.as_ptr().add(base);
    let mut wk = wb.as_ptr();
    for &o in offs {
        let p = xb.add(o);
        let mut xv: [__m256; V] = [_mm256_setzero_ps(); V];
        for (v, x) in xv.iter_mut().enumerate() {
            *x = _mm256_loadu_ps(p.add(8 * v));
        }
        for (c, a) in acc.iter_mut().enumerate() {
            let wv = _mm256_set1_ps(*wk.add(c));
            for (av, x) in a.iter_mut().zip(xv) {
                *av = _mm256_fmadd_ps(wv, x, *av);
            }
        }
        wk = wk.add(CO);
    }
    for (c, a) in acc.iter().enumerate() {
        for (v, av) in a.iter().enumerate() {
            _mm256_storeu_ps(out[c][v].as_mut_ptr(), *av);
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::ops::conv::kernels::conv_forward_gemm;

    /// Values with every sign and a wide range of magnitudes, including ±0, subnormals and exact ties.
    fn values(n: usize, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..n)
            .map(|_| match rng.random_range(0..10) {
                0 => 0.0,
                1 => -0.0,
                2 => {
                    f32::from_bits(rng.random_range(1..1 << 23))
                        * if rng.random() { 1.0 } else { -1.0 }
                }
                3 => rng.random_range(-4i32..5) as f32 * 0.25,
                4 => (rng.random::<f32>() - 0.5) * 1e6,
                _ => rng.random::<f32>() * 2.0 - 1.0,
            })
            .collect()
    }

    #[test]
    fn the_direct_kernel_gives_the_bits_of_the_gemm_path() {
        if !cpu_has_fma() {
            eprintln!("no AVX2/FMA on this CPU: the direct kernel is never used here");
            return;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(91);
        let mut cases = 0;
        let pools = [1, 8].map(|t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
        });
        // (cin, k, pad): every kernel size the networks use and more, paddings from none to k − 1, patches
        // from 3 elements to MAX_KDIM.
        let kernels = [
            (3, 1, 1),
            (1, 3, 1),
            (3, 3, 1),
            (12, 3, 1),
            (24, 3, 1),
            (56, 3, 0),
            (2, 2, 1),
            (4, 2, 0),
            (1, 5, 2),
            (3, 7, 3),
            (20, 5, 1),
            (512, 1, 1),
        ];
        for &(cin, k, pad) in &kernels {
            for &cout in &[4, 8, 12, 16] {
                for &(n, h, w) in &[
                    (1, 1, 1),
                    (1, 1, 2),
                    (3, 3, 5),
                    (2, 7, 8),
                    (1, 4, 23),
                    (2, 3, 24),
                    (1, 5, 41),
                    (4, 6, 160),
                ] {
                    let Ok(g) = ConvGeom::new(n, cin, h, w, cout, k, 1, pad) else {
                        continue;
                    };
                    if g.wo < 2 {
                        assert!(!takes(&g), "{g:?}: rows of one pixel");
                        continue;
                    }
                    assert!(takes(&g), "{g:?} should take the direct kernel");
                    let x = values(n * cin * h * w, &mut rng);
                    let wt = values(cout * cin * k * k, &mut rng);
                    let mut want = vec![f32::NAN; n * cout * g.ho * g.wo];
                    conv_forward_gemm(&g, &x, &wt, &mut want);
                    let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                    // One thread, and 8 (bands of rows when there are fewer images × channel blocks).
                    for pool in &pools {
                        let mut got = vec![f32::NAN; want.len()];
                        pool.install(|| conv_forward_direct(&g, &x, &wt, &mut got));
                        assert_eq!(bits(&got), bits(&want), "{g:?}");
                    }
                    cases += 1;
                }
            }
        }
        assert!(cases > 250, "only {cases} geometries");
        // Outside its range the kernel is not taken.
        let no = |cin, cout, k, s| !takes(&ConvGeom::new(2, cin, 8, 8, cout, k, s, 1).unwrap());
        assert!(no(57, 4, 3, 1), "patch of 513");
        assert!(no(3, 4, 3, 2), "stride 2");
        assert!(no(3, 32, 3, 1), "32 output channels");
        assert!(no(3, 6, 3, 1), "6 output channels");
        assert!(no(1, 4, 1, 1), "patch of 1");
        let pointwise = ConvGeom::new(2, 16, 8, 8, 4, 1, 1, 0).unwrap();
        assert!(!takes(&pointwise), "1×1 without padding");
    }
}
