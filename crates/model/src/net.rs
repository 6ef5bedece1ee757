//! The three networks behind one type: [`Network`] owns the weights (a candle `VarMap`), knows its kind and
//! width, initialises deterministically from a seed, and converts images to tensors (ImageNet normalisation
//! in one place: [`frames_to_tensor`]).

use std::fmt;
use std::str::FromStr;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use image::{GrayImage, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::dual::DualNet;
use crate::error::{ModelError, Result};
use crate::layers::{Width, IMAGENET_MEAN, IMAGENET_STD};
use crate::rasnet::RasNet;
use crate::ternausnet::TernausNet11;

/// Which network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// TernausNet-11 (VGG-11 U-Net), frames only.
    Ternausnet11,
    /// RASNet (ResNet-50, attention fusion decoder), frames only.
    Rasnet,
    /// The paper's dual-branch network: frames and simulated masks.
    Dual,
}

impl ModelKind {
    /// The CLI / checkpoint name.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Ternausnet11 => "ternausnet11",
            Self::Rasnet => "rasnet",
            Self::Dual => "dual",
        }
    }

    /// Whether the network takes the simulated mask as a second input.
    pub fn needs_sim_mask(self) -> bool {
        self == Self::Dual
    }

    /// Whether the network has batch norm (training then needs batches of at least 2).
    pub fn has_batch_norm(self) -> bool {
        self != Self::Ternausnet11
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for ModelKind {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "ternausnet11" | "ternausnet" => Ok(Self::Ternausnet11),
            "rasnet" => Ok(Self::Rasnet),
            "dual" => Ok(Self::Dual),
            other => Err(ModelError::Input(format!(
                "unknown model {other:?}; expected ternausnet11, rasnet or dual"
            ))),
        }
    }
}

#[derive(Debug, Clone)]
enum Net {
    Ternaus(TernausNet11),
    Ras(RasNet),
    Dual(DualNet),
}

/// A network with its weights.
pub struct Network {
    kind: ModelKind,
    width: Width,
    varmap: VarMap,
    net: Net,
    device: Device,
}

impl fmt::Debug for Network {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Network")
            .field("kind", &self.kind)
            .field("width", &self.width)
            .field("parameters", &self.num_parameters())
            .finish()
    }
}

impl Network {
    /// A freshly initialised network on the CPU: convolution weights Kaiming-normal (fan-in, ReLU gain) from
    /// a ChaCha8 stream seeded with `seed` (in sorted key order), biases 0, batch norms γ = 1, β = 0, running
    /// mean 0, running variance 1. The same seed gives the same weights.
    pub fn new(kind: ModelKind, width: Width, seed: u64) -> Result<Self> {
        Self::new_on(kind, width, seed, default_device())
    }

    /// As [`Network::new`] on `device` (a CUDA device needs the `cuda` feature).
    pub fn new_on(kind: ModelKind, width: Width, seed: u64, device: Device) -> Result<Self> {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &device);
        let net = match kind {
            ModelKind::Ternausnet11 => Net::Ternaus(TernausNet11::new(width, vb)?),
            ModelKind::Rasnet => Net::Ras(RasNet::new(width, vb)?),
            ModelKind::Dual => Net::Dual(DualNet::new(width, vb)?),
        };
        let n = Self {
            kind,
            width,
            varmap,
            net,
            device,
        };
        n.seeded_init(seed)?;
        Ok(n)
    }

    fn seeded_init(&self, seed: u64) -> Result<()> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let vars = self.sorted_vars()?;
        let ranks: std::collections::HashMap<&str, usize> =
            vars.iter().map(|(k, v)| (k.as_str(), v.rank())).collect();
        for (name, var) in &vars {
            let dims = var.dims().to_vec();
            if name.ends_with(".weight") && dims.len() == 4 {
                // Conv (out, in, k, k) and ConvTranspose (in, out, k, k): fan-in over dims 1..
                let fan_in = dims[1] * dims[2] * dims[3];
                let std = (2.0 / fan_in as f64).sqrt();
                let count: usize = dims.iter().product();
                let data: Vec<f32> = (0..count)
                    .map(|_| (std * normal(&mut rng)) as f32)
                    .collect();
                var.set(&Tensor::from_vec(data, dims.as_slice(), &self.device)?)?;
            } else if let Some(stem) = name.strip_suffix(".bias") {
                if ranks.get(format!("{stem}.weight").as_str()) == Some(&4) {
                    var.set(&var.zeros_like()?)?;
                }
            }
        }
        Ok(())
    }

    /// All variables (weights, biases, batch-norm running statistics) sorted by key.
    pub fn sorted_vars(&self) -> Result<Vec<(String, candle_core::Var)>> {
        let data = self
            .varmap
            .data()
            .lock()
            .map_err(|_| ModelError::Input("weight map lock poisoned".into()))?;
        let mut vars: Vec<(String, candle_core::Var)> =
            data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(vars)
    }

    /// The trainable variables (everything except batch-norm running statistics), sorted by key.
    pub fn trainable_vars(&self) -> Result<Vec<candle_core::Var>> {
        Ok(self
            .sorted_vars()?
            .into_iter()
            .filter(|(k, _)| !k.ends_with(".running_mean") && !k.ends_with(".running_var"))
            .map(|(_, v)| v)
            .collect())
    }

    /// Number of scalar parameters (trainable and running statistics).
    pub fn num_parameters(&self) -> usize {
        self.sorted_vars()
            .map(|v| v.iter().map(|(_, t)| t.elem_count()).sum())
            .unwrap_or(0)
    }

    /// The weight map (keys as in PyTorch: `encoder.layer1.0.conv1.weight`, …).
    pub fn varmap(&self) -> &VarMap {
        &self.varmap
    }

    /// Mutable weight map (for loading checkpoints).
    pub fn varmap_mut(&mut self) -> &mut VarMap {
        &mut self.varmap
    }

    /// The network's kind.
    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// The width multiplier.
    pub fn width(&self) -> Width {
        self.width
    }

    /// The device the weights live on.
    pub fn device(&self) -> &Device {
        &self.device
    }

    /// Logits N×1×H×W. `x`: normalised frames N×3×H×W; `sim`: masks N×1×H×W in [0, 1] (needed by `dual`,
    /// ignored by the others); `train`: batch statistics in batch norms (and running-statistics updates).
    pub fn forward_t(&self, x: &Tensor, sim: Option<&Tensor>, train: bool) -> Result<Tensor> {
        match &self.net {
            Net::Ternaus(n) => n.forward(x),
            Net::Ras(n) => n.forward_t(x, train),
            Net::Dual(n) => {
                let sim = sim.ok_or_else(|| {
                    ModelError::Input("the dual network needs simulated masks".into())
                })?;
                n.forward_t(x, sim, train)
            }
        }
    }

    /// The VGG-11 encoder, for TernausNet-11.
    pub fn vgg11_encoder(&self) -> Option<&crate::ternausnet::Vgg11Encoder> {
        match &self.net {
            Net::Ternaus(n) => Some(n.encoder()),
            _ => None,
        }
    }

    /// The ResNet-50 encoder, for RASNet and the dual network.
    pub fn resnet50_encoder(&self) -> Option<&crate::resnet::ResNet50Encoder> {
        match &self.net {
            Net::Ras(n) => Some(n.encoder()),
            Net::Dual(n) => Some(n.encoder()),
            Net::Ternaus(_) => None,
        }
    }
}

/// The device networks are built on: the first CUDA GPU when built with the `cuda` feature and one is
/// present, else the CPU.
pub fn default_device() -> Device {
    Device::cuda_if_available(0).unwrap_or(Device::Cpu)
}

/// Standard normal draw (Box–Muller).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random::<f64>().max(f64::MIN_POSITIVE);
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Frames (all the same size) → N×3×H×W float32, `(v/255 − mean)/std` with ImageNet's mean and std.
pub fn frames_to_tensor(frames: &[RgbImage], device: &Device) -> Result<Tensor> {
    let (w, h) = same_size(frames.iter().map(|f| f.dimensions()))?;
    let plane = (w * h) as usize;
    let mut data = vec![0f32; frames.len() * 3 * plane];
    for (i, f) in frames.iter().enumerate() {
        let base = i * 3 * plane;
        for (p, px) in f.pixels().enumerate() {
            for c in 0..3 {
                data[base + c * plane + p] =
                    (f32::from(px.0[c]) / 255.0 - IMAGENET_MEAN[c]) / IMAGENET_STD[c];
            }
        }
    }
    Ok(Tensor::from_vec(
        data,
        (frames.len(), 3, h as usize, w as usize),
        device,
    )?)
}

/// Masks (0/255, all the same size) → N×1×H×W float32 in [0, 1].
pub fn masks_to_tensor(masks: &[GrayImage], device: &Device) -> Result<Tensor> {
    let (w, h) = same_size(masks.iter().map(|m| m.dimensions()))?;
    let mut data = Vec::with_capacity(masks.len() * (w * h) as usize);
    for m in masks {
        data.extend(m.as_raw().iter().map(|&v| f32::from(v) / 255.0));
    }
    Ok(Tensor::from_vec(
        data,
        (masks.len(), 1, h as usize, w as usize),
        device,
    )?)
}

fn same_size(mut sizes: impl Iterator<Item = (u32, u32)>) -> Result<(u32, u32)> {
    let first = sizes
        .next()
        .ok_or_else(|| ModelError::Input("empty batch".into()))?;
    for s in sizes {
        if s != first {
            return Err(ModelError::Input(format!(
                "images of different sizes in one batch: {}×{} and {}×{} (W×H)",
                first.0, first.1, s.0, s.1
            )));
        }
    }
    Ok(first)
}
