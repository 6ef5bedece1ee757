//! The paper's joint matrices (text, whitespace/comma separated), every arm kind and layout.
#![no_main]
use kinseg_kinematics::readers::matrix::{parse_matrix, Layout};
use kinseg_kinematics::ArmKind;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for kind in [ArmKind::Psm, ArmKind::Ecm] {
        for layout in [None, Some(Layout::JointsByRows), Some(Layout::JointsByColumns)] {
            let _ = parse_matrix(text, "fuzz.txt", kind, layout);
        }
    }
});
