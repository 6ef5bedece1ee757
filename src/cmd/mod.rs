//! One module per subcommand.

pub mod bench;
pub mod calibrate;
pub mod compare;
pub mod dataset_args;
pub mod encoder;
pub mod eval;
pub mod fk;
pub mod groundtruth;
pub mod ingest;
pub mod jitter_args;
pub mod predict;
pub mod progress;
pub mod render;
pub mod scene_args;
pub mod shard;
pub mod smoke;
pub mod synth;
pub mod train;
pub mod urdf_args;
