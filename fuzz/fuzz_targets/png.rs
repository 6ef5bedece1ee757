//! PNG inputs through the loaders that read frames, masks and backgrounds (kinseg-data, kinseg-io).
#![no_main]
#[path = "common.rs"]
mod common;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = common::scratch_file("image.png", data);
    let _ = kinseg_data::read_rgb(&path);
    let _ = kinseg_data::read_gray(&path);
    let _ = kinseg_io::read_rgb(&path);
    let _ = kinseg_io::read_gray(&path);
    let _ = kinseg_io::read_image(&path);
});
