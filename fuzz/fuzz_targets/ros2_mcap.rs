//! MCAP files (ROS 2 bags, storage `mcap`) through the recording reader: topics, joint states resampled and raw,
//! camera messages.
#![no_main]
#[path = "common.rs"]
mod common;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    common::read_recording_every_way(&common::scratch_file("fuzz.mcap", data));
});
