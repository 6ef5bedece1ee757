//! The PSM with an instrument: a serial chain (arm links, then tool links, then the tool-tip offset) and a jaw.
//!
//! The jaw is not a DH link: its value is the total opening angle and the two blades are frames
//! `frame_last · RotZ(±jaw/2)` — blade 1 (`+jaw/2`, on the −x side of the last frame since the blades run along
//! its +y) and blade 2 (`−jaw/2`, on +x).

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use crate::arm::ArmKinematics;
use crate::dh::{Joint, SerialChain};
use crate::error::{KinematicsError, Result};
use crate::presets;

/// A PSM carrying one instrument.
#[derive(Debug, Clone, PartialEq)]
pub struct Psm {
    /// Arm and tool links with the tool-tip offset.
    pub chain: SerialChain,
    /// The jaw's opening angle limits.
    pub jaw: Joint,
    /// Distance from the tool-tip frame's origin to the jaw tip along tip z (m).
    pub jaw_tip_m: f64,
}

impl Default for Psm {
    /// The PSM with the Large Needle Driver 400006 (SPEC §2).
    fn default() -> Self {
        Self::large_needle_driver()
    }
}

/// Every frame a renderer needs for one PSM at one time step, in the PSM's base frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PsmFrames {
    /// DH frames 1 … n (`links[3]` is frame 4, the shaft's).
    pub links: Vec<Isometry3<f64>>,
    /// The tool tip (`measured_cp`): last frame · tool-tip offset.
    pub tip: Isometry3<f64>,
    /// Blade 1 and blade 2: last frame · RotZ(±jaw/2).
    pub blades: [Isometry3<f64>; 2],
}

impl Psm {
    /// The PSM with the Large Needle Driver 400006 (SPEC §2).
    pub fn large_needle_driver() -> Self {
        let mut links = presets::psm_arm_links();
        links.extend(presets::lnd_tool_links());
        Self {
            chain: SerialChain::new("PSM", links, presets::lnd_tool_tip_offset()),
            jaw: presets::lnd_jaw(),
            jaw_tip_m: presets::LND_JAW_TIP_M,
        }
    }

    /// Number of DH joints (6 for the needle driver); the jaw comes on top.
    pub fn dof(&self) -> usize {
        self.chain.dof()
    }

    /// Accepted joint-vector lengths in words, for messages: `"6 or 7 (with the jaw)"`.
    pub fn accepted_counts(&self) -> String {
        ArmKinematics::accepted_counts(self)
    }

    /// Checks a joint vector of `dof` values, or `dof + 1` with the jaw last: count, finiteness, limits.
    /// `location(Some(i))` names where value `i` came from, `location(None)` the vector as a whole.
    pub fn check_joints(
        &self,
        q: &[f64],
        allow_out_of_limits: bool,
        location: &dyn Fn(Option<usize>) -> String,
    ) -> Result<()> {
        ArmKinematics::check_joints(self, q, allow_out_of_limits, location)
    }

    /// The tip pose (`measured_cp`) in the base frame from the first `dof` values of `q` (a jaw value is ignored).
    pub fn tip(&self, q: &[f64]) -> Result<Isometry3<f64>> {
        self.chain.forward(self.dh_part(q)?)
    }

    fn dh_part<'q>(&self, q: &'q [f64]) -> Result<&'q [f64]> {
        let n = self.dof();
        if q.len() == n || q.len() == n + 1 {
            Ok(&q[..n])
        } else {
            Err(KinematicsError::JointCount {
                location: "forward kinematics".into(),
                arm: self.chain.name.clone(),
                expected: self.accepted_counts(),
                got: q.len(),
            })
        }
    }

    /// All frames at joint vector `q` (`dof` values, or `dof + 1` with the jaw) into a caller-owned buffer.
    /// A missing jaw counts as closed; a negative jaw (squeezing) renders closed, so it is clamped to ≥ 0.
    pub fn frames_into(&self, q: &[f64], out: &mut PsmFrames) -> Result<()> {
        let dh = self.dh_part(q)?;
        let jaw_rad = q.get(self.dof()).copied().unwrap_or(0.0).max(0.0);
        out.tip = self.chain.forward_frames_into(dh, &mut out.links)?;
        let last = out
            .links
            .last()
            .copied()
            .unwrap_or_else(Isometry3::identity);
        let half = 0.5 * jaw_rad;
        out.blades = [
            last * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), half),
            last * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -half),
        ];
        Ok(())
    }

    /// The jaw tip point (m) in the base frame: `jaw_tip_m` along the tip's z axis.
    pub fn jaw_tip_point(&self, tip: &Isometry3<f64>) -> Vector3<f64> {
        tip.translation.vector + tip.rotation * Vector3::new(0.0, 0.0, self.jaw_tip_m)
    }
}
