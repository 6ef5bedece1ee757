//! The paper's comparison through the library API, on a tiny synthetic dataset: how the four plug-in traits
//! compose.
//!
//! - `KinematicSource`: a test video's recorded joint values, read from its files into a `Recording`;
//! - `MaskRenderer`: the CPU rasteriser draws the simulated tool masks from them (checked against the dataset's
//!   own `simulation/` masks);
//! - `Segmenter`: two trained networks (TernausNet-11, image only; the dual network, frame + simulated mask) and
//!   the sim-only baseline, side by side as `Box<dyn Segmenter>`;
//! - `Metric`: IoU and Dice as `Box<dyn Metric>`, one report each, printed in the paper's Table 1 layout.
//!
//! ```sh
//! cargo run --release --example compare_baselines [-- OUT_DIR]
//! ```
//! Without OUT_DIR a temporary folder is used. The networks are tiny (width 0.125, 64×96 input, 2 epochs) so the
//! example runs in well under a minute; `kinseg compare` is the same at any scale.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Context};
use kinseg::{Experiment, InputSize, Method, SimSource, SmokeSpec};
use kinseg_data::{generate, read_gray, Dataset, Split, SynthConfig, SynthJob};
use kinseg_kinematics::readers::read_trajectory;
use kinseg_kinematics::{ArmKind, KinematicSource, Psm, Recording, Rig};
use kinseg_metrics::{Dice, Iou, Metric, Subset, Threshold};
use kinseg_model::{load_split, train, ModelKind, Segmenter, SimOnly, TrainConfig};
use kinseg_render::{
    Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder, ToolModel,
};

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

    // KinematicSource + MaskRenderer: the test video's simulated masks, drawn again from its recording.
    let video = test.first().context("no test video")?;
    let files = video.kinematics.as_ref().context("no kinematics files")?;
    let mut recording = Recording::new();
    for (arm, path) in files.psms() {
        recording.insert(
            arm,
            read_trajectory(path, ArmKind::Psm, files.parsed_layout()?)?,
        )?;
    }
    let source: &dyn KinematicSource = &recording;
    let rig = Rig::from_file(video.rig.as_ref().context("no rig")?)?;
    let camera = Camera::from_file(video.camera.as_ref().context("no camera")?)?;
    let builder = SceneBuilder::new(
        rig,
        Psm::large_needle_driver(),
        Arc::new(ToolModel::large_needle_driver()),
    );
    let mut renderer: Box<dyn MaskRenderer> = Box::new(Rasteriser::new(RasterOptions::default())?);
    let mut scene = Scene::default();
    let mut mask = image::GrayImage::new(camera.width_px, camera.height_px);
    let arms = source.arm_names();
    for (step, rec) in video.frames.iter().enumerate() {
        let q: Vec<(&str, &[f64])> = arms
            .iter()
            .filter_map(|a| source.joints(a, step).map(|q| (a.as_str(), q)))
            .collect();
        builder.build_into(&q, None, &mut scene)?;
        renderer.render(&scene, &camera, &mut RenderTarget::mask_only(&mut mask))?;
        let stored = read_gray(rec.simulation.as_ref().context("no simulated mask")?)?;
        if stored != mask {
            bail!(
                "frame {}: the re-rendered mask differs from the dataset's",
                rec.name
            );
        }
    }
    println!(
        "re-rendered {} simulated masks of {} from its kinematics: identical to the dataset's",
        video.frames.len(),
        video.name
    );

    // Segmenter: train two networks briefly, then line them up with the sim-only baseline.
    let (h, w) = (64, 96);
    let train_set = load_split(&ds, Split::Train, h, w, true)?;
    let val_set = load_split(&ds, Split::Val, h, w, true)?;
    let mut methods = Vec::new();
    for kind in [ModelKind::Ternausnet11, ModelKind::Dual] {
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
        let (net, _) = kinseg_model::load_checkpoint(&summary.best, Some(kind))?;
        let segmenter: Box<dyn Segmenter> = Box::new(net);
        methods.push(Method {
            segmenter,
            input: InputSize::Resized {
                height: h,
                width: w,
            },
        });
    }
    methods.push(Method {
        segmenter: Box::new(SimOnly),
        input: InputSize::Native,
    });

    // Metric: IoU and Dice; one experiment runs every segmenter clean and with smoke.
    let metrics: Vec<Box<dyn Metric + Send + Sync>> = vec![Box::new(Iou), Box::new(Dice)];
    let experiment = Experiment {
        methods,
        metrics,
        smoke: Some(SmokeSpec {
            seed: 7,
            alpha: 0.5,
        }),
        threshold: Threshold::new(0.3)?,
        batch: 4,
        reference: Some("dual".into()),
        overlays: false,
    };
    let outcome = experiment.run(&data, &test, SimSource::Files, &|_| {})?;
    for report in &outcome.reports {
        let table = report.table(&[Subset::clean(), Subset::smoke()])?;
        println!("{}", table.to_markdown());
    }
    Ok(())
}
