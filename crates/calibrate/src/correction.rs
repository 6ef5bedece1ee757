//! A calibration's result as a rig decorator ([`RigAdjustment`]): per PSM, a rigid correction of its base and the
//! zero offsets of its first joints, which every stage that renders from a rig applies like any other adjustment.
//!
//! The correction of an arm is expressed in the **OpenCV camera frame at the reference ECM pose** (the first
//! frame's): `C = T(t) · T(p) · R(ω) · T(−p)`, a rotation `ω` about the pivot `p` (the tool's mean wrist position,
//! so that rotation and translation hardly interact) followed by a translation `t`. A base fixed in the camera
//! frame becomes `F · C · F · base` (`F = diag(−1, −1, 1)`, OpenCV ↔ dVRK camera frame); a base fixed in world
//! becomes `K · F · C · F · K⁻¹ · base` with `K` the camera in world at the reference ECM pose, so the correction is
//! fixed on the cart when the ECM moves, as a hand-eye error is.

use std::collections::BTreeMap;

use kinseg_kinematics::{dvrk_camera_to_opencv, MountFrame, Rig, RigAdjustment};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One arm's correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmCorrection {
    /// Translation (mm) in the OpenCV camera frame at the reference ECM pose, applied after the rotation.
    pub translation_mm: [f64; 3],
    /// Rotation vector (axis × angle, degrees) in the same frame, about `pivot_m`.
    pub rotation_deg: [f64; 3],
    /// The point the rotation turns about (m, same frame).
    pub pivot_m: [f64; 3],
    /// Added to the recorded values of joints 1, 2 (rad) and 3 (insertion, m).
    pub joint_offsets: [f64; 3],
}

impl ArmCorrection {
    /// No correction, rotating about `pivot_m`.
    pub fn identity(pivot_m: [f64; 3]) -> Self {
        Self {
            translation_mm: [0.0; 3],
            rotation_deg: [0.0; 3],
            pivot_m,
            joint_offsets: [0.0; 3],
        }
    }

    /// `C` in the OpenCV camera frame at the reference ECM pose.
    pub fn transform_cv(&self) -> Isometry3<f64> {
        let p = Vector3::from(self.pivot_m);
        let w = Vector3::from(self.rotation_deg).map(f64::to_radians);
        let r = UnitQuaternion::from_scaled_axis(w);
        let t = Vector3::from(self.translation_mm) * 1e-3;
        Isometry3::from_parts(Translation3::from(t + p - r * p), r)
    }

    /// Norm of the translation (mm) and angle of the rotation (degrees).
    pub fn magnitude(&self) -> (f64, f64) {
        (
            Vector3::from(self.translation_mm).norm(),
            Vector3::from(self.rotation_deg).norm(),
        )
    }
}

/// Per-arm corrections of one video's rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Correction {
    /// ECM joints of the reference pose the corrections are expressed at.
    pub reference_ecm_q: [f64; 4],
    /// By arm name.
    pub arms: BTreeMap<String, ArmCorrection>,
}

impl Correction {
    /// No correction of any arm.
    pub fn none(reference_ecm_q: [f64; 4]) -> Self {
        Self {
            reference_ecm_q,
            arms: BTreeMap::new(),
        }
    }

    /// `rig` with the corrections applied.
    pub fn apply(&self, rig: &Rig) -> Rig {
        let mut out = rig.clone();
        let flip = dvrk_camera_to_opencv();
        let camera = rig.camera_in_world(&self.reference_ecm_q);
        for (name, c) in &self.arms {
            let Some(mount) = out.arms.get_mut(name) else {
                continue;
            };
            let in_dvrk = flip.inverse() * c.transform_cv() * flip;
            mount.pose = match mount.frame {
                MountFrame::Camera => in_dvrk * mount.pose,
                MountFrame::World => camera * in_dvrk * camera.inverse() * mount.pose,
            };
            for (o, d) in mount.joint_offsets.iter_mut().zip(c.joint_offsets) {
                *o += d;
            }
        }
        out
    }
}

/// One correction per video: what `kinseg compare --calibrate` renders the test videos' masks with.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VideoCorrections(pub BTreeMap<String, Correction>);

impl RigAdjustment for Correction {
    fn adjust(&self, _video: &str, rig: &mut Rig) -> kinseg_kinematics::Result<()> {
        *rig = self.apply(rig);
        Ok(())
    }
}

impl RigAdjustment for VideoCorrections {
    fn adjust(&self, video: &str, rig: &mut Rig) -> kinseg_kinematics::Result<()> {
        if let Some(c) = self.0.get(video) {
            *rig = c.apply(rig);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rotation_turns_about_the_pivot() {
        // 90° about camera z through p = (0.01, 0, 0.1): p stays, p + (1 cm, 0, 0) goes to p + (0, 1 cm, 0); then
        // a translation of (1, 2, 3) mm moves both.
        let c = ArmCorrection {
            translation_mm: [1.0, 2.0, 3.0],
            rotation_deg: [0.0, 0.0, 90.0],
            pivot_m: [0.01, 0.0, 0.1],
            joint_offsets: [0.0; 3],
        };
        let m = c.transform_cv();
        let p = nalgebra::Point3::new(0.01, 0.0, 0.1);
        let q = m * p;
        assert!((q - nalgebra::Point3::new(0.011, 0.002, 0.103)).norm() < 1e-12);
        let r = m * nalgebra::Point3::new(0.02, 0.0, 0.1);
        assert!((r - nalgebra::Point3::new(0.011, 0.012, 0.103)).norm() < 1e-12);
        assert_eq!(c.magnitude().1, 90.0);
    }

    #[test]
    fn world_and_camera_mounts_move_the_same_in_the_camera() {
        // The same correction applied to a world mount and to the equivalent camera mount gives the same base in
        // the OpenCV camera frame at the reference ECM pose, and moves it by C there.
        let q_ecm = [0.1, -0.05, 0.02, 0.2];
        let world = Rig::default();
        let mut camera = world.clone();
        for m in camera.arms.values_mut() {
            m.pose = world.camera_in_world(&q_ecm).inverse() * m.pose;
            m.frame = MountFrame::Camera;
        }
        let c = ArmCorrection {
            translation_mm: [2.0, -1.0, 0.5],
            rotation_deg: [0.3, -0.2, 0.4],
            pivot_m: [-0.03, 0.01, 0.12],
            joint_offsets: [0.0, 0.001, -0.0005],
        };
        let corr = Correction {
            reference_ecm_q: q_ecm,
            arms: [("PSM1".to_string(), c)].into(),
        };
        let (a, b) = (corr.apply(&world), corr.apply(&camera));
        let pa = a.psm_base_in_camera_cv("PSM1", Some(&q_ecm)).unwrap();
        let pb = b.psm_base_in_camera_cv("PSM1", Some(&q_ecm)).unwrap();
        let before = world.psm_base_in_camera_cv("PSM1", Some(&q_ecm)).unwrap();
        let want = c.transform_cv() * before;
        for p in [pa, pb] {
            assert!((p.translation.vector - want.translation.vector).norm() < 1e-12);
            assert!(p.rotation.angle_to(&want.rotation) < 1e-12);
        }
        assert_eq!(a.arms["PSM1"].joint_offsets[..3], [0.0, 0.001, -0.0005]);
        assert_eq!(a.arms["PSM2"], world.arms["PSM2"]);
    }
}
