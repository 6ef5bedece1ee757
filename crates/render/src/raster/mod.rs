//! The CPU rasteriser: the default [`MaskRenderer`].
//!
//! Per part and frame: vertices to the OpenCV camera frame (`frame pose · mesh`, f64) → back-face culling
//! (closed meshes wholly in front of the near plane only) → exact clipping in 3-D (Sutherland–Hodgman) against
//! the near plane `z = z_near_m` and a guard band around the image → pinhole projection, snapped to 1/256 px
//! → scanline fill with exact integer edge functions and the top-left rule → union mask, or z-buffer (on `1/z`,
//! which is affine in the image) when labels or depth are asked for.
//!
//! # Coverage rule
//! A pixel is covered when its centre (OpenCV: integer coordinates) lies inside a projected triangle; centres on
//! an edge belong to the triangle for which that edge is a *top* or *left* edge, so two triangles sharing an
//! edge never both or neither cover a centre on it. Clipped vertices are computed from the edge's inside end
//! towards its outside end, so an edge shared by two clipped triangles is cut at bit-identical points: no cracks.
//!
//! # Near plane
//! Geometry closer than `z_near_m` (1 mm by default) is cut away, never dropped whole nor projected through the
//! camera plane. For a closed part cut by the near plane, pixels looking into the cut (rays that start inside the
//! tool at the near plane) are covered by its far side: back faces are drawn there, inside the bounding box of
//! the cut's projection, and culled elsewhere. The mask is then exactly the silhouette of the part of the tool
//! beyond the near plane.
//!
//! # Supersampling and distortion
//! With `supersample = s > 1` the scene is rasterised `s×` finer and each output pixel resolves its `s × s`
//! sub-pixel centres ([`Downsample`]). With lens distortion the scene is rasterised with the ideal pinhole over the
//! undistorted footprint of the image and every output (sub-)pixel centre looks up the pinhole pixel nearest to
//! its undistorted position (a map computed once per camera): straight edges curve correctly, with a position
//! error ≤ ½ pinhole pixel. The pinhole raster is `max(2, s)×` finer than the output, so the error is ≤ ¼ output
//! pixel without supersampling and ≤ 1/(2s) with it. Pixels whose undistorted ray falls more than one image
//! size outside the pinhole image, or where the distortion polynomial folds, stay empty.

use image::GrayImage;
use nalgebra::{Isometry3, Vector3};

use crate::camera::Camera;
use crate::error::{RenderError, Result};
use crate::geometry::Part;
use crate::scene::Scene;

mod clip;
mod remap;
mod scan;

use clip::{ClipVolume, Polygon, Projected, NEAR};
use remap::{build_remap, RemapCache};
use scan::{Canvas, Rect};

/// Largest internal raster (and remap table) of a distorted or supersampled render: 64 Mi pixels.
const MAX_INTERNAL_PIXELS: usize = 1 << 26;

/// Largest remap table of a distorted camera (output pixels × supersample²): 16 Mi samples.
const MAX_REMAP_SAMPLES: usize = 1 << 24;

/// Sub-pixel precision of projected vertices: 1/256 px.
const SUBPIXEL_BITS: u32 = 8;
const SUBPIXEL: i64 = 1 << SUBPIXEL_BITS;

/// Caller-owned output buffers, row-major, `width × height` of the camera.
#[derive(Debug)]
pub struct RenderTarget<'a> {
    /// Binary mask: 255 tool, 0 background (or coverage 0 … 255 with [`Downsample::Coverage`]).
    pub mask: &'a mut [u8],
    /// Part labels (10 shaft, 20 wrist, 30 jaws, 0 background) of the nearest surface, when asked for.
    pub labels: Option<&'a mut [u8]>,
    /// Depth (m) of the nearest surface along the optical axis (the camera-frame z, not the ray length), 0 where
    /// no tool is, when asked for.
    pub depth_m: Option<&'a mut [f32]>,
}

impl<'a> RenderTarget<'a> {
    /// A target with the binary mask only.
    pub fn mask_only(mask: &'a mut [u8]) -> Self {
        Self {
            mask,
            labels: None,
            depth_m: None,
        }
    }
}

/// Draws scenes into caller-owned buffers. Object-safe: pipelines hold `Box<dyn MaskRenderer>`.
pub trait MaskRenderer {
    /// Renders `scene` as seen by `camera` into `target` (every buffer is overwritten).
    fn render(
        &mut self,
        scene: &Scene,
        camera: &Camera,
        target: &mut RenderTarget<'_>,
    ) -> Result<()>;

    /// Renders the binary mask into a new image.
    fn render_mask(&mut self, scene: &Scene, camera: &Camera) -> Result<GrayImage> {
        let mut mask = GrayImage::new(camera.width_px, camera.height_px);
        self.render(scene, camera, &mut RenderTarget::mask_only(&mut mask))?;
        Ok(mask)
    }
}

impl<R: MaskRenderer + ?Sized> MaskRenderer for Box<R> {
    fn render(
        &mut self,
        scene: &Scene,
        camera: &Camera,
        target: &mut RenderTarget<'_>,
    ) -> Result<()> {
        (**self).render(scene, camera, target)
    }
}

/// How supersampled pixels resolve to output pixels.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Downsample {
    /// 255 when at least half of the `s²` sub-pixel centres are covered, else 0: a binary mask with smoother
    /// (area-correct) edges.
    #[default]
    Majority,
    /// `round(255 · covered / s²)`: a soft mask (anti-aliased coverage).
    Coverage,
}

/// Options of the [`Rasteriser`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RasterOptions {
    /// Near clipping plane (m, > 0): geometry closer to the camera plane is cut away.
    pub z_near_m: f64,
    /// Supersampling factor per axis (1 … 8; 1 = one sample at each pixel centre).
    pub supersample: u32,
    /// How supersampled pixels resolve (ignored for `supersample = 1`). Labels take the most frequent label of
    /// the covered sub-pixels (ties to the larger value) where at least half are covered; depth the nearest.
    pub downsample: Downsample,
}

impl Default for RasterOptions {
    /// 1 mm near plane, no supersampling.
    fn default() -> Self {
        Self {
            z_near_m: 1e-3,
            supersample: 1,
            downsample: Downsample::Majority,
        }
    }
}

impl RasterOptions {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<()> {
        if !(self.z_near_m.is_finite() && self.z_near_m > 0.0) {
            return Err(RenderError::Option {
                option: "z_near_m",
                value: self.z_near_m.to_string(),
                expected: "a positive, finite distance in metres",
            });
        }
        if !(1..=8).contains(&self.supersample) {
            return Err(RenderError::Option {
                option: "supersample",
                value: self.supersample.to_string(),
                expected: "a factor from 1 to 8",
            });
        }
        Ok(())
    }
}

/// The scanline rasteriser; holds its scratch buffers, so keep one per thread and reuse it across frames.
#[derive(Debug, Clone, Default)]
pub struct Rasteriser {
    options: RasterOptions,
    verts: Vec<Vector3<f64>>,
    codes: Vec<u8>,
    proj: Vec<Projected>,
    zbuf: Vec<f32>,
    fine_mask: Vec<u8>,
    fine_labels: Vec<u8>,
    counts: Vec<u16>,
    remap: Option<RemapCache>,
}

impl Rasteriser {
    /// A rasteriser with `options` (validated).
    pub fn new(options: RasterOptions) -> Result<Self> {
        options.validate()?;
        Ok(Self {
            options,
            ..Self::default()
        })
    }

    /// The options.
    pub fn options(&self) -> &RasterOptions {
        &self.options
    }
}

impl MaskRenderer for Rasteriser {
    fn render(
        &mut self,
        scene: &Scene,
        camera: &Camera,
        target: &mut RenderTarget<'_>,
    ) -> Result<()> {
        camera.validate("camera")?;
        let n = camera.pixel_count();
        let size_err = |buffer, got| RenderError::BufferSize {
            buffer,
            expected: n,
            got,
            width_px: camera.width_px,
            height_px: camera.height_px,
        };
        if target.mask.len() != n {
            return Err(size_err("mask", target.mask.len()));
        }
        if let Some(l) = &target.labels {
            if l.len() != n {
                return Err(size_err("labels", l.len()));
            }
        }
        if let Some(d) = &target.depth_m {
            if d.len() != n {
                return Err(size_err("depth", d.len()));
            }
        }
        check_frames(scene)?;
        let need_z = target.labels.is_some() || target.depth_m.is_some();
        let s = self.options.supersample;
        let distorted = camera.active_distortion().is_some();
        if !distorted && s == 1 {
            // Direct: rasterise into the caller's buffers.
            let mut zbuf = std::mem::take(&mut self.zbuf);
            if need_z {
                zbuf.clear();
                zbuf.resize(n, 0.0);
            }
            let mut canvas = Canvas {
                width: camera.width_px as usize,
                height: camera.height_px as usize,
                mask: &mut *target.mask,
                labels: target.labels.as_deref_mut(),
                zbuf: need_z.then_some(&mut zbuf[..]),
            };
            canvas.clear();
            self.draw_scene(scene, camera, &mut canvas);
            if let Some(depth) = target.depth_m.as_deref_mut() {
                for (d, w) in depth.iter_mut().zip(&zbuf) {
                    *d = if *w > 0.0 { 1.0 / *w } else { 0.0 };
                }
            }
            self.zbuf = zbuf;
            return Ok(());
        }
        // Internal pinhole raster: finer (supersampling) and/or over the undistorted footprint (distortion).
        let internal = if distorted {
            self.ensure_remap(camera, s)?;
            match &self.remap {
                Some(r) => r.internal,
                None => camera.supersampled(s),
            }
        } else {
            camera.supersampled(s)
        };
        let m = internal.pixel_count();
        if m > MAX_INTERNAL_PIXELS {
            return Err(RenderError::Option {
                option: "supersample",
                value: s.to_string(),
                expected: "a smaller factor: the fine raster (width × height × supersample²) must stay ≤ 2²⁶ pixels",
            });
        }
        let mut fine_mask = std::mem::take(&mut self.fine_mask);
        let mut fine_labels = std::mem::take(&mut self.fine_labels);
        let mut zbuf = std::mem::take(&mut self.zbuf);
        fine_mask.resize(m, 0);
        if need_z {
            fine_labels.resize(m, 0);
            zbuf.resize(m, 0.0);
        }
        {
            let mut canvas = Canvas {
                width: internal.width_px as usize,
                height: internal.height_px as usize,
                mask: &mut fine_mask[..m],
                labels: if need_z {
                    Some(&mut fine_labels[..m])
                } else {
                    None
                },
                zbuf: if need_z { Some(&mut zbuf[..m]) } else { None },
            };
            canvas.clear();
            self.draw_scene(scene, &internal, &mut canvas);
        }
        let fine = Fine {
            mask: &fine_mask[..m],
            labels: if need_z {
                Some(&fine_labels[..m])
            } else {
                None
            },
            zbuf: if need_z { Some(&zbuf[..m]) } else { None },
        };
        let mode = self.options.downsample;
        let w = camera.width_px as usize;
        let s_us = s as usize;
        match (&self.remap, distorted) {
            (Some(remap), true) => {
                let ss = s_us * s_us;
                resolve(target, w, &fine, s_us, mode, |p, _, _, buf| {
                    let mut n = 0;
                    for &f in &remap.index[p * ss..(p + 1) * ss] {
                        if f != u32::MAX {
                            buf[n] = f as usize;
                            n += 1;
                        }
                    }
                    n
                });
            }
            _ if !need_z => {
                let fw = internal.width_px as usize;
                resolve_box_mask(target.mask, w, fine.mask, fw, s_us, mode, &mut self.counts);
            }
            _ => {
                let fw = internal.width_px as usize;
                resolve(target, w, &fine, s_us, mode, |_, i, j, buf| {
                    let mut n = 0;
                    for b in 0..s_us {
                        let row = (j * s_us + b) * fw + i * s_us;
                        for a in 0..s_us {
                            buf[n] = row + a;
                            n += 1;
                        }
                    }
                    n
                });
            }
        }
        self.fine_mask = fine_mask;
        self.fine_labels = fine_labels;
        self.zbuf = zbuf;
        Ok(())
    }
}

fn check_frames(scene: &Scene) -> Result<()> {
    for (t, tool) in scene.tools.iter().enumerate() {
        for part in tool.model.parts() {
            if tool.frame(part.frame).is_none() {
                return Err(RenderError::MissingFrame {
                    tool: t,
                    part: part.name.clone(),
                    frame: part.frame.to_string(),
                    available: format!(
                        "link1 … link{} and blade1, blade2",
                        tool.frames.links.len()
                    ),
                });
            }
        }
    }
    Ok(())
}

struct Fine<'a> {
    mask: &'a [u8],
    labels: Option<&'a [u8]>,
    zbuf: Option<&'a [f32]>,
}

/// [`resolve`] for the binary mask alone without distortion: box counts over `s × s` blocks, row by row.
fn resolve_box_mask(
    out: &mut [u8],
    width: usize,
    fine: &[u8],
    fine_width: usize,
    s: usize,
    mode: Downsample,
    counts: &mut Vec<u16>,
) {
    let ss = s * s;
    counts.clear();
    counts.resize(width, 0);
    for (j, out_row) in out.chunks_exact_mut(width).enumerate() {
        counts.fill(0);
        for b in 0..s {
            let start = (j * s + b) * fine_width;
            let row = &fine[start..start + width * s];
            for (c, block) in counts.iter_mut().zip(row.chunks_exact(s)) {
                *c += block.iter().map(|v| u16::from(*v >> 7)).sum::<u16>();
            }
        }
        for (o, &c) in out_row.iter_mut().zip(counts.iter()) {
            let c = usize::from(c);
            *o = match mode {
                Downsample::Majority => {
                    if 2 * c >= ss && c > 0 {
                        255
                    } else {
                        0
                    }
                }
                Downsample::Coverage => ((255 * c + ss / 2) / ss) as u8,
            };
        }
    }
}

/// Resolves `s × s` fine samples per output pixel; `samples(p, i, j, &mut buf)` writes the fine indices of pixel
/// `p = j·width + i` into `buf` and returns how many there are (missing samples count as background).
fn resolve(
    target: &mut RenderTarget<'_>,
    width: usize,
    fine: &Fine<'_>,
    s: usize,
    mode: Downsample,
    samples: impl Fn(usize, usize, usize, &mut [usize; 64]) -> usize,
) {
    let ss = s * s;
    let height = target.mask.len() / width.max(1);
    let mut buf = [0usize; 64];
    for j in 0..height {
        for i in 0..width {
            let p = j * width + i;
            let n = samples(p, i, j, &mut buf);
            let mut covered = 0usize;
            let mut counts = [0u32; 4];
            let mut w_max = 0.0f32;
            for &f in &buf[..n] {
                if fine.mask[f] == 0 {
                    continue;
                }
                covered += 1;
                if let Some(labels) = fine.labels {
                    let slot = match labels[f] {
                        10 => 1,
                        20 => 2,
                        30 => 3,
                        _ => 0,
                    };
                    counts[slot] += 1;
                }
                if let Some(z) = fine.zbuf {
                    w_max = w_max.max(z[f]);
                }
            }
            let majority = 2 * covered >= ss && covered > 0;
            target.mask[p] = match mode {
                Downsample::Majority => {
                    if majority {
                        255
                    } else {
                        0
                    }
                }
                Downsample::Coverage => ((255 * covered + ss / 2) / ss) as u8,
            };
            if let Some(labels) = target.labels.as_deref_mut() {
                labels[p] = if majority {
                    // Most frequent, ties to the larger value.
                    let mut best = 0;
                    for slot in 1..4 {
                        if counts[slot] > 0 && counts[slot] >= counts[best] {
                            best = slot;
                        }
                    }
                    [0, 10, 20, 30][best]
                } else {
                    0
                };
            }
            if let Some(depth) = target.depth_m.as_deref_mut() {
                depth[p] = if majority && w_max > 0.0 {
                    1.0 / w_max
                } else {
                    0.0
                };
            }
        }
    }
}

impl Rasteriser {
    fn ensure_remap(&mut self, camera: &Camera, s: u32) -> Result<()> {
        if let Some(r) = &self.remap {
            if r.camera == *camera && r.supersample == s {
                return Ok(());
            }
        }
        let samples = camera.pixel_count() * (s * s) as usize;
        if samples > MAX_REMAP_SAMPLES {
            return Err(RenderError::Option {
                option: "supersample",
                value: s.to_string(),
                expected: "a smaller factor: with distortion, width × height × supersample² must stay ≤ 2²⁴",
            });
        }
        let remap = build_remap(camera, s);
        if remap.internal.pixel_count() > MAX_INTERNAL_PIXELS {
            return Err(RenderError::Option {
                option: "supersample",
                value: s.to_string(),
                expected: "a smaller factor: the undistorted footprint of this camera needs more than 2²⁶ pixels",
            });
        }
        self.remap = Some(remap);
        Ok(())
    }

    fn draw_scene(&mut self, scene: &Scene, camera: &Camera, canvas: &mut Canvas<'_>) {
        for tool in &scene.tools {
            for part in tool.model.parts() {
                if let Some(pose) = tool.frame(part.frame) {
                    self.draw_part(part, pose, camera, canvas);
                }
            }
        }
    }

    fn draw_part(
        &mut self,
        part: &Part,
        pose: &Isometry3<f64>,
        camera: &Camera,
        canvas: &mut Canvas<'_>,
    ) {
        let clip = ClipVolume::new(camera, self.options.z_near_m);
        let rot = pose.rotation.to_rotation_matrix();
        let r = rot.matrix();
        let t = pose.translation.vector;
        let mesh = part.mesh();
        self.verts.clear();
        self.codes.clear();
        self.proj.clear();
        let (mut all_codes, mut any_near) = (0xffu8, false);
        for v in &mesh.vertices_m {
            let p = r * v.coords + t;
            let code = clip.outcode(&p);
            all_codes &= code;
            any_near |= code & NEAR != 0;
            self.verts.push(p);
            self.codes.push(code);
            self.proj.push(if code == 0 {
                clip.project(&p)
            } else {
                Projected::default()
            });
        }
        if all_codes != 0 {
            // Every vertex outside one plane: the whole part is out of view.
            return;
        }
        let label = part.label.value();
        let full = canvas.full_rect();
        // Where back faces are needed: everywhere for open meshes; for closed ones only inside the projection of
        // the near plane's cross-section (pixels looking into the cut), nowhere when the part is not cut.
        let back_rect = if !part.is_closed() {
            Some(full)
        } else if any_near {
            self.cross_section_rect(mesh, &clip, full)
        } else {
            None
        };
        for tri in &mesh.triangles {
            let [a, b, c] = tri.map(|i| i as usize);
            let (ca, cb, cc) = (self.codes[a], self.codes[b], self.codes[c]);
            if ca & cb & cc != 0 {
                continue;
            }
            let (pa, pb, pc) = (self.verts[a], self.verts[b], self.verts[c]);
            let rect = if !part.is_closed() || (pb - pa).cross(&(pc - pa)).dot(&pa) < 0.0 {
                full
            } else {
                match back_rect {
                    Some(r) => r,
                    None => continue,
                }
            };
            if ca | cb | cc == 0 {
                canvas.triangle([self.proj[a], self.proj[b], self.proj[c]], label, rect);
                continue;
            }
            let mut poly = Polygon::triangle(pa, pb, pc);
            for (k, plane) in clip.planes.iter().enumerate() {
                if (ca | cb | cc) & (1 << k) != 0 {
                    poly = poly.clip(plane, k == 0, clip.z_near_m);
                    if poly.len < 3 {
                        break;
                    }
                }
            }
            if poly.len < 3 {
                continue;
            }
            let p0 = clip.project(&poly.v[0]);
            let mut prev = clip.project(&poly.v[1]);
            for k in 2..poly.len {
                let next = clip.project(&poly.v[k]);
                canvas.triangle([p0, prev, next], label, rect);
                prev = next;
            }
        }
    }

    /// The pixel rectangle (within `full`) bounding the projection of the part's cross-section with the near
    /// plane: the bounding box of the points where mesh edges cross `z = z_near`, one pixel wider on each side.
    /// The cross-section's boundary is made of those edges' crossing segments and the near plane projects
    /// affinely, so the box holds every pixel whose ray starts inside the solid. `None` when it misses `full`.
    fn cross_section_rect(
        &self,
        mesh: &crate::geometry::TriMesh,
        clip: &ClipVolume,
        full: Rect,
    ) -> Option<Rect> {
        let z = clip.z_near_m;
        let (mut u0, mut u1, mut v0, mut v1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for tri in &mesh.triangles {
            for k in 0..3 {
                let (pa, pb) = (
                    self.verts[tri[k] as usize],
                    self.verts[tri[(k + 1) % 3] as usize],
                );
                if (pa.z < z) == (pb.z < z) {
                    continue;
                }
                let t = (z - pa.z) / (pb.z - pa.z);
                let p = pa + (pb - pa) * t;
                let (u, v) = (clip.fx * p.x / z + clip.cx, clip.fy * p.y / z + clip.cy);
                u0 = u0.min(u);
                u1 = u1.max(u);
                v0 = v0.min(v);
                v1 = v1.max(v);
            }
        }
        if u0 > u1 {
            return None;
        }
        let lim = 1e9;
        let rect = Rect {
            i0: ((u0.clamp(-lim, lim) - 1.0).floor() as i64).max(full.i0),
            i1: ((u1.clamp(-lim, lim) + 1.0).ceil() as i64).min(full.i1),
            j0: ((v0.clamp(-lim, lim) - 1.0).floor() as i64).max(full.j0),
            j1: ((v1.clamp(-lim, lim) + 1.0).ceil() as i64).min(full.j1),
        };
        (rect.i0 <= rect.i1 && rect.j0 <= rect.j1).then_some(rect)
    }
}
