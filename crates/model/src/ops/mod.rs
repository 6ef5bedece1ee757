//! Fast CPU kernels as candle custom ops (SPEC §7: candle 0.11.1's direct-loop transposed convolution, its
//! im2col copies, its composed batch norm and its single-threaded element-wise passes made a training step
//! 4–7× slower than PyTorch's).
//!
//! - [`conv`]: convolution and transposed convolution (forward, input, weight and bias gradients) as packed
//!   im2col / col2im around the `gemm` crate's matrix multiply (AVX2/FMA or AVX-512 chosen at run time), 1×1
//!   stride-1 convolutions as a plain matrix multiply, bias and ReLU fused into the output pass; stride-1
//!   layers with at most 16 output channels through a direct AVX2/FMA kernel with the GEMM's bits
//!   (`conv::direct`), and a transposed convolution's two gradients from one im2col.
//! - `norm`: batch norm (train mode: batch statistics, exact backward; eval mode: running statistics) fused
//!   with an optional residual addition and ReLU.
//! - `adam`: Adam's update fused into one in-place pass over a weight, its gradient and its moments.
//! - `pool`: max-pooling with PyTorch's −∞ padding and gradient (to the first maximum of each window).
//!
//! Every op works on f32 and f64 CPU tensors (f64 so that the finite-difference tests run through the same
//! kernels) and is deterministic: every reduction has a fixed order, independent of the thread count. The
//! layers in [`crate::layers`] call these ops only for CPU tensors; on other devices they use candle's own
//! kernels, so CUDA builds are unchanged.

pub(crate) mod adam;
pub mod conv;
pub(crate) mod norm;
pub(crate) mod pool;

use std::borrow::Cow;
use std::sync::Mutex;

use candle_core::{CpuStorage, Layout, Result, Shape, Tensor, WithDType};
use rayon::prelude::*;

/// The element types the kernels support (f32 and f64).
pub(crate) trait Real: WithDType + Default {
    /// The scratch-buffer pool of this type.
    fn pool() -> &'static Mutex<Vec<Vec<Self>>>;
    /// The square root (IEEE, correctly rounded).
    fn sqrt(self) -> Self;
    /// The elements of a CPU storage of this type, mutable (`None` for another type).
    fn storage_mut(s: &mut CpuStorage) -> Option<&mut [Self]>;
    /// The slice as f32 (`None` for f64): the kernels that exist for f32 only.
    fn as_f32(s: &[Self]) -> Option<&[f32]>;
    /// The slice as mutable f32 (`None` for f64).
    fn as_f32_mut(s: &mut [Self]) -> Option<&mut [f32]>;
}

static POOL_F32: Mutex<Vec<Vec<f32>>> = Mutex::new(Vec::new());
static POOL_F64: Mutex<Vec<Vec<f64>>> = Mutex::new(Vec::new());

impl Real for f32 {
    fn pool() -> &'static Mutex<Vec<Vec<Self>>> {
        &POOL_F32
    }
    fn sqrt(self) -> Self {
        f32::sqrt(self)
    }
    fn storage_mut(s: &mut CpuStorage) -> Option<&mut [Self]> {
        match s {
            CpuStorage::F32(v) => Some(v),
            _ => None,
        }
    }
    fn as_f32(s: &[Self]) -> Option<&[f32]> {
        Some(s)
    }
    fn as_f32_mut(s: &mut [Self]) -> Option<&mut [f32]> {
        Some(s)
    }
}

impl Real for f64 {
    fn pool() -> &'static Mutex<Vec<Vec<Self>>> {
        &POOL_F64
    }
    fn sqrt(self) -> Self {
        f64::sqrt(self)
    }
    fn storage_mut(s: &mut CpuStorage) -> Option<&mut [Self]> {
        match s {
            CpuStorage::F64(v) => Some(v),
            _ => None,
        }
    }
    fn as_f32(_: &[Self]) -> Option<&[f32]> {
        None
    }
    fn as_f32_mut(_: &mut [Self]) -> Option<&mut [f32]> {
        None
    }
}

/// How many scratch buffers the pool keeps (per element type).
const POOL_KEEP: usize = 8;

/// A reusable scratch buffer of at least `len` elements (contents unspecified), returned to a global pool
/// when dropped, so that im2col / col2im buffers are not allocated on every call.
pub(crate) struct Scratch<T: Real> {
    buf: Vec<T>,
    len: usize,
}

impl<T: Real> Scratch<T> {
    /// Takes the smallest pooled buffer that is large enough (or the largest one, grown).
    pub(crate) fn take(len: usize) -> Self {
        let mut buf = {
            let mut pool = T::pool().lock().unwrap_or_else(|e| e.into_inner());
            let fit = pool
                .iter()
                .enumerate()
                .filter(|(_, b)| b.len() >= len)
                .min_by_key(|(_, b)| b.len())
                .map(|(i, _)| i);
            match fit {
                Some(i) => pool.swap_remove(i),
                None => {
                    let largest = pool
                        .iter()
                        .enumerate()
                        .max_by_key(|(_, b)| b.len())
                        .map(|(i, _)| i);
                    largest.map(|i| pool.swap_remove(i)).unwrap_or_default()
                }
            }
        };
        if buf.len() < len {
            buf.resize(len, T::zero());
        }
        Self { buf, len }
    }

    pub(crate) fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.buf[..self.len]
    }
}

impl<T: Real> Drop for Scratch<T> {
    fn drop(&mut self) {
        let buf = std::mem::take(&mut self.buf);
        let mut pool = T::pool().lock().unwrap_or_else(|e| e.into_inner());
        pool.push(buf);
        if pool.len() > POOL_KEEP {
            // Drop the smallest.
            if let Some(i) = pool
                .iter()
                .enumerate()
                .min_by_key(|(_, b)| b.len())
                .map(|(i, _)| i)
            {
                pool.swap_remove(i);
            }
        }
    }
}

/// The elements of a CPU storage in row-major order of `layout` (borrowed when contiguous).
pub(crate) fn elems<'a, T: Real>(s: &'a CpuStorage, layout: &Layout) -> Result<Cow<'a, [T]>> {
    let data = s.as_slice::<T>()?;
    Ok(match layout.contiguous_offsets() {
        Some((a, b)) => Cow::Borrowed(&data[a..b]),
        None => Cow::Owned(gather(data, layout)),
    })
}

/// The elements of a strided layout in row-major order, copied in the contiguous runs of its trailing
/// dimensions (a channel slice of an N×C×H×W tensor is N runs of C'·H·W elements).
fn gather<T: Copy>(data: &[T], layout: &Layout) -> Vec<T> {
    let dims = layout.dims();
    let strides = layout.stride();
    let n: usize = dims.iter().product();
    let mut v = Vec::with_capacity(n);
    if n == 0 {
        return v;
    }
    // The trailing dimensions that are laid out contiguously (size-1 dimensions fit any stride).
    let (mut run, mut outer) = (1usize, dims.len());
    while outer > 0 {
        let d = outer - 1;
        if dims[d] != 1 && strides[d] != run {
            break;
        }
        run *= dims[d];
        outer = d;
    }
    let mut idx = vec![0usize; outer];
    let mut off = layout.start_offset();
    for _ in 0..n / run {
        v.extend_from_slice(&data[off..off + run]);
        for d in (0..outer).rev() {
            idx[d] += 1;
            off += strides[d];
            if idx[d] < dims[d] {
                break;
            }
            off -= strides[d] * dims[d];
            idx[d] = 0;
        }
    }
    v
}

/// Wraps an output vector as CPU storage with its shape.
pub(crate) fn out<T: Real, S: Into<Shape>>(v: Vec<T>, shape: S) -> (CpuStorage, Shape) {
    (T::to_cpu_storage_owned(v), shape.into())
}

/// Runs `f` on the elements of a CPU tensor (row-major, borrowed when contiguous).
pub(crate) fn with_cpu_elems<T: Real, R>(t: &Tensor, f: impl FnOnce(&[T]) -> R) -> Result<R> {
    let (storage, layout) = t.storage_and_layout();
    match &*storage {
        candle_core::Storage::Cpu(s) => Ok(f(&elems::<T>(s, layout)?)),
        _ => candle_core::bail!("kinseg CPU kernel called on a non-CPU tensor"),
    }
}

/// The environment variable that, set to `1` at start-up, makes the layers use candle's own kernels on the
/// CPU too (for comparisons: `KINSEG_CANDLE_KERNELS=1 kinseg bench …` measures candle 0.11.1 alone).
pub(crate) const CANDLE_KERNELS_ENV: &str = "KINSEG_CANDLE_KERNELS";

/// Whether the fast kernels are enabled (unless [`CANDLE_KERNELS_ENV`] is `1`; read once).
pub(crate) fn enabled() -> bool {
    static ON: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ON.get_or_init(|| std::env::var(CANDLE_KERNELS_ENV).map_or(true, |v| v != "1"))
}

/// Whether the fast kernels handle this tensor: enabled, on the CPU, f32 or f64.
pub(crate) fn supported(t: &Tensor) -> bool {
    t.device().is_cpu()
        && matches!(t.dtype(), candle_core::DType::F32 | candle_core::DType::F64)
        && enabled()
}

/// The number of threads the kernels use (rayon's global pool, which candle's `RAYON_NUM_THREADS` also sets).
pub(crate) fn threads() -> usize {
    rayon::current_num_threads()
}

/// A strided matrix view for [`matmul`]: element (i, j) is `data[i·rs + j·cs]`.
#[derive(Clone, Copy)]
pub(crate) struct Mat<'a, T> {
    pub data: &'a [T],
    pub rs: usize,
    pub cs: usize,
}

impl<'a, T> Mat<'a, T> {
    /// Row-major with row stride `rs`.
    pub(crate) fn rows(data: &'a [T], rs: usize) -> Self {
        Self { data, rs, cs: 1 }
    }
    /// The transpose of a row-major matrix with row stride `rs`.
    pub(crate) fn t(data: &'a [T], rs: usize) -> Self {
        Self {
            data,
            rs: 1,
            cs: rs,
        }
    }
}

fn fits(len: usize, rows: usize, cols: usize, rs: usize, cs: usize) -> bool {
    rows == 0 || cols == 0 || (rows - 1) * rs + (cols - 1) * cs < len
}

/// `dst = lhs·rhs` (or `dst += lhs·rhs` when `accumulate`), `dst` m×n row-major with row stride `dst_rs`,
/// `lhs` m×k, `rhs` k×n, through the `gemm` crate (parallel over output blocks on rayon's pool when
/// `parallel`; the k-reduction order does not depend on the thread count).
///
/// # Panics
/// If a view does not fit its slice (a bug in the caller).
#[allow(clippy::too_many_arguments)]
pub(crate) fn matmul<T: Real>(
    m: usize,
    n: usize,
    k: usize,
    dst: &mut [T],
    dst_rs: usize,
    accumulate: bool,
    lhs: Mat<'_, T>,
    rhs: Mat<'_, T>,
    parallel: bool,
) {
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            for i in 0..m {
                dst[i * dst_rs..i * dst_rs + n].fill(T::zero());
            }
        }
        return;
    }
    assert!(
        fits(dst.len(), m, n, dst_rs, 1),
        "matmul: dst view out of bounds"
    );
    assert!(
        fits(lhs.data.len(), m, k, lhs.rs, lhs.cs),
        "matmul: lhs view out of bounds"
    );
    assert!(
        fits(rhs.data.len(), k, n, rhs.rs, rhs.cs),
        "matmul: rhs view out of bounds"
    );
    let isz = |v: usize| v as isize;
    let par = if parallel && threads() > 1 {
        ::gemm::Parallelism::Rayon(threads())
    } else {
        ::gemm::Parallelism::None
    };
    // SAFETY: the three asserts above check that every element the views address (row-major with the given
    // non-negative strides) lies inside its slice; `dst` is a unique borrow, so it cannot alias `lhs` or
    // `rhs`; T is f32 or f64 (the `Real` impls), which `gemm` supports. `gemm` writes only `dst`.
    #[allow(unsafe_code)]
    unsafe {
        ::gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            isz(dst_rs),
            accumulate,
            lhs.data.as_ptr(),
            isz(lhs.cs),
            isz(lhs.rs),
            rhs.data.as_ptr(),
            isz(rhs.cs),
            isz(rhs.rs),
            T::one(),
            T::one(),
            false,
            false,
            false,
            par,
        );
    }
}

/// Minimum elements per rayon task for the element-wise passes.
pub(crate) const PAR_MIN: usize = 1 << 14;

/// Sum of a slice in a fixed order (16 lanes, then the lanes), accumulated in f64.
pub(crate) fn sum<T: Real>(v: &[T]) -> f64 {
    let mut total = 0.0f64;
    for block in v.chunks(4096) {
        let mut lanes = [T::zero(); 16];
        let mut it = block.chunks_exact(16);
        for c in &mut it {
            for (l, &x) in lanes.iter_mut().zip(c) {
                *l += x;
            }
        }
        let mut s: f64 = it.remainder().iter().map(|x| x.to_f64()).sum();
        s += lanes.iter().map(|x| x.to_f64()).sum::<f64>();
        total += s;
    }
    total
}

/// `grad · (res > 0)`: the gradient through a ReLU whose output was `res` (both of the same shape).
pub(crate) struct ReluGrad;

impl candle_core::CustomOp2 for ReluGrad {
    fn name(&self) -> &'static str {
        "kinseg-relu-grad"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        fn run<T: Real>(
            s1: &CpuStorage,
            l1: &Layout,
            s2: &CpuStorage,
            l2: &Layout,
        ) -> Result<(CpuStorage, Shape)> {
            let g = elems::<T>(s1, l1)?;
            let r = elems::<T>(s2, l2)?;
            let mut o = vec![T::zero(); g.len()];
            o.par_chunks_mut(PAR_MIN)
                .zip(g.par_chunks(PAR_MIN).zip(r.par_chunks(PAR_MIN)))
                .for_each(|(o, (g, r))| {
                    for ((o, &g), &r) in o.iter_mut().zip(g).zip(r) {
                        *o = if r > T::zero() { g } else { T::zero() };
                    }
                });
            Ok(out(o, l1.shape().clone()))
        }
        if l1.shape() != l2.shape() {
            candle_core::bail!("relu-grad: shapes {:?} and {:?}", l1.shape(), l2.shape());
        }
        match s1 {
            CpuStorage::F32(_) => run::<f32>(s1, l1, s2, l2),
            CpuStorage::F64(_) => run::<f64>(s1, l1, s2, l2),
            _ => candle_core::bail!("relu-grad: f32 or f64 only"),
        }
    }
}

/// The gradient through a ReLU with output `res`.
pub(crate) fn relu_grad(grad: &Tensor, res: &Tensor) -> Result<Tensor> {
    grad.apply_op2_no_bwd(res, &ReluGrad)
}

/// The widest x86-64 vector unit the CPU has of those `gemm` dispatches on (`avx512f`, `avx2` or `sse2`; `None`
/// on other architectures). `gemm` picks its kernels and blocking by it at run time, so the bits of every
/// convolution, and of what is trained with them, hold per vector unit (the regression tests, `provenance`).
pub fn vector_unit() -> Option<&'static str> {
    #[cfg(target_arch = "x86_64")]
    {
        Some(if std::arch::is_x86_feature_detected!("avx512f") {
            "avx512f"
        } else if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
        {
            "avx2"
        } else {
            "sse2"
        })
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        None
    }
}
