//! Calibration files: ROS camera_info and OpenCV FileStorage YAML, OpenCV FileStorage XML, format sniffing.
#![no_main]
use kinseg_render::camera_files::camera_from_str;
use kinseg_render::StereoView;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for view in [StereoView::Left, StereoView::Right] {
        let _ = camera_from_str(text, "camera.yaml", view);
        let _ = camera_from_str(text, "camera.xml", view);
    }
    // No extension: the content picks the reader.
    let _ = camera_from_str(text, "camera", StereoView::Left);
});
