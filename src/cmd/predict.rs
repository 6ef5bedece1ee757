//! `kinseg predict`: runs a trained checkpoint on a dataset split and writes 8-bit probability PNGs
//! `<video>/<frame>.png` at the ground truth's resolution (the network sees each frame cropped and resized as
//! in training; the probabilities are resized back bilinearly into the crop, 0 outside it). Optionally adds
//! seeded fBm smoke first and writes the ground truth in the same layout for `kinseg eval`. Cluster runs split
//! the split's frames (in manifest order) with `--shard-index/--num-shards` or the scheduler's array variables;
//! `--skip-existing` resumes; every file is written atomically, and `kinseg eval` reads the merged folder.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use kinseg::experiment::predict_at_ground_truth;
use kinseg::noise_simulation;
use kinseg_data::{
    add_smoke, frame_seed, load_ground_truth, read_rgb, FrameRecord, SimMaskSource,
    SimulationFiles, Split, DEFAULT_ALPHA,
};
use kinseg_io::write_png;
use kinseg_model::{load_checkpoint, ModelKind, Segmenter};

use super::dataset_args::DatasetArgs;
use super::progress::progress_bar;
use super::shard::ShardArgs;

/// Arguments of `kinseg predict`.
#[derive(Debug, Args)]
pub struct PredictArgs {
    /// Checkpoint (`best.safetensors`; its `best.json` sidecar beside it).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Refuse a checkpoint of another network (ternausnet11, rasnet, dual).
    #[arg(long)]
    model: Option<String>,
    /// Dataset: a folder with `manifest.toml`, or an EndoVis 2017 or 2018 root (see --format).
    #[arg(long)]
    data: PathBuf,
    #[command(flatten)]
    dataset: DatasetArgs,
    /// Split: train, val or test.
    #[arg(long, default_value = "test")]
    split: String,
    /// Add fBm smoke seeded with SEED and the frame name before predicting.
    #[arg(long)]
    smoke: Option<u64>,
    /// Smoke intensity.
    #[arg(long, default_value_t = DEFAULT_ALPHA)]
    alpha: f64,
    /// Feed the network masks rendered again from each video's kinematics with this much added base (hand-eye)
    /// error, mm, instead of the recorded `simulation/` masks: `kinseg compare`'s kinematic-noise study, on any
    /// split (needs a network that reads masks, and videos with kinematics, rig and camera).
    #[arg(long, value_name = "MM", allow_hyphen_values = true)]
    base_error_mm: Option<f64>,
    /// Seed of the added error's directions (`kinseg compare` uses its data seed).
    #[arg(
        long,
        value_name = "SEED",
        default_value_t = 0,
        requires = "base_error_mm"
    )]
    base_error_seed: u64,
    /// Frames per forward pass.
    #[arg(long, default_value_t = 4)]
    batch: usize,
    /// Output folder (created).
    #[arg(long)]
    out: PathBuf,
    /// Also write the ground truth as `<video>/<frame>.png` here (for `kinseg eval --gt`).
    #[arg(long)]
    gt_out: Option<PathBuf>,
    /// Keep the outputs of frames already predicted (resume an interrupted or sharded run).
    #[arg(long)]
    skip_existing: bool,
    #[command(flatten)]
    shard: ShardArgs,
}

/// Runs `kinseg predict`.
pub fn run(args: &PredictArgs) -> anyhow::Result<()> {
    let split: Split = args.split.parse()?;
    let expect: Option<ModelKind> = args.model.as_deref().map(str::parse).transpose()?;
    if args.batch == 0 {
        bail!("--batch 0: expected at least 1");
    }
    if !(0.0..=1.0).contains(&args.alpha) {
        bail!("--alpha {}: expected a value in [0, 1]", args.alpha);
    }
    let (net, meta) = load_checkpoint(&args.checkpoint, expect)
        .with_context(|| format!("{}: cannot load the checkpoint", args.checkpoint.display()))?;
    // The network sees its frames at the size it was trained at (the checkpoint's).
    let net = net.with_input_size(meta.input_height as u32, meta.input_width as u32)?;
    if let Some(mm) = args.base_error_mm {
        if !meta.model.needs_sim_mask() {
            bail!(
                "--base-error-mm {mm}: {} reads no simulated mask",
                meta.model
            );
        }
    }
    // Where the network's masks come from: the recorded files, or the noise study's re-rendered masks (the level
    // checked before any frame is read); none for an image-only network.
    let sim_source: Option<Box<dyn SimMaskSource>> = match args.base_error_mm {
        _ if !meta.model.needs_sim_mask() => None,
        None => Some(Box::new(SimulationFiles)),
        Some(mm) => Some(Box::new(
            noise_simulation(mm, args.base_error_seed)
                .with_context(|| format!("--base-error-mm {mm}"))?,
        )),
    };
    let opened = args.dataset.open(&args.data)?;
    if meta.model.needs_sim_mask() && args.base_error_mm.is_none() {
        opened.require_sim_masks(&[meta.model.as_str()])?;
    }
    if args.gt_out.is_some() {
        opened.require_ground_truth("--gt-out")?;
    }
    let ds = opened.dataset;
    let videos: Vec<_> = ds.split(split).collect();
    let total: usize = videos.iter().map(|v| v.frames.len()).sum();
    if total == 0 {
        bail!("{}: no {} frames", args.data.display(), args.split);
    }
    // This shard's frames: item k of the split's frames in manifest order (videos, then frames, both sorted),
    // less those already written when asked to skip them.
    let shard = args.shard.resolve()?;
    let mut mine: Vec<(&kinseg_data::Video, Vec<(usize, &FrameRecord)>)> = Vec::new();
    let mut k = 0usize;
    for video in &videos {
        let mut recs = Vec::new();
        for (i, rec) in video.frames.iter().enumerate() {
            let done = args.skip_existing
                && args
                    .out
                    .join(&video.name)
                    .join(format!("{}.png", rec.name))
                    .is_file()
                && args.gt_out.as_ref().is_none_or(|g| {
                    g.join(&video.name)
                        .join(format!("{}.png", rec.name))
                        .is_file()
                });
            if shard.contains(k) && !done {
                recs.push((i, rec));
            }
            k += 1;
        }
        if !recs.is_empty() {
            mine.push((video, recs));
        }
    }
    let count: usize = mine.iter().map(|(_, r)| r.len()).sum();
    let bar = progress_bar(count as u64, "predict");
    for (video, recs) in mine {
        let dir = args.out.join(&video.name);
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
        // This video's masks (frame i = time step i), read or rendered as its frames are predicted.
        let mut masks = match &sim_source {
            Some(source) => Some(source.for_video(video).with_context(|| {
                format!("video {}: cannot get its simulated masks", video.name)
            })?),
            None => None,
        };
        let mut one = Vec::with_capacity(1);
        for chunk in recs.chunks(args.batch) {
            let mut frames = Vec::with_capacity(chunk.len());
            let mut sims = Vec::with_capacity(chunk.len());
            let mut gts = Vec::with_capacity(chunk.len());
            for &(i, rec) in chunk {
                let mut frame = read_rgb(&rec.frame)?;
                if let Some(seed) = args.smoke {
                    add_smoke(&mut frame, frame_seed(seed, &rec.name), args.alpha)?;
                }
                frames.push(frame);
                if let Some(masks) = masks.as_mut() {
                    masks.masks_into(i..i + 1, &mut one)?;
                    sims.append(&mut one);
                }
                // A recording's dataset has no ground truth yet: its maps are at the frames' resolution (the
                // ground truth's whenever there is one: a dataset checks that they agree).
                gts.push(if rec.ground_truth.is_empty() {
                    None
                } else {
                    Some(load_ground_truth(rec)?)
                });
            }
            let size_of = |k: usize| match &gts[k] {
                Some(g) => g.dimensions(),
                None => frames[k].dimensions(),
            };
            let gt_size = size_of(0);
            if let Some(bad) = (0..gts.len()).find(|&k| size_of(k) != gt_size) {
                let (w, h) = size_of(bad);
                bail!(
                    "video {}: ground truth of frame {} is {w}×{h}, of frame {} {}×{}",
                    video.name,
                    chunk[bad].1.name,
                    chunk[0].1.name,
                    gt_size.0,
                    gt_size.1
                );
            }
            let sims_ref = net.needs_sim_mask().then_some(sims.as_slice());
            let probs = predict_at_ground_truth(&net, &frames, sims_ref, gt_size, video.crop)?;
            for (((_, rec), full), gt) in chunk.iter().zip(&probs).zip(&gts) {
                write_png(&dir.join(format!("{}.png", rec.name)), full)?;
                if let (Some(g), Some(gt)) = (&args.gt_out, gt) {
                    let gdir = g.join(&video.name);
                    std::fs::create_dir_all(&gdir)
                        .with_context(|| format!("{}: cannot create", gdir.display()))?;
                    write_png(&gdir.join(format!("{}.png", rec.name)), gt)?;
                }
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();
    eprintln!(
        "wrote {count} of {total} probability maps to {}",
        args.out.display()
    );
    Ok(())
}
