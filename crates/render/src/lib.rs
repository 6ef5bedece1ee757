//! kinseg-render: the endoscope camera model, the Large Needle Driver geometry and the CPU rasteriser that draws
//! simulated tool masks from kinematics (SPEC §2–3).
//!
//! ```
//! use std::sync::Arc;
//! use kinseg_kinematics::{Psm, Rig};
//! use kinseg_render::{Camera, MaskRenderer, RasterOptions, Rasteriser, SceneBuilder, ToolModel};
//!
//! let builder = SceneBuilder::new(Rig::default(), Psm::large_needle_driver(), Arc::new(ToolModel::large_needle_driver()));
//! let q: &[f64] = &[0.75, 0.0, 0.16, 0.0, 0.0, 0.0];
//! let scene = builder.build(&[("PSM1", q)], None).unwrap();
//! let camera = Camera::default(); // 720×576, 60° horizontal field of view
//! let mut renderer = Rasteriser::new(RasterOptions::default()).unwrap();
//! let mask = renderer.render_mask(&scene, &camera).unwrap();
//! assert!(mask.pixels().any(|p| p.0[0] == 255));
//! ```
//!
//! Frames: every pose handed to a renderer is in the **OpenCV camera frame** (x right, y down, z forward); the
//! dVRK camera frame (X left, Y up) is flipped in exactly one place, [`kinseg_kinematics::Rig::psm_base_in_camera_cv`].
//! Pixels follow OpenCV (pixel centres at integer coordinates); see [`camera`] and [`raster`].

#![warn(missing_docs)]

pub mod batch;
pub mod camera;
pub mod camera_files;
pub mod error;
pub mod geometry;
pub mod raster;
pub mod scene;
pub mod tool_file;
pub mod urdf;

pub use batch::{render_steps_par, DepthImage, Outputs, RenderedFrame};
pub use camera::{Camera, Distortion, StereoView};
pub use error::{RenderError, Result};
pub use geometry::{AttachFrame, LndGeometry, Part, PartLabel, ToolModel, TriMesh};
pub use raster::{Downsample, MaskRenderer, RasterOptions, Rasteriser, RenderTarget};
pub use scene::{psm_arms, Scene, SceneBuilder, SceneTool, ECM_ARM};
pub use tool_file::load_mesh;
pub use urdf::{
    instrument_links, label_for_link, parse_link_selection, urdf_tool_model, LinkSelection,
    UrdfTool, UrdfToolOptions,
};
