"""kinseg: dVRK surgical-tool segmentation tools from kinseg's Rust core.

The functions equal their ``kinseg`` CLI counterparts on the same inputs:

- ``fk(arm, q)``: ``kinseg fk``, tip poses ``(4, 4)`` or ``(N, 4, 4)`` float64;
- ``render_masks(psm1_q, psm2_q, rig, camera)``: ``kinseg render``, ``(N, H, W)`` uint8 masks (or part labels);
  ``render_depth``: ``kinseg render --depth``, in metres;
- ``groundtruth(background, frames, threshold)``: ``kinseg groundtruth``, 0/255 masks;
- ``smoke(frames, seed, alpha)``: ``kinseg smoke``, seeded fBm smoke;
- ``eval(pred, gt)`` and ``eval_dirs(pred_dir, gt_dir)``: ``kinseg eval --json``, as a dict;
- ``synth(out, videos, frames, seed)``: ``kinseg synth``;
- ``read_matrix``, ``read_csv``, ``read_trajectory``, ``read_bag``: the readers behind ``--file`` and
  ``--psm1``, returning ``Trajectory`` objects (positions and joint names);

plus ``Rig``, ``Camera``, ``Preprocess`` (the Rust crop + resize), ``summary`` and ``wilcoxon`` (numpy / scipy
exact), PNG helpers and ``kinseg.torch`` (a PyTorch ``Dataset``; torch is optional).

Arrays: numpy in, numpy out. Images are ``uint8`` ``(H, W, 3)`` RGB or ``(H, W)`` masks, with an optional
leading batch axis; C-contiguous inputs are read in place and results are not copied. Long calls run in
parallel with the GIL released (``num_threads=`` limits them; ``None`` = one thread per core).

Errors: ``TypeError`` for a wrong type or dtype, ``ValueError`` for a wrong shape or value, ``OSError`` (e.g.
``FileNotFoundError``) for files; messages name the argument and what was expected.

Units: metres and radians; poses are 4×4 homogeneous matrices (rows first). Rendering uses the OpenCV camera
frame (x right, y down, z forward); the dVRK camera frame (X left, Y up) is flipped in one place
(``Rig.base_in_camera(..., opencv=True)``).
"""

from ._kinseg import (
    Camera,
    Preprocess,
    Rig,
    Trajectory,
    __version__,
    eval,
    eval_dirs,
    fbm_noise,
    fk,
    frame_seed,
    groundtruth,
    load_ground_truth,
    open_dataset,
    read_bag,
    read_csv,
    read_gray,
    read_image,
    read_matrix,
    read_rgb,
    read_trajectory,
    render_depth,
    render_masks,
    smoke,
    summary,
    synth,
    wilcoxon,
    write_png,
)

__all__ = [
    "Camera",
    "Preprocess",
    "Rig",
    "Trajectory",
    "__version__",
    "eval",
    "eval_dirs",
    "fbm_noise",
    "fk",
    "frame_seed",
    "groundtruth",
    "load_ground_truth",
    "open_dataset",
    "read_bag",
    "read_csv",
    "read_gray",
    "read_image",
    "read_matrix",
    "read_rgb",
    "read_trajectory",
    "render_depth",
    "render_masks",
    "smoke",
    "summary",
    "synth",
    "wilcoxon",
    "write_png",
]
