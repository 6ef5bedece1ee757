//! `kinseg ingest`: a real recording becomes a dataset in one command.
//!
//! Reads the endoscope images and the arms' joint states of one bag (ROS1 `.bag`, ROS 2 folder, `.mcap`, `.db3`)
//! and writes kinseg's layout: `frames/`, the joint values of every arm at each image's stamp (`kinematics/`),
//! the simulated masks rendered from them (`simulation/`), `rig.toml`, `camera.toml`, a report (`ingest.json`) and
//! `manifest.toml` (last). `predict` reads it as is; `train` and `compare` also need ground truth (a green-screen
//! take through `kinseg groundtruth`). See `kinseg_data::ingest` for the time alignment.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use kinseg_data::ingest::{ingest, IngestOptions, DEFAULT_MAX_GAP_S};
use kinseg_data::Split;
use kinseg_render::StereoView;

use super::scene_args::{arm_list, SceneFileArgs};

/// Arguments of `kinseg ingest`.
#[derive(Debug, Args)]
pub struct IngestArgs {
    /// The recording: a ROS1 `.bag`, a ROS 2 bag folder, or its `.mcap` / `.db3` file.
    #[arg(long, value_name = "BAG")]
    pub bag: PathBuf,
    /// The dataset folder to write (missing or empty).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The camera topic (`sensor_msgs/Image` rgb8/bgr8/mono8… or `CompressedImage` JPEG/PNG); default: the bag's
    /// only image topic.
    #[arg(long, value_name = "TOPIC")]
    pub image_topic: Option<String>,
    /// The arms to take (`PSM1,PSM2,ECM`, case-insensitive); default: every PSM and ECM with joint states.
    #[arg(long, value_name = "LIST")]
    pub arms: Option<String>,
    /// An image inside a gap between two joint messages longer than this (ms) is left out and reported.
    #[arg(long, value_name = "MS", default_value_t = DEFAULT_MAX_GAP_S * 1e3)]
    pub max_gap_ms: f64,
    /// Time messages by when the recorder received them, not by their header stamps.
    #[arg(long)]
    pub use_record_time: bool,
    /// The video's name in the dataset; default: the bag's file name without extension.
    #[arg(long, value_name = "NAME")]
    pub video: Option<String>,
    /// The video's split in the manifest.
    #[arg(long, default_value = "test", value_name = "train|val|test")]
    pub split: String,
    /// Accept joint values outside the joint limits.
    #[arg(long)]
    pub allow_out_of_limits: bool,
    #[command(flatten)]
    scene: SceneFileArgs,
}

/// Runs `kinseg ingest`.
pub fn run(args: &IngestArgs) -> anyhow::Result<()> {
    let split: Split = args.split.parse()?;
    let video = match &args.video {
        Some(v) => v.clone(),
        None => {
            let stem = args
                .bag
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            if stem.is_empty() {
                anyhow::bail!(
                    "{}: cannot name the video after it: pass --video",
                    args.bag.display()
                );
            }
            stem
        }
    };
    let rig = args.scene.rig()?;
    let camera = args.scene.camera(StereoView::Left)?;
    let (arm, model) = args.scene.instrument()?;
    let options = IngestOptions {
        image_topic: args.image_topic.clone(),
        arms: arm_list(args.arms.as_deref()),
        max_gap_s: args.max_gap_ms * 1e-3,
        use_record_time: args.use_record_time,
        video,
        split,
        rig,
        camera,
        arm,
        model,
        allow_out_of_limits: args.allow_out_of_limits,
    };
    let bar = crate::cmd::progress::progress_bar(0, "ingest");
    let report = ingest(&args.bag, &args.out, &options, &mut |n| {
        bar.set_position(n as u64)
    })
    .with_context(|| format!("{}: cannot ingest", args.bag.display()))?;
    bar.finish_and_clear();
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    for arm in &report.arms {
        if arm.out_of_order > 0 {
            eprintln!(
                "warning: {}: {} joint message(s) out of stamp order (sorted before interpolation)",
                arm.arm, arm.out_of_order
            );
        }
    }
    if report.images_out_of_order > 0 {
        eprintln!(
            "warning: {} image(s) out of stamp order on {} (frames keep message order)",
            report.images_out_of_order, report.image_topic
        );
    }
    if !report.skipped.is_empty() {
        eprintln!(
            "warning: {} of {} images left out (listed in {}):",
            report.skipped.len(),
            report.images,
            args.out.join(&report.video).join("ingest.json").display()
        );
        for s in report.skipped.iter().take(5) {
            eprintln!("  image {} ({} ns): {}", s.message, s.stamp_ns, s.reason);
        }
        if report.skipped.len() > 5 {
            eprintln!("  … and {} more", report.skipped.len() - 5);
        }
    }
    println!(
        "ingested {} frames ({}×{}) of {} images on {} with {} to {}",
        report.frames,
        report.frame_size.0,
        report.frame_size.1,
        report.images,
        report.image_topic,
        report
            .arms
            .iter()
            .map(|a| a.arm.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        args.out.display()
    );
    Ok(())
}
