//! Changes applied to a video's rig before anything is rendered from it: the noise study's added base error,
//! a calibration correction. A pipeline holds them as `Box<dyn RigAdjustment>` and applies them in order to
//! every video's rig, so a perturbation is a decorator on the rig rather than a branch in the pipeline.

use crate::error::Result;
use crate::rig::Rig;

/// A change of a video's rig (arm bases, camera placement), applied before its masks are rendered.
pub trait RigAdjustment: Send + Sync {
    /// Changes `rig`, the rig of the video named `video`. Fails when the rig lacks what the adjustment needs.
    fn adjust(&self, video: &str, rig: &mut Rig) -> Result<()>;
}

impl<F> RigAdjustment for F
where
    F: Fn(&str, &mut Rig) -> Result<()> + Send + Sync,
{
    fn adjust(&self, video: &str, rig: &mut Rig) -> Result<()> {
        self(video, rig)
    }
}

/// Applies `adjustments` to `rig` in order.
pub fn adjust_rig(
    adjustments: &[Box<dyn RigAdjustment>],
    video: &str,
    rig: &mut Rig,
) -> Result<()> {
    for a in adjustments {
        a.adjust(video, rig)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use nalgebra::Translation3;

    use super::*;

    #[test]
    fn adjustments_apply_in_order() {
        // Translate PSM1 by 1 mm in x, then double its translation: (t + 1 mm) · 2, by hand.
        let shift = |_: &str, rig: &mut Rig| -> Result<()> {
            if let Some(m) = rig.arms.get_mut("PSM1") {
                m.pose = Translation3::new(1e-3, 0.0, 0.0) * m.pose;
            }
            Ok(())
        };
        let double = |_: &str, rig: &mut Rig| -> Result<()> {
            if let Some(m) = rig.arms.get_mut("PSM1") {
                m.pose.translation.vector *= 2.0;
            }
            Ok(())
        };
        let list: Vec<Box<dyn RigAdjustment>> = vec![Box::new(shift), Box::new(double)];
        let mut rig = Rig::default();
        let before = rig.arms["PSM1"].pose.translation.vector;
        adjust_rig(&list, "v", &mut rig).unwrap();
        let after = rig.arms["PSM1"].pose.translation.vector;
        assert_eq!(after.x, (before.x + 1e-3) * 2.0);
        assert_eq!(after.y, before.y * 2.0);
        assert_eq!(rig.arms["PSM2"], Rig::default().arms["PSM2"]);
    }
}
