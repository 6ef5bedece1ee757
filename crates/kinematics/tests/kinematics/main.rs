//! kinseg-kinematics integration tests: one test binary for the crate (link time on 2 cores).

#![allow(clippy::unwrap_used)]

mod common;
mod dvrk_json;
mod fk;
mod matrix;
mod no_panic;
mod readers_bag;
mod readers_csv;
mod rig;
mod urdf;
