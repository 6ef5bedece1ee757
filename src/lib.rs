//! The experiment pipelines of `kinseg`: the paper's comparison of segmentation methods on a dataset's test
//! videos, clean and with smoke, and the kinematic-noise study. The `kinseg` binary is a thin shell over
//! this library and the workspace's crates; `examples/compare_baselines.rs` uses it directly.
//!
//! - [`experiment`]: the methods × metrics run on test videos, clean and with smoke ([`Experiment`]);
//! - [`noise`]: the kinematic-noise study ([`NoiseStudy`]) and its added base error ([`BaseError`]);
//! - [`summary`]: `summary.json` and the report over training seeds;
//! - [`reliance`]: how much the sim-mask methods rely on their masks (zeroed, shuffled: [`MaskReliance`]);
//! - [`comparison`]: `kinseg compare` as a library: settings, training, test, the noise study;
//! - [`report`]: the report files of a comparison;
//! - [`verdict`]: whether a published ordering of methods is reproduced;
//! - [`provenance`]: the build's commit, the machine, the date, the command line;
//! - [`report_md`]: the Markdown report.

#![warn(missing_docs)]

pub mod calibration;
pub mod comparison;
pub mod experiment;
#[cfg(test)]
mod git_head;
pub mod noise;
pub mod provenance;
pub mod reliance;
pub mod report;
pub mod report_md;
pub mod summary;
pub mod verdict;

pub use experiment::{
    predict_at_ground_truth, Condition, Experiment, ExperimentError, InputCache, InputSize,
    Outcome, SimSourceFn, SmokeSpec, StageProgress, ORACLE,
};
pub use noise::{
    noise_simulation, perturbed_simulation, BaseError, NoiseRow, NoiseStudy, SimsAtLevel,
};
pub use reliance::{MaskReliance, RelianceRow};

/// The README's Rust examples ("Adding a network, a metric, a kinematic source"), compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
