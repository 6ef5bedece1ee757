//! The commit a git checkout is at, read from its files (no `git` program): `HEAD`, then the loose ref file
//! it names or the `packed-refs` table. Shared by the build script (which passes the commit to the crate as
//! `KINSEG_GIT_COMMIT`) and the crate's tests; std only, so the build script needs no dependency.

use std::path::{Path, PathBuf};

/// The git folder of a checkout at `root`: `root/.git` when it is a folder; the folder a `.git` file points
/// to (`gitdir: …`, worktrees and submodules) otherwise; `None` outside a git checkout.
pub fn git_dir(root: &Path) -> Option<PathBuf> {
    let dot_git = root.join(".git");
    if dot_git.is_dir() {
        return Some(dot_git);
    }
    let text = std::fs::read_to_string(&dot_git).ok()?;
    let target = text.trim().strip_prefix("gitdir:")?.trim();
    let path = Path::new(target);
    let dir = if path.is_absolute() {
        path.to_path_buf()
    } else {
        root.join(path)
    };
    dir.is_dir().then_some(dir)
}

/// The folder holding the refs of `git_dir`: the one named by its `commondir` file (a linked worktree), or
/// `git_dir` itself.
pub fn common_dir(git_dir: &Path) -> PathBuf {
    match std::fs::read_to_string(git_dir.join("commondir")) {
        Ok(text) => {
            let path = Path::new(text.trim());
            if path.is_absolute() {
                path.to_path_buf()
            } else {
                git_dir.join(path)
            }
        }
        Err(_) => git_dir.to_path_buf(),
    }
}

/// What `HEAD` says: a commit (detached) or the ref it points to.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Head {
    /// A detached `HEAD`: the commit's 40 (or 64) hex digits.
    Detached(String),
    /// `ref: refs/heads/…`: the ref's name.
    Symbolic(String),
}

/// Parses the text of a `HEAD` file; `None` when it is neither `ref: NAME` nor a hex object id.
pub fn parse_head(text: &str) -> Option<Head> {
    let line = text.lines().next()?.trim();
    if let Some(name) = line.strip_prefix("ref:") {
        let name = name.trim();
        return (!name.is_empty()).then(|| Head::Symbolic(name.to_string()));
    }
    is_object_id(line).then(|| Head::Detached(line.to_ascii_lowercase()))
}

/// Whether `text` is a SHA-1 (40) or SHA-256 (64) object id in hex.
pub fn is_object_id(text: &str) -> bool {
    (text.len() == 40 || text.len() == 64) && text.bytes().all(|b| b.is_ascii_hexdigit())
}

/// The object id `name` (e.g. `refs/heads/main`) has in the text of a `packed-refs` file: lines
/// `<id> <name>`, comments (`#`) and peeled tags (`^<id>`) skipped.
pub fn packed_ref(text: &str, name: &str) -> Option<String> {
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with('^'))
        .filter_map(|l| l.split_once(' '))
        .find(|(_, n)| n.trim() == name)
        .map(|(id, _)| id.trim())
        .filter(|id| is_object_id(id))
        .map(str::to_ascii_lowercase)
}

/// The files a commit read from `git_dir` depends on, for `cargo:rerun-if-changed`: `HEAD`, the loose ref
/// file it names (or the folder it would be created in), `packed-refs` when present.
pub fn watched_files(git_dir: &Path) -> Vec<PathBuf> {
    let mut files = vec![git_dir.join("HEAD")];
    let common = common_dir(git_dir);
    if let Some(Head::Symbolic(name)) = std::fs::read_to_string(git_dir.join("HEAD"))
        .ok()
        .as_deref()
        .and_then(parse_head)
    {
        let loose = common.join(&name);
        if loose.is_file() {
            files.push(loose);
        } else if let Some(parent) = loose.parent().filter(|p| p.is_dir()) {
            files.push(parent.to_path_buf());
        }
    }
    let packed = common.join("packed-refs");
    if packed.is_file() {
        files.push(packed);
    }
    files
}

/// The commit `HEAD` of `git_dir` is at: a detached id, or the id of the ref it names (loose file first,
/// then `packed-refs`); `None` when it cannot be read (no commit yet, unreadable files).
pub fn head_commit(git_dir: &Path) -> Option<String> {
    let head = parse_head(&std::fs::read_to_string(git_dir.join("HEAD")).ok()?)?;
    let name = match head {
        Head::Detached(id) => return Some(id),
        Head::Symbolic(name) => name,
    };
    let common = common_dir(git_dir);
    if let Ok(text) = std::fs::read_to_string(common.join(&name)) {
        let id = text.trim();
        if is_object_id(id) {
            return Some(id.to_ascii_lowercase());
        }
    }
    packed_ref(
        &std::fs::read_to_string(common.join("packed-refs")).ok()?,
        &name,
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    const A: &str = "3f24295c0ffee0123456789abcdef0123456789a";
    const B: &str = "9591357aaaabbbbccccddddeeeeffff000011112";

    #[test]
    fn head_is_a_ref_or_a_detached_commit() {
        assert_eq!(
            parse_head("ref: refs/heads/main\n"),
            Some(Head::Symbolic("refs/heads/main".into()))
        );
        assert_eq!(
            parse_head(&format!("{}\n", A.to_uppercase())),
            Some(Head::Detached(A.into()))
        );
        assert_eq!(parse_head("not a head"), None);
        assert_eq!(parse_head("ref: "), None);
        assert_eq!(parse_head(&A[..39]), None);
    }

    #[test]
    fn packed_refs_skip_comments_and_peeled_tags() {
        let text = format!(
            "# pack-refs with: peeled fully-peeled sorted \n{B} refs/heads/dev\n{A} refs/heads/main\n^{B}\n"
        );
        assert_eq!(packed_ref(&text, "refs/heads/main").as_deref(), Some(A));
        assert_eq!(packed_ref(&text, "refs/heads/dev").as_deref(), Some(B));
        assert_eq!(packed_ref(&text, "refs/heads/none"), None);
    }

    #[test]
    fn the_commit_comes_from_the_loose_ref_then_packed_refs() {
        let tmp = tempfile::tempdir().unwrap();
        let root = tmp.path();
        assert_eq!(git_dir(root), None);
        let git = root.join(".git");
        std::fs::create_dir_all(git.join("refs/heads")).unwrap();
        assert_eq!(git_dir(root).as_deref(), Some(git.as_path()));
        std::fs::write(git.join("HEAD"), "ref: refs/heads/main\n").unwrap();
        // A branch without a commit yet.
        assert_eq!(head_commit(&git), None);
        assert_eq!(
            watched_files(&git),
            vec![git.join("HEAD"), git.join("refs/heads")]
        );
        // Only in packed-refs (after `git pack-refs`).
        std::fs::write(git.join("packed-refs"), format!("{B} refs/heads/main\n")).unwrap();
        assert_eq!(head_commit(&git).as_deref(), Some(B));
        // A loose ref wins over the packed one.
        std::fs::write(git.join("refs/heads/main"), format!("{A}\n")).unwrap();
        assert_eq!(head_commit(&git).as_deref(), Some(A));
        assert_eq!(
            watched_files(&git),
            vec![
                git.join("HEAD"),
                git.join("refs/heads/main"),
                git.join("packed-refs")
            ]
        );
        // Detached.
        std::fs::write(git.join("HEAD"), format!("{B}\n")).unwrap();
        assert_eq!(head_commit(&git).as_deref(), Some(B));
    }

    #[test]
    fn a_dot_git_file_points_to_a_worktree_with_a_common_dir() {
        let tmp = tempfile::tempdir().unwrap();
        let main = tmp.path().join("main/.git");
        let wt = main.join("worktrees/feature");
        std::fs::create_dir_all(&wt).unwrap();
        std::fs::create_dir_all(main.join("refs/heads")).unwrap();
        std::fs::write(wt.join("commondir"), "../..\n").unwrap();
        std::fs::write(wt.join("HEAD"), "ref: refs/heads/feature\n").unwrap();
        std::fs::write(main.join("refs/heads/feature"), format!("{A}\n")).unwrap();
        let checkout = tmp.path().join("feature");
        std::fs::create_dir_all(&checkout).unwrap();
        std::fs::write(checkout.join(".git"), format!("gitdir: {}\n", wt.display())).unwrap();
        let dir = git_dir(&checkout).unwrap();
        assert_eq!(dir, wt);
        assert_eq!(head_commit(&dir).as_deref(), Some(A));
    }
}
