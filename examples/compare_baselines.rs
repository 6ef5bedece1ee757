//! The paper's comparison through the library API, on a tiny synthetic dataset: the four plug-in traits
//! composed into the whole experiment, the kinematic-noise study included.
//!
//! - `KinematicSource`: each test video's recorded joint values (`VideoKinematics` hands the experiment a
//!   `Box<dyn KinematicSource>` per video);
//! - `MaskRenderer`: a `Box<dyn MaskRenderer>` per video draws the simulated tool masks from them, streamed batch
//!   by batch by a `SimMaskSource`; the noise study's added base error is a `RigAdjustment` on the rig, not a
//!   branch in the experiment;
//! - `Segmenter`: two trained networks (TernausNet-11, image only; the dual network, frame + simulated mask) and
//!   the sim-only baseline, side by side as `Box<dyn Segmenter>`;
//! - `Metric`: IoU and Dice as `Box<dyn Metric>`, chosen by name; one report each, printed in the paper's
//!   Table 1 layout, and the noise study's table.
//!
//! Past the construction of the parts (`main`'s first half), the experiment's code path (`run_experiment`)
//! names traits only.
//!
//! ```sh
//! cargo run --release --example compare_baselines [-- OUT_DIR]
//! ```
//! Without OUT_DIR a temporary folder is used. The networks are tiny (width 0.125, 64×96 input, 2 epochs) so the
//! example runs in well under a minute; `kinseg compare` is the same at any scale.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use kinseg::{BaseError, Experiment, InputCache, NoiseStudy, SmokeSpec};
use kinseg_data::{
    generate, read_gray, Dataset, RenderedSimulation, RendererFactory, SimMaskSource, Split,
    SynthConfig, SynthJob, Video,
};
use kinseg_metrics::{metrics_by_name, Metric, Subset, Threshold};
use kinseg_model::{load_split, train, ModelKind, Segmenter, SimOnly, TrainConfig};
use kinseg_render::{MaskRenderer, RasterOptions, Rasteriser};

/// The simulated masks of every video: drawn from its kinematics by `renderer`, each PSM base moved by
/// `base_error_mm` (0: as recorded).
fn simulation(
    renderer: fn() -> RendererFactory,
    base_error_mm: f64,
    seed: u64,
) -> kinseg::experiment::Result<Box<dyn SimMaskSource>> {
    let mut sims = RenderedSimulation::new().with_renderer(renderer());
    if base_error_mm > 0.0 {
        sims = sims.with_adjustment(BaseError::new(base_error_mm, seed)?);
    }
    Ok(Box::new(sims))
}

/// The experiment itself, through the traits alone: segmenters × metrics on the test videos, clean and with
/// smoke, with simulated masks from `sims`; then the noise study at `levels_mm` with masks from `sims_at`.
fn run_experiment(
    segmenters: Vec<Box<dyn Segmenter>>,
    metrics: Vec<Box<dyn Metric + Send + Sync>>,
    sims: &dyn SimMaskSource,
    sims_at: &dyn Fn(f64) -> kinseg::experiment::Result<Box<dyn SimMaskSource>>,
    data: &Path,
    test: &[&Video],
    levels_mm: &[f64],
) -> anyhow::Result<()> {
    let mut experiment = Experiment {
        methods: segmenters,
        metrics,
        smoke: Some(SmokeSpec {
            seed: 7,
            alpha: 0.5,
        }),
        threshold: Threshold::new(0.3)?,
        batch: 4,
        reference: Some("dual".into()),
        overlays: false,
        only: None,
        oracle: None,
        inputs: InputCache::default(),
    };
    let outcome = experiment.run(data, test, sims, &|_| {})?;
    for report in &outcome.reports {
        let table = report.table(&[Subset::clean(), Subset::smoke()])?;
        println!("{}", table.to_markdown());
    }
    let study = NoiseStudy::run(
        &mut experiment,
        "iou",
        &outcome.reports,
        data,
        test,
        levels_mm,
        sims_at,
        &mut (),
    )?;
    println!("{}", study.to_markdown());
    Ok(())
}

fn main() -> anyhow::Result<()> {
    let tmp;
    let out: PathBuf = match std::env::args_os().nth(1) {
        Some(dir) => PathBuf::from(dir),
        None => {
            tmp = tempfile::tempdir()?;
            tmp.path().to_path_buf()
        }
    };

    // A tiny synthetic dVRK dataset: 4 videos (2 train, 1 validation, 1 test) × 4 frames of 360×288.
    let data = out.join("data");
    let cfg = SynthConfig {
        videos: 4,
        frames: 4,
        width: 360,
        height: 288,
        seed: 3,
        ..SynthConfig::default()
    };
    generate(&data, &cfg, SynthJob::default(), &|| {})?;
    let ds = Dataset::open(&data)?;
    let test: Vec<_> = ds.split(Split::Test).collect();

    // MaskRenderer: the CPU rasteriser, behind `Box<dyn MaskRenderer>`, one per video.
    fn rasteriser() -> RendererFactory {
        Box::new(|| {
            Ok(Box::new(Rasteriser::new(RasterOptions::default())?) as Box<dyn MaskRenderer>)
        })
    }
    // KinematicSource → MaskRenderer: the masks drawn again from each test video's recording match the
    // dataset's own `simulation/` files, streamed in batches of 3.
    let sims = simulation(rasteriser, 0.0, 0)?;
    for video in &test {
        let mut masks = sims.for_video(video)?;
        let mut batch = Vec::new();
        for start in (0..masks.num_frames()).step_by(3) {
            let end = (start + 3).min(masks.num_frames());
            masks.masks_into(start..end, &mut batch)?;
            for (rec, mask) in video.frames[start..end].iter().zip(&batch) {
                let stored = read_gray(rec.simulation.as_ref().context("no simulated mask")?)?;
                if &stored != mask {
                    bail!(
                        "{} frame {}: the re-rendered mask differs from the dataset's",
                        video.name,
                        rec.name
                    );
                }
            }
        }
        println!(
            "{}: re-rendered {} simulated masks from its kinematics, identical to the dataset's",
            video.name,
            video.frames.len()
        );
    }

    // Segmenter: train two networks briefly, then line them up with the sim-only baseline.
    let (h, w) = (64, 96);
    let train_set = load_split(&ds, Split::Train, h, w, true)?;
    let val_set = load_split(&ds, Split::Val, h, w, true)?;
    let mut segmenters: Vec<Box<dyn Segmenter>> = Vec::new();
    for kind in [ModelKind::TERNAUSNET11, ModelKind::DUAL] {
        let tc = TrainConfig {
            model: kind,
            width: 0.125,
            input_height: h as usize,
            input_width: w as usize,
            epochs: 2,
            batch: 2,
            seed: 1,
            ..TrainConfig::default()
        };
        let dir = out.join("models").join(kind.as_str());
        let summary = train(&tc, &train_set, &val_set, &dir, false, &mut |_| {})?;
        println!(
            "{kind}: best validation IoU {:.3} after {} epochs",
            summary.best_val_iou, summary.epochs_done
        );
        // The checkpoint records the input size, which the network then reports (`Segmenter::input_size`).
        let (net, _) = kinseg_model::load_checkpoint(&summary.best, Some(kind))?;
        segmenters.push(Box::new(net));
    }
    segmenters.push(Box::new(SimOnly::native()));

    // Metric: IoU and Dice, by name.
    let metrics = metrics_by_name(&["iou", "dice"])?;

    let seed = 11;
    run_experiment(
        segmenters,
        metrics,
        sims.as_ref(),
        &|level| simulation(rasteriser, level, seed),
        &data,
        &test,
        &[0.0, 2.0, 5.0],
    )
}
