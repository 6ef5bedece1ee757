//! Rendering: `Camera`, `render_masks` and `render_depth`.
//!
//! The scene of every time step is built exactly as `kinseg render` builds it
//! (`SceneBuilder::new(rig, psm, model)` + `build_into`, the same rasteriser options), so the masks are the
//! CLI's byte for byte. Steps are rendered in parallel (one rasteriser and scene per worker thread) with the
//! GIL released, straight into the numpy result.

use std::path::PathBuf;
use std::sync::Arc;

use kinseg_kinematics::{Psm, Rig};
use kinseg_render::{
    Camera, Distortion, MaskRenderer, RasterOptions, Rasteriser, RenderError, RenderTarget, Scene,
    SceneBuilder, StereoView, ToolModel,
};
use numpy::PyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::arrays::{f64_rows, fill_result, into_array, Rows};
use crate::errors::{value_error, PyResultExt};
use crate::kin::{toml_or_default, value_location, PyRig};
use crate::par::{for_each_chunk, Threads};

/// The endoscope camera: pinhole intrinsics (px) with optional Brown–Conrady distortion and stereo baseline, in
/// OpenCV conventions (x right, y down, z forward; pixel centres at integer coordinates).
///
/// ``Camera()`` is the default (720×576, 60° horizontal field of view, fx = fy ≈ 623.54, cx = 360, cy = 288);
/// ``Camera(path)`` reads a camera TOML file (``fx fy cx cy width height``, optional ``[distortion]`` and
/// ``baseline_m``). Cameras are immutable, compare with ``==`` and pickle exactly.
#[pyclass(module = "kinseg", name = "Camera", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyCamera {
    /// The camera.
    pub inner: Camera,
}

#[pymethods]
impl PyCamera {
    /// ``Camera()``: the default camera; ``Camera(path)``: a camera file (kinseg TOML, ROS camera_info, OpenCV
    /// YAML/XML).
    #[new]
    #[pyo3(signature = (path = None))]
    fn new(py: Python<'_>, path: Option<PathBuf>) -> PyResult<Self> {
        let inner = toml_or_default(py, path, Camera::from_file)?;
        Ok(Self { inner })
    }

    /// The camera of a TOML file.
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        Self::new(py, Some(path))
    }

    /// The camera of TOML text; ``source`` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_toml_str(text: &str, source: &str) -> PyResult<Self> {
        Ok(Self {
            inner: Camera::from_toml_str(text, source).py()?,
        })
    }

    /// A camera from its intrinsics. ``distortion``: ``(k1, k2, p1, p2, k3)`` (OpenCV's order) or ``None``.
    #[staticmethod]
    #[pyo3(signature = (fx, fy, cx, cy, width, height, *, distortion = None, baseline_m = None))]
    #[allow(clippy::too_many_arguments)]
    fn from_intrinsics(
        fx: f64,
        fy: f64,
        cx: f64,
        cy: f64,
        width: u32,
        height: u32,
        distortion: Option<(f64, f64, f64, f64, f64)>,
        baseline_m: Option<f64>,
    ) -> PyResult<Self> {
        let inner = Camera {
            fx_px: fx,
            fy_px: fy,
            cx_px: cx,
            cy_px: cy,
            width_px: width,
            height_px: height,
            distortion: distortion.map(|(k1, k2, p1, p2, k3)| Distortion { k1, k2, p1, p2, k3 }),
            baseline_m,
        };
        inner.validate("camera").py()?;
        Ok(Self { inner })
    }

    /// A pinhole camera of ``width × height`` px with horizontal field of view ``hfov_deg`` (degrees), square
    /// pixels and the principal point at the image centre.
    #[staticmethod]
    fn from_hfov(width: u32, height: u32, hfov_deg: f64) -> PyResult<Self> {
        Ok(Self {
            inner: Camera::from_hfov(width, height, hfov_deg.to_radians()).py()?,
        })
    }

    /// The same camera scaled to ``width × height`` (e.g. 320×256 from 720×576): focal lengths scale with each
    /// side, the principal point keeps its place relative to the pixel grid.
    fn resized(&self, width: u32, height: u32) -> PyResult<Self> {
        Ok(Self {
            inner: self.inner.resized(width, height).py()?,
        })
    }

    /// The camera as TOML text (``Camera.from_toml_str`` reads it back).
    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    /// Focal length along x (px).
    #[getter]
    fn fx(&self) -> f64 {
        self.inner.fx_px
    }
    /// Focal length along y (px).
    #[getter]
    fn fy(&self) -> f64 {
        self.inner.fy_px
    }
    /// Principal point x (px).
    #[getter]
    fn cx(&self) -> f64 {
        self.inner.cx_px
    }
    /// Principal point y (px).
    #[getter]
    fn cy(&self) -> f64 {
        self.inner.cy_px
    }
    /// Image width (px).
    #[getter]
    fn width(&self) -> u32 {
        self.inner.width_px
    }
    /// Image height (px).
    #[getter]
    fn height(&self) -> u32 {
        self.inner.height_px
    }
    /// ``(height, width)``, the shape of a mask.
    #[getter]
    fn shape(&self) -> (u32, u32) {
        (self.inner.height_px, self.inner.width_px)
    }
    /// ``(k1, k2, p1, p2, k3)`` or ``None``.
    #[getter]
    fn distortion(&self) -> Option<(f64, f64, f64, f64, f64)> {
        self.inner
            .distortion
            .map(|d| (d.k1, d.k2, d.p1, d.p2, d.k3))
    }
    /// Stereo baseline (m) or ``None``.
    #[getter]
    fn baseline_m(&self) -> Option<f64> {
        self.inner.baseline_m
    }

    /// The ``(3, 3)`` intrinsic matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``.
    #[getter]
    #[allow(non_snake_case)]
    fn K<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let c = &self.inner;
        into_array(
            py,
            vec![c.fx_px, 0.0, c.cx_px, 0.0, c.fy_px, c.cy_px, 0.0, 0.0, 1.0],
            &[3, 3],
        )
    }

    /// Projects ``(N, 3)`` points in the OpenCV camera frame (m) to ``(N, 2)`` pixel coordinates ``(u, v)``;
    /// points behind the camera (or outside the distortion model's range) give NaN.
    fn project<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let rows = f64_rows(py, "points", points, &[3], "points in metres")?;
        let mut out = Vec::with_capacity(rows.rows * 2);
        for i in 0..rows.rows {
            let p = rows.row(i);
            match self
                .inner
                .project(&nalgebra::Vector3::new(p[0], p[1], p[2]))
            {
                Some([u, v]) => out.extend([u, v]),
                None => out.extend([f64::NAN, f64::NAN]),
            }
        }
        let shape: Vec<usize> = if rows.single {
            vec![2]
        } else {
            vec![rows.rows, 2]
        };
        into_array(py, out, &shape)
    }

    fn __repr__(&self) -> String {
        let c = &self.inner;
        format!(
            "Camera(width={}, height={}, fx={}, fy={}, cx={}, cy={}, distortion={:?}, baseline_m={:?})",
            c.width_px,
            c.height_px,
            c.fx_px,
            c.fy_px,
            c.cx_px,
            c.cy_px,
            self.distortion(),
            c.baseline_m
        )
    }

    /// Pickling: the exact fields.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let c = slf.get();
        let ctor = py.get_type::<Self>().getattr("from_intrinsics")?;
        let args = (
            c.inner.fx_px,
            c.inner.fy_px,
            c.inner.cx_px,
            c.inner.cy_px,
            c.inner.width_px,
            c.inner.height_px,
        );
        let kwargs = PyDict::new(py);
        kwargs.set_item("distortion", c.distortion())?;
        kwargs.set_item("baseline_m", c.inner.baseline_m)?;
        // (callable, args) cannot carry keyword arguments: go through functools.partial.
        let partial = py
            .import("functools")?
            .getattr("partial")?
            .call((ctor,), Some(&kwargs))?;
        PyTuple::new(py, [partial.into_any(), args.into_pyobject(py)?.into_any()])
    }
}

/// What a render call produces per pixel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Product {
    /// 0/255 mask.
    Mask,
    /// Part labels 10 / 20 / 30.
    Labels,
    /// Depth in metres.
    Depth,
}

/// Everything a render call needs, owned (it crosses into the worker threads with the GIL released).
struct Job {
    builder: SceneBuilder,
    camera: Camera,
    options: RasterOptions,
    /// Arm name and its joint rows.
    arms: Vec<(&'static str, Rows)>,
    /// ECM joints per step (one row broadcast to every step), or `None`: where the rig puts the camera.
    ecm: Option<Rows>,
    steps: usize,
    single: bool,
}

#[allow(clippy::too_many_arguments)]
fn prepare(
    py: Python<'_>,
    psm1_q: Option<&Bound<'_, PyAny>>,
    psm2_q: Option<&Bound<'_, PyAny>>,
    rig: Option<&Bound<'_, PyRig>>,
    camera: Option<&Bound<'_, PyCamera>>,
    ecm_q: Option<&Bound<'_, PyAny>>,
    tool: Option<PathBuf>,
    supersample: u32,
    z_near_m: f64,
    view: &str,
    allow_out_of_limits: bool,
) -> PyResult<Job> {
    let psm = Psm::large_needle_driver();
    let rig: Rig = rig.map_or_else(Rig::default, |r| r.get().inner.clone());
    let camera: Camera = camera.map_or_else(Camera::default, |c| c.get().inner);
    camera.validate("camera").py()?;
    let options = RasterOptions {
        z_near_m,
        supersample,
        ..RasterOptions::default()
    };
    options.validate().py()?;
    let view: StereoView = view.parse().py_for("view")?;
    let widths = [psm.dof(), psm.dof() + 1];
    let mut arms: Vec<(&'static str, Rows)> = Vec::new();
    for (name, arg, obj) in [("PSM1", "psm1_q", psm1_q), ("PSM2", "psm2_q", psm2_q)] {
        let Some(obj) = obj else { continue };
        if obj.is_none() {
            continue;
        }
        let rows = f64_rows(py, arg, obj, &widths, "PSM joint values")?;
        for s in 0..rows.rows {
            psm.check_joints(rows.row(s), allow_out_of_limits, &|j| {
                value_location(arg, rows.single, s, j)
            })
            .py()?;
        }
        arms.push((name, rows));
    }
    let Some((_, first)) = arms.first() else {
        return Err(value_error(
            "psm1_q, psm2_q: nothing to render: give the joint values of PSM1 and/or PSM2",
        ));
    };
    let (steps, single) = (first.rows, first.single);
    if let [(_, a), (_, b)] = arms.as_slice() {
        if a.single != b.single || a.rows != b.rows {
            let describe = |r: &Rows| {
                if r.single {
                    "one joint vector".to_string()
                } else {
                    format!("{} time steps", r.rows)
                }
            };
            return Err(value_error(format!(
                "psm1_q, psm2_q: the recordings differ in length: psm1_q has {}, psm2_q has {}",
                describe(a),
                describe(b)
            )));
        }
    }
    let ecm = match ecm_q {
        Some(obj) if !obj.is_none() => {
            let rows = f64_rows(py, "ecm_q", obj, &[4], "ECM joint values")?;
            if !rows.single && rows.rows != steps {
                return Err(value_error(format!(
                    "ecm_q: {} time steps for {steps} PSM time steps (give one (4,) vector for a still camera)",
                    rows.rows
                )));
            }
            for s in 0..rows.rows {
                rig.ecm_chain()
                    .check_joints(rows.row(s), allow_out_of_limits, &|j| {
                        value_location("ecm_q", rows.single, s, j)
                    })
                    .py()?;
            }
            Some(rows)
        }
        _ => None,
    };
    let model = match &tool {
        Some(p) => py.detach(|| ToolModel::from_toml_file(p)).py()?,
        None => ToolModel::large_needle_driver(),
    };
    let builder = SceneBuilder::new(rig, psm, Arc::new(model))
        .with_view(&camera, view)
        .py()?;
    builder
        .check_arms(arms.iter().map(|(n, _)| *n))
        .py_for("rig")?;
    Ok(Job {
        builder,
        camera,
        options,
        arms,
        ecm,
        steps,
        single,
    })
}

/// Per-worker state.
struct Worker {
    raster: Rasteriser,
    scene: Scene,
    /// The mask buffer when labels or depth are the product.
    scratch: Vec<u8>,
}

impl Job {
    fn frame_len(&self) -> usize {
        self.camera.pixel_count()
    }

    fn shape(&self) -> Vec<usize> {
        let (h, w) = (
            self.camera.height_px as usize,
            self.camera.width_px as usize,
        );
        if self.single {
            vec![h, w]
        } else {
            vec![self.steps, h, w]
        }
    }

    fn worker(&self, raster: &Rasteriser, product: Product) -> Worker {
        Worker {
            raster: raster.clone(),
            scene: Scene::default(),
            scratch: if product == Product::Mask {
                Vec::new()
            } else {
                vec![0; self.frame_len()]
            },
        }
    }

    fn build_scene(&self, step: usize, scene: &mut Scene) -> Result<(), RenderError> {
        let mut qs: [(&str, &[f64]); 2] = [("", &[]); 2];
        for (slot, (name, rows)) in qs.iter_mut().zip(&self.arms) {
            *slot = (name, rows.row(step));
        }
        let ecm_q = self.ecm.as_ref().and_then(|rows| {
            let r = if rows.single { 0 } else { step };
            <[f64; 4]>::try_from(rows.row(r)).ok()
        });
        self.builder
            .build_into(&qs[..self.arms.len()], ecm_q.as_ref(), scene)
    }

    fn run_u8(&self, product: Product, out: &mut [u8], threads: Threads) -> PyResult<()> {
        let raster = Rasteriser::new(self.options).py()?;
        for_each_chunk(
            out,
            self.frame_len(),
            threads,
            || self.worker(&raster, product),
            |step, w, chunk| {
                self.build_scene(step, &mut w.scene)?;
                let mut target = match product {
                    Product::Labels => RenderTarget {
                        mask: &mut w.scratch,
                        labels: Some(chunk),
                        depth_m: None,
                    },
                    _ => RenderTarget::mask_only(chunk),
                };
                w.raster.render(&w.scene, &self.camera, &mut target)
            },
        )
        .map_err(|e| e.into_py())
    }

    fn run_depth(&self, out: &mut [f32], threads: Threads) -> PyResult<()> {
        let raster = Rasteriser::new(self.options).py()?;
        for_each_chunk(
            out,
            self.frame_len(),
            threads,
            || self.worker(&raster, Product::Depth),
            |step, w, chunk| {
                self.build_scene(step, &mut w.scene)?;
                let mut target = RenderTarget {
                    mask: &mut w.scratch,
                    labels: None,
                    depth_m: Some(chunk),
                };
                w.raster.render(&w.scene, &self.camera, &mut target)
            },
        )
        .map_err(|e| e.into_py())
    }
}

/// Simulated tool masks from joint values, as ``kinseg render`` draws them (same scene, same rasteriser: the
/// masks are the CLI's byte for byte), rendered in parallel with the GIL released.
///
/// Args:
///     psm1_q, psm2_q: PSM joint values (rad, rad, m, rad, rad, rad, then optionally the jaw opening), shape
///         ``(N, 6)`` / ``(N, 7)`` for ``N`` time steps or ``(6,)`` / ``(7,)`` for one; at least one of them.
///         A recording's ``Trajectory.positions`` fits as it is.
///     rig: arm placement (default: ``Rig()``).
///     camera: intrinsics and image size (default: ``Camera()``, 720×576).
///     labels: return part labels (10 shaft, 20 wrist, 30 jaws, 0 background) instead of the 0/255 mask.
///     ecm_q: ECM joints moving the camera, ``(N, 4)`` or one ``(4,)`` for every step; ``None``: where the rig
///         puts the camera (as the CLI without ``--ecm``).
///     tool: a tool TOML with user meshes (default: the procedural Large Needle Driver).
///     supersample: 1 … 8 sub-pixels per axis (majority vote).
///     z_near_m: near clipping plane (m).
///     view: ``"left"`` or ``"right"`` (needs ``camera.baseline_m``).
///     allow_out_of_limits: accept joint values outside the joint limits (NaN is always refused).
///     out: a C-contiguous ``uint8`` array of the result's shape to render into (no allocation).
///     num_threads: worker threads; ``None``: one per core (rayon's pool), 1: the calling thread only.
///
/// Returns:
///     ``uint8`` array ``(N, H, W)`` (or ``(H, W)`` for one step).
///
/// Raises:
///     ValueError: shapes, non-finite or out-of-limit values, an arm the rig does not place, bad options.
///     TypeError: non-numeric joint values, a wrong ``out`` dtype.
#[pyfunction]
#[pyo3(signature = (psm1_q = None, psm2_q = None, rig = None, camera = None, labels = false, *, ecm_q = None, tool = None, supersample = 1, z_near_m = 1e-3, view = "left", allow_out_of_limits = false, out = None, num_threads = None))]
#[allow(clippy::too_many_arguments)]
pub fn render_masks<'py>(
    py: Python<'py>,
    psm1_q: Option<&Bound<'py, PyAny>>,
    psm2_q: Option<&Bound<'py, PyAny>>,
    rig: Option<&Bound<'py, PyRig>>,
    camera: Option<&Bound<'py, PyCamera>>,
    labels: bool,
    ecm_q: Option<&Bound<'py, PyAny>>,
    tool: Option<PathBuf>,
    supersample: u32,
    z_near_m: f64,
    view: &str,
    allow_out_of_limits: bool,
    out: Option<&Bound<'py, PyAny>>,
    num_threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let threads = Threads::new(num_threads)?;
    let job = prepare(
        py,
        psm1_q,
        psm2_q,
        rig,
        camera,
        ecm_q,
        tool,
        supersample,
        z_near_m,
        view,
        allow_out_of_limits,
    )?;
    let product = if labels {
        Product::Labels
    } else {
        Product::Mask
    };
    fill_result(py, out, "uint8", &job.shape(), |slice| {
        job.run_u8(product, slice, threads)
    })
}

/// Depth of the nearest tool surface along the optical axis (m, ``float32``, 0 where no tool is), rendered as
/// ``render_masks`` renders masks; ``kinseg render --depth`` writes the same values in 0.1 mm units.
///
/// Arguments as ``render_masks`` (without ``labels``); returns ``float32`` ``(N, H, W)`` or ``(H, W)``.
#[pyfunction]
#[pyo3(signature = (psm1_q = None, psm2_q = None, rig = None, camera = None, *, ecm_q = None, tool = None, supersample = 1, z_near_m = 1e-3, view = "left", allow_out_of_limits = false, out = None, num_threads = None))]
#[allow(clippy::too_many_arguments)]
pub fn render_depth<'py>(
    py: Python<'py>,
    psm1_q: Option<&Bound<'py, PyAny>>,
    psm2_q: Option<&Bound<'py, PyAny>>,
    rig: Option<&Bound<'py, PyRig>>,
    camera: Option<&Bound<'py, PyCamera>>,
    ecm_q: Option<&Bound<'py, PyAny>>,
    tool: Option<PathBuf>,
    supersample: u32,
    z_near_m: f64,
    view: &str,
    allow_out_of_limits: bool,
    out: Option<&Bound<'py, PyAny>>,
    num_threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let threads = Threads::new(num_threads)?;
    let job = prepare(
        py,
        psm1_q,
        psm2_q,
        rig,
        camera,
        ecm_q,
        tool,
        supersample,
        z_near_m,
        view,
        allow_out_of_limits,
    )?;
    fill_result(py, out, "float32", &job.shape(), |slice| {
        job.run_depth(slice, threads)
    })
}
