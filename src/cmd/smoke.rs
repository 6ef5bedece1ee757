//! `kinseg smoke`: seeded fBm smoke over every PNG frame of a folder (SPEC §4). Each frame's smoke field is
//! seeded by the run seed and the frame's file name, so the same command gives byte-identical files whatever the
//! order, thread count or shard.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use kinseg_data::{add_smoke, frame_seed, DEFAULT_ALPHA};
use kinseg_io::{list_png, read_rgb, write_png};
use rayon::prelude::*;

use super::progress::progress_bar;
use super::shard::ShardArgs;

/// Arguments of `kinseg smoke`.
#[derive(Debug, Args)]
pub struct SmokeArgs {
    /// Folder of PNG frames.
    #[arg(long = "in")]
    input: PathBuf,
    /// Output folder (created): the frames with smoke, same file names.
    #[arg(long)]
    out: PathBuf,
    /// Run seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Smoke intensity a in [0, 1]: I' = clamp(I·(1 − a·S) + a·S).
    #[arg(long, default_value_t = DEFAULT_ALPHA)]
    alpha: f64,
    /// Keep outputs that already exist.
    #[arg(long)]
    skip_existing: bool,
    #[command(flatten)]
    shard: ShardArgs,
}

/// Runs `kinseg smoke`.
pub fn run(args: &SmokeArgs) -> anyhow::Result<()> {
    if !(0.0..=1.0).contains(&args.alpha) {
        bail!("--alpha {}: expected a value in [0, 1]", args.alpha);
    }
    let all = list_png(&args.input)?;
    if all.is_empty() {
        bail!("{}: no PNG frames found", args.input.display());
    }
    let shard = args.shard.resolve()?;
    let frames: Vec<_> = all
        .into_iter()
        .enumerate()
        .filter(|(k, _)| shard.contains(*k))
        .map(|(_, p)| p)
        .collect();
    if args.input.canonicalize().ok() == args.out.canonicalize().ok() {
        bail!(
            "--out {} is the input folder: smoke would overwrite the clean frames",
            args.out.display()
        );
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create the output folder", args.out.display()))?;
    let bar = progress_bar(frames.len() as u64, "smoke");
    let failures: Vec<String> = frames
        .par_iter()
        .filter_map(|path| {
            let name = path
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned();
            let out = args.out.join(&name);
            let result = if args.skip_existing && out.is_file() {
                Ok(())
            } else {
                read_rgb(path)
                    .map_err(anyhow::Error::from)
                    .and_then(|mut frame| {
                        add_smoke(&mut frame, frame_seed(args.seed, &name), args.alpha)?;
                        write_png(&out, &frame)?;
                        Ok(())
                    })
            };
            bar.inc(1);
            result.err().map(|e| format!("{e:#}"))
        })
        .collect();
    bar.finish_and_clear();
    if !failures.is_empty() {
        bail!(
            "{} of {} frames failed:\n  {}",
            failures.len(),
            frames.len(),
            failures.join("\n  ")
        );
    }
    eprintln!(
        "wrote {} frames with smoke to {}",
        frames.len(),
        args.out.display()
    );
    Ok(())
}
