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

/// Where output (sub-)pixels look up the internal pinhole raster of a distorted camera.
#[derive(Debug, Clone)]
struct RemapCache {
    camera: Camera,
    supersample: u32,
    internal: Camera,
    /// `s²` entries per output pixel, row-major: index into the internal raster or `u32::MAX`.
    index: Vec<u32>,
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

    /// A rasteriser with options already validated by the caller.
    pub(crate) fn with_checked_options(options: RasterOptions) -> Self {
        Self {
            options,
            ..Self::default()
        }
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

/// An inclusive pixel rectangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Rect {
    i0: i64,
    i1: i64,
    j0: i64,
    j1: i64,
}

const NEAR: u8 = 1;

/// A projected vertex: fixed-point pixel coordinates (1/256 px) and `1/z`.
#[derive(Debug, Clone, Copy, Default)]
struct Projected {
    x: i64,
    y: i64,
    inv_z: f64,
}

/// `n · p + d ≥ 0` inside.
#[derive(Debug, Clone, Copy)]
struct Plane {
    n: Vector3<f64>,
    d: f64,
}

impl Plane {
    #[inline]
    fn dist(&self, p: &Vector3<f64>) -> f64 {
        self.n.dot(p) + self.d
    }
}

/// The near plane and the guard band's four side planes (one image size around the image).
#[derive(Debug, Clone, Copy)]
struct ClipVolume {
    planes: [Plane; 5],
    z_near_m: f64,
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
}

impl ClipVolume {
    fn new(camera: &Camera, z_near_m: f64) -> Self {
        let (fx, fy, cx, cy) = (camera.fx_px, camera.fy_px, camera.cx_px, camera.cy_px);
        let g = f64::from(camera.width_px.max(camera.height_px));
        let (u0, u1) = (-g, f64::from(camera.width_px) - 1.0 + g);
        let (v0, v1) = (-g, f64::from(camera.height_px) - 1.0 + g);
        let plane = |x: f64, y: f64, z: f64, d: f64| Plane {
            n: Vector3::new(x, y, z),
            d,
        };
        Self {
            planes: [
                plane(0.0, 0.0, 1.0, -z_near_m),
                plane(fx, 0.0, cx - u0, 0.0),
                plane(-fx, 0.0, u1 - cx, 0.0),
                plane(0.0, fy, cy - v0, 0.0),
                plane(0.0, -fy, v1 - cy, 0.0),
            ],
            z_near_m,
            fx,
            fy,
            cx,
            cy,
        }
    }

    #[inline]
    fn outcode(&self, p: &Vector3<f64>) -> u8 {
        let mut code = 0;
        for (k, plane) in self.planes.iter().enumerate() {
            if plane.dist(p) < 0.0 {
                code |= 1 << k;
            }
        }
        code
    }

    #[inline]
    fn project(&self, p: &Vector3<f64>) -> Projected {
        let inv_z = 1.0 / p.z;
        let u = self.fx * p.x * inv_z + self.cx;
        let v = self.fy * p.y * inv_z + self.cy;
        Projected {
            x: to_fixed(u),
            y: to_fixed(v),
            inv_z,
        }
    }
}

/// `round(u · 256)` without libm: the offset keeps the value positive so that truncation is floor.
#[inline]
fn to_fixed(u: f64) -> i64 {
    const OFFSET: f64 = (1u64 << 40) as f64;
    let u = u.clamp(-1e9, 1e9);
    (u * SUBPIXEL as f64 + 0.5 + OFFSET) as i64 - (1i64 << 40)
}

/// A convex polygon of at most 8 vertices (a triangle clipped by 5 planes).
#[derive(Debug, Clone, Copy)]
struct Polygon {
    v: [Vector3<f64>; 8],
    len: usize,
}

impl Polygon {
    fn triangle(a: Vector3<f64>, b: Vector3<f64>, c: Vector3<f64>) -> Self {
        let mut v = [Vector3::zeros(); 8];
        v[0] = a;
        v[1] = b;
        v[2] = c;
        Self { v, len: 3 }
    }

    /// Sutherland–Hodgman against one plane. Intersections are computed from the inside end of an edge, so both
    /// triangles sharing the edge get the same point; on the near plane z is set exactly.
    fn clip(&self, plane: &Plane, is_near: bool, z_near_m: f64) -> Self {
        let mut out = Self {
            v: [Vector3::zeros(); 8],
            len: 0,
        };
        let mut push = |p: Vector3<f64>| {
            if out.len < 8 {
                out.v[out.len] = p;
                out.len += 1;
            }
        };
        for i in 0..self.len {
            let cur = self.v[i];
            let next = self.v[(i + 1) % self.len];
            let (dc, dn) = (plane.dist(&cur), plane.dist(&next));
            let (cur_in, next_in) = (dc >= 0.0, dn >= 0.0);
            if cur_in {
                push(cur);
            }
            if cur_in != next_in {
                let (pin, pout, din, dout) = if cur_in {
                    (cur, next, dc, dn)
                } else {
                    (next, cur, dn, dc)
                };
                let t = din / (din - dout);
                let mut p = pin + (pout - pin) * t;
                if is_near {
                    p.z = z_near_m;
                }
                push(p);
            }
        }
        out
    }
}

/// Buffers being drawn into.
struct Canvas<'a> {
    width: usize,
    height: usize,
    mask: &'a mut [u8],
    labels: Option<&'a mut [u8]>,
    /// `1/z` of the nearest surface, 0 = nothing; present when labels or depth are wanted.
    zbuf: Option<&'a mut [f32]>,
}

/// `floor(m / d)` along rows, exactly, with `m` growing by `step` per row: quotient `q` and remainder
/// `0 ≤ r < d`.
#[derive(Debug, Clone, Copy)]
struct Dda {
    q: i64,
    r: i64,
    d: i64,
    sq: i64,
    sr: i64,
}

impl Dda {
    fn new(m0: i64, d: i64, step: i64) -> Self {
        Self {
            q: m0.div_euclid(d),
            r: m0.rem_euclid(d),
            d,
            sq: step.div_euclid(d),
            sr: step.rem_euclid(d),
        }
    }

    #[inline]
    fn advance(&mut self) {
        self.q += self.sq;
        self.r += self.sr;
        if self.r >= self.d {
            self.r -= self.d;
            self.q += 1;
        }
    }
}

impl Canvas<'_> {
    fn clear(&mut self) {
        self.mask.fill(0);
        if let Some(l) = self.labels.as_deref_mut() {
            l.fill(0);
        }
        if let Some(z) = self.zbuf.as_deref_mut() {
            z.fill(0.0);
        }
    }

    fn full_rect(&self) -> Rect {
        Rect {
            i0: 0,
            i1: self.width as i64 - 1,
            j0: 0,
            j1: self.height as i64 - 1,
        }
    }

    fn triangle(&mut self, v: [Projected; 3], label: u8, rect: Rect) {
        let [v0, mut v1, mut v2] = v;
        let area2 = (v1.x - v0.x) * (v2.y - v0.y) - (v1.y - v0.y) * (v2.x - v0.x);
        if area2 == 0 {
            return;
        }
        if area2 < 0 {
            std::mem::swap(&mut v1, &mut v2);
        }
        let vs = [v0, v1, v2];
        let ymin = v0.y.min(v1.y).min(v2.y);
        let ymax = v0.y.max(v1.y).max(v2.y);
        let xmin = v0.x.min(v1.x).min(v2.x);
        let xmax = v0.x.max(v1.x).max(v2.x);
        // Pixel centres at integer coordinates: rows ceil(ymin) … floor(ymax).
        let j0 = (-((-ymin) >> SUBPIXEL_BITS)).max(rect.j0);
        let j1 = (ymax >> SUBPIXEL_BITS).min(rect.j1);
        let i0 = (-((-xmin) >> SUBPIXEL_BITS)).max(rect.i0);
        let i1 = (xmax >> SUBPIXEL_BITS).min(rect.i1);
        if j0 > j1 || i0 > i1 {
            return;
        }
        // Each edge bounds the rows' spans from the left (a > 0), from the right (a < 0) or, horizontal, the rows.
        let empty = Dda {
            q: 0,
            r: 0,
            d: 1,
            sq: 0,
            sr: 0,
        };
        let (mut left, mut right) = ([empty; 3], [empty; 3]);
        let (mut n_left, mut n_right) = (0, 0);
        let (mut j0, mut j1) = (j0, j1);
        let row0 = j0;
        for k in 0..3 {
            let (p, q) = (vs[k], vs[(k + 1) % 3]);
            let (dx, dy) = (q.x - p.x, q.y - p.y);
            // E(P) = dx·(Py − py) − dy·(Px − px) > 0 inside; with y down, top-left edges have dy < 0 or
            // (dy = 0, dx > 0). Along row j: E(i) = a·i + c(j), inside where a·i + c(j) ≥ 0.
            let bias = if dy < 0 || (dy == 0 && dx > 0) { 0 } else { 1 };
            let a = -dy * SUBPIXEL;
            let c0 = dx * (row0 * SUBPIXEL - p.y) + dy * p.x - bias;
            let dc = dx * SUBPIXEL;
            if a > 0 {
                // First i with a·i + c ≥ 0: ceil(−c/a) = floor((a − 1 − c)/a).
                left[n_left] = Dda::new(a - 1 - c0, a, -dc);
                n_left += 1;
            } else if a < 0 {
                // Last i with a·i + c ≥ 0: floor(c/−a).
                right[n_right] = Dda::new(c0, -a, dc);
                n_right += 1;
            } else if dc > 0 {
                // c(j) = c0 + dc·(j − row0) ≥ 0 from row row0 + ceil(−c0/dc) on.
                j0 = j0.max(row0 + (-c0 + dc - 1).div_euclid(dc));
            } else if dc < 0 {
                j1 = j1.min(row0 + c0.div_euclid(-dc));
            } else if c0 < 0 {
                return;
            }
        }
        // Skip to row j0.
        for _ in row0..j0 {
            for e in left[..n_left].iter_mut().chain(&mut right[..n_right]) {
                e.advance();
            }
        }
        // 1/z as a plane over the image (pixel units).
        let plane = self.zbuf.is_some().then(|| InvZPlane::new(&vs));
        for j in j0..=j1 {
            let mut lo = i0;
            let mut hi = i1;
            for e in &mut left[..n_left] {
                lo = lo.max(e.q);
                e.advance();
            }
            for e in &mut right[..n_right] {
                hi = hi.min(e.q);
                e.advance();
            }
            if lo > hi {
                continue;
            }
            let start = j as usize * self.width;
            let (lo, hi) = (lo as usize, hi as usize);
            match (&mut self.zbuf, &plane) {
                (Some(zbuf), Some(plane)) => {
                    let mut wz = plane.at(lo as f64, j as f64);
                    for i in lo..=hi {
                        let p = start + i;
                        self.mask[p] = 255;
                        let wc = wz.clamp(plane.min, plane.max) as f32;
                        if wc > zbuf[p] {
                            zbuf[p] = wc;
                            if let Some(l) = self.labels.as_deref_mut() {
                                l[p] = label;
                            }
                        }
                        wz += plane.gx;
                    }
                }
                _ => self.mask[start + lo..=start + hi].fill(255),
            }
        }
    }
}

/// `1/z` over the image: `w(u, v) = w0 + gx·(u − u0) + gy·(v − v0)`, clamped to the vertices' range.
struct InvZPlane {
    u0: f64,
    v0: f64,
    w0: f64,
    gx: f64,
    gy: f64,
    min: f64,
    max: f64,
}

impl InvZPlane {
    fn new(v: &[Projected; 3]) -> Self {
        let s = SUBPIXEL as f64;
        let (u0, v0) = (v[0].x as f64 / s, v[0].y as f64 / s);
        let (e1x, e1y) = (v[1].x as f64 / s - u0, v[1].y as f64 / s - v0);
        let (e2x, e2y) = (v[2].x as f64 / s - u0, v[2].y as f64 / s - v0);
        let (d1, d2) = (v[1].inv_z - v[0].inv_z, v[2].inv_z - v[0].inv_z);
        let det = e1x * e2y - e1y * e2x;
        let (gx, gy) = if det != 0.0 {
            ((d1 * e2y - d2 * e1y) / det, (d2 * e1x - d1 * e2x) / det)
        } else {
            (0.0, 0.0)
        };
        Self {
            u0,
            v0,
            w0: v[0].inv_z,
            gx,
            gy,
            min: v[0].inv_z.min(v[1].inv_z).min(v[2].inv_z),
            max: v[0].inv_z.max(v[1].inv_z).max(v[2].inv_z),
        }
    }

    #[inline]
    fn at(&self, u: f64, v: f64) -> f64 {
        self.w0 + self.gx * (u - self.u0) + self.gy * (v - self.v0)
    }
}

/// The pinhole raster covering a distorted camera's footprint and each output sub-pixel's index into it.
fn build_remap(camera: &Camera, s: u32) -> RemapCache {
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    let su = s as usize;
    let sf = f64::from(s);
    let ss = su * su;
    // Undistorted normalised coordinates of every sub-pixel centre (NaN: none).
    let mut rays = Vec::with_capacity(w * h * ss);
    let (wf, hf) = (w as f64, h as f64);
    let (mut x_min, mut x_max, mut y_min, mut y_max) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for j in 0..h {
        for i in 0..w {
            for k in 0..ss {
                let (a, b) = ((k % su) as f64, (k / su) as f64);
                let u = i as f64 + (a + 0.5) / sf - 0.5;
                let v = j as f64 + (b + 0.5) / sf - 0.5;
                let ray = camera.pixel_ray(u, v).map(|r| [r.x, r.y]).filter(|[x, y]| {
                    // Within one image size around the pinhole image.
                    let (up, vp) = (
                        camera.fx_px * x + camera.cx_px,
                        camera.fy_px * y + camera.cy_px,
                    );
                    up > -wf && up < 2.0 * wf && vp > -hf && vp < 2.0 * hf
                });
                if let Some([x, y]) = ray {
                    x_min = x_min.min(x);
                    x_max = x_max.max(x);
                    y_min = y_min.min(y);
                    y_max = y_max.max(y);
                }
                rays.push(ray);
            }
        }
    }
    if x_min > x_max {
        (x_min, x_max, y_min, y_max) = (0.0, 0.0, 0.0, 0.0);
    }
    // The pinhole raster is at least twice as fine as the output, so that the nearest-sample error is ≤ ¼ px.
    let fine = if s == 1 { 2.0 } else { sf };
    let (fx, fy) = (camera.fx_px * fine, camera.fy_px * fine);
    // One pixel of margin on each side.
    let cx = 1.0 - fx * x_min;
    let cy = 1.0 - fy * y_min;
    let width = ((fx * (x_max - x_min)).ceil() as u32 + 3).max(1);
    let height = ((fy * (y_max - y_min)).ceil() as u32 + 3).max(1);
    let internal = Camera {
        fx_px: fx,
        fy_px: fy,
        cx_px: cx,
        cy_px: cy,
        width_px: width,
        height_px: height,
        distortion: None,
        baseline_m: camera.baseline_m,
    };
    let index = rays
        .iter()
        .map(|r| match r {
            Some([x, y]) => {
                let (u, v) = (fx * x + cx, fy * y + cy);
                let (iu, iv) = ((u + 0.5).floor(), (v + 0.5).floor());
                if iu >= 0.0 && iv >= 0.0 && iu < f64::from(width) && iv < f64::from(height) {
                    (iv as usize * width as usize + iu as usize) as u32
                } else {
                    u32::MAX
                }
            }
            None => u32::MAX,
        })
        .collect();
    RemapCache {
        camera: *camera,
        supersample: s,
        internal,
        index,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn canvas_mask(w: usize, h: usize, tris: &[[(f64, f64); 3]]) -> Vec<u8> {
        let mut mask = vec![0u8; w * h];
        let mut c = Canvas {
            width: w,
            height: h,
            mask: &mut mask,
            labels: None,
            zbuf: None,
        };
        for t in tris {
            c.triangle(
                t.map(|(x, y)| Projected {
                    x: to_fixed(x),
                    y: to_fixed(y),
                    inv_z: 1.0,
                }),
                10,
                Rect {
                    i0: 0,
                    i1: w as i64 - 1,
                    j0: 0,
                    j1: h as i64 - 1,
                },
            );
        }
        mask
    }

    #[test]
    fn fixed_point_rounds_to_nearest() {
        assert_eq!(to_fixed(0.0), 0);
        assert_eq!(to_fixed(1.0), 256);
        assert_eq!(to_fixed(-1.0), -256);
        assert_eq!(to_fixed(-0.001), 0);
        assert_eq!(to_fixed(-0.003), -1);
        assert_eq!(to_fixed(2.5 / 256.0), 3);
    }

    #[test]
    fn dda_is_exact_floor_division() {
        for d in [1i64, 3, 256, 1000, 123_457] {
            for m0 in [-1_000_000i64, -257, -1, 0, 1, 5, 999_999] {
                for step in [-70_001i64, -256, -1, 0, 1, 255, 1_000_003] {
                    let mut dda = Dda::new(m0, d, step);
                    for row in 0..50 {
                        assert_eq!(
                            dda.q,
                            (m0 + step * row).div_euclid(d),
                            "{m0} {d} {step} {row}"
                        );
                        dda.advance();
                    }
                }
            }
        }
    }

    #[test]
    fn top_left_rule_covers_each_centre_once() {
        // A square split along its diagonal, with pixel centres exactly on every edge: the union covers each
        // centre of [1, 5) × [1, 5) once (left and top edges in, right and bottom out).
        let (w, h) = (8, 8);
        let a = (1.0, 1.0);
        let b = (5.0, 1.0);
        let c = (5.0, 5.0);
        let d = (1.0, 5.0);
        let m1 = canvas_mask(w, h, &[[a, b, c]]);
        let m2 = canvas_mask(w, h, &[[a, c, d]]);
        for j in 0..h {
            for i in 0..w {
                let inside = (1..5).contains(&i) && (1..5).contains(&j);
                let n = usize::from(m1[j * w + i] != 0) + usize::from(m2[j * w + i] != 0);
                assert_eq!(n, usize::from(inside), "pixel ({i}, {j})");
            }
        }
    }

    #[test]
    fn fan_of_triangles_has_no_cracks_or_overlaps() {
        // 12 triangles around a centre at a non-integer position: every pixel centre inside the dodecagon is
        // covered exactly once.
        let (w, h) = (40, 40);
        let centre = (19.37, 20.11);
        let pts: Vec<(f64, f64)> = (0..12)
            .map(|k| {
                let t = k as f64 * std::f64::consts::TAU / 12.0;
                (centre.0 + 15.0 * t.cos(), centre.1 + 15.0 * t.sin())
            })
            .collect();
        let mut count = vec![0u32; w * h];
        for k in 0..12 {
            let m = canvas_mask(w, h, &[[centre, pts[k], pts[(k + 1) % 12]]]);
            for (c, v) in count.iter_mut().zip(&m) {
                *c += u32::from(*v != 0);
            }
        }
        assert!(count.iter().all(|&c| c <= 1));
        assert_eq!(count[20 * w + 19], 1);
        let covered: u32 = count.iter().sum();
        // Area of the dodecagon: 3 r²; pixel-centre count is within its perimeter of it.
        assert!(
            (f64::from(covered) - 3.0 * 225.0).abs() < 2.0 * 15.0 * 6.3,
            "{covered}"
        );
    }

    #[test]
    fn clipping_keeps_the_inside() {
        let plane = Plane {
            n: Vector3::new(0.0, 0.0, 1.0),
            d: -1.0,
        };
        let p = Polygon::triangle(
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(1.0, 0.0, 2.0),
            Vector3::new(0.0, 1.0, 2.0),
        );
        let c = p.clip(&plane, true, 1.0);
        assert_eq!(c.len, 4);
        assert!(c.v[..c.len].iter().all(|v| v.z >= 1.0));
    }
}
