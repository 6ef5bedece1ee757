//! `kinseg bench`: median forward (eval mode) and training-step (train-mode forward, loss, backward, Adam
//! step) times of a network on random input, after warm-up, as one JSON line. The PyTorch counterpart is
//! `crates/model/benches/pytorch_bench.py` (same architectures, same protocol).

use clap::Args;
use kinseg_model::bench::{bench, BenchConfig};
use kinseg_model::ModelKind;

use super::train::parse_hw;

/// Arguments of `kinseg bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Network: ternausnet11, rasnet or dual.
    #[arg(long)]
    model: String,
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
}

/// Runs `kinseg bench`.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let model: ModelKind = args.model.parse()?;
    let (height, width_px) = parse_hw(&args.size, "--size")?;
    let r = bench(&BenchConfig {
        model,
        width: args.width,
        height,
        width_px,
        batch: args.batch,
        train: args.train,
        runs: args.runs,
        warmup: args.warmup,
    })?;
    println!("{}", serde_json::to_string(&r)?);
    Ok(())
}
