//! kinseg-data: dataset layouts and manifests, preprocessing (crop, resize to 256×320), fBm smoke and the
//! synthetic dVRK dataset generator (SPEC §4).

pub mod error;
pub mod manifest;
pub mod preprocess;
pub mod smoke;
pub mod synth;

pub use error::DataError;
pub use manifest::{
    load_ground_truth, natural_cmp, open_endovis2017, read_gray, read_rgb, Dataset, FrameRecord,
    KinematicsFiles, Manifest, Split, Video, VideoEntry,
};
pub use preprocess::{Crop, Preprocess, DVRK_SD_CROP, ENDOVIS_CROP};
pub use smoke::{
    add_smoke, blend_smoke, cubic_upsample_into, fbm_noise, frame_seed, DEFAULT_ALPHA,
};
pub use synth::{
    generate, split_counts, KinematicError, SynthConfig, SynthJob, SynthRobot, VideoSummary,
};
