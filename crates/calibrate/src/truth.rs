//! How far a calibration is from the truth, for synthetic datasets (whose `rig_true.toml` holds it; evaluation
//! only). Joint 1's zero offset cannot be told from a base rotation (see [`crate::calibrator`]), so the corrected
//! base is compared with the *image-equivalent* true base, the true base turned by the difference of the joint-1
//! offsets: `true_pose · L1(q + o1_true − o1_fit) · L1(q)⁻¹` (`L1` the arm's link-1 frame); the raw difference
//! from the true pose is reported beside it.

use kinseg_kinematics::{ArmKinematics, Mount, PsmFrames};
use nalgebra::Isometry3;

use crate::calibrator::Dof;
use crate::error::{CalibrationError, Result};

/// The joint values the link-1 frames of the image-equivalent truth are taken at (any: the result does not
/// depend on them, joint 1 turning about the base's z axis).
pub const REFERENCE_Q: [f64; 6] = [0.3, 0.1, 0.12, 0.0, 0.0, 0.0];

/// One arm's corrected base scored against a synthetic video's true rig.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthError {
    /// Corrected base vs the image-equivalent true base: translation (mm) …
    pub equivalent_mm: f64,
    /// … and rotation (degrees).
    pub equivalent_deg: f64,
    /// The same for the uncorrected base (what the calibration started from): translation (mm) …
    pub before_mm: f64,
    /// … and rotation (degrees).
    pub before_deg: f64,
    /// Corrected base vs the true pose itself: translation (mm) …
    pub raw_mm: f64,
    /// … and rotation (degrees).
    pub raw_deg: f64,
    /// Fitted minus true zero offset of joint 2 (degrees) and joint 3 (mm); `--dof base+joints` only.
    pub joints: Option<(f64, f64)>,
}

/// Translation (mm) and rotation angle (degrees) of `a⁻¹ · b`.
pub fn pose_difference(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = a.inverse() * b;
    (
        d.translation.vector.norm() * 1e3,
        d.rotation.angle().to_degrees(),
    )
}

/// The true base as an image shows it to a fit whose joint-1 offset is `fit_o1_rad`:
/// `true_pose · L1(q + o1_true − o1_fit) · L1(q)⁻¹`.
pub fn equivalent_true_base(
    arm: &dyn ArmKinematics,
    truth: &Mount,
    fit_o1_rad: f64,
) -> Result<Isometry3<f64>> {
    let (mut f0, mut f1) = (PsmFrames::default(), PsmFrames::default());
    let mut q1 = REFERENCE_Q;
    q1[0] += truth.joint_offsets[0] - fit_o1_rad;
    arm.frames_into(&REFERENCE_Q, &mut f0)?;
    arm.frames_into(&q1, &mut f1)?;
    let (l0, l1) = (f0.links.first(), f1.links.first());
    let (Some(l0), Some(l1)) = (l0, l1) else {
        return Err(CalibrationError::Invalid(format!(
            "the arm's kinematics ({}) give no link frames",
            arm.name()
        )));
    };
    Ok(truth.pose * l1 * l0.inverse())
}

/// `arm`'s corrected (`after`) and uncorrected (`before`) mounts scored against its true mount.
pub fn truth_error(
    kin: &dyn ArmKinematics,
    truth: &Mount,
    before: &Mount,
    after: &Mount,
    dof: Dof,
) -> Result<TruthError> {
    if truth.frame != after.frame {
        return Err(CalibrationError::Invalid(format!(
            "the true rig mounts the arm in the {:?} frame, the calibrated one in the {:?} frame",
            truth.frame, after.frame
        )));
    }
    let eq_after = equivalent_true_base(kin, truth, after.joint_offsets[0])?;
    let eq_before = equivalent_true_base(kin, truth, before.joint_offsets[0])?;
    let (equivalent_mm, equivalent_deg) = pose_difference(&after.pose, &eq_after);
    let (before_mm, before_deg) = pose_difference(&before.pose, &eq_before);
    let (raw_mm, raw_deg) = pose_difference(&after.pose, &truth.pose);
    let joints = (dof == Dof::BaseJoints).then(|| {
        (
            (after.joint_offsets[1] - truth.joint_offsets[1]).to_degrees(),
            (after.joint_offsets[2] - truth.joint_offsets[2]) * 1e3,
        )
    });
    Ok(TruthError {
        equivalent_mm,
        equivalent_deg,
        before_mm,
        before_deg,
        raw_mm,
        raw_deg,
        joints,
    })
}
