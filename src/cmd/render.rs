//! `kinseg render`: simulated tool masks from recorded kinematics.
//!
//! One PNG per time step, named by zero-padded index (`000.png`, `001.png`, …, at least 3 digits, more when there
//! are more than 1000 steps), each written atomically (`kinseg_io::write_png`). With `--parts` the EndoVis
//! part labels (10 shaft, 20 wrist, 30 jaws) go to `parts/NNN.png`; with `--depth` the depth along the optical
//! axis goes to `depth/NNN.png` as 16-bit PNG in units of 0.1 mm (value · 1e-4 = metres, 0 = no tool).
//!
//! Defaults: the rig of SPEC §2 (dVRK simulated set-up joints), the 720×576 camera with a 60° horizontal field of
//! view, the procedural Large Needle Driver on the dVRK's DH chain; with `--urdf` the kinematics and the meshes of a
//! robot description instead. Without `--ecm` the camera stays where the rig puts it. `--bag` reads every arm of a
//! ROS1 or ROS 2 recording at once, resampled onto one time grid (`kinseg_kinematics::readers::bag`). Frames are
//! rendered in parallel; the same inputs give byte-identical files.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

use super::scene_args::{arm_list, SceneFileArgs};
use super::shard::ShardArgs;
use clap::Args;
use image::{ImageBuffer, Luma};
use kinseg_data::KinematicsFiles;
use kinseg_kinematics::readers::bag::{read_recording, BagOptions};
use kinseg_kinematics::readers::matrix::Layout;
use kinseg_kinematics::{ArmKind, KinematicSource, Recording};
use kinseg_render::{
    psm_arms, render_steps_par, Outputs, RasterOptions, Rasteriser, RenderError, RenderedFrame,
    SceneBuilder, StereoView, ECM_ARM,
};

/// Arguments of `kinseg render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// PSM1 joint recording: the paper's 7×N matrix (6 joints then the jaw; 6×N, N×7 … accepted) or a `.csv`
    /// export of `measured_js`.
    #[arg(long, value_name = "FILE")]
    pub psm1: Option<PathBuf>,
    /// PSM2 joint recording (same formats).
    #[arg(long, value_name = "FILE")]
    pub psm2: Option<PathBuf>,
    /// ECM joint recording (4×N): moves the camera. Without it the camera stays where the rig puts it.
    #[arg(long, value_name = "FILE")]
    pub ecm: Option<PathBuf>,
    /// A recording of every arm at once: a ROS1 `.bag`, a ROS 2 bag (its folder, or the `.mcap` / `.db3` file).
    /// Every PSM and the ECM in it are rendered on one time grid (see --period-ms).
    #[arg(long, value_name = "BAG", conflicts_with_all = ["psm1", "psm2", "ecm", "layout"])]
    pub bag: Option<PathBuf>,
    /// With --bag: the time grid's period (ms); default: the message times of the bag's first arm (by name).
    #[arg(long, value_name = "MS", requires = "bag")]
    pub period_ms: Option<f64>,
    /// With --bag: the arms to render (`PSM1,PSM2,ECM`, case-insensitive); default: every PSM and ECM found.
    #[arg(long, value_name = "LIST", requires = "bag")]
    pub bag_arms: Option<String>,
    /// With --bag: time messages by when the recorder received them, not by their header stamps.
    #[arg(long, requires = "bag")]
    pub use_record_time: bool,
    /// Also write part labels (10 shaft, 20 wrist, 30 jaws) to DIR/parts/NNN.png.
    #[arg(long)]
    pub parts: bool,
    /// Also write depth (16-bit PNG, 0.1 mm units, 0 = no tool) to DIR/depth/NNN.png.
    #[arg(long)]
    pub depth: bool,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Supersampling factor per axis (1 … 8): each pixel is set where most of its sub-pixels are covered.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub supersample: u32,
    /// Which camera of a stereo pair (`right` needs a baseline: `baseline_m`, a camera_info pair or OpenCV's `T`).
    #[arg(long, default_value = "left", value_name = "left|right")]
    pub view: String,
    /// Near clipping plane (m): geometry closer to the camera plane is cut away.
    #[arg(long, default_value_t = 1e-3, value_name = "M")]
    pub z_near_m: f64,
    /// Matrix layout when the shape is ambiguous: joints-by-rows (7×N) or joints-by-columns (N×7).
    #[arg(long, value_name = "LAYOUT")]
    pub layout: Option<String>,
    /// Accept joint values outside the joint limits.
    #[arg(long)]
    pub allow_out_of_limits: bool,
    /// Keep masks that already exist in the output folder.
    #[arg(long)]
    skip_existing: bool,
    #[command(flatten)]
    scene: SceneFileArgs,
    #[command(flatten)]
    shard: ShardArgs,
}

/// Runs `kinseg render`.
pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    // A bad --layout fails before any file is read.
    args.layout
        .as_deref()
        .map(str::parse::<Layout>)
        .transpose()?;
    let view: StereoView = args.view.parse()?;
    let camera = args.scene.camera(view)?.unwrap_or_default();
    let rig = args.scene.rig()?;
    let (arm, model) = args.scene.instrument()?;
    let options = RasterOptions {
        z_near_m: args.z_near_m,
        supersample: args.supersample,
        ..RasterOptions::default()
    };
    options.validate()?;

    // Recordings (the PSMs by name, the ECM as `ECM`), checked before anything is rendered.
    let recording = match &args.bag {
        Some(bag) => bag_recording(args, bag)?,
        None => KinematicsFiles {
            psm1: args.psm1.clone(),
            psm2: args.psm2.clone(),
            psm3: None,
            ecm: args.ecm.clone(),
            layout: args.layout.clone(),
        }
        .read_recording()?,
    };
    let arms = psm_arms(&recording);
    let Some(first) = arms.first().and_then(|a| recording.arm(a)) else {
        bail!("nothing to render: give --psm1 and/or --psm2 with a joint recording, or --bag");
    };
    for name in &arms {
        if let Some(t) = recording.arm(name) {
            t.check_psm(&*arm, args.allow_out_of_limits)?;
        }
    }
    if let Some(t) = recording.arm(ECM_ARM) {
        t.check_chain(rig.ecm_chain(), args.allow_out_of_limits)?;
    }
    let num_steps = recording.num_steps();
    if num_steps == 0 {
        bail!("{}: no time steps to render", first.source);
    }
    let builder = SceneBuilder::with_arm(rig, arm, model).with_view(&camera, view)?;
    builder
        .check_arms(arms.iter().map(String::as_str))
        .with_context(|| match &args.scene.rig {
            Some(p) => format!("{}: the rig does not place every recorded arm", p.display()),
            None => "the default rig does not place every recorded arm".to_string(),
        })?;

    let shard = args.shard.resolve()?;

    // Output folders, each free of PNGs that are not this recording's.
    let mask_dir = args.out.clone();
    let parts_dir = args.out.join("parts");
    let depth_dir = args.out.join("depth");
    let digits = (num_steps - 1).to_string().len().max(3);
    for (dir, wanted) in [
        (&mask_dir, true),
        (&parts_dir, args.parts),
        (&depth_dir, args.depth),
    ] {
        if wanted {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("{}: cannot create the output folder", dir.display()))?;
            refuse_foreign_pngs(dir, num_steps, digits)?;
        }
    }
    let outputs = Outputs {
        labels: args.parts,
        depth: args.depth,
    };

    // This shard's steps, less those already rendered when asked to skip them.
    let steps: Vec<usize> = shard
        .items(num_steps)
        .filter(|&step| {
            !(args.skip_existing && mask_dir.join(format!("{step:0digits$}.png")).is_file())
        })
        .collect();
    let bar = crate::cmd::progress::progress_bar(steps.len() as u64, "render");
    let arm_names: Vec<&str> = arms.iter().map(String::as_str).collect();
    render_steps_par(
        || Rasteriser::new(options),
        &camera,
        outputs,
        steps.len(),
        |k, scene| builder.build_step_into(&recording, steps[k], &arm_names, scene),
        |k, frame| {
            let name = format!("{:0digits$}.png", steps[k]);
            write_frame(
                frame,
                &mask_dir.join(&name),
                &parts_dir.join(&name),
                &depth_dir.join(&name),
            )?;
            bar.inc(1);
            Ok(())
        },
    )?;
    bar.finish_and_clear();
    println!(
        "rendered {} of {num_steps} time steps ({}×{}) to {}",
        steps.len(),
        camera.width_px,
        camera.height_px,
        args.out.display()
    );
    Ok(())
}

/// Refuses an output folder holding a PNG that is not one of this recording's `num_steps` masks (`000.png` …,
/// `digits` wide): whoever reads the folder lists its PNGs, so a longer render's left-over masks would be read as
/// this one's. PNGs of this recording's step names (another shard's, or a killed run's) are allowed.
fn refuse_foreign_pngs(dir: &Path, num_steps: usize, digits: usize) -> anyhow::Result<()> {
    let unlisted = || format!("{}: cannot list the output folder", dir.display());
    let mut foreign = Vec::new();
    for entry in std::fs::read_dir(dir).with_context(unlisted)? {
        let name = entry
            .with_context(unlisted)?
            .file_name()
            .to_string_lossy()
            .into_owned();
        let Some(stem) = name.strip_suffix(".png") else {
            continue;
        };
        let ours = stem.len() == digits
            && stem.bytes().all(|b| b.is_ascii_digit())
            && stem.parse::<usize>().is_ok_and(|k| k < num_steps);
        if !ours {
            foreign.push(name);
        }
    }
    if foreign.is_empty() {
        return Ok(());
    }
    foreign.sort();
    let more = if foreign.len() > 3 {
        format!(" and {} more", foreign.len() - 3)
    } else {
        String::new()
    };
    bail!(
        "{}: holds {}{more}, not among this recording's {num_steps} time steps ({:0digits$}.png … {:0digits$}.png); they would be read with this render's masks: remove them or choose another --out",
        dir.display(),
        foreign[..foreign.len().min(3)].join(", "),
        0,
        num_steps - 1
    )
}

/// The PSMs (by name) and the ECM (as `ECM`) of `--bag`, on one time grid.
fn bag_recording(args: &RenderArgs, bag: &Path) -> anyhow::Result<Recording> {
    let period_s = match args.period_ms {
        Some(ms) if ms.is_finite() && ms > 0.0 => Some(ms * 1e-3),
        Some(ms) => bail!("--period-ms {ms}: expected a positive number of milliseconds"),
        None => None,
    };
    let options = BagOptions {
        arms: arm_list(args.bag_arms.as_deref()),
        period_s,
        use_record_time: args.use_record_time,
    };
    let read = read_recording(bag, &options)?;
    let mut recording = Recording::new();
    let mut has_ecm = false;
    for (name, t) in read.arms() {
        match t.kind {
            ArmKind::Psm => recording.insert(name, t.clone())?,
            ArmKind::Ecm if !has_ecm => {
                has_ecm = true;
                recording.insert(ECM_ARM, t.clone())?;
            }
            ArmKind::Ecm => bail!(
                "{}: holds several ECMs; choose one with --bag-arms",
                bag.display()
            ),
        }
    }
    Ok(recording)
}

fn write_frame(
    frame: &RenderedFrame,
    mask: &Path,
    parts: &Path,
    depth: &Path,
) -> Result<(), RenderError> {
    kinseg_io::write_png(mask, &frame.mask).map_err(render_error)?;
    if let Some(labels) = &frame.labels {
        kinseg_io::write_png(parts, labels).map_err(render_error)?;
    }
    if let Some(d) = &frame.depth_m {
        let units: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_fn(d.width(), d.height(), |x, y| {
                // 0.1 mm units, rounded; 0 stays "no tool".
                Luma([(f64::from(d.get_pixel(x, y).0[0]) * 1e4)
                    .round()
                    .clamp(0.0, 65535.0) as u16])
            });
        kinseg_io::write_png(depth, &units).map_err(render_error)?;
    }
    Ok(())
}

/// A failed PNG write as the renderer's error (the frame callback's type), naming the file.
fn render_error(e: kinseg_io::IoError) -> RenderError {
    let path = e.path().to_path_buf();
    let source = match e {
        kinseg_io::IoError::Read { source, .. } | kinseg_io::IoError::Write { source, .. } => {
            source
        }
        other => std::io::Error::other(other.to_string()),
    };
    RenderError::Write { path, source }
}
