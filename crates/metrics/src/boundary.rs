//! The boundary F-measure: how well the outline of a prediction follows the outline of the ground truth
//! (Csurka, Larlus and Perronnin, "What is a good evaluation measure for semantic segmentation?", BMVC 2013;
//! the contour accuracy F of the DAVIS benchmark, Perazzi et al., CVPR 2016).
//!
//! A metric of the images, not of the confusion counts: it implements [`Metric::score_images`] only.

use image::GrayImage;

use crate::confusion::Threshold;
use crate::error::{MetricsError, Result};
use crate::metric::Metric;

/// Boundary F1 with a tolerance in pixels.
///
/// A mask's boundary is its tool pixels that have a 4-neighbour inside the image that is not tool (the image
/// border is not a boundary: a tool cut by the frame has no outline there). A boundary pixel is matched when a
/// pixel of the other mask's boundary lies within Euclidean distance `tolerance_px` (the disk of DAVIS's
/// dilation). Precision is the matched fraction of the prediction's boundary, recall that of the ground
/// truth's, and the score is `2PR / (P + R)` (0 when both are 0). Both boundaries empty scores 1; exactly one
/// empty scores 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoundaryF1 {
    /// Largest distance in pixels at which two boundary pixels match (0: the same pixel).
    pub tolerance_px: u32,
}

impl BoundaryF1 {
    /// The tolerance of [`BoundaryF1::default`] and of the registry's `"boundary-f1"`: 2 px, a boundary pixel
    /// matching any boundary pixel of the other mask in the radius-2 disk around it.
    pub const DEFAULT_TOLERANCE_PX: u32 = 2;
}

impl Default for BoundaryF1 {
    fn default() -> Self {
        Self {
            tolerance_px: Self::DEFAULT_TOLERANCE_PX,
        }
    }
}

impl Metric for BoundaryF1 {
    fn name(&self) -> &str {
        "boundary-f1"
    }

    fn score_images(&self, pred: &GrayImage, gt: &GrayImage, threshold: Threshold) -> Result<f64> {
        if pred.dimensions() != gt.dimensions() {
            return Err(MetricsError::SizeMismatch {
                pred_width: pred.width(),
                pred_height: pred.height(),
                gt_width: gt.width(),
                gt_height: gt.height(),
            });
        }
        let (w, h) = (pred.width() as usize, pred.height() as usize);
        let pred_tool: Vec<bool> = pred
            .as_raw()
            .iter()
            .map(|&v| threshold.is_tool(v))
            .collect();
        let gt_tool: Vec<bool> = gt.as_raw().iter().map(|&v| v != 0).collect();
        let pred_edge = boundary(&pred_tool, w, h);
        let gt_edge = boundary(&gt_tool, w, h);
        let n_pred = pred_edge.iter().filter(|&&b| b).count();
        let n_gt = gt_edge.iter().filter(|&&b| b).count();
        if n_pred == 0 && n_gt == 0 {
            return Ok(1.0);
        }
        if n_pred == 0 || n_gt == 0 {
            return Ok(0.0);
        }
        let disk = disk_offsets(self.tolerance_px, w, h);
        let precision = matched(&pred_edge, &gt_edge, w, h, &disk) as f64 / n_pred as f64;
        let recall = matched(&gt_edge, &pred_edge, w, h, &disk) as f64 / n_gt as f64;
        Ok(if precision + recall == 0.0 {
            0.0
        } else {
            2.0 * precision * recall / (precision + recall)
        })
    }
}

/// Tool pixels of a `w`×`h` row-major mask with a non-tool 4-neighbour inside the image.
fn boundary(tool: &[bool], w: usize, h: usize) -> Vec<bool> {
    let mut edge = vec![false; tool.len()];
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            if !tool[i] {
                continue;
            }
            edge[i] = (x > 0 && !tool[i - 1])
                || (x + 1 < w && !tool[i + 1])
                || (y > 0 && !tool[i - w])
                || (y + 1 < h && !tool[i + w]);
        }
    }
    edge
}

/// Offsets `(dx, dy)` with `dx² + dy² <= r²`; `r` capped at `w + h`, beyond which every pixel is in reach.
fn disk_offsets(r: u32, w: usize, h: usize) -> Vec<(i64, i64)> {
    let r = i64::from(r).min((w + h) as i64);
    let mut out = Vec::new();
    for dy in -r..=r {
        for dx in -r..=r {
            if dx * dx + dy * dy <= r * r {
                out.push((dx, dy));
            }
        }
    }
    out
}

/// How many pixels of `from` have a pixel of `to` at one of the `disk` offsets (inside the image).
fn matched(from: &[bool], to: &[bool], w: usize, h: usize, disk: &[(i64, i64)]) -> usize {
    let (wi, hi) = (w as i64, h as i64);
    let mut n = 0;
    for y in 0..hi {
        for x in 0..wi {
            if !from[(y * wi + x) as usize] {
                continue;
            }
            let hit = disk.iter().any(|&(dx, dy)| {
                let (u, v) = (x + dx, y + dy);
                (0..wi).contains(&u) && (0..hi).contains(&v) && to[(v * wi + u) as usize]
            });
            n += usize::from(hit);
        }
    }
    n
}
