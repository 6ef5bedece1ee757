//! The experiment pipelines of `kinseg`: the paper's comparison of segmentation methods on a dataset's test
//! videos, clean and with smoke, and the kinematic-noise study. The `kinseg` binary is a thin shell over
//! this library and the workspace's crates; `examples/compare_baselines.rs` uses it directly.

pub mod experiment;
pub mod noise;

pub use experiment::{
    predict_at_ground_truth, Condition, Experiment, ExperimentError, InputSize, Method, Outcome,
    SimSource, SmokeSpec,
};
pub use noise::{perturbed_simulation, NoiseRow, NoiseStudy};
