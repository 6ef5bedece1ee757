//! Convolution and transposed convolution on the CPU: packed im2col / col2im around a GEMM.
//!
//! One geometry ([`ConvGeom`]: an N×Cin×H×W input, Cout×Cin×k×k weight, stride, padding, N×Cout×Ho×Wo
//! output) and three kernels serve both layer kinds:
//! - `conv_forward`: `Y[n] = W · im2col(X[n])`;
//! - `conv_backward_input`: `dX[n] = col2im(Wᵀ · dY[n])`, which is also the transposed convolution's forward;
//! - `conv_backward_weight`: `dW = Σₙ dY[n] · im2col(X[n])ᵀ`, also the transposed convolution's weight
//!   gradient with the roles of input and output swapped.
//!
//! A transposed convolution `ConvT(x; W)` with weight Cin_T×Cout_T×k×k is the input gradient of the
//! convolution from its output (Cout_T channels, H_out = (H_in − 1)·s − 2p + k) to its input (Cin_T
//! channels), whose Cout×Cin×k×k weight has exactly the same memory layout; its input gradient is that
//! convolution's forward. 1×1 stride-1 convolutions skip im2col (a plain matrix multiply). im2col works in
//! chunks of output rows (at most `CHUNK_ELEMS` elements, so the buffer stays in cache and is reused from
//! a pool); each chunk is filled in parallel over channels and multiplied by `gemm` on rayon's threads.
//! Any size, stride and padding works, including H and W that need different output padding (8×9, stride 2),
//! where candle 0.11.1's own backward fails.
//!
//! Stride-1 f32 layers with few output channels skip im2col in the forward pass: `direct` computes each output
//! with the same chain of fused multiply-adds as the GEMM (tested bit for bit), reading a zero-padded copy of
//! the input. A transposed convolution's backward pass fills each im2col chunk of its output gradient once for
//! both of its gradients (`conv_forward_and_weight_grad`).
//!
//! The kernels live in `kernels` and `direct`; this module wraps them as differentiable candle ops (`ConvOp`) and raw
//! ops for the backward pass and the benches ([`Kernel`], `BiasGrad`).

mod direct;
mod kernels;

use candle_core::{
    CpuStorage, CustomOp1, CustomOp2, CustomOp3, DType, Layout, Result, Shape, Tensor,
};

use super::{elems, out, relu_grad, with_cpu_elems, Real};

pub use kernels::ConvGeom;
#[cfg(test)]
pub(crate) use kernels::CHUNK_ELEMS;
pub(crate) use kernels::{
    bias_relu, channel_sums, conv_backward_input, conv_backward_weight, conv_forward,
    conv_forward_and_weight_grad,
};

/// Convolution or transposed convolution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum ConvKind {
    /// `nn.Conv2d`: weight Cout×Cin×k×k.
    Conv,
    /// `nn.ConvTranspose2d` (output padding 0): weight Cin×Cout×k×k.
    Transposed,
}

/// A convolution layer's hyper-parameters; `relu` fuses a ReLU after the bias.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct ConvSpec {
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
            ConvKind::Transposed if need_dx => {
                let (dx, dw) = transposed_grads(&geom, &g, w, x)?;
                (Some(dx), dw)
            }
            ConvKind::Transposed => (None, g.apply_op2_no_bwd(x, &k(Job::BackwardWeight))?),
        };
        Ok((dx, dw, g))
    }
}

/// A transposed convolution's input and weight gradients from its (masked) output gradient `g`, its
/// weight `w` and its input `x`: the underlying convolution's forward of `g` and weight gradient with `x` as
/// its output gradient, through [`conv_forward_and_weight_grad`] (one im2col of `g` for both).
fn transposed_grads(
    geom: &ConvGeom,
    g: &Tensor,
    w: &Tensor,
    x: &Tensor,
) -> Result<(Tensor, Tensor)> {
    fn run<T: Real>(
        geom: &ConvGeom,
        g: &Tensor,
        w: &Tensor,
        x: &Tensor,
    ) -> Result<(Tensor, Tensor)> {
        let (_, ny, nw) = geom.sizes();
        let (mut dx, mut dw) = (vec![T::zero(); ny], vec![T::zero(); nw]);
        with_cpu_elems::<T, _>(g, |gs| {
            with_cpu_elems::<T, _>(w, |ws| {
                with_cpu_elems::<T, _>(x, |xs| {
                    conv_forward_and_weight_grad(geom, gs, ws, xs, &mut dx, &mut dw)
                })
            })
        })???;
        let dev = x.device();
        Ok((
            Tensor::from_vec(dx, x.dims(), dev)?,
            Tensor::from_vec(dw, w.dims(), dev)?,
        ))
    }
    if g.dims() != [geom.n, geom.cin, geom.h, geom.w] || x.elem_count() != geom.sizes().1 {
        candle_core::bail!(
            "kinseg-conv-transpose: gradient {:?} and input {:?} do not fit {geom:?}",
            g.dims(),
            x.dims()
        );
    }
    match g.dtype() {
        DType::F32 => run::<f32>(geom, g, w, x),
        DType::F64 => run::<f64>(geom, g, w, x),
        d => candle_core::bail!("kinseg-conv-transpose: f32 or f64 only, got {d:?}"),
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
pub(crate) struct ConvOp(pub ConvSpec);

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

/// A raw kernel as a custom op without backward (used by `ConvOp`'s backward and by the benches).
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
pub(crate) struct BiasGrad;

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
pub(crate) fn conv(x: &Tensor, w: &Tensor, b: Option<&Tensor>, spec: ConvSpec) -> Result<Tensor> {
    match b {
        Some(b) => x.apply_op3(w, b, ConvOp(spec)),
        None => x.apply_op2(w, ConvOp(spec)),
    }
}
