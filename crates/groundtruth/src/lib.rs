//! kinseg-groundtruth: green-screen background subtraction (L1 norm over RGB, threshold) and the agreement study
//! of repeated captures (SPEC §4). Built under its own issue; this crate is the place for it.
