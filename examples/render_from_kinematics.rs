//! Simulated tool masks from a recording, through the library API: read the paper's 7×N matrices into a
//! `Recording` (a `KinematicSource`), place the arms with the default rig, render each time step and write the
//! masks.
//!
//! ```sh
//! cargo run --release --example render_from_kinematics -- examples/data/psm1.txt examples/data/psm2.txt out/
//! ```

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Context};
use kinseg_data::KinematicsFiles;
use kinseg_kinematics::{KinematicSource, Psm, Rig};
use kinseg_render::{
    psm_arms, Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder,
    ToolModel,
};

fn main() -> anyhow::Result<()> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [psm1, psm2, out] = args.as_slice() else {
        bail!("usage: render_from_kinematics PSM1.txt PSM2.txt OUT_DIR");
    };
    let psm = Psm::large_needle_driver();
    // The KinematicSource: both arms' files read into one recording (same length, checked).
    let recording = KinematicsFiles {
        psm1: Some(psm1.clone()),
        psm2: Some(psm2.clone()),
        ..KinematicsFiles::default()
    }
    .read_recording()?;
    let arms = psm_arms(&recording);
    for name in &arms {
        if let Some(t) = recording.arm(name) {
            t.check_psm(&psm, false)?;
        }
    }
    let arms: Vec<&str> = arms.iter().map(String::as_str).collect();
    let steps = recording.num_steps();
    // The four traits' renderer side: a SceneBuilder turns joint values into posed tools in the OpenCV camera
    // frame; any MaskRenderer (here the CPU rasteriser) draws them into a caller-owned buffer.
    let builder = SceneBuilder::new(
        Rig::default(),
        psm,
        Arc::new(ToolModel::large_needle_driver()),
    );
    let camera = Camera::default();
    let mut renderer: Box<dyn MaskRenderer> = Box::new(Rasteriser::new(RasterOptions::default())?);
    let mut scene = Scene::default();
    let mut mask = image::GrayImage::new(camera.width_px, camera.height_px);
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let mut covered = 0usize;
    for step in 0..steps {
        builder.build_step_into(&recording, step, &arms, &mut scene)?;
        renderer.render(&scene, &camera, &mut RenderTarget::mask_only(&mut mask))?;
        covered += mask.iter().filter(|&&v| v != 0).count();
        let path = out.join(format!("{step:03}.png"));
        kinseg_io::write_png(&path, &mask)?;
    }
    println!(
        "rendered {steps} masks of {}×{} into {} (mean tool area {:.1} %)",
        camera.width_px,
        camera.height_px,
        out.display(),
        100.0 * covered as f64 / (steps.max(1) * camera.pixel_count()) as f64
    );
    Ok(())
}
