//! Reading numpy arguments with errors that name the argument, the expected dtype and shape, and what came;
//! writing results as numpy arrays without a copy.
//!
//! - Joint values (small) are read through `numpy.asarray(x, dtype=float64)`, so lists, tuples and arrays of
//!   any numeric dtype are accepted, and copied into Rust.
//! - Images (large) must be numpy arrays of the stated dtype. C-contiguous arrays are read in place (no copy);
//!   others are made contiguous first (one copy, by numpy).
//! - Results are written in place into a new numpy array (or the caller's `out=` array) with the GIL
//!   released, or are Rust buffers handed to numpy as they are (`IntoPyArray`): never copied.

use numpy::ndarray::{ArrayD, IxDyn};
use numpy::prelude::*;
use numpy::{Element, PyArrayDyn, PyReadonlyArrayDyn, PyReadwriteArrayDyn, PyUntypedArray};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// `(2, 3)`, numpy's way.
pub fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            shape
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A short description of a Python value for error messages: `float32 array of shape (2, 3)`, `list`, ….
pub fn describe(obj: &Bound<'_, PyAny>) -> String {
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        let dtype = a
            .dtype()
            .str()
            .map(|s| s.to_string())
            .unwrap_or_else(|_| "?".into());
        return format!("a {dtype} array of shape {}", shape_text(a.shape()));
    }
    match obj.get_type().name() {
        Ok(name) => format!("a {name}"),
        Err(_) => "an object".into(),
    }
}

/// Rows of `f64` values: `rows × cols`, row-major, and whether the input was one 1-D vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Rows {
    /// The values.
    pub data: Vec<f64>,
    /// Number of rows (1 for a 1-D input).
    pub rows: usize,
    /// Values per row.
    pub cols: usize,
    /// Whether the input was 1-D.
    pub single: bool,
}

impl Rows {
    /// Row `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }
}

/// `(6,)` or `(7,)` or `(N, 6)` or `(N, 7)`.
fn widths_text(widths: &[usize]) -> String {
    let one: Vec<String> = widths.iter().map(|w| format!("({w},)")).collect();
    let many: Vec<String> = widths.iter().map(|w| format!("(N, {w})")).collect();
    format!("{} or {}", one.join(" or "), many.join(" or "))
}

/// `numpy.asarray(obj, dtype=float64)` for argument `arg` (`expected` says what it should be): real numbers of
/// any dtype and nesting of lists; `TypeError` for None, text, objects and complex numbers.
pub fn f64_array<'py>(
    py: Python<'py>,
    arg: &str,
    obj: &Bound<'py, PyAny>,
    expected: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let type_error = |detail: String| {
        PyTypeError::new_err(format!(
            "{arg}: expected {expected}, got {}{detail}",
            describe(obj)
        ))
    };
    if obj.is_none() {
        return Err(PyTypeError::new_err(format!(
            "{arg}: expected {expected}, got None"
        )));
    }
    if let Ok(a) = obj.cast::<PyUntypedArray>() {
        if a.dtype().kind() == b'c' {
            return Err(type_error(String::new()));
        }
    }
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", np.getattr("float64")?)?;
    let converted = np
        .call_method("asarray", (obj,), Some(&kwargs))
        .map_err(|e| type_error(format!(" ({})", e.value(py))))?;
    converted
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| type_error(String::new()))
}

/// Reads `obj` (argument `arg`) as a vector or a matrix of numbers whose last axis has one of `widths`;
/// `what` says what the values are (for messages).
pub fn f64_rows(
    py: Python<'_>,
    arg: &str,
    obj: &Bound<'_, PyAny>,
    widths: &[usize],
    what: &str,
) -> PyResult<Rows> {
    let expected = widths_text(widths);
    let array = f64_array(
        py,
        arg,
        obj,
        &format!("{what} as numbers of shape {expected}"),
    )?;
    let readonly = array.readonly();
    let view = readonly.as_array();
    let shape = view.shape().to_vec();
    let bad_shape = || {
        PyValueError::new_err(format!(
            "{arg}: expected {what} of shape {expected}, got shape {}",
            shape_text(&shape)
        ))
    };
    let (rows, cols, single) = match shape.as_slice() {
        [c] => (1, *c, true),
        [r, c] => (*r, *c, false),
        _ => return Err(bad_shape()),
    };
    if !widths.contains(&cols) {
        return Err(bad_shape());
    }
    Ok(Rows {
        data: view.iter().copied().collect(),
        rows,
        cols,
        single,
    })
}

/// `obj` (argument `arg`) as a numpy array of element type `T`, or the `TypeError` naming the dtype and
/// `expected_shape`.
fn untyped_of<'a, 'py, T: Element>(
    py: Python<'py>,
    arg: &str,
    obj: &'a Bound<'py, PyAny>,
    dtype_name: &str,
    expected_shape: &str,
) -> PyResult<&'a Bound<'py, PyUntypedArray>> {
    let Ok(untyped) = obj.cast::<PyUntypedArray>() else {
        return Err(PyTypeError::new_err(format!(
            "{arg}: expected a numpy array of dtype {dtype_name} and shape {expected_shape}, got {}",
            describe(obj)
        )));
    };
    if !untyped.dtype().is_equiv_to(&numpy::dtype::<T>(py)) {
        return Err(PyTypeError::new_err(format!(
            "{arg}: expected dtype {dtype_name} (shape {expected_shape}), got {}",
            describe(obj)
        )));
    }
    Ok(untyped)
}

/// A numpy array of element type `T`, C-contiguous, with its shape checked by the caller.
pub fn typed_array<'py, T: Element>(
    py: Python<'py>,
    arg: &str,
    obj: &Bound<'py, PyAny>,
    dtype_name: &str,
    expected_shape: &str,
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let untyped = untyped_of::<T>(py, arg, obj, dtype_name, expected_shape)?;
    let array = if untyped.is_c_contiguous() {
        obj.clone()
    } else {
        py.import("numpy")?
            .call_method1("ascontiguousarray", (obj,))?
    };
    array.cast_into::<PyArrayDyn<T>>().map_err(|_| {
        PyTypeError::new_err(format!(
            "{arg}: expected a numpy array of dtype {dtype_name}"
        ))
    })
}

/// A read-only borrow of a C-contiguous array and its data.
pub fn readonly<'py, T: Element>(
    arg: &str,
    array: &Bound<'py, PyArrayDyn<T>>,
) -> PyResult<PyReadonlyArrayDyn<'py, T>> {
    array.try_readonly().map_err(|e| {
        PyValueError::new_err(format!(
            "{arg}: cannot be read while it is being written ({e}); pass a different array as out="
        ))
    })
}

/// The data of a read-only borrow as one slice.
pub fn slice_of<'a, T: Element>(
    arg: &str,
    array: &'a PyReadonlyArrayDyn<'_, T>,
) -> PyResult<&'a [T]> {
    array
        .as_slice()
        .map_err(|e| PyValueError::new_err(format!("{arg}: {e}")))
}

/// An image stack: `n` images of `height × width × channels`, and whether the input was a single image.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stack {
    /// Number of images.
    pub n: usize,
    /// Rows.
    pub height: usize,
    /// Columns.
    pub width: usize,
    /// Channels (1 for masks, 3 for RGB frames).
    pub channels: usize,
    /// Whether the input was one image (no leading axis).
    pub single: bool,
}

impl Stack {
    /// Values per image.
    pub fn image_len(&self) -> usize {
        self.height * self.width * self.channels
    }

    /// The shape of a result with the same images and `channels` channels (1: no channel axis).
    pub fn shape_with(&self, channels: usize) -> Vec<usize> {
        let mut s = Vec::with_capacity(4);
        if !self.single {
            s.push(self.n);
        }
        s.push(self.height);
        s.push(self.width);
        if channels > 1 {
            s.push(channels);
        }
        s
    }
}

/// The stack layout of `shape`: RGB (`channels == 3`: `(H, W, 3)` or `(N, H, W, 3)`) or masks
/// (`channels == 1`: `(H, W)` or `(N, H, W)`).
pub fn stack_of(arg: &str, shape: &[usize], channels: usize) -> PyResult<Stack> {
    let expected = if channels == 3 {
        "(H, W, 3) or (N, H, W, 3)"
    } else {
        "(H, W) or (N, H, W)"
    };
    let bad = || {
        PyValueError::new_err(format!(
            "{arg}: expected shape {expected}, got shape {}",
            shape_text(shape)
        ))
    };
    let stack = match (channels, shape) {
        (3, [h, w, 3]) => Stack {
            n: 1,
            height: *h,
            width: *w,
            channels: 3,
            single: true,
        },
        (3, [n, h, w, 3]) => Stack {
            n: *n,
            height: *h,
            width: *w,
            channels: 3,
            single: false,
        },
        (1, [h, w]) => Stack {
            n: 1,
            height: *h,
            width: *w,
            channels: 1,
            single: true,
        },
        (1, [n, h, w]) => Stack {
            n: *n,
            height: *h,
            width: *w,
            channels: 1,
            single: false,
        },
        _ => return Err(bad()),
    };
    if stack.height == 0 || stack.width == 0 {
        return Err(PyValueError::new_err(format!(
            "{arg}: images of shape {} have no pixels",
            shape_text(shape)
        )));
    }
    if u32::try_from(stack.height).is_err() || u32::try_from(stack.width).is_err() {
        return Err(PyValueError::new_err(format!(
            "{arg}: shape {} is too large for an image",
            shape_text(shape)
        )));
    }
    Ok(stack)
}

/// A new zeroed numpy array of `shape` for a result (numpy's `zeros`, so a result too large for memory raises
/// `MemoryError` instead of aborting), to be filled in place.
fn zeros<'py, T: Element>(
    py: Python<'py>,
    shape: &[usize],
    dtype_name: &str,
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", dtype_name)?;
    np.call_method("zeros", (shape.to_vec(),), Some(&kwargs))?
        .cast_into::<PyArrayDyn<T>>()
        .map_err(|_| PyTypeError::new_err(format!("numpy.zeros gave no {dtype_name} array")))
}

/// A Rust buffer as a numpy array of `shape` (no copy).
pub fn into_array<'py, T: Element>(
    py: Python<'py>,
    data: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyArrayDyn<T>>> {
    let array = ArrayD::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| PyValueError::new_err(format!("result of shape {shape:?}: {e}")))?;
    Ok(array.into_pyarray(py))
}

/// The caller's `out=` array: dtype `T`, exactly `shape`, C-contiguous, writeable.
fn out_array<'py, T: Element>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    dtype_name: &str,
    shape: &[usize],
) -> PyResult<PyReadwriteArrayDyn<'py, T>> {
    let expected = shape_text(shape);
    let untyped = untyped_of::<T>(py, "out", obj, dtype_name, &expected)?;
    if untyped.shape() != shape {
        return Err(PyValueError::new_err(format!(
            "out: expected shape {expected}, got {}",
            describe(obj)
        )));
    }
    if !untyped.is_c_contiguous() {
        return Err(PyValueError::new_err(
            "out: expected a C-contiguous array (it is written in place)",
        ));
    }
    let array = obj
        .cast::<PyArrayDyn<T>>()
        .map_err(|_| PyTypeError::new_err(format!("out: expected dtype {dtype_name}")))?;
    array.try_readwrite().map_err(|e| {
        PyValueError::new_err(format!(
            "out: cannot be written ({e}): it must be writeable and not also an input"
        ))
    })
}

/// Fills the data of a writeable borrow with `fill`, the GIL released; `arg` names the array in messages.
fn fill_in_place<T, F>(
    py: Python<'_>,
    arg: &str,
    target: &mut PyReadwriteArrayDyn<'_, T>,
    fill: F,
) -> PyResult<()>
where
    T: Element + Send,
    F: FnOnce(&mut [T]) -> PyResult<()> + Send,
{
    let slice = target
        .as_slice_mut()
        .map_err(|e| PyValueError::new_err(format!("{arg}: {e}")))?;
    py.detach(|| fill(slice))
}

/// A new zeroed result of `shape` ([`zeros`]), filled in place by `fill` with the GIL released.
pub fn new_result<'py, T, F>(
    py: Python<'py>,
    shape: &[usize],
    dtype_name: &str,
    fill: F,
) -> PyResult<Bound<'py, PyArrayDyn<T>>>
where
    T: Element + Send,
    F: FnOnce(&mut [T]) -> PyResult<()> + Send,
{
    let array = zeros::<T>(py, shape, dtype_name)?;
    fill_in_place(py, "result", &mut array.readwrite(), fill)?;
    Ok(array)
}

/// The result of a call with an `out=` argument: the caller's `out` array ([`out_array`]: dtype `T`, exactly
/// `shape`) or else a new zeroed one, filled in place by `fill` with the GIL released.
pub fn fill_result<'py, T, F>(
    py: Python<'py>,
    out: Option<&Bound<'py, PyAny>>,
    dtype_name: &str,
    shape: &[usize],
    fill: F,
) -> PyResult<Bound<'py, PyAny>>
where
    T: Element + Send,
    F: FnOnce(&mut [T]) -> PyResult<()> + Send,
{
    match out {
        Some(obj) => {
            let mut target = out_array::<T>(py, obj, dtype_name, shape)?;
            fill_in_place(py, "out", &mut target, fill)?;
            Ok(obj.clone())
        }
        None => Ok(new_result(py, shape, dtype_name, fill)?.into_any()),
    }
}
