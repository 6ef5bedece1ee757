//! Simulated tool masks as a pipeline stage: a [`SimMaskSource`] gives, per video, a [`SimMasks`] stream that
//! yields the masks of any range of frames (an experiment asks for one batch at a time; nothing holds a whole
//! video). Two sources:
//!
//! - [`SimulationFiles`]: the dataset's own `simulation/` files;
//! - [`RenderedSimulation`]: drawn again from each video's [`KinematicSource`] (by default its recording,
//!   [`Video::recording`]), rig, camera and tool through a [`MaskRenderer`] (by default the rasteriser with
//!   default options, which reproduces `kinseg synth`'s `simulation/` exactly), after the source's
//!   [`RigAdjustment`]s (an added base error, a calibration correction) have changed the video's rig.

use std::ops::Range;
use std::sync::Arc;

use image::GrayImage;
use kinseg_kinematics::{adjust_rig, ArmKinematics, KinematicSource, Psm, Rig, RigAdjustment};
use kinseg_render::{
    psm_arms, Camera, MaskRenderer, RasterOptions, Rasteriser, RenderError, RenderTarget, Scene,
    SceneBuilder, ToolModel,
};

use crate::error::DataError;
use crate::manifest::{read_gray, Video};

/// One video's simulated masks, frame `i` being time step `i`.
pub trait SimMasks {
    /// Number of frames (masks) of the video.
    fn num_frames(&self) -> usize;

    /// Replaces `out` by the masks of `frames`, in frame order (one per frame; buffers already in `out` may be
    /// reused). Fails when the range reaches past [`SimMasks::num_frames`] or a mask cannot be made.
    fn masks_into(
        &mut self,
        frames: Range<usize>,
        out: &mut Vec<GrayImage>,
    ) -> Result<(), DataError>;
}

/// Where an experiment gets its simulated masks: one [`SimMasks`] per video.
pub trait SimMaskSource {
    /// The masks of `video`. Fails when the video lacks what the source needs (files, kinematics, camera).
    fn for_video<'a>(&'a self, video: &'a Video) -> Result<Box<dyn SimMasks + 'a>, DataError>;
}

fn check_range(video: &Video, frames: &Range<usize>, num_frames: usize) -> Result<(), DataError> {
    if frames.start > frames.end || frames.end > num_frames {
        return Err(DataError::Invalid(format!(
            "video {}: simulated masks of frames {}..{} asked for, the video has {num_frames} frames",
            video.name, frames.start, frames.end
        )));
    }
    Ok(())
}

/// A control of how much a method relies on its simulated masks: another source's masks, blanked or given to
/// the wrong frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MaskControl {
    /// Every mask all zero (no tool anywhere).
    Zero,
    /// Frame `i` of a video of `n` frames gets the mask of frame `(i + ⌊n/2⌋) mod n`: a real mask of the same
    /// video, half the video away in time (the negative control: the mask's shape is plausible, its place is
    /// not this frame's).
    Shuffled,
}

impl MaskControl {
    /// "zero mask" or "shuffled mask".
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Zero => "zero mask",
            Self::Shuffled => "shuffled mask",
        }
    }
}

/// The masks of `inner` under a [`MaskControl`].
pub struct ControlledMasks<'s> {
    /// The source of the real masks.
    pub inner: &'s dyn SimMaskSource,
    /// What is done to them.
    pub control: MaskControl,
}

struct Controlled<'a> {
    inner: Box<dyn SimMasks + 'a>,
    control: MaskControl,
    one: Vec<GrayImage>,
    video: &'a Video,
}

impl SimMasks for Controlled<'_> {
    fn num_frames(&self) -> usize {
        self.inner.num_frames()
    }

    fn masks_into(
        &mut self,
        frames: Range<usize>,
        out: &mut Vec<GrayImage>,
    ) -> Result<(), DataError> {
        let n = self.num_frames();
        check_range(self.video, &frames, n)?;
        match self.control {
            MaskControl::Zero => {
                self.inner.masks_into(frames, out)?;
                for m in out.iter_mut() {
                    m.pixels_mut().for_each(|p| p.0[0] = 0);
                }
            }
            MaskControl::Shuffled => {
                out.clear();
                for i in frames {
                    let j = (i + n / 2) % n;
                    self.inner.masks_into(j..j + 1, &mut self.one)?;
                    out.append(&mut self.one);
                }
            }
        }
        Ok(())
    }
}

impl std::fmt::Debug for ControlledMasks<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ControlledMasks")
            .field("control", &self.control)
            .finish_non_exhaustive()
    }
}

impl SimMaskSource for ControlledMasks<'_> {
    fn for_video<'a>(&'a self, video: &'a Video) -> Result<Box<dyn SimMasks + 'a>, DataError> {
        Ok(Box::new(Controlled {
            inner: self.inner.for_video(video)?,
            control: self.control,
            one: Vec::new(),
            video,
        }))
    }
}

/// The dataset's `simulation/` files (each frame's [`crate::FrameRecord::simulation`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SimulationFiles;

struct FileMasks<'a> {
    video: &'a Video,
}

impl SimMasks for FileMasks<'_> {
    fn num_frames(&self) -> usize {
        self.video.frames.len()
    }

    fn masks_into(
        &mut self,
        frames: Range<usize>,
        out: &mut Vec<GrayImage>,
    ) -> Result<(), DataError> {
        check_range(self.video, &frames, self.num_frames())?;
        out.clear();
        for rec in &self.video.frames[frames] {
            let path = rec.simulation.as_ref().ok_or_else(|| {
                DataError::Invalid(format!(
                    "frame {} of video {} has no simulated mask",
                    rec.name, self.video.name
                ))
            })?;
            out.push(read_gray(path)?);
        }
        Ok(())
    }
}

impl SimMaskSource for SimulationFiles {
    fn for_video<'a>(&'a self, video: &'a Video) -> Result<Box<dyn SimMasks + 'a>, DataError> {
        Ok(Box::new(FileMasks { video }))
    }
}

/// Where [`RenderedSimulation`] gets each video's joint values.
pub trait VideoKinematics: Send + Sync {
    /// The joint values of `video`, time step `i` being frame `i`.
    fn for_video(&self, video: &Video) -> Result<Box<dyn KinematicSource>, DataError>;
}

/// Each video's recording from its manifest's kinematics files ([`Video::recording`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RecordedKinematics;

impl VideoKinematics for RecordedKinematics {
    fn for_video(&self, video: &Video) -> Result<Box<dyn KinematicSource>, DataError> {
        Ok(Box::new(video.recording()?))
    }
}

/// Makes one renderer (each video gets its own: renderers keep per-frame state).
pub type RendererFactory =
    Box<dyn Fn() -> Result<Box<dyn MaskRenderer>, RenderError> + Send + Sync>;

/// Simulated masks rendered from each video's kinematics, rig, camera and tool.
///
/// Per video: its camera file (required; its size must be the frames' size), its rig file (the default rig
/// without one), its [`KinematicSource`] (one time step per frame), every PSM of the source (the rig must place
/// each), the [`RigAdjustment`]s in order, then each frame's scene ([`SceneBuilder::build_step_into`], the ECM
/// moving the camera when the source has it) drawn by a renderer of the factory.
pub struct RenderedSimulation {
    kinematics: Box<dyn VideoKinematics>,
    renderer: RendererFactory,
    arm: Arc<dyn ArmKinematics>,
    model: Arc<ToolModel>,
    adjustments: Vec<Box<dyn RigAdjustment>>,
}

impl std::fmt::Debug for RenderedSimulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RenderedSimulation")
            .field("arm", &self.arm)
            .field("model", &self.model.name)
            .field("adjustments", &self.adjustments.len())
            .finish_non_exhaustive()
    }
}

impl Default for RenderedSimulation {
    fn default() -> Self {
        Self::new()
    }
}

impl RenderedSimulation {
    /// Each video's recording ([`RecordedKinematics`]) drawn with the Large Needle Driver on the dVRK's DH chain
    /// by the rasteriser with default options, no adjustments: what `kinseg synth` wrote to `simulation/`.
    pub fn new() -> Self {
        Self {
            kinematics: Box::new(RecordedKinematics),
            renderer: Box::new(|| {
                Ok(Box::new(Rasteriser::new(RasterOptions::default())?) as Box<dyn MaskRenderer>)
            }),
            arm: Arc::new(Psm::large_needle_driver()),
            model: Arc::new(ToolModel::large_needle_driver()),
            adjustments: Vec::new(),
        }
    }

    /// Takes each video's joint values from `kinematics` instead.
    pub fn with_kinematics(mut self, kinematics: impl VideoKinematics + 'static) -> Self {
        self.kinematics = Box::new(kinematics);
        self
    }

    /// Draws with renderers made by `make` instead.
    pub fn with_renderer(
        mut self,
        make: impl Fn() -> Result<Box<dyn MaskRenderer>, RenderError> + Send + Sync + 'static,
    ) -> Self {
        self.renderer = Box::new(make);
        self
    }

    /// Draws another tool: its kinematics and its geometry (every arm).
    pub fn with_tool(mut self, arm: Arc<dyn ArmKinematics>, model: Arc<ToolModel>) -> Self {
        self.arm = arm;
        self.model = model;
        self
    }

    /// Appends `adjustment`, applied to every video's rig after those added before it.
    pub fn with_adjustment(mut self, adjustment: impl RigAdjustment + 'static) -> Self {
        self.adjustments.push(Box::new(adjustment));
        self
    }

    /// The adjustments, in the order they are applied.
    pub fn adjustments(&self) -> &[Box<dyn RigAdjustment>] {
        &self.adjustments
    }

    /// The tool drawn: its kinematics and its geometry.
    pub fn tool(&self) -> (&Arc<dyn ArmKinematics>, &Arc<ToolModel>) {
        (&self.arm, &self.model)
    }

    /// `video`'s joint values as this source reads them.
    pub fn kinematics_of(&self, video: &Video) -> Result<Box<dyn KinematicSource>, DataError> {
        self.kinematics.for_video(video)
    }

    /// `video`'s camera: its camera file, which must have the frames' size.
    pub fn camera_of(video: &Video) -> Result<Camera, DataError> {
        let camera = match &video.camera {
            Some(p) => Camera::from_file(p)?,
            None => {
                return Err(DataError::Invalid(format!(
                    "video {}: rendering its simulated masks needs its camera file (none in the manifest)",
                    video.name
                )))
            }
        };
        if (camera.width_px, camera.height_px) != video.frame_size {
            return Err(DataError::Invalid(format!(
                "video {}: camera {}×{} but frames {}×{}",
                video.name,
                camera.width_px,
                camera.height_px,
                video.frame_size.0,
                video.frame_size.1
            )));
        }
        Ok(camera)
    }

    /// The rig `video`'s masks are drawn with: its rig file (or the default rig), checked to place every PSM of
    /// `arms`, then adjusted.
    pub fn video_rig(&self, video: &Video, arms: &[String]) -> Result<Rig, DataError> {
        let mut rig = match &video.rig {
            Some(p) => Rig::from_file(p)?,
            None => Rig::default(),
        };
        for name in arms {
            if !rig.arms.contains_key(name) {
                return Err(DataError::Invalid(format!(
                    "video {}: the rig ({}) does not place {name}",
                    video.name,
                    video.rig.as_ref().map_or_else(
                        || "the default rig".to_string(),
                        |p| p.display().to_string()
                    )
                )));
            }
        }
        adjust_rig(&self.adjustments, &video.name, &mut rig)?;
        Ok(rig)
    }
}

struct RenderedMasks<'a> {
    video: &'a Video,
    source: Box<dyn KinematicSource>,
    arms: Vec<String>,
    builder: SceneBuilder,
    camera: Camera,
    renderer: Box<dyn MaskRenderer>,
    scene: Scene,
}

impl SimMasks for RenderedMasks<'_> {
    fn num_frames(&self) -> usize {
        self.video.frames.len()
    }

    fn masks_into(
        &mut self,
        frames: Range<usize>,
        out: &mut Vec<GrayImage>,
    ) -> Result<(), DataError> {
        check_range(self.video, &frames, self.num_frames())?;
        let Self {
            source,
            arms,
            builder,
            camera,
            renderer,
            scene,
            ..
        } = self;
        let arms: Vec<&str> = arms.iter().map(String::as_str).collect();
        let size = (camera.width_px, camera.height_px);
        out.truncate(frames.len());
        for (i, step) in frames.enumerate() {
            builder.build_step_into(&**source, step, &arms, scene)?;
            if i == out.len() {
                out.push(GrayImage::new(size.0, size.1));
            } else if out[i].dimensions() != size {
                out[i] = GrayImage::new(size.0, size.1);
            }
            renderer.render(scene, camera, &mut RenderTarget::mask_only(&mut out[i]))?;
        }
        Ok(())
    }
}

impl SimMaskSource for RenderedSimulation {
    fn for_video<'a>(&'a self, video: &'a Video) -> Result<Box<dyn SimMasks + 'a>, DataError> {
        let missing = |what: &str| {
            DataError::Invalid(format!(
                "video {}: rendering its simulated masks needs its {what} (none in the manifest)",
                video.name
            ))
        };
        let camera = Self::camera_of(video)?;
        let source = self.kinematics.for_video(video)?;
        if source.num_steps() != video.frames.len() {
            return Err(DataError::Invalid(format!(
                "video {}: its kinematics have {} time steps for {} frames",
                video.name,
                source.num_steps(),
                video.frames.len()
            )));
        }
        let arms = psm_arms(&*source);
        if arms.is_empty() {
            return Err(missing("PSM recordings"));
        }
        let rig = self.video_rig(video, &arms)?;
        let builder = SceneBuilder::with_arm(rig, Arc::clone(&self.arm), Arc::clone(&self.model));
        let renderer = (self.renderer)()?;
        Ok(Box::new(RenderedMasks {
            video,
            source,
            arms,
            builder,
            camera,
            renderer,
            scene: Scene::default(),
        }))
    }
}
