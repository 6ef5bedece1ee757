//! kinseg-calibrate: correcting the kinematics from the image. Per video and PSM, the correction of the base pose
//! (and optionally of the first joints' zero offsets) whose rendered tool silhouettes agree best with target masks
//! (ground truth, a green-screen take, or a network's probability maps), found by search with the CPU rasteriser
//! in the loop; the result is a [`kinseg_kinematics::RigAdjustment`] that every stage rendering from a rig applies.
//!
//! - [`Calibrator`]: the fit over the pipeline's traits (any [`kinseg_kinematics::KinematicSource`], any
//!   [`kinseg_render::MaskRenderer`], a [`Target`]);
//! - [`Correction`]: the result as a rig decorator; [`VideoCorrections`] one per video;
//! - [`VideoCalibrator`]: a dataset video end to end (kinematics, rig and camera from a
//!   [`kinseg_data::RenderedSimulation`], agreement before and after at full resolution), and
//!   [`write_video_calibration`] for `CAL/<video>/rig.toml`.
//!
//! ```no_run
//! use kinseg_calibrate::{TargetSource, VideoCalibrator};
//! use kinseg_data::{Dataset, RenderedSimulation};
//! let ds = Dataset::open(std::path::Path::new("synthetic")).unwrap();
//! let video = &ds.videos[0];
//! let (targets, region) = TargetSource::GroundTruth.load(video).unwrap();
//! let cal = VideoCalibrator::default()
//!     .calibrate(&RenderedSimulation::new(), video, &targets, region)
//!     .unwrap();
//! println!("median IoU {:.3} → {:.3}", cal.before.median, cal.after.median);
//! ```

#![warn(missing_docs)]

pub mod calibrator;
pub mod correction;
pub mod error;
pub mod optimise;
pub mod target;
pub mod truth;
pub mod video;

pub use calibrator::{
    median, median_iou, Calibration, CalibrationOptions, Calibrator, Dof, WorkerRenderer,
    PRIOR_WEIGHT, PRIOR_WEIGHT_GROUND_TRUTH,
};
pub use correction::{ArmCorrection, Correction, VideoCorrections};
pub use error::{CalibrationError, Result};
pub use target::{PixelRect, Region, Target};
pub use truth::{equivalent_true_base, pose_difference, truth_error, TruthError};
pub use video::{
    agreement, prediction_file, prediction_region, write_video_calibration, Agreement,
    TargetSource, VideoCalibration, VideoCalibrator,
};
