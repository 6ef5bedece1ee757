//! The raw CPU kernels of the convolution (no candle, no autograd): the geometry ([`ConvGeom`]), packed
//! im2col / col2im, the three GEMM kernels ([`conv_forward`], [`conv_backward_input`],
//! [`conv_backward_weight`]), the fused bias + ReLU and the bias gradient's channel sums.

use candle_core::Result;
use rayon::prelude::*;

use super::direct;
use crate::ops::{matmul, Mat, Real, Scratch, PAR_MIN};

/// Elements of one im2col chunk (4 MiB of f32).
pub(crate) const CHUNK_ELEMS: usize = 1 << 20;

/// The geometry of a convolution (square kernel, same stride and padding along both axes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvGeom {
    /// Batch size.
    pub n: usize,
    /// Input channels.
    pub cin: usize,
    /// Input height.
    pub h: usize,
    /// Input width.
    pub w: usize,
    /// Output channels.
    pub cout: usize,
    /// Kernel size.
    pub k: usize,
    /// Stride.
    pub stride: usize,
    /// Zero padding on every side.
    pub pad: usize,
    /// Output height, `(h + 2·pad − k) / stride + 1`.
    pub ho: usize,
    /// Output width.
    pub wo: usize,
}

impl ConvGeom {
    /// The geometry of a convolution of an n×cin×h×w input with a cout×cin×k×k kernel.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        n: usize,
        cin: usize,
        h: usize,
        w: usize,
        cout: usize,
        k: usize,
        stride: usize,
        pad: usize,
    ) -> Result<Self> {
        if k == 0 || stride == 0 || h + 2 * pad < k || w + 2 * pad < k {
            candle_core::bail!(
                "conv: kernel {k}, stride {stride}, padding {pad} do not fit a {h}×{w} input"
            );
        }
        Ok(Self {
            n,
            cin,
            h,
            w,
            cout,
            k,
            stride,
            pad,
            ho: (h + 2 * pad - k) / stride + 1,
            wo: (w + 2 * pad - k) / stride + 1,
        })
    }

    fn kdim(&self) -> usize {
        self.cin * self.k * self.k
    }

    fn pointwise(&self) -> bool {
        self.k == 1 && self.stride == 1 && self.pad == 0
    }

    /// Whether im2col / col2im of a chunk of `t` output pixels runs in parallel over channels: only when the
    /// chunk is large enough to pay for the rayon tasks (channels are independent: the same bits either way).
    fn chunk_in_parallel(&self, t: usize) -> bool {
        self.kdim() * t >= PAR_MIN
    }

    fn rows_per_chunk(&self) -> usize {
        (CHUNK_ELEMS / (self.kdim() * self.wo).max(1)).clamp(1, self.ho.max(1))
    }

    /// Input, output and weight element counts.
    pub fn sizes(&self) -> (usize, usize, usize) {
        (
            self.n * self.cin * self.h * self.w,
            self.n * self.cout * self.ho * self.wo,
            self.cout * self.kdim(),
        )
    }
}

/// Output columns `ox` whose input column `ox·s + kx − p` lies in `[0, w)`.
fn valid_cols(kx: usize, g: &ConvGeom) -> (usize, usize) {
    let (s, p) = (g.stride, g.pad);
    let lo = if kx >= p { 0 } else { (p - kx).div_ceil(s) };
    let hi = if g.w + p > kx {
        ((g.w + p - kx - 1) / s + 1).min(g.wo)
    } else {
        0
    };
    (lo.min(g.wo), hi.max(lo.min(g.wo)))
}

/// Fills `col` (kdim × t, t = (oy1 − oy0)·wo) with the patches of output rows `oy0..oy1` of one image
/// (in parallel over channels for large chunks: [`ConvGeom::chunk_in_parallel`]).
fn im2col<T: Real>(g: &ConvGeom, x: &[T], oy0: usize, oy1: usize, col: &mut [T]) {
    let t = (oy1 - oy0) * g.wo;
    let kk = g.k * g.k;
    let plane = g.h * g.w;
    let fill = |(cc, xc): (&mut [T], &[T])| {
        for ky in 0..g.k {
            for kx in 0..g.k {
                let row = &mut cc[(ky * g.k + kx) * t..][..t];
                if g.stride == 1 && g.wo == g.w {
                    im2col_tap_same(g, xc, oy0, oy1, ky, kx, row);
                } else {
                    im2col_tap(g, xc, oy0, oy1, ky, kx, row);
                }
            }
        }
    };
    if g.chunk_in_parallel(t) {
        col.par_chunks_mut(kk * t)
            .zip(x.par_chunks(plane))
            .for_each(fill);
    } else {
        col.chunks_mut(kk * t).zip(x.chunks(plane)).for_each(fill);
    }
}

/// One tap's row of [`im2col`] (one channel, kernel offset `(ky, kx)`), any stride and padding.
fn im2col_tap<T: Real>(
    g: &ConvGeom,
    xc: &[T],
    oy0: usize,
    oy1: usize,
    ky: usize,
    kx: usize,
    row: &mut [T],
) {
    let (lo, hi) = valid_cols(kx, g);
    for oy in oy0..oy1 {
        let dst = &mut row[(oy - oy0) * g.wo..][..g.wo];
        let iy = (oy * g.stride + ky) as isize - g.pad as isize;
        if iy < 0 || iy as usize >= g.h {
            dst.fill(T::zero());
            continue;
        }
        let src = &xc[iy as usize * g.w..][..g.w];
        dst[..lo].fill(T::zero());
        dst[hi..].fill(T::zero());
        if lo < hi {
            let ix0 = lo * g.stride + kx - g.pad;
            if g.stride == 1 {
                dst[lo..hi].copy_from_slice(&src[ix0..ix0 + (hi - lo)]);
            } else {
                for (d, s) in dst[lo..hi]
                    .iter_mut()
                    .zip(src[ix0..].iter().step_by(g.stride))
                {
                    *d = *s;
                }
            }
        }
    }
}

/// [`im2col_tap`] for stride 1 with "same" padding (output width = input width, so `wo == w`): the tap's
/// rows are one shifted copy of the input's rows, copied at once; then the columns and rows that fall in the
/// padding are zeroed. Writes exactly what [`im2col_tap`] writes.
fn im2col_tap_same<T: Real>(
    g: &ConvGeom,
    xc: &[T],
    oy0: usize,
    oy1: usize,
    ky: usize,
    kx: usize,
    row: &mut [T],
) {
    let w = g.w;
    let (lo, hi) = valid_cols(kx, g);
    // Output rows whose input row oy + ky − pad lies in [0, h).
    let a = g.pad.saturating_sub(ky).clamp(oy0, oy1);
    let b = (g.h + g.pad).saturating_sub(ky).clamp(a, oy1);
    row[..(a - oy0) * w].fill(T::zero());
    row[(b - oy0) * w..].fill(T::zero());
    if a == b {
        return;
    }
    if lo < hi {
        // dst[(oy − oy0)·w + ox] = x[(oy + ky − pad)·w + ox + kx − pad] over [a, b) × [0, w), clipped to the
        // plane; the clipped elements are boundary columns, zeroed below.
        let dst = &mut row[(a - oy0) * w..(b - oy0) * w];
        let start = ((a + ky - g.pad) * w + kx) as isize - g.pad as isize;
        let (skip, src0) = if start < 0 {
            ((-start) as usize, 0)
        } else {
            (0, start as usize)
        };
        let skip = skip.min(dst.len());
        let len = (dst.len() - skip).min(xc.len().saturating_sub(src0));
        dst[skip..skip + len].copy_from_slice(&xc[src0..src0 + len]);
    }
    for r in row[(a - oy0) * w..(b - oy0) * w].chunks_exact_mut(w) {
        r[..lo].fill(T::zero());
        r[hi..].fill(T::zero());
    }
}

/// Adds the patches in `col` (kdim × t, output rows `oy0..oy1`) back into one image's input gradient (in
/// parallel over channels for large chunks: [`ConvGeom::chunk_in_parallel`]).
fn col2im<T: Real>(g: &ConvGeom, col: &[T], oy0: usize, oy1: usize, dx: &mut [T]) {
    let t = (oy1 - oy0) * g.wo;
    let kk = g.k * g.k;
    let plane = g.h * g.w;
    let add = |(xc, cc): (&mut [T], &[T])| {
        for ky in 0..g.k {
            for kx in 0..g.k {
                let row = &cc[(ky * g.k + kx) * t..][..t];
                let (lo, hi) = valid_cols(kx, g);
                if lo >= hi {
                    continue;
                }
                for oy in oy0..oy1 {
                    let iy = (oy * g.stride + ky) as isize - g.pad as isize;
                    if iy < 0 || iy as usize >= g.h {
                        continue;
                    }
                    let src = &row[(oy - oy0) * g.wo..][lo..hi];
                    let dst = &mut xc[iy as usize * g.w..][..g.w];
                    let ix0 = lo * g.stride + kx - g.pad;
                    if g.stride == 1 {
                        for (d, s) in dst[ix0..ix0 + (hi - lo)].iter_mut().zip(src) {
                            *d += *s;
                        }
                    } else {
                        for (d, s) in dst[ix0..].iter_mut().step_by(g.stride).zip(src) {
                            *d += *s;
                        }
                    }
                }
            }
        }
    };
    if g.chunk_in_parallel(t) {
        dx.par_chunks_mut(plane)
            .zip(col.par_chunks(kk * t))
            .for_each(add);
    } else {
        dx.chunks_mut(plane).zip(col.chunks(kk * t)).for_each(add);
    }
}

/// Whether to run one image per rayon task (each with a single-threaded GEMM) rather than the images in
/// turn with a parallel GEMM: when there are at least as many images as threads. Both give bitwise the same
/// result (the GEMM's reduction order does not depend on its threading; the weight gradient is summed over
/// images in the same order either way).
fn per_image(g: &ConvGeom) -> bool {
    let t = crate::ops::threads();
    t > 1 && g.n >= t
}

/// Runs `f(image, a_image, out_image, parallel_gemm)` for every image, in parallel over images or in turn.
fn each_image<T: Real>(
    g: &ConvGeom,
    a: &[T],
    a_len: usize,
    out: &mut [T],
    out_len: usize,
    f: impl Fn(&[T], &mut [T], bool) + Sync,
) {
    if per_image(g) {
        out.par_chunks_mut(out_len)
            .zip(a.par_chunks(a_len))
            .for_each(|(o, a)| f(a, o, false));
    } else {
        for (o, a) in out.chunks_mut(out_len).zip(a.chunks(a_len)) {
            f(a, o, true);
        }
    }
}

/// One chunk of the forward pass: output rows `oy0..` (`t` pixels) of one image's `yi` from their im2col
/// columns `col` (kdim × t).
fn forward_chunk<T: Real>(
    g: &ConvGeom,
    w: &[T],
    col: &[T],
    oy0: usize,
    t: usize,
    yi: &mut [T],
    par: bool,
) {
    let (po, kdim) = (g.ho * g.wo, g.kdim());
    matmul(
        g.cout,
        t,
        kdim,
        &mut yi[oy0 * g.wo..],
        po,
        false,
        Mat::rows(w, kdim),
        Mat::rows(col, t),
        par,
    );
}

/// One chunk's term of an image's weight gradient, `dw (+)= dy[rows oy0..] · colᵀ` (added when
/// `accumulate`: every chunk after the first).
#[allow(clippy::too_many_arguments)]
fn weight_grad_chunk<T: Real>(
    g: &ConvGeom,
    dyi: &[T],
    col: &[T],
    oy0: usize,
    t: usize,
    dw: &mut [T],
    accumulate: bool,
    par: bool,
) {
    let (po, kdim) = (g.ho * g.wo, g.kdim());
    matmul(
        g.cout,
        kdim,
        t,
        dw,
        kdim,
        accumulate,
        Mat::rows(&dyi[oy0 * g.wo..], po),
        Mat::t(col, t),
        par,
    );
}

/// `y = conv(x, w)` (no bias): x n×cin×h×w, w cout×cin×k×k, y n×cout×ho×wo (overwritten).
/// Stride-1 f32 layers with few output channels take the direct kernel ([`direct`], the same bits).
pub(crate) fn conv_forward<T: Real>(g: &ConvGeom, x: &[T], w: &[T], y: &mut [T]) {
    if direct::takes(g) {
        if let (Some(x), Some(w)) = (T::as_f32(x), T::as_f32(w)) {
            if let Some(y) = T::as_f32_mut(y) {
                direct::conv_forward_direct(g, x, w, y);
                return;
            }
        }
    }
    conv_forward_gemm(g, x, w, y);
}

/// [`conv_forward`] through im2col and the GEMM, for every geometry.
pub(crate) fn conv_forward_gemm<T: Real>(g: &ConvGeom, x: &[T], w: &[T], y: &mut [T]) {
    let (pi, po, kdim) = (g.h * g.w, g.ho * g.wo, g.kdim());
    each_image(g, x, g.cin * pi, y, g.cout * po, |xi, yi, par| {
        if g.pointwise() {
            matmul(
                g.cout,
                po,
                g.cin,
                yi,
                po,
                false,
                Mat::rows(w, g.cin),
                Mat::rows(xi, pi),
                par,
            );
            return;
        }
        let r = g.rows_per_chunk();
        let mut scratch = Scratch::<T>::take(kdim * r * g.wo);
        for oy0 in (0..g.ho).step_by(r) {
            let oy1 = (oy0 + r).min(g.ho);
            let t = (oy1 - oy0) * g.wo;
            let col = &mut scratch.as_mut_slice()[..kdim * t];
            im2col(g, xi, oy0, oy1, col);
            forward_chunk(g, w, col, oy0, t, yi, par);
        }
    });
}

/// `dx = ∂⟨dy, conv(x, w)⟩/∂x`: dy n×cout×ho×wo, w cout×cin×k×k, dx n×cin×h×w, which must be all zeros on
/// entry (as a freshly allocated output is: col2im adds into it).
pub(crate) fn conv_backward_input<T: Real>(g: &ConvGeom, dy: &[T], w: &[T], dx: &mut [T]) {
    let (pi, po, kdim) = (g.h * g.w, g.ho * g.wo, g.kdim());
    each_image(g, dy, g.cout * po, dx, g.cin * pi, |dyi, dxi, par| {
        if g.pointwise() {
            matmul(
                g.cin,
                pi,
                g.cout,
                dxi,
                pi,
                false,
                Mat::t(w, g.cin),
                Mat::rows(dyi, po),
                par,
            );
            return;
        }
        let r = g.rows_per_chunk();
        let mut scratch = Scratch::<T>::take(kdim * r * g.wo);
        for oy0 in (0..g.ho).step_by(r) {
            let oy1 = (oy0 + r).min(g.ho);
            let t = (oy1 - oy0) * g.wo;
            let col = &mut scratch.as_mut_slice()[..kdim * t];
            matmul(
                kdim,
                t,
                g.cout,
                col,
                t,
                false,
                Mat::t(w, kdim),
                Mat::rows(&dyi[oy0 * g.wo..], po),
                par,
            );
            col2im(g, col, oy0, oy1, dxi);
        }
    });
}

/// One image's weight gradient `dy[n] · im2col(x[n])ᵀ` into `dw` (overwritten).
fn weight_grad_image<T: Real>(g: &ConvGeom, xi: &[T], dyi: &[T], dw: &mut [T], par: bool) {
    let (pi, po, kdim) = (g.h * g.w, g.ho * g.wo, g.kdim());
    if g.pointwise() {
        matmul(
            g.cout,
            g.cin,
            po,
            dw,
            g.cin,
            false,
            Mat::rows(dyi, po),
            Mat::t(xi, pi),
            par,
        );
        return;
    }
    let r = g.rows_per_chunk();
    let mut scratch = Scratch::<T>::take(kdim * r * g.wo);
    for (c, oy0) in (0..g.ho).step_by(r).enumerate() {
        let oy1 = (oy0 + r).min(g.ho);
        let t = (oy1 - oy0) * g.wo;
        let col = &mut scratch.as_mut_slice()[..kdim * t];
        im2col(g, xi, oy0, oy1, col);
        weight_grad_chunk(g, dyi, col, oy0, t, dw, c > 0, par);
    }
}

/// `dw = ∂⟨dy, conv(x, w)⟩/∂w = Σₙ dy[n] · im2col(x[n])ᵀ`: dw cout×cin×k×k (overwritten). Each image's
/// term is computed on its own and the terms are added in image order (the same with any thread count).
pub(crate) fn conv_backward_weight<T: Real>(g: &ConvGeom, x: &[T], dy: &[T], dw: &mut [T]) {
    let (xl, yl) = (g.cin * g.h * g.w, g.cout * g.ho * g.wo);
    weight_grad_by_image(g, dw, vec![(); g.n], |i, (), p, par| {
        weight_grad_image(g, &x[i * xl..][..xl], &dy[i * yl..][..yl], p, par);
    });
}

/// The per-image skeleton of a weight gradient: `term(i, extra_i, part, parallel_gemm)` writes image i's
/// term into `part` (and whatever else that image produces into `extra_i`, one entry of `extras` per image),
/// in parallel over images or in turn ([`per_image`]); the terms are then added in image order into `dw`
/// (overwritten). A single image writes straight into `dw`.
fn weight_grad_by_image<T: Real, E: Send>(
    g: &ConvGeom,
    dw: &mut [T],
    extras: Vec<E>,
    term: impl Fn(usize, E, &mut [T], bool) + Sync,
) {
    let nw = dw.len();
    if g.n == 0 {
        dw.fill(T::zero());
        return;
    }
    if g.n == 1 {
        if let Some(e) = extras.into_iter().next() {
            term(0, e, dw, true);
        }
        return;
    }
    let mut parts = vec![T::zero(); g.n * nw];
    if per_image(g) {
        parts
            .par_chunks_mut(nw)
            .zip(extras.into_par_iter())
            .enumerate()
            .for_each(|(i, (p, e))| term(i, e, p, false));
    } else {
        for (i, (p, e)) in parts.chunks_mut(nw).zip(extras).enumerate() {
            term(i, e, p, true);
        }
    }
    sum_images(&parts, g.n, dw);
}

/// `dw = Σᵢ parts[i]` over the `n` per-image weight gradients in `parts`, added in image order.
fn sum_images<T: Real>(parts: &[T], n: usize, dw: &mut [T]) {
    let nw = dw.len();
    dw.par_chunks_mut(PAR_MIN).enumerate().for_each(|(b, d)| {
        let off = b * PAR_MIN;
        for (j, v) in d.iter_mut().enumerate() {
            let mut s = parts[off + j];
            for i in 1..n {
                s += parts[i * nw + off + j];
            }
            *v = s;
        }
    });
}

/// One image of [`conv_forward_and_weight_grad`]: each chunk's columns are filled once and used by both
/// products.
fn forward_and_weight_grad_image<T: Real>(
    g: &ConvGeom,
    xi: &[T],
    w: &[T],
    dyi: &[T],
    yi: &mut [T],
    dw: &mut [T],
    par: bool,
) {
    let kdim = g.kdim();
    let r = g.rows_per_chunk();
    let mut scratch = Scratch::<T>::take(kdim * r * g.wo);
    for (c, oy0) in (0..g.ho).step_by(r).enumerate() {
        let oy1 = (oy0 + r).min(g.ho);
        let t = (oy1 - oy0) * g.wo;
        let col = &mut scratch.as_mut_slice()[..kdim * t];
        im2col(g, xi, oy0, oy1, col);
        forward_chunk(g, w, col, oy0, t, yi, par);
        weight_grad_chunk(g, dyi, col, oy0, t, dw, c > 0, par);
    }
}

/// [`conv_forward`] `y = conv(x, w)` and [`conv_backward_weight`] `dw = Σₙ dy[n] · im2col(x[n])ᵀ` of the same
/// `x` at once (a transposed convolution's backward pass: its input gradient and its weight gradient), with
/// each im2col chunk filled once for both products while it is in cache. The same products in the same
/// order as the two kernels, so the same bits; y and dw are overwritten.
pub(crate) fn conv_forward_and_weight_grad<T: Real>(
    g: &ConvGeom,
    x: &[T],
    w: &[T],
    dy: &[T],
    y: &mut [T],
    dw: &mut [T],
) {
    if g.pointwise() {
        conv_forward(g, x, w, y);
        conv_backward_weight(g, x, dy, dw);
        return;
    }
    let (xl, yl) = (g.cin * g.h * g.w, g.cout * g.ho * g.wo);
    let ys: Vec<&mut [T]> = y.chunks_mut(yl.max(1)).collect();
    weight_grad_by_image(g, dw, ys, |i, yi, p, par| {
        let (xi, dyi) = (&x[i * xl..][..xl], &dy[i * yl..][..yl]);
        forward_and_weight_grad_image(g, xi, w, dyi, yi, p, par);
    });
}

/// Adds the per-channel `bias` and applies ReLU (if `relu`) in place, y n×c×plane.
pub(crate) fn bias_relu<T: Real>(
    y: &mut [T],
    c: usize,
    plane: usize,
    bias: Option<&[T]>,
    relu: bool,
) {
    if bias.is_none() && !relu {
        return;
    }
    if plane == 0 || c == 0 {
        return;
    }
    y.par_chunks_mut(plane).enumerate().for_each(|(i, p)| {
        let b = bias.map_or(T::zero(), |b| b[i % c]);
        if relu {
            for v in p.iter_mut() {
                let t = *v + b;
                *v = if t > T::zero() { t } else { T::zero() };
            }
        } else {
            for v in p.iter_mut() {
                *v += b;
            }
        }
    });
}

/// Per-channel sums of an n×c×plane tensor (the bias gradient), f64 accumulation in a fixed order.
pub(crate) fn channel_sums<T: Real>(dy: &[T], n: usize, c: usize, plane: usize) -> Vec<T> {
    (0..c)
        .into_par_iter()
        .map(|ch| {
            let s: f64 = (0..n)
                .map(|i| crate::ops::sum(&dy[(i * c + ch) * plane..][..plane]))
                .sum();
            T::from_f64(s)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The whole-rows copy of a stride-1 "same" tap writes what the row-by-row general path writes, bit for bit
    /// (NaN payloads and −0 included: the input holds them), for every tap, every chunk of output rows (at the
    /// top, in the middle, at the bottom, single rows), kernel sizes 1 to 5 and images as narrow as one column.
    #[test]
    fn same_padding_taps_copy_what_the_general_path_copies() {
        let mut cases = 0;
        for (k, pad) in [(1, 0), (3, 1), (5, 2)] {
            for (h, w) in [(1, 1), (2, 3), (5, 1), (7, 6), (9, 13)] {
                let g = ConvGeom::new(1, 1, h, w, 1, k, 1, pad).unwrap();
                assert_eq!((g.ho, g.wo), (h, w));
                let x: Vec<f32> = (0..h * w)
                    .map(|i| match i % 7 {
                        3 => -0.0,
                        5 => f32::from_bits(0x7fc0_1234),
                        _ => i as f32 * 0.37 - 2.0,
                    })
                    .collect();
                for oy0 in 0..h {
                    for oy1 in oy0 + 1..=h {
                        for ky in 0..k {
                            for kx in 0..k {
                                let t = (oy1 - oy0) * w;
                                let mut want = vec![f32::from_bits(0x7f80_0001); t];
                                let mut got = want.clone();
                                im2col_tap(&g, &x, oy0, oy1, ky, kx, &mut want);
                                im2col_tap_same(&g, &x, oy0, oy1, ky, kx, &mut got);
                                let bits =
                                    |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                                assert_eq!(
                                    bits(&got),
                                    bits(&want),
                                    "k {k} pad {pad} {h}×{w}, rows {oy0}..{oy1}, tap ({ky}, {kx})"
                                );
                                cases += 1;
                            }
                        }
                    }
                }
            }
        }
        // (1 + 9 + 25) taps × (1 + 3 + 15 + 28 + 45) row ranges.
        assert_eq!(cases, 3220);
    }
}
