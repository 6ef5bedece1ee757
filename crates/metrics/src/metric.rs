//! The `Metric` plug-in trait (DESIGN.md), the standard per-frame scores, the registry of metric names and
//! [`score_all`], which scores one frame with many metrics counting its pixels once.
//!
//! A metric scores a prediction image against a ground-truth mask ([`Metric::score_images`]). Metrics that are
//! a function of the frame's confusion counts (IoU, Dice, precision, recall) also say so through the optional
//! fast path [`Metric::score_counts`]; pipelines then count the pixels once per frame for all of them, and the
//! default `score_images` is the fast path applied to [`Confusion::from_images`]. Metrics that need the
//! images themselves (e.g. [`BoundaryF1`]) implement `score_images` only.

use std::sync::Arc;

use image::GrayImage;

use crate::boundary::BoundaryF1;
use crate::confusion::{Confusion, Threshold};
use crate::error::{MetricsError, Result};

/// A per-frame score of a prediction against a ground truth.
///
/// Implement [`score_images`](Metric::score_images), or [`score_counts`](Metric::score_counts) when the score
/// is a function of the confusion counts (then `score_images` need not be written), or both. A metric that
/// provides neither fails with [`MetricsError::MetricWithoutScore`] naming it.
///
/// Object-safe: pipelines hold `Vec<Box<dyn Metric + Send + Sync>>`. Implemented for `&M`, `Box<M>` and
/// `Arc<M>`, forwarding every method (an overridden `score_images` survives the box).
pub trait Metric {
    /// The metric's one name, used as table heading, JSON key and CSV value, e.g. `"iou"` (see
    /// [`metric_by_name`]).
    fn name(&self) -> &str;

    /// The score of a prediction (0/255 mask or 8-bit probability map, tool iff `threshold` says so) against a
    /// ground-truth mask (non-zero = tool) of the same size.
    ///
    /// The default counts the pixels ([`Confusion::from_images`]) and applies
    /// [`score_counts`](Metric::score_counts).
    fn score_images(&self, pred: &GrayImage, gt: &GrayImage, threshold: Threshold) -> Result<f64> {
        let counts = Confusion::from_images(pred, gt, threshold)?;
        self.score_counts(&counts)
            .ok_or_else(|| MetricsError::MetricWithoutScore(self.name().to_string()))
    }

    /// The score of one frame's confusion counts (or of summed counts), when the metric is a function of them;
    /// `None` (the default) when it needs the images.
    ///
    /// Where it returns `Some`, it must equal what `score_images` returns for images with those counts.
    fn score_counts(&self, counts: &Confusion) -> Option<f64> {
        let _ = counts;
        None
    }
}

impl<M: Metric + ?Sized> Metric for &M {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn score_images(&self, pred: &GrayImage, gt: &GrayImage, threshold: Threshold) -> Result<f64> {
        (**self).score_images(pred, gt, threshold)
    }
    fn score_counts(&self, counts: &Confusion) -> Option<f64> {
        (**self).score_counts(counts)
    }
}

impl<M: Metric + ?Sized> Metric for Box<M> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn score_images(&self, pred: &GrayImage, gt: &GrayImage, threshold: Threshold) -> Result<f64> {
        (**self).score_images(pred, gt, threshold)
    }
    fn score_counts(&self, counts: &Confusion) -> Option<f64> {
        (**self).score_counts(counts)
    }
}

impl<M: Metric + ?Sized> Metric for Arc<M> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn score_images(&self, pred: &GrayImage, gt: &GrayImage, threshold: Threshold) -> Result<f64> {
        (**self).score_images(pred, gt, threshold)
    }
    fn score_counts(&self, counts: &Confusion) -> Option<f64> {
        (**self).score_counts(counts)
    }
}

/// Intersection over union, `TP / (TP + FP + FN)` (Jaccard); 1 when both masks are empty.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Iou;

/// Dice (F1), `2TP / (2TP + FP + FN)`; 1 when both masks are empty.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Dice;

/// Precision, `TP / (TP + FP)`; 1 when both masks are empty, 0 when only the prediction is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Precision;

/// Recall (sensitivity), `TP / (TP + FN)`; 1 when both masks are empty, 0 when only the ground truth is.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Recall;

impl Metric for Iou {
    fn name(&self) -> &str {
        "iou"
    }
    fn score_counts(&self, counts: &Confusion) -> Option<f64> {
        Some(counts.iou())
    }
}

impl Metric for Dice {
    fn name(&self) -> &str {
        "dice"
    }
    fn score_counts(&self, counts: &Confusion) -> Option<f64> {
        Some(counts.dice())
    }
}

impl Metric for Precision {
    fn name(&self) -> &str {
        "precision"
    }
    fn score_counts(&self, counts: &Confusion) -> Option<f64> {
        Some(counts.precision())
    }
}

impl Metric for Recall {
    fn name(&self) -> &str {
        "recall"
    }
    fn score_counts(&self, counts: &Confusion) -> Option<f64> {
        Some(counts.recall())
    }
}

/// IoU, Dice, precision and recall, boxed, in that order.
pub fn standard_metrics() -> Vec<Box<dyn Metric + Send + Sync>> {
    vec![
        Box::new(Iou),
        Box::new(Dice),
        Box::new(Precision),
        Box::new(Recall),
    ]
}

/// Every name [`metric_by_name`] accepts, in the order error messages list them.
pub const METRIC_NAMES: [&str; 5] = ["iou", "dice", "precision", "recall", "boundary-f1"];

/// The metric of a name in [`METRIC_NAMES`]: `"iou"`, `"dice"`, `"precision"`, `"recall"` (the four of
/// [`standard_metrics`]) or `"boundary-f1"` ([`BoundaryF1::default`]). Exact, lowercase spelling; any other name
/// is [`MetricsError::UnknownMetric`] listing the known ones.
pub fn metric_by_name(name: &str) -> Result<Box<dyn Metric + Send + Sync>> {
    Ok(match name {
        "iou" => Box::new(Iou),
        "dice" => Box::new(Dice),
        "precision" => Box::new(Precision),
        "recall" => Box::new(Recall),
        "boundary-f1" => Box::new(BoundaryF1::default()),
        _ => {
            return Err(MetricsError::UnknownMetric {
                name: name.to_string(),
                known: METRIC_NAMES.iter().map(|s| s.to_string()).collect(),
            })
        }
    })
}

/// The metrics of `names` from [`metric_by_name`], in order; a name given twice is
/// [`MetricsError::DuplicateMetric`].
pub fn metrics_by_name<S: AsRef<str>>(names: &[S]) -> Result<Vec<Box<dyn Metric + Send + Sync>>> {
    let mut out: Vec<Box<dyn Metric + Send + Sync>> = Vec::with_capacity(names.len());
    for name in names {
        let m = metric_by_name(name.as_ref())?;
        if out.iter().any(|o| o.name() == m.name()) {
            return Err(MetricsError::DuplicateMetric(m.name().to_string()));
        }
        out.push(m);
    }
    Ok(out)
}

/// The score of one (prediction, ground truth) pair by every metric, in order, counting the pixels once: a
/// metric with a [`score_counts`](Metric::score_counts) fast path gets the counts, any other is asked for
/// [`score_images`](Metric::score_images).
pub fn score_all<M: Metric>(
    metrics: &[M],
    pred: &GrayImage,
    gt: &GrayImage,
    threshold: Threshold,
) -> Result<Vec<f64>> {
    let counts = Confusion::from_images(pred, gt, threshold)?;
    score_all_counted(metrics, pred, gt, threshold, &counts)
}

/// [`score_all`] given the pair's counts (`counts` must be `Confusion::from_images(pred, gt, threshold)`).
pub(crate) fn score_all_counted<M: Metric>(
    metrics: &[M],
    pred: &GrayImage,
    gt: &GrayImage,
    threshold: Threshold,
    counts: &Confusion,
) -> Result<Vec<f64>> {
    metrics
        .iter()
        .map(|m| match m.score_counts(counts) {
            Some(score) => Ok(score),
            None => m.score_images(pred, gt, threshold),
        })
        .collect()
}
