//! Kinematics: `fk`, `Rig`, and the readers of recorded joint values (`Trajectory`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use kinseg_kinematics::dh::isometry_to_rows;
use kinseg_kinematics::dvrk_json::ecm_from_dvrk_json;
use kinseg_kinematics::readers::bag::{read_recording as rust_read_bag, BagOptions};
use kinseg_kinematics::readers::csv::read_csv as rust_read_csv;
use kinseg_kinematics::readers::matrix::{read_matrix as rust_read_matrix, Layout};
use kinseg_kinematics::readers::read_trajectory as rust_read_trajectory;
use kinseg_kinematics::{
    ecm, ArmKind, JointTrajectory, KinematicSource, MountFrame, Psm, Rig, Scope, SerialChain,
};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyArrayDyn};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use rayon::prelude::*;

use crate::arrays::{f64_rows, into_array, shape_text};
use crate::errors::{value_error, PyResultExt};

/// The arm kind of an `arm=` argument: `"psm"`, `"ecm"` or an arm name (`"PSM1"`, `"ecm"`, …).
pub fn arm_kind(arm: &str) -> PyResult<ArmKind> {
    ArmKind::of_arm_name(arm).ok_or_else(|| {
        value_error(format!(
            "arm: unknown arm {arm:?}; expected \"psm\" (or PSM1, PSM2, …) or \"ecm\""
        ))
    })
}

fn parse_scope(scope: &str) -> PyResult<Scope> {
    scope.parse::<Scope>().py_for("scope")
}

fn parse_layout(layout: Option<&str>) -> PyResult<Option<Layout>> {
    layout
        .map(str::parse::<Layout>)
        .transpose()
        .py_for("layout")
}

/// The value of a `Rig(path)` / `Camera(path)` constructor: the TOML file `path`, read by `read` with the GIL
/// released, or the default without a path.
pub fn toml_or_default<T, E, R>(py: Python<'_>, path: Option<PathBuf>, read: R) -> PyResult<T>
where
    T: Default + Send,
    E: std::error::Error + Send + 'static,
    R: FnOnce(&Path) -> Result<T, E> + Send,
{
    match path {
        Some(p) => py.detach(|| read(&p)).py(),
        None => Ok(T::default()),
    }
}

/// `q[i]` / `q[s, j]`: where a value of argument `arg` sits, for messages.
pub fn value_location(arg: &str, single: bool, step: usize, joint: Option<usize>) -> String {
    match (single, joint) {
        (true, Some(j)) => format!("{arg}[{j}]"),
        (true, None) => arg.to_string(),
        (false, Some(j)) => format!("{arg}[{step}, {j}]"),
        (false, None) => format!("{arg}[{step}]"),
    }
}

/// Forward kinematics: the tip pose in the arm's base (RCM) frame, in metres, as `kinseg fk` prints it.
///
/// For the PSM (Large Needle Driver) the pose is the dVRK's `measured_cp`: the wrist-yaw axis with the tool-tip
/// offset applied (tip z runs along the jaws); for the ECM the camera with the scope offset (dVRK camera
/// convention: X left, Y up, Z forward).
///
/// Args:
///     arm: ``"psm"`` (also ``"PSM1"``, ``"PSM2"``, …) or ``"ecm"``.
///     q: joint values in rad and m: shape ``(6,)`` or ``(7,)`` (a 7th jaw value is ignored) for the PSM,
///         ``(4,)`` for the ECM, or ``(N, 6)`` / ``(N, 7)`` / ``(N, 4)`` for ``N`` time steps.
///     scope: the ECM's endoscope, ``"straight"``, ``"up"`` or ``"down"`` (30°); PSM: ``"straight"`` only.
///     allow_out_of_limits: accept values outside the joint limits (NaN and infinity are always refused).
///     dvrk_arm, dvrk_tool: the dVRK's ``psm.json`` and instrument file for another PSM model (both or none).
///     dvrk_ecm: the dVRK's ``ecm.json``.
///
/// Returns:
///     ``float64`` array of shape ``(4, 4)``, or ``(N, 4, 4)`` for a batch: homogeneous transforms, rows first.
///
/// Raises:
///     ValueError: wrong shape, a non-finite value, a value outside the joint limits, a bad scope.
///     TypeError: ``q`` is not numeric.
#[pyfunction]
#[pyo3(signature = (arm, q, *, scope = "straight", allow_out_of_limits = false, dvrk_arm = None, dvrk_tool = None, dvrk_ecm = None))]
#[allow(clippy::too_many_arguments)]
pub fn fk<'py>(
    py: Python<'py>,
    arm: &str,
    q: &Bound<'py, PyAny>,
    scope: &str,
    allow_out_of_limits: bool,
    dvrk_arm: Option<PathBuf>,
    dvrk_tool: Option<PathBuf>,
    dvrk_ecm: Option<PathBuf>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let kind = arm_kind(arm)?;
    let scope = parse_scope(scope)?;
    enum Arm {
        Psm(Box<Psm>),
        Ecm(Box<SerialChain>),
    }
    let chain = match kind {
        ArmKind::Psm => {
            if scope != Scope::Straight {
                return Err(value_error(
                    "scope: applies to the ECM only; the PSM's tip is its tool tip",
                ));
            }
            if dvrk_ecm.is_some() {
                return Err(value_error("dvrk_ecm: applies to the ECM only"));
            }
            // A 2.x arm file needs its tool file; a 1.x combined file or an arm configuration stands alone.
            let psm = match (&dvrk_arm, &dvrk_tool) {
                (Some(a), t) => Psm::from_dvrk_files(a, t.as_deref()).py()?,
                (None, None) => Psm::large_needle_driver(),
                (None, Some(_)) => return Err(value_error(
                    "dvrk_tool: needs dvrk_arm (the arm's dVRK file, or a 1.x combined file alone)",
                )),
            };
            Arm::Psm(Box::new(psm))
        }
        ArmKind::Ecm => {
            if dvrk_arm.is_some() || dvrk_tool.is_some() {
                return Err(value_error("dvrk_arm, dvrk_tool: apply to the PSM only"));
            }
            let chain = match &dvrk_ecm {
                Some(file) => ecm_from_dvrk_json(file, scope).py()?,
                None => ecm(scope),
            };
            Arm::Ecm(Box::new(chain))
        }
    };
    let (widths, what) = match &chain {
        Arm::Psm(p) => (vec![p.dof(), p.dof() + 1], "PSM joint values"),
        Arm::Ecm(c) => (vec![c.dof()], "ECM joint values"),
    };
    let rows = f64_rows(py, "q", q, &widths, what)?;
    for s in 0..rows.rows {
        let loc = |j: Option<usize>| value_location("q", rows.single, s, j);
        match &chain {
            Arm::Psm(p) => p.check_joints(rows.row(s), allow_out_of_limits, &loc),
            Arm::Ecm(c) => c.check_joints(rows.row(s), allow_out_of_limits, &loc),
        }
        .py()?;
    }
    let mut out = vec![0f64; rows.rows * 16];
    py.detach(|| {
        out.par_chunks_mut(16)
            .enumerate()
            .try_for_each(|(s, o)| -> kinseg_kinematics::Result<()> {
                let q = &rows.data[s * rows.cols..(s + 1) * rows.cols];
                let pose = match &chain {
                    Arm::Psm(p) => p.tip(q)?,
                    Arm::Ecm(c) => c.forward(q)?,
                };
                for (r, row) in isometry_to_rows(&pose).iter().enumerate() {
                    o[r * 4..r * 4 + 4].copy_from_slice(row);
                }
                Ok(())
            })
    })
    .py()?;
    let shape: Vec<usize> = if rows.single {
        vec![4, 4]
    } else {
        vec![rows.rows, 4, 4]
    };
    into_array(py, out, &shape)
}

/// A pose as a 4×4 numpy array (rows first).
pub fn pose_array<'py>(
    py: Python<'py>,
    pose: &Isometry3<f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let rows = isometry_to_rows(pose);
    into_array(py, rows.iter().flatten().copied().collect(), &[4, 4])
}

/// A pose as `(x, y, z, w)` quaternion and translation, the exact state of a pickled rig.
type PoseState = ([f64; 4], [f64; 3]);

fn pose_state(p: &Isometry3<f64>) -> PoseState {
    let q = p.rotation.quaternion();
    let t = p.translation.vector;
    ([q.i, q.j, q.k, q.w], [t.x, t.y, t.z])
}

fn pose_from_state((q, t): PoseState) -> PyResult<Isometry3<f64>> {
    if q.iter().chain(t.iter()).any(|v| !v.is_finite()) {
        return Err(value_error("rig state: pose values must be finite"));
    }
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (norm - 1.0).abs() > 1e-9 {
        return Err(value_error(format!(
            "rig state: quaternion of norm {norm}, expected a unit quaternion"
        )));
    }
    Ok(Isometry3::from_parts(
        Translation3::new(t[0], t[1], t[2]),
        UnitQuaternion::new_unchecked(Quaternion::new(q[3], q[0], q[1], q[2])),
    ))
}

/// Where the arms stand: each PSM's base (in world, the ECM's base, or fixed in the camera frame) and the
/// endoscope (scope and the ECM joints used when a run has no ECM recording).
///
/// ``Rig()`` is the default (the dVRK's simulated set-up joints, ECM at q = 0, straight scope: SPEC §2);
/// ``Rig(path)`` reads a rig TOML file (format: ``crates/kinematics/src/rig.rs``). Rigs are immutable, compare
/// with ``==`` and pickle exactly (for ``DataLoader`` workers).
#[pyclass(module = "kinseg", name = "Rig", frozen, eq)]
#[derive(Debug, Clone, PartialEq)]
pub struct PyRig {
    /// The rig.
    pub inner: Rig,
}

#[pymethods]
impl PyRig {
    /// ``Rig()``: the default rig; ``Rig(path)``: a rig file (kinseg TOML or dVRK JSON).
    #[new]
    #[pyo3(signature = (path = None))]
    fn new(py: Python<'_>, path: Option<PathBuf>) -> PyResult<Self> {
        let inner = toml_or_default(py, path, Rig::from_file)?;
        Ok(Self { inner })
    }

    /// The rig of a TOML file.
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        Self::new(py, Some(path))
    }

    /// The rig of TOML text; ``source`` names it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, source = "<string>"))]
    fn from_toml_str(text: &str, source: &str) -> PyResult<Self> {
        Ok(Self {
            inner: Rig::from_toml_str(text, source).py()?,
        })
    }

    /// The rig as TOML text (re-read by ``Rig.from_toml_str``; rotations are re-orthonormalised there).
    fn to_toml(&self) -> String {
        self.inner.to_toml_string()
    }

    /// The endoscope: ``"straight"``, ``"up"`` or ``"down"``.
    #[getter]
    fn scope(&self) -> &'static str {
        self.inner.scope.name()
    }

    /// ECM joints used when a run has no ECM recording (rad, rad, m, rad).
    #[getter]
    fn ecm_q(&self) -> (f64, f64, f64, f64) {
        let q = self.inner.ecm_q;
        (q[0], q[1], q[2], q[3])
    }

    /// The arms the rig places (``["PSM1", "PSM2"]`` for the default), sorted.
    #[getter]
    fn arms(&self) -> Vec<String> {
        self.inner.arms.keys().cloned().collect()
    }

    /// The frame ``arm``'s base is fixed in: ``"world"`` (the cart) or ``"camera"`` (a hand-eye result).
    fn mount_frame(&self, arm: &str) -> PyResult<&'static str> {
        let mount = self.mount(arm)?;
        Ok(match mount.frame {
            MountFrame::World => "world",
            MountFrame::Camera => "camera",
        })
    }

    /// ``arm``'s joint-zero offsets, added to the recorded joints 1–6 before forward kinematics (dVRK order: rad,
    /// rad, m, rad, rad, rad; zeros unless the rig file sets ``joint_offsets``, e.g. ``kinseg calibrate --dof
    /// base+joints``).
    fn joint_offsets(&self, arm: &str) -> PyResult<(f64, f64, f64, f64, f64, f64)> {
        let o = self.mount(arm)?.joint_offsets;
        Ok((o[0], o[1], o[2], o[3], o[4], o[5]))
    }

    /// ``arm``'s base pose in the camera frame at ECM joints ``ecm_q`` (default: the rig's own), as a
    /// ``(4, 4)`` float64 array. ``opencv=True`` (default): the OpenCV camera frame (x right, y down, z forward)
    /// that rendering uses; ``False``: the dVRK camera frame (X left, Y up, Z forward).
    #[pyo3(signature = (arm, ecm_q = None, *, opencv = true))]
    fn base_in_camera<'py>(
        &self,
        py: Python<'py>,
        arm: &str,
        ecm_q: Option<&Bound<'py, PyAny>>,
        opencv: bool,
    ) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
        let q = match ecm_q {
            Some(obj) => {
                let rows = f64_rows(py, "ecm_q", obj, &[4], "ECM joint values")?;
                if !rows.single {
                    return Err(value_error(format!(
                        "ecm_q: expected one ECM joint vector of shape (4,), got {} rows",
                        rows.rows
                    )));
                }
                let q: [f64; 4] = [rows.data[0], rows.data[1], rows.data[2], rows.data[3]];
                self.inner
                    .ecm_chain()
                    .check_joints(&q, true, &|j| value_location("ecm_q", true, 0, j))
                    .py()?;
                Some(q)
            }
            None => None,
        };
        let pose = if opencv {
            self.inner.psm_base_in_camera_cv(arm, q.as_ref())
        } else {
            self.inner.psm_base_in_camera(arm, q.as_ref())
        }
        .py()?;
        pose_array(py, &pose)
    }

    /// A copy of the rig with ``arm``'s base moved: ``new_pose = offset · pose`` in the base's own mount frame
    /// (world or camera), ``offset`` = rotation (a ``(3, 3)`` rotation matrix, default identity) then
    /// translation (``translation_m``, 3 values in metres). Used to simulate hand-eye errors.
    #[pyo3(signature = (arm, translation_m, rotation = None))]
    fn with_base_offset(
        &self,
        py: Python<'_>,
        arm: &str,
        translation_m: &Bound<'_, PyAny>,
        rotation: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let t = f64_rows(
            py,
            "translation_m",
            translation_m,
            &[3],
            "a translation in metres",
        )?;
        if !t.single {
            return Err(value_error(format!(
                "translation_m: expected shape (3,), got {} rows",
                t.rows
            )));
        }
        let rot = match rotation {
            Some(obj) => {
                let r = f64_rows(py, "rotation", obj, &[3], "a rotation matrix")?;
                if r.single || r.rows != 3 {
                    return Err(value_error(format!(
                        "rotation: expected a (3, 3) rotation matrix, got shape {}",
                        if r.single {
                            shape_text(&[3])
                        } else {
                            shape_text(&[r.rows, 3])
                        }
                    )));
                }
                let rows = [
                    [r.data[0], r.data[1], r.data[2]],
                    [r.data[3], r.data[4], r.data[5]],
                    [r.data[6], r.data[7], r.data[8]],
                ];
                kinseg_kinematics::dh::isometry_from_rows(&rows, &[0.0; 3], "rotation")
                    .py()?
                    .rotation
            }
            None => UnitQuaternion::identity(),
        };
        if let Some(bad) = t.data.iter().find(|v| !v.is_finite()) {
            return Err(value_error(format!(
                "translation_m: {bad} is not a finite number"
            )));
        }
        let offset = Isometry3::from_parts(Translation3::new(t.data[0], t.data[1], t.data[2]), rot);
        let mut inner = self.inner.clone();
        self.mount(arm)?;
        if let Some(mount) = inner.arms.get_mut(arm) {
            mount.pose = offset * mount.pose;
        }
        Ok(Self { inner })
    }

    fn __repr__(&self) -> String {
        format!(
            "Rig(scope={:?}, arms={:?}, ecm_q={:?})",
            self.inner.scope.name(),
            self.arms(),
            self.inner.ecm_q
        )
    }

    /// Pickling: the exact poses (quaternions), not the TOML text.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyTuple>> {
        let py = slf.py();
        let me = slf.get();
        let arms: Vec<(String, &'static str, PoseState, [f64; 6])> = me
            .inner
            .arms
            .iter()
            .map(|(name, m)| {
                (
                    name.clone(),
                    match m.frame {
                        MountFrame::World => "world",
                        MountFrame::Camera => "camera",
                    },
                    pose_state(&m.pose),
                    m.joint_offsets,
                )
            })
            .collect();
        let state = (
            me.inner.scope.name(),
            me.inner.ecm_q,
            pose_state(&me.inner.ecm_base_in_world),
            arms,
        );
        let ctor = py.get_type::<Self>().getattr("_from_state")?;
        PyTuple::new(
            py,
            [ctor.into_any(), (state,).into_pyobject(py)?.into_any()],
        )
    }

    /// Rebuilds a pickled rig (see ``__reduce__``).
    #[staticmethod]
    #[allow(clippy::type_complexity)]
    fn _from_state(
        state: (
            String,
            [f64; 4],
            PoseState,
            Vec<(String, String, PoseState, [f64; 6])>,
        ),
    ) -> PyResult<Self> {
        let (scope, ecm_q, ecm_base, arms) = state;
        let mut inner = Rig::empty(parse_scope(&scope)?);
        inner.ecm_q = ecm_q;
        inner.ecm_base_in_world = pose_from_state(ecm_base)?;
        for (name, frame, pose, joint_offsets) in arms {
            let frame = match frame.as_str() {
                "world" => MountFrame::World,
                "camera" => MountFrame::Camera,
                other => {
                    return Err(value_error(format!(
                        "rig state: mount frame {other:?}, expected world or camera"
                    )))
                }
            };
            let mut mount = kinseg_kinematics::Mount::new(frame, pose_from_state(pose)?);
            mount.joint_offsets = joint_offsets;
            inner.arms.insert(name, mount);
        }
        Ok(Self { inner })
    }
}

impl PyRig {
    fn mount(&self, arm: &str) -> PyResult<&kinseg_kinematics::Mount> {
        self.inner.arms.get(arm).ok_or_else(|| {
            value_error(format!(
                "arm: the rig has no arm {arm:?} (it has {})",
                if self.inner.arms.is_empty() {
                    "none".to_string()
                } else {
                    self.arms().join(", ")
                }
            ))
        })
    }
}

/// One arm's recorded joint values: ``positions`` (``(N, J)`` float64, rad and m, read-only), ``joint_names``
/// (``J`` names), ``time_s`` (``(N,)`` seconds, or ``None`` when the source has no times), ``arm`` (``"psm"`` or
/// ``"ecm"``) and ``source`` (the file). ``numpy.asarray(trajectory)`` is its positions.
#[pyclass(module = "kinseg", name = "Trajectory", frozen)]
#[derive(Debug)]
pub struct PyTrajectory {
    kind: ArmKind,
    /// Joint names, one per column (dVRK 2.x ``measured_js`` names; the PSM's jaw last).
    #[pyo3(get)]
    joint_names: Vec<String>,
    /// ``(N, J)`` float64 joint values in rad and m, read-only.
    #[pyo3(get)]
    positions: Py<PyArray2<f64>>,
    /// ``(N,)`` times in seconds (absolute, for bags), or ``None`` when the source has none.
    #[pyo3(get)]
    time_s: Option<Py<PyArray1<f64>>>,
    /// The file the values came from.
    #[pyo3(get)]
    source: String,
}

impl PyTrajectory {
    /// Wraps a trajectory; its arrays are read-only.
    pub fn from_rust(py: Python<'_>, t: &JointTrajectory) -> PyResult<Self> {
        let positions = numpy::ndarray::Array2::from_shape_vec(
            (t.num_steps(), t.num_joints()),
            t.positions().to_vec(),
        )
        .map_err(|e| PyValueError::new_err(format!("{}: {e}", t.source)))?;
        let positions = numpy::IntoPyArray::into_pyarray(positions, py);
        positions.getattr("flags")?.setattr("writeable", false)?;
        let time_s = match &t.time_s {
            Some(ts) => {
                let a = PyArray1::from_vec(py, ts.clone());
                a.getattr("flags")?.setattr("writeable", false)?;
                Some(a.unbind())
            }
            None => None,
        };
        Ok(Self {
            kind: t.kind,
            joint_names: t.joint_names.clone(),
            positions: positions.unbind(),
            time_s,
            source: t.source.clone(),
        })
    }
}

#[pymethods]
impl PyTrajectory {
    /// ``"psm"`` or ``"ecm"``.
    #[getter]
    fn arm(&self) -> &'static str {
        match self.kind {
            ArmKind::Psm => "psm",
            ArmKind::Ecm => "ecm",
        }
    }

    /// Number of time steps.
    #[getter]
    fn num_steps(&self, py: Python<'_>) -> usize {
        self.positions.bind(py).shape()[0]
    }

    /// Values per time step.
    #[getter]
    fn num_joints(&self, py: Python<'_>) -> usize {
        self.positions.bind(py).shape()[1]
    }

    fn __len__(&self, py: Python<'_>) -> usize {
        self.num_steps(py)
    }

    /// The positions for ``numpy.asarray`` (a copy when ``copy=True`` or another dtype is asked for).
    #[pyo3(signature = (dtype = None, copy = None))]
    fn __array__<'py>(
        &self,
        py: Python<'py>,
        dtype: Option<&Bound<'py, PyAny>>,
        copy: Option<bool>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let a = self.positions.bind(py).clone().into_any();
        let target = match dtype {
            Some(d) => d.clone(),
            None => a.getattr("dtype")?,
        };
        if copy == Some(true) || dtype.is_some() {
            a.call_method1("astype", (target,))
        } else {
            Ok(a)
        }
    }

    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "Trajectory(arm={:?}, steps={}, joints={:?}, source={:?})",
            self.arm(),
            self.num_steps(py),
            self.joint_names,
            self.source
        )
    }
}

/// `read_matrix` / `read_trajectory`: the recording of `arm` in `path`, read by `read` with the GIL released.
fn read_arm_file<E, R>(
    py: Python<'_>,
    path: &Path,
    arm: &str,
    layout: Option<&str>,
    read: R,
) -> PyResult<PyTrajectory>
where
    E: std::error::Error + Send + 'static,
    R: FnOnce(&Path, ArmKind, Option<Layout>) -> Result<JointTrajectory, E> + Send,
{
    let kind = arm_kind(arm)?;
    let layout = parse_layout(layout)?;
    let t = py.detach(|| read(path, kind, layout)).py()?;
    PyTrajectory::from_rust(py, &t)
}

/// Reads the paper's joint matrix (PSM ``7×N`` or ``6×N``, ECM ``4×N``; rows = joints, columns = time steps;
/// ``N×7`` … is detected, a square matrix needs ``layout``).
///
/// Args:
///     path: the text file.
///     arm: ``"psm"`` or ``"ecm"`` (or an arm name such as ``"PSM1"``).
///     layout: ``"joints-by-rows"`` or ``"joints-by-columns"``; ``None`` detects it from the shape.
///
/// Returns:
///     Trajectory: positions ``(N, J)`` and joint names.
///
/// Raises:
///     FileNotFoundError, OSError: the file cannot be read.
///     ValueError: the contents, with file:line:column.
#[pyfunction]
#[pyo3(signature = (path, arm = "psm", layout = None))]
pub fn read_matrix(
    py: Python<'_>,
    path: PathBuf,
    arm: &str,
    layout: Option<&str>,
) -> PyResult<PyTrajectory> {
    read_arm_file(py, &path, arm, layout, rust_read_matrix)
}

/// Reads a CSV export of a dVRK ``measured_js`` topic (a header row with ``position*`` columns, keyed by
/// joint names when present).
///
/// Args:
///     path: the CSV file.
///     arm: ``"psm"`` or ``"ecm"``.
///
/// Returns:
///     Trajectory: positions, joint names and, when the file has them, times.
#[pyfunction]
#[pyo3(signature = (path, arm = "psm"))]
pub fn read_csv(py: Python<'_>, path: PathBuf, arm: &str) -> PyResult<PyTrajectory> {
    read_arm_file(py, &path, arm, None, |p, kind, _| rust_read_csv(p, kind))
}

/// Reads one arm's recording, choosing the reader by extension as ``kinseg fk --file`` and ``kinseg render``
/// do: ``.csv`` / ``.tsv`` with a header row → ``read_csv``, without one (a bare numeric matrix) or anything else
/// → ``read_matrix`` (bags hold several arms: ``read_bag``).
#[pyfunction]
#[pyo3(signature = (path, arm = "psm", layout = None))]
pub fn read_trajectory(
    py: Python<'_>,
    path: PathBuf,
    arm: &str,
    layout: Option<&str>,
) -> PyResult<PyTrajectory> {
    read_arm_file(py, &path, arm, layout, rust_read_trajectory)
}

/// Reads a bag of dVRK joint topics (dVRK 1.4 to 2.x names), every arm aligned on one time grid: a ROS1 ``.bag``
/// or a ROS 2 bag (its folder, or the ``.mcap`` / ``.db3`` file).
///
/// Args:
///     path: the ``.bag`` file, or the ROS 2 bag folder / ``.mcap`` / ``.db3``.
///     arms: arms to read (``["PSM1", "ECM"]``, case-insensitive); ``None``: every PSM and ECM found.
///     period_s: period of the common time grid; ``None``: the first arm's own message times.
///     use_record_time: use record times instead of header stamps.
///
/// Returns:
///     dict[str, Trajectory]: by arm name, sorted; every trajectory has the same times.
#[pyfunction]
#[pyo3(signature = (path, *, arms = None, period_s = None, use_record_time = false))]
pub fn read_bag(
    py: Python<'_>,
    path: PathBuf,
    arms: Option<Vec<String>>,
    period_s: Option<f64>,
    use_record_time: bool,
) -> PyResult<BTreeMap<String, PyTrajectory>> {
    if let Some(p) = period_s {
        if !(p.is_finite() && p > 0.0) {
            return Err(value_error(format!(
                "period_s: {p}: expected a positive number of seconds"
            )));
        }
    }
    let options = BagOptions {
        arms: arms.unwrap_or_default(),
        period_s,
        use_record_time,
    };
    let recording = py.detach(|| rust_read_bag(&path, &options)).py()?;
    let mut out = BTreeMap::new();
    for name in recording.arm_names() {
        if let Some(t) = recording.arm(&name) {
            out.insert(name, PyTrajectory::from_rust(py, t)?);
        }
    }
    Ok(out)
}
