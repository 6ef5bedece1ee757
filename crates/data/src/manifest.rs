//! Dataset layouts and manifests.
//!
//! # kinseg's layout
//! A dataset folder holds `manifest.toml` and one folder per video:
//! ```text
//! manifest.toml
//! video01/frames/000.png …           the laparoscopic frames
//! video01/ground_truth/000.png …     0/255 tool masks (green screen)
//! video01/simulation/000.png …       simulated masks rendered from the recorded kinematics
//! video01/kinematics/psm1.txt psm2.txt ecm.txt   the paper's 7×N / 4×N matrices
//! video01/rig.toml video01/camera.toml            optional
//! ```
//! # The manifest
//! ```toml
//! name = "my-dvrk-data"
//! frame_width = 720            # optional: every frame must have this size
//! frame_height = 576
//! crop = "none"                # optional: what the networks see of each frame (auto | none | dvrk-sd |
//!                              # endovis-2017 | { x, y, width, height }); auto (by frame size) when absent
//! [[videos]]
//! name = "video01"
//! split = "train"              # train | val | test
//! frames = "video01/frames"    # folders and files relative to the manifest's folder (or absolute)
//! ground_truth = "video01/ground_truth"   # optional (a recording without ground truth yet)
//! simulation = "video01/simulation"        # optional
//! ground_truth_name = "{stem}.png"         # optional: how a frame's stem maps to its mask's file name
//! simulation_name = "{stem}.png"           # optional
//! rig = "video01/rig.toml"                 # optional
//! camera = "video01/camera.toml"           # optional
//! [videos.kinematics]                      # optional
//! psm1 = "video01/kinematics/psm1.txt"
//! psm2 = "video01/kinematics/psm2.txt"
//! ecm = "video01/kinematics/ecm.txt"
//! layout = "joints-by-rows"               # optional; detected from the shape otherwise
//! ```
//! A manifest can point anywhere, so releases whose layout is not ours (UCL's) are read by writing one.
//! Opening checks everything and reports every problem at once, each with its path.
//!
//! EndoVis 2017 and 2018 are read in their own layouts by [`crate::endovis`]; [`Dataset::open_any`] opens
//! any of the three.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::GrayImage;
use serde::{Deserialize, Serialize};

use crate::error::DataError;
use crate::preprocess::{Crop, CropRule, Preprocess};

fn is_auto(rule: &CropRule) -> bool {
    *rule == CropRule::Auto
}

/// Which part of the experiment a video belongs to. Splits are by whole videos, never by frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training.
    Train,
    /// Validation (model selection).
    Val,
    /// Test (reported).
    Test,
}

impl std::str::FromStr for Split {
    type Err = DataError;
    fn from_str(s: &str) -> Result<Self, DataError> {
        match s {
            "train" => Ok(Self::Train),
            "val" | "validation" => Ok(Self::Val),
            "test" => Ok(Self::Test),
            other => Err(DataError::Invalid(format!(
                "unknown split {other:?}; expected train, val or test"
            ))),
        }
    }
}

impl std::fmt::Display for Split {
    /// Honours width and alignment (`{:5}` pads "val"), as `str` does.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(match self {
            Self::Train => "train",
            Self::Val => "val",
            Self::Test => "test",
        })
    }
}

/// Kinematics files of one video.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KinematicsFiles {
    /// PSM1's matrix.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psm1: Option<PathBuf>,
    /// PSM2's matrix.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psm2: Option<PathBuf>,
    /// PSM3's matrix.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub psm3: Option<PathBuf>,
    /// The ECM's matrix.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ecm: Option<PathBuf>,
    /// The matrices' layout: `joints-by-rows` (the paper's 7×N) or `joints-by-columns`; detected from the shape
    /// when absent (a square matrix then fails).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layout: Option<String>,
}

impl KinematicsFiles {
    /// The parsed layout (`None`: detect from the shape).
    pub fn parsed_layout(
        &self,
    ) -> Result<Option<kinseg_kinematics::readers::matrix::Layout>, DataError> {
        self.layout
            .as_deref()
            .map(str::parse)
            .transpose()
            .map_err(DataError::from)
    }

    /// The PSM files by arm name (`PSM1`, …).
    pub fn psms(&self) -> Vec<(&'static str, &Path)> {
        [
            ("PSM1", &self.psm1),
            ("PSM2", &self.psm2),
            ("PSM3", &self.psm3),
        ]
        .into_iter()
        .filter_map(|(n, p)| p.as_deref().map(|p| (n, p)))
        .collect()
    }
}

/// One video as the manifest file spells it (paths as written).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VideoEntry {
    /// Unique name.
    pub name: String,
    /// train, val or test.
    pub split: Split,
    /// Frames folder.
    pub frames: PathBuf,
    /// Ground-truth folder (absent for a recording without ground truth yet, e.g. one `kinseg ingest` wrote:
    /// `predict` runs on it, `train` and `compare` ask for ground truth).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_truth: Option<PathBuf>,
    /// Simulated-mask folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulation: Option<PathBuf>,
    /// Mask file name from the frame's stem (`{stem}` is replaced); default `{stem}.png`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ground_truth_name: Option<String>,
    /// Simulated-mask file name from the frame's stem; default `{stem}.png`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub simulation_name: Option<String>,
    /// Kinematics files.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kinematics: Option<KinematicsFiles>,
    /// Rig file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rig: Option<PathBuf>,
    /// Camera file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera: Option<PathBuf>,
}

/// The manifest file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// Dataset name.
    pub name: String,
    /// Expected frame width (px), if all frames share one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_width: Option<u32>,
    /// Expected frame height (px).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame_height: Option<u32>,
    /// What the networks see of each frame, and what is scored ([`CropRule`]; by frame size when absent).
    #[serde(default, skip_serializing_if = "is_auto")]
    pub crop: CropRule,
    /// The videos.
    pub videos: Vec<VideoEntry>,
}

/// One frame with its masks (resolved paths).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameRecord {
    /// The frame's stem (`000`), also the name of its outputs.
    pub name: String,
    /// The frame image.
    pub frame: PathBuf,
    /// Ground-truth images: tool where any of them is non-zero (one file in kinseg's layout; several label
    /// images in EndoVis).
    pub ground_truth: Vec<PathBuf>,
    /// The simulated mask.
    pub simulation: Option<PathBuf>,
    /// How the ground-truth images mark tool pixels.
    pub ground_truth_encoding: LabelEncoding,
}

/// How a frame's ground-truth images mark tool pixels.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum LabelEncoding {
    /// Tool where the image's grey value is non-zero: kinseg's 0/255 masks, EndoVis 2017's part values.
    #[default]
    NonZero,
    /// Tool where the pixel's RGB colour is one of these: EndoVis 2018's colour-coded class labels.
    Colours(Vec<[u8; 3]>),
}

/// One video with its frames (resolved, validated).
#[derive(Debug, Clone, PartialEq)]
pub struct Video {
    /// Name.
    pub name: String,
    /// Split.
    pub split: Split,
    /// Frames in natural order.
    pub frames: Vec<FrameRecord>,
    /// Kinematics files (resolved).
    pub kinematics: Option<KinematicsFiles>,
    /// Rig file (resolved).
    pub rig: Option<PathBuf>,
    /// Camera file (resolved).
    pub camera: Option<PathBuf>,
    /// Frame size (width, height).
    pub frame_size: (u32, u32),
    /// The part of each frame the networks see and the methods are scored on (`None`: the whole frame),
    /// resolved from the manifest's [`CropRule`] for the frame size.
    pub crop: Option<Crop>,
}

impl Video {
    /// This video's preprocessing to `height_px × width_px`: its crop, then the resize.
    pub fn preprocess(&self, height_px: u32, width_px: u32) -> Preprocess {
        Preprocess {
            crop: self.crop,
            height: height_px,
            width: width_px,
        }
    }
}

/// A validated dataset.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Where it was read from (the manifest file, or the EndoVis root).
    pub source: PathBuf,
    /// Name.
    pub name: String,
    /// Videos in manifest order.
    pub videos: Vec<Video>,
}

impl Dataset {
    /// The videos of one split.
    pub fn split(&self, split: Split) -> impl Iterator<Item = &Video> {
        self.videos.iter().filter(move |v| v.split == split)
    }

    /// Opens a dataset folder (its `manifest.toml`) or a manifest file, checking every file it names.
    pub fn open(path: &Path) -> Result<Self, DataError> {
        let manifest_path = if path.is_dir() {
            path.join("manifest.toml")
        } else {
            path.to_path_buf()
        };
        let text = std::fs::read_to_string(&manifest_path).map_err(|source| {
            DataError::Io(kinseg_io::IoError::Read {
                path: manifest_path.clone(),
                source,
            })
        })?;
        let manifest: Manifest = toml::from_str(&text).map_err(|e| DataError::Parse {
            location: match e.span() {
                Some(span) => {
                    let before = &text[..span.start.min(text.len())];
                    format!(
                        "{}:{}",
                        manifest_path.display(),
                        before.matches('\n').count() + 1
                    )
                }
                None => manifest_path.display().to_string(),
            },
            message: e.message().to_string(),
        })?;
        let base = manifest_path
            .parent()
            .unwrap_or(Path::new("."))
            .to_path_buf();
        resolve(&manifest, &base, &manifest_path)
    }
}

pub use kinseg_io::natural_cmp;

/// PNG files in `dir` ([`kinseg_io::list_png`]), as (stem, path) in natural order of the stems.
pub(crate) fn pngs(dir: &Path) -> std::io::Result<Vec<(String, PathBuf)>> {
    let files = kinseg_io::list_png(dir).map_err(|e| match e {
        kinseg_io::IoError::Read { source, .. } => source,
        other => std::io::Error::other(other.to_string()),
    })?;
    let mut out: Vec<(String, PathBuf)> = files
        .into_iter()
        .filter_map(|path| {
            let stem = path.file_stem()?.to_string_lossy().into_owned();
            Some((stem, path))
        })
        .collect();
    out.sort_by(|a, b| natural_cmp(&a.0, &b.0));
    Ok(out)
}

fn join(base: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

pub(crate) fn size_of(path: &Path, problems: &mut Vec<String>) -> Option<(u32, u32)> {
    match image::image_dimensions(path) {
        Ok(d) => Some(d),
        Err(e) => {
            problems.push(format!("{}: not a readable image ({e})", path.display()));
            None
        }
    }
}

fn resolve(manifest: &Manifest, base: &Path, source: &Path) -> Result<Dataset, DataError> {
    let mut problems = Vec::new();
    let mut videos = Vec::new();
    let mut seen = BTreeMap::new();
    if manifest.videos.is_empty() {
        problems.push(format!("{}: lists no videos", source.display()));
    }
    for entry in &manifest.videos {
        if seen.insert(entry.name.clone(), ()).is_some() {
            problems.push(format!(
                "{}: video name {:?} appears twice",
                source.display(),
                entry.name
            ));
        }
        if let Some(v) = resolve_video(manifest, entry, base, &mut problems) {
            videos.push(v);
        }
    }
    if problems.is_empty() {
        Ok(Dataset {
            source: source.to_path_buf(),
            name: manifest.name.clone(),
            videos,
        })
    } else {
        Err(DataError::Dataset {
            root: source.to_path_buf(),
            problems,
        })
    }
}

fn mask_name(pattern: Option<&str>, stem: &str) -> String {
    pattern.unwrap_or("{stem}.png").replace("{stem}", stem)
}

fn resolve_video(
    manifest: &Manifest,
    e: &VideoEntry,
    base: &Path,
    problems: &mut Vec<String>,
) -> Option<Video> {
    let before = problems.len();
    let frames_dir = join(base, &e.frames);
    let gt_dir = e.ground_truth.as_deref().map(|p| join(base, p));
    let sim_dir = e.simulation.as_deref().map(|p| join(base, p));
    let frames = match pngs(&frames_dir) {
        Ok(f) if f.is_empty() => {
            problems.push(format!(
                "{}: no PNG frames (video {})",
                frames_dir.display(),
                e.name
            ));
            Vec::new()
        }
        Ok(f) => f,
        Err(err) => {
            problems.push(format!(
                "{}: cannot read frames folder of video {} ({err})",
                frames_dir.display(),
                e.name
            ));
            Vec::new()
        }
    };
    for dir in gt_dir.iter().chain(sim_dir.as_ref()) {
        if !dir.is_dir() {
            problems.push(format!(
                "{}: folder of video {} does not exist",
                dir.display(),
                e.name
            ));
        }
    }
    let mut records = Vec::with_capacity(frames.len());
    let expected = match (manifest.frame_width, manifest.frame_height) {
        (Some(w), Some(h)) => Some((w, h)),
        _ => None,
    };
    let mut video_size = None;
    for (stem, frame) in &frames {
        let gt = gt_dir
            .as_ref()
            .map(|d| d.join(mask_name(e.ground_truth_name.as_deref(), stem)));
        let sim = sim_dir
            .as_ref()
            .map(|d| d.join(mask_name(e.simulation_name.as_deref(), stem)));
        let Some(size) = size_of(frame, problems) else {
            continue;
        };
        let reference = expected.or(video_size).unwrap_or(size);
        video_size.get_or_insert(size);
        if size != reference {
            problems.push(format!(
                "{}: frame is {}×{}, expected {}×{}",
                frame.display(),
                size.0,
                size.1,
                reference.0,
                reference.1
            ));
        }
        for (kind, mask) in gt
            .iter()
            .map(|g| ("ground truth", g))
            .chain(sim.iter().map(|s| ("simulated mask", s)))
        {
            if !mask.is_file() {
                if mask.parent().is_some_and(Path::is_dir) {
                    problems.push(format!(
                        "{}: {kind} of frame {} is missing",
                        mask.display(),
                        frame.display()
                    ));
                }
            } else if let Some(ms) = size_of(mask, problems) {
                if ms != size {
                    problems.push(format!(
                        "{}: {kind} is {}×{} but its frame {} is {}×{}",
                        mask.display(),
                        ms.0,
                        ms.1,
                        frame.display(),
                        size.0,
                        size.1
                    ));
                }
            }
        }
        records.push(FrameRecord {
            name: stem.clone(),
            frame: frame.clone(),
            ground_truth: gt.into_iter().collect(),
            simulation: sim,
            ground_truth_encoding: LabelEncoding::NonZero,
        });
    }
    let kinematics = e.kinematics.as_ref().map(|k| KinematicsFiles {
        psm1: k.psm1.as_deref().map(|p| join(base, p)),
        psm2: k.psm2.as_deref().map(|p| join(base, p)),
        psm3: k.psm3.as_deref().map(|p| join(base, p)),
        ecm: k.ecm.as_deref().map(|p| join(base, p)),
        layout: k.layout.clone(),
    });
    if let Some(k) = &kinematics {
        check_kinematics(k, records.len(), &e.name, problems);
    }
    let rig = e.rig.as_deref().map(|p| join(base, p));
    let camera = e.camera.as_deref().map(|p| join(base, p));
    for file in rig.iter().chain(camera.iter()) {
        if !file.is_file() {
            problems.push(format!(
                "{}: file of video {} does not exist",
                file.display(),
                e.name
            ));
        }
    }
    let frame_size = video_size.unwrap_or((0, 0));
    let crop = manifest.crop.resolve(frame_size.0, frame_size.1);
    if let Some(c) = crop {
        let fits = c.width > 0
            && c.height > 0
            && c.x.checked_add(c.width).is_some_and(|r| r <= frame_size.0)
            && c.y.checked_add(c.height).is_some_and(|b| b <= frame_size.1);
        if !fits && frame_size != (0, 0) {
            problems.push(format!(
                "video {}: crop {} does not fit its {}×{} frames",
                e.name, manifest.crop, frame_size.0, frame_size.1
            ));
        }
    }
    (problems.len() == before).then(|| Video {
        name: e.name.clone(),
        split: e.split,
        frames: records,
        kinematics,
        rig,
        camera,
        frame_size,
        crop,
    })
}

fn check_kinematics(k: &KinematicsFiles, frames: usize, video: &str, problems: &mut Vec<String>) {
    use kinseg_kinematics::readers::matrix::read_matrix;
    use kinseg_kinematics::ArmKind;
    let layout = match k.parsed_layout() {
        Ok(l) => l,
        Err(e) => {
            problems.push(format!("video {video}: kinematics layout: {e}"));
            return;
        }
    };
    let files = k
        .psms()
        .into_iter()
        .map(|(_, p)| (ArmKind::Psm, p))
        .chain(k.ecm.as_deref().map(|p| (ArmKind::Ecm, p)));
    for (kind, path) in files {
        match read_matrix(path, kind, layout) {
            Ok(t) if t.num_steps() < frames => problems.push(format!(
                "{}: {} time steps for the {frames} frames of video {video}",
                path.display(),
                t.num_steps()
            )),
            Ok(_) => {}
            Err(e) => problems.push(e.to_string()),
        }
    }
}

/// Reads a frame's ground truth: the union of its label images' tool pixels (as its
/// [`LabelEncoding`] says), as a 0/255 mask.
pub fn load_ground_truth(record: &FrameRecord) -> Result<GrayImage, DataError> {
    let mut out: Option<GrayImage> = None;
    for path in &record.ground_truth {
        let m = tool_pixels(path, &record.ground_truth_encoding)?;
        match &mut out {
            None => out = Some(m),
            Some(acc) => {
                if acc.dimensions() != m.dimensions() {
                    return Err(DataError::Invalid(format!(
                        "{}: label image is {}×{}, the frame's other labels are {}×{}",
                        path.display(),
                        m.width(),
                        m.height(),
                        acc.width(),
                        acc.height()
                    )));
                }
                for (a, b) in acc.iter_mut().zip(m.iter()) {
                    if *b != 0 {
                        *a = 255;
                    }
                }
            }
        }
    }
    out.ok_or_else(|| {
        DataError::Invalid(format!(
            "{}: frame has no ground-truth image (a recording's dataset has none until a green-screen take is \
             added: kinseg groundtruth, then `ground_truth` in the manifest)",
            record.frame.display()
        ))
    })
}

/// One label image's tool pixels as a 0/255 mask.
fn tool_pixels(path: &Path, encoding: &LabelEncoding) -> Result<GrayImage, DataError> {
    Ok(match encoding {
        LabelEncoding::NonZero => {
            let mut m = read_gray(path)?;
            for p in m.iter_mut() {
                if *p != 0 {
                    *p = 255;
                }
            }
            m
        }
        LabelEncoding::Colours(colours) => {
            let rgb = read_rgb(path)?;
            GrayImage::from_fn(rgb.width(), rgb.height(), |x, y| {
                let c = rgb.get_pixel(x, y).0;
                image::Luma([if colours.contains(&c) { 255 } else { 0 }])
            })
        }
    })
}

/// Reads an image (PNG or JPEG, recognised from its content: [`kinseg_io::read_image`]) as 8-bit grey.
pub fn read_gray(path: &Path) -> Result<GrayImage, DataError> {
    Ok(kinseg_io::read_image(path)?.into_luma8())
}

/// Reads an image (PNG or JPEG, recognised from its content: [`kinseg_io::read_image`]) as 8-bit RGB.
pub fn read_rgb(path: &Path) -> Result<image::RgbImage, DataError> {
    Ok(kinseg_io::read_image(path)?.into_rgb8())
}
