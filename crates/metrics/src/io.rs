//! Atomic output files and natural ordering of video/frame names: the workspace's one implementation lives in
//! kinseg-io; this module keeps the metrics crate's names ([`write_atomic`] with [`MetricsError`], and
//! [`natural_cmp`]).

use std::path::Path;

use crate::error::{MetricsError, Result};

pub use kinseg_io::natural_cmp;

/// Writes `bytes` to `path` atomically ([`kinseg_io::write_atomic`]: a unique temporary file in the same
/// folder, synced, renamed over `path`, the folder synced). An interrupted run leaves either the old file or
/// none, never half of the new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    kinseg_io::write_atomic(path, bytes).map_err(MetricsError::from)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;
    use std::cmp::Ordering;

    #[test]
    fn natural_order() {
        let mut v = vec!["video10", "video2", "video1", "a", "video02", "b1c", "b1b"];
        v.sort_by(|a, b| natural_cmp(a, b));
        assert_eq!(
            v,
            ["a", "b1b", "b1c", "video1", "video02", "video2", "video10"]
        );
        assert_eq!(natural_cmp("000123", "124"), Ordering::Less);
    }

    #[test]
    fn atomic_write_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        // Readable by others as any output is (0666 less the umask; 0644 under the usual 022), not 0600.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
            assert_ne!(mode & 0o044, 0, "mode {mode:o}");
            assert_eq!(mode & 0o600, 0o600, "mode {mode:o}");
        }
        // Errors name the file.
        let missing = dir.path().join("no/such/dir/out.txt");
        let e = write_atomic(&missing, b"x").unwrap_err();
        assert!(e.to_string().contains("out.txt: cannot write"), "{e}");
    }
}
