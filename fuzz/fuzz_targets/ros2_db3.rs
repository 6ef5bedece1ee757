//! ROS 2 sqlite3 files (`.db3`, written to a scratch file) through the recording reader: topics, joint states resampled and raw,
//! camera messages.
#![no_main]
#[path = "common.rs"]
mod common;
use kinseg_kinematics::readers::bag::{
    bag_topics, read_arm_messages, read_image_messages, read_recording, BagOptions,
};
use kinseg_kinematics::ArmKind;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = common::scratch_file("fuzz.db3", data);
    let _ = bag_topics(&path);
    let _ = read_recording(&path, &BagOptions::default());
    let _ = read_recording(
        &path,
        &BagOptions {
            arms: vec!["PSM1".into()],
            period_s: Some(0.01),
            use_record_time: true,
        },
    );
    let _ = read_arm_messages(&path, ArmKind::Psm, Some("PSM1"), false);
    let _ = read_image_messages(&path, None, false, &mut |_| Ok(()));
    let _ = read_image_messages(&path, Some("/camera/left/image_raw"), true, &mut |_| Ok(()));
});
