//! Segmentation losses on logits N×1×H×W and targets in {0, 1}, all reduced over the whole batch.
//!
//! - [`LossKind::BceSoftIou`] (the paper's, default): `BCE + (1 − soft IoU)`, soft IoU over the batch
//!   `Σ p·g / (Σ p + Σ g − Σ p·g)` with `p = sigmoid(logit)` (SPEC §5).
//! - [`LossKind::TernausJaccard`]: robot-surgery-segmentation's `LossBinary`:
//!   `(1 − w)·BCE − w·log((Σ p·g + ε) / (Σ p + Σ g − Σ p·g + ε))`, ε = 1e-15.
//! - [`LossKind::RasnetDice`]: cross entropy with the logarithm of the soft Dice, the hybrid of RASNet / RAUNet:
//!   `(1 − w)·BCE − w·log((2 Σ p·g + ε) / (Σ p + Σ g + ε))`.
//!
//! BCE is the numerically stable `mean(max(x, 0) − x·g + log(1 + exp(−|x|)))`.

use candle_core::Tensor;
use candle_nn::ops::sigmoid;
use serde::{Deserialize, Serialize};

use crate::error::Result;

/// Which loss.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind")]
pub enum LossKind {
    /// `BCE + (1 − soft IoU)` (the paper's).
    #[default]
    BceSoftIou,
    /// TernausNet's `(1 − w)·BCE − w·log(soft IoU)`.
    TernausJaccard {
        /// Jaccard weight w in [0, 1].
        weight: f64,
    },
    /// RASNet's `(1 − w)·BCE − w·log(soft Dice)`.
    RasnetDice {
        /// Dice weight w in [0, 1].
        weight: f64,
    },
}

const EPS: f64 = 1e-15;

/// Mean binary cross entropy with logits (stable form).
pub fn bce_with_logits(logits: &Tensor, target: &Tensor) -> Result<Tensor> {
    let relu = logits.relu()?;
    let soft = (logits.abs()?.neg()?.exp()? + 1.0)?.log()?;
    Ok(((relu - (logits * target)?)? + soft)?.mean_all()?)
}

/// Batch soft IoU `Σ p·g / (Σ p + Σ g − Σ p·g)` (+ `eps` on both sides).
pub fn soft_iou(logits: &Tensor, target: &Tensor, eps: f64) -> Result<Tensor> {
    let p = sigmoid(logits)?;
    let inter = (&p * target)?.sum_all()?;
    let union = ((p.sum_all()? + target.sum_all()?)? - &inter)?;
    Ok(((inter + eps)? / (union + eps)?)?)
}

/// Batch soft Dice `2 Σ p·g / (Σ p + Σ g)` (+ `eps` on both sides).
pub fn soft_dice(logits: &Tensor, target: &Tensor, eps: f64) -> Result<Tensor> {
    let p = sigmoid(logits)?;
    let inter = ((&p * target)?.sum_all()? * 2.0)?;
    let total = (p.sum_all()? + target.sum_all()?)?;
    Ok(((inter + eps)? / (total + eps)?)?)
}

/// The scalar loss of `kind`.
pub fn loss(kind: LossKind, logits: &Tensor, target: &Tensor) -> Result<Tensor> {
    let bce = bce_with_logits(logits, target)?;
    Ok(match kind {
        LossKind::BceSoftIou => (bce - soft_iou(logits, target, 0.0)?)?.affine(1.0, 1.0)?,
        LossKind::TernausJaccard { weight } => {
            ((bce * (1.0 - weight))? - (soft_iou(logits, target, EPS)?.log()? * weight)?)?
        }
        LossKind::RasnetDice { weight } => {
            ((bce * (1.0 - weight))? - (soft_dice(logits, target, EPS)?.log()? * weight)?)?
        }
    })
}
