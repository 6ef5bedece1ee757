//! Checkpoints: safetensors weights (kinseg's reader, torchvision import with its prefix handling) and the
//! JSON sidecar. The first byte picks which.
#![no_main]
#[path = "common.rs"]
mod common;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, body)) = data.split_first() else {
        return;
    };
    if pick % 2 == 0 {
        let path = common::scratch_file("weights.safetensors", body);
        let _ = kinseg_model::checkpoint::read_safetensors(&path, &candle_core_device());
        let _ = kinseg_model::import::read_torchvision(&path);
    } else {
        common::scratch_file("ckpt.json", body);
        let _ = kinseg_model::read_meta(&common::scratch_dir().join("ckpt.safetensors"));
    }
});

fn candle_core_device() -> candle_core::Device {
    candle_core::Device::Cpu
}
