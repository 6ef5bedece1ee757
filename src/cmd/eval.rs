//! `kinseg eval`: IoU and Dice of a folder of predictions against a folder of ground-truth masks.
//!
//! Both folders hold `<video>/<frame>.png`. Predictions are 0/255 masks or 8-bit probability maps
//! (`p = v / 255`, tool iff `p > threshold`); ground truth is tool wherever it is non-zero. Prints a one-line
//! summary; `--json` writes per-video, overall and per-frame scores, `--markdown` the per-video table
//! (median / IQR in %). A prediction without ground truth, a ground truth without prediction, or a pair of
//! different sizes fails with exit code 2, naming every such file.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use kinseg_metrics::{evaluate_dirs, write_atomic, Threshold};

/// Arguments of `kinseg eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Folder of predictions, `<video>/<frame>.png` (0/255 masks or 8-bit probability maps).
    #[arg(long, value_name = "DIR")]
    pub pred: PathBuf,
    /// Folder of ground-truth masks, `<video>/<frame>.png` (non-zero = tool).
    #[arg(long, value_name = "DIR")]
    pub gt: PathBuf,
    /// A prediction pixel is tool iff value / 255 > threshold.
    #[arg(long, default_value_t = Threshold::DEFAULT_VALUE)]
    pub threshold: f64,
    /// Write per-video, overall and per-frame IoU/Dice as JSON to this file.
    #[arg(long, value_name = "OUT")]
    pub json: Option<PathBuf>,
    /// Write the per-video IoU and Dice tables (median / IQR, %) as Markdown to this file.
    #[arg(long, value_name = "OUT")]
    pub markdown: Option<PathBuf>,
}

/// Runs `kinseg eval`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let threshold = Threshold::new(args.threshold).context("--threshold")?;
    let eval = evaluate_dirs(&args.pred, &args.gt, threshold).with_context(|| {
        format!(
            "evaluating predictions {} against ground truth {}",
            args.pred.display(),
            args.gt.display()
        )
    })?;
    if let Some(path) = &args.json {
        write_atomic(path, eval.to_json()?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.markdown {
        write_atomic(path, eval.to_markdown("prediction")?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
    }
    let overall = eval.overall()?;
    println!(
        "{} frames in {} videos, threshold {}: IoU median {:.2} % (IQR {:.2} %), Dice median {:.2} % (IQR {:.2} %)",
        overall.iou.n,
        eval.videos().len(),
        threshold.value(),
        overall.iou.median * 100.0,
        overall.iou.iqr * 100.0,
        overall.dice.median * 100.0,
        overall.dice.iqr * 100.0,
    );
    Ok(())
}
