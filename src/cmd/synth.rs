//! `kinseg synth`: the synthetic dVRK dataset (see `kinseg_data::synth` for what it contains and how).

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use kinseg_data::{generate, split_counts, KinematicError, SynthConfig, SynthJob, SynthRobot};

use super::progress::progress_bar;
use super::shard::ShardArgs;
use super::urdf_args::UrdfToolArgs;

/// Arguments of `kinseg synth`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Output folder (created): `manifest.toml` and one folder per video.
    #[arg(long)]
    out: PathBuf,
    /// Number of videos (split 8/2/4 for 14, proportionally otherwise; at least 3).
    #[arg(long, default_value_t = 14)]
    videos: usize,
    /// Frames per video (one every 150 ms).
    #[arg(long, default_value_t = 300)]
    frames: usize,
    /// Seed of every random draw.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Frame size WIDTHxHEIGHT.
    #[arg(long, default_value = "720x576")]
    size: String,
    /// Base (hand-eye) translation error of the recorded kinematics, mm per axis (standard deviation).
    #[arg(long, default_value_t = KinematicError::default().base_translation_mm)]
    base_error_mm: f64,
    /// Base (hand-eye) rotation error of the recorded kinematics, degrees per axis (standard deviation).
    #[arg(long, default_value_t = KinematicError::default().base_rotation_deg)]
    base_error_deg: f64,
    /// Do not rewrite frames whose images exist (resume an interrupted run).
    #[arg(long)]
    skip_existing: bool,
    #[command(flatten)]
    shard: ShardArgs,
    #[command(flatten)]
    urdf: UrdfToolArgs,
}

/// Parses `WIDTHxHEIGHT`.
pub fn parse_size(text: &str, option: &str) -> anyhow::Result<(u32, u32)> {
    let parse = || -> Option<(u32, u32)> {
        let (w, h) = text.split_once(['x', 'X'])?;
        Some((w.trim().parse().ok()?, h.trim().parse().ok()?))
    };
    match parse() {
        Some((w, h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => bail!("{option} {text:?}: expected WIDTHxHEIGHT in pixels, e.g. 720x576"),
    }
}

/// Runs `kinseg synth`.
pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    let (width, height) = parse_size(&args.size, "--size")?;
    split_counts(args.videos)?;
    for (name, v) in [
        ("--base-error-mm", args.base_error_mm),
        ("--base-error-deg", args.base_error_deg),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            bail!("{name} {v}: expected a non-negative number");
        }
    }
    let robot = match args.urdf.load()? {
        Some(urdf) => SynthRobot {
            arm: Arc::new(urdf.arm),
            model: urdf.model,
        },
        None => SynthRobot::default(),
    };
    let cfg = SynthConfig {
        robot,
        videos: args.videos,
        frames: args.frames,
        seed: args.seed,
        width,
        height,
        error: KinematicError {
            base_translation_mm: args.base_error_mm,
            base_rotation_deg: args.base_error_deg,
            ..KinematicError::default()
        },
        ..SynthConfig::default()
    };
    let shard = args.shard.resolve()?;
    let job = SynthJob {
        shard,
        skip_existing: args.skip_existing,
    };
    let start = Instant::now();
    let bar = progress_bar(
        (shard.items(args.videos).count() * args.frames) as u64,
        "synth",
    );
    let summaries = generate(&args.out, &cfg, job, &|| bar.inc(1))
        .with_context(|| format!("synth into {}", args.out.display()))?;
    bar.finish_and_clear();
    eprintln!(
        "wrote {} of {} videos × {} frames ({}×{}) to {} in {:.1} s",
        summaries.len(),
        args.videos,
        args.frames,
        width,
        height,
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    eprintln!("video    split  median IoU(sim, gt)  overlap  cut  empty");
    for s in &summaries {
        eprintln!(
            "{:8} {:5}  {:19.3}  {:7}  {:3}  {:5}",
            s.name, s.split, s.median_sim_iou, s.overlap_frames, s.cut_frames, s.empty_frames
        );
    }
    Ok(())
}
