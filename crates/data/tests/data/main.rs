//! kinseg-data integration tests: one test binary for the crate.

#![allow(clippy::unwrap_used)]

mod manifest;
mod preprocess;
mod smoke;
mod synth;
