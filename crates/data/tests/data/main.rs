//! kinseg-data integration tests: one test binary for the crate.

mod preprocess;
mod smoke;
