//! kinseg-model: the [`Segmenter`] trait, TernausNet-11, RASNet and the dual-branch network in candle, the
//! loss, training, checkpoints and torchvision weight import (SPEC §5, §7). The only crate that depends on
//! candle.
//!
//! Every network is an [`Architecture`] (name, inputs, input-size rule, memory use, constructor); the registry
//! ([`ARCHITECTURES`]) lists the built-in ones and [`ModelKind`] is a copyable handle over one. A network
//! defined outside the crate implements [`Architecture`] and becomes a [`Network`] through
//! [`Network::with_architecture`].
//!
//! With the `cuda` feature (off by default; needs the CUDA toolkit at build time) candle is built with CUDA
//! and [`Network::new`] builds on the first GPU when one is present ([`default_device`]).
//!
//! On the CPU every convolution, transposed convolution, batch norm and max-pool runs through the custom
//! candle ops of [`ops`] (im2col / col2im + `gemm`, fused bias / batch norm / residual / ReLU, deterministic,
//! with their own backward); on a GPU the same layers ([`layers::Conv`], [`layers::BatchNorm2d`]) use
//! candle's own kernels. `KINSEG_CANDLE_KERNELS=1` selects candle's kernels on the CPU too (comparisons).

#![warn(missing_docs)]

pub mod alloc;
pub mod arch;
pub mod bench;
pub mod checkpoint;
pub mod dual;
pub mod dual_vgg;
pub mod error;
pub mod import;
pub mod layers;
pub mod loss;
pub mod net;
pub mod ops;
#[cfg(test)]
mod ops_tests;
pub mod optim;
pub mod rasnet;
pub mod registry;
pub mod resnet;
pub mod segmenter;
pub mod ternausnet;
pub mod together;
pub mod train;

pub use arch::{Architecture, EncoderArch, NetModule};
pub use checkpoint::{
    load_checkpoint, load_checkpoint_as, read_meta, save_checkpoint, CheckpointMeta, RunRecord,
};
pub use dual::{DualConfig, DUAL};
pub use error::{ModelError, Result};
pub use import::{load_encoder_weights, run_encoder_files, LoadedEncoder};
pub use layers::{check_size, Width};
pub use loss::LossKind;
pub use net::{default_device, frames_to_tensor, masks_to_tensor, Network};
pub use registry::{architectures, ModelKind, ARCHITECTURES};
pub use segmenter::{ProbabilityMap, Segmenter, SimOnly};
pub use together::{can_train_together, thread_shares, train_together, JobOutcome, TrainJob};
pub use train::{
    available_memory_bytes, check_memory, estimate_training_bytes, load_split,
    load_split_with_variants, memory_for_training_bytes, train, train_with, validate, EncoderInit,
    Sample, TrainConfig, TrainEvent, TrainSummary,
};
