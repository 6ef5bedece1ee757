"""A PyTorch ``Dataset`` over a kinseg dataset folder (``kinseg synth``'s, or any folder with a
``manifest.toml``; see ``crates/data/src/manifest.rs``). torch is optional: without it (or with
``to_tensor=False``) samples hold numpy arrays, and the class is a plain sequence.

Every sample is read and preprocessed exactly as the Rust training does (``kinseg train``): the frame is cropped
and resized with Catmull–Rom, the masks with nearest neighbour, inside the video's crop as the Rust side uses it
(the manifest's ``crop`` rule: none for synthetic frames). The simulated mask comes from the video's ``simulation/`` PNGs
(``sim="file"``) or is rendered per sample from the video's recorded kinematics, rig and camera
(``sim="render"``), optionally from perturbed kinematics: every PSM base moved by ``base_error_mm`` in a random
direction and Gaussian noise of ``joint_noise_std`` added to the joint values, fresh for every sample (or
reproducible with ``seed``). Unperturbed, the rendered mask equals the ``simulation/`` file byte for byte.

Example::

    import torch
    from torch.utils.data import DataLoader
    from kinseg.torch import KinsegDataset

    train = KinsegDataset("data", "train", sim="render", base_error_mm=5.0)
    for batch in DataLoader(train, batch_size=8, shuffle=True, num_workers=2):
        x = torch.cat([batch["frame"], batch["sim"]], dim=1)     # (8, 4, 256, 320) float32
        y = batch["ground_truth"]                               # (8, 1, 256, 320) float32 in {0, 1}
"""

from __future__ import annotations

import importlib
import math
from typing import TYPE_CHECKING, Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from ._kinseg import (
    Camera,
    Preprocess,
    Rig,
    load_ground_truth,
    open_dataset,
    read_gray,
    read_rgb,
    read_trajectory,
    render_masks,
)

_torch: Any
try:  # torch is optional: imported by name, so that type checkers need neither torch nor its stubs
    _torch = importlib.import_module("torch")
except ImportError:  # pragma: no cover - exercised where torch is absent
    _torch = None

if TYPE_CHECKING:
    _Base = object
else:
    _Base = object if _torch is None else importlib.import_module("torch.utils.data").Dataset

__all__ = ["IMAGENET_MEAN", "IMAGENET_STD", "KinsegDataset", "have_torch"]

#: ImageNet normalisation of the networks' input (``crates/model/src/layers.rs``), float32.
IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)

_SPLITS = ("train", "val", "test")
_PSM_ARMS = (("psm1", "PSM1"), ("psm2", "PSM2"))


def have_torch() -> bool:
    """Whether torch can be imported."""
    return _torch is not None


class _Video:
    """What a video's samples share, loaded once per process (workers load their own)."""

    def __init__(self, entry: Dict[str, Any], size: Optional[Tuple[int, int]], need_kinematics: bool):
        self.entry = entry
        width, height = entry["frame_size"]
        # The video's own crop (the manifest's rule: none for synthetic frames, the dVRK SD crop for 720×576
        # recordings), as the Rust side uses it.
        crop = entry["crop"]
        self.preprocess = (
            None if size is None else Preprocess(height=size[0], width=size[1], crop=None if crop is None else tuple(crop))
        )
        self.kinematics: Dict[str, np.ndarray] = {}
        self.ecm: Optional[np.ndarray] = None
        kin = entry["kinematics"]
        if kin is not None:
            layout = kin["layout"]
            for key, arm in _PSM_ARMS + (("psm3", "PSM3"),):
                if kin[key] is not None:
                    self.kinematics[arm] = np.asarray(read_trajectory(kin[key], "psm", layout))
            if kin["ecm"] is not None:
                self.ecm = np.asarray(read_trajectory(kin["ecm"], "ecm", layout))
        if need_kinematics:
            if not any(arm in self.kinematics for _, arm in _PSM_ARMS):
                raise ValueError(f"video {entry['name']}: sim='render' needs PSM1/PSM2 kinematics (none in the manifest)")
            if "PSM3" in self.kinematics:
                raise ValueError(f"video {entry['name']}: sim='render' renders PSM1 and PSM2 only, the video has PSM3")
            steps = {arm: len(q) for arm, q in self.kinematics.items()}
            if self.ecm is not None:
                steps["ECM"] = len(self.ecm)
            bad = {arm: n for arm, n in steps.items() if n != len(entry["frames"])}
            if bad:
                raise ValueError(
                    f"video {entry['name']}: {len(entry['frames'])} frames but the kinematics have "
                    + ", ".join(f"{arm} {n} steps" for arm, n in bad.items())
                )
        self.rig = Rig(entry["rig"]) if entry["rig"] is not None else Rig()
        self.camera = Camera(entry["camera"]) if entry["camera"] is not None else Camera()
        if need_kinematics and (self.camera.width, self.camera.height) != (width, height):
            raise ValueError(
                f"video {entry['name']}: camera {self.camera.width}×{self.camera.height} but frames {width}×{height}"
            )


class KinsegDataset(_Base):
    """Frames, ground truth, simulated masks and kinematics of a kinseg dataset, one sample per frame.

    Args:
        root: the dataset folder (with ``manifest.toml``) or the manifest file.
        split: ``"train"``, ``"val"``, ``"test"``, a list of them, or ``None`` for every video.
        size: output ``(height, width)`` (default ``(256, 320)``, the networks' input); ``None`` keeps the native
            size (no crop, no resize).
        sim: ``"file"`` (the video's simulated masks), ``"render"`` (rendered from the kinematics per sample) or
            ``None`` (no simulated mask).
        base_error_mm: with ``sim="render"``, move every PSM base by this many millimetres in a random direction
            (a hand-eye error), drawn per sample.
        joint_noise_std: with ``sim="render"``, standard deviations (rad, rad, m, rad, rad, rad, jaw rad) of
            Gaussian noise added to the recorded joint values per sample: 7 values, or one for all.
        seed: ``None``: fresh perturbations every time; an int: perturbations drawn from
            ``numpy.random.default_rng([seed, epoch, index])``, so a sample is the same in every run (and changes
            with ``set_epoch``).
        normalize: apply ImageNet mean / std to the frame (as the Rust networks do).
        raw: return ``uint8`` arrays as read (frame ``(H, W, 3)``, masks ``(H, W)`` 0/255), always numpy.
        to_tensor: ``None``: torch tensors when torch is installed, numpy otherwise; ``True``: tensors (needs
            torch); ``False``: numpy.
        transform: called on every sample dict, its result returned.

    A sample is a dict: ``"frame"`` (float32 ``(3, H, W)`` in [0, 1], or normalised), ``"ground_truth"`` and
    ``"sim"`` (float32 ``(1, H, W)`` in {0, 1}; ``"sim"`` only with ``sim`` set), ``"kinematics"`` (the recorded
    joint values of this frame's time step by arm, float64, ``{"PSM1": (7,), ...}``; the perturbed ones that
    rendered ``"sim"`` under ``"kinematics_used"``), ``"video"``, ``"name"`` (the frame's stem) and ``"index"``.
    """

    def __init__(
        self,
        root: Any,
        split: Union[str, Sequence[str], None] = "train",
        *,
        size: Optional[Tuple[int, int]] = (256, 320),
        sim: Optional[str] = "file",
        base_error_mm: float = 0.0,
        joint_noise_std: Union[float, Sequence[float], None] = None,
        seed: Optional[int] = None,
        normalize: bool = False,
        raw: bool = False,
        to_tensor: Optional[bool] = None,
        transform: Optional[Callable[[Dict[str, Any]], Any]] = None,
    ) -> None:
        if sim not in ("file", "render", None):
            raise ValueError(f"sim: {sim!r}: expected 'file', 'render' or None")
        if size is not None:
            if len(size) != 2 or not all(isinstance(s, (int, np.integer)) and s > 0 for s in size):
                raise ValueError(f"size: {size!r}: expected (height, width) in pixels, or None")
            size = (int(size[0]), int(size[1]))
        if not (isinstance(base_error_mm, (int, float)) and math.isfinite(base_error_mm) and base_error_mm >= 0):
            raise ValueError(f"base_error_mm: {base_error_mm!r}: expected a non-negative number of millimetres")
        std: Optional[np.ndarray] = None
        if joint_noise_std is not None:
            try:
                std = np.broadcast_to(np.asarray(joint_noise_std, dtype=np.float64), (7,)).copy()
            except ValueError as e:
                raise ValueError(f"joint_noise_std: {joint_noise_std!r}: expected one value or 7 ({e})") from None
            if not (np.all(np.isfinite(std)) and np.all(std >= 0)):
                raise ValueError(f"joint_noise_std: {joint_noise_std!r}: expected non-negative numbers")
        if sim != "render" and (base_error_mm or std is not None):
            raise ValueError("base_error_mm, joint_noise_std: perturb rendered masks only: pass sim='render'")
        if to_tensor is None:
            to_tensor = _torch is not None and not raw
        if to_tensor and _torch is None:
            raise ImportError("to_tensor=True needs torch (pip install torch), or pass to_tensor=False")
        if to_tensor and raw:
            raise ValueError("raw=True returns numpy uint8 arrays: leave to_tensor unset or False")
        if split is None:
            splits = set(_SPLITS)
        elif isinstance(split, str):
            splits = {split}
        else:
            splits = set(split)
        unknown = splits - set(_SPLITS)
        if unknown:
            raise ValueError(f"split: unknown {sorted(unknown)}; expected 'train', 'val', 'test' or None")

        self.root = str(root)
        self.info = open_dataset(root)
        self.videos: List[Dict[str, Any]] = [v for v in self.info["videos"] if v["split"] in splits]
        self.items: List[Tuple[int, int]] = [
            (vi, fi) for vi, v in enumerate(self.videos) for fi in range(len(v["frames"]))
        ]
        self.size = size
        self.sim = sim
        self.base_error_mm = float(base_error_mm)
        self.joint_noise_std = std
        self.seed = seed
        self.normalize = normalize
        self.raw = raw
        self.to_tensor = bool(to_tensor)
        self.transform = transform
        self.epoch = 0
        self._cache: Dict[int, _Video] = {}

    def __len__(self) -> int:
        return len(self.items)

    def set_epoch(self, epoch: int) -> None:
        """Changes the seeded perturbations (with ``seed`` set) from one epoch to the next."""
        self.epoch = int(epoch)

    def _video(self, vi: int) -> _Video:
        video = self._cache.get(vi)
        if video is None:
            video = _Video(self.videos[vi], self.size, self.sim == "render")
            self._cache[vi] = video
        return video

    def _rng(self, index: int) -> np.random.Generator:
        if self.seed is None:
            return np.random.default_rng()
        return np.random.default_rng([int(self.seed), self.epoch, index])

    def render_sim(self, index: int) -> Tuple[np.ndarray, Dict[str, np.ndarray]]:
        """The simulated mask of sample ``index`` rendered from its (perturbed) kinematics at the frame's native
        size, uint8 0/255 ``(H, W)``, and the joint values that rendered it."""
        vi, fi = self.items[index]
        video = self._video(vi)
        rng = self._rng(index)
        qs = {arm: video.kinematics[arm][fi].copy() for _, arm in _PSM_ARMS if arm in video.kinematics}
        if self.joint_noise_std is not None:
            for arm, q in qs.items():
                q += rng.normal(0.0, 1.0, size=q.shape) * self.joint_noise_std[: q.shape[0]]
        rig = video.rig
        if self.base_error_mm > 0:
            for arm in qs:
                d = rng.normal(size=3)
                d /= np.linalg.norm(d)
                rig = rig.with_base_offset(arm, d * (self.base_error_mm * 1e-3))
        ecm_q = None if video.ecm is None else video.ecm[fi]
        mask = render_masks(
            qs.get("PSM1"),
            qs.get("PSM2"),
            rig,
            video.camera,
            ecm_q=ecm_q,
            allow_out_of_limits=True,
            num_threads=1,
        )
        return mask, qs

    def __getitem__(self, index: int) -> Any:
        if not isinstance(index, (int, np.integer)):
            raise TypeError(f"index: expected an int, got {type(index).__name__}")
        index = int(index)
        if index < 0:
            index += len(self)
        if not 0 <= index < len(self):
            raise IndexError(f"index {index} out of range for {len(self)} samples")
        vi, fi = self.items[index]
        video = self._video(vi)
        record = video.entry["frames"][fi]
        frame = read_rgb(record["frame"])
        gt = load_ground_truth(record["ground_truth"])
        sim = None
        used = None
        if self.sim == "file":
            if record["simulation"] is None:
                raise ValueError(f"video {video.entry['name']}, frame {record['name']}: no simulated mask in the manifest")
            sim = read_gray(record["simulation"])
        elif self.sim == "render":
            sim, used = self.render_sim(index)
        pre = video.preprocess
        if pre is not None:
            frame = pre.frame(frame, num_threads=1)
            gt = pre.mask(gt, num_threads=1)
            if sim is not None:
                sim = pre.mask(sim, num_threads=1)
        kinematics = {arm: q[fi].copy() for arm, q in video.kinematics.items()}
        if video.ecm is not None:
            kinematics["ECM"] = video.ecm[fi].copy()
        sample: Dict[str, Any] = {
            "video": video.entry["name"],
            "name": record["name"],
            "index": index,
            "kinematics": kinematics,
        }
        if self.raw:
            sample["frame"], sample["ground_truth"] = frame, gt
            if sim is not None:
                sample["sim"] = sim
        else:
            x = frame.astype(np.float32) / np.float32(255.0)
            if self.normalize:
                x = (x - IMAGENET_MEAN) / IMAGENET_STD
            sample["frame"] = np.ascontiguousarray(x.transpose(2, 0, 1))
            sample["ground_truth"] = (gt.astype(np.float32) / np.float32(255.0))[None]
            if sim is not None:
                sample["sim"] = (sim.astype(np.float32) / np.float32(255.0))[None]
        if used is not None:
            sample["kinematics_used"] = used
        if self.to_tensor:
            sample = _to_tensors(sample)
        if self.transform is not None:
            return self.transform(sample)
        return sample

    def __repr__(self) -> str:
        return (
            f"KinsegDataset({self.root!r}, videos={[v['name'] for v in self.videos]}, samples={len(self)}, "
            f"size={self.size}, sim={self.sim!r})"
        )


def _to_tensors(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return _torch.from_numpy(value)
    if isinstance(value, dict):
        return {k: _to_tensors(v) for k, v in value.items()}
    return value
