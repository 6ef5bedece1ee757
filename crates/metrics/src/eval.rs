//! Evaluation of a folder of predictions against a folder of ground truths, both `<video>/<frame>.png`:
//! the library side of `kinseg eval`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::GrayImage;
use rayon::prelude::*;
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

use crate::confusion::{Confusion, Threshold};
use crate::error::{MetricsError, PairProblem, Result};
use crate::io::natural_cmp;
use crate::report::{FrameInfo, Report, Subset};
use crate::stats::Summary;

/// Scores of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameEval {
    /// Video (sub-folder) name.
    pub video: String,
    /// Frame name (file stem).
    pub frame: String,
    /// Pixel counts.
    pub counts: Confusion,
    /// IoU.
    pub iou: f64,
    /// Dice.
    pub dice: f64,
}

/// Per-frame scores of a whole prediction folder, frames in natural order of (video, frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// The threshold applied to predictions.
    pub threshold: Threshold,
    /// One entry per frame.
    pub frames: Vec<FrameEval>,
}

/// IoU and Dice summaries of a set of frames.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IouDice {
    /// IoU summary.
    pub iou: Summary,
    /// Dice summary.
    pub dice: Summary,
}

type FrameKey = (String, String);

/// `<video>/<frame>.png` files under `root`, keyed by (video, frame). Hidden entries, files directly
/// under `root` and non-PNG files are ignored.
pub fn list_frames(root: &Path) -> Result<BTreeMap<FrameKey, PathBuf>> {
    let io_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| MetricsError::Io { path, source }
    };
    let mut out = BTreeMap::new();
    for video in std::fs::read_dir(root).map_err(io_err(root))? {
        let video = video.map_err(io_err(root))?;
        let vpath = video.path();
        let Some(vname) = visible_name(&vpath) else {
            continue;
        };
        if !vpath.is_dir() {
            continue;
        }
        for frame in std::fs::read_dir(&vpath).map_err(io_err(&vpath))? {
            let frame = frame.map_err(io_err(&vpath))?;
            let fpath = frame.path();
            if visible_name(&fpath).is_none() || !fpath.is_file() {
                continue;
            }
            let is_png = fpath
                .extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| e.eq_ignore_ascii_case("png"));
            let Some(stem) = fpath.file_stem().and_then(|s| s.to_str()) else {
                continue;
            };
            if is_png {
                out.insert((vname.clone(), stem.to_string()), fpath.clone());
            }
        }
    }
    Ok(out)
}

fn visible_name(p: &Path) -> Option<String> {
    let name = p.file_name()?.to_str()?;
    (!name.starts_with('.')).then(|| name.to_string())
}

fn read_gray(path: &Path) -> Result<GrayImage> {
    let img = image::ImageReader::open(path)
        .map_err(|source| MetricsError::Io {
            path: path.to_path_buf(),
            source,
        })?
        .decode()
        .map_err(|source| MetricsError::Image {
            path: path.to_path_buf(),
            source,
        })?;
    Ok(img.into_luma8())
}

enum Outcome {
    Counts(Confusion),
    Sizes((u32, u32), (u32, u32)),
}

/// Scores every prediction under `pred_dir` against the ground truth of the same `<video>/<frame>.png`
/// under `gt_dir`, reading the PNGs in parallel.
///
/// Every prediction without ground truth, ground truth without prediction and pair of different sizes is
/// collected into one [`MetricsError::Unpaired`] naming each file.
pub fn evaluate_dirs(pred_dir: &Path, gt_dir: &Path, threshold: Threshold) -> Result<Evaluation> {
    let preds = list_frames(pred_dir)?;
    let gts = list_frames(gt_dir)?;
    let mut problems = Vec::new();
    let mut pairs: Vec<(&FrameKey, &PathBuf, &PathBuf)> = Vec::new();
    for (key, p) in &preds {
        match gts.get(key) {
            Some(g) => pairs.push((key, p, g)),
            None => problems.push(PairProblem::MissingGroundTruth { pred: p.clone() }),
        }
    }
    for (key, g) in &gts {
        if !preds.contains_key(key) {
            problems.push(PairProblem::MissingPrediction { gt: g.clone() });
        }
    }
    if pairs.is_empty() && problems.is_empty() {
        return Err(MetricsError::NoFrames {
            pred: pred_dir.to_path_buf(),
            gt: gt_dir.to_path_buf(),
        });
    }
    pairs.sort_by(|a, b| natural_cmp(&a.0 .0, &b.0 .0).then_with(|| natural_cmp(&a.0 .1, &b.0 .1)));

    let outcomes: Vec<Result<Outcome>> = pairs
        .par_iter()
        .map(|(_, p, g)| {
            let pred = read_gray(p)?;
            let gt = read_gray(g)?;
            if pred.dimensions() != gt.dimensions() {
                return Ok(Outcome::Sizes(pred.dimensions(), gt.dimensions()));
            }
            Confusion::from_images(&pred, &gt, threshold).map(Outcome::Counts)
        })
        .collect();

    let mut frames = Vec::with_capacity(pairs.len());
    for ((key, p, g), outcome) in pairs.iter().zip(outcomes) {
        match outcome? {
            Outcome::Counts(counts) => frames.push(FrameEval {
                video: key.0.clone(),
                frame: key.1.clone(),
                counts,
                iou: counts.iou(),
                dice: counts.dice(),
            }),
            Outcome::Sizes(pred_size, gt_size) => problems.push(PairProblem::SizeMismatch {
                pred: (*p).clone(),
                gt: (*g).clone(),
                pred_size,
                gt_size,
            }),
        }
    }
    if !problems.is_empty() {
        return Err(MetricsError::Unpaired { problems });
    }
    Ok(Evaluation { threshold, frames })
}

impl Evaluation {
    /// Video names in natural order.
    pub fn videos(&self) -> Vec<&str> {
        let mut v: Vec<&str> = Vec::new();
        for f in &self.frames {
            if v.last() != Some(&f.video.as_str()) {
                v.push(&f.video);
            }
        }
        v
    }

    fn summarise<'a>(frames: impl Iterator<Item = &'a FrameEval> + Clone) -> Result<IouDice> {
        let iou: Vec<f64> = frames.clone().map(|f| f.iou).collect();
        let dice: Vec<f64> = frames.map(|f| f.dice).collect();
        Ok(IouDice {
            iou: Summary::of(&iou)?,
            dice: Summary::of(&dice)?,
        })
    }

    /// Summaries per video, in natural order.
    pub fn per_video(&self) -> Result<Vec<(String, IouDice)>> {
        self.videos()
            .into_iter()
            .map(|v| {
                Ok((
                    v.to_string(),
                    Self::summarise(self.frames.iter().filter(|f| f.video == v))?,
                ))
            })
            .collect()
    }

    /// Summaries over all frames.
    pub fn overall(&self) -> Result<IouDice> {
        Self::summarise(self.frames.iter())
    }

    /// The JSON of `kinseg eval --json`:
    /// `{"threshold": t, "per_video": {"<video>": {"iou": S, "dice": S}}, "overall": {"iou": S, "dice": S},
    /// "per_frame": [{"video": v, "frame": f, "iou": x, "dice": y}]}` with
    /// `S = {"n", "mean", "std", "median", "q1", "q3", "iqr"}`.
    pub fn to_json(&self) -> Result<String> {
        #[derive(Serialize)]
        struct Doc<'a> {
            threshold: f64,
            per_video: OrderedMap<'a>,
            overall: IouDice,
            per_frame: Vec<FrameJson<'a>>,
        }
        #[derive(Serialize)]
        struct FrameJson<'a> {
            video: &'a str,
            frame: &'a str,
            iou: f64,
            dice: f64,
        }
        let per_video = self.per_video()?;
        let doc = Doc {
            threshold: self.threshold.value(),
            per_video: OrderedMap(&per_video),
            overall: self.overall()?,
            per_frame: self
                .frames
                .iter()
                .map(|f| FrameJson {
                    video: &f.video,
                    frame: &f.frame,
                    iou: f.iou,
                    dice: f.dice,
                })
                .collect(),
        };
        let mut s = serde_json::to_string_pretty(&doc)?;
        s.push('\n');
        Ok(s)
    }

    /// A one-method [`Report`] of IoU or Dice (the method column named `method`).
    pub fn report(&self, metric: EvalMetric, method: &str) -> Result<Report> {
        let frames = self
            .frames
            .iter()
            .map(|f| FrameInfo::new(f.video.clone(), f.frame.clone()))
            .collect();
        let (name, scores): (&str, Vec<f64>) = match metric {
            EvalMetric::Iou => ("IoU", self.frames.iter().map(|f| f.iou).collect()),
            EvalMetric::Dice => ("Dice", self.frames.iter().map(|f| f.dice).collect()),
        };
        let mut r = Report::new(name, frames);
        r.add_method(method, scores)?;
        Ok(r)
    }

    /// The Markdown of `kinseg eval --markdown`: the IoU table then the Dice table, per video and overall.
    pub fn to_markdown(&self, method: &str) -> Result<String> {
        let all = [Subset::all()];
        let iou = self.report(EvalMetric::Iou, method)?.table(&all)?;
        let dice = self.report(EvalMetric::Dice, method)?.table(&all)?;
        Ok(format!("{}\n{}", iou.to_markdown(), dice.to_markdown()))
    }
}

/// The two metrics of `kinseg eval`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvalMetric {
    /// Intersection over union.
    Iou,
    /// Dice.
    Dice,
}

/// Serialises `(key, value)` pairs as a JSON object in the given order.
struct OrderedMap<'a>(&'a [(String, IouDice)]);

impl Serialize for OrderedMap<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}
