//! The dVRK arms of SPEC §2: the PSM with the Large Needle Driver 400006 and the ECM with its three scopes.
//!
//! Values are sawIntuitiveResearchKit's `share/kinematic/PSM.json`, `share/tool/LARGE_NEEDLE_DRIVER_400006.json`
//! and `share/kinematic/ECM.json` (2.4.0; 2.3.1's `psm.json` and `ecm.json` hold the same numbers). The PSM's yaw
//! limit is ±1.588 rad as there (2.0.0's `psm.json` wrote ±4.71239).
//!
//! The dVRK writes 1.5708 for π/2. Like cisst when it reads a link (see [`cisst_alpha_rad`]), the presets take an
//! `alpha` of ±1.5708 as exactly ±π/2 and keep every `offset` literal (1.5708), so they equal the links read from
//! the dVRK's files by [`crate::dvrk_json`] bit for bit. Measured with numpy (`tests/fixtures/cisst_fk/
//! make_fixture.py`, 7 values per joint over the PSM's joint limits, 117 649 poses): keeping `alpha` literal too
//! would move the PSM tip by up to 2.27 µm (2.266e-6 m); taking both `alpha` and `offset` as exact π/2 by up to
//! 1.24 µm.

// The dVRK's own files write 1.5708 for π/2 and kinseg reproduces them as cisst reads them (SPEC §2).
#![allow(clippy::approx_constant)]

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::dh::{isometry_from_rows, DhLink, Joint, JointKind, SerialChain};
use crate::dvrk_json::cisst_alpha_rad;
use crate::error::KinematicsError;

/// dVRK's literal for π/2, as its files write it (`offset` keeps it; `alpha` is snapped by [`cisst_alpha_rad`]).
pub const HALF_PI_DVRK: f64 = crate::dvrk_json::DVRK_HALF_PI_LITERAL;

/// Distance from the wrist-yaw axis (`measured_cp`) to the jaw tip along tip z (m).
pub const LND_JAW_TIP_M: f64 = 0.0102;

fn joint(name: &str, kind: JointKind, lower: f64, upper: f64) -> Joint {
    Joint {
        name: name.to_string(),
        kind,
        lower,
        upper,
    }
}

fn rot_rows(rows: [[f64; 3]; 3]) -> Isometry3<f64> {
    let m = Matrix3::from_fn(|i, j| rows[i][j]);
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m)),
    )
}

/// The PSM tool-tip offset of the Large Needle Driver: no translation, tip z along the jaws. Built by
/// [`isometry_from_rows`], as the JSON reader builds a tool file's `tooltip_offset`, so both are the same pose bit for
/// bit.
pub fn lnd_tool_tip_offset() -> Isometry3<f64> {
    isometry_from_rows(
        &[[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]],
        &[0.0; 3],
        "Large Needle Driver tool-tip offset",
    )
    .expect("a signed permutation matrix with determinant +1 is a rotation")
}

/// The PSM's three arm links (yaw, pitch, insertion).
pub fn psm_arm_links() -> Vec<DhLink> {
    use JointKind::{Prismatic, Revolute};
    vec![
        DhLink::new(
            cisst_alpha_rad(HALF_PI_DVRK),
            0.0,
            0.0,
            0.0,
            HALF_PI_DVRK,
            joint("outer_yaw", Revolute, -1.588, 1.588),
        ),
        DhLink::new(
            cisst_alpha_rad(-HALF_PI_DVRK),
            0.0,
            0.0,
            0.0,
            -HALF_PI_DVRK,
            joint("outer_pitch", Revolute, -0.925025, 0.925025),
        ),
        DhLink::new(
            cisst_alpha_rad(HALF_PI_DVRK),
            0.0,
            0.0,
            0.0,
            -0.4318,
            joint("outer_insertion", Prismatic, 0.0, 0.24),
        ),
    ]
}

/// The Large Needle Driver 400006's three tool links (roll, wrist pitch, wrist yaw).
pub fn lnd_tool_links() -> Vec<DhLink> {
    use JointKind::Revolute;
    vec![
        DhLink::new(
            0.0,
            0.0,
            0.0,
            0.4162,
            0.0,
            joint("outer_roll", Revolute, -4.53786, 4.53786),
        ),
        DhLink::new(
            cisst_alpha_rad(-HALF_PI_DVRK),
            0.0,
            0.0,
            0.0,
            -HALF_PI_DVRK,
            joint("outer_wrist_pitch", Revolute, -1.39626, 1.39626),
        ),
        DhLink::new(
            cisst_alpha_rad(-HALF_PI_DVRK),
            0.0091,
            0.0,
            0.0,
            -HALF_PI_DVRK,
            joint("outer_wrist_yaw", Revolute, -1.39626, 1.39626),
        ),
    ]
}

/// The Large Needle Driver's jaw: total opening angle (rad).
pub fn lnd_jaw() -> Joint {
    joint("jaw", JointKind::Revolute, -0.698132, 1.39626)
}

/// The ECM's four links (yaw, pitch, insertion, roll).
pub fn ecm_links() -> Vec<DhLink> {
    use JointKind::{Prismatic, Revolute};
    vec![
        DhLink::new(
            cisst_alpha_rad(HALF_PI_DVRK),
            0.0,
            0.0,
            0.0,
            HALF_PI_DVRK,
            joint("yaw", Revolute, -1.5708, 1.5708),
        ),
        DhLink::new(
            cisst_alpha_rad(-HALF_PI_DVRK),
            0.0,
            0.0,
            0.0,
            -HALF_PI_DVRK,
            joint("pitch", Revolute, -0.76794, 1.1344),
        ),
        DhLink::new(
            cisst_alpha_rad(HALF_PI_DVRK),
            0.0,
            0.0,
            0.0,
            -0.3822,
            joint("insertion", Prismatic, 0.0, 0.255),
        ),
        DhLink::new(
            0.0,
            0.0,
            0.0,
            0.3829,
            0.0,
            joint("roll", Revolute, -1.552, 1.552),
        ),
    ]
}

/// The endoscope mounted on the ECM.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scope {
    /// 0° scope.
    #[default]
    Straight,
    /// 30° scope looking up: straight · RotX(−30°).
    Up,
    /// 30° scope looking down: straight · RotX(+30°).
    Down,
}

impl Scope {
    /// The camera offset post-multiplied on the ECM's last link.
    pub fn camera_offset(self) -> Isometry3<f64> {
        let straight = rot_rows([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]);
        let tilt_rad = match self {
            Self::Straight => return straight,
            Self::Up => -30f64.to_radians(),
            Self::Down => 30f64.to_radians(),
        };
        straight * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), tilt_rad)
    }

    /// The name used on the command line and in TOML files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Straight => "straight",
            Self::Up => "up",
            Self::Down => "down",
        }
    }
}

impl std::str::FromStr for Scope {
    type Err = KinematicsError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "straight" | "0" => Ok(Self::Straight),
            "up" | "30up" => Ok(Self::Up),
            "down" | "30down" => Ok(Self::Down),
            other => Err(KinematicsError::invalid(
                "scope",
                format!("unknown scope {other:?}; expected straight, up or down"),
            )),
        }
    }
}

/// The ECM chain with `scope`'s camera offset as its tool tip: its tip is the camera (dVRK camera frame).
pub fn ecm(scope: Scope) -> SerialChain {
    SerialChain::new("ECM", ecm_links(), scope.camera_offset())
}
