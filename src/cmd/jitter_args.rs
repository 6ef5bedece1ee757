//! `--jitter-mm` of `kinseg train` and `kinseg compare`: one definition, flattened into each, and the one place
//! that checks it.

use anyhow::bail;
use clap::Args;
use kinseg_data::KinematicJitter;

/// The range of the training recipe's kinematic jitter.
#[derive(Debug, Args)]
pub struct JitterArgs {
    /// The largest base translation (mm) of the kinematic jitter that renders the recipe's misaligned masks
    /// (default 6). An ablation: the README command uses the default.
    #[arg(
        long,
        value_name = "MM",
        conflicts_with = "no_recipe",
        allow_hyphen_values = true
    )]
    pub jitter_mm: Option<f64>,
}

impl JitterArgs {
    /// The largest base translation in mm: the option's value, else [`KinematicJitter::DEFAULT_MAX_MM`];
    /// a negative or non-finite value is refused.
    pub fn max_mm(&self) -> anyhow::Result<f64> {
        let mm = self.jitter_mm.unwrap_or(KinematicJitter::DEFAULT_MAX_MM);
        if !(mm.is_finite() && mm >= 0.0) {
            bail!("--jitter-mm {mm}: expected a non-negative, finite translation in mm");
        }
        Ok(mm)
    }
}
