//! The dVRK's own kinematics JSON (arm and tool files, with comments).
#![no_main]
use kinseg_kinematics::dvrk_json::{parse_dvrk_json, strip_json_comments};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = strip_json_comments(text);
    let _ = parse_dvrk_json(text, "fuzz.json");
});
