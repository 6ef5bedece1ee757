//! Datasets: opening a kinseg dataset folder (what `kinseg.torch.KinsegDataset` reads) and the synthetic
//! dVRK dataset generator.

use std::path::{Path, PathBuf};

use kinseg_data::{generate, split_counts, Dataset, KinematicError, SynthConfig, SynthJob};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::{value_error, PyResultExt};

fn path_str(p: &Path) -> String {
    p.display().to_string()
}

/// Opens a kinseg dataset: a folder with ``manifest.toml`` (or the manifest file itself), checking every
/// file it names and reporting every problem at once (``ValueError``), as ``kinseg train`` does.
///
/// Returns:
///     dict: ``{"name", "source", "videos": [{"name", "split", "frame_size": (width, height), "crop": (x, y,
///     width, height) | None (the part of the frames the networks see, from the manifest's crop rule), "frames":
///     [{"name", "frame", "ground_truth": [paths], "simulation": path | None}], "kinematics": {"psm1", "psm2",
///     "psm3", "ecm", "layout"} | None, "rig": path | None, "camera": path | None}]}``, frames in natural
///     order, paths resolved.
#[pyfunction]
pub fn open_dataset<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let ds = py.detach(|| Dataset::open(&path)).py()?;
    let out = PyDict::new(py);
    out.set_item("name", &ds.name)?;
    out.set_item("source", path_str(&ds.source))?;
    let videos = PyList::empty(py);
    for v in &ds.videos {
        let video = PyDict::new(py);
        video.set_item("name", &v.name)?;
        video.set_item("split", v.split.to_string())?;
        video.set_item("frame_size", v.frame_size)?;
        video.set_item("crop", v.crop.map(|c| (c.x, c.y, c.width, c.height)))?;
        let frames = PyList::empty(py);
        for f in &v.frames {
            let frame = PyDict::new(py);
            frame.set_item("name", &f.name)?;
            frame.set_item("frame", path_str(&f.frame))?;
            frame.set_item(
                "ground_truth",
                f.ground_truth
                    .iter()
                    .map(|p| path_str(p))
                    .collect::<Vec<_>>(),
            )?;
            frame.set_item("simulation", f.simulation.as_deref().map(path_str))?;
            frames.append(frame)?;
        }
        video.set_item("frames", frames)?;
        match &v.kinematics {
            Some(k) => {
                let kin = PyDict::new(py);
                kin.set_item("psm1", k.psm1.as_deref().map(path_str))?;
                kin.set_item("psm2", k.psm2.as_deref().map(path_str))?;
                kin.set_item("psm3", k.psm3.as_deref().map(path_str))?;
                kin.set_item("ecm", k.ecm.as_deref().map(path_str))?;
                kin.set_item("layout", k.layout.clone())?;
                video.set_item("kinematics", kin)?;
            }
            None => video.set_item("kinematics", py.None())?,
        }
        video.set_item("rig", v.rig.as_deref().map(path_str))?;
        video.set_item("camera", v.camera.as_deref().map(path_str))?;
        videos.append(video)?;
    }
    out.set_item("videos", videos)?;
    Ok(out)
}

/// Writes the synthetic dVRK dataset, as ``kinseg synth`` (the same files, byte for byte): tissue frames,
/// green-screen ground truth, the recorded kinematics (true values + a per-video hand-eye error, joint-zero
/// bias and encoder noise), simulated masks, ``rig.toml``, ``camera.toml``, ``meta.csv`` and ``manifest.toml``; and
/// per video ``rig_true.toml``, the true rig (hand-eye error and joint-zero bias undone), for evaluation only.
///
/// Args:
///     out: output folder (created).
///     videos: number of videos, at least 3 (split 8/2/4 for 14, proportionally otherwise).
///     frames: frames per video (one every 150 ms).
///     seed: seed of every random draw.
///     width, height: frame size (px), at least 32.
///     base_error_mm, base_error_deg: hand-eye error of the recorded kinematics (standard deviation per axis).
///     skip_existing: keep frames whose images exist (resume).
///
/// Returns:
///     list[dict]: per video ``{"name", "split", "median_sim_iou", "overlap_frames", "cut_frames",
///     "empty_frames"}``.
#[pyfunction]
#[pyo3(signature = (out, videos = 14, frames = 300, seed = 0, *, width = 720, height = 576, base_error_mm = 1.2, base_error_deg = 0.4, skip_existing = false))]
#[allow(clippy::too_many_arguments)]
pub fn synth<'py>(
    py: Python<'py>,
    out: PathBuf,
    videos: usize,
    frames: usize,
    seed: u64,
    width: u32,
    height: u32,
    base_error_mm: f64,
    base_error_deg: f64,
    skip_existing: bool,
) -> PyResult<Bound<'py, PyList>> {
    split_counts(videos).py_for("videos")?;
    for (name, v) in [
        ("base_error_mm", base_error_mm),
        ("base_error_deg", base_error_deg),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(value_error(format!(
                "{name}: {v}: expected a non-negative number"
            )));
        }
    }
    let cfg = SynthConfig {
        videos,
        frames,
        seed,
        width,
        height,
        error: KinematicError {
            base_translation_mm: base_error_mm,
            base_rotation_deg: base_error_deg,
            ..KinematicError::default()
        },
        ..SynthConfig::default()
    };
    let job = SynthJob {
        skip_existing,
        ..SynthJob::default()
    };
    let summaries = py.detach(|| generate(&out, &cfg, job, &|| ())).py()?;
    let list = PyList::empty(py);
    for s in &summaries {
        let d = PyDict::new(py);
        d.set_item("name", &s.name)?;
        d.set_item("split", s.split.to_string())?;
        d.set_item("median_sim_iou", s.median_sim_iou)?;
        d.set_item("overlap_frames", s.overlap_frames)?;
        d.set_item("cut_frames", s.cut_frames)?;
        d.set_item("empty_frames", s.empty_frames)?;
        list.append(d)?;
    }
    Ok(list)
}
