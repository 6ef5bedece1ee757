//! ROS1 bags (through the file reader, as `kinseg render --bag` reads them) and JointState messages.
#![no_main]
#[path = "common.rs"]
mod common;
use kinseg_kinematics::readers::bag::{decode_joint_state, read_bag, BagOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = decode_joint_state(data, "fuzz");
    let path = common::scratch_file("fuzz.bag", data);
    let _ = read_bag(&path, &BagOptions::default());
    let _ = read_bag(
        &path,
        &BagOptions {
            arms: vec!["PSM1".into()],
            period_s: Some(0.01),
            use_record_time: true,
        },
    );
});
