//! `kinseg compare`: the paper's experiment end to end. Optionally synthesises a dataset, trains each network
//! on the training split (keeping the weights best on validation), predicts the test videos clean and with
//! fBm smoke, evaluates every frame against the ground truth, and writes the report: `report.md` (Table 1's
//! layout: per test video median / IQR per method, clean and smoke, an overall row, the occluded frames, the
//! paired test of every method against the dual network), `report.json`, `report.csv`, box plots, one overlay
//! figure per test video and condition, and with `--kinematic-noise` the noise study's table and plot.
//!
//! Everything is written to `--out`, each file atomically; the dataset (with `--synth`) under `--out/data` and
//! the checkpoints under `--out/models/<model>/`, so `--resume` continues an interrupted run where it stopped.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context};
use clap::Args;
use kinseg::experiment::{Experiment, InputSize, Method, SimSource, SmokeSpec};
use kinseg::noise::NoiseStudy;
use kinseg_data::{generate, split_counts, Dataset, Split, SynthConfig, SynthJob, DEFAULT_ALPHA};
use kinseg_metrics::{
    write_atomic, write_box_plot, write_png, BoxPlotOptions, Dice, Iou, Report, Subset, Table,
    Threshold, OVERALL,
};
use kinseg_model::{load_checkpoint, load_split, LossKind, ModelKind, SimOnly, TrainConfig};
use serde_json::json;

use super::dataset_args::DatasetArgs;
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
    /// Methods, comma-separated: ternausnet11, rasnet, dual, sim-only.
    #[arg(long, default_value = "ternausnet11,rasnet,dual,sim-only")]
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
    /// Seed of the synthetic data, the initial weights, the data order and the smoke.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Smoke intensity.
    #[arg(long, default_value_t = DEFAULT_ALPHA)]
    alpha: f64,
    /// The kinematic-noise study: added base error levels in mm, comma-separated (e.g. 0,2,5,10).
    #[arg(long)]
    kinematic_noise: Option<String>,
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

/// The resolved settings of a run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
struct Settings {
    preset: &'static str,
    videos: usize,
    frames: usize,
    width: f64,
    height_px: usize,
    width_px: usize,
    epochs: usize,
    batch: usize,
    max_minutes: Option<f64>,
    seed: u64,
    smoke_alpha: f64,
    threshold: f64,
}

/// A preset: dataset size, network width and input size, training length.
struct Preset {
    name: &'static str,
    videos: usize,
    frames: usize,
    width: f64,
    size: (usize, usize),
    epochs: usize,
    batch: usize,
    max_minutes: Option<f64>,
}

const QUICK: Preset = Preset {
    name: "quick",
    videos: 4,
    frames: 6,
    width: 0.125,
    size: (128, 160),
    epochs: 2,
    batch: 2,
    max_minutes: None,
};

/// CPU scale: what the README's main command runs on a 2-core machine within 20 minutes: the paper's 14
/// videos (8/2/4) at 40 frames each (enough motion for overlapping and border-cut tools in the test videos),
/// networks at 1/8 width on 128×160 input, 12 epochs, with a 5-minute limit per network as a guard on slower
/// machines (the epochs done are reported).
const CPU: Preset = Preset {
    name: "cpu",
    videos: 14,
    frames: 40,
    width: 0.125,
    size: (128, 160),
    epochs: 12,
    batch: 4,
    max_minutes: Some(5.0),
};

const PAPER: Preset = Preset {
    name: "paper",
    videos: 14,
    frames: 300,
    width: 1.0,
    size: (256, 320),
    epochs: 50,
    batch: 4,
    max_minutes: None,
};

/// A method to compare.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Which {
    Net(ModelKind),
    SimOnly,
}

fn parse_models(text: &str) -> anyhow::Result<Vec<Which>> {
    let mut out = Vec::new();
    for name in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let w = if name == "sim-only" {
            Which::SimOnly
        } else {
            Which::Net(name.parse().with_context(|| {
                format!("--models {text:?}: {name:?} is not ternausnet11, rasnet, dual or sim-only")
            })?)
        };
        if out.contains(&w) {
            bail!("--models {text:?}: {name} is listed twice");
        }
        out.push(w);
    }
    if out.is_empty() {
        bail!("--models {text:?}: expected at least one of ternausnet11, rasnet, dual, sim-only");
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

fn settings(args: &CompareArgs) -> anyhow::Result<Settings> {
    let p = if args.quick {
        &QUICK
    } else if args.paper {
        &PAPER
    } else {
        &CPU
    };
    let (h, w) = match &args.size {
        Some(s) => parse_hw(s, "--size")?,
        None => p.size,
    };
    kinseg_model::check_size(h, w)?;
    let width = args.width.unwrap_or(p.width);
    kinseg_model::Width::new(width)?;
    let s = Settings {
        preset: p.name,
        videos: args.videos.unwrap_or(p.videos),
        frames: args.frames.unwrap_or(p.frames),
        width,
        height_px: h,
        width_px: w,
        epochs: args.epochs.unwrap_or(p.epochs),
        batch: args.batch.unwrap_or(p.batch),
        max_minutes: args.max_minutes.or(p.max_minutes),
        seed: args.seed,
        smoke_alpha: args.alpha,
        threshold: 0.3,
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

/// Runs `kinseg compare`.
pub fn run(args: &CompareArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    let methods = parse_models(&args.models)?;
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
    let mut timings: Vec<(String, f64)> = Vec::new();

    // 1. The dataset.
    let data_dir = match &args.data {
        Some(d) => d.clone(),
        None => {
            let t = Instant::now();
            let dir = args.out.join("data");
            synthesise(&dir, &s)?;
            timings.push(("synthesise".into(), t.elapsed().as_secs_f64()));
            dir
        }
    };
    let opened = args.dataset.open(&data_dir)?;
    let sim_methods: Vec<&str> = methods
        .iter()
        .filter_map(|m| match m {
            Which::Net(k) if k.needs_sim_mask() => Some(k.as_str()),
            Which::Net(_) => None,
            Which::SimOnly => Some("sim-only"),
        })
        .collect();
    opened.require_sim_masks(&sim_methods)?;
    opened.require_ground_truth("the comparison")?;
    let ds = opened.dataset;
    let test: Vec<_> = ds.split(Split::Test).collect();
    if test.is_empty() {
        bail!("{}: the dataset has no test video", data_dir.display());
    }

    // 2. Training.
    let nets: Vec<ModelKind> = methods
        .iter()
        .filter_map(|m| match m {
            Which::Net(k) => Some(*k),
            Which::SimOnly => None,
        })
        .collect();
    let mut training = serde_json::Map::new();
    if !nets.is_empty() {
        let t = Instant::now();
        let (h, w) = (s.height_px as u32, s.width_px as u32);
        let train = load_split(
            &ds,
            Split::Train,
            h,
            w,
            nets.iter().any(|k| k.needs_sim_mask()),
        )?;
        let val = load_split(
            &ds,
            Split::Val,
            h,
            w,
            nets.iter().any(|k| k.needs_sim_mask()),
        )?;
        if train.is_empty() || val.is_empty() {
            bail!(
                "{}: need training and validation frames ({} and {})",
                data_dir.display(),
                train.len(),
                val.len()
            );
        }
        timings.push(("load training data".into(), t.elapsed().as_secs_f64()));
        for &kind in &nets {
            let t = Instant::now();
            let summary = train_one(args, &s, kind, &train, &val)?;
            let secs = t.elapsed().as_secs_f64();
            eprintln!(
                "{kind}: {} epochs, best validation IoU {:.4} ({secs:.0} s)",
                summary.epochs_done, summary.best_val_iou
            );
            timings.push((format!("train {kind}"), secs));
            training.insert(
                kind.as_str().into(),
                json!({
                    "epochs_done": summary.epochs_done,
                    "best_val_iou": summary.best_val_iou,
                    "stopped_by_time": summary.stopped_by_time,
                    "seconds": secs,
                    "train_frames": train.len(),
                    "val_frames": val.len(),
                }),
            );
        }
    }

    // 3. Test: every method, clean and smoke.
    let mut exp = Experiment {
        methods: Vec::new(),
        metrics: vec![Box::new(Iou), Box::new(Dice)],
        smoke: Some(SmokeSpec {
            seed: s.seed,
            alpha: s.smoke_alpha,
        }),
        threshold: Threshold::new(s.threshold)?,
        batch: 4,
        reference: Some(ModelKind::Dual.as_str().to_string()),
        overlays: true,
    };
    for m in &methods {
        exp.methods.push(match m {
            Which::Net(kind) => {
                let path = model_dir(&args.out, *kind).join("best.safetensors");
                let (net, meta) = load_checkpoint(&path, Some(*kind))
                    .with_context(|| format!("{}: cannot load the checkpoint", path.display()))?;
                Method {
                    segmenter: Box::new(net),
                    input: InputSize::Resized {
                        height: meta.input_height as u32,
                        width: meta.input_width as u32,
                    },
                }
            }
            Which::SimOnly => Method {
                segmenter: Box::new(SimOnly),
                input: InputSize::Native,
            },
        });
    }
    let t = Instant::now();
    let n_test: usize = test.iter().map(|v| v.frames.len()).sum();
    let bar = progress_bar(n_test as u64, "test");
    let outcome = exp.run(&data_dir, &test, SimSource::Files, &|n| bar.inc(n))?;
    bar.finish_and_clear();
    timings.push(("test (clean + smoke)".into(), t.elapsed().as_secs_f64()));

    // 4. The kinematic-noise study.
    let noise = match &levels {
        Some(levels) => {
            let t = Instant::now();
            let study = noise_study(&mut exp, &outcome.reports, &data_dir, &test, levels, s.seed)?;
            timings.push(("kinematic-noise study".into(), t.elapsed().as_secs_f64()));
            Some(study)
        }
        None => None,
    };

    // 5. The report.
    let t = Instant::now();
    let iou = outcome
        .report("iou")
        .context("internal: the IoU report is missing")?;
    let subsets = report_subsets();
    let tables: Vec<Table> = outcome
        .reports
        .iter()
        .map(|r| r.table(&subsets))
        .collect::<Result<_, _>>()?;
    write_figures(&args.out, &outcome, iou)?;
    if let Some(study) = &noise {
        write_atomic(
            &args.out.join("kinematic_noise.csv"),
            study.to_csv().as_bytes(),
        )?;
        study.write_plot(&args.out.join("plots").join("kinematic_noise.svg"))?;
        study.write_plot(&args.out.join("plots").join("kinematic_noise.png"))?;
    }
    timings.push(("report".into(), t.elapsed().as_secs_f64()));
    timings.push(("total".into(), started.elapsed().as_secs_f64()));

    let provenance = provenance();
    let verdict = verdict(&tables[0]);
    let md = markdown(
        &s,
        &data_dir,
        &tables,
        noise.as_ref(),
        &training,
        &timings,
        &provenance,
        &verdict,
        &outcome,
    );
    let mut csv = String::new();
    for (i, t) in tables.iter().enumerate() {
        let body = t.to_csv();
        csv.push_str(if i == 0 {
            &body
        } else {
            body.split_once('\n').map_or("", |x| x.1)
        });
    }
    let report_json = json!({
        "provenance": provenance,
        "settings": s,
        "dataset": data_dir.display().to_string(),
        "training": training,
        "tables": tables.iter().map(|t| Ok(serde_json::from_str::<serde_json::Value>(&t.to_json()?)?))
            .collect::<anyhow::Result<Vec<_>>>()?,
        "verdict": verdict.json,
        "kinematic_noise": noise,
        "timings_s": timings.iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
    });
    write_atomic(&args.out.join("report.csv"), csv.as_bytes())?;
    write_atomic(
        &args.out.join("report.json"),
        serde_json::to_string_pretty(&report_json)?.as_bytes(),
    )?;
    // report.md last: its presence marks a finished run.
    write_atomic(&args.out.join("report.md"), md.as_bytes())?;
    print!("{}", tables[0].to_markdown());
    if let Some(study) = &noise {
        print!("\n{}", study.to_markdown());
    }
    println!("\n{}", verdict.text);
    eprintln!(
        "wrote {} in {:.0} s",
        args.out.join("report.md").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The report's sections: no smoke, smoke, and the occluded frames (tools overlapping or cut by the border)
/// without smoke, as the paper's "occluded frames" row.
fn report_subsets() -> Vec<Subset> {
    vec![
        Subset::clean(),
        Subset::smoke(),
        Subset::new("occluded frames, no smoke", Some(false), Some(true)),
    ]
}

/// Box-plot file stems of [`report_subsets`], in order.
const PLOT_STEMS: [&str; 3] = ["iou_no_smoke", "iou_smoke", "iou_occluded"];

fn model_dir(out: &Path, kind: ModelKind) -> PathBuf {
    out.join("models").join(kind.as_str())
}

fn synthesise(dir: &Path, s: &Settings) -> anyhow::Result<()> {
    let cfg = SynthConfig {
        videos: s.videos,
        frames: s.frames,
        seed: s.seed,
        ..SynthConfig::default()
    };
    if dir.join("manifest.toml").is_file() {
        let ds = Dataset::open(dir)
            .with_context(|| format!("{}: cannot reopen the synthetic dataset", dir.display()))?;
        let frames: Vec<usize> = ds.videos.iter().map(|v| v.frames.len()).collect();
        if ds.videos.len() != s.videos || frames.iter().any(|&f| f != s.frames) {
            bail!(
                "{}: holds {} synthetic videos of {:?} frames, this run asks for {} × {}; choose another --out",
                dir.display(),
                ds.videos.len(),
                frames,
                s.videos,
                s.frames
            );
        }
        eprintln!("reusing the synthetic dataset in {}", dir.display());
        return Ok(());
    }
    let bar = progress_bar((s.videos * s.frames) as u64, "synth");
    let job = SynthJob {
        skip_existing: true,
        ..SynthJob::default()
    };
    let summaries = generate(dir, &cfg, job, &|| bar.inc(1))
        .with_context(|| format!("synth into {}", dir.display()))?;
    bar.finish_and_clear();
    eprintln!(
        "synthesised {} videos × {} frames into {}",
        summaries.len(),
        s.frames,
        dir.display()
    );
    Ok(())
}

fn train_one(
    args: &CompareArgs,
    s: &Settings,
    kind: ModelKind,
    train: &[kinseg_model::Sample],
    val: &[kinseg_model::Sample],
) -> anyhow::Result<kinseg_model::TrainSummary> {
    let cfg = TrainConfig {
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
        seed: s.seed,
    };
    let dir = model_dir(&args.out, kind);
    let resume = args.resume && kinseg_model::train::last_path(&dir).is_file();
    let mut progress = TrainProgress::new(&format!("{kind} "), s.epochs);
    let summary = kinseg_model::train_with(&cfg, train, val, &dir, resume, None, &mut |e| {
        progress.on(e)
    })
    .with_context(|| format!("training {kind} into {}", dir.display()))?;
    progress.finish();
    Ok(summary)
}

/// Runs the sim-mask methods again with re-rendered masks at each level > 0 (level 0 is the main run) and
/// assembles one report per level, the image-only methods' scores copied from the main run.
fn noise_study(
    exp: &mut Experiment,
    base: &[Report],
    data_dir: &Path,
    test: &[&kinseg_data::Video],
    levels: &[f64],
    seed: u64,
) -> anyhow::Result<NoiseStudy> {
    let iou = base
        .iter()
        .find(|r| r.metric() == "iou")
        .context("internal: the IoU report is missing")?;
    let all = std::mem::take(&mut exp.methods);
    let (with_sim, without): (Vec<Method>, Vec<Method>) =
        all.into_iter().partition(|m| m.segmenter.needs_sim_mask());
    let sim_names: Vec<String> = with_sim
        .iter()
        .map(|m| m.segmenter.name().to_string())
        .collect();
    let names: Vec<String> = iou.method_names().iter().map(|s| s.to_string()).collect();
    let mut sub = Experiment {
        methods: with_sim,
        metrics: vec![Box::new(Iou)],
        smoke: exp.smoke,
        threshold: exp.threshold,
        batch: exp.batch,
        reference: None,
        overlays: false,
    };
    let mut reports: Vec<(f64, Report)> = Vec::new();
    let result = (|| -> anyhow::Result<()> {
        for &level in levels {
            if level == 0.0 || sub.methods.is_empty() {
                reports.push((level, iou.clone()));
                continue;
            }
            let n: usize = test.iter().map(|v| v.frames.len()).sum();
            let bar = progress_bar(n as u64, &format!("noise {level} mm"));
            let out = sub.run(
                data_dir,
                test,
                SimSource::Perturbed {
                    base_error_mm: level,
                    seed,
                },
                &|k| bar.inc(k),
            )?;
            bar.finish_and_clear();
            let r = out
                .report("iou")
                .context("internal: the noise run has no IoU report")?;
            if r.frames() != iou.frames() {
                bail!("internal: the noise run saw other frames than the main run");
            }
            let mut merged = Report::new("iou", iou.frames().to_vec());
            for name in &names {
                let scores = if sim_names.contains(name) {
                    r.scores(name)
                } else {
                    iou.scores(name)
                }
                .with_context(|| format!("internal: no scores of {name}"))?;
                merged.add_method(name.clone(), scores.to_vec())?;
            }
            reports.push((level, merged));
        }
        Ok(())
    })();
    // Put the methods back in their order.
    let mut back: Vec<Method> = std::mem::take(&mut sub.methods);
    back.extend(without);
    back.sort_by_key(|m| {
        names
            .iter()
            .position(|n| n == m.segmenter.name())
            .unwrap_or(usize::MAX)
    });
    exp.methods = back;
    result?;
    let refs: Vec<(f64, &Report)> = reports.iter().map(|(l, r)| (*l, r)).collect();
    Ok(NoiseStudy::from_reports(&refs)?)
}

fn write_figures(out: &Path, outcome: &kinseg::Outcome, iou: &Report) -> anyhow::Result<()> {
    let plots = out.join("plots");
    let overlays = out.join("overlays");
    for dir in [&plots, &overlays] {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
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

/// Where and from what the run came: commit, machine, date, command line.
fn provenance() -> serde_json::Value {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit = git(&["rev-parse", "HEAD"]);
    let dirty = git(&["status", "--porcelain", "--untracked-files=no"]).map(|s| !s.is_empty());
    let cpu = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    });
    let mem_gib = std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemTotal:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
            .map(|kb| (kb / 1024.0 / 1024.0 * 10.0).round() / 10.0)
    });
    let date = std::process::Command::new("date")
        .args(["-u", "+%Y-%m-%dT%H:%M:%SZ"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    json!({
        "commit": commit,
        "worktree_modified": dirty,
        "kinseg_version": env!("CARGO_PKG_VERSION"),
        "cpu": cpu,
        "cores": std::thread::available_parallelism().map(|n| n.get()).ok(),
        "memory_gib": mem_gib,
        "os": std::env::consts::OS,
        "arch": std::env::consts::ARCH,
        "date_utc": date,
        "command": std::env::args().collect::<Vec<_>>().join(" "),
    })
}

struct Verdict {
    text: String,
    json: serde_json::Value,
}

/// Overall medians of a section's methods, by name.
fn overall(table: &Table, section: &str) -> Vec<(String, f64)> {
    table
        .sections
        .iter()
        .find(|s| s.label == section)
        .and_then(|s| s.rows.iter().find(|r| r.label == OVERALL))
        .map(|r| {
            r.cells
                .iter()
                .map(|c| (c.method.clone(), c.summary.median))
                .collect()
        })
        .unwrap_or_default()
}

/// Whether the paper's ordering (dual > RASNet > TernausNet, a wider gap under smoke) holds, computed from the
/// IoU table.
fn verdict(iou: &Table) -> Verdict {
    let clean = overall(iou, &Subset::clean().label);
    let smoke = overall(iou, &Subset::smoke().label);
    let get = |v: &[(String, f64)], m: ModelKind| {
        v.iter().find(|(n, _)| n == m.as_str()).map(|(_, x)| *x)
    };
    let (d, r, t) = (ModelKind::Dual, ModelKind::Rasnet, ModelKind::Ternausnet11);
    let (Some(dc), Some(rc), Some(tc)) = (get(&clean, d), get(&clean, r), get(&clean, t)) else {
        return Verdict {
            text: "The paper's ordering is not assessed: it needs ternausnet11, rasnet and dual."
                .into(),
            json: serde_json::Value::Null,
        };
    };
    let pp = |x: f64| x * 100.0;
    let order_clean = dc > rc && rc > tc;
    let mut text = String::new();
    let mut ranked = clean
        .iter()
        .filter(|(n, _)| n != "sim-only")
        .cloned()
        .collect::<Vec<_>>();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    let _ = write!(
        text,
        "Paper's ordering dual > rasnet > ternausnet11 on clean test frames (overall median IoU): {}; observed {}.",
        if order_clean { "reproduced" } else { "not reproduced" },
        ranked
            .iter()
            .map(|(n, v)| format!("{n} {:.2} %", pp(*v)))
            .collect::<Vec<_>>()
            .join(" > ")
    );
    let gap_clean = dc - rc.max(tc);
    let mut j = json!({
        "clean_overall_median": {"dual": dc, "rasnet": rc, "ternausnet11": tc},
        "ordering_reproduced_clean": order_clean,
        "dual_minus_best_image_only_clean": gap_clean,
    });
    if let (Some(ds), Some(rs), Some(ts)) = (get(&smoke, d), get(&smoke, r), get(&smoke, t)) {
        let order_smoke = ds > rs && rs > ts;
        let gap_smoke = ds - rs.max(ts);
        let wider = gap_smoke > gap_clean;
        let _ = write!(
            text,
            " With smoke: {} (dual {:.2} %, rasnet {:.2} %, ternausnet11 {:.2} %). The dual network's margin over \
             the best image-only network is {:+.2} points clean and {:+.2} points with smoke: {} under smoke \
             (the paper: +6.22 clean, +4.68 with smoke over RASNet; +11.82 and +25.76 over TernausNet).",
            if order_smoke { "ordering reproduced" } else { "ordering not reproduced" },
            pp(ds),
            pp(rs),
            pp(ts),
            pp(gap_clean),
            pp(gap_smoke),
            if wider { "wider" } else { "not wider" }
        );
        j["smoke_overall_median"] = json!({"dual": ds, "rasnet": rs, "ternausnet11": ts});
        j["ordering_reproduced_smoke"] = json!(order_smoke);
        j["dual_minus_best_image_only_smoke"] = json!(gap_smoke);
        j["gap_wider_under_smoke"] = json!(wider);
    }
    Verdict { text, json: j }
}

#[allow(clippy::too_many_arguments)]
fn markdown(
    s: &Settings,
    data_dir: &Path,
    tables: &[Table],
    noise: Option<&NoiseStudy>,
    training: &serde_json::Map<String, serde_json::Value>,
    timings: &[(String, f64)],
    provenance: &serde_json::Value,
    verdict: &Verdict,
    outcome: &kinseg::Outcome,
) -> String {
    let mut md = String::new();
    let p = |k: &str| match &provenance[k] {
        serde_json::Value::Null => "unknown".to_string(),
        serde_json::Value::String(v) => v.clone(),
        v => v.to_string(),
    };
    let _ = writeln!(
        md,
        "# kinseg compare: TernausNet-11 vs RASNet vs the dual-branch network\n"
    );
    let _ = writeln!(md, "{}\n", verdict.text);
    let _ = writeln!(md, "## Run\n");
    let _ = writeln!(
        md,
        "- commit `{}`{}; kinseg {}\n- machine: {} ({} cores, {} GiB), {} {}\n- date (UTC): {}\n- command: `{}`\n- dataset: `{}`",
        p("commit"),
        if provenance["worktree_modified"] == json!(true) { " (with uncommitted changes)" } else { "" },
        p("kinseg_version"),
        p("cpu"),
        p("cores"),
        p("memory_gib"),
        p("os"),
        p("arch"),
        p("date_utc"),
        p("command"),
        data_dir.display()
    );
    let _ = writeln!(
        md,
        "- settings: preset {}, {} videos × {} frames, network width {}, input {}×{}, {} epochs, batch {}{}, seed {}, smoke α {}, threshold {}",
        s.preset,
        s.videos,
        s.frames,
        s.width,
        s.height_px,
        s.width_px,
        s.epochs,
        s.batch,
        s.max_minutes.map(|m| format!(", at most {m} min per network")).unwrap_or_default(),
        s.seed,
        s.smoke_alpha,
        s.threshold
    );
    if !training.is_empty() {
        let _ = writeln!(
            md,
            "\n| network | epochs | best validation IoU | training (s) |\n|:---|---:|---:|---:|"
        );
        for (name, t) in training {
            let _ = writeln!(
                md,
                "| {name} | {} | {:.4} | {:.0} |",
                t["epochs_done"],
                t["best_val_iou"].as_f64().unwrap_or(f64::NAN),
                t["seconds"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
    let _ = writeln!(md, "\n| stage | seconds |\n|:---|---:|");
    for (k, v) in timings {
        let _ = writeln!(md, "| {k} | {v:.1} |");
    }
    let _ = writeln!(md, "\n## Results (Table 1 layout)\n");
    for t in tables {
        let _ = writeln!(md, "{}", t.to_markdown());
    }
    if let Some(n) = noise {
        let _ = writeln!(md, "## Kinematic-noise study\n");
        let _ = writeln!(
            md,
            "Every PSM base of each test video moved by the given translation (norm) in a seeded direction, masks \
             rendered again from the recorded kinematics; image-only networks do not read the masks.\n"
        );
        let _ = writeln!(md, "{}", n.to_markdown());
        let _ = writeln!(md, "![kinematic noise](plots/kinematic_noise.svg)\n");
    }
    let _ = writeln!(md, "## Figures\n");
    let iou = outcome.report("iou");
    for (subset, stem) in report_subsets().into_iter().zip(PLOT_STEMS) {
        if iou.is_some_and(|r| !r.groups(&subset).is_empty()) {
            let _ = writeln!(md, "![IoU, {}](plots/{stem}.svg)\n", subset.label);
        } else {
            let _ = writeln!(md, "No test frame is in the subset \"{}\".\n", subset.label);
        }
    }
    for (video, cond) in outcome.overlays.keys() {
        let c = cond.as_str();
        let _ = writeln!(md, "![{video}, {c}](overlays/{video}_{c}.png)\n");
    }
    md
}
