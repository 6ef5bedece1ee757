//! "dual-vgg": the dual network's sim branch and fusion ([`crate::dual`]) on TernausNet-11's VGG-11 encoder and
//! decoder instead of RASNet's ResNet-50. It asks whether the simulated mask adds to the stronger image-only
//! network of the CPU preset (TernausNet-11) the way the paper's dual network adds it to RASNet.
//!
//! The sim branch follows the paper's description, with VGG's stages as the RGB features: a 7×7 stride-2
//! conv + BN + ReLU on the mask, then four blocks, block i concatenating the previous sim output with the VGG
//! stage at the same resolution, then conv1×1 → conv3×3 → conv3×3 stride 2, each + BN + ReLU. The fusion is
//! the dual network's: the deepest decoder input is `cat(pool(conv5), block4)` and every skip at H/2 … H/16
//! concatenates the VGG stage with the sim output at that resolution. The direct mask path and the 16-channel
//! minimum of [`crate::DUAL`] are kept.
//!
//! # Shapes
//! Published widths, input frame N×3×H×W and mask N×1×H×W (H, W divisible by 32):
//!
//! | tensor | shape |
//! |---|---|
//! | sim0 = ReLU(BN(conv7×7/2(mask))) | N×64×H/2×W/2 |
//! | block1([sim0, conv2 128@H/2]) | N×128×H/4×W/4 |
//! | block2([block1, conv3 256@H/4]) | N×256×H/8×W/8 |
//! | block3([block2, conv4 512@H/8]) | N×512×H/16×W/16 |
//! | block4([block3, conv5 512@H/16]) | N×1024×H/32×W/32 |
//! | center = Dec(1536, 512, 256)[pool(conv5), block4] | N×256×H/16×W/16 |
//! | dec5 = Dec(1280, 512, 256)[center, conv5, block3] | N×256×H/8×W/8 |
//! | dec4 = Dec(1024, 512, 128)[dec5, conv4, block2] | N×128×H/4×W/4 |
//! | dec3 = Dec(512, 256, 64)[dec4, conv3, block1] | N×64×H/2×W/2 |
//! | dec2 = Dec(256, 128, 32)[dec3, conv2, sim0] | N×32×H×W |
//! | dec1 = conv3×3(96, 32) + ReLU [dec2, conv1] | N×32×H×W |
//! | logits = conv1×1(32, 1) + g·(2·mask − 1) | N×1×H×W |

use std::any::Any;

use candle_core::Tensor;
use candle_nn::VarBuilder;

use crate::arch::{Architecture, EncoderArch, NetModule};
use crate::dual::{add_mask_residual, check_sim_shape, SimBranch, DUAL, MASK_GAIN_INIT};
use crate::error::{ModelError, Result};
use crate::layers::{check_size, Width};
use crate::ternausnet::{TernausDecoder, Vgg11Encoder};

/// The dual network on TernausNet-11 (see the module docs).
#[derive(Debug, Clone)]
pub struct DualVggNet {
    encoder: Vgg11Encoder,
    sim: SimBranch,
    decoder: TernausDecoder,
    mask_gain: Tensor,
}

impl DualVggNet {
    /// Builds under `vb`: `encoder.features.N.*` (torchvision VGG-11 keys), `sim.stem.*`, `sim.blockK.*`,
    /// `center.*`, `dec5.*` … `dec2.*`, `dec1.*`, `final.*`, `mask_gain`.
    pub fn new(width: Width, vb: VarBuilder) -> Result<Self> {
        let encoder = Vgg11Encoder::new(width, vb.pp("encoder"))?;
        // Block i reads the VGG stage at its input's resolution: conv2 … conv5.
        let [_, c2, c3, c4, c5] = encoder.stage_channels;
        let sim = SimBranch::new(&DUAL, width, [c2, c3, c4, c5], &vb.pp("sim"))?;
        // center reads block4, dec5 block3, dec4 block2, dec3 block1, dec2 the sim stem.
        let [s0, b1, b2, b3, b4] = sim.channels;
        let decoder =
            TernausDecoder::new(width, encoder.stage_channels, [b4, b3, b2, b1, s0], &vb)?;
        let mask_gain =
            vb.get_with_hints(1, "mask_gain", candle_nn::Init::Const(MASK_GAIN_INIT))?;
        Ok(Self {
            encoder,
            sim,
            decoder,
            mask_gain,
        })
    }

    /// The RGB encoder.
    pub fn encoder(&self) -> &Vgg11Encoder {
        &self.encoder
    }

    /// Logits N×1×H×W from normalised frames N×3×H×W and simulated masks N×1×H×W in [0, 1].
    pub fn forward_t(&self, x: &Tensor, sim: &Tensor, train: bool) -> Result<Tensor> {
        let (_, _, h, w) = x.dims4()?;
        check_size(h, w)?;
        check_sim_shape(x, sim)?;
        let e = self.encoder.forward(x)?;
        let [s0, b1, b2, b3, b4] = self
            .sim
            .forward_t(sim, [&e[1], &e[2], &e[3], &e[4]], train)?;
        let logits = self
            .decoder
            .forward(&e, [&[&b4], &[&b3], &[&b2], &[&b1], &[&s0]])?;
        add_mask_residual(&logits, sim, &self.mask_gain)
    }
}

impl NetModule for DualVggNet {
    /// `sim` is required.
    fn forward_t(&self, x: &Tensor, sim: Option<&Tensor>, train: bool) -> Result<Tensor> {
        let sim = sim.ok_or_else(|| {
            ModelError::Input("the dual-vgg network needs simulated masks".into())
        })?;
        DualVggNet::forward_t(self, x, sim, train)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// The [`Architecture`] "dual-vgg".
#[derive(Debug, Clone, Copy, Default)]
pub struct DualVggArch;

impl Architecture for DualVggArch {
    fn name(&self) -> &'static str {
        "dual-vgg"
    }

    fn needs_sim_mask(&self) -> bool {
        true
    }

    /// TernausNet-11: the RGB branch is its VGG-11 and the decoder its decoder.
    fn image_only_twin(&self) -> Option<&'static str> {
        Some("ternausnet11")
    }

    fn has_batch_norm(&self) -> bool {
        true
    }

    /// The slope of the peak resident memory of `kinseg bench --train --size 128x128 --width 0.25` between
    /// batches 2 and 8 (measured below), scaled to width 1 as TernausNet-11's and the dual network's are.
    fn activation_bytes_per_pixel(&self) -> f64 {
        4_000.0
    }

    fn torchvision_encoder(&self) -> Option<EncoderArch> {
        Some(EncoderArch::Vgg11)
    }

    fn build(&self, width: Width, vb: VarBuilder) -> Result<Box<dyn NetModule>> {
        Ok(Box::new(DualVggNet::new(width, vb)?))
    }
}
