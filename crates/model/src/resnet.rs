//! The ResNet-50 encoder of RASNet and of the dual-branch network (torchvision's layout, v1.5: the stride
//! sits on the 3×3 convolution of each bottleneck).
//!
//! He, Zhang, Ren & Sun, "Deep Residual Learning for Image Recognition", CVPR 2016. Keys follow torchvision
//! exactly (`conv1`, `bn1`, `layerK.B.conv1` … `bn3`, `layerK.0.downsample.{0,1}`), so a torchvision state dict
//! maps one-to-one; `fc.*` is not used.
//!
//! # Shapes
//! Published widths, input N×3×H×W (256×320 in brackets):
//!
//! | stage | shape |
//! |---|---|
//! | stem = ReLU(bn1(conv1 7×7/2)) | N×64×H/2×W/2 (128×160) |
//! | pool = MaxPool(3, 2, 1) | N×64×H/4×W/4 |
//! | layer1 (3 bottlenecks, 64) | N×256×H/4×W/4 (64×80) |
//! | layer2 (4, 128, /2) | N×512×H/8×W/8 (32×40) |
//! | layer3 (6, 256, /2) | N×1024×H/16×W/16 (16×20) |
//! | layer4 (3, 512, /2) | N×2048×H/32×W/32 (8×10) |

use candle_core::{Module, ModuleT, Tensor};
use candle_nn::VarBuilder;

use crate::error::Result;
use crate::layers::{batch_norm, conv2d, max_pool3x3s2p1, BatchNorm2d, Conv, Width};

/// (blocks, planes, stride) of layer1 … layer4.
pub const RESNET50_LAYERS: [(usize, usize, usize); 4] =
    [(3, 64, 1), (4, 128, 2), (6, 256, 2), (3, 512, 2)];

/// Bottleneck expansion.
const EXPANSION: usize = 4;

#[derive(Debug, Clone)]
struct Bottleneck {
    conv1: Conv,
    bn1: BatchNorm2d,
    conv2: Conv,
    bn2: BatchNorm2d,
    conv3: Conv,
    bn3: BatchNorm2d,
    downsample: Option<(Conv, BatchNorm2d)>,
}

impl Bottleneck {
    fn new(cin: usize, planes: usize, cout: usize, stride: usize, vb: VarBuilder) -> Result<Self> {
        let downsample = if stride != 1 || cin != cout {
            Some((
                conv2d(cin, cout, 1, stride, 0, false, vb.pp("downsample.0"))?,
                batch_norm(cout, vb.pp("downsample.1"))?,
            ))
        } else {
            None
        };
        Ok(Self {
            conv1: conv2d(cin, planes, 1, 1, 0, false, vb.pp("conv1"))?,
            bn1: batch_norm(planes, vb.pp("bn1"))?,
            conv2: conv2d(planes, planes, 3, stride, 1, false, vb.pp("conv2"))?,
            bn2: batch_norm(planes, vb.pp("bn2"))?,
            conv3: conv2d(planes, cout, 1, 1, 0, false, vb.pp("conv3"))?,
            bn3: batch_norm(cout, vb.pp("bn3"))?,
            downsample,
        })
    }

    fn forward_t(&self, x: &Tensor, train: bool) -> Result<Tensor> {
        let h = self
            .bn1
            .forward_fused(&self.conv1.forward(x)?, None, true, train)?;
        let h = self
            .bn2
            .forward_fused(&self.conv2.forward(&h)?, None, true, train)?;
        let identity = match &self.downsample {
            Some((conv, bn)) => bn.forward_t(&conv.forward(x)?, train)?,
            None => x.clone(),
        };
        // bn3, the residual addition and the ReLU in one pass.
        Ok(self
            .bn3
            .forward_fused(&self.conv3.forward(&h)?, Some(&identity), true, train)?)
    }
}

/// Stage outputs of the ResNet-50 encoder.
#[derive(Debug, Clone)]
pub struct ResNetFeatures {
    /// After conv1, bn1, ReLU; before the max-pool (H/2).
    pub stem: Tensor,
    /// layer1 … layer4 (H/4, H/8, H/16, H/32).
    pub layers: [Tensor; 4],
}

/// The ResNet-50 encoder.
#[derive(Debug, Clone)]
pub struct ResNet50Encoder {
    conv1: Conv,
    bn1: BatchNorm2d,
    layers: Vec<Vec<Bottleneck>>,
    /// Channels of the stem.
    pub stem_channels: usize,
    /// Channels of layer1 … layer4.
    pub layer_channels: [usize; 4],
}

impl ResNet50Encoder {
    /// Builds under `vb` with torchvision's keys.
    pub fn new(width: Width, vb: VarBuilder) -> Result<Self> {
        let stem_channels = width.ch(64);
        let mut cin = stem_channels;
        let mut layers = Vec::with_capacity(4);
        let mut layer_channels = [0; 4];
        for (k, &(blocks, planes, stride)) in RESNET50_LAYERS.iter().enumerate() {
            let p = width.ch(planes);
            let cout = width.ch(planes * EXPANSION);
            let mut layer = Vec::with_capacity(blocks);
            for b in 0..blocks {
                let s = if b == 0 { stride } else { 1 };
                layer.push(Bottleneck::new(
                    cin,
                    p,
                    cout,
                    s,
                    vb.pp(format!("layer{}.{b}", k + 1)),
                )?);
                cin = cout;
            }
            layer_channels[k] = cout;
            layers.push(layer);
        }
        Ok(Self {
            conv1: conv2d(3, stem_channels, 7, 2, 3, false, vb.pp("conv1"))?,
            bn1: batch_norm(stem_channels, vb.pp("bn1"))?,
            layers,
            stem_channels,
            layer_channels,
        })
    }

    /// The stem and layer1 … layer4 outputs; `train` selects batch statistics (and updates the running ones).
    pub fn forward_t(&self, x: &Tensor, train: bool) -> Result<ResNetFeatures> {
        let stem = self
            .bn1
            .forward_fused(&self.conv1.forward(x)?, None, true, train)?;
        let mut h = max_pool3x3s2p1(&stem)?;
        let mut outs = Vec::with_capacity(4);
        for layer in &self.layers {
            for block in layer {
                h = block.forward_t(&h, train)?;
            }
            outs.push(h.clone());
        }
        let [l1, l2, l3, l4]: [Tensor; 4] = outs
            .try_into()
            .map_err(|_| crate::error::ModelError::Input("ResNet-50 has four layers".into()))?;
        Ok(ResNetFeatures {
            stem,
            layers: [l1, l2, l3, l4],
        })
    }
}
