//! kinseg-io: the file helpers every kinseg crate shares, in one place.
//!
//! - [`write_atomic`] / [`write_atomic_with`]: outputs written to a unique temporary file in the target's folder,
//!   synced, renamed over the target and the folder synced, so an interrupted run never leaves a half-written
//!   file under the final name;
//! - [`read_gray`], [`read_rgb`], [`read_image`], [`write_png`]: PNG in and out, with one encoder setting;
//! - [`natural_cmp`], [`sort_natural`], [`list_png`]: one natural order of video and frame names;
//! - [`Shard`]: which items of a sorted list one job of a cluster array does.
//!
//! A leaf: it depends on no other kinseg crate. Every error is an [`IoError`] naming the file.

#![warn(missing_docs)]

pub mod atomic;
pub mod error;
pub mod natural;
pub mod png;
pub mod shard;

pub use atomic::{write_atomic, write_atomic_with};
pub use error::{IoError, Result};
pub use natural::{list_png, natural_cmp, sort_natural};
pub use png::{encode_png, read_gray, read_image, read_rgb, write_png};
pub use shard::{Shard, ShardError};
