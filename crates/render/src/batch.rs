//! Rendering many time steps in parallel (rayon across frames, one [`MaskRenderer`] per worker thread).

use image::{GrayImage, ImageBuffer, Luma};
use rayon::prelude::*;

use crate::camera::Camera;
use crate::error::Result;
use crate::raster::{MaskRenderer, RenderTarget};
use crate::scene::Scene;

/// Depth image (m, 0 = no tool).
pub type DepthImage = ImageBuffer<Luma<f32>, Vec<f32>>;

/// Which outputs to produce besides the binary mask.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Outputs {
    /// Part labels (10 shaft, 20 wrist, 30 jaws).
    pub labels: bool,
    /// Depth in metres.
    pub depth: bool,
}

/// One rendered time step.
#[derive(Debug, Clone)]
pub struct RenderedFrame {
    /// Binary mask (0/255).
    pub mask: GrayImage,
    /// Part labels, when asked for.
    pub labels: Option<GrayImage>,
    /// Depth (m), when asked for.
    pub depth_m: Option<DepthImage>,
}

impl RenderedFrame {
    /// Zeroed buffers for `camera` with the asked-for outputs.
    pub fn new(camera: &Camera, outputs: Outputs) -> Self {
        let (w, h) = (camera.width_px, camera.height_px);
        Self {
            mask: GrayImage::new(w, h),
            labels: outputs.labels.then(|| GrayImage::new(w, h)),
            depth_m: outputs.depth.then(|| DepthImage::new(w, h)),
        }
    }

    /// The buffers as a render target.
    pub fn target(&mut self) -> RenderTarget<'_> {
        RenderTarget {
            mask: &mut self.mask,
            labels: self.labels.as_deref_mut(),
            depth_m: self.depth_m.as_deref_mut(),
        }
    }
}

/// Renders time steps `0 .. num_steps` in parallel: `scene_at(step, &mut scene)` fills the scene of a step and
/// `consume(step, &frame)` takes the result (e.g. writes it). Each worker thread owns one renderer (made by
/// `make_renderer`, e.g. `|| Rasteriser::new(options)`), scene and frame, reused across its steps. Output depends
/// only on the step, never on scheduling (for renderers whose output depends only on the scene, as the
/// [`crate::Rasteriser`]'s does). The first error stops the run and is returned.
pub fn render_steps_par<R, F, S, C>(
    make_renderer: F,
    camera: &Camera,
    outputs: Outputs,
    num_steps: usize,
    scene_at: S,
    consume: C,
) -> Result<()>
where
    R: MaskRenderer,
    F: Fn() -> Result<R> + Sync,
    S: Fn(usize, &mut Scene) -> Result<()> + Sync,
    C: Fn(usize, &RenderedFrame) -> Result<()> + Sync,
{
    camera.validate("camera")?;
    // A renderer that cannot be made fails here, before any step, with its own error.
    drop(make_renderer()?);
    (0..num_steps).into_par_iter().try_for_each_init(
        || {
            (
                make_renderer().ok(),
                Scene::default(),
                RenderedFrame::new(camera, outputs),
            )
        },
        |(renderer, scene, frame), step| -> Result<()> {
            // A worker whose renderer could not be made tries again, and fails with the factory's error.
            let made = match renderer.take() {
                Some(r) => r,
                None => make_renderer()?,
            };
            let renderer = renderer.insert(made);
            scene_at(step, scene)?;
            renderer.render(scene, camera, &mut frame.target())?;
            consume(step, frame)
        },
    )
}
