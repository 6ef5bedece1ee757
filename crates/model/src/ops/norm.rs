//! Batch norm over N×C×H×W, fused with an optional residual addition and ReLU:
//! `y = relu?(γ·(x − μ)/√(σ² + ε) + β + residual)`.
//!
//! In training mode μ and σ² are the batch statistics (biased variance, as PyTorch normalises with) and the
//! backward is the exact one through them; in eval mode they are the running statistics, constants. The
//! statistics are computed by [`batch_stats`] (two passes, f64 accumulation) before the op, which receives
//! them as plain numbers; the running-statistics update is the caller's ([`crate::layers::BatchNorm2d`]).
//! γ and β enter as one tensor `[γ; β]` of 2C elements so that the op has at most three inputs.

use candle_core::{CpuStorage, CustomOp2, CustomOp3, DType, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

use super::{elems, out, relu_grad, with_cpu_elems, Real, PAR_MIN};

fn nchw(d: &[usize]) -> Result<(usize, usize, usize)> {
    match *d {
        [n, c, h, w] => Ok((n, c, h * w)),
        [n, c] => Ok((n, c, 1)),
        _ => candle_core::bail!("batch norm: N×C×H×W or N×C input, got {d:?}"),
    }
}

fn stats_of<T: Real>(x: &[T], n: usize, c: usize, plane: usize) -> (Vec<f64>, Vec<f64>) {
    let m = (n * plane).max(1) as f64;
    (0..c)
        .into_par_iter()
        .map(|ch| {
            let planes = || (0..n).map(move |i| &x[(i * c + ch) * plane..][..plane]);
            let mean = planes().map(super::sum).sum::<f64>() / m;
            let mt = T::from_f64(mean);
            let mut ss = 0.0f64;
            for p in planes() {
                for block in p.chunks(4096) {
                    let mut lanes = [T::zero(); 16];
                    let mut it = block.chunks_exact(16);
                    for ch16 in &mut it {
                        for (l, &v) in lanes.iter_mut().zip(ch16) {
                            let d = v - mt;
                            *l += d * d;
                        }
                    }
                    ss += it
                        .remainder()
                        .iter()
                        .map(|&v| (v.to_f64() - mean).powi(2))
                        .sum::<f64>();
                    ss += lanes.iter().map(|v| v.to_f64()).sum::<f64>();
                }
            }
            (mean, ss / m)
        })
        .unzip()
}

/// `Σ g·(x − μ)` in a fixed order (16 lanes per block of 4096, f64 across blocks).
fn dot_centered<T: Real>(g: &[T], x: &[T], mu: f64) -> f64 {
    let mt = T::from_f64(mu);
    let mut total = 0.0f64;
    for (bg, bx) in g.chunks(4096).zip(x.chunks(4096)) {
        let mut lanes = [T::zero(); 16];
        let mut ig = bg.chunks_exact(16);
        let mut ix = bx.chunks_exact(16);
        for (cg, cx) in (&mut ig).zip(&mut ix) {
            for i in 0..16 {
                lanes[i] += cg[i] * (cx[i] - mt);
            }
        }
        total += ig
            .remainder()
            .iter()
            .zip(ix.remainder())
            .map(|(g, x)| g.to_f64() * (x.to_f64() - mu))
            .sum::<f64>();
        total += lanes.iter().map(|v| v.to_f64()).sum::<f64>();
    }
    total
}

/// Per-channel batch mean and biased variance of an N×C×H×W (or N×C) CPU tensor, and the count per channel.
pub(crate) fn batch_stats(x: &Tensor) -> Result<(Vec<f64>, Vec<f64>, usize)> {
    let (n, c, plane) = nchw(x.dims())?;
    let (m, v) = match x.dtype() {
        DType::F32 => with_cpu_elems::<f32, _>(x, |s| stats_of(s, n, c, plane))?,
        DType::F64 => with_cpu_elems::<f64, _>(x, |s| stats_of(s, n, c, plane))?,
        d => candle_core::bail!("batch norm: f32 or f64 only, got {d:?}"),
    };
    Ok((m, v, n * plane))
}

/// The fused batch-norm op: `(x, [γ; β])` or `(x, [γ; β], residual)`.
#[derive(Debug, Clone)]
pub(crate) struct BnOp {
    /// Batch statistics (exact backward through them) rather than running ones.
    pub train: bool,
    /// Apply ReLU to the output.
    pub relu: bool,
    /// Per-channel mean used for normalising.
    pub mean: Vec<f64>,
    /// Per-channel `1/√(σ² + ε)`.
    pub invstd: Vec<f64>,
}

impl BnOp {
    fn fwd<T: Real>(
        &self,
        x: (&CpuStorage, &Layout),
        gb: (&CpuStorage, &Layout),
        res: Option<(&CpuStorage, &Layout)>,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, c, plane) = nchw(x.1.dims())?;
        let xs = elems::<T>(x.0, x.1)?;
        let gbs = elems::<T>(gb.0, gb.1)?;
        if gbs.len() != 2 * c || self.mean.len() != c || self.invstd.len() != c {
            candle_core::bail!("batch norm: parameters do not fit {c} channels");
        }
        let rs = match res {
            Some((s, l)) => {
                if l.dims() != x.1.dims() {
                    candle_core::bail!("batch norm: residual {:?} for {:?}", l.dims(), x.1.dims());
                }
                Some(elems::<T>(s, l)?)
            }
            None => None,
        };
        let (a, b) = self.affine(&gbs, c);
        let mut y = vec![T::zero(); xs.len()];
        let relu = self.relu;
        let min_len = (PAR_MIN / plane.max(1)).max(1);
        y.par_chunks_mut(plane.max(1))
            .enumerate()
            .with_min_len(min_len)
            .for_each(|(i, yp)| {
                let ch = i % c;
                let (a, b) = (a[ch], b[ch]);
                let xp = &xs[i * plane..][..plane];
                match &rs {
                    Some(r) => {
                        let rp = &r[i * plane..][..plane];
                        for ((y, &x), &r) in yp.iter_mut().zip(xp).zip(rp) {
                            let t = x * a + b + r;
                            *y = if relu && t <= T::zero() { T::zero() } else { t };
                        }
                    }
                    None => {
                        for (y, &x) in yp.iter_mut().zip(xp) {
                            let t = x * a + b;
                            *y = if relu && t <= T::zero() { T::zero() } else { t };
                        }
                    }
                }
            });
        let _ = n;
        Ok(out(y, x.1.shape().clone()))
    }

    /// Per channel `a = γ·invstd`, `b = β − μ·a`.
    fn affine<T: Real>(&self, gb: &[T], c: usize) -> (Vec<T>, Vec<T>) {
        (0..c)
            .map(|ch| {
                let a = gb[ch].to_f64() * self.invstd[ch];
                (
                    T::from_f64(a),
                    T::from_f64(gb[c + ch].to_f64() - self.mean[ch] * a),
                )
            })
            .unzip()
    }

    fn cpu<T: Real>(
        &self,
        x: (&CpuStorage, &Layout),
        gb: (&CpuStorage, &Layout),
        res: Option<(&CpuStorage, &Layout)>,
    ) -> Result<(CpuStorage, Shape)> {
        self.fwd::<T>(x, gb, res)
    }

    /// Gradients for x and [γ; β] given the gradient `g` after the ReLU mask.
    fn grads(&self, x: &Tensor, gb: &Tensor, g: &Tensor) -> Result<(Tensor, Tensor)> {
        let (n, c, plane) = nchw(x.dims())?;
        let m = (n * plane).max(1) as f64;
        let gb_host: Vec<f64> = gb.to_dtype(DType::F64)?.flatten_all()?.to_vec1()?;
        // Σg and Σg·x̂ per channel.
        fn sums<T: Real>(
            op: &BnOp,
            x: &Tensor,
            g: &Tensor,
            n: usize,
            c: usize,
            plane: usize,
        ) -> Result<(Vec<f64>, Vec<f64>)> {
            with_cpu_elems::<T, _>(x, |xs| {
                with_cpu_elems::<T, _>(g, |gs| {
                    (0..c)
                        .into_par_iter()
                        .map(|ch| {
                            let mut sg = 0.0;
                            let mut sgx = 0.0;
                            for i in 0..n {
                                let off = (i * c + ch) * plane;
                                let gp = &gs[off..][..plane];
                                let xp = &xs[off..][..plane];
                                let s = super::sum(gp);
                                sg += s;
                                sgx += dot_centered(gp, xp, op.mean[ch]);
                            }
                            (sg, sgx * op.invstd[ch])
                        })
                        .unzip()
                })
            })?
        }
        let (sg, sgx) = match x.dtype() {
            DType::F32 => sums::<f32>(self, x, g, n, c, plane)?,
            DType::F64 => sums::<f64>(self, x, g, n, c, plane)?,
            d => candle_core::bail!("batch norm: f32 or f64 only, got {d:?}"),
        };
        let mut dgb = sgx.clone();
        dgb.extend_from_slice(&sg);
        let dgb = Tensor::from_vec(dgb, 2 * c, x.device())?.to_dtype(x.dtype())?;
        let coef = BnInputGrad {
            train: self.train,
            a: (0..c).map(|ch| gb_host[ch] * self.invstd[ch]).collect(),
            mean: self.mean.clone(),
            invstd: self.invstd.clone(),
            mean_g: sg.iter().map(|s| s / m).collect(),
            mean_gx: sgx.iter().map(|s| s / m).collect(),
        };
        let dx = x.apply_op2_no_bwd(g, &coef)?;
        Ok((dx, dgb))
    }
}

impl CustomOp2 for BnOp {
    fn name(&self) -> &'static str {
        "kinseg-batch-norm"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        match s1 {
            CpuStorage::F32(_) => self.cpu::<f32>((s1, l1), (s2, l2), None),
            CpuStorage::F64(_) => self.cpu::<f64>((s1, l1), (s2, l2), None),
            _ => candle_core::bail!("kinseg-batch-norm: f32 or f64 only"),
        }
    }

    fn bwd(
        &self,
        x: &Tensor,
        gb: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let g = if self.relu {
            relu_grad(grad, res)?
        } else {
            grad.clone()
        };
        let (dx, dgb) = self.grads(x, gb, &g)?;
        Ok((Some(dx), Some(dgb)))
    }
}

impl CustomOp3 for BnOp {
    fn name(&self) -> &'static str {
        "kinseg-batch-norm-add"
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
            CpuStorage::F32(_) => self.cpu::<f32>((s1, l1), (s2, l2), Some((s3, l3))),
            CpuStorage::F64(_) => self.cpu::<f64>((s1, l1), (s2, l2), Some((s3, l3))),
            _ => candle_core::bail!("kinseg-batch-norm: f32 or f64 only"),
        }
    }

    fn bwd(
        &self,
        x: &Tensor,
        gb: &Tensor,
        _residual: &Tensor,
        res: &Tensor,
        grad: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let g = if self.relu {
            relu_grad(grad, res)?
        } else {
            grad.clone()
        };
        let (dx, dgb) = self.grads(x, gb, &g)?;
        Ok((Some(dx), Some(dgb), Some(g)))
    }
}

/// `(x, g) → dx`: the batch-norm input gradient, `a·(g − mean(g) − x̂·mean(g·x̂))` in training mode, `a·g` in
/// eval mode (a = γ·invstd, x̂ = (x − μ)·invstd).
#[derive(Debug, Clone)]
struct BnInputGrad {
    train: bool,
    a: Vec<f64>,
    mean: Vec<f64>,
    invstd: Vec<f64>,
    mean_g: Vec<f64>,
    mean_gx: Vec<f64>,
}

impl BnInputGrad {
    fn run<T: Real>(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (_, c, plane) = nchw(l1.dims())?;
        if l1.dims() != l2.dims() {
            candle_core::bail!(
                "batch-norm gradient: shapes {:?} and {:?}",
                l1.dims(),
                l2.dims()
            );
        }
        let xs = elems::<T>(s1, l1)?;
        let gs = elems::<T>(s2, l2)?;
        let mut dx = vec![T::zero(); xs.len()];
        let min_len = (PAR_MIN / plane.max(1)).max(1);
        dx.par_chunks_mut(plane.max(1))
            .enumerate()
            .with_min_len(min_len)
            .for_each(|(i, dp)| {
                let ch = i % c;
                let gp = &gs[i * plane..][..plane];
                let a = T::from_f64(self.a[ch]);
                if self.train {
                    // dx = a·(g − mean_g) − a·mean_gx·invstd·(x − μ).
                    let c1 = T::from_f64(self.a[ch] * self.mean_gx[ch] * self.invstd[ch]);
                    let (mg, mu) = (T::from_f64(self.mean_g[ch]), T::from_f64(self.mean[ch]));
                    let xp = &xs[i * plane..][..plane];
                    for ((d, &g), &x) in dp.iter_mut().zip(gp).zip(xp) {
                        *d = a * (g - mg) - c1 * (x - mu);
                    }
                } else {
                    for (d, &g) in dp.iter_mut().zip(gp) {
                        *d = a * g;
                    }
                }
            });
        Ok(out(dx, l1.shape().clone()))
    }
}

impl CustomOp2 for BnInputGrad {
    fn name(&self) -> &'static str {
        "kinseg-batch-norm-grad"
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
            _ => candle_core::bail!("kinseg-batch-norm-grad: f32 or f64 only"),
        }
    }
}

/// Applies the fused batch norm: `relu?(γ·(x − mean)·invstd + β + residual)`, `gb = [γ; β]`.
pub(crate) fn batch_norm(
    x: &Tensor,
    gb: &Tensor,
    residual: Option<&Tensor>,
    op: BnOp,
) -> Result<Tensor> {
    match residual {
        Some(r) => x.apply_op3(gb, r, op),
        None => x.apply_op2(gb, op),
    }
}
