//! `kinseg eval`: per-frame metrics of a folder of predictions against a folder of ground-truth masks.
//!
//! Both folders hold `<video>/<frame>.png`. Predictions are 0/255 masks or 8-bit probability maps
//! (`p = v / 255`, tool iff `p > threshold`); ground truth is tool wherever it is non-zero. `--metrics` names
//! the metrics (default `iou,dice`) with the spelling of `kinseg compare`'s report. Prints a one-line
//! summary; `--json` writes per-video, overall and per-frame scores, `--markdown` the per-video tables
//! (median / IQR in %). A prediction without ground truth, a ground truth without prediction, or a pair of
//! different sizes fails with exit code 2, naming every such file.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use kinseg_metrics::{evaluate_dirs, metrics_by_name, write_atomic, Threshold, EVAL_METRICS};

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
    /// Metrics to compute, comma-separated, in output order: iou, dice, precision, recall, boundary-f1.
    #[arg(long, value_name = "NAMES", value_delimiter = ',', default_values_t = EVAL_METRICS.map(String::from))]
    pub metrics: Vec<String>,
    /// Write per-video, overall and per-frame scores of every metric as JSON to this file.
    #[arg(long, value_name = "OUT")]
    pub json: Option<PathBuf>,
    /// Write the per-video table of every metric (median / IQR, %) as Markdown to this file.
    #[arg(long, value_name = "OUT")]
    pub markdown: Option<PathBuf>,
}

/// Runs `kinseg eval`.
pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let threshold = Threshold::new(args.threshold).context("--threshold")?;
    let metrics = metrics_by_name(&args.metrics).context("--metrics")?;
    let eval = evaluate_dirs(&args.pred, &args.gt, threshold, &metrics).with_context(|| {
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
    let mut line = format!(
        "{} frames in {} videos, threshold {}:",
        eval.frames.len(),
        eval.videos().len(),
        threshold.value(),
    );
    for (i, (name, s)) in overall.0.iter().enumerate() {
        let sep = if i == 0 { "" } else { "," };
        let _ = write!(
            line,
            "{sep} {name} median {:.2} % (IQR {:.2} %)",
            s.median * 100.0,
            s.iqr * 100.0
        );
    }
    println!("{line}");
    Ok(())
}
