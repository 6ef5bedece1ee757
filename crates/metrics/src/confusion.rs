//! Pixel confusion counts of a prediction against a ground truth (SPEC §6).
//!
//! Predictions are 8-bit images: probability maps with `p = v / 255`, a pixel being tool iff `p > threshold`
//! (default 0.3), or 0/255 masks, which the same rule reads as 0/1. Ground truth is tool wherever it is
//! non-zero. The comparison is exactly numpy's `pred / 255 > threshold` in `f64`, decided once per byte value.

use image::GrayImage;
use serde::{Deserialize, Serialize};

use crate::error::{MetricsError, Result};

/// Probability threshold above which a prediction pixel is tool (`v / 255 > threshold`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Threshold {
    value: f64,
    /// Smallest byte value that counts as tool; 256 when none does (threshold 1).
    min_tool: u16,
}

impl Threshold {
    /// The paper's threshold on probability maps.
    pub const DEFAULT_VALUE: f64 = 0.3;

    /// A threshold in `[0, 1]`; NaN and values outside are rejected.
    pub fn new(value: f64) -> Result<Self> {
        if !(0.0..=1.0).contains(&value) {
            return Err(MetricsError::InvalidThreshold(value));
        }
        // `v / 255 > value` is monotone in v: find the first byte that passes, with the very same f64 test.
        let min_tool = (0u16..=255)
            .find(|&v| f64::from(v) / 255.0 > value)
            .unwrap_or(256);
        Ok(Self { value, min_tool })
    }

    /// The probability threshold.
    pub fn value(&self) -> f64 {
        self.value
    }

    /// Whether a prediction byte is tool.
    #[inline]
    pub fn is_tool(&self, v: u8) -> bool {
        u16::from(v) >= self.min_tool
    }
}

impl Default for Threshold {
    fn default() -> Self {
        Self {
            value: Self::DEFAULT_VALUE,
            // 77 / 255 = 0.30196 > 0.3 >= 76 / 255; checked by a unit test against `new`.
            min_tool: 77,
        }
    }
}

/// Integer pixel counts of one frame (or the sum over many).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Confusion {
    /// Tool in both prediction and ground truth.
    pub tp: u64,
    /// Tool in the prediction only.
    pub fp: u64,
    /// Tool in the ground truth only.
    #[serde(rename = "fn")]
    pub fn_: u64,
    /// Tool in neither.
    pub tn: u64,
}

impl Confusion {
    /// Counts from raw bytes of equal length (prediction bytes, ground-truth bytes).
    pub fn from_bytes(pred: &[u8], gt: &[u8], threshold: Threshold) -> Result<Self> {
        if pred.len() != gt.len() {
            return Err(MetricsError::LengthMismatch {
                what: "prediction vs ground-truth pixels".into(),
                left: pred.len(),
                right: gt.len(),
            });
        }
        let Ok(min_tool) = u8::try_from(threshold.min_tool) else {
            // Threshold 1: nothing is predicted.
            let gt_pos = gt.iter().filter(|&&g| g != 0).count() as u64;
            return Ok(Self {
                tp: 0,
                fp: 0,
                fn_: gt_pos,
                tn: gt.len() as u64 - gt_pos,
            });
        };
        let (tp, pred_pos, gt_pos) = count(pred, gt, min_tool);
        Ok(Self {
            tp,
            fp: pred_pos - tp,
            fn_: gt_pos - tp,
            tn: pred.len() as u64 - (pred_pos + gt_pos - tp),
        })
    }

    /// Counts from a prediction image and a ground-truth mask of the same size.
    pub fn from_images(pred: &GrayImage, gt: &GrayImage, threshold: Threshold) -> Result<Self> {
        if pred.dimensions() != gt.dimensions() {
            return Err(MetricsError::SizeMismatch {
                pred_width: pred.width(),
                pred_height: pred.height(),
                gt_width: gt.width(),
                gt_height: gt.height(),
            });
        }
        Self::from_bytes(pred.as_raw(), gt.as_raw(), threshold)
    }

    /// All pixels.
    pub fn total(&self) -> u64 {
        self.tp + self.fp + self.fn_ + self.tn
    }

    /// Whether neither prediction nor ground truth has a tool pixel.
    pub fn both_empty(&self) -> bool {
        self.tp + self.fp + self.fn_ == 0
    }

    /// `TP / (TP + FP + FN)`; 1 when both masks are empty (SPEC §6).
    pub fn iou(&self) -> f64 {
        self.score(self.tp, self.tp + self.fp + self.fn_)
    }

    /// `2TP / (2TP + FP + FN)`; 1 when both masks are empty (SPEC §6).
    pub fn dice(&self) -> f64 {
        self.score(2 * self.tp, 2 * self.tp + self.fp + self.fn_)
    }

    /// `TP / (TP + FP)`; 1 when both masks are empty, 0 when only the prediction is empty.
    pub fn precision(&self) -> f64 {
        self.score(self.tp, self.tp + self.fp)
    }

    /// `TP / (TP + FN)`; 1 when both masks are empty, 0 when only the ground truth is empty.
    pub fn recall(&self) -> f64 {
        self.score(self.tp, self.tp + self.fn_)
    }

    /// `num / den` in f64 (integers exact up to 2^53, one rounding: numpy's true division of the counts).
    /// Empty-mask conventions: both masks empty scores 1; otherwise a zero denominator means the masks
    /// disagree entirely and scores 0 (SPEC §6: empty ground truth with a non-empty prediction scores 0).
    fn score(&self, num: u64, den: u64) -> f64 {
        if self.both_empty() {
            1.0
        } else if den == 0 {
            0.0
        } else {
            num as f64 / den as f64
        }
    }
}

impl std::ops::AddAssign for Confusion {
    fn add_assign(&mut self, rhs: Self) {
        self.tp += rhs.tp;
        self.fp += rhs.fp;
        self.fn_ += rhs.fn_;
        self.tn += rhs.tn;
    }
}

impl std::ops::Add for Confusion {
    type Output = Self;
    fn add(mut self, rhs: Self) -> Self {
        self += rhs;
        self
    }
}

impl std::iter::Sum for Confusion {
    fn sum<I: Iterator<Item = Self>>(iter: I) -> Self {
        iter.fold(Self::default(), |a, b| a + b)
    }
}

/// (TP, predicted positives, ground-truth positives). Branch-free and chunked with `u32` accumulators so
/// that the compiler vectorises it.
fn count(pred: &[u8], gt: &[u8], min_tool: u8) -> (u64, u64, u64) {
    const CHUNK: usize = 1 << 24;
    let (mut tp, mut pp, mut gp) = (0u64, 0u64, 0u64);
    for (pc, gc) in pred.chunks(CHUNK).zip(gt.chunks(CHUNK)) {
        let (mut t, mut p, mut g) = (0u32, 0u32, 0u32);
        for (&a, &b) in pc.iter().zip(gc) {
            let pa = u32::from(a >= min_tool);
            let gb = u32::from(b != 0);
            t += pa & gb;
            p += pa;
            g += gb;
        }
        tp += u64::from(t);
        pp += u64::from(p);
        gp += u64::from(g);
    }
    (tp, pp, gp)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;

    #[test]
    fn default_threshold_matches_new() {
        assert_eq!(Threshold::default(), Threshold::new(0.3).unwrap());
    }

    #[test]
    fn threshold_edges() {
        let zero = Threshold::new(0.0).unwrap();
        assert!(!zero.is_tool(0) && zero.is_tool(1));
        let one = Threshold::new(1.0).unwrap();
        assert!(!one.is_tool(255));
        assert!(Threshold::new(-0.1).is_err());
        assert!(Threshold::new(f64::NAN).is_err());
        assert!(Threshold::new(1.5).is_err());
        let half = Threshold::new(0.5).unwrap();
        // 127/255 = 0.498, 128/255 = 0.502
        assert!(!half.is_tool(127) && half.is_tool(128));
    }

    #[test]
    fn threshold_one_counts_no_prediction() {
        let c = Confusion::from_bytes(&[255, 255, 0], &[255, 0, 0], Threshold::new(1.0).unwrap())
            .unwrap();
        assert_eq!(
            c,
            Confusion {
                tp: 0,
                fp: 0,
                fn_: 1,
                tn: 2
            }
        );
    }
}
