//! The README's calibration figure: one synthetic video calibrated from its ground truth (the options
//! `kinseg calibrate --target ground-truth` uses: the defaults with the ground truth's prior weight), and four of its frames, evenly spaced, at half resolution in a
//! 2 × 2 grid (frames in reading order), each with three outlines: the target (ground truth) green, the mask the
//! uncorrected rig renders red, the corrected rig's blue. The frame shows dimmed and grey so the outlines stand out
//! (and the PNG stays small).
//!
//! `cargo run --release -p kinseg-calibrate --example calibration_figure -- DIR [VIDEO] [OUT.png]`: DIR a kinseg
//! dataset (made as `kinseg synth --videos 4 --frames 40` would when it has no manifest yet), VIDEO default
//! `video01`, OUT default `docs/figures/calibration.png`. Prints the frame numbers and the per-frame IoUs.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use image::{imageops, GrayImage, Rgb, RgbImage};
use kinseg_calibrate::{TargetSource, VideoCalibrator};
use kinseg_data::{generate, read_rgb, Dataset, RenderedSimulation, SynthConfig, SynthJob};
use kinseg_kinematics::{KinematicSource, Rig};
use kinseg_render::{
    psm_arms, Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, Scene, SceneBuilder,
};

type Error = Box<dyn std::error::Error>;

const GREEN: Rgb<u8> = Rgb([40, 230, 60]);
const RED: Rgb<u8> = Rgb([240, 40, 40]);
const BLUE: Rgb<u8> = Rgb([40, 110, 255]);

/// The masks `rig` renders of `frames` (full resolution, 0/255).
fn render(
    sim: &RenderedSimulation,
    rig: &Rig,
    source: &dyn KinematicSource,
    camera: &Camera,
    frames: &[usize],
) -> Result<Vec<GrayImage>, Error> {
    let (arm, model) = sim.tool();
    let builder = SceneBuilder::with_arm(rig.clone(), Arc::clone(arm), Arc::clone(model));
    let arms = psm_arms(source);
    let arms: Vec<&str> = arms.iter().map(String::as_str).collect();
    let mut renderer = Rasteriser::new(RasterOptions::default())?;
    let mut scene = Scene::default();
    let mut out = Vec::new();
    for &f in frames {
        builder.build_step_into(source, f, &arms, &mut scene)?;
        let mut mask = vec![0u8; camera.pixel_count()];
        renderer.render(&scene, camera, &mut RenderTarget::mask_only(&mut mask))?;
        out.push(GrayImage::from_raw(camera.width_px, camera.height_px, mask).ok_or("mask size")?);
    }
    Ok(out)
}

/// `mask` (≥ 128 = tool) at half resolution: a pixel is tool where most of its 2 × 2 block is.
fn half(mask: &GrayImage) -> GrayImage {
    let (w, h) = (mask.width() / 2, mask.height() / 2);
    GrayImage::from_fn(w, h, |x, y| {
        let n: u32 = [(0, 0), (1, 0), (0, 1), (1, 1)]
            .iter()
            .map(|&(dx, dy)| u32::from(mask.get_pixel(2 * x + dx, 2 * y + dy)[0] >= 128))
            .sum();
        image::Luma([if n >= 2 { 255 } else { 0 }])
    })
}

/// Paints the outline of `mask` (tool pixels with a background 4-neighbour) onto `img` in `colour`, each outline
/// pixel widened to a square of `2 · radius + 1` px.
fn outline(img: &mut RgbImage, mask: &GrayImage, colour: Rgb<u8>, radius: i64) {
    let (w, h) = (i64::from(mask.width()), i64::from(mask.height()));
    let tool = |x: i64, y: i64| {
        x >= 0 && y >= 0 && x < w && y < h && mask.get_pixel(x as u32, y as u32)[0] != 0
    };
    for y in 0..h {
        for x in 0..w {
            let edge = tool(x, y)
                && [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    .iter()
                    .any(|&(dx, dy)| !tool(x + dx, y + dy));
            if !edge {
                continue;
            }
            for py in (y - radius).max(0)..=(y + radius).min(h - 1) {
                for px in (x - radius).max(0)..=(x + radius).min(w - 1) {
                    img.put_pixel(px as u32, py as u32, colour);
                }
            }
        }
    }
}

fn iou(a: &GrayImage, b: &GrayImage) -> f64 {
    let (mut i, mut u) = (0usize, 0usize);
    for (x, y) in a.as_raw().iter().zip(b.as_raw()) {
        i += usize::from(*x >= 128 && *y >= 128);
        u += usize::from(*x >= 128 || *y >= 128);
    }
    if u == 0 {
        f64::NAN
    } else {
        i as f64 / u as f64
    }
}

fn main() -> Result<(), Error> {
    let args: Vec<String> = std::env::args().collect();
    let dir = PathBuf::from(
        args.get(1)
            .ok_or("usage: calibration_figure DIR [VIDEO] [OUT.png]")?,
    );
    let video_name = args.get(2).map_or("video01", String::as_str);
    let out = args.get(3).map_or_else(
        || PathBuf::from("docs/figures/calibration.png"),
        PathBuf::from,
    );
    if !dir.join("manifest.toml").is_file() {
        let config = SynthConfig {
            videos: 4,
            frames: 40,
            ..SynthConfig::default()
        };
        generate(&dir, &config, SynthJob::default(), &|| {})?;
    }
    let ds = Dataset::open(&dir)?;
    let video = ds
        .videos
        .iter()
        .find(|v| v.name == video_name)
        .ok_or_else(|| format!("{}: no video {video_name}", dir.display()))?;
    let sim = RenderedSimulation::new();
    let (targets, region) = TargetSource::GroundTruth.load(video)?;
    let mut calibrator = VideoCalibrator::default();
    calibrator.options.prior_weight = TargetSource::GroundTruth.default_prior_weight();
    let cal = calibrator.calibrate(&sim, video, &targets, region)?;
    println!(
        "{}: median IoU {:.3} → {:.3}, accepted {}",
        cal.video, cal.before.median, cal.after.median, cal.calibration.accepted
    );
    let n = video.frames.len();
    let picks: Vec<usize> = (0..4).map(|k| k * (n - 1) / 3).collect();
    let camera = RenderedSimulation::camera_of(video)?;
    let source = sim.kinematics_of(video)?;
    let before = render(&sim, &cal.rig_before, &*source, &camera, &picks)?;
    let after = render(&sim, &cal.rig, &*source, &camera, &picks)?;
    let (tw, th) = (camera.width_px / 2, camera.height_px / 2);
    let mut grid = RgbImage::new(2 * tw, 2 * th);
    for (k, &f) in picks.iter().enumerate() {
        let frame = read_rgb(&video.frames[f].frame)?;
        let small = imageops::resize(&frame, tw, th, imageops::FilterType::Triangle);
        // Grey, dimmed and quantised to 12 levels: the outlines carry the figure.
        let mut tile = RgbImage::from_fn(tw, th, |x, y| {
            let p = small.get_pixel(x, y);
            let l = (u32::from(p[0]) * 30 + u32::from(p[1]) * 59 + u32::from(p[2]) * 11) / 100;
            let v = ((l * 3 / 4) / 16 * 16) as u8;
            Rgb([v, v, v])
        });
        outline(&mut tile, &half(&targets[f]), GREEN, 3);
        outline(&mut tile, &half(&before[k]), RED, 1);
        outline(&mut tile, &half(&after[k]), BLUE, 1);
        imageops::replace(
            &mut grid,
            &tile,
            i64::from(k as u32 % 2 * tw),
            i64::from(k as u32 / 2 * th),
        );
        println!(
            "tile {k}: frame {} ({}), IoU uncorrected {:.3}, corrected {:.3}",
            f,
            video.frames[f].name,
            iou(&before[k], &targets[f]),
            iou(&after[k], &targets[f])
        );
    }
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    kinseg_io::write_png(&out, &grid)?;
    println!(
        "wrote {} ({} KB)",
        out.display(),
        std::fs::metadata(Path::new(&out))?.len() / 1024
    );
    Ok(())
}
