//! `kinseg bench`: median forward (eval mode) and training-step (train-mode forward, loss, backward, Adam
//! step) times of a network on random input, after warm-up, as one JSON line. The PyTorch counterpart is
//! `crates/model/benches/pytorch_bench.py` (same architectures, same protocol).
//!
//! `kinseg bench --infer`: inference for deployment, as JSON lines. Per network (all three unless `--model`
//! names one) and per batch size of `--infer-batches` (default 1 and 8), the median eval-mode forward time and the
//! frames per second it allows; then the end-to-end latency per frame, batch 1, of each network that takes a
//! simulated mask (the dual network): its simulated
//! mask rendered from the recorded joint values of a synthetic 720×576 video (forward kinematics, scene, CPU
//! rasteriser), the frame and mask cropped and resized to the network's input, the forward pass, and the
//! probability map put back at the frame's size, as `kinseg predict` does. The weights are a fresh seeded
//! initialisation (the speed does not depend on them); the frames are read before the clock starts, as a
//! camera would hand them over.

use std::time::Instant;

use anyhow::Context;
use clap::Args;
use image::RgbImage;
use kinseg::predict_at_ground_truth;
use kinseg_data::{
    generate, read_rgb, Dataset, RenderedSimulation, SimMaskSource, SynthConfig, SynthJob,
};
use kinseg_metrics::stats::median;
use kinseg_model::bench::{bench, BenchConfig};
use kinseg_model::layers::Width;
use kinseg_model::net::Network;
use kinseg_model::registry::architectures;
use kinseg_model::ModelKind;
use serde_json::json;

use super::train::parse_hw;

/// Arguments of `kinseg bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Network: ternausnet11, rasnet, dual, dual-paper or dual-vgg (with --infer: only that one; default all).
    #[arg(long, required_unless_present = "infer")]
    model: Option<String>,
    /// Width multiplier.
    #[arg(long, default_value_t = 1.0)]
    width: f64,
    /// Input size HEIGHTxWIDTH.
    #[arg(long, default_value = "256x320")]
    size: String,
    /// Batch size.
    #[arg(long, default_value_t = 2)]
    batch: usize,
    /// Also time training steps.
    #[arg(long)]
    train: bool,
    /// Timed repetitions.
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Untimed warm-up repetitions.
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    /// Inference for deployment: frames per second of each network at the --infer-batches sizes, and the dual
    /// network's end-to-end latency per frame (its mask rendered from joint values, crop and resize, forward,
    /// the map back at the frame's size).
    #[arg(long, conflicts_with_all = ["train", "batch"])]
    infer: bool,
    /// Batch sizes timed by --infer.
    #[arg(long, value_delimiter = ',', default_value = "1,8", requires = "infer")]
    infer_batches: Vec<usize>,
}

/// Runs `kinseg bench`.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let (height, width_px) = parse_hw(&args.size, "--size")?;
    let models: Vec<ModelKind> = match &args.model {
        Some(name) => vec![name.parse()?],
        None => architectures().iter().map(|&a| ModelKind::of(a)).collect(),
    };
    if !args.infer {
        let r = bench(&BenchConfig {
            model: models[0],
            width: args.width,
            height,
            width_px,
            batch: args.batch,
            train: args.train,
            runs: args.runs,
            warmup: args.warmup,
        })?;
        println!("{}", serde_json::to_string(&r)?);
        return Ok(());
    }
    if let Some(&b) = args.infer_batches.iter().find(|&&b| b == 0) {
        anyhow::bail!("--infer-batches {b}: expected batch sizes of at least 1");
    }
    for &model in &models {
        for &batch in &args.infer_batches {
            let r = bench(&BenchConfig {
                model,
                width: args.width,
                height,
                width_px,
                batch,
                train: false,
                runs: args.runs,
                warmup: args.warmup,
            })?;
            let line = json!({
                "model": r.model,
                "width": r.width,
                "size": r.size,
                "batch": r.batch,
                "forward_ms_median": r.forward_ms_median,
                "frames_per_s": batch as f64 * 1e3 / r.forward_ms_median,
            });
            println!("{line}");
        }
    }
    for &model in models.iter().filter(|m| m.needs_sim_mask()) {
        let line = end_to_end(
            model,
            args.width,
            (height, width_px),
            args.runs,
            args.warmup,
        )?;
        println!("{line}");
    }
    Ok(())
}

/// A sim-mask network's latency per frame from joint values to a probability map at the frame's size (see the
/// module docs): medians of the render, the network (preprocessing, forward, map back) and their sum.
fn end_to_end(
    model: ModelKind,
    width: f64,
    (height, width_px): (usize, usize),
    runs: usize,
    warmup: usize,
) -> anyhow::Result<serde_json::Value> {
    anyhow::ensure!(runs >= 1, "--runs {runs}: expected at least 1");
    let dir = tempfile::tempdir().context("a temporary folder for the synthetic video")?;
    let config = SynthConfig {
        videos: 3,
        frames: runs + warmup,
        ..SynthConfig::default()
    };
    generate(dir.path(), &config, SynthJob::default(), &|| {})
        .context("the synthetic video of the end-to-end latency")?;
    let dataset = Dataset::open(dir.path())?;
    let video = dataset
        .videos
        .first()
        .context("the synthetic dataset has no video")?;
    let frames: Vec<RgbImage> = video
        .frames
        .iter()
        .map(|r| read_rgb(&r.frame))
        .collect::<Result<_, _>>()?;
    let frame_size = frames
        .first()
        .map(RgbImage::dimensions)
        .context("the synthetic video has no frame")?;
    let net = Network::new(model, Width::new(width)?, 0)?
        .with_input_size(height as u32, width_px as u32)?;
    let simulation = RenderedSimulation::new();
    let mut masks = simulation.for_video(video)?;
    let mut sim = Vec::new();
    let (mut render_ms, mut network_ms, mut total_ms) = (vec![], vec![], vec![]);
    for k in 0..frames.len() {
        let t0 = Instant::now();
        masks.masks_into(k..k + 1, &mut sim)?;
        let t1 = Instant::now();
        let map =
            predict_at_ground_truth(&net, &frames[k..k + 1], Some(&sim), frame_size, video.crop)?;
        let t2 = Instant::now();
        std::hint::black_box(&map);
        if k >= warmup {
            render_ms.push((t1 - t0).as_secs_f64() * 1e3);
            network_ms.push((t2 - t1).as_secs_f64() * 1e3);
            total_ms.push((t2 - t0).as_secs_f64() * 1e3);
        }
    }
    let total = median(&total_ms)?;
    Ok(json!({
        "model": model.as_str(),
        "width": width,
        "size": format!("{height}x{width_px}"),
        "batch": 1,
        "end_to_end": true,
        "frame_size": format!("{}x{}", frame_size.0, frame_size.1),
        "render_ms_median": median(&render_ms)?,
        "network_ms_median": median(&network_ms)?,
        "total_ms_median": total,
        "frames_per_s": 1e3 / total,
    }))
}
