//! ROS 2 sqlite3 files (`.db3`, written to a scratch file) through the recording reader: topics, joint states
//! resampled and raw, camera messages.
#![no_main]
#[path = "common.rs"]
mod common;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    common::read_recording_every_way(&common::scratch_file("fuzz.db3", data));
});
