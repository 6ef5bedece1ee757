//! kinseg-data integration tests: one test binary for the crate.

#![allow(clippy::unwrap_used)]

mod endovis;
mod ingest;
mod manifest;
mod no_panic;
mod preprocess;
mod sim_masks;
mod smoke;
mod synth;
