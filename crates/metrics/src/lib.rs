//! kinseg-metrics: confusion counts, IoU/Dice, numpy-compatible statistics, paired tests, tables and plots
//! (SPEC §6). Built under its own issue; this crate is the place for it.
