//! The dual-branch network of Colleoni, Edwards & Stoyanov, "Synthetic and Real Inputs for Tool
//! Segmentation in Robotic Surgery", MICCAI 2020: an RGB branch (the ResNet-50 of RASNet) and a branch on the
//! simulated tool mask rendered from the robot's kinematics, fused and decoded by the RASNet decoder.
//!
//! The paper gives the sim branch's structure (7×7 stride-2 conv + BN + ReLU on the 1-channel mask, then four
//! blocks that each concatenate the previous sim output with the RGB residual stage at the same resolution,
//! then conv1×1 (doubling channels) → conv3×3 → conv3×3 stride 2, each + BN + ReLU) but neither channel widths
//! nor the exact fusion. Every such choice is in [`DUAL_PAPER`] (one place) and documented there. kinseg's
//! default, [`DUAL`] ("dual"), adds a direct path from the mask to the output and a wider sim stem at small
//! widths; the paper's stays selectable as "dual-paper".
//!
//! # Shapes
//! Published widths ([`DUAL_PAPER`]), input frame N×3×256×320 and mask N×1×256×320:
//!
//! | tensor | shape |
//! |---|---|
//! | sim0 = ReLU(BN(conv7×7/2(mask))) | N×64×128×160 |
//! | block1([sim0, RGB stem 64@128×160]) | N×128×64×80 |
//! | block2([block1, e1 256@64×80]) | N×256×32×40 |
//! | block3([block2, e2 512@32×40]) | N×512×16×20 |
//! | block4([block3, e3 1024@16×20]) | N×1024×8×10 |
//! | deep = [e4 2048, block4 1024] | N×3072×8×10 |
//! | a3 low = proj1×1([e3, block3]) 1536→1024 | N×1024×16×20 |
//! | a2 low = proj1×1([e2, block2]) 768→512 | N×512×32×40 |
//! | a1 low = proj1×1([e1, block1]) 384→256 | N×256×64×80 |
//! | logits (RASNet decoder, `Dec(3072→1024)` first) | N×1×256×320 |

use std::any::Any;

use candle_core::Tensor;
use candle_nn::VarBuilder;

use crate::arch::{Architecture, EncoderArch, NetModule};
use crate::error::{ModelError, Result};
use crate::layers::{check_size, ConvBnRelu, Width};
use crate::rasnet::RasDecoder;
use crate::resnet::ResNet50Encoder;

/// The dual network's free choices, in one place.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DualConfig {
    /// Channels of the sim stem (7×7, stride 2, padding 3): as the RGB stem, 64.
    pub sim_stem: usize,
    /// Output channels of sim blocks 1–4. Each block's conv1×1 doubles the previous sim width
    /// (64 → 128 → 256 → 512 → 1024), half the RGB stage it is later fused with.
    pub sim_blocks: [usize; 4],
    /// The RGB feature block i concatenates: 0 = the stem (before the max-pool; block 1 works at H/2, where
    /// ResNet has no residual stage yet), k = layer k. Block i's output is at half that resolution.
    pub rgb_inputs: [usize; 4],
    /// At least this many sim-stem channels at any width (0: the width multiplier alone decides).
    pub min_sim_stem: usize,
    /// A direct path from the mask to the output: the logits are the decoder's plus `g · (2·mask − 1)`, `g` a
    /// learned scalar (`mask_gain`, initialised to [`MASK_GAIN_INIT`]), so that the untrained network already
    /// answers with the mask and the decoder learns a residual on top of it.
    pub mask_residual: bool,
    /// Fusion: the deepest decoder input is `cat(layer4, block4)`; the AFM at H/16, H/8, H/4 takes
    /// `cat(layer3, block3)`, `cat(layer2, block2)`, `cat(layer1, block1)` through a 1×1 convolution (with bias)
    /// down to the decoder's channels. `true` is the only fusion implemented; kept as a field so that the
    /// choice is named and visible.
    pub fuse_skips_from_both: bool,
}

/// The paper's dual network (published widths; the width multiplier scales every count): the
/// architecture "dual-paper".
pub const DUAL_PAPER: DualConfig = DualConfig {
    sim_stem: 64,
    sim_blocks: [128, 256, 512, 1024],
    rgb_inputs: [0, 1, 2, 3],
    min_sim_stem: 0,
    mask_residual: false,
    fuse_skips_from_both: true,
};

/// kinseg's default dual network ("dual"): the paper's, plus a direct path from the mask to the output and at
/// least 16 sim-stem channels at any width. At the CPU preset's 1/8 width the paper's sim branch starts from
/// 8 channels, and with no direct path a network trained briefly ignores a mask it has not yet learned to read.
pub const DUAL: DualConfig = DualConfig {
    min_sim_stem: 16,
    mask_residual: true,
    ..DUAL_PAPER
};

/// The initial mask gain of [`DualConfig::mask_residual`]: logits ±3 (probabilities 0.95 / 0.05) from the mask
/// alone.
pub const MASK_GAIN_INIT: f64 = 3.0;

/// One sim block: conv1×1 → conv3×3 → conv3×3 stride 2, each + BN + ReLU. Keys `conv1.*`, `conv2.*`, `conv3.*`.
#[derive(Debug, Clone)]
struct SimBlock {
    c1: ConvBnRelu,
    c2: ConvBnRelu,
    c3: ConvBnRelu,
}

impl SimBlock {
    fn new(cin: usize, cout: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            c1: ConvBnRelu::new(cin, cout, 1, 1, 0, true, vb.pp("conv1"))?,
            c2: ConvBnRelu::new(cout, cout, 3, 1, 1, true, vb.pp("conv2"))?,
            c3: ConvBnRelu::new(cout, cout, 3, 2, 1, true, vb.pp("conv3"))?,
        })
    }

    fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let h = self.c1.forward_t(x, train)?;
        let h = self.c2.forward_t(&h, train)?;
        self.c3.forward_t(&h, train)
    }
}

/// The sim branch of a [`DualConfig`]: the stem on the mask, then four [`SimBlock`]s, block i reading the
/// previous sim output concatenated with the RGB feature it is given (keys `stem.*`, `block1.*` … `block4.*`).
#[derive(Debug, Clone)]
pub(crate) struct SimBranch {
    stem: ConvBnRelu,
    blocks: Vec<SimBlock>,
    /// Output channels of the stem and of blocks 1–4.
    pub(crate) channels: [usize; 5],
}

impl SimBranch {
    /// The branch of `cfg` at `width`, for RGB features of `rgb` channels (block i's second input).
    pub(crate) fn new(
        cfg: &DualConfig,
        width: Width,
        rgb: [usize; 4],
        vb: &VarBuilder,
    ) -> Result<Self> {
        let stem_c = width.ch(cfg.sim_stem).max(cfg.min_sim_stem);
        let stem = ConvBnRelu::new(1, stem_c, 7, 2, 3, true, vb.pp("stem"))?;
        let mut channels = [stem_c, 0, 0, 0, 0];
        let mut blocks = Vec::with_capacity(4);
        for i in 0..4 {
            let cout = width.ch(cfg.sim_blocks[i]);
            blocks.push(SimBlock::new(
                channels[i] + rgb[i],
                cout,
                vb.pp(format!("block{}", i + 1)),
            )?);
            channels[i + 1] = cout;
        }
        Ok(Self {
            stem,
            blocks,
            channels,
        })
    }

    /// The stem's output and the four blocks' outputs, for masks `sim` and the RGB features `rgb` (each at the
    /// resolution of the sim output it joins).
    pub(crate) fn forward_t(
        &self,
        sim: &Tensor,
        rgb: [&Tensor; 4],
        train: bool,
    ) -> Result<[Tensor; 5]> {
        let block = |i: usize, prev: &Tensor| -> Result<Tensor> {
            self.blocks[i].forward_t(&Tensor::cat(&[prev, rgb[i]], 1)?, train)
        };
        let s0 = self.stem.forward_t(sim, train)?;
        let b1 = block(0, &s0)?;
        let b2 = block(1, &b1)?;
        let b3 = block(2, &b2)?;
        let b4 = block(3, &b3)?;
        Ok([s0, b1, b2, b3, b4])
    }
}

/// The dual-branch network (see the module docs and [`DUAL`]).
#[derive(Debug, Clone)]
pub struct DualNet {
    cfg: DualConfig,
    encoder: ResNet50Encoder,
    sim: SimBranch,
    decoder: RasDecoder,
    mask_gain: Option<Tensor>,
}

impl DualNet {
    /// Builds [`DUAL`] under `vb`: `encoder.*` (torchvision ResNet-50 keys), `sim.stem.*`, `sim.blockK.*`,
    /// `decoder.*`, `mask_gain`.
    pub fn new(width: Width, vb: VarBuilder) -> Result<Self> {
        Self::with_config(DUAL, width, vb)
    }

    /// Builds the network of `cfg` (e.g. [`DUAL_PAPER`]) under `vb`.
    pub fn with_config(cfg: DualConfig, width: Width, vb: VarBuilder) -> Result<Self> {
        let encoder = ResNet50Encoder::new(width, vb.pp("encoder"))?;
        let rgb = [
            encoder.stem_channels,
            encoder.layer_channels[0],
            encoder.layer_channels[1],
            encoder.layer_channels[2],
        ];
        let sim = SimBranch::new(&cfg, width, cfg.rgb_inputs.map(|k| rgb[k]), &vb.pp("sim"))?;
        let [_, b1, b2, b3, b4] = sim.channels;
        let [l1, l2, l3, l4] = encoder.layer_channels;
        let decoder = RasDecoder::new(
            width,
            l4 + b4,
            [l3 + b3, l2 + b2, l1 + b1],
            vb.pp("decoder"),
        )?;
        let mask_gain = if cfg.mask_residual {
            Some(vb.get_with_hints(1, "mask_gain", candle_nn::Init::Const(MASK_GAIN_INIT))?)
        } else {
            None
        };
        Ok(Self {
            cfg,
            encoder,
            sim,
            decoder,
            mask_gain,
        })
    }

    /// The RGB encoder.
    pub fn encoder(&self) -> &ResNet50Encoder {
        &self.encoder
    }

    /// Logits N×1×H×W from normalised frames N×3×H×W and simulated masks N×1×H×W in [0, 1].
    pub fn forward_t(&self, x: &Tensor, sim: &Tensor, train: bool) -> Result<Tensor> {
        let (_, _, h, w) = x.dims4()?;
        check_size(h, w)?;
        check_sim_shape(x, sim)?;
        let f = self.encoder.forward_t(x, train)?;
        let rgb = [&f.stem, &f.layers[0], &f.layers[1], &f.layers[2]];
        let [_, b1, b2, b3, b4] =
            self.sim
                .forward_t(sim, self.cfg.rgb_inputs.map(|k| rgb[k]), train)?;
        let [e1, e2, e3, e4] = &f.layers;
        let deep = Tensor::cat(&[e4, &b4], 1)?;
        let k3 = Tensor::cat(&[e3, &b3], 1)?;
        let k2 = Tensor::cat(&[e2, &b2], 1)?;
        let k1 = Tensor::cat(&[e1, &b1], 1)?;
        let logits = self.decoder.forward_t(&deep, [&k3, &k2, &k1], train)?;
        match &self.mask_gain {
            Some(g) => add_mask_residual(&logits, sim, g),
            None => Ok(logits),
        }
    }
}

/// The direct mask path of [`DualConfig::mask_residual`]: `logits + g · (2·mask − 1)`.
pub(crate) fn add_mask_residual(logits: &Tensor, sim: &Tensor, gain: &Tensor) -> Result<Tensor> {
    Ok(logits.add(&sim.affine(2.0, -1.0)?.broadcast_mul(gain)?)?)
}

/// Checks that the simulated masks `sim` are N×1×H×W for frames N×3×H×W.
pub(crate) fn check_sim_shape(x: &Tensor, sim: &Tensor) -> Result<()> {
    let (n, _, h, w) = x.dims4()?;
    let (sn, sc, sh, sw) = sim.dims4()?;
    if (sn, sc, sh, sw) != (n, 1, h, w) {
        return Err(ModelError::Input(format!(
            "simulated masks are {sn}×{sc}×{sh}×{sw}, the frames need {n}×1×{h}×{w}"
        )));
    }
    Ok(())
}

impl NetModule for DualNet {
    /// `sim` is required.
    fn forward_t(&self, x: &Tensor, sim: Option<&Tensor>, train: bool) -> Result<Tensor> {
        let sim =
            sim.ok_or_else(|| ModelError::Input("the dual network needs simulated masks".into()))?;
        DualNet::forward_t(self, x, sim, train)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// The dual network's [`Architecture`]: "dual" ([`DUAL`], [`DualArch::DEFAULT`]) or "dual-paper"
/// ([`DUAL_PAPER`], [`DualArch::PAPER`]).
#[derive(Debug, Clone, Copy)]
pub struct DualArch {
    paper: bool,
}

impl DualArch {
    /// kinseg's dual network, "dual".
    pub const DEFAULT: Self = Self { paper: false };
    /// The paper's, "dual-paper".
    pub const PAPER: Self = Self { paper: true };
}

impl Default for DualArch {
    fn default() -> Self {
        Self::DEFAULT
    }
}

impl Architecture for DualArch {
    fn name(&self) -> &'static str {
        if self.paper {
            "dual-paper"
        } else {
            "dual"
        }
    }

    fn needs_sim_mask(&self) -> bool {
        true
    }

    /// RASNet: the RGB branch is its ResNet-50 and the decoder its decoder.
    fn image_only_twin(&self) -> Option<&'static str> {
        Some("rasnet")
    }

    fn has_batch_norm(&self) -> bool {
        true
    }

    /// The slope of the peak resident memory of `kinseg bench --train --size 128x128 --width 0.25` between
    /// batches 2 and 8 (1 447 B/px on the CPU), scaled to width 1 and rounded down.
    fn activation_bytes_per_pixel(&self) -> f64 {
        5_500.0
    }

    fn torchvision_encoder(&self) -> Option<EncoderArch> {
        Some(EncoderArch::Resnet50)
    }

    fn build(&self, width: Width, vb: VarBuilder) -> Result<Box<dyn NetModule>> {
        let cfg = if self.paper { DUAL_PAPER } else { DUAL };
        Ok(Box::new(DualNet::with_config(cfg, width, vb)?))
    }
}
