//! Where the arms stand: each PSM's base and the camera (ECM tip with its scope), and the one place where the
//! dVRK camera frame becomes the OpenCV camera frame.
//!
//! # Frames
//! - *world*: the ECM's base (RCM) frame. The real dVRK calls the frame above it *cart*; only relative poses
//!   matter here, so world = ECM base.
//! - *camera (dVRK)*: the ECM tip after the scope offset: **X left, Y up, Z forward** (into the scene).
//! - *camera (OpenCV)*: x right, y down, z forward: `p_cv = (−x, −y, z)` = [`dvrk_camera_to_opencv`] · `p_dvrk`,
//!   exactly what the dVRK's own hand-eye tool applies (`diag(−1, −1, 1)`). Every projection in kinseg goes
//!   through [`Rig::psm_base_in_camera_cv`], so the flip lives only here.
//!
//! Per step, with ECM joints `q_ecm`: `camera_in_world = ecm_base_in_world · ECM(q_ecm) · scope` and
//! `psm_base_in_camera = camera_in_worldᵀ · psm_base_in_world` (SPEC §2's `inverse(ECM tip in cart) · SUJ`).
//!
//! # Default rig
//! The dVRK's simulated set-up joints with ECM q = 0 and a straight scope put the PSM bases at SPEC §2's poses in
//! the camera frame. The default stores them in world as `ECM(0) · base_in_camera`, so at ECM q = 0 they are
//! reproduced exactly (rotations re-orthonormalised from the 4-decimal published values) and a recorded ECM
//! motion moves the view as on the robot.
//!
//! # TOML
//! ```toml
//! scope = "straight"                 # straight | up | down
//! ecm_q = [0.0, 0.0, 0.0, 0.0]       # ECM joints used when a run has no ECM recording (rad, rad, m, rad)
//! [ecm_base_in_world]                # optional, identity by default
//! rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
//! translation_m = [0, 0, 0]
//! [arms.PSM1]
//! frame = "camera"                   # "camera": fixed in the camera frame (a hand-eye result); "world": on the cart
//! rotation = [[0.6000, 0.7690, -0.2205], [0.7004, -0.3717, 0.6094], [0.3867, -0.5201, -0.7616]]
//! translation_m = [-0.0877, -0.0060, 0.0429]
//! joint_offsets = [0, 0, 0, 0, 0, 0] # optional, zeros by default: added to the recorded joints 1–6 (dVRK
//!                                    # order: rad, rad, m, rad, rad, rad) before forward kinematics
//! ```
//! `joint_offsets` (see [`Mount::joint_offsets`]) is written by [`Rig::to_toml_string`] only when some offset is
//! non-zero, so a rig without offsets gives the same text as before offsets existed.

use std::collections::BTreeMap;
use std::path::Path;

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::dh::{isometry_from_rows, rows_of_isometry, SerialChain};
use crate::error::{KinematicsError, Result};
use crate::presets::{ecm, Scope};

/// The dVRK camera frame (X left, Y up, Z forward) to the OpenCV camera frame (x right, y down, z forward):
/// a half turn about z, `diag(−1, −1, 1)`.
pub fn dvrk_camera_to_opencv() -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
    )
}

/// In which frame a PSM's base is fixed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MountFrame {
    /// Fixed in world (ECM base): moves in the image when the ECM moves.
    World,
    /// Fixed in the camera frame (a hand-eye registration at the recorded ECM pose): ECM motion is ignored.
    Camera,
}

/// A PSM's base pose, the frame it is given in, and the zero offsets of its first joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mount {
    /// World or camera.
    pub frame: MountFrame,
    /// The PSM base's pose in that frame.
    pub pose: Isometry3<f64>,
    /// Added to the recorded values of joints 1–6 (dVRK order: rad, rad, m, rad, rad, rad) before forward
    /// kinematics: a calibration's joint-zero corrections. Zeros by default; the jaw has none.
    pub joint_offsets: [f64; 6],
}

impl Mount {
    /// A mount at `pose` in `frame`, without joint offsets.
    pub fn new(frame: MountFrame, pose: Isometry3<f64>) -> Self {
        Self {
            frame,
            pose,
            joint_offsets: [0.0; 6],
        }
    }

    /// Whether some joint offset is non-zero (a zero-offset mount leaves joint values untouched).
    pub fn has_joint_offsets(&self) -> bool {
        self.joint_offsets.iter().any(|&d| d != 0.0)
    }
}

/// Arm bases and camera.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// The endoscope.
    pub scope: Scope,
    /// ECM joints used when a run has no ECM recording.
    pub ecm_q: [f64; 4],
    /// The ECM's base in world.
    pub ecm_base_in_world: Isometry3<f64>,
    /// PSM bases by arm name (`PSM1`, `PSM2`, …).
    pub arms: BTreeMap<String, Mount>,
    ecm_chain: SerialChain,
}

/// SPEC §2: PSM1 base in the camera frame, simulated set-up joints, ECM q = 0.
pub const DEFAULT_PSM1_IN_CAMERA: ([[f64; 3]; 3], [f64; 3]) = (
    [
        [0.6000, 0.7690, -0.2205],
        [0.7004, -0.3717, 0.6094],
        [0.3867, -0.5201, -0.7616],
    ],
    [-0.0877, -0.0060, 0.0429],
);

/// SPEC §2: PSM2 base in the camera frame, simulated set-up joints, ECM q = 0.
pub const DEFAULT_PSM2_IN_CAMERA: ([[f64; 3]; 3], [f64; 3]) = (
    [
        [0.8406, -0.3689, 0.3965],
        [-0.5386, -0.6467, 0.5401],
        [0.0572, -0.6676, -0.7423],
    ],
    [0.1266, 0.0201, 0.0476],
);

impl Default for Rig {
    fn default() -> Self {
        let mut rig = Self::empty(Scope::Straight);
        let camera0 = rig.camera_in_world(&[0.0; 4]);
        for (name, (r, t)) in [
            ("PSM1", DEFAULT_PSM1_IN_CAMERA),
            ("PSM2", DEFAULT_PSM2_IN_CAMERA),
        ] {
            if let Ok(in_camera) = isometry_from_rows(&r, &t, "default rig") {
                rig.arms.insert(
                    name.into(),
                    Mount::new(MountFrame::World, camera0 * in_camera),
                );
            }
        }
        rig
    }
}

impl Rig {
    /// A rig with no PSMs, the ECM at q = 0 at the world origin.
    pub fn empty(scope: Scope) -> Self {
        Self {
            scope,
            ecm_q: [0.0; 4],
            ecm_base_in_world: Isometry3::identity(),
            arms: BTreeMap::new(),
            ecm_chain: ecm(scope),
        }
    }

    /// Changes the scope (and the ECM chain's camera offset with it).
    pub fn set_scope(&mut self, scope: Scope) {
        self.scope = scope;
        self.ecm_chain = ecm(scope);
    }

    /// Replaces the ECM model (e.g. one read from the dVRK's `ecm.json`); its tip offset becomes the scope's.
    pub fn set_ecm_chain(&mut self, mut chain: SerialChain) -> Result<()> {
        if chain.dof() != 4 {
            return Err(KinematicsError::invalid(
                "ECM model",
                format!("has {} joints, expected 4", chain.dof()),
            ));
        }
        chain.set_tool_tip_offset(&self.scope.camera_offset());
        self.ecm_chain = chain;
        Ok(())
    }

    /// The ECM chain (tip = camera, dVRK convention).
    pub fn ecm_chain(&self) -> &SerialChain {
        &self.ecm_chain
    }

    /// The camera (dVRK convention) in world at ECM joints `ecm_q`.
    pub fn camera_in_world(&self, ecm_q: &[f64; 4]) -> Isometry3<f64> {
        self.ecm_base_in_world * self.ecm_chain.tip_frame(ecm_q).to_isometry()
    }

    /// The offsets `arm`'s mount adds to the recorded values of joints 1–6 ([`Mount::joint_offsets`]; rad, rad,
    /// m, rad, rad, rad), `None` when the rig has no such arm.
    pub fn joint_offsets(&self, arm: &str) -> Option<&[f64; 6]> {
        self.arms.get(arm).map(|m| &m.joint_offsets)
    }

    /// `arm`'s base in the dVRK camera frame at ECM joints `ecm_q` (`None`: the rig's own `ecm_q`).
    pub fn psm_base_in_camera(
        &self,
        arm: &str,
        ecm_q: Option<&[f64; 4]>,
    ) -> Result<Isometry3<f64>> {
        let mount = self.arms.get(arm).ok_or_else(|| {
            KinematicsError::invalid(
                "rig",
                format!(
                    "has no arm {arm:?} (it has {}); add [arms.{arm}] to the rig file",
                    if self.arms.is_empty() {
                        "none".to_string()
                    } else {
                        self.arms.keys().cloned().collect::<Vec<_>>().join(", ")
                    }
                ),
            )
        })?;
        Ok(match mount.frame {
            MountFrame::Camera => mount.pose,
            MountFrame::World => {
                self.camera_in_world(ecm_q.unwrap_or(&self.ecm_q)).inverse() * mount.pose
            }
        })
    }

    /// `arm`'s base in the OpenCV camera frame (x right, y down, z forward): what renderers project with.
    pub fn psm_base_in_camera_cv(
        &self,
        arm: &str,
        ecm_q: Option<&[f64; 4]>,
    ) -> Result<Isometry3<f64>> {
        Ok(dvrk_camera_to_opencv() * self.psm_base_in_camera(arm, ecm_q)?)
    }

    /// Reads a rig from a file in any format kinseg accepts: its own TOML (`.toml`), or a dVRK JSON file
    /// (`.json`: console/system configuration, fixed set-up joints, `dvrk_camera_registration` result; see
    /// [`crate::rig_files`]). Without either extension the content decides (`{` first: JSON).
    pub fn from_file(path: &Path) -> Result<Self> {
        crate::rig_files::rig_from_file(path)
    }

    /// Reads a rig from a TOML file.
    pub fn from_toml_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses a rig from TOML text; `source` names it in errors.
    pub fn from_toml_str(text: &str, source: &str) -> Result<Self> {
        let file: RigFile = toml::from_str(text).map_err(|e| {
            let location = match e.span() {
                Some(span) => {
                    let (line, col) = line_col(text, span.start);
                    format!("{source}:{line}:{col}")
                }
                None => source.to_string(),
            };
            KinematicsError::parse(location, e.message().to_string())
        })?;
        let mut rig = Self::empty(file.scope.unwrap_or_default());
        if let Some(q) = file.ecm_q {
            if let Some(bad) = q.iter().find(|v| !v.is_finite()) {
                return Err(KinematicsError::invalid(
                    format!("{source}: ecm_q"),
                    format!("{bad} is not finite"),
                ));
            }
            rig.ecm_q = q;
        }
        if let Some(p) = &file.ecm_base_in_world {
            rig.ecm_base_in_world = isometry_from_rows(
                &p.rotation,
                &p.translation_m,
                &format!("{source}: ecm_base_in_world"),
            )?;
        }
        for (name, m) in &file.arms {
            let pose = isometry_from_rows(
                &m.rotation,
                &m.translation_m,
                &format!("{source}: arms.{name}"),
            )?;
            let mut mount = Mount::new(m.frame, pose);
            if let Some(offsets) = m.joint_offsets {
                if let Some((j, bad)) = offsets.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                    return Err(KinematicsError::invalid(
                        format!("{source}: arms.{name}.joint_offsets"),
                        format!(
                            "offset of joint {} is {bad}, expected a finite number ({})",
                            j + 1,
                            JOINT_OFFSET_UNITS
                        ),
                    ));
                }
                mount.joint_offsets = offsets;
            }
            rig.arms.insert(name.clone(), mount);
        }
        Ok(rig)
    }

    /// The rig as TOML (round-trips through [`Rig::from_toml_str`]).
    pub fn to_toml_string(&self) -> String {
        let pose = |p: &Isometry3<f64>| {
            let (rotation, translation_m) = rows_of_isometry(p);
            PoseFile {
                rotation,
                translation_m,
            }
        };
        let file = RigFile {
            scope: Some(self.scope),
            ecm_q: Some(self.ecm_q),
            ecm_base_in_world: Some(pose(&self.ecm_base_in_world)),
            arms: self
                .arms
                .iter()
                .map(|(k, m)| {
                    let p = pose(&m.pose);
                    (
                        k.clone(),
                        MountFile {
                            frame: m.frame,
                            rotation: p.rotation,
                            translation_m: p.translation_m,
                            joint_offsets: m.has_joint_offsets().then_some(m.joint_offsets),
                        },
                    )
                })
                .collect(),
        };
        toml::to_string_pretty(&file).unwrap_or_default()
    }
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseFile {
    rotation: [[f64; 3]; 3],
    translation_m: [f64; 3],
}

/// The units of joints 1–6 in the dVRK's order, for messages.
const JOINT_OFFSET_UNITS: &str = "joints 1–6 in dVRK order: rad, rad, m, rad, rad, rad";

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MountFile {
    frame: MountFrame,
    rotation: [[f64; 3]; 3],
    translation_m: [f64; 3],
    #[serde(
        default,
        deserialize_with = "joint_offsets_of",
        skip_serializing_if = "Option::is_none"
    )]
    joint_offsets: Option<[f64; 6]>,
}

/// `joint_offsets = [..]` with exactly 6 numbers; the error names the key (the caller adds file, line and column).
fn joint_offsets_of<'de, D: serde::Deserializer<'de>>(
    d: D,
) -> std::result::Result<Option<[f64; 6]>, D::Error> {
    let values = Vec::<f64>::deserialize(d)?;
    <[f64; 6]>::try_from(values.as_slice())
        .map(Some)
        .map_err(|_| {
            serde::de::Error::custom(format!(
                "joint_offsets has {} values, expected 6 ({JOINT_OFFSET_UNITS})",
                values.len()
            ))
        })
}

#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RigFile {
    scope: Option<Scope>,
    ecm_q: Option<[f64; 4]>,
    ecm_base_in_world: Option<PoseFile>,
    #[serde(default)]
    arms: BTreeMap<String, MountFile>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `Rig::default().to_toml_string()` as written before mounts had joint offsets (captured from `kinseg synth`'s
    /// `rig.toml` at commit 93e894d): a rig without offsets must still give exactly this text.
    const DEFAULT_RIG_TOML: &str = r#"scope = "straight"
ecm_q = [
    0.0,
    0.0,
    0.0,
    0.0,
]

[ecm_base_in_world]
rotation = [
    [
    1.0,
    0.0,
    0.0,
],
    [
    0.0,
    1.0,
    0.0,
],
    [
    0.0,
    0.0,
    1.0,
],
]
translation_m = [
    0.0,
    0.0,
    0.0,
]

[arms.PSM1]
frame = "world"
rotation = [
    [
    0.599997333021119,
    0.7690098082041958,
    -0.22051556691828025,
],
    [
    -0.7003492220267906,
    0.3716808373544896,
    -0.6093966871832623,
],
    [
    -0.3866706189691864,
    0.5200742927978768,
    0.76158293205453,
],
]
translation_m = [
    -0.0876998398477468,
    0.0060001601517020425,
    -0.043600300100268725,
]

[arms.PSM2]
frame = "world"
rotation = [
    [
    0.8406298223034431,
    -0.36891642969198646,
    0.39653772803782394,
],
    [
    0.5385829371893011,
    0.6466926985236031,
    -0.540108297885531,
],
    [
    -0.057183228508253,
    0.6675995967491125,
    0.742321262525731,
],
]
translation_m = [
    0.1266001774152236,
    -0.02009982258405793,
    -0.048299608803004865,
]
"#;

    #[test]
    fn a_rig_without_offsets_writes_the_text_it_always_wrote() {
        assert_eq!(Rig::default().to_toml_string(), DEFAULT_RIG_TOML);
        let back = Rig::from_toml_str(DEFAULT_RIG_TOML, "rig.toml").unwrap();
        for m in back.arms.values() {
            assert_eq!(m.joint_offsets, [0.0; 6]);
            assert!(!m.has_joint_offsets());
        }
        assert_eq!(back.joint_offsets("PSM1"), Some(&[0.0; 6]));
        assert_eq!(back.joint_offsets("PSM3"), None);
    }

    #[test]
    fn joint_offsets_round_trip_through_toml() {
        let d = [0.0125, -0.003, 0.0005, 1e-7, -0.25, 0.0];
        let mut rig = Rig::default();
        if let Some(m) = rig.arms.get_mut("PSM2") {
            m.joint_offsets = d;
        }
        let text = rig.to_toml_string();
        // Written for PSM2 only (PSM1's are zero), in the form that reads back exactly.
        assert_eq!(text.matches("joint_offsets").count(), 1, "{text}");
        let psm2 = text.find("[arms.PSM2]").unwrap();
        assert!(
            text[psm2..].ends_with(
                "joint_offsets = [\n    0.0125,\n    -0.003,\n    0.0005,\n    0.0000001,\n    -0.25,\n    0.0,\n]\n"
            ),
            "{text}"
        );
        let back = Rig::from_toml_str(&text, "rig.toml").unwrap();
        assert_eq!(back.joint_offsets("PSM2"), Some(&d));
        assert_eq!(back.joint_offsets("PSM1"), Some(&[0.0; 6]));
        // (The poses are re-orthonormalised on reading, so only the offsets are compared as text.)
        let again = back.to_toml_string();
        assert_eq!(
            again[again.find("joint_offsets").unwrap()..],
            text[text.find("joint_offsets").unwrap()..]
        );
        // Integers are numbers too, as in the other arrays.
        let text = DEFAULT_RIG_TOML.replace(
            "[arms.PSM1]\n",
            "[arms.PSM1]\njoint_offsets = [0, 0, 1, 0, 0, -2]\n",
        );
        let rig = Rig::from_toml_str(&text, "rig.toml").unwrap();
        assert_eq!(
            rig.joint_offsets("PSM1"),
            Some(&[0.0, 0.0, 1.0, 0.0, 0.0, -2.0])
        );
    }

    #[test]
    fn bad_joint_offsets_are_refused_naming_file_arm_and_value() {
        let with = |offsets: &str| {
            DEFAULT_RIG_TOML.replace(
                "[arms.PSM2]\n",
                &format!("[arms.PSM2]\njoint_offsets = {offsets}\n"),
            )
        };
        let line = with("[]")
            .lines()
            .position(|l| l.starts_with("joint_offsets"))
            .unwrap()
            + 1;
        let e = Rig::from_toml_str(&with("[0.1, 0.2, 0.3, 0.4, 0.5]"), "rig.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(&format!("rig.toml:{line}:")), "{e}");
        assert!(e.contains("joint_offsets has 5 values, expected 6"), "{e}");
        let e = Rig::from_toml_str(&with("[0, 0, 0, 0, 0, 0, 0]"), "rig.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("joint_offsets has 7 values, expected 6"), "{e}");
        let e = Rig::from_toml_str(&with("[0, 0, nan, 0, 0, 0]"), "rig.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("rig.toml: arms.PSM2.joint_offsets") && e.contains("joint 3 is NaN"),
            "{e}"
        );
        let e = Rig::from_toml_str(&with("[0, 0, 0, 0, -inf, 0]"), "rig.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("joint 5 is -inf"), "{e}");
        let e = Rig::from_toml_str(&with("\"zero\""), "rig.toml")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with(&format!("rig.toml:{line}:")), "{e}");
    }
}
