//! Adam's update as one in-place pass over a weight, its gradient and its two moments.
//!
//! candle-nn's `AdamW::step` (and [`crate::optim::Adam`] on other devices) takes eleven element-wise tensor
//! operations per weight, each allocating and writing a new tensor, then copies three of them back into the
//! variables. Here the same operations run in the same order on each element (f32 or f64 arithmetic, the
//! f64 coefficients rounded to the element type exactly as candle's `affine` rounds them, no fused
//! multiply-add), so the weights and moments are bit for bit those of `AdamW`, written in place, in parallel
//! over fixed chunks (element-wise: the result does not depend on the thread count).

use std::sync::Mutex;

use candle_core::{bail, CpuStorage, InplaceOp2, Layout, Result};
use rayon::prelude::*;

use super::Real;

/// Elements per parallel task (below this the update runs on the calling thread).
const CHUNK: usize = 1 << 14;

/// The scalars of one Adam step (f64, as the optimiser computes them).
#[derive(Debug, Clone, Copy)]
pub(crate) struct AdamCoefs {
    /// First-moment decay β₁.
    pub beta1: f64,
    /// Second-moment decay β₂.
    pub beta2: f64,
    /// Denominator offset ε.
    pub eps: f64,
    /// Learning rate.
    pub lr: f64,
    /// The weights' decay factor 1 − lr·λ (1 without weight decay).
    pub decay: f64,
    /// Bias correction of the first moment, 1 / (1 − β₁ᵗ).
    pub scale_m: f64,
    /// Bias correction of the second moment, 1 / (1 − β₂ᵗ).
    pub scale_v: f64,
}

/// One Adam step on slices of equal length: `theta`, `m` and `v` are updated in place from `g`.
///
/// # Panics
/// If the lengths differ (a bug in the caller).
pub(crate) fn adam_update<T: Real>(
    theta: &mut [T],
    g: &[T],
    m: &mut [T],
    v: &mut [T],
    c: &AdamCoefs,
) {
    assert!(
        theta.len() == g.len() && m.len() == g.len() && v.len() == g.len(),
        "adam_update: lengths differ"
    );
    // candle's `x * f` is `affine(f, 0)`, i.e. `x * T(f) + T(0)`; `x + f` is `affine(1, f)`.
    let t = |x: f64| T::from_f64(x);
    let (b1, ob1, b2, ob2) = (t(c.beta1), t(1.0 - c.beta1), t(c.beta2), t(1.0 - c.beta2));
    let (sm, sv, decay, lr, eps) = (t(c.scale_m), t(c.scale_v), t(c.decay), t(c.lr), t(c.eps));
    let (zero, one) = (T::zero(), T::one());
    let run = |th: &mut [T], g: &[T], m: &mut [T], v: &mut [T]| {
        for i in 0..g.len() {
            let gi = g[i];
            let next_m = (m[i] * b1 + zero) + (gi * ob1 + zero);
            let next_v = (v[i] * b2 + zero) + ((gi * gi) * ob2 + zero);
            let m_hat = next_m * sm + zero;
            let v_hat = next_v * sv + zero;
            let next_theta = th[i] * decay + zero;
            let adjusted = m_hat / (v_hat.sqrt() * one + eps);
            th[i] = next_theta - (adjusted * lr + zero);
            m[i] = next_m;
            v[i] = next_v;
        }
    };
    if g.len() <= CHUNK {
        run(theta, g, m, v);
    } else {
        theta
            .par_chunks_mut(CHUNK)
            .zip(g.par_chunks(CHUNK))
            .zip(m.par_chunks_mut(CHUNK))
            .zip(v.par_chunks_mut(CHUNK))
            .for_each(|(((th, g), m), v)| run(th, g, m, v));
    }
}

/// The in-place op over a weight (the destination) and its gradient, carrying the moments.
pub(crate) struct AdamStep<'a, T> {
    /// The step's scalars.
    pub coefs: AdamCoefs,
    /// The first and second moments, as long as the weight.
    pub moments: Mutex<(&'a mut [T], &'a mut [T])>,
}

impl<T: Real> InplaceOp2 for AdamStep<'_, T> {
    fn name(&self) -> &'static str {
        "kinseg-adam"
    }

    fn cpu_fwd(
        &self,
        s1: &mut CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<()> {
        let (Some((a, b)), Some((c, d))) = (l1.contiguous_offsets(), l2.contiguous_offsets())
        else {
            bail!("kinseg-adam: the weight and its gradient must be contiguous");
        };
        let Some(theta) = T::storage_mut(s1) else {
            bail!("kinseg-adam: the weight is not {:?}", T::DTYPE);
        };
        let g = &s2.as_slice::<T>()?[c..d];
        let mut moments = self.moments.lock().unwrap_or_else(|e| e.into_inner());
        let (m, v) = &mut *moments;
        if b - a != g.len() || m.len() != g.len() || v.len() != g.len() {
            bail!(
                "kinseg-adam: {} weights, {} gradients, {} and {} moments",
                b - a,
                g.len(),
                m.len(),
                v.len()
            );
        }
        adam_update(&mut theta[a..b], g, m, v, &self.coefs);
        Ok(())
    }
}
