//! Metrics: `eval` (arrays) and `eval_dirs` (folders) with `kinseg eval`'s numbers, and the numpy/scipy-exact
//! statistics (`summary`, `wilcoxon`).

use std::path::PathBuf;

use kinseg_metrics::{
    eval_metrics, evaluate_dirs, natural_cmp, wilcoxon as rust_wilcoxon, Confusion, Evaluation,
    Summary, Threshold, WilcoxonMethod,
};
use numpy::prelude::*;
use numpy::{Element, PyArrayDyn, PyUntypedArray};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::arrays::{describe, readonly, shape_text, slice_of, stack_of, typed_array, Stack};
use crate::errors::{value_error, PyResultExt};
use crate::par::{for_each_chunk, Threads};

// The literal default of `threshold` below is the library's (a change there fails the build here).
const _: () = assert!(Threshold::DEFAULT_VALUE == 0.3);

/// A prediction stack as bytes the metrics crate scores: the caller's uint8 in place, or bool / float
/// probabilities turned into 0/255 by `p > threshold`.
enum Pred<'py> {
    Bytes(Bound<'py, PyArrayDyn<u8>>),
    Bool(Bound<'py, PyArrayDyn<bool>>),
    F32(Bound<'py, PyArrayDyn<f32>>),
    F64(Bound<'py, PyArrayDyn<f64>>),
}

const PRED_TYPES: &str = "uint8 (v / 255 > threshold), bool, float32 or float64 (p > threshold)";

fn pred_of<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>) -> PyResult<(Pred<'py>, Vec<usize>)> {
    let Ok(untyped) = obj.cast::<PyUntypedArray>() else {
        return Err(PyTypeError::new_err(format!(
            "pred: expected a numpy array of {PRED_TYPES}, shape (H, W) or (N, H, W), got {}",
            describe(obj)
        )));
    };
    let shape = untyped.shape().to_vec();
    let dtype = untyped.dtype();
    let expected = "(H, W) or (N, H, W)";
    let pred = if dtype.is_equiv_to(&numpy::dtype::<u8>(py)) {
        Pred::Bytes(typed_array(py, "pred", obj, "uint8", expected)?)
    } else if dtype.is_equiv_to(&numpy::dtype::<bool>(py)) {
        Pred::Bool(typed_array(py, "pred", obj, "bool", expected)?)
    } else if dtype.is_equiv_to(&numpy::dtype::<f32>(py)) {
        Pred::F32(typed_array(py, "pred", obj, "float32", expected)?)
    } else if dtype.is_equiv_to(&numpy::dtype::<f64>(py)) {
        Pred::F64(typed_array(py, "pred", obj, "float64", expected)?)
    } else {
        return Err(PyTypeError::new_err(format!(
            "pred: expected dtype {PRED_TYPES}, got {}",
            describe(obj)
        )));
    };
    Ok((pred, shape))
}

/// Ground truth as bytes (non-zero = tool): uint8 in place, bool viewed as its 0/1 bytes.
fn gt_of<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
    let expected = "(H, W) or (N, H, W)";
    if let Ok(untyped) = obj.cast::<PyUntypedArray>() {
        if untyped.dtype().is_equiv_to(&numpy::dtype::<bool>(py)) {
            let bytes = obj.call_method1("view", ("uint8",))?;
            return typed_array(py, "gt", &bytes, "uint8", expected);
        }
    }
    typed_array(py, "gt", obj, "uint8 or bool", expected)
}

fn names_arg(arg: &str, obj: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<Option<Vec<String>>> {
    let Some(obj) = obj else { return Ok(None) };
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(Some(vec![s.to_string(); n]));
    }
    let names: Vec<String> = obj.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "{arg}: expected a str or a list of {n} str, got {}",
            describe(obj)
        ))
    })?;
    if names.len() != n {
        return Err(value_error(format!(
            "{arg}: {} names for {n} frames",
            names.len()
        )));
    }
    Ok(Some(names))
}

fn json_to_py<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// Per-frame counts of a stack, in parallel (GIL released by the caller).
fn count_frames(
    pred: &PredSlice<'_>,
    gt: &[u8],
    st: Stack,
    threshold: Threshold,
    threads: Threads,
) -> PyResult<Vec<Confusion>> {
    let len = st.height * st.width;
    let mut counts = vec![Confusion::default(); st.n];
    for_each_chunk(
        &mut counts,
        1,
        threads,
        Vec::new,
        |k, scratch: &mut Vec<u8>, out| {
            let g = &gt[k * len..(k + 1) * len];
            let p: &[u8] = match pred {
                PredSlice::Bytes(p) => &p[k * len..(k + 1) * len],
                PredSlice::Bool(p) => {
                    scratch.clear();
                    scratch.extend(
                        p[k * len..(k + 1) * len]
                            .iter()
                            .map(|&b| if b { 255 } else { 0 }),
                    );
                    scratch
                }
                PredSlice::F32(p) => {
                    let t = threshold.value();
                    scratch.clear();
                    scratch.extend(p[k * len..(k + 1) * len].iter().map(|&v| {
                        if f64::from(v) > t {
                            255
                        } else {
                            0
                        }
                    }));
                    scratch
                }
                PredSlice::F64(p) => {
                    let t = threshold.value();
                    scratch.clear();
                    scratch.extend(p[k * len..(k + 1) * len].iter().map(|&v| {
                        if v > t {
                            255
                        } else {
                            0
                        }
                    }));
                    scratch
                }
            };
            // Probabilities already thresholded: 255 is tool at any threshold below 1, and p > 1 is never
            // true for p in [0, 1], so score the 0/255 bytes at threshold 0.
            let t = match pred {
                PredSlice::Bytes(_) => threshold,
                _ => Threshold::new(0.0)?,
            };
            out[0] = Confusion::from_bytes(p, g, t)?;
            Ok::<(), kinseg_metrics::MetricsError>(())
        },
    )
    .map_err(|e| e.into_py())?;
    Ok(counts)
}

/// `pred`'s values, refused unless each is a probability in [0, 1].
fn probabilities<T: Copy + Into<f64> + std::fmt::Display>(s: &[T]) -> PyResult<&[T]> {
    if let Some(i) = s.iter().position(|&v| !(0.0..=1.0).contains(&v.into())) {
        return Err(value_error(format!(
            "pred: value {} at flat index {i} is not a probability in [0, 1]",
            s[i]
        )));
    }
    Ok(s)
}

/// Counts the frames of the `pred` array `a`, read in place: `as_pred` makes its data a prediction (checking
/// it), `count` counts it with the GIL released.
fn count_in_place<T, P, C>(
    py: Python<'_>,
    a: &Bound<'_, PyArrayDyn<T>>,
    as_pred: P,
    count: C,
) -> PyResult<Vec<Confusion>>
where
    T: Element,
    P: FnOnce(&[T]) -> PyResult<PredSlice<'_>>,
    C: Fn(&PredSlice<'_>) -> PyResult<Vec<Confusion>> + Sync,
{
    let ro = readonly("pred", a)?;
    let p = as_pred(slice_of("pred", &ro)?)?;
    py.detach(|| count(&p))
}

enum PredSlice<'a> {
    Bytes(&'a [u8]),
    Bool(&'a [bool]),
    F32(&'a [f32]),
    F64(&'a [f64]),
}

/// IoU and Dice of predictions against ground truth with the numbers of ``kinseg eval --json``.
///
/// Args:
///     pred: ``(N, H, W)`` or ``(H, W)``: ``uint8`` masks or probability maps (tool iff ``v / 255 > threshold``,
///         as the CLI reads PNGs), ``bool`` masks, or ``float32`` / ``float64`` probabilities in [0, 1] (tool
///         iff ``p > threshold``).
///     gt: ground truth of the same shape, ``uint8`` or ``bool`` (non-zero = tool).
///     threshold: in [0, 1] (default 0.3, the paper's).
///     videos: the video of each frame (a list of ``N`` names, or one name for all; default ``"video"``).
///     frames: the name of each frame (default ``"000"``, ``"001"``, …).
///     num_threads: worker threads (``None``: one per core).
///
/// Returns:
///     dict: ``{"threshold", "per_video": {video: {"iou": S, "dice": S}}, "overall": {"iou": S, "dice": S},
///     "per_frame": [{"video", "frame", "iou", "dice"}]}`` with ``S = {"n", "mean", "std", "median", "q1", "q3",
///     "iqr"}`` (numpy's mean, std, median and quantiles, bit for bit); frames in natural order of (video,
///     frame) as the CLI sorts files, videos likewise.
#[pyfunction]
#[pyo3(signature = (pred, gt, threshold = 0.3, *, videos = None, frames = None, num_threads = None))]
pub fn eval<'py>(
    py: Python<'py>,
    pred: &Bound<'py, PyAny>,
    gt: &Bound<'py, PyAny>,
    threshold: f64,
    videos: Option<&Bound<'py, PyAny>>,
    frames: Option<&Bound<'py, PyAny>>,
    num_threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let threads = Threads::new(num_threads)?;
    let threshold = Threshold::new(threshold).py_for("threshold")?;
    let (pred, pred_shape) = pred_of(py, pred)?;
    let st = stack_of("pred", &pred_shape, 1)?;
    let gt = gt_of(py, gt)?;
    if gt.shape() != pred_shape.as_slice() {
        return Err(value_error(format!(
            "gt: shape {} differs from pred's {}",
            shape_text(gt.shape()),
            shape_text(&pred_shape)
        )));
    }
    if st.n == 0 {
        return Err(value_error("pred: no frames to evaluate"));
    }
    let videos =
        names_arg("videos", videos, st.n)?.unwrap_or_else(|| vec!["video".to_string(); st.n]);
    let digits = (st.n - 1).to_string().len().max(3);
    let names = names_arg("frames", frames, st.n)?
        .unwrap_or_else(|| (0..st.n).map(|k| format!("{k:0digits$}")).collect());
    let gt_ro = readonly("gt", &gt)?;
    let gt_px = slice_of("gt", &gt_ro)?;
    let count = |p: &PredSlice<'_>| count_frames(p, gt_px, st, threshold, threads);
    let counts = match &pred {
        Pred::Bytes(a) => count_in_place(py, a, |s| Ok(PredSlice::Bytes(s)), count)?,
        Pred::Bool(a) => count_in_place(py, a, |s| Ok(PredSlice::Bool(s)), count)?,
        Pred::F32(a) => count_in_place(py, a, |s| probabilities(s).map(PredSlice::F32), count)?,
        Pred::F64(a) => count_in_place(py, a, |s| probabilities(s).map(PredSlice::F64), count)?,
    };
    let mut frames: Vec<(String, String, Confusion)> = counts
        .into_iter()
        .zip(videos.into_iter().zip(names))
        .map(|(c, (video, frame))| (video, frame, c))
        .collect();
    frames.sort_by(|a, b| natural_cmp(&a.0, &b.0).then_with(|| natural_cmp(&a.1, &b.1)));
    if let Some(pair) = frames
        .windows(2)
        .find(|w| w[0].0 == w[1].0 && w[0].1 == w[1].1)
    {
        return Err(value_error(format!(
            "frames: frame {:?} of video {:?} appears more than once",
            pair[0].1, pair[0].0
        )));
    }
    let evaluation = Evaluation::from_counts(threshold, &eval_metrics(), frames).py()?;
    json_to_py(py, &evaluation.to_json().py()?)
}

/// ``kinseg eval`` itself: scores every ``<video>/<frame>.png`` under ``pred_dir`` against the same file under
/// ``gt_dir`` (reading the PNGs in parallel) and returns what ``--json`` writes, as a dict (see ``eval``).
#[pyfunction]
#[pyo3(signature = (pred_dir, gt_dir, threshold = 0.3))]
pub fn eval_dirs<'py>(
    py: Python<'py>,
    pred_dir: PathBuf,
    gt_dir: PathBuf,
    threshold: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let threshold = Threshold::new(threshold).py_for("threshold")?;
    let evaluation = py
        .detach(|| evaluate_dirs(&pred_dir, &gt_dir, threshold, &eval_metrics()))
        .py()?;
    json_to_py(py, &evaluation.to_json().py()?)
}

fn summary_dict<'py>(py: Python<'py>, s: &Summary) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("n", s.n)?;
    d.set_item("mean", s.mean)?;
    d.set_item("std", s.std)?;
    d.set_item("median", s.median)?;
    d.set_item("q1", s.q1)?;
    d.set_item("q3", s.q3)?;
    d.set_item("iqr", s.iqr)?;
    Ok(d)
}

fn read_values(py: Python<'_>, arg: &str, obj: &Bound<'_, PyAny>) -> PyResult<Vec<f64>> {
    let array = crate::arrays::f64_array(py, arg, obj, "a 1-D sequence of numbers")?;
    let ro = array.readonly();
    let view = ro.as_array();
    if view.ndim() != 1 {
        return Err(value_error(format!(
            "{arg}: expected a 1-D sequence, got shape {}",
            shape_text(view.shape())
        )));
    }
    Ok(view.iter().copied().collect())
}

/// The summary of one set of per-frame scores, as a table cell and ``kinseg eval``'s JSON hold it:
/// ``{"n", "mean", "std", "median", "q1", "q3", "iqr"}``, equal bit for bit to numpy's ``mean``, ``std``
/// (ddof 0), ``median`` and ``quantile(·, 0.25 / 0.75)`` (linear interpolation).
///
/// Raises:
///     ValueError: no values, or a NaN / infinite value.
#[pyfunction]
pub fn summary<'py>(py: Python<'py>, values: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyDict>> {
    let xs = read_values(py, "values", values)?;
    let s = Summary::of(&xs).py_for("values")?;
    summary_dict(py, &s)
}

/// The two-sided Wilcoxon signed-rank test of paired scores, as ``scipy.stats.wilcoxon(x, y)`` with its
/// defaults (zero differences dropped, no continuity correction, ``method="auto"``): exact for n ≤ 50 without
/// ties or zeros, an exhaustive sign-flip permutation for n ≤ 13 with them, the normal approximation otherwise.
///
/// Returns:
///     dict: ``{"statistic", "p_value", "n", "n_nonzero", "method": "exact" | "permutation" | "asymptotic",
///     "z": float | None}``.
#[pyfunction]
pub fn wilcoxon<'py>(
    py: Python<'py>,
    x: &Bound<'py, PyAny>,
    y: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyDict>> {
    let xs = read_values(py, "x", x)?;
    let ys = read_values(py, "y", y)?;
    let w = rust_wilcoxon(&xs, &ys).py()?;
    let d = PyDict::new(py);
    d.set_item("statistic", w.statistic)?;
    d.set_item("p_value", w.p_value)?;
    d.set_item("n", w.n)?;
    d.set_item("n_nonzero", w.n_nonzero)?;
    d.set_item(
        "method",
        match w.method {
            WilcoxonMethod::Exact => "exact",
            WilcoxonMethod::Permutation => "permutation",
            WilcoxonMethod::Asymptotic => "asymptotic",
        },
    )?;
    d.set_item("z", w.z)?;
    Ok(d)
}
