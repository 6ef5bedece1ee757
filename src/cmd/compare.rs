//! `kinseg compare`: the paper's experiment end to end (see [`kinseg::comparison`]). Optionally synthesises a
//! dataset, trains each network on the training split (keeping the weights best on validation), predicts the
//! test videos clean and with fBm smoke, evaluates every frame against the ground truth, and writes the report:
//! `report.md` (Table 1's layout: per test video median / IQR per method, clean and smoke, an overall row, the
//! occluded frames, the paired test of every method against the dual network), `report.json`, `report.csv`,
//! box plots, one overlay figure per test video and condition, and with `--kinematic-noise` the noise study's
//! table and plot.
//!
//! Everything is written to `--out`, each file atomically; the dataset (with `--synth`) under `--out/data` and
//! the checkpoints under `--out/models/<model>/`, so `--resume` continues an interrupted run where it stopped.
//! This module parses the arguments, resolves the preset and draws the progress; the library runs the rest.

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::Args;
use indicatif::{MultiProgress, ProgressBar};
use kinseg::comparison::{
    CompareSettings, Comparison, ComparisonProgress, MethodChoice, Timings, CPU, PAPER, QUICK,
};
use kinseg::experiment::StageProgress;
use kinseg::provenance::Provenance;
use kinseg::report::write_report;
use kinseg::summary::{seeds_markdown, summary_json, SeedSummary};
use kinseg::verdict::VerdictSpec;
use kinseg_data::{split_counts, DEFAULT_ALPHA};

use super::dataset_args::DatasetArgs;
use super::jitter_args::JitterArgs;
use super::progress::{progress_bar, TrainProgress};
use super::train::parse_hw;

/// Arguments of `kinseg compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Dataset: a folder with `manifest.toml`, or an EndoVis 2017 or 2018 root (see --format).
    #[arg(long, conflicts_with = "synth")]
    data: Option<PathBuf>,
    #[command(flatten)]
    dataset: DatasetArgs,
    /// Synthesise the dataset first (into `--out/data`; kept and reused by `--resume`).
    #[arg(long)]
    synth: bool,
    /// Synthetic videos (with `--synth`; 8/2/4 train/validation/test for 14, proportional otherwise).
    #[arg(long)]
    videos: Option<usize>,
    /// Frames per synthetic video (with `--synth`).
    #[arg(long)]
    frames: Option<usize>,
    /// Methods, comma-separated: ternausnet11, rasnet, dual (the paper's dual network with kinseg's direct mask
    /// path), dual-paper (without it), dual-vgg (dual's sim branch on TernausNet-11: the default, chosen on
    /// validation IoU), sim-only. The first listed network that reads masks is the proposed method of the
    /// verdict and the checks.
    #[arg(long, default_value = "ternausnet11,rasnet,dual-vgg,sim-only")]
    models: String,
    /// Channel-width multiplier of every network (1.0: the published networks).
    #[arg(long)]
    width: Option<f64>,
    /// Network input size HEIGHTxWIDTH, both multiples of 32.
    #[arg(long)]
    size: Option<String>,
    /// Training epochs per network.
    #[arg(long)]
    epochs: Option<usize>,
    /// Training time limit per network, minutes (validating and saving first; the CPU preset's default: 5).
    #[arg(long)]
    max_minutes: Option<f64>,
    /// Batch size (at least 2: RASNet and the dual network have batch norm on pooled features).
    #[arg(long)]
    batch: Option<usize>,
    /// Seed of the synthetic data, the smoke and the noise study's directions; also the training seed unless
    /// --seeds is given.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Training seeds, comma-separated (e.g. 0,1,2): every network is trained and tested once per seed on the
    /// same data and test conditions, each seed's report in `--out/seed<N>/`; `--out` gets `summary.json`
    /// (per seed and the median over seeds) and `report.md` (whether the dual network beats the best
    /// image-only network in every seed).
    #[arg(long)]
    seeds: Option<String>,
    /// Smoke intensity.
    #[arg(long, default_value_t = DEFAULT_ALPHA)]
    alpha: f64,
    /// Train without the recipe (corrupted frames, masks from perturbed kinematics, dilated, eroded or
    /// dropped; model selection on clean and corrupted validation frames): flips only, as the paper.
    #[arg(long)]
    no_recipe: bool,
    #[command(flatten)]
    jitter: JitterArgs,
    /// The kinematic-noise study: added base error levels in mm, comma-separated (e.g. 0,2,5,10).
    #[arg(long)]
    kinematic_noise: Option<String>,
    /// Test-time calibration: correct each test video's kinematics from the best image-only network's
    /// predictions (never the ground truth) and add the rows "sim-only (calibrated)" and "dual (calibrated)",
    /// clean, with smoke and in the kinematic-noise study.
    #[arg(long)]
    calibrate: bool,
    /// Train the networks one after the other on every core. By default on the CPU they train at the same
    /// time, each on an equal share of the cores (where their memory fits): the same weights, sooner on a
    /// small machine; a time limit (--max-minutes) then counts each network's minutes times their number.
    #[arg(long)]
    one_at_a_time: bool,
    /// A tiny preset for tests: 4 videos × 6 frames, width 0.125, 128×160, 2 epochs.
    #[arg(long, conflicts_with = "paper")]
    quick: bool,
    /// The paper's scale (for GPU users): 14 videos × 300 frames, width 1.0, 256×320, 50 epochs.
    #[arg(long)]
    paper: bool,
    /// Continue an interrupted run in `--out` (the dataset, each network's last checkpoint).
    #[arg(long)]
    resume: bool,
    /// Report folder (created).
    #[arg(long)]
    out: PathBuf,
}

/// The methods `--models` takes, for messages: the registered networks and sim-only.
fn method_names() -> String {
    let mut names = kinseg_model::registry::names();
    names.push(MethodChoice::SimOnly.name());
    names.join(", ")
}

fn parse_models(text: &str) -> anyhow::Result<Vec<MethodChoice>> {
    let mut out = Vec::new();
    for name in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let w = if name == MethodChoice::SimOnly.name() {
            MethodChoice::SimOnly
        } else {
            MethodChoice::Net(name.parse().with_context(|| {
                format!(
                    "--models {text:?}: {name:?} is not one of {}",
                    method_names()
                )
            })?)
        };
        if out.contains(&w) {
            bail!("--models {text:?}: {name} is listed twice");
        }
        out.push(w);
    }
    if out.is_empty() {
        bail!(
            "--models {text:?}: expected at least one of {}",
            method_names()
        );
    }
    Ok(out)
}

fn parse_levels(text: &str) -> anyhow::Result<Vec<f64>> {
    let mut levels = Vec::new();
    for part in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let v: f64 = part.parse().map_err(|_| {
            anyhow::anyhow!("--kinematic-noise {text:?}: {part:?} is not a number of mm")
        })?;
        if !(v.is_finite() && (0.0..=1000.0).contains(&v)) {
            bail!("--kinematic-noise {text:?}: {part} mm is outside [0, 1000]");
        }
        if levels.contains(&v) {
            bail!("--kinematic-noise {text:?}: {part} is listed twice");
        }
        levels.push(v);
    }
    if levels.is_empty() {
        bail!("--kinematic-noise {text:?}: expected levels in mm, e.g. 0,2,5,10");
    }
    Ok(levels)
}

/// The preset's settings with the options given on the command line, checked.
fn settings(args: &CompareArgs) -> anyhow::Result<CompareSettings> {
    let p: &CompareSettings = if args.quick {
        &QUICK
    } else if args.paper {
        &PAPER
    } else {
        &CPU
    };
    let (h, w) = match &args.size {
        Some(s) => parse_hw(s, "--size")?,
        None => (p.height_px, p.width_px),
    };
    kinseg_model::check_size(h, w)?;
    let width = args.width.unwrap_or(p.width);
    kinseg_model::Width::new(width)?;
    let s = CompareSettings {
        videos: args.videos.unwrap_or(p.videos),
        frames: args.frames.unwrap_or(p.frames),
        width,
        height_px: h,
        width_px: w,
        epochs: args.epochs.unwrap_or(p.epochs),
        batch: args.batch.unwrap_or(p.batch),
        max_minutes: args.max_minutes.or(p.max_minutes),
        seed: args.seed,
        train_seed: args.seed,
        smoke_alpha: args.alpha,
        recipe: p.recipe && !args.no_recipe,
        jitter_max_mm: args.jitter.max_mm()?,
        ..*p
    };
    if s.epochs == 0 {
        bail!("--epochs 0: expected at least 1");
    }
    if s.batch < 2 {
        bail!(
            "--batch {}: expected at least 2 (RASNet and the dual network need it)",
            s.batch
        );
    }
    if let Some(m) = s.max_minutes {
        if !(m.is_finite() && m > 0.0) {
            bail!("--max-minutes {m}: expected a positive number");
        }
    }
    if !(s.smoke_alpha.is_finite() && (0.0..=1.0).contains(&s.smoke_alpha)) {
        bail!("--alpha {}: expected a value in [0, 1]", s.smoke_alpha);
    }
    if args.synth {
        split_counts(s.videos)?;
        if s.frames == 0 {
            bail!("--frames 0: expected at least 1");
        }
    } else if args.videos.is_some() || args.frames.is_some() {
        bail!("--videos and --frames size a synthetic dataset: use them with --synth");
    }
    Ok(s)
}

/// The comparison's progress on stderr: a bar per counted stage and per training epoch (one per network
/// when several train at once), one line per message.
#[derive(Debug)]
struct BarProgress {
    bar: ProgressBar,
    group: MultiProgress,
    training: Vec<(String, TrainProgress)>,
}

impl BarProgress {
    fn new() -> Self {
        Self {
            bar: ProgressBar::hidden(),
            group: MultiProgress::new(),
            training: Vec::new(),
        }
    }
}

impl StageProgress for BarProgress {
    fn stage_start(&mut self, label: &str, total: u64) {
        self.bar = progress_bar(total, label);
    }

    fn stage_advance(&self, n: u64) {
        self.bar.inc(n);
    }

    fn stage_end(&mut self) {
        self.bar.finish_and_clear();
    }
}

impl ComparisonProgress for BarProgress {
    fn training_start(&mut self, network: &str, epochs: usize) {
        let t = TrainProgress::in_group(&self.group, &format!("{network} "), epochs);
        self.training.push((network.to_string(), t));
    }

    fn training_event(&mut self, network: &str, event: kinseg_model::TrainEvent) {
        if let Some((_, t)) = self.training.iter_mut().find(|(n, _)| n == network) {
            t.on(event);
        }
    }

    fn training_end(&mut self, network: &str) {
        if let Some(i) = self.training.iter().position(|(n, _)| n == network) {
            self.training.remove(i).1.finish();
        }
    }

    fn message(&mut self, text: &str) {
        eprintln!("{text}");
    }
}

/// Training seeds from "0,1,2" (distinct, at least one).
fn parse_seeds(text: &str) -> anyhow::Result<Vec<u64>> {
    let mut out: Vec<u64> = Vec::new();
    for part in text.split(',') {
        let v: u64 = part
            .trim()
            .parse()
            .with_context(|| format!("--seeds {text:?}: {part:?} is not a non-negative integer"))?;
        if out.contains(&v) {
            bail!("--seeds {text:?}: seed {v} appears twice");
        }
        out.push(v);
    }
    Ok(out)
}

/// The proposed method the verdict and the checks are about: the first listed network that reads simulated
/// masks ("dual" when none is listed).
fn proposed(methods: &[MethodChoice]) -> kinseg_model::ModelKind {
    methods
        .iter()
        .find_map(|m| match m {
            MethodChoice::Net(k) if k.needs_sim_mask() => Some(*k),
            _ => None,
        })
        .unwrap_or(kinseg_model::ModelKind::DUAL)
}

/// Runs `kinseg compare`.
pub fn run(args: &CompareArgs) -> anyhow::Result<()> {
    // The process's clock: the first seed's stages include the synthesis; every later seed's clock starts with it.
    let mut timings = Some(Timings::start());
    let started = std::time::Instant::now();
    let methods = parse_models(&args.models)?;
    let spec = VerdictSpec::paper_for(proposed(&methods));
    let levels = args
        .kinematic_noise
        .as_deref()
        .map(parse_levels)
        .transpose()?;
    let s = settings(args)?;
    if args.data.is_none() && !args.synth {
        bail!("give --data DIR (a dataset with manifest.toml, or an EndoVis root) or --synth");
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create the report folder", args.out.display()))?;
    if !args.resume && args.out.join("report.md").exists() {
        bail!(
            "{}: holds a finished report; pass --resume to reuse its dataset and checkpoints, or choose another --out",
            args.out.display()
        );
    }
    let seeds = match &args.seeds {
        Some(text) => parse_seeds(text)?,
        None => vec![args.seed],
    };
    let several = args.seeds.is_some();
    let mut progress = BarProgress::new();
    let mut summaries = Vec::new();
    let mut reports = serde_json::Map::new();
    let mut data_dir: Option<PathBuf> = args.data.clone();
    for &seed in &seeds {
        let out_dir = if several {
            args.out.join(format!("seed{seed}"))
        } else {
            args.out.clone()
        };
        let comparison = Comparison {
            settings: CompareSettings {
                train_seed: seed,
                ..s
            },
            methods: methods.clone(),
            noise_levels_mm: levels.clone(),
            out_dir: out_dir.clone(),
            resume: args.resume,
            verdict: spec.clone(),
            calibrate: args.calibrate,
            train_together: !args.one_at_a_time,
        };
        if several {
            progress.message(&format!("training seed {seed}"));
        }
        // The dataset, synthesised once for every seed.
        let dir = match &data_dir {
            Some(d) => d.clone(),
            None => {
                let dir = args.out.join("data");
                let t = timings.get_or_insert_with(Timings::start);
                comparison.synthesise(&dir, t, &mut progress)?;
                data_dir = Some(dir.clone());
                dir
            }
        };
        let opened = args.dataset.open(&dir)?;
        opened.require_sim_masks(&comparison.sim_mask_methods())?;
        opened.require_ground_truth("the comparison")?;

        // Training, test, the noise study; the report.
        let run_timings = timings.take().unwrap_or_else(Timings::start);
        let mut result = comparison.run(&dir, &opened.dataset, run_timings, &mut progress)?;
        let verdict = write_report(
            &out_dir,
            &mut result,
            &Provenance::of_this_process(),
            &comparison.verdict,
        )?;
        if let Some(table) = result.tables.first() {
            print!("{}", table.to_markdown());
        }
        if let Some(study) = &result.noise {
            print!("\n{}", study.to_markdown());
        }
        if let Some(rel) = &result.reliance {
            print!("\n{}", rel.to_markdown());
        }
        println!("\n{}", verdict.text);
        eprintln!(
            "wrote {} in {:.0} s",
            out_dir.join("report.md").display(),
            result.timings.elapsed_s()
        );
        summaries.push(SeedSummary::of(&result, &comparison.verdict.reference)?);
        let json_path = out_dir.join("report.json");
        let text = std::fs::read_to_string(&json_path)
            .with_context(|| format!("{}: cannot read back", json_path.display()))?;
        reports.insert(format!("{seed}"), serde_json::from_str(&text)?);
    }
    if several {
        let summary = summary_json(&summaries, &spec)?;
        kinseg_metrics::write_atomic(
            &args.out.join("report.json"),
            serde_json::to_string_pretty(&serde_json::json!({ "per_seed": reports }))?.as_bytes(),
        )?;
        kinseg_metrics::write_atomic(
            &args.out.join("summary.json"),
            serde_json::to_string_pretty(&summary)?.as_bytes(),
        )?;
        let mut md = seeds_markdown(&summary, &seeds);
        md.push_str(&format!(
            "\nWall-clock time of the whole run (synthesis, every seed's training, test and studies): {:.0} s.\n",
            started.elapsed().as_secs_f64()
        ));
        kinseg_metrics::write_atomic(&args.out.join("report.md"), md.as_bytes())?;
        print!("\n{md}");
        eprintln!("wrote {}", args.out.join("report.md").display());
    }
    Ok(())
}
