"""Type stubs of kinseg's compiled core (``kinseg._kinseg``); the docstrings in full are on the objects."""

from __future__ import annotations

import os
from typing import Any, Dict, List, Literal, Optional, Sequence, Tuple, TypedDict, Union, final

import numpy as np
import numpy.typing as npt

__version__: str
__all__ = [
    "__version__",
    "Rig",
    "Trajectory",
    "Camera",
    "Preprocess",
    "fk",
    "read_matrix",
    "read_csv",
    "read_trajectory",
    "read_bag",
    "render_masks",
    "render_depth",
    "groundtruth",
    "smoke",
    "fbm_noise",
    "frame_seed",
    "read_rgb",
    "read_gray",
    "read_image",
    "write_png",
    "load_ground_truth",
    "eval",
    "eval_dirs",
    "summary",
    "wilcoxon",
    "open_dataset",
    "synth",
]

_PathLike = Union[str, os.PathLike[str]]
_ArrayLike = npt.ArrayLike
_F64Array = npt.NDArray[np.float64]
_F32Array = npt.NDArray[np.float32]
_U8Array = npt.NDArray[np.uint8]
_U16Array = npt.NDArray[np.uint16]

class _Summary(TypedDict):
    """``kinseg eval``'s summary ``S`` of a set of per-frame scores (numpy-exact)."""

    n: int
    mean: float
    std: float
    median: float
    q1: float
    q3: float
    iqr: float

class _IouDice(TypedDict):
    iou: _Summary
    dice: _Summary

class _FrameScore(TypedDict):
    video: str
    frame: str
    iou: float
    dice: float

class _Evaluation(TypedDict):
    """What ``kinseg eval --json`` writes."""

    threshold: float
    per_video: Dict[str, _IouDice]
    overall: _IouDice
    per_frame: List[_FrameScore]

class _WilcoxonResult(TypedDict):
    statistic: float
    p_value: float
    n: int
    n_nonzero: int
    method: Literal["exact", "permutation", "asymptotic"]
    z: Optional[float]

class _VideoSummary(TypedDict):
    name: str
    split: Literal["train", "val", "test"]
    median_sim_iou: float
    overlap_frames: int
    cut_frames: int
    empty_frames: int

@final
class Rig:
    """Arm placement (PSM bases, endoscope); ``Rig()`` is SPEC §2's default, ``Rig(path)`` a rig TOML file."""

    def __new__(cls, path: Optional[_PathLike] = None) -> Rig: ...
    @staticmethod
    def from_toml(path: _PathLike) -> Rig: ...
    @staticmethod
    def from_toml_str(text: str, source: str = "<string>") -> Rig: ...
    def to_toml(self) -> str: ...
    @property
    def scope(self) -> Literal["straight", "up", "down"]: ...
    @property
    def ecm_q(self) -> Tuple[float, float, float, float]: ...
    @property
    def arms(self) -> List[str]: ...
    def mount_frame(self, arm: str) -> Literal["world", "camera"]: ...
    def joint_offsets(self, arm: str) -> Tuple[float, float, float, float, float, float]:
        """``arm``'s joint-zero offsets (joints 1–6, dVRK order), added to the recorded joints before FK."""
    def base_in_camera(self, arm: str, ecm_q: Optional[_ArrayLike] = None, *, opencv: bool = True) -> _F64Array:
        """``arm``'s base pose in the (OpenCV or dVRK) camera frame, ``(4, 4)``."""
    def with_base_offset(self, arm: str, translation_m: _ArrayLike, rotation: Optional[_ArrayLike] = None) -> Rig:
        """A copy with ``arm``'s base moved: ``new_pose = (rotation, translation_m) · pose`` in its mount frame."""
    @staticmethod
    def _from_state(state: Any) -> Rig: ...
    def __eq__(self, other: object, /) -> bool: ...

@final
class Camera:
    """Pinhole endoscope camera (OpenCV conventions); ``Camera()`` is 720×576 with a 60° horizontal FOV."""

    def __new__(cls, path: Optional[_PathLike] = None) -> Camera: ...
    @staticmethod
    def from_toml(path: _PathLike) -> Camera: ...
    @staticmethod
    def from_toml_str(text: str, source: str = "<string>") -> Camera: ...
    @staticmethod
    def from_intrinsics(
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        width: int,
        height: int,
        *,
        distortion: Optional[Tuple[float, float, float, float, float]] = None,
        baseline_m: Optional[float] = None,
    ) -> Camera: ...
    @staticmethod
    def from_hfov(width: int, height: int, hfov_deg: float) -> Camera: ...
    def resized(self, width: int, height: int) -> Camera: ...
    def to_toml(self) -> str: ...
    def project(self, points: _ArrayLike) -> _F64Array:
        """``(N, 3)`` OpenCV-frame points (m) → ``(N, 2)`` pixels ``(u, v)``; NaN behind the camera."""
    @property
    def fx(self) -> float: ...
    @property
    def fy(self) -> float: ...
    @property
    def cx(self) -> float: ...
    @property
    def cy(self) -> float: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def shape(self) -> Tuple[int, int]:
        """``(height, width)``."""
    @property
    def distortion(self) -> Optional[Tuple[float, float, float, float, float]]: ...
    @property
    def baseline_m(self) -> Optional[float]: ...
    @property
    def K(self) -> _F64Array:
        """The ``(3, 3)`` intrinsic matrix."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class Trajectory:
    """One arm's recorded joint values (from ``read_matrix``, ``read_csv``, ``read_trajectory``, ``read_bag``)."""

    @property
    def positions(self) -> _F64Array:
        """``(N, J)`` float64, rad and m, read-only."""
    @property
    def joint_names(self) -> List[str]: ...
    @property
    def time_s(self) -> Optional[_F64Array]: ...
    @property
    def source(self) -> str: ...
    @property
    def arm(self) -> Literal["psm", "ecm"]: ...
    @property
    def num_steps(self) -> int: ...
    @property
    def num_joints(self) -> int: ...
    def __len__(self) -> int: ...
    def __array__(self, dtype: Any = None, copy: Optional[bool] = None) -> _F64Array: ...

@final
class Preprocess:
    """Crop then resize as the Rust side does (frames Catmull–Rom, masks nearest)."""

    def __new__(
        cls,
        height: int = 256,
        width: int = 320,
        crop: Union[Literal["dvrk-sd", "endovis"], Tuple[int, int, int, int], None] = "dvrk-sd",
    ) -> Preprocess: ...
    @staticmethod
    def for_frame_size(frame_width: int, frame_height: int, height: int = 256, width: int = 320) -> Preprocess: ...
    @property
    def crop(self) -> Optional[Tuple[int, int, int, int]]: ...
    @property
    def height(self) -> int: ...
    @property
    def width(self) -> int: ...
    def frame(self, frames: _U8Array, *, num_threads: Optional[int] = None) -> _U8Array: ...
    def mask(self, masks: _U8Array, *, num_threads: Optional[int] = None) -> _U8Array: ...
    def __eq__(self, other: object, /) -> bool: ...

def fk(
    arm: str,
    q: _ArrayLike,
    *,
    scope: Literal["straight", "up", "down"] = "straight",
    allow_out_of_limits: bool = False,
    dvrk_arm: Optional[_PathLike] = None,
    dvrk_tool: Optional[_PathLike] = None,
    dvrk_ecm: Optional[_PathLike] = None,
) -> _F64Array:
    """Tip poses in the arm's base frame: ``(4, 4)`` for one joint vector, ``(N, 4, 4)`` for ``(N, 6|7|4)``."""

def read_matrix(path: _PathLike, arm: str = "psm", layout: Optional[str] = None) -> Trajectory: ...
def read_csv(path: _PathLike, arm: str = "psm") -> Trajectory: ...
def read_trajectory(path: _PathLike, arm: str = "psm", layout: Optional[str] = None) -> Trajectory: ...
def read_bag(
    path: _PathLike,
    *,
    arms: Optional[Sequence[str]] = None,
    period_s: Optional[float] = None,
    use_record_time: bool = False,
) -> Dict[str, Trajectory]: ...
def render_masks(
    psm1_q: Optional[_ArrayLike] = None,
    psm2_q: Optional[_ArrayLike] = None,
    rig: Optional[Rig] = None,
    camera: Optional[Camera] = None,
    labels: bool = False,
    *,
    ecm_q: Optional[_ArrayLike] = None,
    tool: Optional[_PathLike] = None,
    supersample: int = 1,
    z_near_m: float = 1e-3,
    view: Literal["left", "right"] = "left",
    allow_out_of_limits: bool = False,
    out: Optional[_U8Array] = None,
    num_threads: Optional[int] = None,
) -> _U8Array:
    """Simulated tool masks ``(N, H, W)`` uint8 (0/255, or part labels 10/20/30), byte-identical to ``kinseg render``."""

def render_depth(
    psm1_q: Optional[_ArrayLike] = None,
    psm2_q: Optional[_ArrayLike] = None,
    rig: Optional[Rig] = None,
    camera: Optional[Camera] = None,
    *,
    ecm_q: Optional[_ArrayLike] = None,
    tool: Optional[_PathLike] = None,
    supersample: int = 1,
    z_near_m: float = 1e-3,
    view: Literal["left", "right"] = "left",
    allow_out_of_limits: bool = False,
    out: Optional[_F32Array] = None,
    num_threads: Optional[int] = None,
) -> _F32Array:
    """Tool depth along the optical axis ``(N, H, W)`` float32 in metres (0 = no tool)."""

def groundtruth(
    background: _U8Array,
    frames: _U8Array,
    threshold: int = 90,
    *,
    open_radius_px: int = 0,
    close_radius_px: int = 0,
    min_area_px: int = 0,
    out: Optional[_U8Array] = None,
    num_threads: Optional[int] = None,
) -> _U8Array:
    """Green-screen masks ``(N, H, W)`` 0/255, as ``kinseg groundtruth``."""

def smoke(
    frames: _U8Array,
    seed: int = 0,
    alpha: float = 0.5,
    *,
    names: Union[str, Sequence[str], None] = None,
    num_threads: Optional[int] = None,
) -> _U8Array:
    """Frames with seeded fBm smoke, as ``kinseg smoke`` (``names`` = its file names)."""

def fbm_noise(height: int, width: int, seed: int) -> _F32Array: ...
def frame_seed(seed: int, name: str) -> int: ...
def read_rgb(path: _PathLike) -> _U8Array: ...
def read_gray(path: _PathLike) -> _U8Array: ...
def read_image(path: _PathLike) -> Union[_U8Array, _U16Array]: ...
def write_png(path: _PathLike, image: _U8Array) -> None: ...
def load_ground_truth(paths: Sequence[_PathLike]) -> _U8Array: ...
def eval(
    pred: npt.NDArray[Any],
    gt: npt.NDArray[Any],
    threshold: float = 0.3,
    *,
    videos: Union[str, Sequence[str], None] = None,
    frames: Union[str, Sequence[str], None] = None,
    num_threads: Optional[int] = None,
) -> _Evaluation:
    """IoU / Dice with ``kinseg eval --json``'s numbers."""

def eval_dirs(pred_dir: _PathLike, gt_dir: _PathLike, threshold: float = 0.3) -> _Evaluation: ...
def summary(values: _ArrayLike) -> _Summary: ...
def wilcoxon(x: _ArrayLike, y: _ArrayLike) -> _WilcoxonResult: ...
def open_dataset(path: _PathLike) -> Dict[str, Any]: ...
def synth(
    out: _PathLike,
    videos: int = 14,
    frames: int = 300,
    seed: int = 0,
    *,
    width: int = 720,
    height: int = 576,
    base_error_mm: float = 1.2,
    base_error_deg: float = 0.4,
    skip_existing: bool = False,
) -> List[_VideoSummary]: ...
