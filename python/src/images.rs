//! Images: green-screen ground truth, fBm smoke, preprocessing (crop + resize) and PNG input/output.

use std::path::PathBuf;

use image::{GrayImage, RgbImage};
use kinseg_data::{add_smoke, fbm_noise as rust_fbm_noise, frame_seed as rust_frame_seed};
use kinseg_data::{Crop, FrameRecord, Preprocess, DEFAULT_ALPHA, DVRK_SD_CROP, ENDOVIS_CROP};
use kinseg_groundtruth::{GreenScreen, GreenScreenParams, DEFAULT_THRESHOLD};
use numpy::prelude::*;
use numpy::PyArrayDyn;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyString, PyTuple};

use crate::arrays::{
    fill_result, into_array, new_result, readonly, shape_text, slice_of, stack_of, typed_array,
    Stack,
};
use crate::errors::{value_error, PyResultExt};
use crate::par::{for_each_chunk, Threads};

// The literal defaults of the signatures below are the libraries' (a change there fails the build here).
const _: () = assert!(DEFAULT_THRESHOLD == 90);
const _: () = assert!(DEFAULT_ALPHA == 0.5);

/// A uint8 image stack argument, read in place: its borrow, its layout.
fn u8_stack<'py>(
    py: Python<'py>,
    arg: &str,
    obj: &Bound<'py, PyAny>,
    channels: usize,
) -> PyResult<(Bound<'py, PyArrayDyn<u8>>, Stack)> {
    let expected = if channels == 3 {
        "(H, W, 3) or (N, H, W, 3)"
    } else {
        "(H, W) or (N, H, W)"
    };
    let array = typed_array::<u8>(py, arg, obj, "uint8", expected)?;
    let stack = stack_of(arg, array.shape(), channels)?;
    Ok((array, stack))
}

/// Green-screen ground truth, as ``kinseg groundtruth``: a pixel is tool (255) where
/// ``Σ_c |frame_c − background_c| > threshold`` (L1 over RGB, 0 … 765 scale), then the optional clean-up (a
/// square opening, a square closing, the removal of small 8-connected regions). Frames run in parallel with
/// the GIL released; the images are read in place.
///
/// Args:
///     background: the green screen without tools, ``uint8`` ``(H, W, 3)`` RGB.
///     frames: green-screen frames, ``uint8`` ``(N, H, W, 3)`` or one ``(H, W, 3)``.
///     threshold: τ, 0 … 764 (default 90).
///     open_radius_px, close_radius_px: radii of the opening / closing (0 = none, at most 64).
///     min_area_px: remove tool regions smaller than this many pixels (0 = keep all).
///     out: a ``uint8`` array of the result's shape to write into.
///     num_threads: worker threads (``None``: one per core).
///
/// Returns:
///     ``uint8`` 0/255 masks ``(N, H, W)`` (or ``(H, W)``).
#[pyfunction]
#[pyo3(signature = (background, frames, threshold = 90, *, open_radius_px = 0, close_radius_px = 0, min_area_px = 0, out = None, num_threads = None))]
#[allow(clippy::too_many_arguments)]
pub fn groundtruth<'py>(
    py: Python<'py>,
    background: &Bound<'py, PyAny>,
    frames: &Bound<'py, PyAny>,
    threshold: u32,
    open_radius_px: u32,
    close_radius_px: u32,
    min_area_px: u32,
    out: Option<&Bound<'py, PyAny>>,
    num_threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let threads = Threads::new(num_threads)?;
    let params = GreenScreenParams {
        threshold,
        open_radius_px,
        close_radius_px,
        min_area_px,
    };
    params.validate().py()?;
    let (bg_array, bg) = u8_stack(py, "background", background, 3)?;
    if !bg.single {
        return Err(value_error(format!(
            "background: expected one (H, W, 3) image, got shape {}",
            shape_text(bg_array.shape())
        )));
    }
    let (fr_array, st) = u8_stack(py, "frames", frames, 3)?;
    if (st.height, st.width) != (bg.height, bg.width) {
        return Err(value_error(format!(
            "frames: frames are {}×{} (W×H) but the background is {}×{}",
            st.width, st.height, bg.width, bg.height
        )));
    }
    let bg_ro = readonly("background", &bg_array)?;
    let fr_ro = readonly("frames", &fr_array)?;
    let bg_px = slice_of("background", &bg_ro)?;
    let fr_px = slice_of("frames", &fr_ro)?;
    let (w, h) = (st.width, st.height);
    let work = |out: &mut [u8]| {
        for_each_chunk(
            out,
            w * h,
            threads,
            || {
                // One builder (with its scratch buffers) per worker; `params` were validated above.
                let mut builder = GreenScreen::default();
                builder.params = params;
                builder
            },
            |k, builder, mask| {
                let frame = &fr_px[k * w * h * 3..(k + 1) * w * h * 3];
                builder.mask_pixels_into(frame, bg_px, w, h, mask)
            },
        )
        .map_err(|e| e.into_py())
    };
    fill_result(py, out, "uint8", &st.shape_with(1), work)
}

/// The `names=` of `smoke`: one per frame, or the index of each frame.
fn frame_names(names: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<Vec<String>> {
    let Some(obj) = names else {
        return Ok((0..n).map(|k| k.to_string()).collect());
    };
    let names: Vec<String> = if let Ok(s) = obj.cast::<PyString>() {
        vec![s.to_string()]
    } else {
        obj.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "names: expected a list of {n} frame names (str), got {}",
                crate::arrays::describe(obj)
            ))
        })?
    };
    if names.len() != n {
        return Err(value_error(format!(
            "names: {} names for {n} frames",
            names.len()
        )));
    }
    Ok(names)
}

/// Seeded fBm smoke over RGB frames (SPEC §4), as ``kinseg smoke``: ``I' = clamp(I·(1 − a·S) + a·S)`` with
/// ``S`` the normalised fBm field of the frame's size seeded by ``frame_seed(seed, name)``.
///
/// ``kinseg smoke --seed S`` seeds each frame by its file name: pass ``names=["000.png", …]`` to get its
/// frames byte for byte. Without ``names`` frame ``k`` is named ``str(k)``, so the smoke of a frame depends on
/// its position in the batch.
///
/// Args:
///     frames: ``uint8`` ``(N, H, W, 3)`` or one ``(H, W, 3)``; not modified.
///     seed: the run seed (unsigned 64-bit).
///     alpha: smoke intensity ``a`` in [0, 1] (default 0.5).
///     names: one name per frame (or one string for a single frame).
///     num_threads: worker threads (``None``: one per core).
///
/// Returns:
///     ``uint8`` frames with smoke, the input's shape.
#[pyfunction]
#[pyo3(signature = (frames, seed = 0, alpha = 0.5, *, names = None, num_threads = None))]
pub fn smoke<'py>(
    py: Python<'py>,
    frames: &Bound<'py, PyAny>,
    seed: u64,
    alpha: f64,
    names: Option<&Bound<'py, PyAny>>,
    num_threads: Option<usize>,
) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
    let threads = Threads::new(num_threads)?;
    if !(0.0..=1.0).contains(&alpha) {
        return Err(value_error(format!(
            "alpha: {alpha}: expected a smoke intensity in [0, 1]"
        )));
    }
    let (array, st) = u8_stack(py, "frames", frames, 3)?;
    let names = frame_names(names, st.n)?;
    let ro = readonly("frames", &array)?;
    let px = slice_of("frames", &ro)?;
    let len = st.image_len();
    let (w, h) = (st.width as u32, st.height as u32);
    new_result(py, &st.shape_with(3), "uint8", |data| {
        for_each_chunk(
            data,
            len,
            threads,
            || (),
            |k, (), chunk| {
                let mut frame = RgbImage::from_raw(w, h, px[k * len..(k + 1) * len].to_vec())
                    .ok_or_else(|| {
                        kinseg_data::DataError::Invalid(format!("frame {k}: wrong buffer size"))
                    })?;
                add_smoke(&mut frame, rust_frame_seed(seed, &names[k]), alpha)?;
                chunk.copy_from_slice(frame.as_raw());
                Ok::<(), kinseg_data::DataError>(())
            },
        )
        .map_err(|e| e.into_py())
    })
}

/// The fBm smoke field of SPEC §4 for a ``height × width`` image, normalised to [0, 1]: ``float32``
/// ``(height, width)``. ``smoke`` blends ``fbm_noise(H, W, frame_seed(seed, name))``.
#[pyfunction]
pub fn fbm_noise<'py>(
    py: Python<'py>,
    height: usize,
    width: usize,
    seed: u64,
) -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
    if height == 0 || width == 0 || height > 16_384 || width > 16_384 {
        return Err(value_error(format!(
            "height, width: {height}×{width}: expected sides from 1 to 16384 px"
        )));
    }
    let field = py.detach(|| rust_fbm_noise(height, width, seed));
    into_array(py, field, &[height, width])
}

/// The per-frame smoke seed of ``kinseg smoke``: the run seed mixed with the frame's name (FNV-1a, SplitMix64).
#[pyfunction]
pub fn frame_seed(seed: u64, name: &str) -> u64 {
    rust_frame_seed(seed, name)
}

/// Reads a PNG (or any image the ``image`` crate decodes) as RGB: ``uint8`` ``(H, W, 3)``.
#[pyfunction]
pub fn read_rgb<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
    let img = py.detach(|| kinseg_data::read_rgb(&path)).py()?;
    let (w, h) = img.dimensions();
    into_array(py, img.into_raw(), &[h as usize, w as usize, 3])
}

/// Reads a PNG as 8-bit grey: ``uint8`` ``(H, W)``.
#[pyfunction]
pub fn read_gray<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
    let img = py.detach(|| kinseg_data::read_gray(&path)).py()?;
    let (w, h) = img.dimensions();
    into_array(py, img.into_raw(), &[h as usize, w as usize])
}

/// Writes ``uint8`` ``(H, W)`` (grey) or ``(H, W, 3)`` (RGB) as a PNG, atomically (a unique temporary file in
/// the same folder, then renamed) as every kinseg command does.
#[pyfunction]
pub fn write_png(py: Python<'_>, path: PathBuf, image: &Bound<'_, PyAny>) -> PyResult<()> {
    let array = typed_array::<u8>(py, "image", image, "uint8", "(H, W) or (H, W, 3)")?;
    let shape = array.shape().to_vec();
    let ro = readonly("image", &array)?;
    let px = slice_of("image", &ro)?.to_vec();
    match shape.as_slice() {
        [h, w] => {
            let st = stack_of("image", &shape, 1)?;
            debug_assert!(st.single);
            let img = GrayImage::from_raw(*w as u32, *h as u32, px)
                .ok_or_else(|| value_error("image: wrong buffer size"))?;
            py.detach(|| kinseg_io::write_png(&path, &img)).py()
        }
        [h, w, 3] => {
            stack_of("image", &shape, 3)?;
            let img = RgbImage::from_raw(*w as u32, *h as u32, px)
                .ok_or_else(|| value_error("image: wrong buffer size"))?;
            py.detach(|| kinseg_io::write_png(&path, &img)).py()
        }
        _ => Err(value_error(format!(
            "image: expected shape (H, W) or (H, W, 3), got shape {}",
            shape_text(&shape)
        ))),
    }
}

/// A frame's ground truth from its label images, as the Rust dataset reads it: the union (non-zero = tool)
/// of the images, 0/255 ``uint8`` ``(H, W)``.
#[pyfunction]
pub fn load_ground_truth<'py>(
    py: Python<'py>,
    paths: Vec<PathBuf>,
) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
    let Some(first) = paths.first().cloned() else {
        return Err(value_error(
            "paths: expected at least one ground-truth image",
        ));
    };
    let record = FrameRecord {
        name: String::new(),
        frame: first,
        ground_truth: paths,
        simulation: None,
        ground_truth_encoding: kinseg_data::LabelEncoding::NonZero,
    };
    let img = py.detach(|| kinseg_data::load_ground_truth(&record)).py()?;
    let (w, h) = img.dimensions();
    into_array(py, img.into_raw(), &[h as usize, w as usize])
}

/// Crop then resize, as the Rust training and evaluation do (SPEC §4): frames with Catmull–Rom, masks with
/// nearest neighbour (values kept).
///
/// ``Preprocess()`` is the default for dVRK SD frames: crop 648×518 at (36, 29), then 256 (H) × 320 (W).
/// ``Preprocess.for_frame_size(w, h)`` picks the crop the Rust side picks for a frame size (dVRK SD,
/// EndoVis 2017, none otherwise).
#[pyclass(module = "kinseg", name = "Preprocess", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyPreprocess {
    inner: Preprocess,
}

fn crop_of(crop: Option<(u32, u32, u32, u32)>) -> Option<Crop> {
    crop.map(|(x, y, width, height)| Crop {
        x,
        y,
        width,
        height,
    })
}

/// A `crop=` argument: a crop name or `(x, y, width, height)` (`None` is handled by the caller).
#[derive(Debug, Clone, Copy)]
pub struct CropArg(Option<Crop>);

impl<'a, 'py> FromPyObject<'a, 'py> for CropArg {
    type Error = PyErr;

    fn extract(obj: pyo3::Borrowed<'a, 'py, PyAny>) -> Result<Self, Self::Error> {
        if let Ok(name) = obj.cast::<PyString>() {
            return match name.to_cow()?.as_ref() {
                "dvrk-sd" => Ok(Self(Some(DVRK_SD_CROP))),
                "endovis" => Ok(Self(Some(ENDOVIS_CROP))),
                other => Err(value_error(format!(
                    "crop: unknown crop {other:?}; expected \"dvrk-sd\", \"endovis\", (x, y, width, height) or None"
                ))),
            };
        }
        let rect: (u32, u32, u32, u32) = obj.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "crop: expected (x, y, width, height) in pixels, a crop name or None, got {}",
                crate::arrays::describe(&obj)
            ))
        })?;
        Ok(Self(crop_of(Some(rect))))
    }
}

impl PyPreprocess {
    fn run<'py>(
        &self,
        py: Python<'py>,
        arg: &str,
        images: &Bound<'py, PyAny>,
        channels: usize,
        num_threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
        let threads = Threads::new(num_threads)?;
        let (array, st) = u8_stack(py, arg, images, channels)?;
        let ro = readonly(arg, &array)?;
        let px = slice_of(arg, &ro)?;
        let pre = self.inner;
        let (w, h) = (st.width as u32, st.height as u32);
        // Checks the crop against the size once, with the library's message.
        let probe = if channels == 3 {
            pre.frame(&RgbImage::new(w, h)).map(|_| ())
        } else {
            pre.mask(&GrayImage::new(w, h)).map(|_| ())
        };
        probe.py_for(arg)?;
        let len = st.image_len();
        let out_len = (pre.width as usize) * (pre.height as usize) * channels;
        let mut shape = Vec::new();
        if !st.single {
            shape.push(st.n);
        }
        shape.extend([pre.height as usize, pre.width as usize]);
        if channels == 3 {
            shape.push(3);
        }
        new_result(py, &shape, "uint8", |data| {
            for_each_chunk(
                data,
                out_len,
                threads,
                || (),
                |k, (), chunk| {
                    let src = px[k * len..(k + 1) * len].to_vec();
                    let bad = || kinseg_data::DataError::Invalid(format!("image {k}: wrong size"));
                    if channels == 3 {
                        let img = RgbImage::from_raw(w, h, src).ok_or_else(bad)?;
                        chunk.copy_from_slice(pre.frame(&img)?.as_raw());
                    } else {
                        let img = GrayImage::from_raw(w, h, src).ok_or_else(bad)?;
                        chunk.copy_from_slice(pre.mask(&img)?.as_raw());
                    }
                    Ok::<(), kinseg_data::DataError>(())
                },
            )
            .map_err(|e| e.into_py())
        })
    }
}

#[pymethods]
impl PyPreprocess {
    /// Output ``height × width`` px after the crop: ``"dvrk-sd"`` (default: 648×518 at (36, 29) of a 720×576 dVRK
    /// SD frame), ``"endovis"`` (1280×1024 at (320, 28) of a 1920×1080 EndoVis 2017 frame), ``(x, y, width,
    /// height)``, or ``None`` (no crop).
    #[new]
    #[pyo3(signature = (height = 256, width = 320, crop = Some(CropArg(Some(DVRK_SD_CROP)))), text_signature = "(height=256, width=320, crop=\"dvrk-sd\")")]
    fn new(height: u32, width: u32, crop: Option<CropArg>) -> PyResult<Self> {
        if height == 0 || width == 0 {
            return Err(value_error(format!(
                "height, width: output size {width}×{height} must be positive"
            )));
        }
        Ok(Self {
            inner: Preprocess {
                crop: crop.and_then(|c| c.0),
                height,
                width,
            },
        })
    }

    /// The preprocessing the Rust side uses for frames of ``frame_width × frame_height``, resizing to
    /// ``height × width``.
    #[staticmethod]
    #[pyo3(signature = (frame_width, frame_height, height = 256, width = 320))]
    fn for_frame_size(
        frame_width: u32,
        frame_height: u32,
        height: u32,
        width: u32,
    ) -> PyResult<Self> {
        let mut inner = Preprocess::for_frame_size(frame_width, frame_height);
        if height == 0 || width == 0 {
            return Err(value_error(format!(
                "height, width: output size {width}×{height} must be positive"
            )));
        }
        inner.height = height;
        inner.width = width;
        Ok(Self { inner })
    }

    /// ``(x, y, width, height)`` or ``None``.
    #[getter]
    fn crop(&self) -> Option<(u32, u32, u32, u32)> {
        self.inner.crop.map(|c| (c.x, c.y, c.width, c.height))
    }

    /// Output height (px).
    #[getter]
    fn height(&self) -> u32 {
        self.inner.height
    }

    /// Output width (px).
    #[getter]
    fn width(&self) -> u32 {
        self.inner.width
    }

    /// Crops and resizes RGB frames (Catmull–Rom): ``uint8`` ``(H, W, 3)`` or ``(N, H, W, 3)`` →
    /// ``(height, width, 3)`` or ``(N, height, width, 3)``.
    #[pyo3(signature = (frames, *, num_threads = None))]
    fn frame<'py>(
        &self,
        py: Python<'py>,
        frames: &Bound<'py, PyAny>,
        num_threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
        self.run(py, "frames", frames, 3, num_threads)
    }

    /// Crops and resizes masks (nearest neighbour): ``uint8`` ``(H, W)`` or ``(N, H, W)``.
    #[pyo3(signature = (masks, *, num_threads = None))]
    fn mask<'py>(
        &self,
        py: Python<'py>,
        masks: &Bound<'py, PyAny>,
        num_threads: Option<usize>,
    ) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
        self.run(py, "masks", masks, 1, num_threads)
    }

    fn __repr__(&self) -> String {
        format!(
            "Preprocess(height={}, width={}, crop={:?})",
            self.inner.height,
            self.inner.width,
            self.crop()
        )
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.get();
        let ctor = py.get_type::<Self>();
        let args = (me.inner.height, me.inner.width, me.crop());
        PyTuple::new(py, [ctor.into_any(), args.into_pyobject(py)?.into_any()])
    }
}

/// Reads an image as stored: ``uint8`` or ``uint16`` (16-bit PNGs, e.g. ``kinseg render --depth``), shape
/// ``(H, W)`` for grey and ``(H, W, C)`` otherwise (C = 2 grey + alpha, 3 RGB, 4 RGBA).
#[pyfunction]
pub fn read_image<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    use image::DynamicImage as D;
    let img = py.detach(|| kinseg_io::read_image(&path)).py()?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let shape = |c: usize| if c == 1 { vec![h, w] } else { vec![h, w, c] };
    Ok(match img {
        D::ImageLuma8(i) => into_array(py, i.into_raw(), &shape(1))?.into_any(),
        D::ImageLumaA8(i) => into_array(py, i.into_raw(), &shape(2))?.into_any(),
        D::ImageRgb8(i) => into_array(py, i.into_raw(), &shape(3))?.into_any(),
        D::ImageRgba8(i) => into_array(py, i.into_raw(), &shape(4))?.into_any(),
        D::ImageLuma16(i) => into_array(py, i.into_raw(), &shape(1))?.into_any(),
        D::ImageLumaA16(i) => into_array(py, i.into_raw(), &shape(2))?.into_any(),
        D::ImageRgb16(i) => into_array(py, i.into_raw(), &shape(3))?.into_any(),
        D::ImageRgba16(i) => into_array(py, i.into_raw(), &shape(4))?.into_any(),
        other => into_array(py, other.into_rgb8().into_raw(), &shape(3))?.into_any(),
    })
}
