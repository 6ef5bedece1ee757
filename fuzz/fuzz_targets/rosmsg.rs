//! The hand-written message decoders: the first byte chooses the message type and wire format (0 CDR
//! JointState, 1 CDR Image, 2 CDR CompressedImage, 3 ROS1 JointState, 4 ROS1 Image, 5 ROS1 CompressedImage; the
//! seeds in seeds/rosmsg/ are written by crates/kinematics/tests/fixtures/bags/make_bags.py), the rest is the
//! message.
#![no_main]
use kinseg_kinematics::readers::rosmsg::{
    decode_compressed_image, decode_image, decode_joint_state_as, Encoding,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&which, msg)) = data.split_first() else {
        return;
    };
    let enc = if which % 6 < 3 {
        Encoding::Cdr
    } else {
        Encoding::Ros1
    };
    match which % 3 {
        0 => {
            let _ = decode_joint_state_as(enc, msg, "fuzz");
        }
        1 => {
            let _ = decode_image(enc, msg, "fuzz");
        }
        _ => {
            let _ = decode_compressed_image(enc, msg, "fuzz");
        }
    }
});
