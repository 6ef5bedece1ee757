//! dVRK rig files: console/system `base_frame`, suj-fixed `measured_cp`, dvrk_camera_registration results.
#![no_main]
use kinseg_kinematics::rig_files::rig_from_dvrk_json_str;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for name in [
        None,
        Some("PSM1-registration-open-cv.json"),
        Some("PSM2-registration-dVRK.json"),
    ] {
        let _ = rig_from_dvrk_json_str(text, "rig.json", name);
    }
});
