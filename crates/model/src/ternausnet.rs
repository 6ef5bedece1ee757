//! TernausNet-11: a U-Net with a VGG-11 encoder.
//!
//! Iglovikov & Shvets, "TernausNet: U-Net with VGG11 Encoder Pre-Trained on ImageNet for Image Segmentation",
//! arXiv:1801.05746 (2018); the layer table follows `UNet11` of ternaus/robot-surgery-segmentation
//! (`models.py`, MIT), as used by Shvets et al. 2018 for robotic instrument segmentation (SPEC §5).
//!
//! Encoder: torchvision VGG-11 `features` convolutions 0, 3, 6, 8, 11, 13, 16, 18 (keys
//! `encoder.features.N.{weight,bias}`, so a torchvision `features.N.*` file maps one-to-one), each + ReLU,
//! with 2×2 max-pools between stages. No batch norm anywhere. `DecoderBlock(in, mid, out)` = conv3×3(in, mid)
//! + ReLU → ConvTranspose(mid, out, k4, s2, p1) + ReLU; 32 base filters.
//!
//! # Shapes
//! Published widths (multiply every channel count by the width multiplier, minimum 8), input N×3×H×W with
//! H, W divisible by 32:
//!
//! | tensor | shape |
//! |---|---|
//! | conv1 (3→64) | N×64×H×W |
//! | conv2 (64→128) | N×128×H/2×W/2 |
//! | conv3 (128→256→256) | N×256×H/4×W/4 |
//! | conv4 (256→512→512) | N×512×H/8×W/8 |
//! | conv5 (512→512→512) | N×512×H/16×W/16 |
//! | center = Dec(512, 512, 256)(pool(conv5)) | N×256×H/16×W/16 |
//! | dec5 = Dec(768, 512, 256)[center, conv5] | N×256×H/8×W/8 |
//! | dec4 = Dec(768, 512, 128)[dec5, conv4] | N×128×H/4×W/4 |
//! | dec3 = Dec(384, 256, 64)[dec4, conv3] | N×64×H/2×W/2 |
//! | dec2 = Dec(192, 128, 32)[dec3, conv2] | N×32×H×W |
//! | dec1 = conv3×3(96, 32) + ReLU [dec2, conv1] | N×32×H×W |
//! | logits = conv1×1(32, 1) | N×1×H×W |

use std::any::Any;

use candle_core::{Module, Tensor};
use candle_nn::VarBuilder;

use crate::arch::{Architecture, EncoderArch, NetModule};
use crate::error::Result;
use crate::layers::{check_size, conv2d, conv_transpose2d, max_pool2x2, Conv, Width};

/// torchvision VGG-11 `features` indices of the convolutions TernausNet uses, with published (in, out).
pub const VGG11_CONVS: [(usize, usize, usize); 8] = [
    (0, 3, 64),
    (3, 64, 128),
    (6, 128, 256),
    (8, 256, 256),
    (11, 256, 512),
    (13, 512, 512),
    (16, 512, 512),
    (18, 512, 512),
];

/// Which convolutions (indices into [`VGG11_CONVS`]) form each of the five stages; a 2×2 max-pool precedes
/// every stage but the first.
const STAGES: [&[usize]; 5] = [&[0], &[1], &[2, 3], &[4, 5], &[6, 7]];

/// The VGG-11 encoder of TernausNet (eval and train are the same: no batch norm, no dropout).
#[derive(Debug, Clone)]
pub struct Vgg11Encoder {
    convs: Vec<Conv>,
    /// Output channels of each stage.
    pub stage_channels: [usize; 5],
}

impl Vgg11Encoder {
    /// Builds under `vb` with keys `features.N.{weight,bias}`.
    pub fn new(width: Width, vb: VarBuilder) -> Result<Self> {
        let mut convs = Vec::with_capacity(8);
        for &(idx, cin, cout) in &VGG11_CONVS {
            let cin = if idx == 0 { 3 } else { width.ch(cin) };
            convs.push(conv2d(
                cin,
                width.ch(cout),
                3,
                1,
                1,
                true,
                vb.pp(format!("features.{idx}")),
            )?);
        }
        let stage_channels = [64, 128, 256, 512, 512].map(|c| width.ch(c));
        Ok(Self {
            convs,
            stage_channels,
        })
    }

    /// The five stage outputs conv1 … conv5, each after its stage's last ReLU.
    pub fn forward(&self, x: &Tensor) -> Result<Vec<Tensor>> {
        let mut outs: Vec<Tensor> = Vec::with_capacity(5);
        let mut h = x.clone();
        for (s, convs) in STAGES.iter().enumerate() {
            if s > 0 {
                h = max_pool2x2(&h)?;
            }
            for &i in convs.iter() {
                h = self.convs[i].forward_relu(&h)?;
            }
            outs.push(h.clone());
        }
        Ok(outs)
    }
}

/// TernausNet's `DecoderBlock`: conv3×3 + ReLU → ConvTranspose(k4, s2, p1) + ReLU (keys `conv.*`, `deconv.*`).
#[derive(Debug, Clone)]
struct DecoderBlock {
    conv: Conv,
    deconv: Conv,
}

impl DecoderBlock {
    fn new(cin: usize, mid: usize, cout: usize, vb: VarBuilder) -> Result<Self> {
        Ok(Self {
            conv: conv2d(cin, mid, 3, 1, 1, true, vb.pp("conv"))?,
            deconv: conv_transpose2d(mid, cout, 4, 2, 1, vb.pp("deconv"))?,
        })
    }

    fn forward(&self, x: &Tensor) -> Result<Tensor> {
        Ok(self.deconv.forward_relu(&self.conv.forward_relu(x)?)?)
    }
}

/// TernausNet-11's decoder: `center`, `dec5` … `dec2` (DecoderBlocks), `dec1` (conv3×3 + ReLU) and `final`
/// (conv1×1), under the network's own prefix. A second branch's features can join every skip: `extra[i]` more
/// input channels for `center`, `dec5`, `dec4`, `dec3`, `dec2` (all 0 in TernausNet-11; the sim branch's in
/// [`crate::dual_vgg`]).
#[derive(Debug, Clone)]
pub(crate) struct TernausDecoder {
    center: DecoderBlock,
    dec5: DecoderBlock,
    dec4: DecoderBlock,
    dec3: DecoderBlock,
    dec2: DecoderBlock,
    dec1: Conv,
    last: Conv,
}

impl TernausDecoder {
    /// For an encoder with `stages` channels (conv1 … conv5).
    pub(crate) fn new(
        width: Width,
        stages: [usize; 5],
        extra: [usize; 5],
        vb: &VarBuilder,
    ) -> Result<Self> {
        let [c1, c2, c3, c4, c5] = stages;
        let nf = 32usize;
        let w = |c: usize| width.ch(c);
        let block = |cin: usize, mid: usize, cout: usize, name: &str| {
            DecoderBlock::new(cin, w(mid), w(cout), vb.pp(name))
        };
        let center = block(c5 + extra[0], nf * 16, nf * 8, "center")?;
        let dec5 = block(w(nf * 8) + c5 + extra[1], nf * 16, nf * 8, "dec5")?;
        let dec4 = block(w(nf * 8) + c4 + extra[2], nf * 16, nf * 4, "dec4")?;
        let dec3 = block(w(nf * 4) + c3 + extra[3], nf * 8, nf * 2, "dec3")?;
        let dec2 = block(w(nf * 2) + c2 + extra[4], nf * 4, nf, "dec2")?;
        let dec1 = conv2d(w(nf) + c1, w(nf), 3, 1, 1, true, vb.pp("dec1"))?;
        let last = conv2d(w(nf), 1, 1, 1, 0, true, vb.pp("final"))?;
        Ok(Self {
            center,
            dec5,
            dec4,
            dec3,
            dec2,
            dec1,
            last,
        })
    }

    /// Logits from the encoder's stages `e` (conv1 … conv5) and the second branch's features `extra` for the
    /// same five inputs as [`TernausDecoder::new`]'s (empty slices in TernausNet-11): `center` reads
    /// `[pool(conv5), extra[0]]`, `dec5` `[center, conv5, extra[1]]`, … `dec2` `[dec3, conv2, extra[4]]`, `dec1`
    /// `[dec2, conv1]`.
    pub(crate) fn forward(&self, e: &[Tensor], extra: [&[&Tensor]; 5]) -> Result<Tensor> {
        // The channel concatenation of a decoder input; a lone tensor is passed as it is.
        let cat = |first: &Tensor, skip: Option<&Tensor>, more: &[&Tensor]| -> Result<Tensor> {
            let mut parts: Vec<&Tensor> = vec![first];
            parts.extend(skip);
            parts.extend_from_slice(more);
            if parts.len() == 1 {
                return Ok(first.clone());
            }
            Ok(Tensor::cat(&parts, 1)?)
        };
        let center = self
            .center
            .forward(&cat(&max_pool2x2(&e[4])?, None, extra[0])?)?;
        let d5 = self.dec5.forward(&cat(&center, Some(&e[4]), extra[1])?)?;
        let d4 = self.dec4.forward(&cat(&d5, Some(&e[3]), extra[2])?)?;
        let d3 = self.dec3.forward(&cat(&d4, Some(&e[2]), extra[3])?)?;
        let d2 = self.dec2.forward(&cat(&d3, Some(&e[1]), extra[4])?)?;
        let d1 = self.dec1.forward_relu(&Tensor::cat(&[&d2, &e[0]], 1)?)?;
        Ok(self.last.forward(&d1)?)
    }
}

/// TernausNet-11 (see the module docs for the layer table).
#[derive(Debug, Clone)]
pub struct TernausNet11 {
    encoder: Vgg11Encoder,
    decoder: TernausDecoder,
}

impl TernausNet11 {
    /// Builds under `vb`: `encoder.features.N.*`, `center.*`, `dec5.*` … `dec2.*`, `dec1.*`, `final.*`.
    pub fn new(width: Width, vb: VarBuilder) -> Result<Self> {
        let encoder = Vgg11Encoder::new(width, vb.pp("encoder"))?;
        let decoder = TernausDecoder::new(width, encoder.stage_channels, [0; 5], &vb)?;
        Ok(Self { encoder, decoder })
    }

    /// The encoder.
    pub fn encoder(&self) -> &Vgg11Encoder {
        &self.encoder
    }

    /// Logits N×1×H×W from normalised frames N×3×H×W.
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        let (_, _, h, w) = x.dims4()?;
        check_size(h, w)?;
        let e = self.encoder.forward(x)?;
        self.decoder.forward(&e, [&[]; 5])
    }
}

impl NetModule for TernausNet11 {
    /// `sim` and `train` are ignored (no batch norm).
    fn forward_t(&self, x: &Tensor, _sim: Option<&Tensor>, _train: bool) -> Result<Tensor> {
        self.forward(x)
    }

    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// TernausNet-11's [`Architecture`] ("ternausnet11", alias "ternausnet").
#[derive(Debug, Clone, Copy, Default)]
pub struct TernausNet11Arch;

impl Architecture for TernausNet11Arch {
    fn name(&self) -> &'static str {
        "ternausnet11"
    }

    fn aliases(&self) -> &'static [&'static str] {
        &["ternausnet"]
    }

    fn needs_sim_mask(&self) -> bool {
        false
    }

    fn has_batch_norm(&self) -> bool {
        false
    }

    /// The slope of the peak resident memory of `kinseg bench --train --size 128x128 --width 0.25` between
    /// batches 2 and 8 (848 B/px on the CPU), scaled to width 1 and rounded down.
    fn activation_bytes_per_pixel(&self) -> f64 {
        3_200.0
    }

    fn torchvision_encoder(&self) -> Option<EncoderArch> {
        Some(EncoderArch::Vgg11)
    }

    fn build(&self, width: Width, vb: VarBuilder) -> Result<Box<dyn NetModule>> {
        Ok(Box::new(TernausNet11::new(width, vb)?))
    }
}
