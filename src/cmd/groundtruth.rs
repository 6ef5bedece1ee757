//! `kinseg groundtruth` (green-screen masks for a folder of frames) and `kinseg agreement` (IoU of two captures
//! of the same motion, per frame and summarised as median / IQR, as the paper's reliability check).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use kinseg_groundtruth::{
    agreement_of_folders, masks_for_folder, FolderJob, GreenScreenParams, DEFAULT_THRESHOLD,
};
use kinseg_metrics::Summary;

use super::progress::progress_bar;
use super::shard::ShardArgs;

/// Arguments of `kinseg groundtruth`.
#[derive(Debug, Args)]
pub struct GroundTruthArgs {
    /// The green screen without tools (PNG, same size as the frames).
    #[arg(long)]
    background: PathBuf,
    /// Folder of green-screen frames (PNG).
    #[arg(long)]
    frames: PathBuf,
    /// Output folder: one 0/255 mask PNG per frame, same file names.
    #[arg(long)]
    out: PathBuf,
    /// L1 threshold τ over the RGB difference (0…764): tool iff Σ_c |frame_c − background_c| > τ.
    #[arg(long, default_value_t = DEFAULT_THRESHOLD)]
    threshold: u32,
    /// Opening radius in pixels (square element) to remove specks; 0 = none.
    #[arg(long = "open", default_value_t = 0)]
    open_radius_px: u32,
    /// Closing radius in pixels (square element) to fill pinholes; 0 = none.
    #[arg(long = "close", default_value_t = 0)]
    close_radius_px: u32,
    /// Remove tool regions smaller than this many pixels; 0 = keep all.
    #[arg(long = "min-area", default_value_t = 0)]
    min_area_px: u32,
    /// Keep masks that already exist in the output folder.
    #[arg(long)]
    skip_existing: bool,
    #[command(flatten)]
    shard: ShardArgs,
}

/// Runs `kinseg groundtruth`.
pub fn run(args: &GroundTruthArgs) -> anyhow::Result<()> {
    let params = GreenScreenParams {
        threshold: args.threshold,
        open_radius_px: args.open_radius_px,
        close_radius_px: args.close_radius_px,
        min_area_px: args.min_area_px,
    };
    let shard = args.shard.resolve()?;
    let job = FolderJob {
        skip_existing: args.skip_existing,
        shard,
    };
    let total = shard
        .items(kinseg_io::list_png(&args.frames)?.len())
        .count();
    let bar = progress_bar(total as u64, "ground truth");
    let summary = masks_for_folder(
        &args.background,
        &args.frames,
        &args.out,
        params,
        job,
        &|| bar.inc(1),
    )?;
    bar.finish_and_clear();
    eprintln!(
        "wrote {} masks to {} ({} kept from before)",
        summary.written,
        args.out.display(),
        summary.skipped
    );
    Ok(())
}

/// Arguments of `kinseg agreement`.
#[derive(Debug, Args)]
pub struct AgreementArgs {
    /// Masks of the first capture (PNG).
    #[arg(long)]
    a: PathBuf,
    /// Masks of the second capture of the same motion (PNG, same file names).
    #[arg(long)]
    b: PathBuf,
}

/// Runs `kinseg agreement`: prints `{"n", "median", "q1", "q3", "iqr", "mean", "std", "per_frame": [{frame, iou}]}`.
pub fn run_agreement(args: &AgreementArgs) -> anyhow::Result<()> {
    let frames = agreement_of_folders(&args.a, &args.b)?;
    let ious: Vec<f64> = frames.iter().map(|f| f.iou).collect();
    let s = Summary::of(&ious).context("agreement statistics")?;
    let out = serde_json::json!({
        "n": s.n,
        "median": s.median,
        "q1": s.q1,
        "q3": s.q3,
        "iqr": s.iqr,
        "mean": s.mean,
        "std": s.std,
        "per_frame": frames.iter().map(|f| serde_json::json!({"frame": f.name, "iou": f.iou})).collect::<Vec<_>>(),
    });
    println!("{out}");
    Ok(())
}
