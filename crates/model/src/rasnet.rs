//! RASNet: a ResNet-50 encoder with an attention-fusion decoder.
//!
//! Ni, Bian, Zhou, Hou, Xie, Li, "RASNet: Segmentation for Tracking Surgical Instruments in Surgical Videos
//! Using Refined Attention Segmentation Network", EMBC 2019. There is no official code; the blocks follow
//! RAUNet by the same authors (Ni et al., ICONIP 2019, `RAUNet.py`), as SPEC §5 records.
//!
//! `Dec(in, n)` = conv1×1(in, in/4) + BN + ReLU → ConvT(in/4, in/4, k4, s2, p1) + BN + ReLU →
//! conv1×1(in/4, n) + BN + ReLU. `AFM(high, low)`: `w = softmax_channels(BN(conv1×1(GAP(high))))`,
//! `out = high + w ⊙ low` (a 1×1 projection of `low` only when its channel count differs from `high`'s, as in
//! the dual network). Convolutions followed by batch norm carry no bias (the BN shift replaces it).
//!
//! # Shapes
//! Published widths, input N×3×256×320:
//!
//! | tensor | shape |
//! |---|---|
//! | e1 … e4 (ResNet-50) | 256@64×80, 512@32×40, 1024@16×20, 2048@8×10 |
//! | d4 = Dec(2048→1024)(e4); a3 = AFM(d4, e3) | N×1024×16×20 |
//! | d3 = Dec(1024→512)(a3); a2 = AFM(d3, e2) | N×512×32×40 |
//! | d2 = Dec(512→256)(a2); a1 = AFM(d2, e1) | N×256×64×80 |
//! | d1 = Dec(256→256)(a1) | N×256×128×160 |
//! | ConvT(256, 32, k3, s2) + ReLU | N×32×257×321 |
//! | conv3×3(32, 32), no padding, + ReLU | N×32×255×319 |
//! | conv2×2(32, 1, padding 1) = logits | N×1×256×320 |
//!
//! In training mode the attention's batch norm sees N×C×1×1 features: it needs a batch of at least 2.

use std::any::Any;

use candle_core::{Module, ModuleT, Tensor};
use candle_nn::VarBuilder;

use crate::arch::{Architecture, EncoderArch, NetModule};
use crate::error::Result;
use crate::layers::{
    batch_norm, check_size, conv2d, conv_transpose2d, global_avg_pool, softmax_channels,
    BatchNorm2d, Conv, ConvBnRelu, Width,
};
use crate::resnet::ResNet50Encoder;

/// RAUNet's decoder block `Dec(in, n)`. Keys `conv1.*`, `deconv.*`, `bn2.*`, `conv3.*`.
#[derive(Debug, Clone)]
pub(crate) struct Dec {
    conv1: ConvBnRelu,
    deconv: Conv,
    bn2: BatchNorm2d,
    conv3: ConvBnRelu,
}

impl Dec {
    pub(crate) fn new(cin: usize, cout: usize, vb: VarBuilder) -> Result<Self> {
        let mid = (cin / 4).max(crate::layers::MIN_CHANNELS);
        Ok(Self {
            conv1: ConvBnRelu::new(cin, mid, 1, 1, 0, true, vb.pp("conv1"))?,
            deconv: conv_transpose2d(mid, mid, 4, 2, 1, vb.pp("deconv"))?,
            bn2: batch_norm(mid, vb.pp("bn2"))?,
            conv3: ConvBnRelu::new(mid, cout, 1, 1, 0, true, vb.pp("conv3"))?,
        })
    }

    pub(crate) fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let h = self.conv1.forward_t(x, train)?;
        let h = self
            .bn2
            .forward_fused(&self.deconv.forward(&h)?, None, true, train)?;
        self.conv3.forward_t(&h, train)
    }
}

/// Attention fusion module. Keys `conv.*`, `bn.*`, and `proj.*` when the low input is projected.
#[derive(Debug, Clone)]
pub(crate) struct Afm {
    conv: Conv,
    bn: BatchNorm2d,
    proj: Option<Conv>,
}

impl Afm {
    /// `high` has `c_high` channels, `low` has `c_low`.
    pub(crate) fn new(c_high: usize, c_low: usize, vb: VarBuilder) -> Result<Self> {
        let proj = if c_low != c_high {
            Some(conv2d(c_low, c_high, 1, 1, 0, true, vb.pp("proj"))?)
        } else {
            None
        };
        Ok(Self {
            conv: conv2d(c_high, c_high, 1, 1, 0, false, vb.pp("conv"))?,
            bn: batch_norm(c_high, vb.pp("bn"))?,
            proj,
        })
    }

    pub(crate) fn forward_t(&self, high: &Tensor, low: &Tensor, train: bool) -> Result<Tensor> {
        let g = self
            .bn
            .forward_t(&self.conv.forward(&global_avg_pool(high)?)?, train)?;
        let w = softmax_channels(&g)?;
        let low = match &self.proj {
            Some(p) => p.forward(low)?,
            None => low.clone(),
        };
        Ok((high + low.broadcast_mul(&w)?)?)
    }
}

/// The RASNet decoder and head, shared with the dual network: input the deepest features and the three skip
/// inputs (at H/16, H/8, H/4), output logits N×1×H×W.
#[derive(Debug, Clone)]
pub(crate) struct RasDecoder {
    dec4: Dec,
    afm3: Afm,
    dec3: Dec,
    afm2: Afm,
    dec2: Dec,
    afm1: Afm,
    dec1: Dec,
    final_deconv: Conv,
    final_conv1: Conv,
    final_conv2: Conv,
}

impl RasDecoder {
    /// `c_deep`: channels of the deepest input; `c_skips`: channels of the skip inputs for a3, a2, a1.
    pub(crate) fn new(
        width: Width,
        c_deep: usize,
        c_skips: [usize; 3],
        vb: VarBuilder,
    ) -> Result<Self> {
        let w = |c: usize| width.ch(c);
        Ok(Self {
            dec4: Dec::new(c_deep, w(1024), vb.pp("decoder4"))?,
            afm3: Afm::new(w(1024), c_skips[0], vb.pp("afm3"))?,
            dec3: Dec::new(w(1024), w(512), vb.pp("decoder3"))?,
            afm2: Afm::new(w(512), c_skips[1], vb.pp("afm2"))?,
            dec2: Dec::new(w(512), w(256), vb.pp("decoder2"))?,
            afm1: Afm::new(w(256), c_skips[2], vb.pp("afm1"))?,
            dec1: Dec::new(w(256), w(256), vb.pp("decoder1"))?,
            final_deconv: conv_transpose2d(w(256), w(32), 3, 2, 0, vb.pp("final_deconv"))?,
            final_conv1: conv2d(w(32), w(32), 3, 1, 0, true, vb.pp("final_conv1"))?,
            final_conv2: conv2d(w(32), 1, 2, 1, 1, true, vb.pp("final_conv2"))?,
        })
    }

    pub(crate) fn forward_t(
        &self,
        deep: &Tensor,
        skips: [&Tensor; 3],
        train: bool,
    ) -> Result<Tensor> {
        let d4 = self.dec4.forward_t(deep, train)?;
        let a3 = self.afm3.forward_t(&d4, skips[0], train)?;
        let d3 = self.dec3.forward_t(&a3, train)?;
        let a2 = self.afm2.forward_t(&d3, skips[1], train)?;
        let d2 = self.dec2.forward_t(&a2, train)?;
        let a1 = self.afm1.forward_t(&d2, skips[2], train)?;
        let d1 = self.dec1.forward_t(&a1, train)?;
        let h = self.final_deconv.forward_relu(&d1)?;
        let h = self.final_conv1.forward_relu(&h)?;
        Ok(self.final_conv2.forward(&h)?)
    }
}

/// RASNet (see the module docs).
#[derive(Debug, Clone)]
pub struct RasNet {
    encoder: ResNet50Encoder,
    decoder: RasDecoder,
}

impl RasNet {
    /// Builds under `vb`: `encoder.*` (torchvision ResNet-50 keys) and `decoder.*`.
    pub fn new(width: Width, vb: VarBuilder) -> Result<Self> {
        let encoder = ResNet50Encoder::new(width, vb.pp("encoder"))?;
        let [c1, c2, c3, c4] = encoder.layer_channels;
        let decoder = RasDecoder::new(width, c4, [c3, c2, c1], vb.pp("decoder"))?;
        Ok(Self { encoder, decoder })
    }

    /// The encoder.
    pub fn encoder(&self) -> &ResNet50Encoder {
        &self.encoder
    }

    /// Logits N×1×H×W from normalised frames N×3×H×W.
    pub fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let (_, _, h, w) = x.dims4()?;
        check_size(h, w)?;
        let f = self.encoder.forward_t(x, train)?;
        let [e1, e2, e3, e4] = &f.layers;
        self.decoder.forward_t(e4, [e3, e2, e1], train)
    }
}

impl NetModule for RasNet {
    /// `sim` is ignored (frames only).
    fn forward_t(&self, x: &Tensor, _sim: Option<&Tensor>, train: bool) -> Result<Tensor> {
        RasNet::forward_t(self, x, train)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// RASNet's [`Architecture`] ("rasnet").
#[derive(Debug, Clone, Copy, Default)]
pub struct RasNetArch;

impl Architecture for RasNetArch {
    fn name(&self) -> &'static str {
        "rasnet"
    }

    fn needs_sim_mask(&self) -> bool {
        false
    }

    fn has_batch_norm(&self) -> bool {
        true
    }

    /// The slope of the peak resident memory of `kinseg bench --train --size 128x128 --width 0.25` between
    /// batches 2 and 8 (1 080 B/px on the CPU), scaled to width 1 and rounded down.
    fn activation_bytes_per_pixel(&self) -> f64 {
        4_000.0
    }

    fn torchvision_encoder(&self) -> Option<EncoderArch> {
        Some(EncoderArch::Resnet50)
    }

    fn build(&self, width: Width, vb: VarBuilder) -> Result<Box<dyn NetModule>> {
        Ok(Box::new(RasNet::new(width, vb)?))
    }
}
