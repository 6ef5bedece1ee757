//! The one error type of the render crate. Every variant names the file, field or buffer at fault, the value
//! found and what was expected.

use std::path::PathBuf;

use kinseg_kinematics::KinematicsError;

/// Errors of cameras, tool models, scenes and renderers.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("{}: cannot write: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A TOML file (camera, tool description) is malformed.
    #[error("{location}: {message}")]
    Parse {
        /// `file:line:column` or `file`.
        location: String,
        /// What is wrong.
        message: String,
    },
    /// A camera parameter is out of range.
    #[error("{source_name}: camera field `{field}` = {value}: {expected}")]
    Camera {
        /// The file (or `"camera"` for a camera built in code).
        source_name: String,
        /// The field (`fx`, `width`, `distortion.k1`, …).
        field: &'static str,
        /// The value found, as written.
        value: String,
        /// What the field must be.
        expected: &'static str,
    },
    /// A mesh file does not parse or holds no triangles.
    #[error("{}: cannot load mesh: {message}", path.display())]
    Mesh {
        /// The mesh file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A tool model or one of its parts is invalid.
    #[error("{location}: {message}")]
    Tool {
        /// The tool file and part, or the procedural model.
        location: String,
        /// What is wrong.
        message: String,
    },
    /// A tool part is attached to a frame the scene does not provide.
    #[error(
        "tool {tool}: part {part:?} is attached to {frame}, but the scene gives only {available}"
    )]
    MissingFrame {
        /// Index of the tool in the scene.
        tool: usize,
        /// The part's name.
        part: String,
        /// The frame it needs.
        frame: String,
        /// What the scene has.
        available: String,
    },
    /// A caller-owned buffer has the wrong size for the camera.
    #[error(
        "{buffer} buffer holds {got} values, the camera needs {expected} ({width_px}×{height_px})"
    )]
    BufferSize {
        /// `mask`, `labels` or `depth`.
        buffer: &'static str,
        /// Length required.
        expected: usize,
        /// Length given.
        got: usize,
        /// Camera width.
        width_px: u32,
        /// Camera height.
        height_px: u32,
    },
    /// A render option is out of range.
    #[error("render option `{option}` = {value}: {expected}")]
    Option {
        /// The option.
        option: &'static str,
        /// The value found.
        value: String,
        /// What it must be.
        expected: &'static str,
    },
    /// Kinematics failed (a rig without the arm, a bad joint vector, …).
    #[error(transparent)]
    Kinematics(#[from] KinematicsError),
}

impl RenderError {
    pub(crate) fn parse(location: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Parse {
            location: location.into(),
            message: message.into(),
        }
    }

    pub(crate) fn tool(location: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Tool {
            location: location.into(),
            message: message.into(),
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result alias of this crate.
pub type Result<T, E = RenderError> = std::result::Result<T, E>;

/// `file:line:column` of a TOML error's span, else the file alone.
pub(crate) fn toml_error(text: &str, source: &str, err: &toml::de::Error) -> RenderError {
    let location = match err.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
            format!("{source}:{line}:{col}")
        }
        None => source.to_string(),
    };
    RenderError::parse(location, err.message().to_string())
}
