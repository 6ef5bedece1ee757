//! Integration tests of kinseg-render (one test binary: modules below).

#![allow(clippy::unwrap_used)]

mod analytic;
mod camera_files;
mod common;
mod files;
mod golden;
mod rig;
mod urdf;
