//! The synthetic dVRK dataset: everything the paper's method needs, without the real recordings.
//!
//! Per video (all draws seeded by the run seed and the video's index):
//! - **Motion**: smooth random motions of PSM1 and PSM2 (sums of three slow sinusoids per joint, clamped to the
//!   joint limits) around the in-view joint ranges of SPEC §2, so the tools stay mostly in view, sometimes
//!   overlap and sometimes leave the image. Frames every 150 ms, as the paper sampled.
//! - **True and recorded kinematics**: the frames are rendered at the TRUE pose, with each PSM base displaced
//!   from the nominal rig by a per-video hand-eye/base error ([`KinematicError`]). The kinematics files hold
//!   the RECORDED values: the true joint values plus a per-video joint-zero bias and per-frame encoder noise.
//!   `rig.toml` is the nominal rig, so simulated masks drawn from the files are informative but misaligned,
//!   as in real data.
//! - **The truth, for evaluation only**: `rig_true.toml` holds the true rig with, per PSM, `joint_offsets` =
//!   −bias (recorded + offsets = true, up to encoder noise and clamping). It is not in the manifest; methods must
//!   never read it. Evaluations find it with [`crate::truth::read_true_rig`] to score a calibration.
//! - **Frames**: procedural tissue in five palettes (the paper's chicken breast and back, lamb and pork loin,
//!   beef sirloin), with fibres, varied global illumination, vignetting and moving specular highlights, and
//!   shaded metallic tools. Test videos add blood on tools and tissue and kidney-like shapes never seen in
//!   training. So that the image alone is less sufficient, training and validation videos vary what the test
//!   videos keep fixed: per video a tool tint (metal from cool blue-grey to warm bronze-grey, lightness ×0.65–1.1,
//!   shaft ×0.8–1.6, never red) and gloss (highlight peak 110–260 levels, Phong exponent 8–60; test videos: untinted,
//!   230 and 30); and in about a quarter of their frames a blob of the video's tissue in front of part of a tool.
//!   The blob hides the tool in the camera frame only: the green-screen pass has no tissue (the paper replaces
//!   the tissue by the screen), so the ground truth keeps the covered pixels, as the simulated mask, drawn from
//!   the kinematics, does. These draws come from streams of their own: every other draw, every ground truth and
//!   simulated mask, and every file of a test video, is what it was without them.
//! - **Ground truth, the paper's way**: the same motion rendered over a green screen, and one tool-free green
//!   capture; [`kinseg_groundtruth`] turns them into masks.
//! - **Simulated masks**: rendered from the recorded values with the video's own `rig.toml` and
//!   `camera.toml`, exactly as `kinseg render` does with the same files.
//!
//! The layout is [`crate::manifest`]'s, plus per video `rig_true.toml` (above) and `meta.csv` (per frame: tools
//! overlapping, a tool cut by the image border, tool pixels). Every file is written atomically and
//! `manifest.toml` last: a folder without one is an interrupted run.

// The per-video draws (plan), the colours (texture), one frame with its ground truth and simulated mask (frame),
// the files written (layout).
mod frame;
mod layout;
mod plan;
#[cfg(test)]
mod tests;
mod texture;

pub use layout::{generate, SynthJob, VideoSummary};
pub(crate) use layout::{matrix_text, mkdir, write_text_atomic};
pub use plan::{split_counts, KinematicError, SynthConfig, SynthRobot, SYNTH_STAMP};
