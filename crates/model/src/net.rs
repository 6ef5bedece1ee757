//! Every network behind one type: [`Network`] owns the weights (a candle `VarMap`) and the module its
//! [`Architecture`] built, knows its kind, width and (optionally) its fixed input size, initialises
//! deterministically from a seed, and converts images to tensors (ImageNet normalisation in one place:
//! [`frames_to_tensor`]).

use std::fmt;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};
use image::{GrayImage, RgbImage};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::arch::{Architecture, NetModule};
use crate::dual::DualNet;
use crate::error::{ModelError, Result};
use crate::layers::{Width, IMAGENET_MEAN, IMAGENET_STD};
use crate::rasnet::RasNet;
use crate::registry::ModelKind;
use crate::ternausnet::TernausNet11;

/// A network with its weights.
pub struct Network {
    kind: ModelKind,
    width: Width,
    varmap: VarMap,
    module: Box<dyn NetModule>,
    device: Device,
    input_size: Option<(u32, u32)>,
}

impl fmt::Debug for Network {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Network")
            .field("kind", &self.kind)
            .field("width", &self.width)
            .field("parameters", &self.num_parameters())
            .field("input_size", &self.input_size)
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
        Self::with_architecture(kind.architecture(), width, seed, device)
    }

    /// As [`Network::new_on`] for any [`Architecture`], registered or defined outside the crate: the module
    /// `arch` builds, initialised from `seed` as [`Network::new`] describes. The network trains
    /// ([`crate::train()`] with `TrainConfig::model = ModelKind::of(arch)`), checkpoints
    /// ([`crate::save_checkpoint`], [`crate::checkpoint::load_checkpoint_as`]) and predicts
    /// ([`crate::Segmenter`]) like the registered ones.
    pub fn with_architecture(
        arch: &'static dyn Architecture,
        width: Width,
        seed: u64,
        device: Device,
    ) -> Result<Self> {
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &device);
        let module = arch.build(width, vb)?;
        let n = Self {
            kind: ModelKind::of(arch),
            width,
            varmap,
            module,
            device,
            input_size: None,
        };
        n.seeded_init(seed)?;
        Ok(n)
    }

    /// Records the input size (H×W, px) the network was trained at and expects: reported by
    /// [`crate::Segmenter::input_size`] so that pipelines resize frames to it. Refused when the architecture
    /// does not accept that size.
    pub fn with_input_size(mut self, height: u32, width: u32) -> Result<Self> {
        self.kind
            .check_input_size(height as usize, width as usize)?;
        self.input_size = Some((height, width));
        Ok(self)
    }

    /// The input size (H×W, px) set by [`Network::with_input_size`] or from a checkpoint's metadata; `None`
    /// for a fresh network.
    pub fn input_size(&self) -> Option<(u32, u32)> {
        self.input_size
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

    /// The trainable variables (everything except batch-norm running statistics) with their keys, sorted by
    /// key: what the optimiser steps.
    pub fn trainable_vars(&self) -> Result<Vec<(String, candle_core::Var)>> {
        Ok(self
            .sorted_vars()?
            .into_iter()
            .filter(|(k, _)| !k.ends_with(".running_mean") && !k.ends_with(".running_var"))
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
        self.module.forward_t(x, sim, train)
    }

    /// The built module.
    pub fn module(&self) -> &dyn NetModule {
        self.module.as_ref()
    }

    /// The VGG-11 encoder, for TernausNet-11.
    pub fn vgg11_encoder(&self) -> Option<&crate::ternausnet::Vgg11Encoder> {
        let any = self.module.as_any();
        any.downcast_ref::<TernausNet11>()
            .map(TernausNet11::encoder)
    }

    /// The ResNet-50 encoder, for RASNet and the dual network.
    pub fn resnet50_encoder(&self) -> Option<&crate::resnet::ResNet50Encoder> {
        let any = self.module.as_any();
        any.downcast_ref::<RasNet>()
            .map(RasNet::encoder)
            .or_else(|| any.downcast_ref::<DualNet>().map(DualNet::encoder))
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
