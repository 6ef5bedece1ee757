//! Dataset manifests (`manifest.toml`), opened as `Dataset::open` opens them (every named file checked).
#![no_main]
#[path = "common.rs"]
mod common;
use kinseg_data::Dataset;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = common::scratch_file("manifest.toml", data);
    let _ = Dataset::open(&path);
});
