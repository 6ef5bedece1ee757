//! Checkpoints: one safetensors file (every variable of the network's `VarMap`, PyTorch key names) whose
//! header's `__metadata__` holds what the weights are ([`CheckpointMeta`] as JSON under [`META_KEY`]), written
//! with one atomic rename (a unique temporary file in the same folder, synced, renamed, the folder synced). A
//! JSON sidecar beside it (`best.safetensors` + `best.json`) is written afterwards from the same metadata, as a
//! human-readable copy: reading never trusts it over the header, and falls back to it only for checkpoints
//! written before the metadata moved into the header.
//!
//! Loading checks the metadata, then every key and shape of the weights: a checkpoint of another model kind or
//! width, a truncated or corrupt file, and a shape mismatch are refused with the key and both shapes.

use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::arch::Architecture;
use crate::error::{ModelError, Result};
use crate::layers::Width;
use crate::loss::LossKind;
use crate::net::Network;
use crate::optim::{TrainState, OPTIM_PREFIX};
use crate::registry::ModelKind;

/// The metadata's format version.
pub const CHECKPOINT_FORMAT: u32 = 1;

/// The key of the safetensors header's `__metadata__` map under which the checkpoint's [`CheckpointMeta`]
/// (JSON) is stored.
pub const META_KEY: &str = "kinseg.meta";

/// The largest safetensors header read (bytes), as the `safetensors` crate's own limit.
const MAX_HEADER_BYTES: u64 = 100_000_000;
/// What a checkpoint holds (its header metadata, and the JSON sidecar's copy).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// Metadata format ([`CHECKPOINT_FORMAT`]).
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
    /// The rest of what the run trained with ([`RunRecord`]; absent in checkpoints written before it was kept).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<RunRecord>,
}

/// What a training run trained with beyond the network, its seed and its loss: what a resumed run must share
/// with it to continue the same run rather than start a different one on the same weights.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Batch size.
    pub batch: usize,
    /// Adam learning rate.
    pub lr: f64,
    /// Random flips.
    pub flips: bool,
    /// Threshold of the validation IoU.
    pub threshold: f64,
    /// The training recipe (`None`: flips only).
    pub recipe: Option<kinseg_data::Recipe>,
    /// The training and validation samples' fingerprint ([`crate::train::samples_fingerprint`], 16 hex digits):
    /// the same dataset, input size, simulated masks and recipe masks give the same fingerprint.
    pub data: String,
}

/// The sidecar path of a weights file: same name, extension `json`.
pub fn sidecar_path(weights: &Path) -> PathBuf {
    weights.with_extension("json")
}

/// Writes `net`'s weights and `meta` (in the header) to `path` atomically, then the sidecar copy of `meta`.
pub fn save_checkpoint(net: &Network, meta: &CheckpointMeta, path: &Path) -> Result<()> {
    save_checkpoint_with(net, meta, &[], path)
}

/// As [`save_checkpoint`], with `extra` tensors (keys under [`crate::optim::OPTIM_PREFIX`]: the training
/// state of a `last` checkpoint) in the same weights file, so that weights, state and metadata change in one
/// rename.
pub fn save_checkpoint_with(
    net: &Network,
    meta: &CheckpointMeta,
    extra: &[(String, Tensor)],
    path: &Path,
) -> Result<()> {
    let fail = |e: &dyn std::fmt::Display| ModelError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::other(format!("cannot write the checkpoint: {e}")),
    };
    let mut map: HashMap<String, Tensor> = net
        .sorted_vars()?
        .into_iter()
        .map(|(k, v)| (k, v.as_tensor().clone()))
        .collect();
    for (k, t) in extra {
        if !k.starts_with(OPTIM_PREFIX) || map.contains_key(k) {
            return Err(ModelError::Input(format!(
                "checkpoint state key {k:?} is not under {OPTIM_PREFIX:?}"
            )));
        }
        map.insert(k.clone(), t.clone());
    }
    let json = serde_json::to_vec_pretty(meta)
        .map_err(|e| ModelError::Input(format!("checkpoint metadata: {e}")))?;
    let compact = serde_json::to_string(meta)
        .map_err(|e| ModelError::Input(format!("checkpoint metadata: {e}")))?;
    let header_meta = HashMap::from([(META_KEY.to_string(), compact)]);
    let bytes = safetensors::serialize(&map, Some(header_meta)).map_err(|e| fail(&e))?;
    kinseg_io::write_atomic(path, &bytes)?;
    kinseg_io::write_atomic(&sidecar_path(path), &json)?;
    Ok(())
}

/// Reads a checkpoint's metadata: from the weights file's header, or, for a checkpoint written before the
/// metadata moved into the header (no [`META_KEY`] there), from its sidecar.
pub fn read_meta(path: &Path) -> Result<CheckpointMeta> {
    read_meta_resolving(path, &ModelKind::lookup_exact)
}

/// The [`META_KEY`] entry of a safetensors file's header `__metadata__`, `None` when the header has none.
/// A file too short for its header or with an unreadable header is [`ModelError::BadFile`].
pub fn read_header_meta(path: &Path) -> Result<Option<String>> {
    let io = |source| ModelError::Io {
        path: path.to_path_buf(),
        source,
    };
    let bad = |reason: String| ModelError::BadFile {
        path: path.to_path_buf(),
        reason,
    };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut len = [0u8; 8];
    file.read_exact(&mut len)
        .map_err(|e| bad(format!("cannot read the 8-byte header length: {e}")))?;
    let n = u64::from_le_bytes(len);
    if n > MAX_HEADER_BYTES {
        return Err(bad(format!(
            "header length {n} bytes, expected at most {MAX_HEADER_BYTES}"
        )));
    }
    let mut header = Vec::new();
    file.take(n)
        .read_to_end(&mut header)
        .map_err(|e| bad(format!("cannot read the {n}-byte header: {e}")))?;
    if header.len() as u64 != n {
        return Err(bad(format!(
            "the header is {n} bytes, the file holds only {} after the length",
            header.len()
        )));
    }
    let value: serde_json::Value =
        serde_json::from_slice(&header).map_err(|e| bad(format!("the header is not JSON: {e}")))?;
    match value.get("__metadata__").and_then(|m| m.get(META_KEY)) {
        None => Ok(None),
        Some(serde_json::Value::String(s)) => Ok(Some(s.clone())),
        Some(other) => Err(bad(format!(
            "header metadata {META_KEY:?} is {other}, expected a JSON string"
        ))),
    }
}

/// The metadata of `path` with its model name resolved by `resolve` (`None`: unknown name).
fn read_meta_resolving(
    path: &Path,
    resolve: &dyn Fn(&str) -> Option<ModelKind>,
) -> Result<CheckpointMeta> {
    if !path.is_file() && sidecar_path(path).is_file() {
        // No weights file: its sidecar alone still says what was meant (and loading then fails on the weights).
        return parse_meta(
            &read_sidecar(path)?,
            &sidecar_path(path),
            "sidecar",
            resolve,
        );
    }
    match read_header_meta(path)? {
        Some(json) => parse_meta(&json, path, "header metadata", resolve),
        None => parse_meta(
            &read_sidecar(path)?,
            &sidecar_path(path),
            "sidecar",
            resolve,
        ),
    }
}

fn read_sidecar(path: &Path) -> Result<String> {
    let side = sidecar_path(path);
    std::fs::read_to_string(&side).map_err(|source| ModelError::Io { path: side, source })
}

/// The metadata as stored: the model as its name, resolved afterwards (registered or given architectures).
#[derive(Deserialize)]
struct StoredMeta {
    format: u32,
    model: String,
    width: f64,
    input_height: usize,
    input_width: usize,
    epoch: usize,
    val_iou: f64,
    best_val_iou: f64,
    seed: u64,
    loss: LossKind,
    #[serde(default)]
    run: Option<RunRecord>,
}

fn parse_meta(
    json: &str,
    source: &Path,
    what: &str,
    resolve: &dyn Fn(&str) -> Option<ModelKind>,
) -> Result<CheckpointMeta> {
    let unreadable = |reason: String| ModelError::Checkpoint {
        path: source.to_path_buf(),
        reason,
    };
    let stored: StoredMeta =
        serde_json::from_str(json).map_err(|e| unreadable(format!("unreadable {what}: {e}")))?;
    if stored.format != CHECKPOINT_FORMAT {
        return Err(unreadable(format!(
            "{what} format {} (this build reads {CHECKPOINT_FORMAT})",
            stored.format
        )));
    }
    let model = resolve(&stored.model).ok_or_else(|| {
        unreadable(format!(
            "unreadable {what}: unknown model {:?}; expected {}",
            stored.model,
            crate::registry::registered_names()
        ))
    })?;
    Ok(CheckpointMeta {
        format: stored.format,
        model,
        width: stored.width,
        input_height: stored.input_height,
        input_width: stored.input_width,
        epoch: stored.epoch,
        val_iou: stored.val_iou,
        best_val_iou: stored.best_val_iou,
        seed: stored.seed,
        loss: stored.loss,
        run: stored.run,
    })
}

/// Loads a checkpoint: the network its metadata describes, with its weights and its training input size
/// ([`Network::input_size`]). With `expect = Some(kind)`, a checkpoint of another kind is refused before the
/// weights are read.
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

/// As [`load_checkpoint`] for a checkpoint of `arch`, which need not be registered (a network defined
/// outside the crate); a checkpoint of another network is refused.
pub fn load_checkpoint_as(
    path: &Path,
    arch: &'static dyn Architecture,
) -> Result<(Network, CheckpointMeta)> {
    let kind = ModelKind::of(arch);
    let meta = read_meta_resolving(path, &|name| {
        if name == arch.name() {
            Some(kind)
        } else {
            ModelKind::lookup_exact(name)
        }
    })?;
    if meta.model != kind {
        return Err(ModelError::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("is a {} checkpoint, not {kind}", meta.model),
        });
    }
    let (net, meta, _) = load_checkpoint_with_state(path, meta)?;
    Ok((net, meta))
}

/// Loads the network `meta` describes from `path`, returning the file's other tensors (training state under
/// [`OPTIM_PREFIX`]) too.
pub fn load_checkpoint_with_state(
    path: &Path,
    meta: CheckpointMeta,
) -> Result<(Network, CheckpointMeta, HashMap<String, Tensor>)> {
    let width = Width::new(meta.width)?;
    let net = Network::new(meta.model, width, 0)?;
    let mut tensors = read_safetensors(path, net.device())?;
    let state: HashMap<String, Tensor> = tensors
        .keys()
        .filter(|k| k.starts_with(OPTIM_PREFIX))
        .cloned()
        .collect::<Vec<_>>()
        .into_iter()
        .filter_map(|k| tensors.remove(&k).map(|t| (k, t)))
        .collect();
    set_all(&net, &tensors, path)?;
    let net = match (
        u32::try_from(meta.input_height),
        u32::try_from(meta.input_width),
    ) {
        (Ok(h), Ok(w)) => net
            .with_input_size(h, w)
            .map_err(|e| ModelError::Checkpoint {
                path: path.to_path_buf(),
                reason: format!("recorded input size: {e}"),
            })?,
        _ => {
            return Err(ModelError::Checkpoint {
                path: path.to_path_buf(),
                reason: format!(
                    "recorded input size {}×{} (H×W) is out of range",
                    meta.input_height, meta.input_width
                ),
            })
        }
    };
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

/// Reads the training state of a `last` checkpoint (its `optim.*` tensors), for tools and the fuzz target;
/// resuming reads it through `train_with`.
pub fn read_train_state(path: &Path) -> Result<TrainState> {
    let tensors = read_safetensors(path, &Device::Cpu)?;
    TrainState::from_tensors(&tensors, path)
}
