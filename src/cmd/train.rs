//! `kinseg train`: trains TernausNet-11, RASNet or the dual network on a dataset's training split, validates
//! on its validation split after every epoch and keeps the best weights (`best.safetensors` + `best.json`)
//! and the latest (`last.*`, for `--resume`) in `--out` (SPEC §5).

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use kinseg_data::Split;
use kinseg_model::{load_split_with_variants, LossKind, ModelKind, TrainConfig};

use super::dataset_args::DatasetArgs;
use super::jitter_args::JitterArgs;
use super::progress::TrainProgress;

/// Arguments of `kinseg train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Dataset: a folder with `manifest.toml`, or an EndoVis 2017 or 2018 root (see --format).
    #[arg(long)]
    data: PathBuf,
    #[command(flatten)]
    dataset: DatasetArgs,
    /// Network: ternausnet11, rasnet, dual (kinseg's, with a direct mask path), dual-paper (the paper's) or
    /// dual-vgg (dual's sim branch on TernausNet-11).
    #[arg(long)]
    model: String,
    /// Channel-width multiplier (every channel count × W, at least 8); 1.0 is the published network.
    #[arg(long, default_value_t = 1.0)]
    width: f64,
    /// Epochs.
    #[arg(long, default_value_t = 50)]
    epochs: usize,
    /// Batch size (at least 2 for rasnet and dual).
    #[arg(long, default_value_t = 4)]
    batch: usize,
    /// Network input size HEIGHTxWIDTH, both divisible by 32.
    #[arg(long, default_value = "256x320")]
    size: String,
    /// Loss: bce-iou (BCE + 1 − soft IoU, the paper's), ternaus (TernausNet's BCE − w·log soft IoU) or
    /// rasnet (BCE − w·log soft Dice).
    #[arg(long, default_value = "bce-iou")]
    loss: String,
    /// Weight w of the ternaus and rasnet losses.
    #[arg(long, default_value_t = 0.3)]
    loss_weight: f64,
    /// Adam learning rate.
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    /// Torchvision ImageNet encoder weights (safetensors: VGG-11 `features.N.*` or ResNet-50 `conv1`, `layerK.*`).
    #[arg(long)]
    encoder_weights: Option<PathBuf>,
    /// Seed of the initial weights, data order and augmentation.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder (created).
    #[arg(long)]
    out: PathBuf,
    /// Continue from `--out`/last.safetensors.
    #[arg(long)]
    resume: bool,
    /// Stop after this many minutes (validating and saving first).
    #[arg(long)]
    max_minutes: Option<f64>,
    /// Without the training recipe (corrupted frames, masks from perturbed kinematics, dilated, eroded or
    /// dropped; model selection on clean and corrupted validation frames): flips only, as the paper.
    #[arg(long)]
    no_recipe: bool,
    /// The recipe without these image corruptions of its hard frames, comma-separated: tissue (tissue over
    /// tools), distractors (tool-like bars), veil (the smooth veil), blur. An ablation; the validation copy is
    /// corrupted the same way.
    #[arg(long, value_name = "LIST", conflicts_with = "no_recipe")]
    recipe_without: Option<String>,
    /// The probability that a training sample's simulated mask is kept as recorded, untouched by the recipe's
    /// misalignment, dilation, erosion and dropout (default 0). A study's option; the validation copy draws it
    /// the same way.
    #[arg(
        long,
        value_name = "P",
        conflicts_with = "no_recipe",
        allow_hyphen_values = true
    )]
    recipe_keep_mask: Option<f64>,
    #[command(flatten)]
    jitter: JitterArgs,
    /// No random flips.
    #[arg(long)]
    no_flips: bool,
}

/// Parses `HEIGHTxWIDTH`.
pub fn parse_hw(text: &str, option: &str) -> anyhow::Result<(usize, usize)> {
    let parse = || -> Option<(usize, usize)> {
        let (h, w) = text.split_once(['x', 'X'])?;
        Some((h.trim().parse().ok()?, w.trim().parse().ok()?))
    };
    match parse() {
        Some((h, w)) if h > 0 && w > 0 => Ok((h, w)),
        _ => bail!("{option} {text:?}: expected HEIGHTxWIDTH, e.g. 256x320"),
    }
}

/// Parses `--loss`.
pub fn parse_loss(name: &str, weight: f64) -> anyhow::Result<LossKind> {
    if !(0.0..=1.0).contains(&weight) {
        bail!("--loss-weight {weight}: expected a value in [0, 1]");
    }
    Ok(match name {
        "bce-iou" => LossKind::BceSoftIou,
        "ternaus" => LossKind::TernausJaccard { weight },
        "rasnet" => LossKind::RasnetDice { weight },
        other => bail!("--loss {other:?}: expected bce-iou, ternaus or rasnet"),
    })
}

/// Runs `kinseg train`.
pub fn run(args: &TrainArgs) -> anyhow::Result<()> {
    let model: ModelKind = args.model.parse()?;
    let (h, w) = parse_hw(&args.size, "--size")?;
    kinseg_model::check_size(h, w)?;
    kinseg_model::Width::new(args.width)?;
    let loss = parse_loss(&args.loss, args.loss_weight)?;
    if args.epochs == 0 {
        bail!("--epochs 0: expected at least 1");
    }
    if !(args.lr.is_finite() && args.lr > 0.0) {
        bail!(
            "--lr {}: expected a positive, finite learning rate",
            args.lr
        );
    }
    if let Some(m) = args.max_minutes {
        if !(m.is_finite() && m >= 0.0) {
            bail!("--max-minutes {m}: expected a non-negative, finite number of minutes");
        }
    }
    let jitter_mm = args.jitter.max_mm()?;
    let cfg = TrainConfig {
        model,
        width: args.width,
        input_height: h,
        input_width: w,
        epochs: args.epochs,
        batch: args.batch,
        lr: args.lr,
        loss,
        flips: !args.no_flips,
        max_minutes: args.max_minutes,
        threshold: 0.3,
        seed: args.seed,
        recipe: if args.no_recipe {
            None
        } else {
            let mut r = kinseg_data::Recipe::DEFAULT;
            if let Some(list) = &args.recipe_without {
                r.corruptions = kinseg_data::Corruptions::without(list)
                    .with_context(|| format!("--recipe-without {list:?}"))?;
            }
            if let Some(p) = args.recipe_keep_mask {
                r.keep_mask = p;
                r.check()
                    .with_context(|| format!("--recipe-keep-mask {p}"))?;
            }
            Some(r)
        },
    };
    // Before reading any frame: a batch that cannot fit in memory is refused now, not by an abort later.
    kinseg_model::check_memory(&cfg)?;
    let opened = args.dataset.open(&args.data)?;
    if model.needs_sim_mask() {
        opened.require_sim_masks(&[model.as_str()])?;
    }
    opened.require_ground_truth("training")?;
    let ds = opened.dataset;
    let need_sim = model.needs_sim_mask();
    let (variants, jitter) =
        kinseg::comparison::recipe_mask_draws(cfg.recipe.is_some(), args.seed, jitter_mm);
    let (h32, w32) = (h as u32, w as u32);
    let train = load_split_with_variants(&ds, Split::Train, h32, w32, need_sim, variants, jitter)?;
    let val = load_split_with_variants(&ds, Split::Val, h32, w32, need_sim, variants, jitter)?;
    let init = args
        .encoder_weights
        .as_deref()
        .map(|p| kinseg_model::EncoderInit {
            path: p.to_path_buf(),
        });
    let mut progress = TrainProgress::new("", args.epochs);
    let summary = kinseg_model::train_with(
        &cfg,
        &train,
        &val,
        &args.out,
        args.resume,
        init.as_ref(),
        &mut |e| progress.on(e),
    )
    .with_context(|| format!("training {model} into {}", args.out.display()))?;
    progress.finish();
    println!(
        "{}",
        serde_json::json!({
            "model": model.as_str(),
            "epochs_done": summary.epochs_done,
            "best_val_iou": summary.best_val_iou,
            "best": summary.best.display().to_string(),
            "stopped_by_time": summary.stopped_by_time,
            "train_frames": train.len(),
            "val_frames": val.len(),
            "recipe": cfg.recipe.map(|r| serde_json::json!({
                "without": r.corruptions.off(),
                "jitter_mm": jitter_mm,
                "keep_mask": r.keep_mask,
            })),
        })
    );
    Ok(())
}
