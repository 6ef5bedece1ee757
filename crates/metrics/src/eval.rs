//! Evaluation of a folder of predictions against a folder of ground truths, both `<video>/<frame>.png`:
//! the library side of `kinseg eval`.
//!
//! Any list of [`Metric`]s scores the frames (`kinseg eval` defaults to [`EVAL_METRICS`]); every output names a
//! metric by its [`Metric::name`], the spelling of `kinseg compare`'s report.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use image::GrayImage;
use rayon::prelude::*;
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

use crate::confusion::{Confusion, Threshold};
use crate::error::{MetricsError, PairProblem, Result};
use crate::io::natural_cmp;
use crate::metric::{metrics_by_name, score_all_counted, Metric};
use crate::report::{FrameInfo, Report, Subset};
use crate::stats::Summary;

/// The metrics `kinseg eval` reports when none are named: IoU and Dice.
pub const EVAL_METRICS: [&str; 2] = ["iou", "dice"];

/// The metrics of [`EVAL_METRICS`], from the registry ([`metrics_by_name`]).
pub fn eval_metrics() -> Vec<Box<dyn Metric + Send + Sync>> {
    metrics_by_name(&EVAL_METRICS).expect("EVAL_METRICS are distinct names of the registry")
}

/// Scores of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameEval {
    /// Video (sub-folder) name.
    pub video: String,
    /// Frame name (file stem).
    pub frame: String,
    /// Pixel counts.
    pub counts: Confusion,
    /// One score per metric, in the order of [`Evaluation::metrics`].
    pub scores: Vec<f64>,
}

/// Per-frame scores of a whole prediction folder, frames in natural order of (video, frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// The threshold applied to predictions.
    pub threshold: Threshold,
    /// The metrics' names, distinct, in the order of every [`FrameEval::scores`].
    pub metrics: Vec<String>,
    /// One entry per frame.
    pub frames: Vec<FrameEval>,
}

/// One [`Summary`] per metric of a set of frames, in the evaluation's metric order; serialised as a JSON
/// object `{"<metric>": S, ...}` in that order.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricSummaries(pub Vec<(String, Summary)>);

impl MetricSummaries {
    /// The summary of the metric named `metric`.
    pub fn get(&self, metric: &str) -> Option<&Summary> {
        self.0.iter().find(|(m, _)| m == metric).map(|(_, s)| s)
    }
}

impl Serialize for MetricSummaries {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

/// The names of `metrics`, refused when there are none or a name repeats.
fn metric_names<M: Metric>(metrics: &[M]) -> Result<Vec<String>> {
    if metrics.is_empty() {
        return Err(MetricsError::Empty("metrics of an evaluation".into()));
    }
    let mut names: Vec<String> = Vec::with_capacity(metrics.len());
    for m in metrics {
        if names.iter().any(|n| n == m.name()) {
            return Err(MetricsError::DuplicateMetric(m.name().to_string()));
        }
        names.push(m.name().to_string());
    }
    Ok(names)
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
    Ok(kinseg_io::read_gray(path)?)
}

enum Outcome {
    Scored(Confusion, Vec<f64>),
    Sizes((u32, u32), (u32, u32)),
}

/// Scores every prediction under `pred_dir` against the ground truth of the same `<video>/<frame>.png`
/// under `gt_dir` with every metric (in order, counting each pair's pixels once: [`score_all`]), reading the
/// PNGs in parallel.
///
/// Every prediction without ground truth, ground truth without prediction and pair of different sizes is
/// collected into one [`MetricsError::Unpaired`] naming each file. No metrics, or two of the same name, is an
/// error.
///
/// [`score_all`]: crate::metric::score_all
pub fn evaluate_dirs<M: Metric + Sync>(
    pred_dir: &Path,
    gt_dir: &Path,
    threshold: Threshold,
    metrics: &[M],
) -> Result<Evaluation> {
    let names = metric_names(metrics)?;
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
            let counts = Confusion::from_images(&pred, &gt, threshold)?;
            let scores = score_all_counted(metrics, &pred, &gt, threshold, &counts)?;
            Ok(Outcome::Scored(counts, scores))
        })
        .collect();

    let mut frames = Vec::with_capacity(pairs.len());
    for ((key, p, g), outcome) in pairs.iter().zip(outcomes) {
        match outcome? {
            Outcome::Scored(counts, scores) => frames.push(FrameEval {
                video: key.0.clone(),
                frame: key.1.clone(),
                counts,
                scores,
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
    Ok(Evaluation {
        threshold,
        metrics: names,
        frames,
    })
}

impl Evaluation {
    /// An evaluation of frames given by their confusion counts, kept in the given order: every metric must
    /// have the [`Metric::score_counts`] fast path (else [`MetricsError::MetricWithoutScore`]).
    pub fn from_counts<M: Metric>(
        threshold: Threshold,
        metrics: &[M],
        frames: impl IntoIterator<Item = (String, String, Confusion)>,
    ) -> Result<Self> {
        let names = metric_names(metrics)?;
        let frames = frames
            .into_iter()
            .map(|(video, frame, counts)| {
                let scores = metrics
                    .iter()
                    .map(|m| {
                        m.score_counts(&counts)
                            .ok_or_else(|| MetricsError::MetricWithoutScore(m.name().to_string()))
                    })
                    .collect::<Result<Vec<f64>>>()?;
                Ok(FrameEval {
                    video,
                    frame,
                    counts,
                    scores,
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            threshold,
            metrics: names,
            frames,
        })
    }

    /// The position of `metric` in [`Evaluation::metrics`], or [`MetricsError::UnknownMetric`] listing them.
    pub fn metric_index(&self, metric: &str) -> Result<usize> {
        self.metrics
            .iter()
            .position(|m| m == metric)
            .ok_or_else(|| MetricsError::UnknownMetric {
                name: metric.to_string(),
                known: self.metrics.clone(),
            })
    }

    /// The per-frame scores of `metric`, in frame order.
    pub fn scores(&self, metric: &str) -> Result<Vec<f64>> {
        let k = self.metric_index(metric)?;
        self.frames.iter().map(|f| self.score_of(f, k)).collect()
    }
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

    /// Score `k` of frame `f`; a frame with fewer scores than metrics is an error naming it.
    fn score_of(&self, f: &FrameEval, k: usize) -> Result<f64> {
        f.scores
            .get(k)
            .copied()
            .ok_or_else(|| MetricsError::LengthMismatch {
                what: format!("scores of frame {}/{} vs metrics", f.video, f.frame),
                left: f.scores.len(),
                right: self.metrics.len(),
            })
    }

    fn summarise<'a>(
        &self,
        frames: impl Iterator<Item = &'a FrameEval> + Clone,
    ) -> Result<MetricSummaries> {
        let mut out = Vec::with_capacity(self.metrics.len());
        for (k, name) in self.metrics.iter().enumerate() {
            let values: Vec<f64> = frames
                .clone()
                .map(|f| self.score_of(f, k))
                .collect::<Result<_>>()?;
            out.push((name.clone(), Summary::of(&values)?));
        }
        Ok(MetricSummaries(out))
    }

    /// Summaries per video, in natural order.
    pub fn per_video(&self) -> Result<Vec<(String, MetricSummaries)>> {
        self.videos()
            .into_iter()
            .map(|v| {
                Ok((
                    v.to_string(),
                    self.summarise(self.frames.iter().filter(|f| f.video == v))?,
                ))
            })
            .collect()
    }

    /// Summaries over all frames.
    pub fn overall(&self) -> Result<MetricSummaries> {
        self.summarise(self.frames.iter())
    }

    /// The JSON of `kinseg eval --json`, with `"<m>"` each metric's name in order (e.g. `"iou"`, `"dice"`):
    /// `{"threshold": t, "per_video": {"<video>": {"<m>": S, ...}}, "overall": {"<m>": S, ...},
    /// "per_frame": [{"video": v, "frame": f, "<m>": x, ...}]}` with
    /// `S = {"n", "mean", "std", "median", "q1", "q3", "iqr"}`.
    pub fn to_json(&self) -> Result<String> {
        #[derive(Serialize)]
        struct Doc<'a> {
            threshold: f64,
            per_video: OrderedMap<'a>,
            overall: MetricSummaries,
            per_frame: Vec<FrameJson<'a>>,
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
                    metrics: &self.metrics,
                    frame: f,
                })
                .collect(),
        };
        let mut s = serde_json::to_string_pretty(&doc)?;
        s.push('\n');
        Ok(s)
    }

    /// A one-method [`Report`] of the metric named `metric` (the method column named `method`).
    pub fn report(&self, metric: &str, method: &str) -> Result<Report> {
        let scores = self.scores(metric)?;
        let frames = self
            .frames
            .iter()
            .map(|f| FrameInfo::new(f.video.clone(), f.frame.clone()))
            .collect();
        let mut r = Report::new(metric, frames);
        r.add_method(method, scores)?;
        Ok(r)
    }

    /// The Markdown of `kinseg eval --markdown`: one table per metric, in order, per video and overall.
    pub fn to_markdown(&self, method: &str) -> Result<String> {
        let all = [Subset::all()];
        let tables = self
            .metrics
            .iter()
            .map(|m| Ok(self.report(m, method)?.table(&all)?.to_markdown()))
            .collect::<Result<Vec<String>>>()?;
        Ok(tables.join("\n"))
    }
}

/// One frame of the JSON: `{"video", "frame", "<metric>": score, ...}`.
struct FrameJson<'a> {
    metrics: &'a [String],
    frame: &'a FrameEval,
}

impl Serialize for FrameJson<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(2 + self.metrics.len()))?;
        map.serialize_entry("video", &self.frame.video)?;
        map.serialize_entry("frame", &self.frame.frame)?;
        for (name, score) in self.metrics.iter().zip(&self.frame.scores) {
            map.serialize_entry(name, score)?;
        }
        map.end()
    }
}

/// Serialises `(key, value)` pairs as a JSON object in the given order.
struct OrderedMap<'a>(&'a [(String, MetricSummaries)]);

impl Serialize for OrderedMap<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}
