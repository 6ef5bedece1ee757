//! The one error type of the crate: every variant names the file and holds the cause.

use std::path::PathBuf;

/// A file operation that failed, with the file it was about.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// A file or folder could not be read.
    #[error("{}: cannot read", path.display())]
    Read {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written (or its folder synced).
    #[error("{}: cannot write", path.display())]
    Write {
        /// The target file (not the temporary one).
        path: PathBuf,
        /// The operating system's error, or the writer's own.
        #[source]
        source: std::io::Error,
    },
    /// A file's bytes are not a decodable image.
    #[error("{}: not a readable PNG image: {message}", path.display())]
    Decode {
        /// The file.
        path: PathBuf,
        /// The decoder's message (kept as text: a decoder's I/O error on truncated data is about the content,
        /// not about the file system).
        message: String,
    },
    /// An image could not be encoded as PNG.
    #[error("{}: cannot encode PNG: {message}", path.display())]
    Encode {
        /// The target file.
        path: PathBuf,
        /// The encoder's message.
        message: String,
    },
}

impl IoError {
    /// The file the error is about.
    pub fn path(&self) -> &std::path::Path {
        match self {
            Self::Read { path, .. }
            | Self::Write { path, .. }
            | Self::Decode { path, .. }
            | Self::Encode { path, .. } => path,
        }
    }
}

/// `Result` with [`IoError`].
pub type Result<T, E = IoError> = std::result::Result<T, E>;
