"""eval / eval_dirs against `kinseg eval --json`, and the statistics against numpy and a brute-force Wilcoxon."""

import itertools
import json
import math

import numpy as np
import pytest

import kinseg
from pngutil import write_png


def predictions(seed=4, n=7, h=40, w=50):
    """8-bit probability maps and ground truths of two videos, including an empty pair and a perfect frame."""
    rng = np.random.default_rng(seed)
    gt = np.zeros((n, h, w), np.uint8)
    for k in range(n):
        gt[k, 5 + k : 25 + k, 10 : 20 + 2 * k] = 255
    prob = np.clip(gt.astype(int) * 0.8 + rng.normal(40, 40, gt.shape), 0, 255).astype(np.uint8)
    gt[3] = 0
    prob[3] = 0  # both empty: IoU 1 by convention
    prob[5] = gt[5]  # perfect
    prob[0, 0, :10] = [76, 77, 78, 0, 255, 76, 77, 76, 77, 1]  # around the default threshold (0.3 → 77)
    videos = ["video10"] * 3 + ["video2"] * 4
    frames = ["010", "002", "001", "000", "011", "003", "100"]
    return prob, gt, videos, frames


def write_dirs(root, prob, gt, videos, frames):
    for kind, arr in (("pred", prob), ("gt", gt)):
        for img, v, f in zip(arr, videos, frames):
            (root / kind / v).mkdir(parents=True, exist_ok=True)
            write_png(root / kind / v / f"{f}.png", img)
    return root / "pred", root / "gt"


@pytest.mark.parametrize("threshold", [None, 0.0, 0.5, 1.0])
def test_eval_equals_cli(cli, tmp_path, threshold):
    prob, gt, videos, frames = predictions()
    pred_dir, gt_dir = write_dirs(tmp_path, prob, gt, videos, frames)
    args = [] if threshold is None else ["--threshold", threshold]  # None: both defaults (0.3)
    cli.run("eval", "--pred", pred_dir, "--gt", gt_dir, *args, "--json", tmp_path / "e.json")
    want = json.loads((tmp_path / "e.json").read_text())
    if threshold is None:
        got = kinseg.eval(prob, gt, videos=videos, frames=frames)
        assert got["threshold"] == 0.3
        threshold = 0.3
    else:
        got = kinseg.eval(prob, gt, threshold, videos=videos, frames=frames)
    assert got == want  # every number identical, keys and orders too
    assert list(got["per_video"]) == ["video2", "video10"]  # natural order, as the CLI sorts files
    assert kinseg.eval_dirs(pred_dir, gt_dir, threshold) == want


def test_eval_numbers_by_hand():
    prob, gt, videos, frames = predictions()
    got = kinseg.eval(prob, gt)
    assert got["threshold"] == 0.3 and list(got["per_video"]) == ["video"]
    assert [f["frame"] for f in got["per_frame"]] == ["000", "001", "002", "003", "004", "005", "006"]
    for k, f in enumerate(got["per_frame"]):
        p, g = prob[k] / 255 > 0.3, gt[k] != 0
        tp, fp, fn = int((p & g).sum()), int((p & ~g).sum()), int((~p & g).sum())
        iou = 1.0 if tp + fp + fn == 0 else tp / (tp + fp + fn)
        dice = 1.0 if tp + fp + fn == 0 else 2 * tp / (2 * tp + fp + fn)
        assert (f["iou"], f["dice"]) == (iou, dice)
    ious = np.array([f["iou"] for f in got["per_frame"]])
    s = got["overall"]["iou"]
    assert s == {"n": 7, "mean": np.mean(ious), "std": np.std(ious), "median": np.median(ious),
                 "q1": np.quantile(ious, 0.25), "q3": np.quantile(ious, 0.75),
                 "iqr": np.quantile(ious, 0.75) - np.quantile(ious, 0.25)}


def test_pred_dtypes_agree():
    prob, gt, _, _ = predictions()
    want = kinseg.eval(prob, gt)
    assert kinseg.eval(prob.astype(np.float64) / 255, gt) == want
    p32 = prob.astype(np.float32) / np.float32(255)
    assert kinseg.eval(p32, gt, 0.5) == kinseg.eval(p32.astype(np.float64) > 0.5, gt, 0.5)
    assert kinseg.eval(prob / 255 > 0.3, gt != 0) == {**want}
    assert kinseg.eval(prob[2], gt[2], frames="x")["per_frame"][0]["iou"] == want["per_frame"][2]["iou"]


def test_eval_errors():
    prob, gt, _, _ = predictions()
    with pytest.raises(ValueError, match=r"gt: shape \(7, 40, 49\) differs from pred's \(7, 40, 50\)"):
        kinseg.eval(prob, gt[:, :, :49])
    with pytest.raises(ValueError, match=r"threshold: threshold 1.5 is not a probability in \[0, 1\]"):
        kinseg.eval(prob, gt, 1.5)
    with pytest.raises(TypeError, match="pred: expected dtype uint8 .*bool, float32 or float64.*got a int64 array"):
        kinseg.eval(prob.astype(np.int64), gt)
    with pytest.raises(TypeError, match="gt: expected dtype uint8 or bool"):
        kinseg.eval(prob, gt.astype(np.float32))
    with pytest.raises(ValueError, match=r"pred: value NaN at flat index 0 is not a probability"):
        f = prob / 255.0
        f[0, 0, 0] = np.nan
        kinseg.eval(f, gt)
    with pytest.raises(ValueError, match="videos: 2 names for 7 frames"):
        kinseg.eval(prob, gt, videos=["a", "b"])
    with pytest.raises(ValueError, match="frame \"1\" of video \"video\" appears more than once"):
        kinseg.eval(prob[:2], gt[:2], frames=["1", "1"])
    with pytest.raises(ValueError, match="no frames"):
        kinseg.eval(prob[:0], gt[:0])
    with pytest.raises(FileNotFoundError):
        kinseg.eval_dirs("no_pred", "no_gt")


def test_summary_equals_numpy():
    rng = np.random.default_rng(8)
    for n in (1, 2, 5, 64, 1001):
        x = rng.random(n)
        s = kinseg.summary(x)
        assert s == {"n": n, "mean": np.mean(x), "std": np.std(x), "median": np.median(x),
                     "q1": np.quantile(x, 0.25), "q3": np.quantile(x, 0.75),
                     "iqr": np.quantile(x, 0.75) - np.quantile(x, 0.25)}
    with pytest.raises(ValueError, match="values: summary: no values"):
        kinseg.summary([])
    with pytest.raises(ValueError, match="not finite"):
        kinseg.summary([0.5, float("inf")])
    with pytest.raises(ValueError, match=r"expected a 1-D sequence, got shape \(2, 2\)"):
        kinseg.summary([[1, 2], [3, 4]])


def brute_force_wilcoxon(d):
    """scipy's two-sided exact / permutation p-value, by enumerating every sign assignment."""
    d = np.asarray(d, dtype=float)
    nz = d[d != 0]
    a = np.abs(nz)
    ranks = np.array([np.mean(np.flatnonzero(np.sort(a) == v) + 1) for v in a])
    r_plus = ranks[nz > 0].sum()
    totals = [sum(r for r, s in zip(ranks, signs) if s) for signs in itertools.product([0, 1], repeat=len(nz))]
    at_most = sum(t <= r_plus for t in totals)
    at_least = sum(t >= r_plus for t in totals)
    return min(r_plus, ranks.sum() - r_plus), min(1.0, 2 * min(at_most, at_least) / 2 ** len(nz))


def test_wilcoxon_equals_brute_force_and_the_normal_approximation():
    rng = np.random.default_rng(9)
    x = rng.random(11)
    y = x + rng.normal(0.05, 0.1, 11)
    w = kinseg.wilcoxon(x, y)
    assert w["method"] == "exact" and w["n"] == 11 and w["z"] is None
    assert (w["statistic"], w["p_value"]) == brute_force_wilcoxon(x - y)
    # Ties and a zero: the permutation test.
    d = np.array([0.1, -0.2, 0.2, 0.0, 0.3, -0.1, 0.4, 0.5])
    w = kinseg.wilcoxon(d, np.zeros(8))
    assert w["method"] == "permutation" and w["n_nonzero"] == 7
    assert (w["statistic"], w["p_value"]) == brute_force_wilcoxon(d)
    # n > 50: the normal approximation, p = 2Φ(−|z|) = erfc(|z|/√2).
    x = rng.random(80)
    y = x + rng.normal(0.02, 0.1, 80)
    w = kinseg.wilcoxon(x, y)
    r = np.argsort(np.argsort(np.abs(x - y))) + 1.0
    r_plus = r[(x - y) > 0].sum()
    z = (r_plus - 80 * 81 / 4) / math.sqrt(80 * 81 * 161 / 24)
    assert w["method"] == "asymptotic"
    assert w["z"] == pytest.approx(-abs(z), rel=1e-12)
    assert w["p_value"] == pytest.approx(math.erfc(abs(z) / math.sqrt(2)), rel=1e-10)
    with pytest.raises(ValueError, match="wilcoxon pairs: 2 values vs 3 values"):
        kinseg.wilcoxon([1, 2], [1, 2, 3])
