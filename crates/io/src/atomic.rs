//! Atomic output files: a file that exists under its final name is complete.
//!
//! The bytes go to a temporary file in the target's own folder, named `.kinseg-{file name}.{pid}.{counter}.tmp`
//! and created exclusively (`create_new`, the next counter on a collision), so that two threads or two
//! processes writing the same target never share a temporary file. The file is synced, renamed over the target (an atomic
//! replacement on one file system), and the folder is synced so that the rename itself survives a crash.
//!
//! The file is created like any other output: mode `0o666` less the umask on unix (as `File::create` does), not
//! the private `0o600` of a temporary-file library. On an error before the rename the temporary file is removed
//! and the target is left as it was.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, ErrorKind, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{IoError, Result};

/// Process-wide counter of temporary names.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The temporary name keeps at most this many characters of the target's name, so that it stays within the
/// file systems' 255-byte limit on names.
const NAME_CHARS: usize = 96;

/// Writes `bytes` to `path` atomically (see the [module docs](self)).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Writes whatever `write` writes to `path` atomically (see the [module docs](self)). The writer is buffered;
/// an error it returns fails the whole write and leaves the target untouched.
pub fn write_atomic_with<F>(path: &Path, write: F) -> Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let fail = |source| IoError::Write {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let name = path.file_name().ok_or_else(|| {
        fail(std::io::Error::new(
            ErrorKind::InvalidInput,
            "the path has no file name",
        ))
    })?;
    let name: String = name.to_string_lossy().chars().take(NAME_CHARS).collect();
    let (tmp, file) = create_temporary(dir, &name).map_err(fail)?;
    let written = fill(&file, write).and_then(|()| {
        drop(file);
        std::fs::rename(&tmp, path)
    });
    if let Err(e) = written {
        // Best effort: the temporary file may already be gone; the error reported is the write's.
        let _ = std::fs::remove_file(&tmp);
        return Err(fail(e));
    }
    sync_dir(dir).map_err(fail)
}

/// Creates `.kinseg-{name}.{pid}.{counter}.tmp` in `dir`, exclusively, taking the next counter on a collision.
fn create_temporary(dir: &Path, name: &str) -> std::io::Result<(PathBuf, File)> {
    let pid = std::process::id();
    loop {
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".kinseg-{name}.{pid}.{n}.tmp"));
        match OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(file) => return Ok((tmp, file)),
            Err(e) if e.kind() == ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
}

/// Runs `write` on a buffered writer over `file`, flushes and syncs it.
fn fill<F>(file: &File, write: F) -> std::io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> std::io::Result<()>,
{
    let mut buffered = BufWriter::new(file);
    write(&mut buffered)?;
    buffered.flush()?;
    drop(buffered);
    file.sync_all()
}

/// Syncs a folder so that a rename in it is durable. Platforms and file systems that cannot sync a folder
/// (`EINVAL`, `ENOTSUP`) are not an error; on other platforms there is nothing to do.
fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        match File::open(dir).and_then(|d| d.sync_all()) {
            Err(e) if matches!(e.kind(), ErrorKind::InvalidInput | ErrorKind::Unsupported) => {
                Ok(())
            }
            other => other,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;

    /// The entries of `dir`, as a set of names: what a write left there.
    fn names(dir: &Path) -> std::collections::BTreeSet<String> {
        let entries = std::fs::read_dir(dir).unwrap();
        entries
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect()
    }

    fn set(names: &[&str]) -> std::collections::BTreeSet<String> {
        names.iter().map(|n| n.to_string()).collect()
    }

    #[test]
    fn replaces_the_target_and_leaves_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        write_atomic_with(&p, |w| {
            w.write_all(b"th")?;
            w.write_all(b"ree")
        })
        .unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"three");
        assert_eq!(names(dir.path()), set(&["out.txt"]));
    }

    #[cfg(unix)]
    #[test]
    fn mode_is_that_of_a_plain_file_create() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain");
        File::create(&plain).unwrap();
        let atomic = dir.path().join("atomic");
        write_atomic(&atomic, b"x").unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&atomic), mode(&plain));
        // A temporary-file library's private mode would lose the group/other bits the umask allows.
        assert_eq!(mode(&atomic) & 0o600, 0o600, "mode {:o}", mode(&atomic));
    }

    #[test]
    fn a_failing_writer_leaves_the_target_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("keep.txt");
        std::fs::write(&p, b"old").unwrap();
        let e = write_atomic_with(&p, |w| {
            w.write_all(b"half")?;
            Err(std::io::Error::other("encoder gave up"))
        })
        .unwrap_err();
        assert_eq!(e.path(), p);
        assert!(e.to_string().contains("keep.txt: cannot write"), "{e}");
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(names(dir.path()), set(&["keep.txt"]));
    }

    #[test]
    fn a_missing_folder_names_the_target() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("nope").join("out.png");
        let e = write_atomic(&p, b"x").unwrap_err();
        assert_eq!(e.path(), p);
        match e {
            IoError::Write { source, .. } => assert_eq!(source.kind(), ErrorKind::NotFound),
            other => panic!("{other:?}"),
        }
        assert_eq!(names(dir.path()), set(&[]));
    }

    #[test]
    fn a_taken_temporary_name_is_skipped() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        // Occupy the next few temporary names this process would try.
        let next = COUNTER.load(Ordering::Relaxed);
        let pid = std::process::id();
        let squatters: Vec<PathBuf> = (next..next + 3)
            .map(|n| dir.path().join(format!(".kinseg-out.txt.{pid}.{n}.tmp")))
            .collect();
        for s in &squatters {
            std::fs::write(s, b"someone else's").unwrap();
        }
        write_atomic(&p, b"mine").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"mine");
        for s in &squatters {
            assert_eq!(std::fs::read(s).unwrap(), b"someone else's");
        }
    }

    #[test]
    fn concurrent_writers_of_one_target_never_mix() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("shared.bin");
        std::thread::scope(|s| {
            for t in 0u8..8 {
                let p = &p;
                s.spawn(move || {
                    for _ in 0..20 {
                        write_atomic(p, &[t; 4096]).unwrap();
                    }
                });
            }
        });
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(bytes.len(), 4096);
        assert!(bytes.iter().all(|&b| b == bytes[0]));
        assert_eq!(names(dir.path()), set(&["shared.bin"]));
    }

    #[test]
    fn a_path_without_a_file_name_is_an_error() {
        let e = write_atomic(Path::new("/"), b"x").unwrap_err();
        assert!(matches!(e, IoError::Write { .. }), "{e:?}");
    }
}
