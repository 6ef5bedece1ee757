//! One natural order of video and frame names, and the PNG files of a folder in that order.
//!
//! The rule: runs of ASCII digits compare by numeric value (`video2` < `video10`), of any length (the run
//! without its leading zeros is compared by length, then digit by digit: no integer overflow); every other
//! character compares by its code point. Names that are equal under this rule (`video02` and `video2`) are
//! ordered by their plain string order, so the order is total and `Equal` only for equal strings.

use std::cmp::Ordering;
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

use crate::error::{IoError, Result};

/// Natural order of two names (see the [module docs](self)).
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    // Byte-wise: UTF-8's byte order is its code points' order, and digits are single bytes.
    let (ab, bb) = (a.as_bytes(), b.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < ab.len() && j < bb.len() {
        if ab[i].is_ascii_digit() && bb[j].is_ascii_digit() {
            let si = i;
            while i < ab.len() && ab[i].is_ascii_digit() {
                i += 1;
            }
            let sj = j;
            while j < bb.len() && bb[j].is_ascii_digit() {
                j += 1;
            }
            let da = trim_zeros(&ab[si..i]);
            let db = trim_zeros(&bb[sj..j]);
            let ord = da.len().cmp(&db.len()).then_with(|| da.cmp(db));
            if ord != Ordering::Equal {
                return ord;
            }
        } else {
            let ord = ab[i].cmp(&bb[j]);
            if ord != Ordering::Equal {
                return ord;
            }
            i += 1;
            j += 1;
        }
    }
    (ab.len() - i).cmp(&(bb.len() - j)).then_with(|| a.cmp(b))
}

fn trim_zeros(d: &[u8]) -> &[u8] {
    let k = d.iter().position(|&c| c != b'0').unwrap_or(d.len());
    &d[k..]
}

/// Natural order of two names that may not be UTF-8 (paths): [`natural_cmp`] of their lossy text, ties
/// broken by the raw names.
fn natural_cmp_os(a: &OsStr, b: &OsStr) -> Ordering {
    natural_cmp(&a.to_string_lossy(), &b.to_string_lossy()).then_with(|| a.cmp(b))
}

/// Sorts names or paths (`String`, `&str`, `PathBuf`, `&Path`, …) in natural order, whole strings compared
/// (for paths in one folder that is the order of their file names). Stable.
pub fn sort_natural<T: AsRef<OsStr>>(items: &mut [T]) {
    items.sort_by(|a, b| natural_cmp_os(a.as_ref(), b.as_ref()));
}

/// The `*.png` files (extension in any case; files only, following links) directly inside `dir`, in natural
/// order of their file names.
pub fn list_png(dir: &Path) -> Result<Vec<PathBuf>> {
    let read = |source| IoError::Read {
        path: dir.to_path_buf(),
        source,
    };
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(read)? {
        let path = entry.map_err(read)?.path();
        let is_png = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"));
        if is_png && path.is_file() {
            files.push(path);
        }
    }
    files.sort_by(|a, b| {
        let name = |p: &Path| p.file_name().unwrap_or_default().to_owned();
        natural_cmp_os(&name(a), &name(b)).then_with(|| a.cmp(b))
    });
    Ok(files)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;

    #[test]
    fn digits_compare_by_value() {
        assert_eq!(natural_cmp("video2", "video10"), Ordering::Less);
        assert_eq!(natural_cmp("frame_9.png", "frame_10.png"), Ordering::Less);
        assert_eq!(natural_cmp("000123", "124"), Ordering::Less);
        assert_eq!(natural_cmp("a", "a1"), Ordering::Less);
        let mut v = vec!["video10", "video2", "video1", "a", "video02", "b1c", "b1b"];
        sort_natural(&mut v);
        assert_eq!(
            v,
            ["a", "b1b", "b1c", "video1", "video02", "video2", "video10"]
        );
    }

    #[test]
    fn equal_values_are_ordered_by_the_raw_string() {
        // Numerically equal: the plain string order decides ('0' < '2'), in both directions.
        assert_eq!(natural_cmp("video02", "video2"), Ordering::Less);
        assert_eq!(natural_cmp("video2", "video02"), Ordering::Greater);
        assert_eq!(natural_cmp("a007", "a7"), Ordering::Less);
        assert_eq!(natural_cmp("x1y02", "x01y2"), "x1y02".cmp("x01y2"));
        assert_eq!(natural_cmp("video2", "video2"), Ordering::Equal);
        // Total and consistent with Eq on a mixed set: Equal only for equal strings, antisymmetric, transitive.
        let names = [
            "v", "v0", "v00", "v1", "v01", "v001", "v10", "v010", "v1a", "v01a", "v1b", "w", "V2",
            "é1", "é01", "e1", "1", "01", "",
        ];
        for a in names {
            for b in names {
                let ab = natural_cmp(a, b);
                assert_eq!(ab, natural_cmp(b, a).reverse(), "{a} {b}");
                assert_eq!(ab == Ordering::Equal, a == b, "{a} {b}");
                for c in names {
                    if ab == Ordering::Less && natural_cmp(b, c) == Ordering::Less {
                        assert_eq!(natural_cmp(a, c), Ordering::Less, "{a} {b} {c}");
                    }
                }
            }
        }
    }

    #[test]
    fn other_characters_compare_by_code_point() {
        for (a, b) in [
            ("é", "z"),
            ("z", "é"),
            ("ä1", "ö1"),
            ("a-b", "a_b"),
            ("a.png", "a0.png"),
        ] {
            let chars = a.chars().cmp(b.chars());
            assert_eq!(natural_cmp(a, b), chars, "{a} {b}");
        }
    }

    #[test]
    fn long_digit_runs_do_not_overflow() {
        let big = "f18446744073709551616"; // u64::MAX + 1
        let bigger = "f18446744073709551617";
        assert_eq!(natural_cmp(big, bigger), Ordering::Less);
        assert_eq!(natural_cmp("f99999999999999999999", big), Ordering::Greater);
        assert_eq!(
            natural_cmp("f0000000000000000000000001", "f2"),
            Ordering::Less
        );
        let thirty = format!("f{}", "9".repeat(30));
        assert_eq!(
            natural_cmp(&thirty, &format!("f1{}", "0".repeat(30))),
            Ordering::Less
        );
    }

    #[test]
    fn paths_sort_like_their_names() {
        let mut v = vec![
            PathBuf::from("d/frame_10.png"),
            PathBuf::from("d/frame_9.png"),
            PathBuf::from("d/frame_09.png"),
        ];
        sort_natural(&mut v);
        assert_eq!(
            v,
            [
                PathBuf::from("d/frame_09.png"),
                PathBuf::from("d/frame_9.png"),
                PathBuf::from("d/frame_10.png")
            ]
        );
        let mut s = vec![String::from("b"), String::from("a10"), String::from("a9")];
        sort_natural(&mut s);
        assert_eq!(s, ["a9", "a10", "b"]);
    }

    #[test]
    fn list_png_takes_png_files_only_in_natural_order() {
        let dir = tempfile::tempdir().unwrap();
        for name in [
            "frame_10.png",
            "frame_9.PNG",
            "frame_1.png",
            "notes.txt",
            "png",
            "x.png.bak",
        ] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        std::fs::create_dir(dir.path().join("folder.png")).unwrap();
        let got: Vec<String> = list_png(dir.path())
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(got, ["frame_1.png", "frame_9.PNG", "frame_10.png"]);
        let missing = dir.path().join("missing");
        let e = list_png(&missing).unwrap_err();
        assert_eq!(e.path(), missing);
        assert!(e.to_string().contains("missing: cannot read"), "{e}");
    }
}
