//! Training: Adam (lr 1e-3, β = (0.9, 0.999), no weight decay: candle-nn's AdamW with `weight_decay: 0`,
//! SPEC §7), random horizontal and vertical flips, validation IoU after every epoch, the best weights kept as
//! a checkpoint, `last` kept for `--resume`, a time budget, all randomness from one seed.
//!
//! Files in the output folder: `best.safetensors` + `best.json` (highest validation IoU so far) and
//! `last.safetensors` + `last.json` (end of the latest epoch). `last.safetensors` also holds the training
//! state under `optim.` keys (Adam's moments and step count, the epoch, the best IoU so far; see
//! [`crate::optim`]), so a resumed run continues exactly: each epoch draws its data order and flips from its
//! own seeded stream, and a run killed mid-epoch and resumed ends with the weights of an uninterrupted run.
//! Before starting, the memory a training step needs is estimated ([`estimate_training_bytes`]) and a batch
//! that cannot fit in the available memory is refused with a clear error instead of an allocation abort.

use std::path::{Path, PathBuf};
use std::time::Instant;

use image::{imageops, GrayImage, RgbImage};
use kinseg_data::{
    corrupt_frame, frame_seed, load_ground_truth, perturb_mask, read_gray, read_rgb, Dataset,
    KinematicJitter, Recipe, RenderedSimulation, SimMaskSource, Split,
};
use kinseg_metrics::{Confusion, Threshold};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::checkpoint::{
    load_checkpoint_with_state, read_meta, save_checkpoint, save_checkpoint_with, CheckpointMeta,
    RunRecord, CHECKPOINT_FORMAT,
};
use crate::error::{ModelError, Result};
use crate::layers::Width;
use crate::loss::{loss, LossKind};
use crate::net::{frames_to_tensor, masks_to_tensor, Network};
use crate::optim::{Adam, AdamParams, TrainState};
use crate::registry::ModelKind;
use crate::segmenter::{ProbabilityMap, Segmenter};

/// One preprocessed training or validation sample.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Frame at the network's input size.
    pub frame: RgbImage,
    /// Ground truth (0/255) at the input size (nearest).
    pub mask: GrayImage,
    /// Simulated mask (0/255) at the input size, when the dataset has one.
    pub sim: Option<GrayImage>,
    /// The same frame's simulated mask rendered again from perturbed kinematics ([`KinematicJitter`]), at the
    /// input size: the training recipe's misaligned masks ([`load_split_with_variants`]). Empty otherwise.
    pub sim_variants: Vec<GrayImage>,
}

/// Reads and preprocesses every frame of `split` to `height`×`width` (frames Catmull–Rom, masks nearest,
/// each video's crop, [`kinseg_data::Video::crop`]).
pub fn load_split(
    ds: &Dataset,
    split: Split,
    height: u32,
    width: u32,
    need_sim: bool,
) -> Result<Vec<Sample>> {
    load_split_with_variants(
        ds,
        split,
        height,
        width,
        need_sim,
        0,
        KinematicJitter::new(0, 0),
    )
}

/// [`load_split`], and each video with simulated masks, kinematics, a rig and a camera also rendered again
/// `variants` times with draws `0..variants` of `jitter` (its seed and ranges; its own `variant` is ignored),
/// with the default rasteriser at the frames' size, then the same crop and resize, into [`Sample::sim_variants`].
///
/// The variants are rendered whether or not `need_sim` (whether the network reads masks), as the recorded
/// masks are read whenever they exist: the recipe's draws for a sample depend on the sample alone, so an
/// image-only network trains to the same weights alone (`kinseg train`) and beside any other networks
/// (`kinseg compare --models …`).
pub fn load_split_with_variants(
    ds: &Dataset,
    split: Split,
    height: u32,
    width: u32,
    need_sim: bool,
    variants: u32,
    jitter: KinematicJitter,
) -> Result<Vec<Sample>> {
    let mut out = Vec::new();
    for video in ds.split(split) {
        let pre = video.preprocess(height, width);
        let rerender = variants > 0
            && (need_sim || video.frames.iter().any(|r| r.simulation.is_some()))
            && video.kinematics.is_some()
            && video.rig.is_some()
            && video.camera.is_some();
        let mut per_frame: Vec<Vec<GrayImage>> = vec![Vec::new(); video.frames.len()];
        if rerender {
            for v in 0..variants {
                let source = RenderedSimulation::new().with_adjustment(KinematicJitter {
                    variant: v,
                    ..jitter
                });
                let mut masks = source.for_video(video)?;
                let mut full = Vec::new();
                masks.masks_into(0..video.frames.len(), &mut full)?;
                for (slot, m) in per_frame.iter_mut().zip(&full) {
                    slot.push(pre.mask(m)?);
                }
            }
        }
        // Decoding and resizing per frame in parallel, collected in frame order.
        let samples: Vec<Sample> = video
            .frames
            .par_iter()
            .zip(per_frame.into_par_iter())
            .map(|(rec, sim_variants)| {
                let frame = pre.frame(&read_rgb(&rec.frame)?)?;
                let mask = pre.mask(&load_ground_truth(rec)?)?;
                let sim = match (&rec.simulation, need_sim) {
                    (Some(p), _) => Some(pre.mask(&read_gray(p)?)?),
                    (None, true) => return Err(no_sim_mask(&rec.name, &video.name)),
                    (None, false) => None,
                };
                Ok(Sample {
                    frame,
                    mask,
                    sim,
                    sim_variants,
                })
            })
            .collect::<Result<_>>()?;
        out.extend(samples);
    }
    Ok(out)
}

/// The error for a frame without the simulated mask that the network needs.
fn no_sim_mask(frame: &str, video: &str) -> ModelError {
    ModelError::Input(format!(
        "frame {frame} of video {video} has no simulated mask, which the dual network needs"
    ))
}

/// Training settings (defaults: the paper's).
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    /// Network.
    pub model: ModelKind,
    /// Width multiplier.
    pub width: f64,
    /// Input height (divisible by 32).
    pub input_height: usize,
    /// Input width (divisible by 32).
    pub input_width: usize,
    /// Epochs in total (a resumed run continues up to this count).
    pub epochs: usize,
    /// Batch size (≥ 2 for networks with batch norm).
    pub batch: usize,
    /// Adam learning rate.
    pub lr: f64,
    /// Loss.
    pub loss: LossKind,
    /// Random horizontal and vertical flips (each with probability ½).
    pub flips: bool,
    /// Stop after the step that crosses this many minutes (then validate and save as after an epoch).
    pub max_minutes: Option<f64>,
    /// Threshold for the validation IoU.
    pub threshold: f64,
    /// Seed of the initial weights, the data order and the augmentation.
    pub seed: u64,
    /// The training recipe ([`Recipe`]: corrupted frames, misaligned and dropped masks; `None`: flips only).
    /// With a recipe, the best checkpoint is chosen on the validation frames plus a copy corrupted the same way
    /// (seeded, the same every epoch).
    pub recipe: Option<Recipe>,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            model: ModelKind::DUAL,
            width: 1.0,
            input_height: 256,
            input_width: 320,
            epochs: 50,
            batch: 4,
            lr: 1e-3,
            loss: LossKind::BceSoftIou,
            flips: true,
            max_minutes: None,
            threshold: 0.3,
            seed: 0,
            recipe: Some(Recipe::DEFAULT),
        }
    }
}

/// What the training loop reports as it goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrainEvent {
    /// An epoch starts with `steps` optimisation steps.
    EpochStart {
        /// Epoch (0-based).
        epoch: usize,
        /// Steps in it.
        steps: usize,
    },
    /// One optimisation step done.
    Step {
        /// Epoch.
        epoch: usize,
        /// Step within the epoch (1-based).
        step: usize,
        /// Loss of the batch.
        loss: f64,
        /// IoU of the batch (all its pixels, threshold as configured).
        iou: f64,
    },
    /// Validation done.
    Epoch {
        /// Epoch.
        epoch: usize,
        /// Mean training loss of the epoch.
        train_loss: f64,
        /// Mean validation IoU.
        val_iou: f64,
        /// Whether this epoch's weights became `best`.
        improved: bool,
    },
}

/// The outcome of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSummary {
    /// Epochs completed in total (including resumed ones).
    pub epochs_done: usize,
    /// Best validation IoU.
    pub best_val_iou: f64,
    /// Path of the best checkpoint.
    pub best: PathBuf,
    /// Whether the time budget stopped the run early.
    pub stopped_by_time: bool,
}

/// The best checkpoint's path in `out_dir`.
pub fn best_path(out_dir: &Path) -> PathBuf {
    out_dir.join("best.safetensors")
}

/// The latest checkpoint's path in `out_dir`.
pub fn last_path(out_dir: &Path) -> PathBuf {
    out_dir.join("last.safetensors")
}

/// Where a fresh run's encoder weights come from (torchvision ImageNet weights as safetensors).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EncoderInit {
    /// The safetensors file.
    pub path: PathBuf,
}

/// [`train_with`] without encoder weights.
pub fn train(
    cfg: &TrainConfig,
    train: &[Sample],
    val: &[Sample],
    out_dir: &Path,
    resume: bool,
    progress: &mut dyn FnMut(TrainEvent),
) -> Result<TrainSummary> {
    train_with(cfg, train, val, out_dir, resume, None, progress)
}

/// Trains on `train`, validates on `val` after every epoch, keeps checkpoints in `out_dir` (created).
/// With `resume`, continues from `out_dir/last.safetensors`, which must match `cfg`'s model, width and size.
/// A fresh run (not `resume`) starts its encoder from `init` when given.
pub fn train_with(
    cfg: &TrainConfig,
    train: &[Sample],
    val: &[Sample],
    out_dir: &Path,
    resume: bool,
    init: Option<&EncoderInit>,
    progress: &mut dyn FnMut(TrainEvent),
) -> Result<TrainSummary> {
    cfg.model
        .check_input_size(cfg.input_height, cfg.input_width)?;
    let width = Width::new(cfg.width)?;
    if cfg.batch == 0 || (cfg.model.has_batch_norm() && cfg.batch < 2) {
        return Err(ModelError::Input(format!(
            "batch size {} is too small: {} has batch norm on globally pooled features and needs batches of at least 2",
            cfg.batch, cfg.model
        )));
    }
    if train.is_empty() || val.is_empty() {
        return Err(ModelError::Input(format!(
            "need training and validation frames, got {} and {}",
            train.len(),
            val.len()
        )));
    }
    for s in train.iter().chain(val) {
        let (w, h) = s.frame.dimensions();
        if (h as usize, w as usize) != (cfg.input_height, cfg.input_width) {
            return Err(ModelError::Input(format!(
                "a sample is {h}×{w}, the configured input size is {}×{}",
                cfg.input_height, cfg.input_width
            )));
        }
        if cfg.model.needs_sim_mask() && s.sim.is_none() {
            return Err(ModelError::Input(
                "the dual network needs simulated masks".into(),
            ));
        }
    }
    if !(cfg.lr.is_finite() && cfg.lr > 0.0) {
        return Err(ModelError::Input(format!(
            "learning rate {}: expected a positive, finite number",
            cfg.lr
        )));
    }
    check_memory(cfg)?;
    let run = run_record(
        cfg,
        samples_fingerprint(train, val, cfg.model.needs_sim_mask()),
    );
    let mut resumed_state = None;
    let (net, start_epoch, mut best_iou) = if resume {
        let path = last_path(out_dir);
        if !path.is_file() {
            return Err(ModelError::Io {
                path,
                source: std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    "nothing to resume: no `last` checkpoint here (start without --resume)",
                ),
            });
        }
        let meta = read_meta(&path)?;
        if meta.model != cfg.model {
            return Err(ModelError::Checkpoint {
                path,
                reason: format!("is a {} checkpoint, not {}", meta.model, cfg.model),
            });
        }
        if let Some(differs) = resume_mismatch(&meta, cfg, &run) {
            return Err(ModelError::Checkpoint {
                path,
                reason: format!(
                    "was trained with {differs}; a resumed run continues the same run (train in another folder to start a new one)"
                ),
            });
        }
        let (net, meta, state) = load_checkpoint_with_state(&path, meta)?;
        if (meta.width - cfg.width).abs() > 1e-12
            || meta.input_height != cfg.input_height
            || meta.input_width != cfg.input_width
        {
            return Err(ModelError::Checkpoint {
                path,
                reason: format!(
                    "width {} at {}×{}, the run asks for width {} at {}×{}",
                    meta.width,
                    meta.input_height,
                    meta.input_width,
                    cfg.width,
                    cfg.input_height,
                    cfg.input_width
                ),
            });
        }
        // The weights file holds the state it was saved with; the sidecar may be one epoch behind when a run
        // was killed between the two renames.
        let train_state = TrainState::from_tensors(&state, &path)?;
        resumed_state = Some((state, path));
        (net, train_state.epoch + 1, train_state.best_val_iou)
    } else {
        let net = Network::new(cfg.model, width, cfg.seed)?;
        if let Some(init) = init {
            crate::import::load_encoder_weights(&net, &init.path)?;
        }
        std::fs::create_dir_all(out_dir).map_err(|source| ModelError::Io {
            path: out_dir.to_path_buf(),
            source,
        })?;
        (net, 0, f64::NEG_INFINITY)
    };
    let mut opt = Adam::new(
        net.trainable_vars()?,
        AdamParams {
            lr: cfg.lr,
            ..AdamParams::default()
        },
    )?;
    if let Some((state, path)) = &resumed_state {
        opt.restore(state, path)?;
    }
    let threshold = Threshold::new(cfg.threshold)?;
    if let Some(r) = &cfg.recipe {
        r.check().map_err(ModelError::from)?;
    }
    // With a recipe, model selection also sees the validation frames corrupted the same way, drawn once.
    let val_hard = match &cfg.recipe {
        Some(r) => Some(corrupted_copy(val, r, cfg.seed)?),
        None => None,
    };
    let started = Instant::now();
    let mut stopped_by_time = false;
    let mut epochs_done = start_epoch;
    for epoch in start_epoch..cfg.epochs {
        // One stream per epoch: a resumed run draws what the uninterrupted run would have.
        let mut rng = ChaCha8Rng::seed_from_u64(
            cfg.seed ^ (0x9e37_79b9_7f4a_7c15u64.wrapping_mul(epoch as u64 + 1)),
        );
        let mut order: Vec<usize> = (0..train.len()).collect();
        order.shuffle(&mut rng);
        let min_batch = if cfg.model.has_batch_norm() { 2 } else { 1 };
        let batches: Vec<&[usize]> = order
            .chunks(cfg.batch)
            .filter(|b| b.len() >= min_batch)
            .collect();
        progress(TrainEvent::EpochStart {
            epoch,
            steps: batches.len(),
        });
        let mut loss_sum = 0.0;
        // The recipe's draws have their own stream, so that the order and flips are those of a run without it.
        let mut aug_rng =
            ChaCha8Rng::seed_from_u64(frame_seed(cfg.seed, &format!("recipe/{epoch}")));
        for (i, idx) in batches.iter().enumerate() {
            let mut frames = Vec::with_capacity(idx.len());
            let mut masks = Vec::with_capacity(idx.len());
            let mut sims = Vec::with_capacity(idx.len());
            for &k in idx.iter() {
                let s = &train[k];
                let (h, v) = if cfg.flips {
                    (rng.random::<bool>(), rng.random::<bool>())
                } else {
                    (false, false)
                };
                match &cfg.recipe {
                    Some(r) => {
                        let (frame, sim) = recipe_sample(s, r, &mut aug_rng)?;
                        frames.push(flip(&frame, h, v));
                        if let Some(sim) = sim {
                            sims.push(flip(&sim, h, v));
                        }
                    }
                    None => {
                        frames.push(flip(&s.frame, h, v));
                        if let Some(sim) = &s.sim {
                            sims.push(flip(sim, h, v));
                        }
                    }
                }
                masks.push(flip(&s.mask, h, v));
            }
            let x = frames_to_tensor(&frames, net.device())?;
            let g = masks_to_tensor(&masks, net.device())?;
            let sim = if cfg.model.needs_sim_mask() {
                Some(masks_to_tensor(&sims, net.device())?)
            } else {
                None
            };
            let logits = net.forward_t(&x, sim.as_ref(), true)?;
            let l = loss(cfg.loss, &logits, &g)?;
            let lv = f64::from(l.to_scalar::<f32>()?);
            if !lv.is_finite() {
                return Err(ModelError::Input(format!(
                    "training diverged: the loss is {lv} at epoch {} step {} (learning rate {}); nothing saved for this epoch, `last` holds the previous one",
                    epoch + 1,
                    i + 1,
                    cfg.lr
                )));
            }
            opt.backward_step(&l)?;
            loss_sum += lv;
            let iou = batch_iou(&logits, &g, cfg.threshold)?;
            progress(TrainEvent::Step {
                epoch,
                step: i + 1,
                loss: lv,
                iou,
            });
            if let Some(m) = cfg.max_minutes {
                if started.elapsed().as_secs_f64() > m * 60.0 {
                    stopped_by_time = true;
                    break;
                }
            }
        }
        let val_iou = match &val_hard {
            // The mean over the clean and the corrupted copy (the same number of frames each).
            Some(hard) => {
                0.5 * (validate(&net, val, cfg.batch, threshold)?
                    + validate(&net, hard, cfg.batch, threshold)?)
            }
            None => validate(&net, val, cfg.batch, threshold)?,
        };
        let improved = val_iou > best_iou;
        if improved {
            best_iou = val_iou;
        }
        let meta = CheckpointMeta {
            format: CHECKPOINT_FORMAT,
            model: cfg.model,
            width: cfg.width,
            input_height: cfg.input_height,
            input_width: cfg.input_width,
            epoch,
            val_iou,
            best_val_iou: best_iou,
            seed: cfg.seed,
            loss: cfg.loss,
            run: Some(run.clone()),
        };
        if improved {
            save_checkpoint(&net, &meta, &best_path(out_dir))?;
        }
        let mut state = opt.state_tensors()?;
        state.extend(
            TrainState {
                epoch,
                best_val_iou: best_iou,
            }
            .to_tensors()?,
        );
        save_checkpoint_with(&net, &meta, &state, &last_path(out_dir))?;
        epochs_done = epoch + 1;
        progress(TrainEvent::Epoch {
            epoch,
            train_loss: loss_sum / batches.len().max(1) as f64,
            val_iou,
            improved,
        });
        if stopped_by_time {
            break;
        }
    }
    Ok(TrainSummary {
        epochs_done,
        best_val_iou: best_iou,
        best: best_path(out_dir),
        stopped_by_time,
    })
}

/// A fingerprint of what a run trains and validates on (FNV-1a, [`kinseg_data::hash`]): every sample's size,
/// frame, ground truth, simulated mask and the recipe's misaligned masks, training samples then validation
/// samples, in order. Another dataset, input size, data seed or mask jitter gives another value. Without
/// `reads_masks` (an image-only network) the masks' pixels are left out and only whether each sample has them
/// counts (the recipe's random draws depend on that alone), so that such a network's fingerprint is that of the
/// data it learns from.
pub fn samples_fingerprint(train: &[Sample], val: &[Sample], reads_masks: bool) -> u64 {
    use kinseg_data::hash::{fnv1a, FNV_OFFSET};
    let mut h = FNV_OFFSET;
    for (tag, set) in [(b"train", train), (b"valid", val)] {
        h = fnv1a(h, tag);
        h = fnv1a(h, &(set.len() as u64).to_le_bytes());
        for s in set {
            let (w, ht) = s.frame.dimensions();
            h = fnv1a(
                h,
                &[u64::from(w), u64::from(ht)].map(u64::to_le_bytes).concat(),
            );
            h = fnv1a(h, s.frame.as_raw());
            h = fnv1a(h, s.mask.as_raw());
            h = fnv1a(h, &[u8::from(s.sim.is_some())]);
            h = fnv1a(h, &(s.sim_variants.len() as u64).to_le_bytes());
            if reads_masks {
                for m in s.sim.iter().chain(&s.sim_variants) {
                    h = fnv1a(h, m.as_raw());
                }
            }
        }
    }
    h
}

/// The [`RunRecord`] of a run of `cfg` on samples of fingerprint `data` ([`samples_fingerprint`]).
fn run_record(cfg: &TrainConfig, data: u64) -> RunRecord {
    RunRecord {
        batch: cfg.batch,
        lr: cfg.lr,
        flips: cfg.flips,
        threshold: cfg.threshold,
        recipe: cfg.recipe,
        data: format!("{data:016x}"),
    }
}

/// What differs between the run that wrote `meta` and the run `cfg` and `run` describe ("seed 0, this run
/// asks for seed 1"), or `None` when the second may continue the first. A run may ask for more epochs or
/// another time limit. Checkpoints written before [`RunRecord`] was kept are checked on their seed and loss.
fn resume_mismatch(meta: &CheckpointMeta, cfg: &TrainConfig, run: &RunRecord) -> Option<String> {
    let differs = |what: &str, was: String, now: String| {
        Some(format!("{what} {was}, this run asks for {what} {now}"))
    };
    if meta.seed != cfg.seed {
        return differs("seed", meta.seed.to_string(), cfg.seed.to_string());
    }
    if meta.loss != cfg.loss {
        return differs(
            "loss",
            format!("{:?}", meta.loss),
            format!("{:?}", cfg.loss),
        );
    }
    let was = meta.run.as_ref()?;
    let recipe = |r: &Option<kinseg_data::Recipe>| match r {
        Some(r) => format!("{r:?}"),
        None => "none".to_string(),
    };
    if was.batch != run.batch {
        differs("batch size", was.batch.to_string(), run.batch.to_string())
    } else if was.lr != run.lr {
        differs("learning rate", was.lr.to_string(), run.lr.to_string())
    } else if was.flips != run.flips {
        differs("flips", was.flips.to_string(), run.flips.to_string())
    } else if was.threshold != run.threshold {
        differs(
            "threshold",
            was.threshold.to_string(),
            run.threshold.to_string(),
        )
    } else if was.recipe != run.recipe {
        differs("recipe", recipe(&was.recipe), recipe(&run.recipe))
    } else if was.data != run.data {
        Some(format!(
            "other training or validation samples (fingerprint {}, this run's {}): another dataset, input size, data seed or mask jitter",
            was.data, run.data
        ))
    } else {
        None
    }
}

/// Mean per-frame IoU of `net` (eval mode) on `samples`, probabilities quantised to 8 bits as in the PNGs
/// `predict` writes, then thresholded.
pub fn validate(
    net: &Network,
    samples: &[Sample],
    batch: usize,
    threshold: Threshold,
) -> Result<f64> {
    let mut sum = 0.0;
    for chunk in samples.chunks(batch.max(1)) {
        let frames: Vec<RgbImage> = chunk.iter().map(|s| s.frame.clone()).collect();
        let sims: Option<Vec<GrayImage>> = chunk.iter().map(|s| s.sim.clone()).collect();
        let probs = net.predict(&frames, sims.as_deref())?;
        for (p, s) in probs.iter().zip(chunk) {
            sum += Confusion::from_images(&to_gray(p), &s.mask, threshold)?.iou();
        }
    }
    Ok(sum / samples.len() as f64)
}

/// A probability map as 8-bit (`round(p·255)`).
pub fn to_gray(p: &ProbabilityMap) -> GrayImage {
    let (w, h) = p.dimensions();
    let data = p
        .as_raw()
        .iter()
        .map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    GrayImage::from_raw(w, h, data).unwrap_or_else(|| GrayImage::new(w, h))
}

fn batch_iou(
    logits: &candle_core::Tensor,
    target: &candle_core::Tensor,
    threshold: f64,
) -> Result<f64> {
    let logit_t = (threshold / (1.0 - threshold)).ln();
    let pred = logits.gt(logit_t)?.to_dtype(candle_core::DType::F32)?;
    let g = target.ge(0.5)?.to_dtype(candle_core::DType::F32)?;
    let inter = f64::from((&pred * &g)?.sum_all()?.to_scalar::<f32>()?);
    let union = f64::from(pred.sum_all()?.to_scalar::<f32>()?)
        + f64::from(g.sum_all()?.to_scalar::<f32>()?)
        - inter;
    Ok(if union == 0.0 { 1.0 } else { inter / union })
}

/// One training sample under `recipe`: the frame corrupted with [`Recipe::hard_fraction`], the simulated mask
/// (when there is one) perturbed ([`perturb_mask`]).
fn recipe_sample(
    s: &Sample,
    recipe: &Recipe,
    rng: &mut ChaCha8Rng,
) -> Result<(RgbImage, Option<GrayImage>)> {
    let mut frame = s.frame.clone();
    if rng.random_bool(recipe.hard_fraction) {
        corrupt_frame(&mut frame, &s.mask, recipe, rng)?;
    }
    let sim = s
        .sim
        .as_ref()
        .map(|m| perturb_mask(m, &s.sim_variants, recipe, rng));
    Ok((frame, sim))
}

/// Every sample of `val` under `recipe`, drawn from a stream of `seed` alone: the corrupted validation copy.
fn corrupted_copy(val: &[Sample], recipe: &Recipe, seed: u64) -> Result<Vec<Sample>> {
    let mut rng = ChaCha8Rng::seed_from_u64(frame_seed(seed, "recipe/validation"));
    val.iter()
        .map(|s| {
            let (frame, sim) = recipe_sample(s, recipe, &mut rng)?;
            Ok(Sample {
                frame,
                mask: s.mask.clone(),
                sim,
                sim_variants: Vec::new(),
            })
        })
        .collect()
}

fn flip<P: image::Pixel + 'static>(
    img: &image::ImageBuffer<P, Vec<P::Subpixel>>,
    h: bool,
    v: bool,
) -> image::ImageBuffer<P, Vec<P::Subpixel>> {
    let mut out = img.clone();
    if h {
        imageops::flip_horizontal_in_place(&mut out);
    }
    if v {
        imageops::flip_vertical_in_place(&mut out);
    }
    out
}

/// Estimated peak memory (bytes) of one training step of `cfg`: activations (∝ batch · H · W · width, at the
/// architecture's [`crate::Architecture::activation_bytes_per_pixel`]) plus the weights, their gradients and
/// Adam's two moments. An estimate meant to catch batch sizes that clearly cannot fit, not to pack memory
/// tightly.
pub fn estimate_training_bytes(cfg: &TrainConfig) -> Result<f64> {
    let width = Width::new(cfg.width)?;
    let params = Network::new(cfg.model, width, 0)?.num_parameters() as f64;
    let pixels = cfg.batch as f64 * cfg.input_height as f64 * cfg.input_width as f64;
    Ok(
        pixels * cfg.model.architecture().activation_bytes_per_pixel() * cfg.width.max(0.125)
            + params * 4.0 * 4.0,
    )
}

/// The memory available to this process (bytes): `MemAvailable` of `/proc/meminfo`, lowered by a cgroup
/// (v2) memory limit when one is set; `None` where neither can be read.
pub fn available_memory_bytes() -> Option<f64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    let kib: f64 = meminfo
        .lines()
        .find_map(|l| l.strip_prefix("MemAvailable:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    let mut avail = kib * 1024.0;
    if let Ok(max) = std::fs::read_to_string("/sys/fs/cgroup/memory.max") {
        if let Ok(limit) = max.trim().parse::<f64>() {
            let used = std::fs::read_to_string("/sys/fs/cgroup/memory.current")
                .ok()
                .and_then(|c| c.trim().parse::<f64>().ok())
                .unwrap_or(0.0);
            avail = avail.min((limit - used).max(0.0));
        }
    }
    Some(avail)
}

/// The memory training may use (bytes): `KINSEG_MEMORY_BYTES` when set, else [`available_memory_bytes`];
/// `None` when neither says.
pub fn memory_for_training_bytes() -> Result<Option<f64>> {
    match std::env::var("KINSEG_MEMORY_BYTES") {
        Ok(v) => Ok(Some(v.trim().parse::<f64>().map_err(|_| {
            ModelError::Input(format!(
                "KINSEG_MEMORY_BYTES={v:?}: expected a number of bytes"
            ))
        })?)),
        Err(_) => Ok(available_memory_bytes()),
    }
}

/// Refuses a configuration whose training step would not fit in the available memory (on the CPU; a GPU's
/// memory is not checked here), with the estimate, what is available and what to change. The environment
/// variable `KINSEG_MEMORY_BYTES` overrides the available memory (for tests and batch schedulers).
pub fn check_memory(cfg: &TrainConfig) -> Result<()> {
    if !matches!(crate::net::default_device(), candle_core::Device::Cpu) {
        return Ok(());
    }
    let Some(available) = memory_for_training_bytes()? else {
        return Ok(());
    };
    let needed = estimate_training_bytes(cfg)?;
    if needed > available {
        return Err(ModelError::OutOfMemory {
            needed_gib: needed / f64::from(1u32 << 30),
            available_gib: available / f64::from(1u32 << 30),
            batch: cfg.batch,
            height: cfg.input_height,
            width: cfg.input_width,
            model: cfg.model.to_string(),
            multiplier: cfg.width,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(v: u8) -> Sample {
        Sample {
            frame: RgbImage::from_pixel(4, 2, image::Rgb([v, 1, 2])),
            mask: GrayImage::new(4, 2),
            sim: Some(GrayImage::new(4, 2)),
            sim_variants: vec![GrayImage::new(4, 2)],
        }
    }

    #[test]
    fn the_fingerprint_sees_every_pixel_and_the_split() {
        use std::slice::from_ref as one;
        let (a, b) = (sample(0), sample(9));
        let fp = |t: &Sample| samples_fingerprint(one(t), one(&b), true);
        let base = fp(&a);
        assert_eq!(base, fp(&a));
        // The same samples in the other split, or in another order.
        assert_ne!(base, samples_fingerprint(one(&b), one(&a), true));
        assert_ne!(
            base,
            samples_fingerprint(&[a.clone(), b.clone()], &[], true)
        );
        // One pixel of the ground truth, of the simulated mask, of a misaligned mask; a missing variant or mask.
        let edits: [&dyn Fn(&mut Sample); 5] = [
            &|c| c.mask.put_pixel(3, 1, image::Luma([255])),
            &|c| c.sim = Some(GrayImage::from_pixel(4, 2, image::Luma([255]))),
            &|c| c.sim_variants[0].put_pixel(0, 0, image::Luma([255])),
            &|c| c.sim_variants.clear(),
            &|c| c.sim = None,
        ];
        for edit in edits {
            let mut c = a.clone();
            edit(&mut c);
            assert_ne!(base, fp(&c));
        }
        // An image-only network does not read the masks' pixels, only whether they are there.
        let image_only = |t: &Sample| samples_fingerprint(one(t), one(&b), false);
        let mut c = a.clone();
        c.sim_variants[0].put_pixel(0, 0, image::Luma([255]));
        assert_eq!(image_only(&a), image_only(&c));
        c.sim_variants.clear();
        assert_ne!(image_only(&a), image_only(&c));
        let mut c = a.clone();
        c.frame.put_pixel(0, 0, image::Rgb([1, 1, 2]));
        assert_ne!(image_only(&a), image_only(&c));
    }

    #[test]
    fn checkpoints_without_a_run_record_are_checked_on_seed_and_loss() {
        let cfg = TrainConfig {
            seed: 3,
            ..TrainConfig::default()
        };
        let run = run_record(&cfg, 0x0123_4567_89ab_cdef);
        let mut meta = CheckpointMeta {
            format: CHECKPOINT_FORMAT,
            model: cfg.model,
            width: cfg.width,
            input_height: cfg.input_height,
            input_width: cfg.input_width,
            epoch: 0,
            val_iou: 0.5,
            best_val_iou: 0.5,
            seed: 3,
            loss: cfg.loss,
            run: None,
        };
        assert_eq!(resume_mismatch(&meta, &cfg, &run), None);
        meta.seed = 2;
        assert_eq!(
            resume_mismatch(&meta, &cfg, &run).as_deref(),
            Some("seed 2, this run asks for seed 3")
        );
        meta.seed = 3;
        meta.run = Some(RunRecord {
            lr: 1e-4,
            ..run.clone()
        });
        assert_eq!(
            resume_mismatch(&meta, &cfg, &run).as_deref(),
            Some("learning rate 0.0001, this run asks for learning rate 0.001")
        );
        meta.run = Some(run.clone());
        assert_eq!(resume_mismatch(&meta, &cfg, &run), None);
    }
}
