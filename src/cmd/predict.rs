//! `kinseg predict`: runs a trained checkpoint on a dataset split and writes 8-bit probability PNGs
//! `<video>/<frame>.png` at the ground truth's resolution (the network sees each frame cropped and resized as
//! in training; the probabilities are resized back bilinearly into the crop, 0 outside it). Optionally adds
//! seeded fBm smoke first and writes the ground truth in the same layout for `kinseg eval`.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use image::{imageops, GrayImage, Luma};
use kinseg_data::{
    add_smoke, frame_seed, load_ground_truth, read_gray, read_rgb, Dataset, Preprocess, Split,
    DEFAULT_ALPHA,
};
use kinseg_groundtruth::write_gray_atomic;
use kinseg_model::{load_checkpoint, ModelKind, Segmenter};

use super::progress::progress_bar;

/// Arguments of `kinseg predict`.
#[derive(Debug, Args)]
pub struct PredictArgs {
    /// Checkpoint (`best.safetensors`; its `best.json` sidecar beside it).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Refuse a checkpoint of another network (ternausnet11, rasnet, dual).
    #[arg(long)]
    model: Option<String>,
    /// Dataset folder.
    #[arg(long)]
    data: PathBuf,
    /// Split: train, val or test.
    #[arg(long, default_value = "test")]
    split: String,
    /// Add fBm smoke seeded with SEED and the frame name before predicting.
    #[arg(long)]
    smoke: Option<u64>,
    /// Smoke intensity.
    #[arg(long, default_value_t = DEFAULT_ALPHA)]
    alpha: f64,
    /// Frames per forward pass.
    #[arg(long, default_value_t = 4)]
    batch: usize,
    /// Output folder (created).
    #[arg(long)]
    out: PathBuf,
    /// Also write the ground truth as `<video>/<frame>.png` here (for `kinseg eval --gt`).
    #[arg(long)]
    gt_out: Option<PathBuf>,
}

/// Runs `kinseg predict`.
pub fn run(args: &PredictArgs) -> anyhow::Result<()> {
    let split: Split = args.split.parse()?;
    let expect: Option<ModelKind> = args.model.as_deref().map(str::parse).transpose()?;
    if args.batch == 0 {
        bail!("--batch 0: expected at least 1");
    }
    let (net, meta) = load_checkpoint(&args.checkpoint, expect)
        .with_context(|| format!("{}: cannot load the checkpoint", args.checkpoint.display()))?;
    let ds = Dataset::open(&args.data)
        .with_context(|| format!("{}: cannot open the dataset", args.data.display()))?;
    let videos: Vec<_> = ds.split(split).collect();
    let total: usize = videos.iter().map(|v| v.frames.len()).sum();
    if total == 0 {
        bail!("{}: no {} frames", args.data.display(), args.split);
    }
    let bar = progress_bar(total as u64, "predict");
    for video in videos {
        let base = Preprocess::for_frame_size(video.frame_size.0, video.frame_size.1);
        let pre = Preprocess {
            height: meta.input_height as u32,
            width: meta.input_width as u32,
            ..base
        };
        let dir = args.out.join(&video.name);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        for chunk in video.frames.chunks(args.batch) {
            let mut frames = Vec::with_capacity(chunk.len());
            let mut sims = Vec::with_capacity(chunk.len());
            let mut gts = Vec::with_capacity(chunk.len());
            for rec in chunk {
                let mut frame = read_rgb(&rec.frame)?;
                if let Some(seed) = args.smoke {
                    add_smoke(&mut frame, frame_seed(seed, &rec.name), args.alpha)?;
                }
                frames.push(pre.frame(&frame)?);
                if net.needs_sim_mask() {
                    let path = rec.simulation.as_ref().with_context(|| {
                        format!(
                            "frame {} of {} has no simulated mask, which {} needs",
                            rec.name, video.name, meta.model
                        )
                    })?;
                    sims.push(pre.mask(&read_gray(path)?)?);
                }
                gts.push(load_ground_truth(rec)?);
            }
            let sims_ref = if net.needs_sim_mask() {
                Some(sims.as_slice())
            } else {
                None
            };
            let probs = net.predict(&frames, sims_ref)?;
            for ((rec, p), gt) in chunk.iter().zip(&probs).zip(&gts) {
                let (gw, gh) = gt.dimensions();
                let (cx, cy, cw, ch) = match pre.crop {
                    Some(c) => (c.x, c.y, c.width, c.height),
                    None => (0, 0, gw, gh),
                };
                let small = kinseg_model::train::to_gray(p);
                let inside = if small.dimensions() == (cw, ch) {
                    small
                } else {
                    imageops::resize(&small, cw, ch, imageops::FilterType::Triangle)
                };
                let mut full = GrayImage::from_pixel(gw, gh, Luma([0]));
                imageops::replace(&mut full, &inside, i64::from(cx), i64::from(cy));
                write_gray_atomic(&dir.join(format!("{}.png", rec.name)), &full)?;
                if let Some(g) = &args.gt_out {
                    let gdir = g.join(&video.name);
                    std::fs::create_dir_all(&gdir)
                        .with_context(|| format!("{}: cannot create", gdir.display()))?;
                    write_gray_atomic(&gdir.join(format!("{}.png", rec.name)), gt)?;
                }
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();
    eprintln!("wrote {total} probability maps to {}", args.out.display());
    Ok(())
}
