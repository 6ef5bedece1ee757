//! The one interface of a PSM's kinematics, whatever describes it: the dVRK's modified-DH chain ([`Psm`]) or a
//! robot description ([`crate::urdf_arm::UrdfArm`]). Renderers, readers and the dataset generator take
//! `&dyn ArmKinematics` (or an `Arc` of one), so either description drives the same pipeline.
//!
//! Joint vectors are always in the dVRK's order (`outer_yaw`, `outer_pitch`, `outer_insertion`, `outer_roll`,
//! `outer_wrist_pitch`, `outer_wrist_yaw`), `dof()` values, optionally followed by the jaw (total opening angle).
//!
//! ```
//! use kinseg_kinematics::{ArmKinematics, Psm};
//! let arm: &dyn ArmKinematics = &Psm::large_needle_driver();
//! assert_eq!(arm.dof(), 6);
//! let tip = arm.tip(&[0.0, 0.0, 0.12, 0.0, 0.0, 0.0]).unwrap();
//! assert!((tip.translation.z - -0.1135).abs() < 1e-5);
//! ```

use std::sync::Arc;

use nalgebra::{Isometry3, Vector3};

use crate::dh::{check_values, Joint};
use crate::error::{KinematicsError, Result};
use crate::psm::{Psm, PsmFrames};

/// Forward kinematics of a PSM carrying an instrument, in the arm's base frame (the frame a [`crate::Rig`] places:
/// the remote centre of motion, oriented as the dVRK's DH frame 0).
pub trait ArmKinematics: std::fmt::Debug + Send + Sync {
    /// A name for messages (`PSM`, the URDF robot's name, …).
    fn name(&self) -> &str;

    /// Number of joints before the jaw (6 for the dVRK's instruments).
    fn dof(&self) -> usize;

    /// Joint `index` in the dVRK's order; `index == dof()` is the jaw. `None` past the jaw.
    fn joint(&self, index: usize) -> Option<&Joint>;

    /// The tool-tip pose (`measured_cp` for the DH chain; the description's tip link for a URDF) at `q`
    /// (`dof()` values, or `dof() + 1` with the jaw, which is ignored).
    fn tip(&self, q: &[f64]) -> Result<Isometry3<f64>>;

    /// Every frame a renderer needs at `q`, into a caller-owned buffer: `links` (the frames tool parts attach to),
    /// `tip` and the jaw `blades`. A missing jaw counts as closed.
    fn frames_into(&self, q: &[f64], out: &mut PsmFrames) -> Result<()>;

    /// Distance from the tip frame's origin to the jaw tip along tip z (m).
    fn jaw_tip_m(&self) -> f64;

    /// The jaw tip point (m) in the base frame: `jaw_tip_m` along the tip's z axis.
    fn jaw_tip_point(&self, tip: &Isometry3<f64>) -> Vector3<f64> {
        tip.translation.vector + tip.rotation * Vector3::new(0.0, 0.0, self.jaw_tip_m())
    }

    /// Accepted joint-vector lengths in words, for messages: `"6 or 7 (with the jaw)"`.
    fn accepted_counts(&self) -> String {
        format!("{} or {} (with the jaw)", self.dof(), self.dof() + 1)
    }

    /// Checks a joint vector of `dof` values, or `dof + 1` with the jaw last: count, finiteness, limits.
    /// `location(Some(i))` names where value `i` came from, `location(None)` the vector as a whole.
    fn check_joints(
        &self,
        q: &[f64],
        allow_out_of_limits: bool,
        location: &dyn Fn(Option<usize>) -> String,
    ) -> Result<()> {
        let n = self.dof();
        if q.len() != n && q.len() != n + 1 {
            return Err(KinematicsError::JointCount {
                location: location(None),
                arm: self.name().to_string(),
                expected: self.accepted_counts(),
                got: q.len(),
            });
        }
        check_values(
            (0..=n).filter_map(|i| self.joint(i)),
            q,
            allow_out_of_limits,
            location,
        )
    }
}

impl ArmKinematics for Psm {
    fn name(&self) -> &str {
        &self.chain.name
    }

    fn dof(&self) -> usize {
        Psm::dof(self)
    }

    fn joint(&self, index: usize) -> Option<&Joint> {
        self.chain
            .joints()
            .chain(std::iter::once(&self.jaw))
            .nth(index)
    }

    fn tip(&self, q: &[f64]) -> Result<Isometry3<f64>> {
        Psm::tip(self, q)
    }

    fn frames_into(&self, q: &[f64], out: &mut PsmFrames) -> Result<()> {
        Psm::frames_into(self, q, out)
    }

    fn jaw_tip_m(&self) -> f64 {
        self.jaw_tip_m
    }
}

impl<A: ArmKinematics + ?Sized> ArmKinematics for Arc<A> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn dof(&self) -> usize {
        (**self).dof()
    }
    fn joint(&self, index: usize) -> Option<&Joint> {
        (**self).joint(index)
    }
    fn tip(&self, q: &[f64]) -> Result<Isometry3<f64>> {
        (**self).tip(q)
    }
    fn frames_into(&self, q: &[f64], out: &mut PsmFrames) -> Result<()> {
        (**self).frames_into(q, out)
    }
    fn jaw_tip_m(&self) -> f64 {
        (**self).jaw_tip_m()
    }
}

/// Clamps a joint vector (`dof()` values, or more with the jaw) into the arm's joint limits, in place.
pub fn clamp_to_limits(arm: &dyn ArmKinematics, q: &mut [f64]) {
    for (i, v) in q.iter_mut().enumerate() {
        if let Some(j) = arm.joint(i) {
            *v = v.clamp(j.lower, j.upper);
        }
    }
}
