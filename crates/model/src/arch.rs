//! What a network is, behind one object-safe trait: [`Architecture`] describes a network (its name, its
//! inputs, its input-size rule, its memory use) and builds its module ([`NetModule`]) from a `VarBuilder`.
//! TernausNet-11, RASNet and the dual network implement it in their own files; the registry
//! ([`crate::registry`]) lists them. A network defined outside the crate implements the same trait and goes
//! to [`crate::Network::with_architecture`].

use std::any::Any;
use std::fmt;
use std::str::FromStr;

use candle_core::Tensor;
use candle_nn::VarBuilder;

use crate::error::{ModelError, Result};
use crate::layers::{check_size, Width};

/// A network architecture: everything the crate needs to know about a network besides its weights.
///
/// Object-safe: the registry and [`crate::ModelKind`] hold `&'static dyn Architecture`.
pub trait Architecture: Send + Sync {
    /// The CLI / checkpoint name ("ternausnet11", "rasnet", "dual"): lowercase, unique in the registry.
    fn name(&self) -> &'static str;

    /// Other names accepted when parsing ("ternausnet" for TernausNet-11).
    fn aliases(&self) -> &'static [&'static str] {
        &[]
    }

    /// Whether the network takes the simulated mask as a second input.
    fn needs_sim_mask(&self) -> bool;

    /// Whether the network has batch norm (training then needs batches of at least 2).
    fn has_batch_norm(&self) -> bool;

    /// Checks an input size (px): `Ok` when the network accepts H×W, else why not. The default is the rule
    /// of networks that halve the resolution five times: H and W positive multiples of 32
    /// ([`ModelError::InputSize`]).
    fn check_input_size(&self, height: usize, width: usize) -> Result<()> {
        check_size(height, width)
    }

    /// Bytes of activation memory per input pixel and sample of one training step at width 1.0 (activations
    /// kept for the backward pass, their gradients, candle's intermediate copies): the input of the
    /// training-memory estimate ([`crate::estimate_training_bytes`]).
    fn activation_bytes_per_pixel(&self) -> f64;

    /// For a network that reads simulated masks: the registered image-only network with the same image
    /// encoder and decoder (what the mask adds is measured against it). `None` for the others.
    fn image_only_twin(&self) -> Option<&'static str> {
        None
    }

    /// The torchvision encoder whose ImageNet weights can initialise this network, if any.
    fn torchvision_encoder(&self) -> Option<EncoderArch> {
        None
    }

    /// Builds the module with its variables under `vb` (PyTorch key names) at width multiplier `width`.
    fn build(&self, width: Width, vb: VarBuilder) -> Result<Box<dyn NetModule>>;
}

/// A built network module: logits from normalised frames (and simulated masks).
pub trait NetModule: fmt::Debug + Send + Sync {
    /// Logits N×1×H×W. `x`: normalised frames N×3×H×W; `sim`: masks N×1×H×W in [0, 1] (for networks that
    /// need them, ignored by the others); `train`: batch statistics in batch norms (and running-statistics
    /// updates).
    fn forward_t(&self, x: &Tensor, sim: Option<&Tensor>, train: bool) -> Result<Tensor>;

    /// The module as `Any`, for accessors of a concrete network's parts (its encoder).
    fn as_any(&self) -> &dyn Any;
}

/// Which torchvision encoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EncoderArch {
    /// VGG-11 (TernausNet-11's encoder).
    Vgg11,
    /// ResNet-50 (RASNet's and the dual network's RGB encoder).
    Resnet50,
}

impl FromStr for EncoderArch {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "vgg11" => Ok(Self::Vgg11),
            "resnet50" => Ok(Self::Resnet50),
            other => Err(ModelError::Input(format!(
                "unknown encoder {other:?}; expected vgg11 or resnet50"
            ))),
        }
    }
}
