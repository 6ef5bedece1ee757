//! Simulated tool masks from a recording, through the library API: read the paper's 7×N matrices, place the
//! arms with the default rig, render each time step and write the masks.
//!
//! ```sh
//! cargo run --release --example render_from_kinematics -- examples/data/psm1.txt examples/data/psm2.txt out/
//! ```

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Context};
use kinseg_kinematics::readers::matrix::read_matrix;
use kinseg_kinematics::{ArmKind, Psm, Rig};
use kinseg_render::{
    Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder, ToolModel,
};

fn main() -> anyhow::Result<()> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [psm1, psm2, out] = args.as_slice() else {
        bail!("usage: render_from_kinematics PSM1.txt PSM2.txt OUT_DIR");
    };
    let psm = Psm::large_needle_driver();
    let recordings = [
        ("PSM1", read_matrix(psm1, ArmKind::Psm, None)?),
        ("PSM2", read_matrix(psm2, ArmKind::Psm, None)?),
    ];
    for (_, t) in &recordings {
        t.check_psm(&psm, false)?;
    }
    let steps = recordings
        .iter()
        .map(|(_, t)| t.num_steps())
        .min()
        .unwrap_or(0);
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
        let arms: Vec<(&str, &[f64])> = recordings
            .iter()
            .map(|(name, t)| (*name, t.step(step).unwrap_or_default()))
            .collect();
        builder.build_into(&arms, None, &mut scene)?;
        renderer.render(&scene, &camera, &mut RenderTarget::mask_only(&mut mask))?;
        covered += mask.iter().filter(|&&v| v != 0).count();
        let path = out.join(format!("{step:03}.png"));
        kinseg_groundtruth::write_gray_atomic(&path, &mask)?;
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
