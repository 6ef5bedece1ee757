//! kinseg-data: dataset layouts and manifests (kinseg's, EndoVis 2017 and 2018), preprocessing (crop, resize
//! to 256×320), fBm smoke and the synthetic dVRK dataset generator (SPEC §4).

#![warn(missing_docs)]

pub mod augment;
pub mod endovis;
pub mod error;
pub mod hash;
pub mod ingest;
pub mod manifest;
pub mod preprocess;
pub mod recording;
pub mod resample;
pub mod sim_masks;
pub mod smoke;
pub mod synth;
pub mod truth;

pub use augment::{corrupt_frame, perturb_mask, Corruptions, KinematicJitter, Recipe};
pub use endovis::{
    open_endovis2017, open_endovis2018, read_endovis2018_tool_colours, DatasetFormat, EndoVisSplit,
    ENDOVIS2018_TOOL_CLASSES,
};
pub use error::DataError;
pub use kinseg_io::Shard;
pub use manifest::{
    load_ground_truth, natural_cmp, read_gray, read_rgb, Dataset, FrameRecord, KinematicsFiles,
    LabelEncoding, Manifest, Split, Video, VideoEntry,
};
pub use preprocess::{Crop, CropRule, Preprocess, DVRK_SD_CROP, ENDOVIS_CROP};
pub use sim_masks::{
    ControlledMasks, MaskControl, RecordedKinematics, RenderedSimulation, RendererFactory,
    SimMaskSource, SimMasks, SimulationFiles, VideoKinematics,
};
pub use smoke::{
    add_smoke, blend_smoke, cubic_upsample_into, fbm_noise, frame_seed, DEFAULT_ALPHA,
};
pub use synth::{
    generate, split_counts, KinematicError, SynthConfig, SynthJob, SynthRobot, VideoSummary,
};
pub use truth::{read_true_rig, true_rig_path, TRUE_RIG_FILE};
