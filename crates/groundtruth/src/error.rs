//! Errors of the ground-truth builder.

use std::path::PathBuf;

/// Everything that can go wrong building or comparing ground truth.
#[derive(Debug, thiserror::Error)]
pub enum GroundTruthError {
    /// An image's size differs from the reference's.
    #[error("{}: size {}×{} differs from {} ({}×{})", path.display(), got.0, got.1, reference.display(), expected.0, expected.1)]
    SizeMismatch {
        /// The image.
        path: PathBuf,
        /// Its size (width, height).
        got: (u32, u32),
        /// The reference size.
        expected: (u32, u32),
        /// The reference (background, or the other capture).
        reference: PathBuf,
    },
    /// A raw buffer's length does not match the image size.
    #[error("{buffer}: {got} bytes, expected {expected} for {width}×{height} pixels")]
    BufferLength {
        /// Which buffer (`frame`, `background`, `mask`).
        buffer: &'static str,
        /// Its length.
        got: usize,
        /// The length the size asks for.
        expected: usize,
        /// Image width (px).
        width: usize,
        /// Image height (px).
        height: usize,
    },
    /// A file could not be written.
    #[error("{}: cannot write", path.display())]
    Write {
        /// The path.
        path: PathBuf,
        /// The operating system's or encoder's error.
        #[source]
        source: std::io::Error,
    },
    /// A folder holds no PNG frames.
    #[error("{}: no PNG frames found", path.display())]
    Empty {
        /// The folder.
        path: PathBuf,
    },
    /// Two folders do not hold the same frame names.
    #[error("frame sets differ: {}", describe(only_a, only_b))]
    Mismatch {
        /// Frames only in the first folder (full paths).
        only_a: Vec<PathBuf>,
        /// Frames only in the second folder (full paths).
        only_b: Vec<PathBuf>,
    },
    /// Several frames failed; each is listed.
    #[error("{} of {total} frames failed:\n{}", errors.len(), errors.iter().map(|e| format!("  {e}")).collect::<Vec<_>>().join("\n"))]
    Frames {
        /// The failures, sorted by path.
        errors: Vec<GroundTruthError>,
        /// How many frames were attempted.
        total: usize,
    },
    /// A parameter is out of range.
    #[error("{name} = {value}: expected {expected}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: String,
        /// The accepted range.
        expected: &'static str,
    },
    /// A file could not be listed, read, decoded or written (the error names it).
    #[error(transparent)]
    Io(#[from] kinseg_io::IoError),
}

fn describe(only_a: &[PathBuf], only_b: &[PathBuf]) -> String {
    let list = |v: &[PathBuf]| {
        v.iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut parts = Vec::new();
    if !only_a.is_empty() {
        parts.push(format!(
            "without a counterpart in the second folder: {}",
            list(only_a)
        ));
    }
    if !only_b.is_empty() {
        parts.push(format!(
            "without a counterpart in the first folder: {}",
            list(only_b)
        ));
    }
    parts.join("; ")
}
