//! The `kinseg` binary's integration tests, one module per subcommand or concern, all in one test binary (one
//! link against candle instead of one per file). Every test runs the built binary (`CARGO_BIN_EXE_kinseg`) as a
//! child process with its own arguments and environment, so the tests share no process state and may run in
//! parallel. Run one module with `cargo test --test cli -- MODULE::`, e.g. `cargo test --test cli -- fk::`.

mod common;

mod bags;
mod battery;
mod bench;
mod calibrate;
mod compare;
mod endovis;
mod eval;
mod fk;
mod groundtruth;
mod pipeline;
mod render;
mod resume;
mod shard;
mod smoke;
mod synth;
mod train;
