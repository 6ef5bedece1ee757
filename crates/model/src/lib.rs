//! kinseg-model: the `Segmenter` trait, TernausNet-11, RASNet and the dual-branch network in candle, losses,
//! training, checkpoints and torchvision weight import (SPEC §5, §7). Built under its own issue; this crate is the
//! place for it. It is the only crate that will depend on candle.
