//! The paper's comparison as a pipeline of the four plug-in traits: every [`Segmenter`] of an [`Experiment`]
//! runs on the same test videos, clean and with seeded fBm smoke; every [`Metric`] scores every frame against
//! the ground truth at its own resolution; one [`Report`] per metric holds the per-frame scores with their
//! subset flags (smoke, occluded), ready for the paper's Table 1 ([`Report::table`]), box plots and paired tests.
//!
//! Predictions are made the way `kinseg predict` makes them: each network sees the frame cropped and resized to
//! its input size (frames Catmull–Rom, masks nearest), and its probabilities are resized back bilinearly into
//! the crop (0 outside it), quantised to 8 bits and binarised at the threshold, so a compare run and
//! `predict` + `eval` give the same numbers.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use image::{imageops, GrayImage, Luma, RgbImage};
use kinseg_data::{
    add_smoke, frame_seed, load_ground_truth, read_rgb, resample, Crop, DataError, FrameRecord,
    Preprocess, SimMaskSource, Video,
};
use kinseg_metrics::{
    overlay_grid, score_all, FrameInfo, GridOptions, Metric, MetricsError, Report, Threshold,
};
use kinseg_model::{ModelError, Segmenter, SimOnly};
use rayon::prelude::*;

/// What can go wrong in an experiment.
#[derive(Debug, thiserror::Error)]
pub enum ExperimentError {
    /// A network failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// A dataset file could not be read.
    #[error(transparent)]
    Data(#[from] DataError),
    /// Scores or plots failed.
    #[error(transparent)]
    Metrics(#[from] MetricsError),
    /// Rendering the simulated masks failed.
    #[error(transparent)]
    Render(#[from] kinseg_render::RenderError),
    /// Reading or checking kinematics failed.
    #[error(transparent)]
    Kinematics(#[from] kinseg_kinematics::KinematicsError),
    /// Inconsistent inputs or settings.
    #[error("{0}")]
    Invalid(String),
}

/// Result of this module.
pub type Result<T> = std::result::Result<T, ExperimentError>;

/// The size a method sees its input at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InputSize {
    /// The frame as recorded (the sim-only baseline: its mask is already at the ground truth's resolution).
    Native,
    /// Cropped (the video's crop, [`Video::crop`]) and resized to `height × width` (networks, and the
    /// sim-only baseline at the networks' size).
    Resized {
        /// Rows.
        height: u32,
        /// Columns.
        width: u32,
    },
}

impl InputSize {
    /// The size `seg` sees its input at: [`Segmenter::input_size`] when it has one (a network: the size it was
    /// trained at), the frame as recorded otherwise (the sim-only baseline).
    pub fn of(seg: &dyn Segmenter) -> Self {
        match seg.input_size() {
            Some((height, width)) => Self::Resized { height, width },
            None => Self::Native,
        }
    }
}

/// Progress of a counted stage of work (the frames of a test run), shown by the caller: the CLI draws a bar, a
/// library user may log or ignore it (every method does nothing by default).
pub trait StageProgress {
    /// A stage begins ("test", "noise 5 mm"), of `total` steps (frames).
    fn stage_start(&mut self, _label: &str, _total: u64) {}
    /// `n` more steps of the current stage are done.
    fn stage_advance(&self, _n: u64) {}
    /// The current stage ends.
    fn stage_end(&mut self) {}
}

/// Progress that shows nothing.
impl StageProgress for () {}

/// The smoke added to every test frame of the smoke condition (SPEC §4, seeded per frame by name).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmokeSpec {
    /// Run seed.
    pub seed: u64,
    /// Blend intensity.
    pub alpha: f64,
}

/// A test condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Condition {
    /// The frames as recorded.
    Clean,
    /// With fBm smoke.
    Smoke,
}

impl Condition {
    /// "clean" or "smoke".
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Clean => "clean",
            Self::Smoke => "smoke",
        }
    }
}

/// Every method on the same frames, scored by every metric.
pub struct Experiment {
    /// The methods, in report column order; each sees its input at [`InputSize::of`] it.
    pub methods: Vec<Box<dyn Segmenter>>,
    /// The metrics; one report each.
    pub metrics: Vec<Box<dyn Metric + Send + Sync>>,
    /// Smoke for the second condition; `None` runs the clean condition only.
    pub smoke: Option<SmokeSpec>,
    /// Probability threshold (SPEC §5: 0.3).
    pub threshold: Threshold,
    /// Frames per forward pass.
    pub batch: usize,
    /// The method every other one is tested against (the dual network), when present.
    pub reference: Option<String>,
    /// Draw one overlay figure per test video and condition.
    pub overlays: bool,
    /// Run only this condition (`None`: the clean one and, with `smoke`, the smoky one).
    pub only: Option<Condition>,
    /// Add the [`ORACLE`] row: the ground truth itself sent through the networks' path at this input size
    /// (H×W: nearest down into the crop, bilinear back, 8 bits, the threshold), the protocol's ceiling.
    pub oracle: Option<(u32, u32)>,
    /// The network inputs of earlier runs, reused by later ones ([`InputCache`]; `InputCache::default()` for a
    /// fresh one). Runs on other masks ([`Experiment::rerun_sim_methods`]) share it.
    pub inputs: InputCache,
}

/// Network inputs prepared once and reused by later runs of an experiment: the frames of every batch cropped,
/// resized to a method's input size and, in the smoky condition, smoked. The noise study and the mask-reliance
/// rows run the sim-mask methods again on the same frames under the same conditions, with other masks only, so
/// decoding, smoke and resizing are done once instead of once per run. The reuse cannot change a score: the
/// preparation is deterministic, and entries are keyed by the frames' files, the condition and its smoke, the
/// input size and the crop. The cache stops taking entries at its budget ([`InputCache::DEFAULT_BUDGET_BYTES`]
/// unless made [`InputCache::with_budget`]); batches beyond it are prepared again each run.
#[derive(Clone, Default)]
pub struct InputCache {
    inner: Arc<Mutex<CacheInner>>,
}

struct CacheInner {
    entries: HashMap<InputKey, Arc<PreparedFrames<'static>>>,
    bytes: usize,
    budget: usize,
}

impl Default for CacheInner {
    fn default() -> Self {
        Self {
            entries: HashMap::new(),
            bytes: 0,
            budget: InputCache::DEFAULT_BUDGET_BYTES,
        }
    }
}

#[derive(PartialEq, Eq, Hash)]
struct InputKey {
    frames: Vec<PathBuf>,
    condition: Condition,
    /// The smoke's seed and the bits of its intensity, in the smoky condition.
    smoke: Option<(u64, u64)>,
    input: InputSize,
    crop: Option<(u32, u32, u32, u32)>,
}

impl InputCache {
    /// The most bytes of prepared frames kept by default (1 GiB; the README command's 160 test frames take
    /// 20 MB at 128×160 in both conditions).
    pub const DEFAULT_BUDGET_BYTES: usize = 1 << 30;

    /// An empty cache that keeps at most `bytes` of prepared frames (0: none, every run prepares its own).
    pub fn with_budget(bytes: usize) -> Self {
        Self {
            inner: Arc::new(Mutex::new(CacheInner {
                budget: bytes,
                ..CacheInner::default()
            })),
        }
    }

    fn get(&self, key: &InputKey) -> Option<Arc<PreparedFrames<'static>>> {
        let inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        inner.entries.get(key).cloned()
    }

    fn put(&self, key: InputKey, frames: &Arc<PreparedFrames<'static>>) {
        let mut inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        let bytes = frames.bytes();
        if inner.bytes + bytes <= inner.budget {
            inner.bytes += bytes;
            inner.entries.insert(key, Arc::clone(frames));
        }
    }

    /// Bytes of prepared frames held.
    pub fn bytes(&self) -> usize {
        self.inner.lock().unwrap_or_else(|e| e.into_inner()).bytes
    }

    /// Batches held (one per batch of frames, condition and input size).
    pub fn len(&self) -> usize {
        self.inner
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .entries
            .len()
    }

    /// Whether no batch is held.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

impl std::fmt::Debug for InputCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let inner = self.inner.lock().unwrap_or_else(|e| e.into_inner());
        f.debug_struct("InputCache")
            .field("entries", &inner.entries.len())
            .field("bytes", &inner.bytes)
            .finish()
    }
}

/// A source of simulated masks made on demand (one run of [`Experiment::rerun_sim_methods`]).
pub type SimSourceFn<'a> = dyn Fn() -> Result<Box<dyn SimMaskSource>> + 'a;

/// The name of the oracle row ([`Experiment::oracle`]).
pub const ORACLE: &str = "oracle";

impl std::fmt::Debug for Experiment {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Experiment")
            .field(
                "methods",
                &self
                    .methods
                    .iter()
                    .map(|m| (m.name(), InputSize::of(m.as_ref())))
                    .collect::<Vec<_>>(),
            )
            .field(
                "metrics",
                &self.metrics.iter().map(|m| m.name()).collect::<Vec<_>>(),
            )
            .field("smoke", &self.smoke)
            .field("threshold", &self.threshold)
            .field("batch", &self.batch)
            .field("reference", &self.reference)
            .field("overlays", &self.overlays)
            .field("only", &self.only)
            .field("oracle", &self.oracle)
            .field("inputs", &self.inputs)
            .finish()
    }
}

/// The outcome of [`Experiment::run`].
#[derive(Debug)]
pub struct Outcome {
    /// One report per metric (frames: every clean frame, then every smoky one).
    pub reports: Vec<Report>,
    /// Overlay figures by (video, condition): the frame with the ground truth (green) and each method's mask
    /// (red), one panel per method at half the frame's resolution or more, in a grid, with the frame's name
    /// ([`overlay_grid`]).
    pub overlays: BTreeMap<(String, Condition), RgbImage>,
}

impl Outcome {
    /// The report of `metric`.
    pub fn report(&self, metric: &str) -> Option<&Report> {
        self.reports.iter().find(|r| r.metric() == metric)
    }
}

/// Probability maps of `seg` for raw `frames` (and raw simulated masks) of a video whose crop is `crop`
/// ([`Video::crop`]), as 8-bit images of `gt_size` (width, height): the input is preprocessed to
/// [`InputSize::of`] `seg`, the output resized back into the crop (0 outside it).
pub fn predict_at_ground_truth(
    seg: &dyn Segmenter,
    frames: &[RgbImage],
    sims: Option<&[GrayImage]>,
    gt_size: (u32, u32),
    crop: Option<Crop>,
) -> Result<Vec<GrayImage>> {
    let sims = if seg.needs_sim_mask() { sims } else { None };
    let batch = PreparedBatch::new(InputSize::of(seg), frames, sims, crop)?;
    batch.predict(seg, gt_size)
}

/// The frames of a batch as the methods of one [`InputSize`] see them (Catmull–Rom inside the video's crop),
/// prepared once for every method of that size, and kept by the [`InputCache`] for later runs (owned there;
/// native frames are borrowed from the caller otherwise).
struct PreparedFrames<'a> {
    frames: Cow<'a, [RgbImage]>,
    /// The raw frames' size (width, height).
    frame_size: (u32, u32),
    /// Where a method's output goes back into the frame (x, y, width, height); `None` for native input (the
    /// output is resized to the ground truth as a whole).
    crop: Option<(u32, u32, u32, u32)>,
    /// The preprocessing of the masks to match (`None`: native).
    pre: Option<Preprocess>,
}

impl<'a> PreparedFrames<'a> {
    fn new(input: InputSize, frames: &'a [RgbImage], crop: Option<Crop>) -> Result<Self> {
        let frame_size = frames.first().map_or((0, 0), |f| f.dimensions());
        let (fw, fh) = frame_size;
        Ok(match input {
            InputSize::Native => Self {
                frames: Cow::Borrowed(frames),
                frame_size,
                crop: None,
                pre: None,
            },
            InputSize::Resized { height, width } => {
                let pre = Preprocess {
                    crop,
                    height,
                    width,
                };
                let small: Vec<RgbImage> = frames
                    .par_iter()
                    .map(|f| pre.frame(f))
                    .collect::<std::result::Result<_, _>>()?;
                Self {
                    frames: Cow::Owned(small),
                    frame_size,
                    crop: Some(match pre.crop {
                        Some(c) => (c.x, c.y, c.width, c.height),
                        None => (0, 0, fw, fh),
                    }),
                    pre: Some(pre),
                }
            }
        })
    }

    /// The same frames, owned (a copy of borrowed native frames), to keep in the cache.
    fn into_owned(self) -> PreparedFrames<'static> {
        PreparedFrames {
            frames: Cow::Owned(self.frames.into_owned()),
            frame_size: self.frame_size,
            crop: self.crop,
            pre: self.pre,
        }
    }

    fn bytes(&self) -> usize {
        self.frames.iter().map(|f| f.as_raw().len()).sum()
    }
}

/// A batch's prepared frames with the simulated masks of this run, resized to match (nearest).
struct PreparedBatch<'a> {
    frames: Arc<PreparedFrames<'a>>,
    sims: Option<Cow<'a, [GrayImage]>>,
}

impl<'a> PreparedBatch<'a> {
    fn new(
        input: InputSize,
        frames: &'a [RgbImage],
        sims: Option<&'a [GrayImage]>,
        crop: Option<Crop>,
    ) -> Result<Self> {
        Self::with_frames(Arc::new(PreparedFrames::new(input, frames, crop)?), sims)
    }

    fn with_frames(frames: Arc<PreparedFrames<'a>>, sims: Option<&'a [GrayImage]>) -> Result<Self> {
        let sims = match (frames.pre, sims) {
            (_, None) => None,
            (None, Some(s)) => Some(Cow::Borrowed(s)),
            (Some(pre), Some(s)) => Some(Cow::Owned(
                s.par_iter()
                    .map(|m| pre.mask(m))
                    .collect::<std::result::Result<Vec<_>, _>>()?,
            )),
        };
        Ok(Self { frames, sims })
    }

    /// `seg`'s probability maps of this batch as 8-bit images of `gt_size` (width, height).
    fn predict(&self, seg: &dyn Segmenter, gt_size: (u32, u32)) -> Result<Vec<GrayImage>> {
        if self.frames.frames.is_empty() {
            return Ok(Vec::new());
        }
        let sims = if seg.needs_sim_mask() {
            Some(self.sims.as_deref().ok_or_else(|| {
                ExperimentError::Invalid(format!("{} needs the simulated masks", seg.name()))
            })?)
        } else {
            None
        };
        let (gw, gh) = gt_size;
        let Some((cx, cy, cw, ch)) = self.frames.crop else {
            let probs = seg.predict(&self.frames.frames, sims)?;
            return Ok(probs
                .par_iter()
                .map(|p| {
                    let g = kinseg_model::train::to_gray(p);
                    if g.dimensions() == (gw, gh) {
                        g
                    } else {
                        resample::resize_gray(&g, gw, gh, resample::Filter::Triangle)
                    }
                })
                .collect());
        };
        let probs = seg.predict(&self.frames.frames, sims)?;
        // The crop is in frame pixels; the ground truth may differ in size only if the dataset is broken.
        let (fw, fh) = self.frames.frame_size;
        if (gw, gh) != (fw, fh) {
            return Err(ExperimentError::Invalid(format!(
                "ground truth {gw}×{gh} and frame {fw}×{fh} differ in size"
            )));
        }
        Ok(probs
            .par_iter()
            .map(|p| {
                let g = kinseg_model::train::to_gray(p);
                let inside = if g.dimensions() == (cw, ch) {
                    g
                } else {
                    resample::resize_gray(&g, cw, ch, resample::Filter::Triangle)
                };
                if (cx, cy, cw, ch) == (0, 0, gw, gh) {
                    return inside;
                }
                let mut full = GrayImage::from_pixel(gw, gh, Luma([0]));
                imageops::replace(&mut full, &inside, i64::from(cx), i64::from(cy));
                full
            })
            .collect())
    }
}

/// Per-frame occlusion flags of a video (tools overlapping, or a tool cut by the image border) from the
/// video's `meta.csv` (written by `kinseg synth`) when `dataset_root/<video>/meta.csv` exists; `None`
/// otherwise, and [`Experiment::run`] judges each frame from its ground truth as it reads it
/// ([`touches_border`]: overlaps cannot be seen in a binary mask).
pub fn occlusion_flags(
    dataset_root: &Path,
    video: &Video,
) -> Result<Option<BTreeMap<String, bool>>> {
    let meta = dataset_root.join(&video.name).join("meta.csv");
    if meta.is_file() {
        let text = std::fs::read_to_string(&meta).map_err(|e| {
            ExperimentError::Invalid(format!("{}: cannot read: {e}", meta.display()))
        })?;
        let mut flags = BTreeMap::new();
        for (i, line) in text.lines().enumerate().skip(1) {
            let cols: Vec<&str> = line.split(',').collect();
            let bad = || {
                ExperimentError::Invalid(format!(
                    "{} line {}: expected frame,tools_overlap,cut_by_border,tool_pixels with 0/1 flags, got {line:?}",
                    meta.display(),
                    i + 1
                ))
            };
            if cols.len() != 4 {
                return Err(bad());
            }
            let flag = |s: &str| match s.trim() {
                "0" => Ok(false),
                "1" => Ok(true),
                _ => Err(bad()),
            };
            flags.insert(cols[0].trim().to_string(), flag(cols[1])? || flag(cols[2])?);
        }
        return Ok(Some(flags));
    }
    Ok(None)
}

/// Whether a mask has a tool pixel on the border of `crop` (its video's, [`Video::crop`]; `None`: the image).
pub fn touches_border(gt: &GrayImage, crop: Option<Crop>) -> bool {
    let (w, h) = gt.dimensions();
    let (x0, y0, cw, ch) = match crop {
        Some(c) => (c.x, c.y, c.width, c.height),
        None => (0, 0, w, h),
    };
    if cw == 0 || ch == 0 {
        return false;
    }
    let (x1, y1) = ((x0 + cw - 1).min(w - 1), (y0 + ch - 1).min(h - 1));
    let on = |x: u32, y: u32| gt.get_pixel(x, y).0[0] >= 128;
    (x0..=x1).any(|x| on(x, y0) || on(x, y1)) || (y0..=y1).any(|y| on(x0, y) || on(x1, y))
}

/// Scores of one condition, filled video by video.
#[derive(Default)]
struct Scores {
    frames: Vec<FrameInfo>,
    /// [metric][method] → per-frame scores.
    values: Vec<Vec<Vec<f64>>>,
}

/// A batch's raw frames, decoded on first use, and smoked on first use of the smoky condition.
struct ChunkFrames<'c> {
    chunk: &'c [FrameRecord],
    smoke: Option<SmokeSpec>,
    clean: Option<Vec<RgbImage>>,
    smoky: Option<Vec<RgbImage>>,
}

impl ChunkFrames<'_> {
    fn get(&mut self, condition: Condition) -> Result<&[RgbImage]> {
        if self.clean.is_none() {
            let decoded = self
                .chunk
                .par_iter()
                .map(|r| read_rgb(&r.frame))
                .collect::<std::result::Result<Vec<_>, _>>()?;
            self.clean = Some(decoded);
        }
        let clean = self.clean.as_deref().unwrap_or_default();
        match (condition, self.smoke) {
            (Condition::Smoke, Some(s)) => {
                if self.smoky.is_none() {
                    let mut f = clean.to_vec();
                    f.par_iter_mut()
                        .zip(self.chunk.par_iter())
                        .try_for_each(|(img, rec)| {
                            add_smoke(img, frame_seed(s.seed, &rec.name), s.alpha)
                        })?;
                    self.smoky = Some(f);
                }
                Ok(self.smoky.as_deref().unwrap_or_default())
            }
            _ => Ok(clean),
        }
    }
}

/// The methods an [`Experiment`] keeps while its sim-mask methods are lent to another run
/// ([`Experiment::lend_sim_methods`]), and their order, to give every method back in place.
pub(crate) struct MethodLoan {
    order: Vec<String>,
    kept: Vec<Box<dyn Segmenter>>,
}

impl MethodLoan {
    /// Puts `lent` and the kept methods back into `exp`, in the order they had before the loan.
    pub(crate) fn give_back(self, exp: &mut Experiment, lent: Vec<Box<dyn Segmenter>>) {
        let mut back = lent;
        back.extend(self.kept);
        back.sort_by_key(|m| {
            self.order
                .iter()
                .position(|n| n == m.name())
                .unwrap_or(usize::MAX)
        });
        exp.methods = back;
    }
}

impl Experiment {
    /// Takes the methods that need simulated masks out of the experiment, to run them on other masks; the
    /// [`MethodLoan`] gives them (and the others, which wait in it) back in their order.
    pub(crate) fn lend_sim_methods(&mut self) -> (Vec<Box<dyn Segmenter>>, MethodLoan) {
        let order = self.methods.iter().map(|m| m.name().to_string()).collect();
        let (lent, kept) = std::mem::take(&mut self.methods)
            .into_iter()
            .partition(|m| m.needs_sim_mask());
        (lent, MethodLoan { order, kept })
    }

    /// Runs the methods that need simulated masks again on `videos` (of the dataset at `dataset_root`), once per
    /// entry of `runs` (a progress label and the masks' source), and returns per run the `metric` report of
    /// `base` (this experiment's own reports of the same videos) with those methods' scores replaced by the new
    /// ones; the other methods (and the oracle) keep theirs. The methods and the metric are lent to the runs and
    /// given back in their order, also on error.
    pub fn rerun_sim_methods<P: StageProgress + ?Sized>(
        &mut self,
        metric: &str,
        base: &[Report],
        dataset_root: &Path,
        videos: &[&Video],
        runs: &[(String, &SimSourceFn<'_>)],
        progress: &mut P,
    ) -> Result<Vec<Report>> {
        let internal = |what: &str| ExperimentError::Invalid(format!("internal: {what}"));
        let main = base
            .iter()
            .find(|r| r.metric() == metric)
            .ok_or_else(|| internal(&format!("the {metric} report is missing")))?;
        let metric_at = self
            .metrics
            .iter()
            .position(|m| m.name() == metric)
            .ok_or_else(|| {
                ExperimentError::Invalid(format!("the experiment has no metric {metric:?}"))
            })?;
        let (with_sim, loan) = self.lend_sim_methods();
        let sim_names: Vec<String> = with_sim.iter().map(|m| m.name().to_string()).collect();
        let names: Vec<String> = main.method_names().iter().map(|s| s.to_string()).collect();
        let mut sub = Experiment {
            methods: with_sim,
            metrics: vec![self.metrics.remove(metric_at)],
            smoke: self.smoke,
            threshold: self.threshold,
            batch: self.batch,
            reference: None,
            overlays: false,
            only: self.only,
            oracle: None,
            inputs: self.inputs.clone(),
        };
        let mut reports = Vec::with_capacity(runs.len());
        let result = (|| -> Result<()> {
            for (label, source) in runs {
                if sub.methods.is_empty() {
                    reports.push(main.clone());
                    continue;
                }
                let n: usize = videos.iter().map(|v| v.frames.len()).sum();
                progress.stage_start(label, n as u64);
                let sims = source()?;
                let out = {
                    let p: &P = &*progress;
                    sub.run(dataset_root, videos, sims.as_ref(), &|k| p.stage_advance(k))?
                };
                progress.stage_end();
                let r = out
                    .report(metric)
                    .ok_or_else(|| internal(&format!("the {label} run has no {metric} report")))?;
                if r.frames() != main.frames() {
                    return Err(internal(&format!(
                        "the {label} run saw other frames than the main run"
                    )));
                }
                let mut merged = Report::new(metric, main.frames().to_vec());
                for name in &names {
                    let scores = if sim_names.contains(name) {
                        r.scores(name)
                    } else {
                        main.scores(name)
                    }
                    .ok_or_else(|| internal(&format!("no scores of {name}")))?;
                    merged.add_method(name.clone(), scores.to_vec())?;
                }
                reports.push(merged);
            }
            Ok(())
        })();
        loan.give_back(self, std::mem::take(&mut sub.methods));
        if let Some(m) = sub.metrics.pop() {
            self.metrics.insert(metric_at, m);
        }
        result?;
        Ok(reports)
    }

    /// The frames of `raw`'s batch under `condition` as methods of `input` see them: from the cache, or
    /// prepared (and then cached).
    fn prepared(
        &self,
        raw: &mut ChunkFrames<'_>,
        condition: Condition,
        input: InputSize,
        crop: Option<Crop>,
    ) -> Result<Arc<PreparedFrames<'static>>> {
        let key = InputKey {
            frames: raw.chunk.iter().map(|r| r.frame.clone()).collect(),
            condition,
            smoke: match (condition, raw.smoke) {
                (Condition::Smoke, Some(s)) => Some((s.seed, s.alpha.to_bits())),
                _ => None,
            },
            input,
            crop: crop.map(|c| (c.x, c.y, c.width, c.height)),
        };
        if let Some(hit) = self.inputs.get(&key) {
            return Ok(hit);
        }
        let frames = Arc::new(PreparedFrames::new(input, raw.get(condition)?, crop)?.into_owned());
        self.inputs.put(key, &frames);
        Ok(frames)
    }

    /// The conditions this experiment runs.
    pub fn conditions(&self) -> Vec<Condition> {
        let mut c = vec![Condition::Clean];
        if self.smoke.is_some() {
            c.push(Condition::Smoke);
        }
        if let Some(only) = self.only {
            c.retain(|&k| k == only);
        }
        c
    }

    /// Runs every method on `videos` (from the dataset at `dataset_root`) under every condition, with
    /// simulated masks from `sims` (e.g. [`kinseg_data::SimulationFiles`], or [`kinseg_data::RenderedSimulation`]
    /// with a [`kinseg_kinematics::RigAdjustment`] such as the noise study's), asked for batch by batch and only
    /// when a method needs them; `progress` is called with the number of frames done per batch.
    pub fn run(
        &self,
        dataset_root: &Path,
        videos: &[&Video],
        sims: &dyn SimMaskSource,
        progress: &dyn Fn(u64),
    ) -> Result<Outcome> {
        if self.methods.is_empty() || self.metrics.is_empty() {
            return Err(ExperimentError::Invalid(
                "an experiment needs at least one method and one metric".into(),
            ));
        }
        if self.batch == 0 {
            return Err(ExperimentError::Invalid(
                "batch size 0: expected at least 1".into(),
            ));
        }
        let needs_sim = self.methods.iter().any(|m| m.needs_sim_mask());
        // The rows: every method, then the oracle.
        let mut rows: Vec<&str> = self.methods.iter().map(|m| m.name()).collect();
        if self.oracle.is_some() {
            rows.push(ORACLE);
        }
        let conditions = self.conditions();
        let mut scores: Vec<Scores> = conditions
            .iter()
            .map(|_| Scores {
                frames: Vec::new(),
                values: vec![vec![Vec::new(); rows.len()]; self.metrics.len()],
            })
            .collect();
        let mut overlays = BTreeMap::new();
        for video in videos {
            if video.frames.is_empty() {
                return Err(ExperimentError::Invalid(format!(
                    "video {} has no frames",
                    video.name
                )));
            }
            let occluded = occlusion_flags(dataset_root, video)?;
            let mut masks = if needs_sim {
                let m = sims.for_video(video)?;
                if m.num_frames() != video.frames.len() {
                    return Err(ExperimentError::Invalid(format!(
                        "video {}: {} simulated masks for {} frames",
                        video.name,
                        m.num_frames(),
                        video.frames.len()
                    )));
                }
                Some(m)
            } else {
                None
            };
            let mut sim_batch: Vec<GrayImage> = Vec::new();
            let overlay_at = video.frames.len() / 2;
            for (c0, chunk) in video.frames.chunks(self.batch).enumerate() {
                let first = c0 * self.batch;
                // Per frame in parallel (decoding, smoke, resizing, scoring), collected in frame order.
                let gts: Vec<GrayImage> = chunk
                    .par_iter()
                    .map(load_ground_truth)
                    .collect::<std::result::Result<_, _>>()?;
                let sim_masks: Option<&[GrayImage]> = match &mut masks {
                    Some(m) => {
                        m.masks_into(first..first + chunk.len(), &mut sim_batch)?;
                        Some(sim_batch.as_slice())
                    }
                    None => None,
                };
                let gt_size = gts[0].dimensions();
                if let Some(bad) = gts.iter().position(|g| g.dimensions() != gt_size) {
                    return Err(ExperimentError::Invalid(format!(
                        "video {}: ground truth of frame {} is {}×{}, others {}×{}",
                        video.name,
                        chunk[bad].name,
                        gts[bad].width(),
                        gts[bad].height(),
                        gt_size.0,
                        gt_size.1
                    )));
                }
                // The raw frames, decoded (and smoked) only when a batch is not in the cache or for overlays.
                let mut raw = ChunkFrames {
                    chunk,
                    smoke: self.smoke,
                    clean: None,
                    smoky: None,
                };
                for (ci, &condition) in conditions.iter().enumerate() {
                    let mut preds = Vec::with_capacity(self.methods.len());
                    // Each input size's frames and masks are prepared once, for every method of that size.
                    let mut prepared: Vec<(InputSize, PreparedBatch)> = Vec::new();
                    for m in &self.methods {
                        let input = InputSize::of(m.as_ref());
                        let at = match prepared.iter().position(|(i, _)| *i == input) {
                            Some(at) => at,
                            None => {
                                let frames =
                                    self.prepared(&mut raw, condition, input, video.crop)?;
                                prepared
                                    .push((input, PreparedBatch::with_frames(frames, sim_masks)?));
                                prepared.len() - 1
                            }
                        };
                        preds.push(prepared[at].1.predict(m.as_ref(), gt_size)?);
                    }
                    if let Some((height, width)) = self.oracle {
                        let oracle = SimOnly::at(height, width);
                        let input = InputSize::of(&oracle);
                        let frames = self.prepared(&mut raw, condition, input, video.crop)?;
                        let batch = PreparedBatch::with_frames(frames, Some(&gts))?;
                        preds.push(batch.predict(&oracle, gt_size)?);
                    }
                    // scored[k][mi]: frame k's scores of method mi, one per metric.
                    let (metrics, threshold) = (&self.metrics, self.threshold);
                    let scored: Vec<Vec<Vec<f64>>> = gts
                        .par_iter()
                        .enumerate()
                        .map(|(k, gt)| {
                            preds
                                .iter()
                                .map(|p| score_all(metrics, &p[k], gt, threshold))
                                .collect::<std::result::Result<Vec<_>, _>>()
                        })
                        .collect::<std::result::Result<_, _>>()?;
                    let sc = &mut scores[ci];
                    for (k, ((rec, gt), frame_scores)) in
                        chunk.iter().zip(&gts).zip(scored).enumerate()
                    {
                        sc.frames.push(
                            FrameInfo::new(&video.name, &rec.name)
                                .with_smoke(condition == Condition::Smoke)
                                .with_occluded(match &occluded {
                                    Some(flags) => flags.get(&rec.name).copied().unwrap_or(false),
                                    None => touches_border(gt, video.crop),
                                }),
                        );
                        for (mi, method_scores) in frame_scores.into_iter().enumerate() {
                            for (ki, score) in method_scores.into_iter().enumerate() {
                                sc.values[ki][mi].push(score);
                            }
                        }
                        if self.overlays && first + k == overlay_at {
                            let panels: Vec<(&str, &GrayImage)> = self
                                .methods
                                .iter()
                                .zip(&preds)
                                .map(|(m, p)| (m.name(), &p[k]))
                                .collect();
                            let frames = raw.get(condition)?;
                            overlays.insert(
                                (video.name.clone(), condition),
                                overlay_grid(
                                    &frames[k],
                                    gt,
                                    &panels,
                                    &format!(
                                        "{} · frame {} · {}",
                                        video.name,
                                        chunk[k].name,
                                        condition.as_str()
                                    ),
                                    &GridOptions {
                                        threshold: self.threshold,
                                        ..GridOptions::default()
                                    },
                                )?,
                            );
                        }
                    }
                }
                progress(chunk.len() as u64);
            }
        }
        let frames: Vec<FrameInfo> = scores.iter().flat_map(|s| s.frames.clone()).collect();
        let mut reports = Vec::with_capacity(self.metrics.len());
        for (ki, metric) in self.metrics.iter().enumerate() {
            let mut report = Report::new(metric.name(), frames.clone());
            for (mi, name) in rows.iter().enumerate() {
                let v: Vec<f64> = scores
                    .iter()
                    .flat_map(|s| s.values[ki][mi].iter().copied())
                    .collect();
                report.add_method(*name, v)?;
            }
            if let Some(r) = &self.reference {
                if self.methods.iter().any(|m| m.name() == r) {
                    report.set_reference(r)?;
                }
            }
            reports.push(report);
        }
        Ok(Outcome { reports, overlays })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinseg_model::ProbabilityMap;

    /// A method that reads both inputs: the probability of tool rises where the frame is dark (the synthetic
    /// tools are darker than tissue) and, when it uses masks, where the simulated mask is set; at a resized
    /// input.
    struct DarkOrMask {
        name: &'static str,
        size: (u32, u32),
        uses_mask: bool,
    }

    impl Segmenter for DarkOrMask {
        fn name(&self) -> &str {
            self.name
        }
        fn needs_sim_mask(&self) -> bool {
            self.uses_mask
        }
        fn input_size(&self) -> Option<(u32, u32)> {
            Some(self.size)
        }
        fn predict(
            &self,
            frames: &[RgbImage],
            sims: Option<&[GrayImage]>,
        ) -> kinseg_model::Result<Vec<ProbabilityMap>> {
            Ok(frames
                .iter()
                .enumerate()
                .map(|(i, f)| {
                    ProbabilityMap::from_fn(f.width(), f.height(), |x, y| {
                        let p = f.get_pixel(x, y).0;
                        let dark = 1.0 - p.iter().map(|&c| f32::from(c)).sum::<f32>() / 765.0;
                        let p = match sims {
                            Some(s) => {
                                0.5 * dark + 0.5 * f32::from(s[i].get_pixel(x, y).0[0]) / 255.0
                            }
                            None => dark,
                        };
                        Luma([p.clamp(0.0, 1.0)])
                    })
                })
                .collect())
        }
    }

    fn cached_experiment(inputs: InputCache) -> Experiment {
        Experiment {
            methods: vec![
                Box::new(DarkOrMask {
                    name: "with-mask",
                    size: (64, 80),
                    uses_mask: true,
                }),
                Box::new(DarkOrMask {
                    name: "image-only",
                    size: (32, 40),
                    uses_mask: false,
                }),
            ],
            metrics: vec![kinseg_metrics::metric_by_name("iou").unwrap()],
            smoke: Some(SmokeSpec {
                seed: 3,
                alpha: 0.6,
            }),
            threshold: Threshold::new(0.3).unwrap(),
            batch: 2,
            reference: None,
            overlays: false,
            only: None,
            oracle: Some((64, 80)),
            inputs,
        }
    }

    #[test]
    fn cached_inputs_give_the_scores_of_inputs_prepared_afresh() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("data");
        let cfg = kinseg_data::SynthConfig {
            videos: 3,
            frames: 3,
            width: 160,
            height: 128,
            seed: 2,
            ..kinseg_data::SynthConfig::default()
        };
        kinseg_data::generate(&data, &cfg, Default::default(), &|| {}).unwrap();
        let ds = kinseg_data::Dataset::open(&data).unwrap();
        let test: Vec<&Video> = ds.split(kinseg_data::Split::Test).collect();
        let frames: usize = test.iter().map(|v| v.frames.len()).sum();
        let run = |exp: &Experiment| {
            exp.run(&data, &test, &kinseg_data::SimulationFiles, &|_| {})
                .unwrap()
                .reports
        };

        // Nothing cached: every run prepares its own inputs.
        let none = cached_experiment(InputCache::with_budget(0));
        let fresh = run(&none);
        assert!(none.inputs.is_empty());
        assert_eq!(none.inputs.bytes(), 0);

        // Cached: the first run fills the cache (two batches of two frames or fewer per video, two conditions,
        // two input sizes: the oracle shares 64×80), the second reads it and adds nothing.
        let exp = cached_experiment(InputCache::default());
        let first = run(&exp);
        let batches: usize = test.iter().map(|v| v.frames.len().div_ceil(2)).sum();
        assert_eq!(exp.inputs.len(), batches * 2 * 2);
        let per_condition = frames * (64 * 80 * 3 + 32 * 40 * 3);
        assert_eq!(exp.inputs.bytes(), 2 * per_condition);
        let second = run(&exp);
        assert_eq!(exp.inputs.len(), batches * 2 * 2);
        assert_eq!(first, fresh);
        assert_eq!(second, fresh);
        // The scores are not trivial: the frames and the masks both matter, and smoke changes them.
        let scores = fresh[0].scores("image-only").unwrap();
        assert_eq!(scores.len(), 2 * frames);
        assert_ne!(
            &scores[..frames],
            &scores[frames..],
            "smoke changes the image-only scores"
        );
        assert_ne!(fresh[0].scores("with-mask"), fresh[0].scores("image-only"));
        assert!(scores.iter().all(|&v| v > 0.0 && v < 1.0), "{scores:?}");
    }

    #[test]
    fn border_contact_is_judged_inside_the_crop() {
        // 720×576 frames are cropped to 648×518 at (36, 29): a tool pixel at x = 36 touches the crop's left
        // border, one at x = 35 (outside the crop) and one at x = 37 (inside, off the border) do not.
        let mut gt = GrayImage::new(720, 576);
        gt.put_pixel(35, 300, Luma([255]));
        gt.put_pixel(37, 300, Luma([255]));
        let crop = Some(kinseg_data::DVRK_SD_CROP);
        assert!(!touches_border(&gt, crop));
        gt.put_pixel(36, 300, Luma([255]));
        assert!(touches_border(&gt, crop));
        // Other sizes are not cropped: the image border counts.
        let mut small = GrayImage::new(64, 48);
        small.put_pixel(10, 47, Luma([255]));
        assert!(touches_border(&small, None));
        small.put_pixel(10, 47, Luma([0]));
        small.put_pixel(10, 46, Luma([255]));
        assert!(!touches_border(&small, None));
    }

    #[test]
    fn a_broken_meta_csv_is_named_with_its_line() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(dir.path().join("v1")).unwrap();
        std::fs::write(
            dir.path().join("v1/meta.csv"),
            "frame,tools_overlap,cut_by_border,tool_pixels\n000,0,1,5\n001,2,0,5\n",
        )
        .unwrap();
        let video = Video {
            name: "v1".into(),
            split: kinseg_data::Split::Test,
            frames: Vec::new(),
            kinematics: None,
            rig: None,
            camera: None,
            frame_size: (720, 576),
            crop: None,
        };
        let err = occlusion_flags(dir.path(), &video).unwrap_err().to_string();
        assert!(err.contains("meta.csv line 3"), "{err}");
        // Without meta.csv the flags come from the ground truth, frame by frame.
        assert!(
            occlusion_flags(dir.path().join("elsewhere").as_path(), &video)
                .unwrap()
                .is_none()
        );
        std::fs::write(
            dir.path().join("v1/meta.csv"),
            "frame,tools_overlap,cut_by_border,tool_pixels\n000,0,1,5\n001,0,0,5\n002,1,0,9\n",
        )
        .unwrap();
        let flags = occlusion_flags(dir.path(), &video).unwrap().unwrap();
        assert_eq!(
            flags.into_iter().collect::<Vec<_>>(),
            vec![
                ("000".to_string(), true),
                ("001".to_string(), false),
                ("002".to_string(), true)
            ]
        );
    }
}
