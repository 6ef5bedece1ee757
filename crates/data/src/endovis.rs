//! The MICCAI EndoVis robotic instrument datasets in their released layouts, and [`Dataset::open_any`], which
//! opens them or a kinseg manifest.
//!
//! # EndoVis 2017 (robotic instrument segmentation, training release)
//! ```text
//! instrument_dataset_K/left_frames/frameNNN.png                 1920×1080 frames (black side borders)
//! instrument_dataset_K/ground_truth/<Tool>_labels/frameNNN.png  one grey label image per instrument and frame:
//!                                                               part values 10 shaft, 20 wrist, 30 clasper
//! instrument_dataset_K/ground_truth/Other_labels/frameNNN.png   non-robotic instruments (ultrasound probe, …)
//! ```
//! K is 1…8. The release unpacks as `instrument_1_4_training/` and `instrument_5_8_training/`; the
//! `instrument_dataset_K` folders are found in the root or one level down in such `*_training` folders. A pixel is
//! tool where any label image but `Other_labels` is non-zero (TernausNet's `prepare_data.py` builds its binary
//! masks the same way); every `<Tool>_labels` folder must hold every frame. The test release keeps its frames
//! (`instrument_*_testing/…/left_frames`, frames 225–299 of videos 1–8 and all of 9 and 10) apart from its labels
//! (`instrument_2017_test/instrument_dataset_K/BinarySegmentation/frameNNN.png`, one 0/255 mask per frame): a
//! kinseg manifest (`frames` and `ground_truth` pointing at those two folders) reads it.
//!
//! # EndoVis 2018 (robotic scene segmentation, training release)
//! ```text
//! seq_K/left_frames/frameNNN.png   1280×1024 frames
//! seq_K/labels/frameNNN.png        RGB class labels, one colour per class
//! seq_K/labels.json or labels.json [{"name": "instrument-shaft", "color": [0, 255, 0], "classid": 1}, …]
//! ```
//! The releases unpack as `miccai_challenge_2018_release_1/`, `miccai_challenge_release_2/`, …: the `seq_K`
//! folders are found in the root or one level down in such `miccai_challenge*` folders. The tool mask is the
//! union of the robotic instrument's parts: the classes whose name starts with `instrument-` (shaft, clasper,
//! wrist), read from the `labels.json` beside the sequence, else the root's, else
//! [`ENDOVIS2018_TOOL_CLASSES`] (the challenge's `labels.json`). Clamps, needles, the suction instrument and
//! the ultrasound probe are not robotic instruments and stay background, as `Other_labels` does in 2017.
//!
//! # Splits
//! Neither training release has a validation or test split of its own. [`EndoVisSplit`] assigns the
//! numbered folders; its defaults ([`EndoVisSplit::default_for`]) are kinseg's own fixed choices:
//! - 2017: videos 1–6 train, 7 validation, 8 test. (TernausNet's 4-fold cross-validation holds out 1 and 3,
//!   2 and 5, 4 and 8, 6 and 7; its fold 0 is `train=2,4-8;val=1,3`.)
//! - 2018: sequences 2, 5, 9 and 15 test (the sequences ISINet, González et al. MICCAI 2020, holds out and later
//!   papers report on), 16 validation, the others (1, 3, 4, 6, 7, 10–14) train.
//!
//! # Preprocessing
//! [`crate::Preprocess::for_frame_size`] crops 2017's 1920×1080 frames to the challenge's 1280×1024 at
//! (320, 28), which removes the black side borders, and keeps 2018's 1280×1024 frames whole; both are then
//! resized to the networks' input (1280×1024 → 320×256 is a factor of 4 in both directions).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::error::DataError;
use crate::manifest::{
    natural_cmp, pngs, size_of, Dataset, FrameRecord, LabelEncoding, Split, Video,
};

/// The dataset layouts kinseg reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DatasetFormat {
    /// kinseg's own: a folder with `manifest.toml`, or a manifest file.
    Kinseg,
    /// EndoVis 2017's training release (`instrument_dataset_K/`).
    EndoVis2017,
    /// EndoVis 2018's training release (`seq_K/` with `left_frames/` and `labels/`).
    EndoVis2018,
}

impl DatasetFormat {
    /// The name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Kinseg => "kinseg",
            Self::EndoVis2017 => "endovis2017",
            Self::EndoVis2018 => "endovis2018",
        }
    }

    /// The layout of `path`: a manifest file or a folder with `manifest.toml` is kinseg's; a folder holding
    /// `instrument_dataset_K/` folders is EndoVis 2017; one holding `seq_K/` folders with `left_frames/` and
    /// `labels/` is EndoVis 2018 (both also one level down, see the module header).
    pub fn detect(path: &Path) -> Result<Self, DataError> {
        if path.is_file() || path.join("manifest.toml").is_file() {
            return Ok(Self::Kinseg);
        }
        if !path.is_dir() {
            return Err(DataError::Invalid(format!(
                "{}: no such file or folder",
                path.display()
            )));
        }
        if !video_dirs(path, Layout::E2017)?.is_empty() {
            return Ok(Self::EndoVis2017);
        }
        if video_dirs(path, Layout::E2018)?
            .iter()
            .any(|v| v.dir.join("left_frames").is_dir() && v.dir.join("labels").is_dir())
        {
            return Ok(Self::EndoVis2018);
        }
        Err(DataError::Invalid(format!(
            "{}: not a dataset folder; looked for manifest.toml (kinseg), instrument_dataset_K/ folders \
             (EndoVis 2017, also inside instrument_*_training/) and seq_K/ folders holding left_frames/ and \
             labels/ (EndoVis 2018, also inside miccai_challenge*/); --format kinseg|endovis2017|endovis2018 \
             names the layout",
            path.display()
        )))
    }
}

impl std::str::FromStr for DatasetFormat {
    type Err = DataError;
    fn from_str(s: &str) -> Result<Self, DataError> {
        match s.to_ascii_lowercase().as_str() {
            "kinseg" => Ok(Self::Kinseg),
            "endovis2017" => Ok(Self::EndoVis2017),
            "endovis2018" => Ok(Self::EndoVis2018),
            _ => Err(DataError::Invalid(format!(
                "unknown dataset format {s:?}; expected kinseg, endovis2017 or endovis2018"
            ))),
        }
    }
}

impl std::fmt::Display for DatasetFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The robotic instrument classes of EndoVis 2018's `labels.json` (name, RGB colour): the tool when a
/// sequence comes without its `labels.json`.
pub const ENDOVIS2018_TOOL_CLASSES: [(&str, [u8; 3]); 3] = [
    ("instrument-shaft", [0, 255, 0]),
    ("instrument-clasper", [0, 255, 255]),
    ("instrument-wrist", [125, 255, 12]),
];

/// Which numbered EndoVis folders (`instrument_dataset_K`, `seq_K`) go to which split. Folders listed in no
/// split are not read.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct EndoVisSplit {
    /// Training folders' numbers.
    pub train: Vec<u32>,
    /// Validation folders' numbers.
    pub val: Vec<u32>,
    /// Test folders' numbers.
    pub test: Vec<u32>,
}

impl EndoVisSplit {
    /// kinseg's default split of a format's training release (see the module header); `None` for kinseg's
    /// own layout, whose manifest gives the splits.
    pub fn default_for(format: DatasetFormat) -> Option<Self> {
        match format {
            DatasetFormat::Kinseg => None,
            DatasetFormat::EndoVis2017 => Some(Self {
                train: (1..=6).collect(),
                val: vec![7],
                test: vec![8],
            }),
            DatasetFormat::EndoVis2018 => Some(Self {
                train: vec![1, 3, 4, 6, 7, 8, 10, 11, 12, 13, 14],
                val: vec![16],
                test: vec![2, 5, 9, 15],
            }),
        }
    }

    /// The split of folder number `k`, if any.
    pub fn split_of(&self, k: u32) -> Option<Split> {
        [
            (Split::Train, &self.train),
            (Split::Val, &self.val),
            (Split::Test, &self.test),
        ]
        .into_iter()
        .find(|(_, ks)| ks.contains(&k))
        .map(|(s, _)| s)
    }

    fn numbers(&self) -> BTreeSet<u32> {
        self.train
            .iter()
            .chain(&self.val)
            .chain(&self.test)
            .copied()
            .collect()
    }
}

impl std::str::FromStr for EndoVisSplit {
    type Err = DataError;
    /// Parses `train=1,2,3-6;val=7;test=8` (numbers or inclusive ranges; a split may be left out).
    fn from_str(text: &str) -> Result<Self, DataError> {
        let bad = |why: String| {
            DataError::Invalid(format!(
                "EndoVis split {text:?}: {why}; expected e.g. train=1-6;val=7;test=8"
            ))
        };
        let mut out = Self::default();
        let mut seen = BTreeSet::new();
        let mut named = BTreeSet::new();
        for part in text.split(';').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, list) = part
                .split_once('=')
                .ok_or_else(|| bad(format!("{part:?} has no '='")))?;
            let split: Split = key.trim().parse().map_err(|_| {
                bad(format!(
                    "unknown split {:?} (train, val or test)",
                    key.trim()
                ))
            })?;
            if !named.insert(split) {
                return Err(bad(format!("{split} is given twice")));
            }
            let target = match split {
                Split::Train => &mut out.train,
                Split::Val => &mut out.val,
                Split::Test => &mut out.test,
            };
            for item in list.split(',').map(str::trim).filter(|i| !i.is_empty()) {
                let number = |t: &str| {
                    t.trim()
                        .parse::<u32>()
                        .map_err(|_| bad(format!("{t:?} is not a folder number")))
                };
                let (lo, hi) = match item.split_once('-') {
                    Some((a, b)) => (number(a)?, number(b)?),
                    None => {
                        let k = number(item)?;
                        (k, k)
                    }
                };
                if lo > hi {
                    return Err(bad(format!("range {item:?} is empty")));
                }
                for k in lo..=hi {
                    if !seen.insert(k) {
                        return Err(bad(format!("folder {k} is in two splits or listed twice")));
                    }
                    target.push(k);
                }
            }
        }
        if seen.is_empty() {
            return Err(bad("lists no folder".into()));
        }
        Ok(out)
    }
}

impl std::fmt::Display for EndoVisSplit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let list = |ks: &[u32]| ks.iter().map(u32::to_string).collect::<Vec<_>>().join(",");
        write!(
            f,
            "train={};val={};test={}",
            list(&self.train),
            list(&self.val),
            list(&self.test)
        )
    }
}

impl Dataset {
    /// Opens a dataset in any layout kinseg reads: `format` names it, or it is detected
    /// ([`DatasetFormat::detect`]). `split` assigns EndoVis folders (default: [`EndoVisSplit::default_for`];
    /// a given split must name only folders that exist); kinseg manifests carry their own splits and refuse
    /// one.
    pub fn open_any(
        path: &Path,
        format: Option<DatasetFormat>,
        split: Option<&EndoVisSplit>,
    ) -> Result<Self, DataError> {
        let format = match format {
            Some(f) => f,
            None => DatasetFormat::detect(path)?,
        };
        let layout = match format {
            DatasetFormat::Kinseg => {
                if let Some(s) = split {
                    return Err(DataError::Invalid(format!(
                        "{}: a kinseg dataset's manifest gives its splits; an EndoVis split ({s}) applies to \
                         endovis2017 and endovis2018 only",
                        path.display()
                    )));
                }
                return Self::open(path);
            }
            DatasetFormat::EndoVis2017 => Layout::E2017,
            DatasetFormat::EndoVis2018 => Layout::E2018,
        };
        let default = EndoVisSplit::default_for(format).unwrap_or_default();
        let chosen = split.unwrap_or(&default);
        let mut problems = Vec::new();
        let dirs = video_dirs(path, layout)?;
        if split.is_some() {
            let present: BTreeSet<u32> = dirs.iter().map(|d| d.number).collect();
            for k in chosen.numbers().difference(&present) {
                problems.push(format!(
                    "{}: the split names {} {k}, which is not there (found: {})",
                    path.display(),
                    layout.prefix().trim_end_matches('_'),
                    present
                        .iter()
                        .map(u32::to_string)
                        .collect::<Vec<_>>()
                        .join(", ")
                ));
            }
        }
        open_layout(
            path,
            layout,
            dirs,
            &|_, k| chosen.split_of(k),
            &mut problems,
        )
    }

    /// Whether every frame has ground truth (a dataset `kinseg ingest` wrote from a recording has none).
    pub fn has_ground_truth(&self) -> bool {
        self.videos
            .iter()
            .flat_map(|v| &v.frames)
            .all(|f| !f.ground_truth.is_empty())
    }

    /// Whether every frame has a simulated mask (what the dual network and the sim-only baseline need);
    /// EndoVis datasets have none.
    pub fn has_simulated_masks(&self) -> bool {
        self.videos
            .iter()
            .flat_map(|v| &v.frames)
            .all(|f| f.simulation.is_some())
    }
}

/// Reads EndoVis 2017's training layout under `root` (see the module header). Videos are split as `splits`
/// says, by folder name (e.g. `instrument_dataset_1 → Train`); unlisted ones go to `Test`.
pub fn open_endovis2017(
    root: &Path,
    splits: &BTreeMap<String, Split>,
) -> Result<Dataset, DataError> {
    let dirs = video_dirs(root, Layout::E2017)?;
    open_layout(
        root,
        Layout::E2017,
        dirs,
        &|name, _| Some(splits.get(name).copied().unwrap_or(Split::Test)),
        &mut Vec::new(),
    )
}

/// Reads EndoVis 2018's training layout under `root` (see the module header). Sequences are split as
/// `splits` says, by folder name (e.g. `seq_1 → Train`); unlisted ones go to `Test`.
pub fn open_endovis2018(
    root: &Path,
    splits: &BTreeMap<String, Split>,
) -> Result<Dataset, DataError> {
    let dirs = video_dirs(root, Layout::E2018)?;
    open_layout(
        root,
        Layout::E2018,
        dirs,
        &|name, _| Some(splits.get(name).copied().unwrap_or(Split::Test)),
        &mut Vec::new(),
    )
}

/// Reads an EndoVis 2018 `labels.json` and returns the colours of its robotic instrument classes (names
/// starting with `instrument-`).
pub fn read_endovis2018_tool_colours(path: &Path) -> Result<Vec<[u8; 3]>, DataError> {
    let text = std::fs::read_to_string(path).map_err(|source| {
        DataError::Io(kinseg_io::IoError::Read {
            path: path.to_path_buf(),
            source,
        })
    })?;
    let parse = |message: String| DataError::Parse {
        location: path.display().to_string(),
        message,
    };
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        parse(format!(
            "not JSON ({e}); expected EndoVis 2018's labels.json"
        ))
    })?;
    let classes = value.as_array().ok_or_else(|| {
        parse("expected a list of classes [{\"name\": …, \"color\": [r, g, b]}, …]".into())
    })?;
    let mut colours = Vec::new();
    for (i, class) in classes.iter().enumerate() {
        let name = class
            .get("name")
            .and_then(serde_json::Value::as_str)
            .ok_or_else(|| parse(format!("class {i} has no \"name\" string")))?;
        let colour = class
            .get("color")
            .and_then(serde_json::Value::as_array)
            .and_then(|c| {
                let c: Vec<u8> = c
                    .iter()
                    .filter_map(|v| v.as_u64().and_then(|v| u8::try_from(v).ok()))
                    .collect();
                <[u8; 3]>::try_from(c).ok()
            })
            .ok_or_else(|| {
                parse(format!(
                    "class {i} ({name:?}): \"color\" must be three integers in 0…255"
                ))
            })?;
        if name.starts_with("instrument-") {
            colours.push(colour);
        }
    }
    if colours.is_empty() {
        return Err(parse(
            "no class named instrument-… (the robotic instrument's parts); nothing would be tool"
                .into(),
        ));
    }
    Ok(colours)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Layout {
    E2017,
    E2018,
}

impl Layout {
    fn prefix(self) -> &'static str {
        match self {
            Self::E2017 => "instrument_dataset_",
            Self::E2018 => "seq_",
        }
    }

    /// Whether a folder of the root may hold the video folders (the releases' archive folders).
    fn is_release_folder(self, name: &str) -> bool {
        match self {
            Self::E2017 => name.starts_with("instrument_") && name.ends_with("_training"),
            Self::E2018 => name.starts_with("miccai_challenge"),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::E2017 => "EndoVis 2017",
            Self::E2018 => "EndoVis 2018",
        }
    }
}

struct VideoDir {
    name: String,
    number: u32,
    dir: PathBuf,
}

fn subdirs(dir: &Path) -> Result<Vec<(String, PathBuf)>, DataError> {
    let rd = std::fs::read_dir(dir).map_err(|source| {
        DataError::Io(kinseg_io::IoError::Read {
            path: dir.to_path_buf(),
            source,
        })
    })?;
    let mut out = Vec::new();
    for entry in rd {
        let entry = entry.map_err(|source| {
            DataError::Io(kinseg_io::IoError::Read {
                path: dir.to_path_buf(),
                source,
            })
        })?;
        let path = entry.path();
        if path.is_dir() {
            out.push((entry.file_name().to_string_lossy().into_owned(), path));
        }
    }
    out.sort_by(|a, b| natural_cmp(&a.0, &b.0));
    Ok(out)
}

/// The numbered video folders under `root` and its release folders, in natural order.
fn video_dirs(root: &Path, layout: Layout) -> Result<Vec<VideoDir>, DataError> {
    let mut out = Vec::new();
    let number = |name: &str| {
        name.strip_prefix(layout.prefix())
            .filter(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|d| d.parse::<u32>().ok())
    };
    for (name, path) in subdirs(root)? {
        if let Some(k) = number(&name) {
            out.push(VideoDir {
                name,
                number: k,
                dir: path,
            });
        } else if layout.is_release_folder(&name) {
            for (inner, p) in subdirs(&path)? {
                if let Some(k) = number(&inner) {
                    out.push(VideoDir {
                        name: inner,
                        number: k,
                        dir: p,
                    });
                }
            }
        }
    }
    out.sort_by_key(|d| d.number);
    Ok(out)
}

type Assign<'a> = dyn Fn(&str, u32) -> Option<Split> + 'a;

fn open_layout(
    root: &Path,
    layout: Layout,
    dirs: Vec<VideoDir>,
    assign: &Assign<'_>,
    problems: &mut Vec<String>,
) -> Result<Dataset, DataError> {
    if dirs.is_empty() {
        problems.push(format!(
            "{}: no {}K folders ({} layout)",
            root.display(),
            layout.prefix(),
            layout.name()
        ));
    }
    let mut numbers = BTreeMap::new();
    for d in &dirs {
        if let Some(first) = numbers.insert(d.number, d.dir.clone()) {
            problems.push(format!(
                "{}: folder number {} also at {}",
                d.dir.display(),
                d.number,
                first.display()
            ));
        }
    }
    let root_labels = root.join("labels.json");
    let mut videos = Vec::new();
    for d in dirs {
        let Some(split) = assign(&d.name, d.number) else {
            continue;
        };
        let before = problems.len();
        let frames = match layout {
            Layout::E2017 => frames_2017(&d.dir, problems),
            Layout::E2018 => frames_2018(&d.dir, &root_labels, problems),
        };
        let size = check_sizes(&frames, problems);
        if problems.len() == before {
            videos.push(Video {
                name: d.name,
                split,
                frames,
                kinematics: None,
                rig: None,
                camera: None,
                frame_size: size.unwrap_or((0, 0)),
                crop: size.and_then(|(w, h)| crate::Preprocess::for_frame_size(w, h).crop),
            });
        }
    }
    if problems.is_empty() && videos.is_empty() {
        problems.push(format!(
            "{}: the split selects none of its folders",
            root.display()
        ));
    }
    if problems.is_empty() {
        Ok(Dataset {
            source: root.to_path_buf(),
            name: layout.name().into(),
            videos,
        })
    } else {
        Err(DataError::Dataset {
            root: root.to_path_buf(),
            problems: std::mem::take(problems),
        })
    }
}

/// The video's frames (PNG), or a problem.
fn left_frames(dir: &Path, problems: &mut Vec<String>) -> Vec<(String, PathBuf)> {
    let frames_dir = dir.join("left_frames");
    match pngs(&frames_dir) {
        Ok(f) if f.is_empty() => {
            problems.push(format!("{}: no PNG frames", frames_dir.display()));
            Vec::new()
        }
        Ok(f) => f,
        Err(e) => {
            problems.push(format!("{}: cannot read ({e})", frames_dir.display()));
            Vec::new()
        }
    }
}

fn frames_2017(dir: &Path, problems: &mut Vec<String>) -> Vec<FrameRecord> {
    let frames = left_frames(dir, problems);
    let gt_root = dir.join("ground_truth");
    let label_dirs: Vec<PathBuf> = match subdirs(&gt_root) {
        Ok(d) => d
            .into_iter()
            .filter(|(n, _)| n.ends_with("_labels") && n != "Other_labels")
            .map(|(_, p)| p)
            .collect(),
        Err(_) => {
            problems.push(format!(
                "{}: cannot read the ground-truth folder",
                gt_root.display()
            ));
            return Vec::new();
        }
    };
    if label_dirs.is_empty() {
        problems.push(format!(
            "{}: no <Tool>_labels folders besides Other_labels",
            gt_root.display()
        ));
        return Vec::new();
    }
    let mut records = Vec::with_capacity(frames.len());
    for (stem, frame) in frames {
        let file = format!("{stem}.png");
        let mut gts = Vec::with_capacity(label_dirs.len());
        for d in &label_dirs {
            let p = d.join(&file);
            if p.is_file() {
                gts.push(p);
            } else {
                problems.push(format!(
                    "{}: label image of frame {} is missing",
                    p.display(),
                    frame.display()
                ));
            }
        }
        records.push(FrameRecord {
            name: stem,
            frame,
            ground_truth: gts,
            simulation: None,
            ground_truth_encoding: LabelEncoding::NonZero,
        });
    }
    records
}

fn frames_2018(dir: &Path, root_labels: &Path, problems: &mut Vec<String>) -> Vec<FrameRecord> {
    let frames = left_frames(dir, problems);
    let labels_dir = dir.join("labels");
    if !labels_dir.is_dir() {
        problems.push(format!("{}: no labels folder", labels_dir.display()));
        return Vec::new();
    }
    let beside = [
        Some(dir.join("labels.json")),
        dir.parent().map(|p| p.join("labels.json")),
        Some(root_labels.to_path_buf()),
    ];
    let colours = match beside.into_iter().flatten().find(|p| p.is_file()) {
        Some(json) => match read_endovis2018_tool_colours(&json) {
            Ok(c) => c,
            Err(e) => {
                problems.push(e.to_string());
                return Vec::new();
            }
        },
        None => ENDOVIS2018_TOOL_CLASSES.iter().map(|(_, c)| *c).collect(),
    };
    let mut records = Vec::with_capacity(frames.len());
    for (stem, frame) in frames {
        let label = labels_dir.join(format!("{stem}.png"));
        if !label.is_file() {
            problems.push(format!(
                "{}: label image of frame {} is missing",
                label.display(),
                frame.display()
            ));
            continue;
        }
        records.push(FrameRecord {
            name: stem,
            frame,
            ground_truth: vec![label],
            simulation: None,
            ground_truth_encoding: LabelEncoding::Colours(colours.clone()),
        });
    }
    records
}

/// Every frame of a video has the first frame's size and so has each of its label images; returns that size.
fn check_sizes(frames: &[FrameRecord], problems: &mut Vec<String>) -> Option<(u32, u32)> {
    let mut video_size = None;
    for rec in frames {
        let Some(size) = size_of(&rec.frame, problems) else {
            continue;
        };
        let reference = *video_size.get_or_insert(size);
        if size != reference {
            problems.push(format!(
                "{}: frame is {}×{}, the video's first frame is {}×{}",
                rec.frame.display(),
                size.0,
                size.1,
                reference.0,
                reference.1
            ));
        }
        for label in &rec.ground_truth {
            if let Some(ls) = size_of(label, problems) {
                if ls != size {
                    problems.push(format!(
                        "{}: label image is {}×{} but its frame {} is {}×{}",
                        label.display(),
                        ls.0,
                        ls.1,
                        rec.frame.display(),
                        size.0,
                        size.1
                    ));
                }
            }
        }
    }
    video_size
}
