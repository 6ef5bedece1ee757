//! Max-pooling `nn.MaxPool2d(k, stride, padding)` (floor mode) with PyTorch's semantics: padding is −∞ (the
//! window covers only real elements) and the gradient of each window goes to its first maximum in row-major
//! order. (candle 0.11.1's `max_pool2d` backward divides the gradient by k², and it has no padding.)

use candle_core::{CpuStorage, CustomOp1, CustomOp2, Layout, Result, Shape, Tensor};
use rayon::prelude::*;

use super::conv::dispatch;
use super::{elems, out, Real, PAR_MIN};

/// The max-pool op (`k`, `stride`, `pad`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct MaxPool {
    /// Window size.
    pub k: usize,
    /// Stride.
    pub stride: usize,
    /// Padding (−∞) on every side.
    pub pad: usize,
}

struct Dims {
    planes: usize,
    h: usize,
    w: usize,
    ho: usize,
    wo: usize,
}

impl MaxPool {
    fn dims(&self, d: &[usize]) -> Result<Dims> {
        let &[n, c, h, w] = d else {
            candle_core::bail!("max-pool: N×C×H×W input, got {d:?}");
        };
        if self.k == 0
            || self.stride == 0
            || 2 * self.pad > self.k
            || h + 2 * self.pad < self.k
            || w + 2 * self.pad < self.k
        {
            candle_core::bail!(
                "max-pool: window {}/{} pad {} on {h}×{w}",
                self.k,
                self.stride,
                self.pad
            );
        }
        Ok(Dims {
            planes: n * c,
            h,
            w,
            ho: (h + 2 * self.pad - self.k) / self.stride + 1,
            wo: (w + 2 * self.pad - self.k) / self.stride + 1,
        })
    }

    /// The valid input range of window `o` along an axis of length `len`.
    fn window(&self, o: usize, len: usize) -> (usize, usize) {
        let start = (o * self.stride) as isize - self.pad as isize;
        let lo = start.max(0) as usize;
        let hi = ((start + self.k as isize).max(0) as usize).min(len);
        (lo, hi)
    }

    /// Index (within the plane) of the first maximum of window (oy, ox).
    fn argmax<T: Real>(&self, p: &[T], d: &Dims, oy: usize, ox: usize) -> usize {
        let (y0, y1) = self.window(oy, d.h);
        let (x0, x1) = self.window(ox, d.w);
        let mut best = y0 * d.w + x0;
        let mut bv = p[best];
        for y in y0..y1 {
            for x in x0..x1 {
                let v = p[y * d.w + x];
                if v > bv {
                    bv = v;
                    best = y * d.w + x;
                }
            }
        }
        best
    }

    /// Whether this is the 2×2 stride-2 unpadded window (TernausNet's pools), which has a fast path.
    fn is_2x2(&self) -> bool {
        self.k == 2 && self.stride == 2 && self.pad == 0
    }

    fn fwd<T: Real>(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        let d = self.dims(l.dims())?;
        let x = elems::<T>(s, l)?;
        let (pi, po) = (d.h * d.w, d.ho * d.wo);
        let mut y = vec![T::zero(); d.planes * po];
        let min_len = (PAR_MIN / pi.max(1)).max(1);
        y.par_chunks_mut(po.max(1))
            .zip(x.par_chunks(pi.max(1)))
            .with_min_len(min_len)
            .for_each(|(yp, xp)| {
                if self.is_2x2() {
                    pool_2x2(xp, &d, |oy, ox, _, v| yp[oy * d.wo + ox] = v);
                    return;
                }
                for oy in 0..d.ho {
                    for ox in 0..d.wo {
                        yp[oy * d.wo + ox] = xp[self.argmax(xp, &d, oy, ox)];
                    }
                }
            });
        let mut dims = l.dims().to_vec();
        dims[2] = d.ho;
        dims[3] = d.wo;
        Ok(out(y, dims))
    }
}

/// Visits every 2×2 stride-2 window of one plane: `f(oy, ox, index of its first maximum, that maximum)`, the
/// maximum chosen as [`MaxPool::argmax`] chooses it (row-major, replaced only by a strictly larger value).
fn pool_2x2<T: Real>(xp: &[T], d: &Dims, mut f: impl FnMut(usize, usize, usize, T)) {
    for oy in 0..d.ho {
        let (o0, o1) = (2 * oy * d.w, (2 * oy + 1) * d.w);
        let (r0, r1) = (&xp[o0..o0 + d.w], &xp[o1..o1 + d.w]);
        for ox in 0..d.wo {
            let x0 = 2 * ox;
            let (mut i, mut m) = (o0 + x0, r0[x0]);
            if r0[x0 + 1] > m {
                (i, m) = (o0 + x0 + 1, r0[x0 + 1]);
            }
            if r1[x0] > m {
                (i, m) = (o1 + x0, r1[x0]);
            }
            if r1[x0 + 1] > m {
                (i, m) = (o1 + x0 + 1, r1[x0 + 1]);
            }
            f(oy, ox, i, m);
        }
    }
}

impl CustomOp1 for MaxPool {
    fn name(&self) -> &'static str {
        "kinseg-max-pool"
    }

    fn cpu_fwd(&self, s: &CpuStorage, l: &Layout) -> Result<(CpuStorage, Shape)> {
        match s {
            CpuStorage::F32(_) => self.fwd::<f32>(s, l),
            CpuStorage::F64(_) => self.fwd::<f64>(s, l),
            _ => candle_core::bail!("kinseg-max-pool: f32 or f64 only"),
        }
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        Ok(Some(arg.apply_op2_no_bwd(grad, &MaxPoolGrad(*self))?))
    }
}

/// `(x, dy) → dx` of [`MaxPool`].
struct MaxPoolGrad(MaxPool);

impl CustomOp2 for MaxPoolGrad {
    fn name(&self) -> &'static str {
        "kinseg-max-pool-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        fn run<T: Real>(
            op: &MaxPool,
            s1: &CpuStorage,
            l1: &Layout,
            s2: &CpuStorage,
            l2: &Layout,
        ) -> Result<(CpuStorage, Shape)> {
            let d = op.dims(l1.dims())?;
            let x = elems::<T>(s1, l1)?;
            let g = elems::<T>(s2, l2)?;
            let (pi, po) = (d.h * d.w, d.ho * d.wo);
            if g.len() != d.planes * po {
                candle_core::bail!(
                    "max-pool gradient: {:?} for input {:?}",
                    l2.dims(),
                    l1.dims()
                );
            }
            let mut dx = vec![T::zero(); x.len()];
            let min_len = (PAR_MIN / pi.max(1)).max(1);
            dx.par_chunks_mut(pi.max(1))
                .zip(x.par_chunks(pi.max(1)).zip(g.par_chunks(po.max(1))))
                .with_min_len(min_len)
                .for_each(|(dp, (xp, gp))| {
                    if op.is_2x2() {
                        // One window per input element: `0 + g`, as the general path adds it to zero.
                        pool_2x2(xp, &d, |oy, ox, i, _| {
                            dp[i] = T::zero() + gp[oy * d.wo + ox]
                        });
                        return;
                    }
                    for oy in 0..d.ho {
                        for ox in 0..d.wo {
                            dp[op.argmax(xp, &d, oy, ox)] += gp[oy * d.wo + ox];
                        }
                    }
                });
            Ok(out(dx, l1.shape().clone()))
        }
        dispatch!(s1, "kinseg-max-pool-grad", run, &self.0, s1, l1, s2, l2)
    }
}

/// Max-pools an N×C×H×W f32/f64 CPU tensor (differentiable).
pub(crate) fn max_pool(x: &Tensor, k: usize, stride: usize, pad: usize) -> Result<Tensor> {
    x.apply_op1(MaxPool { k, stride, pad })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 2×2 fast path picks the window element the general path picks, on planes with ties, NaN, ±0 and
    /// ±∞, of even and odd sizes (floor mode drops the last row or column).
    #[test]
    fn the_2x2_path_picks_what_the_general_path_picks() {
        let op = MaxPool {
            k: 2,
            stride: 2,
            pad: 0,
        };
        let pool = [
            1.0f32,
            -0.0,
            0.0,
            f32::NAN,
            1.0,
            f32::INFINITY,
            -2.0,
            f32::NEG_INFINITY,
            3.0,
        ];
        let mut windows = 0;
        for (h, w) in [(2, 2), (4, 6), (5, 7), (3, 2)] {
            let d = op.dims(&[1, 1, h, w]).unwrap();
            for seed in 0..50usize {
                let xp: Vec<f32> = (0..h * w)
                    .map(|i| pool[(i * 7 + seed * 13 + i * i * seed) % pool.len()])
                    .collect();
                pool_2x2(&xp, &d, |oy, ox, i, v| {
                    let want = op.argmax(&xp, &d, oy, ox);
                    assert_eq!(i, want, "{h}×{w} seed {seed} window ({oy}, {ox})");
                    assert_eq!(v.to_bits(), xp[want].to_bits());
                    windows += 1;
                });
            }
        }
        // 50 planes each of 1 + 6 + 6 + 1 windows.
        assert_eq!(windows, 50 * 14);
    }
}
