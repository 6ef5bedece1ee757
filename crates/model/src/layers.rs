//! Layers, in one place: convolution / transposed convolution / batch-norm constructors that keep PyTorch's
//! key names (`weight`, `bias`, `running_mean`, `running_var`), the width multiplier, the pools with correct
//! gradients, and the ImageNet input normalisation.
//!
//! candle 0.11.1 facts this file works around (SPEC §7): `max_pool2d`'s backward divides the gradient by
//! kh·kw, and MaxPool2d(3, 2, padding 1) has no backward at all; conv2d's backward fails on sizes that need
//! different output padding along H and W; and its convolutions, batch norm and element-wise passes are
//! 4–7× slower than PyTorch's on the CPU. On f32/f64 CPU tensors [`Conv`], [`BatchNorm2d`] and the pools run
//! the custom ops of [`crate::ops`]; on other devices (CUDA) candle's own kernels, and pools built from
//! reshapes, narrows and `max` reductions, whose gradients are exact (checked by finite differences).

use candle_core::{DType, Module, ModuleT, Tensor, Var, D};
use candle_nn::{
    BatchNorm, BatchNormConfig, Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig,
    VarBuilder,
};

use crate::error::{ModelError, Result};
use crate::ops::{
    self,
    conv::{ConvKind, ConvSpec},
};

/// ImageNet mean (RGB), torchvision's.
pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
/// ImageNet standard deviation (RGB), torchvision's.
pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

/// The smallest channel count the width multiplier produces.
pub const MIN_CHANNELS: usize = 8;

/// Channel-width multiplier: every channel count `c` of a network becomes `max(8, round(c·w))`; nothing else
/// changes. 1.0 is the published architecture.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Width(f64);

impl Width {
    /// The published widths.
    pub const FULL: Self = Self(1.0);

    /// A multiplier in (0, 4].
    pub fn new(w: f64) -> Result<Self> {
        if w.is_finite() && w > 0.0 && w <= 4.0 {
            Ok(Self(w))
        } else {
            Err(ModelError::Width(w))
        }
    }

    /// The multiplier.
    pub fn get(self) -> f64 {
        self.0
    }

    /// The scaled channel count of a published count `c`.
    pub fn ch(self, c: usize) -> usize {
        ((c as f64 * self.0).round() as usize).max(MIN_CHANNELS)
    }
}

/// Fails with [`ModelError::InputSize`] unless both H and W are positive multiples of 32.
pub fn check_size(height: usize, width: usize) -> Result<()> {
    if height == 0 || width == 0 || height % 32 != 0 || width % 32 != 0 {
        Err(ModelError::InputSize { height, width })
    } else {
        Ok(())
    }
}

/// The one convolution layer every network uses: `nn.Conv2d` or `nn.ConvTranspose2d` (keys `weight`,
/// `bias`). On f32/f64 CPU tensors it runs the fast kernels of [`crate::ops::conv`] (custom candle ops with
/// their own backward); elsewhere (CUDA) it runs candle's own `conv2d` / `conv_transpose2d`, unchanged.
/// [`Conv::forward_relu`] fuses the ReLU that follows most convolutions into the same pass.
#[derive(Debug, Clone)]
pub struct Conv {
    weight: Tensor,
    bias: Option<Tensor>,
    spec: ConvSpec,
    /// candle's own layer, for devices the fast kernels do not serve (boxed: networks hold many `Conv`s).
    fallback: Box<Fallback>,
}

#[derive(Debug, Clone)]
enum Fallback {
    Conv(Conv2d),
    Transposed(ConvTranspose2d),
}

impl Conv {
    fn run(&self, x: &Tensor, relu: bool) -> candle_core::Result<Tensor> {
        if ops::supported(x) && x.dtype() == self.weight.dtype() {
            let spec = ConvSpec { relu, ..self.spec };
            return ops::conv::conv(x, &self.weight, self.bias.as_ref(), spec);
        }
        let y = match &*self.fallback {
            Fallback::Conv(c) => c.forward(x)?,
            Fallback::Transposed(c) => c.forward(x)?,
        };
        if relu {
            y.relu()
        } else {
            Ok(y)
        }
    }

    /// `relu(conv(x))`.
    pub fn forward_relu(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.run(x, true)
    }

    /// The weight (Cout×Cin×k×k for a convolution, Cin×Cout×k×k for a transposed one).
    pub fn weight(&self) -> &Tensor {
        &self.weight
    }

    /// The bias, if any.
    pub fn bias(&self) -> Option<&Tensor> {
        self.bias.as_ref()
    }
}

impl Module for Conv {
    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.run(x, false)
    }
}

/// `nn.Conv2d(cin, cout, k, stride, padding, bias)` under `vb` (keys `weight`, `bias`).
pub fn conv2d(
    cin: usize,
    cout: usize,
    k: usize,
    stride: usize,
    padding: usize,
    bias: bool,
    vb: VarBuilder,
) -> Result<Conv> {
    let cfg = Conv2dConfig {
        padding,
        stride,
        ..Default::default()
    };
    let c = if bias {
        candle_nn::conv2d(cin, cout, k, cfg, vb)?
    } else {
        candle_nn::conv2d_no_bias(cin, cout, k, cfg, vb)?
    };
    Ok(Conv {
        weight: c.weight().clone(),
        bias: c.bias().cloned(),
        spec: ConvSpec {
            kind: ConvKind::Conv,
            k,
            stride,
            pad: padding,
            relu: false,
        },
        fallback: Box::new(Fallback::Conv(c)),
    })
}

/// `nn.ConvTranspose2d(cin, cout, k, stride, padding)` with bias, under `vb` (weight cin×cout×k×k).
pub fn conv_transpose2d(
    cin: usize,
    cout: usize,
    k: usize,
    stride: usize,
    padding: usize,
    vb: VarBuilder,
) -> Result<Conv> {
    let cfg = ConvTranspose2dConfig {
        padding,
        stride,
        ..Default::default()
    };
    let c = candle_nn::conv_transpose2d(cin, cout, k, cfg, vb)?;
    Ok(Conv {
        weight: c.weight().clone(),
        bias: c.bias().cloned(),
        spec: ConvSpec {
            kind: ConvKind::Transposed,
            k,
            stride,
            pad: padding,
            relu: false,
        },
        fallback: Box::new(Fallback::Transposed(c)),
    })
}

/// `nn.BatchNorm2d` (eps 1e-5, momentum 0.1; keys `weight`, `bias`, `running_mean`, `running_var`).
///
/// In training mode (`forward_t(x, true)`) it normalises with the batch statistics and updates the running
/// mean and the unbiased running variance exactly as PyTorch does (checked in the tests); in eval mode it
/// uses the running statistics. On f32/f64 CPU tensors it is one fused pass (`ops::norm`), which
/// can also add a residual and apply ReLU ([`BatchNorm2d::forward_fused`]); elsewhere candle-nn's
/// `BatchNorm` runs, sharing the same variables.
#[derive(Debug, Clone)]
pub struct BatchNorm2d {
    /// candle-nn's layer on the same variables, for other devices (boxed, as [`Conv`]'s fallback).
    inner: Box<BatchNorm>,
    gamma: Tensor,
    beta: Tensor,
    running_mean: Var,
    running_var: Var,
    eps: f64,
    momentum: f64,
}

impl BatchNorm2d {
    /// The running mean (a variable of the VarMap).
    pub fn running_mean(&self) -> &Tensor {
        self.running_mean.as_tensor()
    }

    /// The running (unbiased) variance.
    pub fn running_var(&self) -> &Tensor {
        self.running_var.as_tensor()
    }

    /// `relu?(bn(x) + residual)`; `train` selects batch statistics (and updates the running ones).
    pub fn forward_fused(
        &self,
        x: &Tensor,
        residual: Option<&Tensor>,
        relu: bool,
        train: bool,
    ) -> candle_core::Result<Tensor> {
        let fast = ops::supported(x)
            && x.dtype() == self.gamma.dtype()
            && residual.is_none_or(|r| r.dtype() == x.dtype() && ops::supported(r));
        if !fast {
            let y = self.inner.forward_t(x, train)?;
            let y = match residual {
                Some(r) => (y + r)?,
                None => y,
            };
            return if relu { y.relu() } else { Ok(y) };
        }
        let host = |t: &Tensor| -> candle_core::Result<Vec<f64>> {
            t.to_dtype(DType::F64)?.to_vec1::<f64>()
        };
        let (mean, var) = if train {
            let (mean, var, m) = ops::norm::batch_stats(x)?;
            if m < 2 {
                candle_core::bail!(
                    "batch norm in training mode needs more than one value per channel, got {:?}",
                    x.dims()
                );
            }
            let unbias = m as f64 / (m as f64 - 1.0);
            let mo = self.momentum;
            let rm: Vec<f64> = host(self.running_mean.as_tensor())?
                .iter()
                .zip(&mean)
                .map(|(r, b)| r * (1.0 - mo) + b * mo)
                .collect();
            let rv: Vec<f64> = host(self.running_var.as_tensor())?
                .iter()
                .zip(&var)
                .map(|(r, b)| r * (1.0 - mo) + b * unbias * mo)
                .collect();
            let dev = x.device();
            let dt = self.running_mean.dtype();
            self.running_mean
                .set(&Tensor::from_vec(rm, mean.len(), dev)?.to_dtype(dt)?)?;
            self.running_var
                .set(&Tensor::from_vec(rv, var.len(), dev)?.to_dtype(dt)?)?;
            (mean, var)
        } else {
            (
                host(self.running_mean.as_tensor())?,
                host(self.running_var.as_tensor())?,
            )
        };
        let op = ops::norm::BnOp {
            train,
            relu,
            invstd: var.iter().map(|v| 1.0 / (v + self.eps).sqrt()).collect(),
            mean,
        };
        let gb = Tensor::cat(&[&self.gamma, &self.beta], 0)?;
        ops::norm::batch_norm(x, &gb, residual, op)
    }
}

impl ModuleT for BatchNorm2d {
    fn forward_t(&self, x: &Tensor, train: bool) -> candle_core::Result<Tensor> {
        self.forward_fused(x, None, false, train)
    }
}

/// `nn.BatchNorm2d(c)` (eps 1e-5, momentum 0.1) under `vb`; see [`BatchNorm2d`].
pub fn batch_norm(c: usize, vb: VarBuilder) -> Result<BatchNorm2d> {
    let eps = 1e-5;
    let momentum = 0.1;
    let inner = candle_nn::batch_norm(
        c,
        BatchNormConfig {
            eps,
            remove_mean: true,
            affine: true,
            momentum,
        },
        vb,
    )?;
    let (gamma, beta) = inner
        .weight_and_bias()
        .map(|(g, b)| (g.clone(), b.clone()))
        .ok_or_else(|| ModelError::Input("affine batch norm without weights".into()))?;
    Ok(BatchNorm2d {
        running_mean: Var::from_tensor(inner.running_mean())?,
        running_var: Var::from_tensor(inner.running_var())?,
        inner: Box::new(inner),
        gamma,
        beta,
        eps,
        momentum,
    })
}

/// A convolution followed by batch norm and (optionally) ReLU: the block RASNet's decoder and the dual
/// network's sim branch are built from. Keys: `conv.*`, `bn.*`.
#[derive(Debug, Clone)]
pub struct ConvBnRelu {
    conv: Conv,
    bn: BatchNorm2d,
    relu: bool,
}

impl ConvBnRelu {
    /// conv k×k (no bias: the batch norm's shift replaces it) → BN → ReLU if `relu`.
    pub fn new(
        cin: usize,
        cout: usize,
        k: usize,
        stride: usize,
        padding: usize,
        relu: bool,
        vb: VarBuilder,
    ) -> Result<Self> {
        Ok(Self {
            conv: conv2d(cin, cout, k, stride, padding, false, vb.pp("conv"))?,
            bn: batch_norm(cout, vb.pp("bn"))?,
            relu,
        })
    }

    /// Forward pass; `train` selects batch statistics in the batch norm.
    pub fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        Ok(self
            .bn
            .forward_fused(&self.conv.forward(x)?, None, self.relu, train)?)
    }
}

/// 2×2 max-pool with stride 2 (`nn.MaxPool2d(2, 2)`) for N×C×H×W with even H, W. On f32/f64 CPU tensors
/// it is `ops::pool`'s op (PyTorch's gradient: to the first maximum of each window); elsewhere
/// `reshape(n, c, h/2, 2, w/2, 2).max(5).max(3)`, whose gradient is exact too (ties pass it to every tied
/// element), unlike candle's `max_pool2d` backward (which divides by 4).
pub fn max_pool2x2(x: &Tensor) -> Result<Tensor> {
    let (n, c, h, w) = x.dims4()?;
    if h % 2 != 0 || w % 2 != 0 {
        return Err(ModelError::Input(format!(
            "2×2 max-pool needs even H and W, got {h}×{w}"
        )));
    }
    if ops::supported(x) {
        return Ok(ops::pool::max_pool(x, 2, 2, 0)?);
    }
    Ok(x.reshape((n, c, h / 2, 2, w / 2, 2))?.max(5)?.max(3)?)
}

/// The ResNet stem's `nn.MaxPool2d(3, stride 2, padding 1)` for N×C×H×W with even H, W. On f32/f64 CPU
/// tensors it is `ops::pool`'s op (−∞ padding and the gradient to the first maximum, as PyTorch);
/// elsewhere it is built from zero padding and maxima over shifted strided views (separable: rows, then
/// columns).
///
/// In the fallback, zero padding equals PyTorch's −∞ padding only for inputs ≥ 0, i.e. after a ReLU, which is where ResNet
/// applies it. Window i covers padded rows 2i, 2i+1, 2i+2: the first two come from a reshape into pairs, the
/// third from the same reshape shifted by two rows. The gradient is exact except at ties, which pass it to
/// every tied element (after a ReLU, ties are zeros, whose ReLU gradient is zero anyway).
pub fn max_pool3x3s2p1(x: &Tensor) -> Result<Tensor> {
    let (_, _, h, w) = x.dims4()?;
    if h % 2 != 0 || w % 2 != 0 {
        return Err(ModelError::Input(format!(
            "stem max-pool needs even H and W, got {h}×{w}"
        )));
    }
    if ops::supported(x) {
        return Ok(ops::pool::max_pool(x, 3, 2, 1)?);
    }
    let rows = pool3_along(x, 2, h)?;
    Ok(pool3_along(&rows, 3, w)?)
}

/// Max over windows of 3 with stride 2 and one zero of padding on each side along `dim` (2 or 3), size `len`.
fn pool3_along(x: &Tensor, dim: usize, len: usize) -> candle_core::Result<Tensor> {
    let half = len / 2;
    // Padded: [0, x_0, …, x_{len−1}, 0], length len + 2.
    let p = x.pad_with_zeros(dim, 1, 1)?;
    let mut shape = p.dims().to_vec();
    shape[dim] = half;
    shape.insert(dim + 1, 2);
    let split = |t: &Tensor| t.reshape(shape.as_slice());
    // Pairs (2i, 2i+1) and (2i+2, 2i+3).
    let a = split(&p.narrow(dim, 0, len)?)?;
    let b = split(&p.narrow(dim, 2, len)?)?;
    let first_two = a.max(dim + 1)?;
    let third = b.narrow(dim + 1, 0, 1)?.squeeze(dim + 1)?;
    first_two.maximum(&third)
}

/// Global average pooling N×C×H×W → N×C×1×1 (`mean_keepdim` twice; exact gradient).
pub fn global_avg_pool(x: &Tensor) -> Result<Tensor> {
    Ok(x.mean_keepdim(D::Minus1)?.mean_keepdim(D::Minus2)?)
}

/// Softmax over the channel dimension of N×C×H×W (numerically stable).
pub fn softmax_channels(x: &Tensor) -> Result<Tensor> {
    Ok(candle_nn::ops::softmax(x, 1)?)
}
