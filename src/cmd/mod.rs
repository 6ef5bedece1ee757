//! One module per subcommand.

pub mod eval;
pub mod fk;
pub mod groundtruth;
pub mod progress;
pub mod render;
pub mod smoke;
pub mod synth;
