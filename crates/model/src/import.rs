//! Torchvision weight import: VGG-11 (`features.N.*`) and ResNet-50 (`conv1`, `bn1`, `layerK.B.*`, running
//! statistics) state dicts saved as safetensors load into the encoders. A `module.` prefix (DataParallel) is
//! stripped; `classifier.*`, `fc.*` and `num_batches_tracked` are ignored; every key the encoder needs must be
//! present with the encoder's shape (an error names the key and both shapes); a truncated or corrupt file is
//! refused. Everything is checked before any weight changes.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor};
use candle_nn::{VarBuilder, VarMap};

pub use crate::arch::EncoderArch;
use crate::checkpoint::read_safetensors;
use crate::error::{ModelError, Result};
use crate::layers::Width;
use crate::net::Network;
use crate::registry::ModelKind;
use crate::resnet::ResNet50Encoder;
use crate::ternausnet::Vgg11Encoder;

impl EncoderArch {
    /// The torchvision encoder of a network kind ([`crate::Architecture::torchvision_encoder`]); `None` for a
    /// network without one.
    pub fn of(kind: ModelKind) -> Option<Self> {
        kind.architecture().torchvision_encoder()
    }

    /// Whether a (prefix-stripped) torchvision key belongs to the encoder.
    fn uses(self, key: &str) -> bool {
        match self {
            Self::Vgg11 => key.starts_with("features."),
            Self::Resnet50 => !key.starts_with("fc.") && !key.ends_with("num_batches_tracked"),
        }
    }

    /// The key whose first dimension is the stem width (64 at width 1.0).
    fn stem_key(self) -> &'static str {
        match self {
            Self::Vgg11 => "features.0.weight",
            Self::Resnet50 => "conv1.weight",
        }
    }
}

/// Reads a torchvision safetensors file with a `module.` prefix stripped from every key.
pub fn read_torchvision(path: &Path) -> Result<HashMap<String, Tensor>> {
    let raw = read_safetensors(path, &Device::Cpu)?;
    Ok(raw
        .into_iter()
        .map(|(k, v)| {
            (
                k.strip_prefix("module.").map(str::to_string).unwrap_or(k),
                v,
            )
        })
        .collect())
}

/// Sets the variables of `vars` (encoder keys → Var) from `file` (torchvision keys), all checked first.
/// Returns how many tensors were set.
fn set_encoder(
    vars: &[(String, candle_core::Var)],
    file: &HashMap<String, Tensor>,
    path: &Path,
) -> Result<usize> {
    for (key, var) in vars {
        let t = file.get(key).ok_or_else(|| ModelError::MissingKey {
            path: path.to_path_buf(),
            key: key.clone(),
        })?;
        if t.dims() != var.dims() {
            return Err(ModelError::ShapeMismatch {
                path: path.to_path_buf(),
                key: key.clone(),
                file: t.dims().to_vec(),
                expected: var.dims().to_vec(),
            });
        }
    }
    for (key, var) in vars {
        if let Some(t) = file.get(key) {
            var.set(&t.to_dtype(DType::F32)?.to_device(var.device())?)?;
        }
    }
    Ok(vars.len())
}

/// Loads torchvision encoder weights into `net`'s encoder (`encoder.` + the torchvision key). Returns the
/// number of tensors set.
pub fn load_encoder_weights(net: &Network, path: &Path) -> Result<usize> {
    let arch = EncoderArch::of(net.kind()).ok_or_else(|| {
        ModelError::Input(format!(
            "{}: the {} network has no torchvision encoder to initialise from",
            path.display(),
            net.kind()
        ))
    })?;
    let file = read_torchvision(path)?;
    let vars: Vec<(String, candle_core::Var)> = net
        .sorted_vars()?
        .into_iter()
        .filter_map(|(k, v)| k.strip_prefix("encoder.").map(|s| (s.to_string(), v)))
        .filter(|(k, _)| arch.uses(k))
        .collect();
    set_encoder(&vars, &file, path)
}

/// The encoder of `arch` at the width its file implies (stem channels / 64), with the file's weights.
pub struct LoadedEncoder {
    arch: EncoderArch,
    vgg: Option<Vgg11Encoder>,
    resnet: Option<ResNet50Encoder>,
    _varmap: VarMap,
}

impl std::fmt::Debug for LoadedEncoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadedEncoder")
            .field("arch", &self.arch)
            .finish()
    }
}

impl LoadedEncoder {
    /// Builds the encoder and loads `path` into it.
    pub fn load(arch: EncoderArch, path: &Path) -> Result<Self> {
        let file = read_torchvision(path)?;
        let stem = file
            .get(arch.stem_key())
            .ok_or_else(|| ModelError::MissingKey {
                path: path.to_path_buf(),
                key: arch.stem_key().to_string(),
            })?;
        let width = Width::new(stem.dim(0)? as f64 / 64.0)?;
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let (vgg, resnet) = match arch {
            EncoderArch::Vgg11 => (Some(Vgg11Encoder::new(width, vb)?), None),
            EncoderArch::Resnet50 => (None, Some(ResNet50Encoder::new(width, vb)?)),
        };
        let mut vars: Vec<(String, candle_core::Var)> = varmap
            .data()
            .lock()
            .map_err(|_| ModelError::Input("weight map lock poisoned".into()))?
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        set_encoder(&vars, &file, path)?;
        Ok(Self {
            arch,
            vgg,
            resnet,
            _varmap: varmap,
        })
    }

    /// Eval-mode stage outputs, named: resnet50 `stem` (after conv1, bn1, ReLU; before the max-pool),
    /// `layer1` … `layer4`; vgg11 `conv1` … `conv5` (each after its stage's last ReLU).
    pub fn stages(&self, x: &Tensor) -> Result<Vec<(String, Tensor)>> {
        if let Some(v) = &self.vgg {
            let outs = v.forward(x)?;
            return Ok(outs
                .into_iter()
                .enumerate()
                .map(|(i, t)| (format!("conv{}", i + 1), t))
                .collect());
        }
        if let Some(r) = &self.resnet {
            let f = r.forward_t(x, false)?;
            let mut out = vec![("stem".to_string(), f.stem)];
            out.extend(
                f.layers
                    .into_iter()
                    .enumerate()
                    .map(|(i, t)| (format!("layer{}", i + 1), t)),
            );
            return Ok(out);
        }
        Err(ModelError::Input(format!(
            "no encoder built for {:?}",
            self.arch
        )))
    }
}

/// `kinseg encoder`: loads `weights` into the `arch` encoder, runs it on the tensor `input` of `input_file`
/// and writes the named stage outputs to `out` (atomically). Returns the stage names and shapes.
pub fn run_encoder_files(
    arch: EncoderArch,
    weights: &Path,
    input_file: &Path,
    out: &Path,
) -> Result<Vec<(String, Vec<usize>)>> {
    let enc = LoadedEncoder::load(arch, weights)?;
    let inputs = read_safetensors(input_file, &Device::Cpu)?;
    let x = inputs
        .get("input")
        .ok_or_else(|| ModelError::MissingKey {
            path: input_file.to_path_buf(),
            key: "input".into(),
        })?
        .to_dtype(DType::F32)?;
    let dims = x.dims().to_vec();
    if dims.len() != 4 || dims[1] != 3 || dims[2] % 2 != 0 || dims[3] % 2 != 0 {
        return Err(ModelError::Input(format!(
            "{}: \"input\" is {dims:?}; expected N×3×H×W with even H and W",
            input_file.display()
        )));
    }
    let stages = enc.stages(&x)?;
    let shapes = stages
        .iter()
        .map(|(k, t)| (k.clone(), t.dims().to_vec()))
        .collect();
    let map: HashMap<String, Tensor> = stages.into_iter().collect();
    let tmp = out.with_extension(format!("safetensors.tmp-{}", std::process::id()));
    let fail = |e: &dyn std::fmt::Display| {
        let _ = std::fs::remove_file(&tmp);
        ModelError::Io {
            path: out.to_path_buf(),
            source: std::io::Error::other(format!("cannot write: {e}")),
        }
    };
    candle_core::safetensors::save(&map, &tmp).map_err(|e| fail(&e))?;
    std::fs::File::open(&tmp)
        .and_then(|f| f.sync_all())
        .map_err(|e| fail(&e))?;
    std::fs::rename(&tmp, out).map_err(|e| fail(&e))?;
    Ok(shapes)
}
