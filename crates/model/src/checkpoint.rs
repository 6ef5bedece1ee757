//! Checkpoints: the weights as safetensors (every variable of the network's `VarMap`, PyTorch key names)
//! and a JSON sidecar beside it (`best.safetensors` + `best.json`) recording what the weights are. Both are
//! written atomically (temporary file in the same folder, then rename), weights first.
//!
//! Loading checks the sidecar, then every key and shape of the weights: a checkpoint of another model kind or
//! width, a truncated or corrupt file, and a shape mismatch are refused with the key and both shapes.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::error::{ModelError, Result};
use crate::layers::Width;
use crate::loss::LossKind;
use crate::net::{ModelKind, Network};

/// The sidecar's format version.
pub const CHECKPOINT_FORMAT: u32 = 1;

/// What a checkpoint holds (the JSON sidecar).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// Sidecar format ([`CHECKPOINT_FORMAT`]).
    pub format: u32,
    /// Network kind.
    pub model: ModelKind,
    /// Width multiplier.
    pub width: f64,
    /// Training input height (px).
    pub input_height: usize,
    /// Training input width (px).
    pub input_width: usize,
    /// Epoch these weights are from (0-based).
    pub epoch: usize,
    /// Validation IoU of these weights (mean over validation frames, threshold 0.3).
    pub val_iou: f64,
    /// Best validation IoU so far in the run (equals `val_iou` for `best`).
    pub best_val_iou: f64,
    /// Run seed.
    pub seed: u64,
    /// Loss trained with.
    pub loss: LossKind,
}

/// The sidecar path of a weights file: same name, extension `json`.
pub fn sidecar_path(weights: &Path) -> PathBuf {
    weights.with_extension("json")
}

/// Writes `net`'s weights to `path` and `meta` to its sidecar, each atomically.
pub fn save_checkpoint(net: &Network, meta: &CheckpointMeta, path: &Path) -> Result<()> {
    save_checkpoint_with(net, meta, &[], path)
}

/// As [`save_checkpoint`], with `extra` tensors (keys under [`crate::optim::OPTIM_PREFIX`]: the training
/// state of a `last` checkpoint) in the same weights file, so that weights and state change in one rename.
pub fn save_checkpoint_with(
    net: &Network,
    meta: &CheckpointMeta,
    extra: &[(String, Tensor)],
    path: &Path,
) -> Result<()> {
    let tmp = path.with_extension(format!("safetensors.tmp-{}", std::process::id()));
    let fail = |e: &dyn std::fmt::Display| {
        let _ = std::fs::remove_file(&tmp);
        ModelError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::other(format!("cannot write the checkpoint: {e}")),
        }
    };
    let mut map: HashMap<String, Tensor> = net
        .sorted_vars()?
        .into_iter()
        .map(|(k, v)| (k, v.as_tensor().clone()))
        .collect();
    for (k, t) in extra {
        if !k.starts_with(crate::optim::OPTIM_PREFIX) || map.contains_key(k) {
            return Err(ModelError::Input(format!(
                "checkpoint state key {k:?} is not under {:?}",
                crate::optim::OPTIM_PREFIX
            )));
        }
        map.insert(k.clone(), t.clone());
    }
    candle_core::safetensors::save(&map, &tmp).map_err(|e| fail(&e))?;
    // Flush to disk before the rename: after a crash the name points at complete data or the old file.
    std::fs::File::open(&tmp)
        .and_then(|f| f.sync_all())
        .map_err(|e| fail(&e))?;
    std::fs::rename(&tmp, path).map_err(|e| fail(&e))?;
    let json = serde_json::to_vec_pretty(meta)
        .map_err(|e| ModelError::Input(format!("checkpoint metadata: {e}")))?;
    kinseg_metrics::write_atomic(&sidecar_path(path), &json)?;
    Ok(())
}

/// Reads a checkpoint's sidecar.
pub fn read_meta(path: &Path) -> Result<CheckpointMeta> {
    let side = sidecar_path(path);
    let text = std::fs::read_to_string(&side).map_err(|source| ModelError::Io {
        path: side.clone(),
        source,
    })?;
    let meta: CheckpointMeta = serde_json::from_str(&text).map_err(|e| ModelError::Checkpoint {
        path: side.clone(),
        reason: format!("unreadable sidecar: {e}"),
    })?;
    if meta.format != CHECKPOINT_FORMAT {
        return Err(ModelError::Checkpoint {
            path: side,
            reason: format!(
                "sidecar format {} (this build reads {CHECKPOINT_FORMAT})",
                meta.format
            ),
        });
    }
    Ok(meta)
}

/// Loads a checkpoint: the network its sidecar describes, with its weights. With `expect = Some(kind)`, a
/// checkpoint of another kind is refused before anything else is read.
pub fn load_checkpoint(
    path: &Path,
    expect: Option<ModelKind>,
) -> Result<(Network, CheckpointMeta)> {
    let meta = read_meta(path)?;
    if let Some(kind) = expect {
        if kind != meta.model {
            return Err(ModelError::Checkpoint {
                path: path.to_path_buf(),
                reason: format!("is a {} checkpoint, not {kind}", meta.model),
            });
        }
    }
    let (net, meta, _) = load_checkpoint_with_state(path, meta)?;
    Ok((net, meta))
}

/// Loads the network `meta` describes from `path`, returning the file's other tensors (training state under
/// [`crate::optim::OPTIM_PREFIX`]) too.
pub fn load_checkpoint_with_state(
    path: &Path,
    meta: CheckpointMeta,
) -> Result<(Network, CheckpointMeta, HashMap<String, Tensor>)> {
    let width = Width::new(meta.width)?;
    let net = Network::new(meta.model, width, 0)?;
    let mut tensors = read_safetensors(path, net.device())?;
    let state: HashMap<String, Tensor> = tensors
        .keys()
        .filter(|k| k.starts_with(crate::optim::OPTIM_PREFIX))
        .cloned()
        .collect::<Vec<_>>()
        .into_iter()
        .filter_map(|k| tensors.remove(&k).map(|t| (k, t)))
        .collect();
    set_all(&net, &tensors, path)?;
    Ok((net, meta, state))
}

/// Reads every tensor of a safetensors file; a truncated or corrupt file is [`ModelError::BadFile`].
pub fn read_safetensors(path: &Path, device: &Device) -> Result<HashMap<String, Tensor>> {
    if !path.is_file() {
        return Err(ModelError::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        });
    }
    candle_core::safetensors::load(path, device).map_err(|e| ModelError::BadFile {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })
}

/// Sets every variable of `net` from `tensors` (same keys, same shapes, nothing extra), checking everything
/// before changing anything.
pub fn set_all(net: &Network, tensors: &HashMap<String, Tensor>, path: &Path) -> Result<()> {
    let vars = net.sorted_vars()?;
    for (key, var) in &vars {
        let t = tensors.get(key).ok_or_else(|| ModelError::Checkpoint {
            path: path.to_path_buf(),
            reason: format!(
                "weight {key:?} of a {} network is missing (a checkpoint of another model kind?)",
                net.kind()
            ),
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
    if tensors.len() != vars.len() {
        let known: std::collections::HashSet<&str> = vars.iter().map(|(k, _)| k.as_str()).collect();
        let mut extra: Vec<&String> = tensors
            .keys()
            .filter(|k| !known.contains(k.as_str()))
            .collect();
        extra.sort();
        return Err(ModelError::Checkpoint {
            path: path.to_path_buf(),
            reason: format!(
                "{} weights that a {} network does not have, e.g. {:?} (a checkpoint of another model kind?)",
                extra.len(),
                net.kind(),
                extra.first()
            ),
        });
    }
    for (key, var) in &vars {
        if let Some(t) = tensors.get(key) {
            var.set(&t.to_dtype(var.dtype())?)?;
        }
    }
    Ok(())
}
