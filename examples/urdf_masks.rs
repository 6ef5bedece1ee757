//! Masks from a robot's own description beside the procedural tool: the shipped SurRoL PSM URDF (its instrument
//! links' meshes, driven through the dVRK's joint order) and the procedural Large Needle Driver on the dVRK's DH
//! chain, for the example recording (60 steps, both arms, default rig). Prints their mutual IoU per step and
//! writes a 2 × 2 figure of four steps at 360×288 (white: both, orange: URDF only, blue: procedural only; steps
//! 0, 20, 40, 59 left to right, top to bottom).
//!
//! ```sh
//! cargo run --release --example urdf_masks -- docs/figures/urdf_vs_procedural.png
//! ```

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context};
use kinseg_data::KinematicsFiles;
use kinseg_kinematics::{ArmKinematics, KinematicSource, Psm, Rig};
use kinseg_render::{
    psm_arms, Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder,
    ToolModel, UrdfTool, UrdfToolOptions,
};

fn main() -> anyhow::Result<()> {
    let args: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    let [figure] = args.as_slice() else {
        bail!("usage: urdf_masks FIGURE.png");
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let urdf = UrdfTool::load(
        &root.join("examples/data/surrol/psm/psm.urdf"),
        &UrdfToolOptions::default(),
    )?;
    let recording = KinematicsFiles {
        psm1: Some(root.join("examples/data/psm1.txt")),
        psm2: Some(root.join("examples/data/psm2.txt")),
        ..KinematicsFiles::default()
    }
    .read_recording()?;
    let arms = psm_arms(&recording);
    for name in &arms {
        if let Some(t) = recording.arm(name) {
            t.check_psm(&urdf.arm as &dyn ArmKinematics, false)?;
        }
    }
    let arms: Vec<&str> = arms.iter().map(String::as_str).collect();
    let steps = recording.num_steps();
    let builders = [
        SceneBuilder::new(Rig::default(), urdf.arm.clone(), Arc::clone(&urdf.model)),
        SceneBuilder::new(
            Rig::default(),
            Psm::large_needle_driver(),
            Arc::new(ToolModel::large_needle_driver()),
        ),
    ];
    let camera = Camera::default().resized(360, 288)?;
    let (w, h) = (camera.width_px, camera.height_px);
    let mut renderer = Rasteriser::new(RasterOptions::default())?;
    let mut scenes = [Scene::default(), Scene::default()];
    let mut masks = [
        vec![0u8; camera.pixel_count()],
        vec![0u8; camera.pixel_count()],
    ];
    let panels = [0, steps / 3, 2 * steps / 3, steps.saturating_sub(1)];
    let mut figure_img = image::RgbImage::new(2 * w, 2 * h);
    let mut ious = Vec::with_capacity(steps);
    for step in 0..steps {
        for ((builder, scene), mask) in builders.iter().zip(&mut scenes).zip(&mut masks) {
            builder.build_step_into(&recording, step, &arms, scene)?;
            renderer.render(scene, &camera, &mut RenderTarget::mask_only(mask))?;
        }
        let (mut inter, mut union) = (0usize, 0usize);
        for (a, b) in masks[0].iter().zip(&masks[1]) {
            inter += usize::from(*a != 0 && *b != 0);
            union += usize::from(*a != 0 || *b != 0);
        }
        ious.push(if union == 0 {
            1.0
        } else {
            inter as f64 / union as f64
        });
        if let Some(k) = panels.iter().position(|&p| p == step) {
            let (x0, y0) = ((k as u32 % 2) * w, (k as u32 / 2) * h);
            for y in 0..h {
                for x in 0..w {
                    let i = (y * w + x) as usize;
                    let colour = match (masks[0][i] != 0, masks[1][i] != 0) {
                        (true, true) => [255, 255, 255],
                        (true, false) => [255, 140, 0],
                        (false, true) => [40, 120, 255],
                        (false, false) => [0, 0, 0],
                    };
                    figure_img.put_pixel(x0 + x, y0 + y, image::Rgb(colour));
                }
            }
        }
    }
    // Grey lines between the panels.
    for t in 0..2 {
        for y in 0..2 * h {
            figure_img.put_pixel(w - 1 + t, y, image::Rgb([96, 96, 96]));
        }
        for x in 0..2 * w {
            figure_img.put_pixel(x, h - 1 + t, image::Rgb([96, 96, 96]));
        }
    }
    if let Some(dir) = figure.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create", dir.display()))?;
    }
    kinseg_io::write_png(figure, &figure_img)?;
    let mut sorted = ious.clone();
    sorted.sort_by(f64::total_cmp);
    let median = if sorted.is_empty() {
        bail!("the recordings have no time steps");
    } else if sorted.len() % 2 == 1 {
        sorted[sorted.len() / 2]
    } else {
        0.5 * (sorted[sorted.len() / 2 - 1] + sorted[sorted.len() / 2])
    };
    // The two descriptions of the same instrument must agree on where it is (its own check, for CI).
    if median < 0.85 {
        bail!("median mutual IoU {median:.3} < 0.85: the URDF and the DH chain disagree");
    }
    println!(
        "URDF meshes (SurRoL PSM) vs procedural Large Needle Driver, {steps} steps at {w}×{h}: mutual IoU median \
         {median:.3}, min {:.3}, max {:.3}; figure (steps {panels:?}) in {}",
        sorted[0],
        sorted[sorted.len() - 1],
        figure.display()
    );
    Ok(())
}
