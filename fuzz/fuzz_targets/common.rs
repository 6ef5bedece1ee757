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
