//! Shared by the fuzz targets: a per-process scratch folder for parsers that read files.

use std::path::PathBuf;

#[allow(dead_code)]
/// Writes `bytes` to `name` inside a scratch folder owned by this process (in /dev/shm when present) and
/// returns its path.
pub fn scratch_file(name: &str, bytes: &[u8]) -> PathBuf {
    let dir = scratch_dir();
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write scratch file");
    p
}

/// The scratch folder (created once per process).
pub fn scratch_dir() -> PathBuf {
    let root = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let dir = root.join(format!("kinseg-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("create scratch folder");
    dir
}

#[allow(dead_code)]
/// Every way the CLI reads a recording, on `path` (any container): its topics, every arm resampled (on the first
/// arm's times, and on a 10 ms grid by record time), one arm's raw messages, and the camera messages.
pub fn read_recording_every_way(path: &std::path::Path) {
    use kinseg_kinematics::readers::bag::{
        bag_topics, read_arm_messages, read_image_messages, read_recording, BagOptions,
    };
    let _ = bag_topics(path);
    let _ = read_recording(path, &BagOptions::default());
    let _ = read_recording(
        path,
        &BagOptions {
            arms: vec!["PSM1".into()],
            period_s: Some(0.01),
            use_record_time: true,
        },
    );
    let _ = read_arm_messages(path, kinseg_kinematics::ArmKind::Psm, Some("PSM1"), false);
    let _ = read_image_messages(path, None, false, &mut |_| Ok(()));
    let _ = read_image_messages(path, Some("/camera/left/image_raw"), true, &mut |_| Ok(()));
}
