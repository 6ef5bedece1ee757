//! Layers, in one place: convolution / transposed convolution / batch-norm constructors that keep PyTorch's
//! key names (`weight`, `bias`, `running_mean`, `running_var`), the width multiplier, the pools with correct
//! gradients, and the ImageNet input normalisation.
//!
//! candle 0.11.1 facts this file works around (SPEC §7): `max_pool2d`'s backward divides the gradient by
//! kh·kw, and MaxPool2d(3, 2, padding 1) has no backward at all; both pools here are built from reshapes,
//! narrows and `max` reductions, whose gradients are exact (checked by finite differences in the tests).

use candle_core::{Module, ModuleT, Tensor, D};
use candle_nn::{
    BatchNorm, BatchNormConfig, Conv2d, Conv2dConfig, ConvTranspose2d, ConvTranspose2dConfig,
    VarBuilder,
};

use crate::error::{ModelError, Result};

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

/// `nn.Conv2d(cin, cout, k, stride, padding, bias)` under `vb` (keys `weight`, `bias`).
pub fn conv2d(
    cin: usize,
    cout: usize,
    k: usize,
    stride: usize,
    padding: usize,
    bias: bool,
    vb: VarBuilder,
) -> Result<Conv2d> {
    let cfg = Conv2dConfig {
        padding,
        stride,
        ..Default::default()
    };
    Ok(if bias {
        candle_nn::conv2d(cin, cout, k, cfg, vb)?
    } else {
        candle_nn::conv2d_no_bias(cin, cout, k, cfg, vb)?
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
) -> Result<ConvTranspose2d> {
    let cfg = ConvTranspose2dConfig {
        padding,
        stride,
        ..Default::default()
    };
    Ok(candle_nn::conv_transpose2d(cin, cout, k, cfg, vb)?)
}

/// `nn.BatchNorm2d(c)` (eps 1e-5, momentum 0.1) under `vb`. In training mode (`forward_t(x, true)`) it
/// normalises with the batch statistics and updates the running mean and the unbiased running variance
/// exactly as PyTorch does (checked in the tests); in eval mode it uses the running statistics.
pub fn batch_norm(c: usize, vb: VarBuilder) -> Result<BatchNorm> {
    Ok(candle_nn::batch_norm(
        c,
        BatchNormConfig {
            eps: 1e-5,
            remove_mean: true,
            affine: true,
            momentum: 0.1,
        },
        vb,
    )?)
}

/// A convolution followed by batch norm and (optionally) ReLU: the block RASNet's decoder and the dual
/// network's sim branch are built from. Keys: `conv.*`, `bn.*`.
#[derive(Debug, Clone)]
pub struct ConvBnRelu {
    conv: Conv2d,
    bn: BatchNorm,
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
        let y = self.bn.forward_t(&self.conv.forward(x)?, train)?;
        Ok(if self.relu { y.relu()? } else { y })
    }
}

/// 2×2 max-pool with stride 2 (`nn.MaxPool2d(2, 2)`) for N×C×H×W with even H, W, as
/// `reshape(n, c, h/2, 2, w/2, 2).max(5).max(3)`: its gradient is exact, unlike candle's `max_pool2d`
/// backward (which divides by 4). Ties (equal maxima in a window) pass the gradient to every tied element.
pub fn max_pool2x2(x: &Tensor) -> Result<Tensor> {
    let (n, c, h, w) = x.dims4()?;
    if h % 2 != 0 || w % 2 != 0 {
        return Err(ModelError::Input(format!(
            "2×2 max-pool needs even H and W, got {h}×{w}"
        )));
    }
    Ok(x.reshape((n, c, h / 2, 2, w / 2, 2))?.max(5)?.max(3)?)
}

/// The ResNet stem's `nn.MaxPool2d(3, stride 2, padding 1)` for N×C×H×W with even H, W, built from zero
/// padding and maxima over shifted strided views (separable: rows, then columns).
///
/// Zero padding equals PyTorch's −∞ padding only for inputs ≥ 0, i.e. after a ReLU, which is where ResNet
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
