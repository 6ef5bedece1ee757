//! dVRK CSV exports of `measured_js` topics.
#![no_main]
use kinseg_kinematics::readers::csv::parse_csv;
use kinseg_kinematics::ArmKind;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for kind in [ArmKind::Psm, ArmKind::Ecm] {
        let _ = parse_csv(text, "fuzz.csv", kind);
    }
});
