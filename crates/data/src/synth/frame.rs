//! One synthetic frame: the tools rendered at the true pose over the tissue (shading in the video's tool look,
//! highlights, blood, sensor noise), the same over the green screen and its ground-truth mask, and the simulated
//! mask rendered from the recorded values.
//!
//! Tissue over a tool (training and validation frames, [`super::plan::TissueCover`]) is a blob in front of
//! the tool in the tissue pass: the camera frame shows tissue there. The green-screen pass replaces the tissue,
//! the blob with it, by the green screen, as the paper's does ("physically replacing the animal tissue
//! background with a green screen"), so the tool shows there in full and the ground truth keeps the covered
//! pixels, as the simulated mask does. Where the blob lies, the image says tissue and both labels say tool: the
//! same as the training recipe's tissue patches, and as blood on a test video's tools.

use std::path::PathBuf;

use image::{GrayImage, RgbImage};
use kinseg_groundtruth::GreenScreen;
use kinseg_kinematics::Recording;
use kinseg_render::{Camera, MaskRenderer, RenderTarget, Scene, SceneBuilder};
use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::plan::{mix, SynthConfig, VideoPlan};
use super::texture::lerp3;
use crate::error::DataError;
use crate::resample::round_to_u8;

#[inline]
fn hash_noise(seed: u64, i: u64) -> f32 {
    let h = mix(seed, i);
    ((h >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
}

/// Rendered buffers of one frame, reused by a worker.
pub(super) struct Work<R> {
    pub(super) raster: R,
    pub(super) scene: Scene,
    pub(super) labels: Vec<u8>,
    pub(super) depth: Vec<f32>,
    pub(super) mask: Vec<u8>,
    pub(super) per_tool: [Vec<u8>; 2],
    pub(super) single: Scene,
    pub(super) green_screen: GreenScreen,
}

pub(super) struct FrameResult {
    pub(super) sim_iou: Option<f64>,
    pub(super) overlap: bool,
    pub(super) cut: bool,
    pub(super) tool_px: usize,
}

/// Shades tool pixels from depth (normals by finite differences) with a light at the camera: the diffuse factor
/// and the specular term `(n·v)^shininess` (before its strength).
fn shade_tool(
    depth: &[f32],
    (w, h): (usize, usize),
    (x, y): (usize, usize),
    cam: &Camera,
    shininess: i32,
) -> (f32, f32) {
    let i = y * w + x;
    let z = depth[i];
    let at = |xx: usize, yy: usize| {
        let d = depth[yy * w + xx];
        if d > 0.0 {
            d
        } else {
            z
        }
    };
    let (xl, xr) = (x.saturating_sub(1), (x + 1).min(w - 1));
    let (yu, yd) = (y.saturating_sub(1), (y + 1).min(h - 1));
    let dzdx = (at(xr, y) - at(xl, y)) / (xr - xl).max(1) as f32;
    let dzdy = (at(x, yd) - at(x, yu)) / (yd - yu).max(1) as f32;
    // Surface normal in the camera frame from the depth gradient (pixel units scaled by z/f).
    let sx = z / cam.fx_px as f32;
    let sy = z / cam.fy_px as f32;
    let n = Vector3::new(-dzdx / sx.max(1e-9), -dzdy / sy.max(1e-9), 1.0).normalize();
    let ray = Vector3::new(
        (x as f32 - cam.cx_px as f32) / cam.fx_px as f32,
        (y as f32 - cam.cy_px as f32) / cam.fy_px as f32,
        1.0,
    )
    .normalize();
    let ndotv = n.dot(&ray).abs();
    (0.3 + 0.7 * ndotv, ndotv.powi(shininess))
}

/// What every frame of a video shares.
pub(super) struct VideoCtx<'a> {
    pub(super) plan: &'a VideoPlan,
    pub(super) cfg: &'a SynthConfig,
    pub(super) cam: &'a Camera,
    pub(super) true_builder: &'a SceneBuilder,
    pub(super) sim_builder: &'a SceneBuilder,
    /// The recorded values as read back from the kinematics files (PSM1, PSM2; no ECM: the camera stays still).
    pub(super) recorded: &'a Recording,
    pub(super) green_capture: &'a RgbImage,
    /// frames/, ground_truth/, simulation/.
    pub(super) out_dirs: (PathBuf, PathBuf, PathBuf),
}

pub(super) fn render_frame(
    ctx: &VideoCtx<'_>,
    f: usize,
    work: &mut Work<impl MaskRenderer>,
    skip_existing: bool,
) -> Result<FrameResult, DataError> {
    let VideoCtx {
        plan,
        cfg,
        cam,
        true_builder,
        sim_builder,
        recorded,
        green_capture,
        out_dirs,
    } = ctx;
    let (cam, green_capture) = (*cam, *green_capture);
    let (w, h) = (cfg.width as usize, cfg.height as usize);
    let qt = &plan.true_q[f];
    true_builder.build_into(
        &[("PSM1", &qt[0][..]), ("PSM2", &qt[1][..])],
        None,
        &mut work.scene,
    )?;
    {
        let mut target = RenderTarget {
            mask: &mut work.mask,
            labels: Some(&mut work.labels),
            depth_m: Some(&mut work.depth),
        };
        work.raster.render(&work.scene, cam, &mut target)?;
    }
    for k in 0..2 {
        work.single.tools.clear();
        work.single.tools.push(work.scene.tools[k].clone());
        work.raster.render(
            &work.single,
            cam,
            &mut RenderTarget::mask_only(&mut work.per_tool[k]),
        )?;
    }
    let overlap = work.per_tool[0]
        .iter()
        .zip(&work.per_tool[1])
        .any(|(a, b)| *a != 0 && *b != 0);
    let border = |m: &[u8], hit: &dyn Fn(u8) -> bool| {
        (0..w).any(|x| hit(m[x]) || hit(m[(h - 1) * w + x]))
            || (0..h).any(|y| hit(m[y * w]) || hit(m[y * w + w - 1]))
    };
    // A tool is cut when its wrist or jaws touch the border, or its jaw tip projects outside while the tool shows.
    let mut cut = false;
    for (k, tool) in work.scene.tools.iter().enumerate() {
        let visible = work.per_tool[k].iter().any(|&v| v != 0);
        let tip = true_builder.arm.jaw_tip_point(&tool.frames.tip);
        let tip_out = match cam.project(&tip) {
            Some([u, v]) => u < 0.0 || v < 0.0 || u >= w as f64 || v >= h as f64,
            None => true,
        };
        cut |= visible && tip_out;
    }
    cut |= border(&work.labels, &|l| l >= 20);

    // Tissue frame and green-screen frame.
    let t = f as f32 * cfg.frame_period_s as f32;
    let frame_seed = mix(plan.seed, 1000 + f as u64);
    let mut rng = ChaCha8Rng::seed_from_u64(frame_seed);
    let highlights: Vec<(f32, f32, f32)> = (0..4)
        .map(|k| {
            let phase = k as f32 * 1.7;
            (
                w as f32 * (0.5 + 0.4 * (0.07 * t + phase).sin()),
                h as f32 * (0.5 + 0.4 * (0.05 * t + 2.0 * phase).cos()),
                6.0 + 8.0 * rng.random::<f32>(),
            )
        })
        .collect();
    let level = plan.light.0 * (1.0 + 0.06 * (0.3 * t).sin());
    let (cx, cy) = (w as f32 / 2.0, h as f32 / 2.0);
    let rmax2 = cx * cx + cy * cy;
    let tips: Vec<(f32, f32)> = work
        .scene
        .tools
        .iter()
        .filter_map(|tool| {
            cam.project(&tool.frames.tip.translation.vector)
                .map(|[u, v]| (u as f32, v as f32))
        })
        .collect();
    // Tissue in front of a tool, where the plan says so and a tool shows.
    let cover = plan
        .covers
        .get(f)
        .copied()
        .flatten()
        .and_then(|c| c.shape(&work.labels, &work.per_tool, w, h));
    let (bx0, by0, bx1, by1) = cover.map_or((0, 0, 0, 0), |c| c.bounds(w, h));
    let look = plan.look;
    let mut frame = RgbImage::new(cfg.width, cfg.height);
    let mut green = RgbImage::new(cfg.width, cfg.height);
    let noise_amp = cfg.sensor_noise;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let (fx, fy) = (x as f32, y as f32);
            let r2 = ((fx - cx).powi(2) + (fy - cy).powi(2)) / rmax2;
            let vignette = 1.0 - plan.light.1 * r2;
            let label = work.labels[i];
            // The blob's normalised radius here (covered below 1).
            let rho = match cover {
                Some(c) if (bx0..bx1).contains(&x) && (by0..by1).contains(&y) => c.rho(fx, fy),
                _ => f32::INFINITY,
            };
            let covered = rho < 1.0;
            // The tool as lit in the tissue pass, and its spill in the green-screen pass.
            let tool = (label != 0).then(|| {
                let (diffuse, spec) = shade_tool(&work.depth, (w, h), (x, y), cam, look.shininess);
                let (base, tint): ([f32; 3], [f32; 3]) = if label == 10 {
                    ([38.0, 38.0, 42.0], look.shaft_tint)
                } else {
                    ([170.0, 172.0, 176.0], look.metal_tint)
                };
                let mut c = [0, 1, 2].map(|k| base[k] * tint[k] * diffuse + look.specular * spec);
                if let Some(blood) = &plan.blood {
                    // Stains that follow the nearest tool tip.
                    if let Some(&(u, v)) = tips.iter().min_by(|a, b| {
                        let da = (a.0 - fx).powi(2) + (a.1 - fy).powi(2);
                        let db = (b.0 - fx).powi(2) + (b.1 - fy).powi(2);
                        da.total_cmp(&db)
                    }) {
                        let sx = (fx - u + 3.0 * w as f32) as usize % w;
                        let sy = (fy - v + 3.0 * h as f32) as usize % h;
                        let b = blood[sy * w + sx];
                        if b > 0.62 {
                            c = lerp3(c, [110.0, 10.0, 15.0], ((b - 0.62) * 8.0).min(0.9));
                        }
                    }
                }
                let lit = c.map(|v| v * level * vignette);
                let spill = [c[0] * 0.95, c[1] * 0.95 + 18.0, c[2] * 0.95];
                (lit, spill)
            });
            let tissue_c = match tool {
                Some((lit, _)) if !covered => lit,
                _ => {
                    // The tissue behind, or the blob's own (the texture shifted).
                    let j = match cover {
                        Some(c) if covered => ((y + c.shift_px.1) % h) * w + (x + c.shift_px.0) % w,
                        _ => i,
                    };
                    let mut c = plan.tissue[j];
                    if let Some(blood) = &plan.blood {
                        let b = blood[j];
                        if b > 0.7 {
                            c = lerp3(c, [95.0, 8.0, 12.0], ((b - 0.7) * 6.0).min(0.85));
                        }
                    }
                    let mut lit = c.map(|v| v * level * vignette);
                    if covered {
                        // A bulge lit from the camera: brighter in the middle, darker at the rim.
                        let bulge = 1.08 - 0.22 * rho * rho;
                        lit = lit.map(|v| v * bulge);
                    }
                    for &(hx, hy, hr) in &highlights {
                        let d2 = ((fx - hx).powi(2) + (fy - hy).powi(2)) / (hr * hr);
                        if d2 < 9.0 {
                            let s = 200.0 * (-d2).exp();
                            lit = lit.map(|v| v + s);
                        }
                    }
                    lit
                }
            };
            // The green-screen pass has no tissue, the blob's included: the tool shows there in full.
            let green_c = match tool {
                Some((_, spill)) => spill,
                None => {
                    let g = green_capture.get_pixel(x as u32, y as u32).0;
                    [f32::from(g[0]), f32::from(g[1]), f32::from(g[2])]
                }
            };
            let base_i = (i as u64) * 3;
            let px = frame.get_pixel_mut(x as u32, y as u32);
            for (c, (out, v)) in px.0.iter_mut().zip(tissue_c).enumerate() {
                let n = noise_amp * hash_noise(frame_seed, base_i + c as u64);
                *out = round_to_u8(v + n);
            }
            let gp = green.get_pixel_mut(x as u32, y as u32);
            for (c, (out, v)) in gp.0.iter_mut().zip(green_c).enumerate() {
                let n = if label != 0 {
                    noise_amp * hash_noise(frame_seed ^ 0x5555, base_i + c as u64)
                } else {
                    0.0
                };
                *out = round_to_u8(v + n);
            }
        }
    }
    // Ground truth the paper's way: the green-screen frame against the tool-free green capture.
    let mut gt = GrayImage::new(cfg.width, cfg.height);
    work.green_screen
        .mask_into(&green, green_capture, &mut gt)?;
    // Simulated mask from the recorded values (as written to the kinematics files) and the nominal rig.
    let mut sim = GrayImage::new(cfg.width, cfg.height);
    sim_builder.build_step_into(*recorded, f, &["PSM1", "PSM2"], &mut work.scene)?;
    work.raster
        .render(&work.scene, cam, &mut RenderTarget::mask_only(&mut sim))?;
    let (mut inter, mut union) = (0usize, 0usize);
    for (a, b) in sim.iter().zip(gt.iter()) {
        inter += usize::from(*a != 0 && *b != 0);
        union += usize::from(*a != 0 || *b != 0);
    }
    let name = format!("{f:03}.png");
    let paths = [
        out_dirs.0.join(&name),
        out_dirs.1.join(&name),
        out_dirs.2.join(&name),
    ];
    if !(skip_existing && paths.iter().all(|p| p.is_file())) {
        kinseg_io::write_png(&paths[0], &frame)?;
        kinseg_io::write_png(&paths[1], &gt)?;
        kinseg_io::write_png(&paths[2], &sim)?;
    }
    Ok(FrameResult {
        sim_iou: (union > 0).then(|| inter as f64 / union as f64),
        overlap,
        cut,
        tool_px: gt.iter().filter(|&&v| v != 0).count(),
    })
}
