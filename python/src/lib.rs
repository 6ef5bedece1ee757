//! kinseg's Python bindings (the `kinseg._kinseg` extension module; the `kinseg` package re-exports it).
//!
//! Thin wrappers over the non-ML crates — kinematics, render, groundtruth, data, metrics — that equal their
//! CLI counterparts on the same inputs. Conventions (see `kinseg/__init__.py` for the user's view):
//! - numpy in, numpy out: images are read in place when C-contiguous, results are handed to numpy without a
//!   copy (or written into `out=`);
//! - long work runs in parallel (rayon) with the GIL released;
//! - wrong types and dtypes raise `TypeError`, wrong shapes and values `ValueError`, unreadable files `OSError`,
//!   each message naming the argument and what was expected. Nothing panics on user input.

#![warn(missing_docs)]

mod arrays;
mod data;
mod errors;
mod images;
mod kin;
mod metrics;
mod par;
mod render;

use pyo3::prelude::*;

/// The compiled core of the ``kinseg`` package.
#[pymodule]
fn _kinseg(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<kin::PyRig>()?;
    m.add_class::<kin::PyTrajectory>()?;
    m.add_class::<render::PyCamera>()?;
    m.add_class::<images::PyPreprocess>()?;
    m.add_function(wrap_pyfunction!(kin::fk, m)?)?;
    m.add_function(wrap_pyfunction!(kin::read_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(kin::read_csv, m)?)?;
    m.add_function(wrap_pyfunction!(kin::read_trajectory, m)?)?;
    m.add_function(wrap_pyfunction!(kin::read_bag, m)?)?;
    m.add_function(wrap_pyfunction!(render::render_masks, m)?)?;
    m.add_function(wrap_pyfunction!(render::render_depth, m)?)?;
    m.add_function(wrap_pyfunction!(images::groundtruth, m)?)?;
    m.add_function(wrap_pyfunction!(images::smoke, m)?)?;
    m.add_function(wrap_pyfunction!(images::fbm_noise, m)?)?;
    m.add_function(wrap_pyfunction!(images::frame_seed, m)?)?;
    m.add_function(wrap_pyfunction!(images::read_rgb, m)?)?;
    m.add_function(wrap_pyfunction!(images::read_gray, m)?)?;
    m.add_function(wrap_pyfunction!(images::read_image, m)?)?;
    m.add_function(wrap_pyfunction!(images::write_png, m)?)?;
    m.add_function(wrap_pyfunction!(images::load_ground_truth, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::eval, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::eval_dirs, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::summary, m)?)?;
    m.add_function(wrap_pyfunction!(metrics::wilcoxon, m)?)?;
    m.add_function(wrap_pyfunction!(data::open_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(data::synth, m)?)?;
    Ok(())
}
