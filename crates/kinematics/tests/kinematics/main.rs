//! kinseg-kinematics integration tests: one test binary for the crate (link time on 2 cores).

#![allow(clippy::unwrap_used)]

mod cisst_fk;
mod common;
mod csv_matrix;
mod dvrk_json;
mod dvrk_releases;
mod fk;
mod matrix;
mod no_panic;
mod readers_bag;
mod readers_csv;
mod rig;
mod rig_files;
mod urdf;
