//! `kinseg render`: simulated tool masks from recorded kinematics.
//!
//! One PNG per time step, named by zero-padded index (`000.png`, `001.png`, …, at least 3 digits, more when there
//! are more than 1000 steps), each written atomically (`NNN.png.tmp`, then renamed). With `--parts` the EndoVis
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
use image::{ImageBuffer, ImageFormat, Luma};
use kinseg_kinematics::readers::bag::{read_recording, BagOptions};
use kinseg_kinematics::readers::matrix::Layout;
use kinseg_kinematics::readers::read_trajectory;
use kinseg_kinematics::{ArmKind, JointTrajectory};
use kinseg_render::{
    render_steps_par, Outputs, RasterOptions, RenderError, RenderedFrame, SceneBuilder, StereoView,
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
    let layout: Option<Layout> = args.layout.as_deref().map(str::parse).transpose()?;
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

    // Recordings, checked before anything is rendered.
    let (arms, ecm) = match &args.bag {
        Some(bag) => bag_arms(args, bag)?,
        None => {
            let mut arms: Vec<(String, JointTrajectory)> = Vec::new();
            for (name, path) in [("PSM1", &args.psm1), ("PSM2", &args.psm2)] {
                if let Some(path) = path {
                    arms.push((
                        name.to_string(),
                        read_trajectory(path, ArmKind::Psm, layout)?,
                    ));
                }
            }
            let ecm = args
                .ecm
                .as_ref()
                .map(|path| read_trajectory(path, ArmKind::Ecm, layout))
                .transpose()?;
            (arms, ecm)
        }
    };
    if arms.is_empty() {
        bail!("nothing to render: give --psm1 and/or --psm2 with a joint recording, or --bag");
    }
    for (_, t) in &arms {
        t.check_psm(&*arm, args.allow_out_of_limits)?;
    }
    if let Some(t) = &ecm {
        t.check_chain(rig.ecm_chain(), args.allow_out_of_limits)?;
    }
    let num_steps = arms[0].1.num_steps();
    for t in arms.iter().map(|(_, t)| t).chain(ecm.as_ref()) {
        if t.num_steps() != num_steps {
            bail!(
                "the recordings have different lengths: {}",
                arms.iter()
                    .map(|(n, t)| format!("{n} {} ({} steps)", t.source, t.num_steps()))
                    .chain(ecm.iter().map(|t| format!(
                        "ECM {} ({} steps)",
                        t.source,
                        t.num_steps()
                    )))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
    }
    if num_steps == 0 {
        bail!("{}: no time steps to render", arms[0].1.source);
    }
    let builder = SceneBuilder::with_arm(rig, arm, model).with_view(&camera, view)?;
    builder
        .check_arms(arms.iter().map(|(n, _)| n.as_str()))
        .with_context(|| match &args.scene.rig {
            Some(p) => format!("{}: the rig does not place every recorded arm", p.display()),
            None => "the default rig does not place every recorded arm".to_string(),
        })?;

    let shard = args.shard.resolve()?;

    // Output folders.
    let mask_dir = args.out.clone();
    let parts_dir = args.out.join("parts");
    let depth_dir = args.out.join("depth");
    for (dir, wanted) in [
        (&mask_dir, true),
        (&parts_dir, args.parts),
        (&depth_dir, args.depth),
    ] {
        if wanted {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("{}: cannot create the output folder", dir.display()))?;
        }
    }
    let digits = (num_steps - 1).to_string().len().max(3);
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
    render_steps_par(
        &options,
        &camera,
        outputs,
        steps.len(),
        |k, scene| {
            let step = steps[k];
            let qs: Vec<(&str, &[f64])> = arms
                .iter()
                .map(|(name, t)| (name.as_str(), t.step(step).unwrap_or_default()))
                .collect();
            let ecm_q = ecm
                .as_ref()
                .and_then(|t| t.step(step))
                .and_then(|q| <[f64; 4]>::try_from(q).ok());
            builder.build_into(&qs, ecm_q.as_ref(), scene)
        },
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

/// Named PSM recordings and the ECM's, all of one length.
type Recordings = (Vec<(String, JointTrajectory)>, Option<JointTrajectory>);

/// The PSMs and the ECM of `--bag`, on one time grid.
fn bag_arms(args: &RenderArgs, bag: &Path) -> anyhow::Result<Recordings> {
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
    let recording = read_recording(bag, &options)?;
    let mut psms = Vec::new();
    let mut ecm = None;
    for (name, t) in recording.arms() {
        match t.kind {
            ArmKind::Psm => psms.push((name.to_string(), t.clone())),
            ArmKind::Ecm if ecm.is_none() => ecm = Some(t.clone()),
            ArmKind::Ecm => bail!(
                "{}: holds several ECMs; choose one with --bag-arms",
                bag.display()
            ),
        }
    }
    Ok((psms, ecm))
}

fn write_frame(
    frame: &RenderedFrame,
    mask: &Path,
    parts: &Path,
    depth: &Path,
) -> Result<(), RenderError> {
    write_png_atomic(mask, |buf| frame.mask.write_to(buf, ImageFormat::Png))?;
    if let Some(labels) = &frame.labels {
        write_png_atomic(parts, |buf| labels.write_to(buf, ImageFormat::Png))?;
    }
    if let Some(d) = &frame.depth_m {
        let units: ImageBuffer<Luma<u16>, Vec<u16>> =
            ImageBuffer::from_fn(d.width(), d.height(), |x, y| {
                // 0.1 mm units, rounded; 0 stays "no tool".
                Luma([(f64::from(d.get_pixel(x, y).0[0]) * 1e4)
                    .round()
                    .clamp(0.0, 65535.0) as u16])
            });
        write_png_atomic(depth, |buf| units.write_to(buf, ImageFormat::Png))?;
    }
    Ok(())
}

/// Encodes in memory, writes `path.tmp`, renames it to `path`: a file that exists is complete.
fn write_png_atomic(
    path: &Path,
    encode: impl FnOnce(&mut std::io::Cursor<Vec<u8>>) -> image::ImageResult<()>,
) -> Result<(), RenderError> {
    let io_err = |path: &Path, source: std::io::Error| RenderError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut buf = std::io::Cursor::new(Vec::new());
    encode(&mut buf).map_err(|e| io_err(path, std::io::Error::other(e)))?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    if let Err(e) = std::fs::write(&tmp, buf.get_ref()) {
        let _ = std::fs::remove_file(&tmp);
        return Err(io_err(&tmp, e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        io_err(path, e)
    })
}
