//! The paper's experiment end to end, as `kinseg compare` runs it: optionally synthesise a dataset, train each
//! network on the training split (keeping the weights best on validation), predict the test videos clean and
//! with fBm smoke, evaluate every frame against the ground truth, optionally run the kinematic-noise study,
//! and write the report (`report.md` in Table 1's layout, `report.json`, `report.csv`, box plots, one overlay
//! figure per test video and condition, the noise study's table and plot).
//!
//! A run is a [`Comparison`] (the resolved [`CompareSettings`], the methods, the noise levels, the output
//! folder): [`Comparison::synthesise`] makes the synthetic dataset, [`Comparison::run`] trains and tests on
//! an opened dataset, [`crate::report::write_report`] writes every report file, each atomically. The dataset goes under
//! `out_dir/data`, the checkpoints under `out_dir/models/<model>/`, so a resumed run continues where an
//! interrupted one stopped. Progress is reported through [`ComparisonProgress`] (the CLI draws bars).

use std::path::{Path, PathBuf};
use std::time::Instant;

use kinseg_calibrate::{CalibrationOptions, VideoCalibrator};
use kinseg_data::{
    generate, DataError, Dataset, KinematicJitter, Split, SynthConfig, SynthJob, DEFAULT_ALPHA,
};
use kinseg_metrics::{
    write_box_plot, write_png, BoxPlotOptions, Dice, Iou, MetricsError, Report, Subset, Table,
    Threshold,
};
use kinseg_model::{
    load_checkpoint, load_split_with_variants, LossKind, ModelError, ModelKind, Segmenter, SimOnly,
    TrainConfig, TrainEvent, TrainJob,
};
use serde_json::json;

use crate::calibration::{add_methods, calibrated_reports, predict_targets, CalibrationRecord};
use crate::experiment::{
    Experiment, ExperimentError, InputCache, Outcome, SmokeSpec, StageProgress,
};
use crate::noise::{noise_simulation, NoiseStudy};
use crate::reliance::MaskReliance;
use crate::verdict::VerdictSpec;

/// What can go wrong in a comparison.
#[derive(Debug, thiserror::Error)]
pub enum ComparisonError {
    /// Testing the methods failed, or what they are made of: a network, a dataset file, tables, plots or report
    /// files (the errors of the model, data and metrics crates arrive through [`ExperimentError`]).
    #[error(transparent)]
    Experiment(#[from] ExperimentError),
    /// The synthetic dataset of an earlier run could not be opened again.
    #[error("{}: cannot reopen the synthetic dataset", dir.display())]
    ReopenSynthetic {
        /// Its folder.
        dir: PathBuf,
        /// Why.
        #[source]
        source: Box<DataError>,
    },
    /// Synthesising the dataset failed.
    #[error("synth into {}", dir.display())]
    Synthesis {
        /// The dataset folder.
        dir: PathBuf,
        /// Why.
        #[source]
        source: Box<DataError>,
    },
    /// Training a network failed.
    #[error("training {network} into {}", dir.display())]
    Training {
        /// The network.
        network: String,
        /// Its checkpoint folder.
        dir: PathBuf,
        /// Why.
        #[source]
        source: Box<ModelError>,
    },
    /// A trained network's checkpoint could not be loaded.
    #[error("{}: cannot load the checkpoint", path.display())]
    Checkpoint {
        /// The checkpoint.
        path: PathBuf,
        /// Why.
        #[source]
        source: Box<ModelError>,
    },
    /// A report folder could not be created.
    #[error("{}: cannot create", path.display())]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// `report.json` could not be assembled.
    #[error("report.json: {0}")]
    Json(#[from] serde_json::Error),
    /// Inconsistent inputs (a dataset without test videos, …) or a broken internal invariant.
    #[error("{0}")]
    Invalid(String),
}

/// The crates' errors become [`ComparisonError::Experiment`], as in the experiment itself.
macro_rules! through_experiment {
    ($($error:ty),+) => {$(
        impl From<$error> for ComparisonError {
            fn from(e: $error) -> Self {
                Self::Experiment(e.into())
            }
        }
    )+};
}

through_experiment!(ModelError, DataError, MetricsError);

/// Result of this module.
pub type Result<T> = std::result::Result<T, ComparisonError>;

/// The resolved settings of a run, as written in `report.json` (`settings`) and `report.md`; the presets
/// ([`QUICK`], [`CPU`], [`PAPER`]) are values of it that the command line then changes.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CompareSettings {
    /// The preset the settings started from ("quick", "cpu", "paper").
    pub preset: &'static str,
    /// Synthetic videos (with a synthesised dataset).
    pub videos: usize,
    /// Frames per synthetic video.
    pub frames: usize,
    /// Channel-width multiplier of every network (1.0: the published networks).
    pub width: f64,
    /// Network input rows, a multiple of 32.
    pub height_px: usize,
    /// Network input columns, a multiple of 32.
    pub width_px: usize,
    /// Training epochs per network.
    pub epochs: usize,
    /// Training batch size (at least 2: RASNet and the dual network have batch norm on pooled features).
    pub batch: usize,
    /// Training time limit per network, minutes.
    pub max_minutes: Option<f64>,
    /// Seed of the synthetic data, the smoke and the noise study's directions (what every training seed is
    /// tested on).
    pub seed: u64,
    /// Seed of the training: the initial weights, the data order, the recipe's draws (`--seeds` runs several).
    pub train_seed: u64,
    /// Smoke intensity in [0, 1].
    pub smoke_alpha: f64,
    /// Probability threshold of the masks (SPEC §5: 0.3).
    pub threshold: f64,
    /// Train the networks with the recipe ([`kinseg_data::Recipe::DEFAULT`]: corrupted frames, masks rendered
    /// from perturbed kinematics ([`MASK_VARIANTS`] per frame), dilated, eroded or dropped; model selection on
    /// clean and corrupted validation frames); `false`: flips only, as the paper.
    pub recipe: bool,
    /// The largest base translation (mm) of the kinematic jitter that renders the recipe's misaligned masks
    /// ([`KinematicJitter::DEFAULT_MAX_MM`] in every preset); unused without the recipe.
    pub jitter_max_mm: f64,
}

/// Masks rendered again from perturbed kinematics per training and validation frame, with the recipe.
pub const MASK_VARIANTS: u32 = 4;

/// The misaligned masks the recipe renders for training seed `seed` with a base translation of up to `max_mm`:
/// how many per frame ([`MASK_VARIANTS`], none without the recipe) and the jitter whose draws they are (the
/// arguments of [`kinseg_model::load_split_with_variants`]). `compare` and `kinseg train` both draw through it,
/// so a network trains to the same weights in either.
pub fn recipe_mask_draws(recipe: bool, seed: u64, max_mm: f64) -> (u32, KinematicJitter) {
    let variants = if recipe { MASK_VARIANTS } else { 0 };
    let jitter = KinematicJitter {
        max_mm,
        ..KinematicJitter::new(seed, 0)
    };
    (variants, jitter)
}

/// A tiny preset for tests: 4 videos × 6 frames, width 0.125, 128×160, 2 epochs.
pub const QUICK: CompareSettings = CompareSettings {
    preset: "quick",
    videos: 4,
    frames: 6,
    width: 0.125,
    height_px: 128,
    width_px: 160,
    epochs: 2,
    batch: 2,
    max_minutes: None,
    seed: 0,
    train_seed: 0,
    smoke_alpha: DEFAULT_ALPHA,
    threshold: 0.3,
    recipe: true,
    jitter_max_mm: KinematicJitter::DEFAULT_MAX_MM,
};

/// CPU scale: what the README's main command runs on a 2-core machine within 20 minutes: the paper's 14
/// videos (8/2/4) at 40 frames each (enough motion for overlapping and border-cut tools in the test videos),
/// networks at 1/8 width on 128×160 input, 12 epochs, with a 5-minute limit per network as a guard on slower
/// machines (the epochs done are reported).
pub const CPU: CompareSettings = CompareSettings {
    preset: "cpu",
    videos: 14,
    frames: 40,
    width: 0.125,
    height_px: 128,
    width_px: 160,
    epochs: 12,
    batch: 4,
    max_minutes: Some(5.0),
    seed: 0,
    train_seed: 0,
    smoke_alpha: DEFAULT_ALPHA,
    threshold: 0.3,
    recipe: true,
    jitter_max_mm: KinematicJitter::DEFAULT_MAX_MM,
};

/// The paper's scale (for GPU users): 14 videos × 300 frames, width 1.0, 256×320, 50 epochs.
pub const PAPER: CompareSettings = CompareSettings {
    preset: "paper",
    videos: 14,
    frames: 300,
    width: 1.0,
    height_px: 256,
    width_px: 320,
    epochs: 50,
    batch: 4,
    max_minutes: None,
    seed: 0,
    train_seed: 0,
    smoke_alpha: DEFAULT_ALPHA,
    threshold: 0.3,
    recipe: true,
    jitter_max_mm: KinematicJitter::DEFAULT_MAX_MM,
};

impl Default for CompareSettings {
    /// The [`CPU`] preset.
    fn default() -> Self {
        CPU
    }
}

/// A method to compare.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MethodChoice {
    /// A network, trained by the run.
    Net(ModelKind),
    /// The simulated mask itself ([`SimOnly`]).
    SimOnly,
}

impl MethodChoice {
    /// The method's name in the report.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Net(kind) => kind.as_str(),
            Self::SimOnly => "sim-only",
        }
    }

    /// Whether it reads the simulated masks.
    pub fn needs_sim_mask(&self) -> bool {
        match self {
            Self::Net(kind) => kind.needs_sim_mask(),
            Self::SimOnly => true,
        }
    }
}

/// One network's training in a comparison: the network, its summary and its wall-clock seconds.
type Trained = (ModelKind, kinseg_model::TrainSummary, f64);

/// Progress of a comparison, for a user interface; every method does nothing by default.
pub trait ComparisonProgress: StageProgress + Sync {
    /// Training of `network` begins, for `epochs` epochs (several networks may train at once).
    fn training_start(&mut self, _network: &str, _epochs: usize) {}
    /// An event of `network`'s training.
    fn training_event(&mut self, _network: &str, _event: TrainEvent) {}
    /// `network`'s training ends.
    fn training_end(&mut self, _network: &str) {}
    /// A line for the user (what was reused, how training ended).
    fn message(&mut self, _text: &str) {}
}

/// Progress that shows nothing.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl StageProgress for Silent {}
impl ComparisonProgress for Silent {}

/// Wall-clock seconds of a run's stages, in order, and its start.
#[derive(Debug, Clone)]
pub struct Timings {
    started: Instant,
    stages: Vec<(String, f64)>,
}

impl Timings {
    /// Timings of a run starting now.
    pub fn start() -> Self {
        Self::since(Instant::now())
    }

    /// Timings of a run that started at `started`.
    pub fn since(started: Instant) -> Self {
        Self {
            started,
            stages: Vec::new(),
        }
    }

    /// Records `stage` as having taken from `since` until now.
    pub fn record(&mut self, stage: impl Into<String>, since: Instant) {
        self.stages
            .push((stage.into(), since.elapsed().as_secs_f64()));
    }

    /// Records `stage` as having taken `seconds`.
    pub fn record_s(&mut self, stage: impl Into<String>, seconds: f64) {
        self.stages.push((stage.into(), seconds));
    }

    /// Seconds since the run started.
    pub fn elapsed_s(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// The stages and their seconds, in order.
    pub fn stages(&self) -> &[(String, f64)] {
        &self.stages
    }
}

/// How the training of one network went.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingRecord {
    /// Epochs completed (including resumed ones).
    pub epochs_done: usize,
    /// Best validation IoU.
    pub best_val_iou: f64,
    /// Whether the time limit stopped it.
    pub stopped_by_time: bool,
    /// Wall-clock seconds of this run's training.
    pub seconds: f64,
    /// Training frames.
    pub train_frames: usize,
    /// Validation frames.
    pub val_frames: usize,
}

/// The results of [`Comparison::run`], ready for [`crate::report::write_report`].
#[derive(Debug)]
pub struct ComparisonOutcome {
    /// The settings of the run.
    pub settings: CompareSettings,
    /// The dataset's folder.
    pub data_dir: PathBuf,
    /// Each trained network's training, in the order trained.
    pub training: Vec<(String, TrainingRecord)>,
    /// Per-frame scores (IoU, Dice) and the overlay figures.
    pub outcome: Outcome,
    /// The tables of the reports over [`report_subsets`], one per metric (IoU first).
    pub tables: Vec<Table>,
    /// The kinematic-noise study, when asked for.
    pub noise: Option<NoiseStudy>,
    /// The mask-reliance rows of every sim-mask method (zeroed and shuffled masks), when one was tested.
    pub reliance: Option<MaskReliance>,
    /// The test-time calibrations (`--calibrate`): which network's predictions, and one record per video,
    /// condition and noise level.
    pub calibration: Option<(String, Vec<CalibrationRecord>)>,
    /// The stages' wall-clock seconds.
    pub timings: Timings,
}

impl ComparisonOutcome {
    /// The training records as `report.json` has them: by network name, each an object.
    pub fn training_json(&self) -> serde_json::Map<String, serde_json::Value> {
        let mut training = serde_json::Map::new();
        for (name, t) in &self.training {
            training.insert(
                name.clone(),
                json!({
                    "epochs_done": t.epochs_done,
                    "best_val_iou": t.best_val_iou,
                    "stopped_by_time": t.stopped_by_time,
                    "seconds": t.seconds,
                    "train_frames": t.train_frames,
                    "val_frames": t.val_frames,
                }),
            );
        }
        training
    }
}

/// The report's sections: no smoke, smoke, and the occluded frames (tools overlapping or cut by the border)
/// without smoke, as the paper's "occluded frames" row.
pub fn report_subsets() -> Vec<Subset> {
    vec![
        Subset::clean(),
        Subset::smoke(),
        Subset::new("occluded frames, no smoke", Some(false), Some(true)),
    ]
}

/// Box-plot file stems of [`report_subsets`], in order.
pub const PLOT_STEMS: [&str; 3] = ["iou_no_smoke", "iou_smoke", "iou_occluded"];

/// The checkpoint folder of `kind` in the report folder `out_dir`.
pub fn model_dir(out_dir: &Path, kind: ModelKind) -> PathBuf {
    out_dir.join("models").join(kind.as_str())
}

/// One comparison: what to run and where.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// The resolved settings.
    pub settings: CompareSettings,
    /// The methods, in report column order.
    pub methods: Vec<MethodChoice>,
    /// The kinematic-noise study's added base errors, mm (`None`: no study).
    pub noise_levels_mm: Option<Vec<f64>>,
    /// The report folder (checkpoints under `models/`).
    pub out_dir: PathBuf,
    /// Continue each network's training from its last checkpoint in `out_dir`.
    pub resume: bool,
    /// The ordering the verdict checks; its reference is every method's partner in the paired tests.
    pub verdict: VerdictSpec,
    /// Also correct each test video's kinematics from an image-only network's predictions and test the
    /// sim-mask methods again on the corrected masks ([`crate::calibration`]).
    pub calibrate: bool,
    /// Train the networks at the same time on the CPU, each on an equal share of the cores, where their
    /// memory fits ([`kinseg_model::together`]: the same weights as one after the other, sooner on a small
    /// machine); `false`: one after the other on every core.
    pub train_together: bool,
}

impl Comparison {
    /// The requested methods that read the simulated masks, by name.
    pub fn sim_mask_methods(&self) -> Vec<&'static str> {
        self.methods
            .iter()
            .filter(|m| m.needs_sim_mask())
            .map(MethodChoice::name)
            .collect()
    }

    /// Synthesises the dataset of the settings into `dir` (frames already there are kept), or checks that the
    /// one there from an earlier run has the settings' size; the time is recorded as "synthesise".
    pub fn synthesise(
        &self,
        dir: &Path,
        timings: &mut Timings,
        progress: &mut dyn ComparisonProgress,
    ) -> Result<()> {
        let t = Instant::now();
        let s = &self.settings;
        let cfg = SynthConfig {
            videos: s.videos,
            frames: s.frames,
            seed: s.seed,
            ..SynthConfig::default()
        };
        if dir.join("manifest.toml").is_file() {
            let ds = Dataset::open(dir).map_err(|source| ComparisonError::ReopenSynthetic {
                dir: dir.to_path_buf(),
                source: Box::new(source),
            })?;
            let frames: Vec<usize> = ds.videos.iter().map(|v| v.frames.len()).collect();
            if ds.videos.len() != s.videos || frames.iter().any(|&f| f != s.frames) {
                return Err(ComparisonError::Invalid(format!(
                    "{}: holds {} synthetic videos of {:?} frames, this run asks for {} × {}; choose another --out",
                    dir.display(),
                    ds.videos.len(),
                    frames,
                    s.videos,
                    s.frames
                )));
            }
            if ds.name != cfg.dataset_name() {
                return Err(ComparisonError::Invalid(format!(
                    "{}: holds the dataset {:?}, this run asks for {:?} (--seed {}); choose another --out",
                    dir.display(),
                    ds.name,
                    cfg.dataset_name(),
                    s.seed
                )));
            }
            progress.message(&format!(
                "reusing the synthetic dataset in {}",
                dir.display()
            ));
            timings.record("synthesise", t);
            return Ok(());
        }
        progress.stage_start("synth", (s.videos * s.frames) as u64);
        let job = SynthJob {
            skip_existing: true,
            ..SynthJob::default()
        };
        let summaries = {
            let p: &dyn ComparisonProgress = &*progress;
            generate(dir, &cfg, job, &|| p.stage_advance(1)).map_err(|source| {
                ComparisonError::Synthesis {
                    dir: dir.to_path_buf(),
                    source: Box::new(source),
                }
            })?
        };
        progress.stage_end();
        progress.message(&format!(
            "synthesised {} videos × {} frames into {}",
            summaries.len(),
            s.frames,
            dir.display()
        ));
        timings.record("synthesise", t);
        Ok(())
    }

    /// Trains the networks on `dataset` (read from `data_dir`), tests every method on its test videos clean
    /// and with smoke, runs the noise study when asked, and tabulates the scores. The dataset has been
    /// checked for ground truth and, where [`Self::sim_mask_methods`] is not empty, simulated masks.
    pub fn run(
        &self,
        data_dir: &Path,
        dataset: &Dataset,
        mut timings: Timings,
        progress: &mut dyn ComparisonProgress,
    ) -> Result<ComparisonOutcome> {
        let s = &self.settings;
        let ds = dataset;
        let test: Vec<_> = ds.split(Split::Test).collect();
        if test.is_empty() {
            return Err(ComparisonError::Invalid(format!(
                "{}: the dataset has no test video",
                data_dir.display()
            )));
        }

        // Training.
        let nets: Vec<ModelKind> = self
            .methods
            .iter()
            .filter_map(|m| match m {
                MethodChoice::Net(k) => Some(*k),
                MethodChoice::SimOnly => None,
            })
            .collect();
        let mut training = Vec::new();
        if !nets.is_empty() {
            let t = Instant::now();
            let (h, w) = (s.height_px as u32, s.width_px as u32);
            let need_sim = nets.iter().any(|k| k.needs_sim_mask());
            let (variants, jitter) = recipe_mask_draws(s.recipe, s.train_seed, s.jitter_max_mm);
            let split = |sp| load_split_with_variants(ds, sp, h, w, need_sim, variants, jitter);
            let train = split(Split::Train)?;
            let val = split(Split::Val)?;
            if train.is_empty() || val.is_empty() {
                return Err(ComparisonError::Invalid(format!(
                    "{}: need training and validation frames ({} and {})",
                    data_dir.display(),
                    train.len(),
                    val.len()
                )));
            }
            timings.record("load training data", t);
            let t = Instant::now();
            let (trained, together) = self.train_all(&nets, &train, &val, progress)?;
            if together {
                let names: Vec<&str> = nets.iter().map(|k| k.as_str()).collect();
                timings.record(format!("train {} (at once)", names.join(", ")), t);
            }
            for (kind, summary, secs) in trained {
                progress.message(&format!(
                    "{kind}: {} epochs, best validation IoU {:.4} ({secs:.0} s)",
                    summary.epochs_done, summary.best_val_iou
                ));
                if !together {
                    timings.record_s(format!("train {kind}"), secs);
                }
                training.push((
                    kind.as_str().to_string(),
                    TrainingRecord {
                        epochs_done: summary.epochs_done,
                        best_val_iou: summary.best_val_iou,
                        stopped_by_time: summary.stopped_by_time,
                        seconds: secs,
                        train_frames: train.len(),
                        val_frames: val.len(),
                    },
                ));
            }
        }

        // Test: every method, clean and smoke.
        let mut exp = Experiment {
            methods: Vec::new(),
            metrics: vec![Box::new(Iou), Box::new(Dice)],
            smoke: Some(SmokeSpec {
                seed: s.seed,
                alpha: s.smoke_alpha,
            }),
            threshold: Threshold::new(s.threshold)?,
            batch: 4,
            reference: Some(self.verdict.reference.clone()),
            overlays: true,
            only: None,
            oracle: Some((s.height_px as u32, s.width_px as u32)),
            inputs: InputCache::default(),
        };
        for m in &self.methods {
            exp.methods.push(match m {
                MethodChoice::Net(kind) => {
                    let path = model_dir(&self.out_dir, *kind).join("best.safetensors");
                    let (net, meta) = load_checkpoint(&path, Some(*kind)).map_err(|source| {
                        ComparisonError::Checkpoint {
                            path,
                            source: Box::new(source),
                        }
                    })?;
                    Box::new(
                        net.with_input_size(meta.input_height as u32, meta.input_width as u32)?,
                    ) as Box<dyn Segmenter>
                }
                MethodChoice::SimOnly => {
                    Box::new(SimOnly::at(s.height_px as u32, s.width_px as u32))
                }
            });
        }
        let t = Instant::now();
        let n_test: usize = test.iter().map(|v| v.frames.len()).sum();
        progress.stage_start("test", n_test as u64);
        let outcome = {
            let p: &dyn ComparisonProgress = &*progress;
            exp.run(data_dir, &test, &kinseg_data::SimulationFiles, &|n| {
                p.stage_advance(n)
            })?
        };
        progress.stage_end();
        timings.record("test (clean + smoke)", t);

        // The kinematic-noise study.
        let noise = match &self.noise_levels_mm {
            Some(levels) => {
                let t = Instant::now();
                let seed = s.seed;
                let study = NoiseStudy::run(
                    &mut exp,
                    "iou",
                    &outcome.reports,
                    data_dir,
                    &test,
                    levels,
                    &|level| Ok(Box::new(noise_simulation(level, seed)?)),
                    progress,
                )?;
                timings.record("kinematic-noise study", t);
                Some(study)
            }
            None => None,
        };

        // Mask reliance: the sim-mask networks with zeroed and with shuffled masks (sim-only's answer is known).
        let reliance = if exp.methods.iter().any(|m| m.needs_sim_mask()) {
            let t = Instant::now();
            let r =
                MaskReliance::run(&mut exp, "iou", &outcome.reports, data_dir, &test, progress)?;
            timings.record("mask reliance", t);
            Some(r)
        } else {
            None
        };

        let mut outcome = outcome;
        let mut noise = noise;
        let calibration = if self.calibrate {
            let t = Instant::now();
            let rec = self.calibrate_test_videos(
                &mut exp,
                &training,
                data_dir,
                &test,
                &mut outcome,
                noise.as_mut(),
                progress,
            )?;
            timings.record("test-time calibration", t);
            Some(rec)
        } else {
            None
        };

        let subsets = report_subsets();
        let tables: Vec<Table> = outcome
            .reports
            .iter()
            .map(|r| r.table(&subsets))
            .collect::<std::result::Result<_, _>>()?;
        Ok(ComparisonOutcome {
            settings: *s,
            data_dir: data_dir.to_path_buf(),
            training,
            outcome,
            tables,
            noise,
            reliance,
            calibration,
            timings,
        })
    }

    /// `--calibrate`: the image-only network with the best validation IoU predicts every test frame (clean and
    /// smoky), each video's rig (with each noise level's added error) is calibrated to those predictions per
    /// condition, and the sim-mask methods run again on masks drawn with the corrections; their scores join the
    /// reports (and the noise study) as "<method> (calibrated)".
    #[allow(clippy::too_many_arguments)] // the run's state, each named at the call
    fn calibrate_test_videos(
        &self,
        exp: &mut Experiment,
        training: &[(String, TrainingRecord)],
        data_dir: &Path,
        test: &[&kinseg_data::Video],
        outcome: &mut Outcome,
        noise: Option<&mut NoiseStudy>,
        progress: &mut dyn ComparisonProgress,
    ) -> Result<(String, Vec<CalibrationRecord>)> {
        let s = &self.settings;
        let source = training
            .iter()
            .filter(|(name, _)| {
                exp.methods
                    .iter()
                    .any(|m| m.name() == name.as_str() && !m.needs_sim_mask())
            })
            .max_by(|a, b| a.1.best_val_iou.total_cmp(&b.1.best_val_iou))
            .map(|(name, _)| name.clone())
            .ok_or_else(|| {
                ComparisonError::Invalid(
                    "--calibrate fits the kinematics to an image-only network's predictions: add ternausnet11 or rasnet to the methods".into(),
                )
            })?;
        progress.message(&format!(
            "test-time calibration from {source}'s predictions (the image-only network best on validation)"
        ));
        let n_test: usize = test.iter().map(|v| v.frames.len()).sum();
        let targets = {
            let seg = exp
                .methods
                .iter()
                .find(|m| m.name() == source)
                .ok_or_else(|| ComparisonError::Invalid(format!("internal: no method {source}")))?;
            progress.stage_start("calibration targets", n_test as u64);
            let p: &dyn ComparisonProgress = &*progress;
            let t = predict_targets(seg.as_ref(), test, exp.smoke, exp.batch, &|n| {
                p.stage_advance(n)
            })?;
            progress.stage_end();
            t
        };
        // The sim-mask methods are lent to the calibrated runs and given back in their order, also on error.
        let (sim_methods, loan) = exp.lend_sim_methods();
        if sim_methods.is_empty() {
            loan.give_back(exp, sim_methods);
            return Err(ComparisonError::Invalid(
                "--calibrate corrects the simulated masks: add sim-only or dual to the methods"
                    .into(),
            ));
        }
        let mut sub = Experiment {
            methods: sim_methods,
            metrics: vec![Box::new(Iou), Box::new(Dice)],
            smoke: exp.smoke,
            threshold: exp.threshold,
            batch: exp.batch,
            reference: None,
            overlays: false,
            only: None,
            oracle: None,
            inputs: exp.inputs.clone(),
        };
        let calibrator = VideoCalibrator {
            options: CalibrationOptions {
                seed: s.seed,
                ..CalibrationOptions::default()
            },
            ..VideoCalibrator::default()
        };
        let mut levels = vec![0.0];
        if let Some(l) = &self.noise_levels_mm {
            levels.extend(l.iter().copied().filter(|&v| v != 0.0));
        }
        let mut records = Vec::new();
        let mut iou_levels: Vec<(f64, Report)> = Vec::new();
        let result = (|| -> Result<()> {
            for &level in &levels {
                progress.stage_start(
                    &format!("calibrated, {level} mm"),
                    (n_test * sub.conditions().len()) as u64,
                );
                let seed = s.seed;
                let (reports, recs) = {
                    let p: &dyn ComparisonProgress = &*progress;
                    calibrated_reports(
                        &mut sub,
                        &calibrator,
                        &|| noise_simulation(level, seed),
                        data_dir,
                        test,
                        &targets,
                        level,
                        &outcome.reports,
                        &|n| p.stage_advance(n),
                    )?
                };
                progress.stage_end();
                records.extend(recs);
                if level == 0.0 {
                    for (main, extra) in outcome.reports.iter_mut().zip(&reports) {
                        add_methods(main, extra)?;
                    }
                }
                if let Some(iou) = reports.into_iter().find(|r| r.metric() == "iou") {
                    iou_levels.push((level, iou));
                }
            }
            Ok(())
        })();
        loan.give_back(exp, std::mem::take(&mut sub.methods));
        result?;
        if let Some(study) = noise {
            let at: Vec<(f64, &Report)> = study
                .levels_mm
                .iter()
                .filter_map(|l| {
                    iou_levels
                        .iter()
                        .find(|(v, _)| v == l)
                        .map(|(v, r)| (*v, r))
                })
                .collect();
            study.extend(NoiseStudy::from_reports(&at)?)?;
        }
        Ok((source, records))
    }

    /// The training settings of `kind` under the comparison's settings.
    fn train_config(&self, kind: ModelKind) -> TrainConfig {
        let s = &self.settings;
        TrainConfig {
            model: kind,
            width: s.width,
            input_height: s.height_px,
            input_width: s.width_px,
            epochs: s.epochs,
            batch: s.batch,
            lr: 1e-3,
            loss: LossKind::BceSoftIou,
            flips: true,
            max_minutes: s.max_minutes,
            threshold: s.threshold,
            seed: s.train_seed,
            recipe: s.recipe.then_some(kinseg_data::Recipe::DEFAULT),
        }
    }

    /// Trains `nets` (at once where [`Self::train_together`] asks and their memory fits, else one after the
    /// other) and returns each network's summary and wall-clock seconds ([`Trained`]), in the order of `nets`,
    /// and whether they trained at once. Trained at
    /// once, the networks share the cores, so each one's time limit ([`CompareSettings::max_minutes`]) is
    /// multiplied by their number: each still gets about the computing time it would get alone.
    fn train_all(
        &self,
        nets: &[ModelKind],
        train: &[kinseg_model::Sample],
        val: &[kinseg_model::Sample],
        progress: &mut dyn ComparisonProgress,
    ) -> Result<(Vec<Trained>, bool)> {
        let mut jobs: Vec<TrainJob<'_>> = nets
            .iter()
            .map(|&kind| {
                let dir = model_dir(&self.out_dir, kind);
                TrainJob {
                    cfg: self.train_config(kind),
                    train,
                    val,
                    resume: self.resume && kinseg_model::train::last_path(&dir).is_file(),
                    out_dir: dir,
                    init: None,
                }
            })
            .collect();
        let training_error = |job: &TrainJob<'_>, source| ComparisonError::Training {
            network: job.cfg.model.as_str().to_string(),
            dir: job.out_dir.clone(),
            source: Box::new(source),
        };
        let cfgs: Vec<&TrainConfig> = jobs.iter().map(|j| &j.cfg).collect();
        if !(self.train_together && kinseg_model::can_train_together(&cfgs)?) {
            let mut out = Vec::new();
            for job in &jobs {
                let t = Instant::now();
                progress.training_start(job.cfg.model.as_str(), job.cfg.epochs);
                let summary = kinseg_model::train_with(
                    &job.cfg,
                    job.train,
                    job.val,
                    &job.out_dir,
                    job.resume,
                    None,
                    &mut |e| progress.training_event(job.cfg.model.as_str(), e),
                )
                .map_err(|e| training_error(job, e))?;
                progress.training_end(job.cfg.model.as_str());
                out.push((job.cfg.model, summary, t.elapsed().as_secs_f64()));
            }
            return Ok((out, false));
        }
        let n = jobs.len();
        let threads = rayon::current_num_threads();
        for job in &mut jobs {
            job.cfg.max_minutes = job.cfg.max_minutes.map(|m| m * n as f64);
        }
        let shares: Vec<String> = kinseg_model::thread_shares(threads, n)
            .iter()
            .map(usize::to_string)
            .collect();
        progress.message(&format!(
            "training {n} networks at once on {threads} thread(s) ({} each; the same weights as one after the other, --one-at-a-time trains them in turn)",
            shares.join(", ")
        ));
        for job in &jobs {
            progress.training_start(job.cfg.model.as_str(), job.cfg.epochs);
        }
        let outcomes = kinseg_model::train_together(&jobs, threads, &mut |i, e| {
            progress.training_event(jobs[i].cfg.model.as_str(), e)
        });
        for job in &jobs {
            progress.training_end(job.cfg.model.as_str());
        }
        let trained = jobs
            .iter()
            .zip(outcomes)
            .map(|(job, o)| {
                o.result
                    .map(|summary| (job.cfg.model, summary, o.seconds))
                    .map_err(|e| training_error(job, e))
            })
            .collect::<Result<_>>()?;
        Ok((trained, true))
    }
}

/// Runs the sim-mask methods again with re-rendered masks at each level > 0 (level 0 is the main run) and
/// assembles one report per level, the image-only methods' scores copied from the main run.
fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| ComparisonError::CreateDir {
        path: dir.to_path_buf(),
        source,
    })
}

/// The box plots (SVG and PNG) of `iou` per non-empty subset into `out_dir/plots`, the overlay figures into
/// `out_dir/overlays`.
pub fn write_figures(out_dir: &Path, outcome: &Outcome, iou: &Report) -> Result<()> {
    let plots = out_dir.join("plots");
    let overlays = out_dir.join("overlays");
    for dir in [&plots, &overlays] {
        create_dir(dir)?;
    }
    for (subset, stem) in report_subsets().into_iter().zip(PLOT_STEMS) {
        if iou.groups(&subset).is_empty() {
            continue;
        }
        for ext in ["svg", "png"] {
            write_box_plot(
                iou,
                &subset,
                &plots.join(format!("{stem}.{ext}")),
                &BoxPlotOptions::default(),
            )?;
        }
    }
    for ((video, cond), img) in &outcome.overlays {
        write_png(
            &overlays.join(format!("{video}_{}.png", cond.as_str())),
            img,
        )?;
    }
    Ok(())
}

/// `report.csv`: the tables' CSV, one header.
pub fn report_csv(tables: &[Table]) -> String {
    let mut csv = String::new();
    for (i, t) in tables.iter().enumerate() {
        let body = t.to_csv();
        csv.push_str(if i == 0 {
            &body
        } else {
            body.split_once('\n').map_or("", |x| x.1)
        });
    }
    csv
}
