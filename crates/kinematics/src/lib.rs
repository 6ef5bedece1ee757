//! kinseg-kinematics: dVRK forward kinematics from the published modified-DH tables, arm placement (rig) and
//! readers of recorded joint values.
//!
//! ```
//! use kinseg_kinematics::Psm;
//! let psm = Psm::large_needle_driver();
//! let tip = psm.tip(&[0.0, 0.0, 0.12, 0.0, 0.0, 0.0]).unwrap();
//! assert!((tip.translation.z - -0.1135).abs() < 1e-5);
//! ```
//!
//! Robot descriptions in URDF ([`urdf::UrdfRobot`], parsed with `urdf-rs`) drive the same pipeline through
//! [`urdf_arm::UrdfArm`]: both it and the DH chain [`Psm`] implement [`ArmKinematics`].
//!
//! Units: radians and metres everywhere. Poses: [`nalgebra::Isometry3<f64>`].

#![warn(missing_docs)]

pub mod adjust;
pub mod arm;
pub mod dh;
pub mod dvrk_json;
pub mod error;
pub mod guard;
pub mod presets;
pub mod psm;
pub mod readers;
pub mod rig;
pub mod rig_files;
pub mod source;
pub mod urdf;
pub mod urdf_arm;

pub use adjust::{adjust_rig, RigAdjustment};
pub use arm::ArmKinematics;
pub use dh::{DhLink, Joint, JointKind, SerialChain};
pub use error::{KinematicsError, Result};
pub use presets::{ecm, Scope};
pub use psm::{Psm, PsmFrames};
pub use rig::{dvrk_camera_to_opencv, Mount, MountFrame, Rig};
pub use source::{ArmKind, JointTrajectory, KinematicSource, Recording, ValueOrigin};
pub use urdf::{UrdfGeometry, UrdfJoint, UrdfJointKind, UrdfLink, UrdfRobot, UrdfVisual};
pub use urdf_arm::{DvrkJointMap, UrdfArm, DVRK_PSM_JOINTS};
