//! The `Metric` plug-in trait (DESIGN.md) and the standard per-frame scores.

use std::sync::Arc;

use image::GrayImage;

use crate::confusion::{Confusion, Threshold};
use crate::error::Result;

/// A per-frame score of a prediction against a ground truth, computed from the frame's confusion counts.
///
/// Object-safe: pipelines hold `Vec<Box<dyn Metric>>`. Implemented for `&M`, `Box<M>` and `Arc<M>`.
pub trait Metric {
    /// Short name used as a table heading and JSON key, e.g. `"iou"`.
    fn name(&self) -> &str;

    /// The score of one frame (or of summed counts) in `[0, 1]`.
    fn score(&self, counts: &Confusion) -> f64;

    /// The score of a prediction (0/255 mask or 8-bit probability map) against a ground-truth mask.
    fn score_images(&self, pred: &GrayImage, gt: &GrayImage, threshold: Threshold) -> Result<f64> {
        Ok(self.score(&Confusion::from_images(pred, gt, threshold)?))
    }
}

impl<M: Metric + ?Sized> Metric for &M {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn score(&self, counts: &Confusion) -> f64 {
        (**self).score(counts)
    }
}

impl<M: Metric + ?Sized> Metric for Box<M> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn score(&self, counts: &Confusion) -> f64 {
        (**self).score(counts)
    }
}

impl<M: Metric + ?Sized> Metric for Arc<M> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn score(&self, counts: &Confusion) -> f64 {
        (**self).score(counts)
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
    fn score(&self, counts: &Confusion) -> f64 {
        counts.iou()
    }
}

impl Metric for Dice {
    fn name(&self) -> &str {
        "dice"
    }
    fn score(&self, counts: &Confusion) -> f64 {
        counts.dice()
    }
}

impl Metric for Precision {
    fn name(&self) -> &str {
        "precision"
    }
    fn score(&self, counts: &Confusion) -> f64 {
        counts.precision()
    }
}

impl Metric for Recall {
    fn name(&self) -> &str {
        "recall"
    }
    fn score(&self, counts: &Confusion) -> f64 {
        counts.recall()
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
