//! Robot descriptions: URDF text through `UrdfRobot::from_urdf_str`, then, when it parses, forward kinematics of
//! every link, the dVRK joint map and arm, and the tool model of the instrument links (primitive shapes; mesh
//! paths resolve into an empty scratch folder and must fail cleanly).
#![no_main]
#[path = "common.rs"]
mod common;
use std::sync::Arc;

use kinseg_kinematics::{ArmKinematics, PsmFrames, UrdfArm, UrdfRobot};
use kinseg_render::{instrument_links, urdf_tool_model};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let Ok(robot) = UrdfRobot::from_urdf_str(&text, "fuzz.urdf", common::scratch_dir()) else {
        return;
    };
    let n = robot.actuated().len();
    // Joint values from the input's bytes, in [-4, 4].
    let q: Vec<f64> = (0..n)
        .map(|i| f64::from(data.get(i).copied().unwrap_or(0)) / 32.0 - 4.0)
        .collect();
    let mut poses = Vec::new();
    if robot.link_poses_into(&q, &mut poses).is_ok() {
        assert_eq!(poses.len(), robot.links().len());
    }
    let _ = robot.check_q(&q, false, &|i| format!("{i:?}"));
    let robot = Arc::new(robot);
    let arm = UrdfArm::dvrk_psm(Arc::clone(&robot)).ok();
    if let Some(arm) = &arm {
        let mut frames = PsmFrames::default();
        let q7 = [0.3, -0.2, 0.1, 0.5, -0.4, 0.6, 0.5];
        let _ = arm.frames_into(&q7, &mut frames);
        let _ = arm.tip(&q7[..6]);
    }
    let links = instrument_links(&robot, arm.as_ref().map(|a| &a.map));
    let _ = urdf_tool_model(&robot, &links, None, 1e-4);
});
