//! Convolution and transposed convolution on the CPU: packed im2col / col2im around a GEMM.
//!
//! One geometry ([`ConvGeom`]: an N×Cin×H×W input, Cout×Cin×k×k weight, stride, padding, N×Cout×Ho×Wo
//! output) and three kernels serve both layer kinds:
//! - [`conv_forward`]: `Y[n] = W · im2col(X[n])`;
//! - [`conv_backward_input`]: `dX[n] = col2im(Wᵀ · dY[n])`, which is also the transposed convolution's forward;
//! - [`conv_backward_weight`]: `dW = Σₙ dY[n] · im2col(X[n])ᵀ`, also the transposed convolution's weight
//!   gradient with the roles of input and output swapped.
//!
//! A transposed convolution `ConvT(x; W)` with weight Cin_T×Cout_T×k×k is the input gradient of the
//! convolution from its output (Cout_T channels, H_out = (H_in − 1)·s − 2p + k) to its input (Cin_T
//! channels), whose Cout×Cin×k×k weight has exactly the same memory layout; its input gradient is that
//! convolution's forward. 1×1 stride-1 convolutions skip im2col (a plain matrix multiply). im2col works in
//! chunks of output rows (at most [`CHUNK_ELEMS`] elements, so the buffer stays in cache and is reused from
//! a pool); each chunk is filled in parallel over channels and multiplied by `gemm` on rayon's threads.
//! Any size, stride and padding works, including H and W that need different output padding (8×9, stride 2),
//! where candle 0.11.1's own backward fails.

use candle_core::{CpuStorage, CustomOp1, CustomOp2, CustomOp3, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

use super::{elems, matmul, out, relu_grad, Mat, Real, Scratch, PAR_MIN};

/// Elements of one im2col chunk (4 MiB of f32).
pub const CHUNK_ELEMS: usize = 1 << 20;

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

/// Fills `col` (kdim × t, t = (oy1 − oy0)·wo) with the patches of output rows `oy0..oy1` of one image.
fn im2col<T: Real>(g: &ConvGeom, x: &[T], oy0: usize, oy1: usize, col: &mut [T]) {
    let t = (oy1 - oy0) * g.wo;
    let kk = g.k * g.k;
    let plane = g.h * g.w;
    col.par_chunks_mut(kk * t)
        .zip(x.par_chunks(plane))
        .for_each(|(cc, xc)| {
            for ky in 0..g.k {
                for kx in 0..g.k {
                    let row = &mut cc[(ky * g.k + kx) * t..][..t];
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
            }
        });
}

/// Adds the patches in `col` (kdim × t, output rows `oy0..oy1`) back into one image's input gradient.
fn col2im<T: Real>(g: &ConvGeom, col: &[T], oy0: usize, oy1: usize, dx: &mut [T]) {
    let t = (oy1 - oy0) * g.wo;
    let kk = g.k * g.k;
    let plane = g.h * g.w;
    dx.par_chunks_mut(plane)
        .zip(col.par_chunks(kk * t))
        .for_each(|(xc, cc)| {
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
        });
}

/// Whether to run one image per rayon task (each with a single-threaded GEMM) rather than the images in
/// turn with a parallel GEMM: when there are at least as many images as threads. Both give bitwise the same
/// result (the GEMM's reduction order does not depend on its threading; the weight gradient is summed over
/// images in the same order either way).
fn per_image(g: &ConvGeom) -> bool {
    let t = super::threads();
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

/// `y = conv(x, w)` (no bias): x n×cin×h×w, w cout×cin×k×k, y n×cout×ho×wo (overwritten).
pub fn conv_forward<T: Real>(g: &ConvGeom, x: &[T], w: &[T], y: &mut [T]) {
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
    });
}

/// `dx = ∂⟨dy, conv(x, w)⟩/∂x`: dy n×cout×ho×wo, w cout×cin×k×k, dx n×cin×h×w (overwritten).
pub fn conv_backward_input<T: Real>(g: &ConvGeom, dy: &[T], w: &[T], dx: &mut [T]) {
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
        dxi.fill(T::zero());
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
        matmul(
            g.cout,
            kdim,
            t,
            dw,
            kdim,
            c > 0,
            Mat::rows(&dyi[oy0 * g.wo..], po),
            Mat::t(col, t),
            par,
        );
    }
}

/// `dw = ∂⟨dy, conv(x, w)⟩/∂w = Σₙ dy[n] · im2col(x[n])ᵀ`: dw cout×cin×k×k (overwritten). Each image's
/// term is computed on its own and the terms are added in image order (the same with any thread count).
pub fn conv_backward_weight<T: Real>(g: &ConvGeom, x: &[T], dy: &[T], dw: &mut [T]) {
    let (pi, po) = (g.h * g.w, g.ho * g.wo);
    let nw = dw.len();
    if g.n == 0 {
        dw.fill(T::zero());
        return;
    }
    if g.n == 1 {
        weight_grad_image(g, x, dy, dw, true);
        return;
    }
    let mut parts = vec![T::zero(); g.n * nw];
    if per_image(g) {
        parts
            .par_chunks_mut(nw)
            .zip(x.par_chunks(g.cin * pi).zip(dy.par_chunks(g.cout * po)))
            .for_each(|(p, (xi, dyi))| weight_grad_image(g, xi, dyi, p, false));
    } else {
        for (p, (xi, dyi)) in parts
            .chunks_mut(nw)
            .zip(x.chunks(g.cin * pi).zip(dy.chunks(g.cout * po)))
        {
            weight_grad_image(g, xi, dyi, p, true);
        }
    }
    dw.par_chunks_mut(PAR_MIN).enumerate().for_each(|(b, d)| {
        let off = b * PAR_MIN;
        for (j, v) in d.iter_mut().enumerate() {
            let mut s = parts[off + j];
            for i in 1..g.n {
                s += parts[i * nw + off + j];
            }
            *v = s;
        }
    });
}

/// Adds the per-channel `bias` and applies ReLU (if `relu`) in place, y n×c×plane.
pub fn bias_relu<T: Real>(y: &mut [T], c: usize, plane: usize, bias: Option<&[T]>, relu: bool) {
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
pub fn channel_sums<T: Real>(dy: &[T], n: usize, c: usize, plane: usize) -> Vec<T> {
    (0..c)
        .into_par_iter()
        .map(|ch| {
            let s: f64 = (0..n)
                .map(|i| super::sum(&dy[(i * c + ch) * plane..][..plane]))
                .sum();
            T::from_f64(s)
        })
        .collect()
}

/// Convolution or transposed convolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ConvKind {
    /// `nn.Conv2d`: weight Cout×Cin×k×k.
    Conv,
    /// `nn.ConvTranspose2d` (output padding 0): weight Cin×Cout×k×k.
    Transposed,
}

/// A convolution layer's hyper-parameters; `relu` fuses a ReLU after the bias.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConvSpec {
    /// Layer kind.
    pub kind: ConvKind,
    /// Kernel size.
    pub k: usize,
    /// Stride.
    pub stride: usize,
    /// Padding.
    pub pad: usize,
    /// Apply ReLU to the output.
    pub relu: bool,
}

fn dims4(d: &[usize], what: &str) -> Result<[usize; 4]> {
    match d {
        &[a, b, c, e] => Ok([a, b, c, e]),
        _ => candle_core::bail!("conv: {what} must be 4-D, got {d:?}"),
    }
}

impl ConvSpec {
    /// The geometry of the underlying convolution for an input and a weight of these dimensions.
    pub fn geom(&self, x: &[usize], w: &[usize]) -> Result<ConvGeom> {
        let [n, c, h, wd] = dims4(x, "input")?;
        let [w0, w1, kh, kw] = dims4(w, "weight")?;
        let fits = kh == self.k
            && kw == self.k
            && match self.kind {
                ConvKind::Conv => w1 == c,
                ConvKind::Transposed => w0 == c,
            };
        if !fits {
            candle_core::bail!(
                "conv: weight {w:?} does not fit input {x:?} ({:?}, kernel {})",
                self.kind,
                self.k
            );
        }
        match self.kind {
            ConvKind::Conv => ConvGeom::new(n, c, h, wd, w0, self.k, self.stride, self.pad),
            ConvKind::Transposed => {
                let out =
                    |i: usize| ((i.max(1) - 1) * self.stride + self.k).checked_sub(2 * self.pad);
                let (Some(ho), Some(wo)) = (out(h), out(wd)) else {
                    candle_core::bail!("conv-transpose: padding {} too large for {x:?}", self.pad);
                };
                let g = ConvGeom::new(n, w1, ho, wo, c, self.k, self.stride, self.pad)?;
                if g.ho != h || g.wo != wd || h == 0 || wd == 0 {
                    candle_core::bail!("conv-transpose: inconsistent geometry for {x:?}");
                }
                Ok(g)
            }
        }
    }

    fn out_dims(&self, g: &ConvGeom) -> [usize; 4] {
        match self.kind {
            ConvKind::Conv => [g.n, g.cout, g.ho, g.wo],
            ConvKind::Transposed => [g.n, g.cin, g.h, g.w],
        }
    }

    fn run<T: Real>(
        &self,
        x: (&CpuStorage, &Layout),
        w: (&CpuStorage, &Layout),
        b: Option<(&CpuStorage, &Layout)>,
    ) -> Result<(CpuStorage, Shape)> {
        let g = self.geom(x.1.dims(), w.1.dims())?;
        let xs = elems::<T>(x.0, x.1)?;
        let ws = elems::<T>(w.0, w.1)?;
        let bs = match b {
            Some((s, l)) => Some(elems::<T>(s, l)?),
            None => None,
        };
        let dims = self.out_dims(&g);
        if let Some(bs) = &bs {
            if bs.len() != dims[1] {
                candle_core::bail!("conv: bias of {} for {} channels", bs.len(), dims[1]);
            }
        }
        let mut y = vec![T::zero(); dims.iter().product()];
        match self.kind {
            ConvKind::Conv => conv_forward(&g, &xs, &ws, &mut y),
            ConvKind::Transposed => conv_backward_input(&g, &xs, &ws, &mut y),
        }
        bias_relu(&mut y, dims[1], dims[2] * dims[3], bs.as_deref(), self.relu);
        Ok(out(y, dims.to_vec()))
    }

    /// The gradients for x (None when x needs none: a network input), w, and the masked output gradient.
    fn grads(
        &self,
        x: &Tensor,
        w: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Tensor, Tensor)> {
        let g = if self.relu {
            relu_grad(grad, res)?
        } else {
            grad.clone()
        };
        let geom = self.geom(x.dims(), w.dims())?;
        let k = |job| Kernel { job, geom };
        let need_dx = x.track_op();
        let (dx, dw) = match self.kind {
            ConvKind::Conv => (
                need_dx
                    .then(|| g.apply_op2_no_bwd(w, &k(Job::BackwardInput)))
                    .transpose()?,
                x.apply_op2_no_bwd(&g, &k(Job::BackwardWeight))?,
            ),
            ConvKind::Transposed => (
                need_dx
                    .then(|| g.apply_op2_no_bwd(w, &k(Job::Forward)))
                    .transpose()?,
                g.apply_op2_no_bwd(x, &k(Job::BackwardWeight))?,
            ),
        };
        Ok((dx, dw, g))
    }
}

macro_rules! dispatch {
    ($s:expr, $name:expr, $f:ident, $($arg:expr),*) => {
        match $s {
            CpuStorage::F32(_) => $f::<f32>($($arg),*),
            CpuStorage::F64(_) => $f::<f64>($($arg),*),
            _ => candle_core::bail!("{}: f32 or f64 only", $name),
        }
    };
}
pub(crate) use dispatch;

/// The differentiable convolution op: `(x, w)` or `(x, w, bias)`.
#[derive(Debug, Clone, Copy)]
pub struct ConvOp(pub ConvSpec);

impl ConvOp {
    fn run_any<T: Real>(
        &self,
        x: (&CpuStorage, &Layout),
        w: (&CpuStorage, &Layout),
        b: Option<(&CpuStorage, &Layout)>,
    ) -> Result<(CpuStorage, Shape)> {
        self.0.run::<T>(x, w, b)
    }
}

impl CustomOp2 for ConvOp {
    fn name(&self) -> &'static str {
        "kinseg-conv"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        match s1 {
            CpuStorage::F32(_) => self.run_any::<f32>((s1, l1), (s2, l2), None),
            CpuStorage::F64(_) => self.run_any::<f64>((s1, l1), (s2, l2), None),
            _ => candle_core::bail!("kinseg-conv: f32 or f64 only"),
        }
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (dx, dw, _) = self.0.grads(x, w, res, grad)?;
        Ok((dx, Some(dw)))
    }
}

impl CustomOp3 for ConvOp {
    fn name(&self) -> &'static str {
        "kinseg-conv-bias"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        match s1 {
            CpuStorage::F32(_) => self.run_any::<f32>((s1, l1), (s2, l2), Some((s3, l3))),
            CpuStorage::F64(_) => self.run_any::<f64>((s1, l1), (s2, l2), Some((s3, l3))),
            _ => candle_core::bail!("kinseg-conv: f32 or f64 only"),
        }
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        _b: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let (dx, dw, g) = self.0.grads(x, w, res, grad)?;
        let db = g.apply_op1_no_bwd(&BiasGrad)?;
        Ok((dx, Some(dw), Some(db)))
    }
}

/// The three raw kernels (no autograd) on one geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Job {
    /// `(x, w) → conv(x, w)`.
    Forward,
    /// `(dy, w) → dx`.
    BackwardInput,
    /// `(x, dy) → dw`.
    BackwardWeight,
}

/// A raw kernel as a custom op without backward (used by [`ConvOp`]'s backward and by the benches).
#[derive(Debug, Clone, Copy)]
pub struct Kernel {
    /// Which kernel.
    pub job: Job,
    /// Its geometry.
    pub geom: ConvGeom,
}

impl Kernel {
    fn run<T: Real>(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let g = &self.geom;
        let a = elems::<T>(s1, l1)?;
        let b = elems::<T>(s2, l2)?;
        let (nx, ny, nw) = g.sizes();
        let (la, lb, lo, dims) = match self.job {
            Job::Forward => (nx, nw, ny, [g.n, g.cout, g.ho, g.wo]),
            Job::BackwardInput => (ny, nw, nx, [g.n, g.cin, g.h, g.w]),
            Job::BackwardWeight => (nx, ny, nw, [g.cout, g.cin, g.k, g.k]),
        };
        if a.len() != la || b.len() != lb {
            candle_core::bail!(
                "kinseg-conv kernel {:?}: operand sizes {} and {} for {:?}",
                self.job,
                a.len(),
                b.len(),
                g
            );
        }
        let mut o = vec![T::zero(); lo];
        match self.job {
            Job::Forward => conv_forward(g, &a, &b, &mut o),
            Job::BackwardInput => conv_backward_input(g, &a, &b, &mut o),
            Job::BackwardWeight => conv_backward_weight(g, &a, &b, &mut o),
        }
        Ok(out(o, dims.to_vec()))
    }
}

impl CustomOp2 for Kernel {
    fn name(&self) -> &'static str {
        "kinseg-conv-kernel"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        match s1 {
            CpuStorage::F32(_) => self.run::<f32>(s1, l1, s2, l2),
            CpuStorage::F64(_) => self.run::<f64>(s1, l1, s2, l2),
            _ => candle_core::bail!("kinseg-conv-kernel: f32 or f64 only"),
        }
    }
}

/// Per-channel sums over batch and space of an N×C×H×W tensor (the bias gradient).
#[derive(Debug, Clone, Copy)]
pub struct BiasGrad;

impl CustomOp1 for BiasGrad {
    fn name(&self) -> &'static str {
        "kinseg-bias-grad"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        fn run<T: Real>(s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
            let [n, c, h, w] = dims4(l.dims(), "bias gradient")?;
            let v = elems::<T>(s, l)?;
            Ok(out(channel_sums(&v, n, c, h * w), c))
        }
        dispatch!(s, "kinseg-bias-grad", run, s, l)
    }
}

/// `conv2d` / `conv_transpose2d` (+ bias, + ReLU) through the fast kernels, differentiable in every input.
/// For f32 / f64 CPU tensors only (see [`super::supported`]).
pub fn conv(x: &Tensor, w: &Tensor, b: Option<&Tensor>, spec: ConvSpec) -> Result<Tensor> {
    match b {
        Some(b) => x.apply_op3(w, b, ConvOp(spec)),
        None => x.apply_op2(w, ConvOp(spec)),
    }
}
