"""groundtruth, smoke and the image helpers against `kinseg groundtruth` / `kinseg smoke` and numpy."""

import numpy as np
import pytest

import kinseg
from conftest import png_paths
from pngutil import write_png


def green_screen(n=5, h=96, w=128, seed=3):
    """A green background, frames with dark tool-like bars and specks, sensor noise."""
    rng = np.random.default_rng(seed)
    bg = np.zeros((h, w, 3), dtype=np.uint8)
    bg[..., 1] = 200
    bg = np.clip(bg.astype(int) + rng.integers(-3, 4, bg.shape), 0, 255).astype(np.uint8)
    frames = np.repeat(bg[None], n, axis=0).copy()
    for k in range(n):
        x0 = 10 + 15 * k
        frames[k, 20:70, x0 : x0 + 12] = (60 + 10 * k, 60, 70)
        frames[k, rng.integers(0, h, 6), rng.integers(0, w, 6)] = (200, 30, 200)  # specks
        frames[k, 40:44, x0 + 4 : x0 + 6] = bg[40:44, x0 + 4 : x0 + 6]  # a pinhole
    noise = rng.integers(-4, 5, frames.shape)
    return bg, np.clip(frames.astype(int) + noise, 0, 255).astype(np.uint8)


def test_threshold_equals_numpy():
    bg, frames = green_screen()
    for tau in (0, 30, 90, 400, 764):
        want = ((np.abs(frames.astype(np.int32) - bg).sum(axis=-1) > tau) * 255).astype(np.uint8)
        np.testing.assert_array_equal(kinseg.groundtruth(bg, frames, tau), want)
    np.testing.assert_array_equal(kinseg.groundtruth(bg, frames[2]), kinseg.groundtruth(bg, frames)[2])


@pytest.mark.parametrize("opts", [{}, {"threshold": 50, "open": 1, "close": 2, "min_area": 30}])
def test_groundtruth_equals_cli(cli, tmp_path, opts):
    bg, frames = green_screen()
    write_png(tmp_path / "bg.png", bg)
    (tmp_path / "green").mkdir()
    for k, f in enumerate(frames):
        write_png(tmp_path / "green" / f"{k:03}.png", f)
    args = [a for key, v in opts.items() for a in (f"--{key.replace('_', '-')}", v)]
    cli.run("groundtruth", "--background", tmp_path / "bg.png", "--frames", tmp_path / "green", "--out", tmp_path / "gt", *args)
    want = np.stack([kinseg.read_image(p) for p in png_paths(tmp_path / "gt")])
    # The CLI's defaults are the binding's: only what the case sets is passed.
    names = {"threshold": "threshold", "open": "open_radius_px", "close": "close_radius_px", "min_area": "min_area_px"}
    kwargs = {names[k]: v for k, v in opts.items()}
    got = kinseg.groundtruth(bg, frames, **kwargs)
    np.testing.assert_array_equal(got, want)
    if opts:
        assert not np.array_equal(got, kinseg.groundtruth(bg, frames, opts["threshold"]))
    out = np.empty_like(got)
    kinseg.groundtruth(bg, frames, **kwargs, out=out, num_threads=1)
    np.testing.assert_array_equal(out, want)


def test_groundtruth_errors():
    bg, frames = green_screen(n=2)
    with pytest.raises(TypeError, match=r"frames: expected dtype uint8 \(shape \(H, W, 3\) or \(N, H, W, 3\)\), got a float32 array"):
        kinseg.groundtruth(bg, frames.astype(np.float32))
    with pytest.raises(TypeError, match="background: expected a numpy array of dtype uint8.*got a list"):
        kinseg.groundtruth(bg.tolist(), frames)
    with pytest.raises(ValueError, match=r"frames: expected shape \(H, W, 3\) or \(N, H, W, 3\), got shape \(2, 96, 128\)"):
        kinseg.groundtruth(bg, frames[..., 0])
    with pytest.raises(ValueError, match="frames are 64×96 \\(W×H\\) but the background is 128×96"):
        kinseg.groundtruth(bg, frames[:, :, :64])
    with pytest.raises(ValueError, match="background: expected one"):
        kinseg.groundtruth(frames, frames)
    with pytest.raises(ValueError, match="threshold = 765"):
        kinseg.groundtruth(bg, frames, 765)
    with pytest.raises(ValueError, match="open radius = 65"):
        kinseg.groundtruth(bg, frames, open_radius_px=65)
    with pytest.raises(OverflowError):
        kinseg.groundtruth(bg, frames, -1)
    # Non-contiguous inputs are read through a contiguous copy.
    wide = np.concatenate([frames, frames], axis=2)[:, :, ::2]
    np.testing.assert_array_equal(kinseg.groundtruth(bg, wide), kinseg.groundtruth(bg, np.ascontiguousarray(wide)))


def test_smoke_equals_cli(cli, tmp_path):
    rng = np.random.default_rng(5)
    frames = rng.integers(0, 256, (4, 72, 90, 3), dtype=np.uint8)
    names = [f"{k:03}.png" for k in range(4)]
    (tmp_path / "in").mkdir()
    for n, f in zip(names, frames):
        write_png(tmp_path / "in" / n, f)
    for seed, alpha in [(None, None), (7, 0.8)]:
        out = tmp_path / f"out{seed}"
        # Without --seed / --alpha: the CLI's defaults are the binding's.
        args = [] if seed is None else ["--seed", seed, "--alpha", alpha]
        cli.run("smoke", "--in", tmp_path / "in", "--out", out, *args)
        want = np.stack([kinseg.read_image(p) for p in png_paths(out)])
        got = kinseg.smoke(frames, names=names) if seed is None else kinseg.smoke(frames, seed, alpha, names=names)
        seed, alpha = (0, 0.5) if seed is None else (seed, alpha)
        assert got.dtype == np.uint8 and got.shape == frames.shape
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(kinseg.smoke(frames[1], seed, alpha, names=names[1]), want[1])


def test_smoke_is_the_blend_of_the_fbm_field():
    rng = np.random.default_rng(6)
    frames = rng.integers(0, 256, (3, 40, 56, 3), dtype=np.uint8)
    got = kinseg.smoke(frames, 11, 0.6)
    for k in range(3):
        s = kinseg.fbm_noise(40, 56, kinseg.frame_seed(11, str(k)))
        assert s.dtype == np.float32 and s.shape == (40, 56) and s.min() == 0 and s.max() == 1
        a = np.float32(0.6) * s[..., None]
        v = frames[k].astype(np.float32) / np.float32(255)
        want = np.clip(v * (np.float32(1) - a) + a, 0, 1) * np.float32(255)
        # Rust rounds halves away from zero, numpy to even: at most one level apart, on halves only.
        assert np.abs(got[k].astype(int) - np.round(want).astype(int)).max() <= 1
        np.testing.assert_array_equal(got[k], np.floor(want + np.float32(0.5)).astype(np.uint8))
    np.testing.assert_array_equal(kinseg.smoke(frames, 11, 0.0), frames)
    assert not np.array_equal(kinseg.smoke(frames, 11), kinseg.smoke(frames, 12))
    np.testing.assert_array_equal(kinseg.smoke(frames, 11), kinseg.smoke(frames, 11, num_threads=1))
    assert kinseg.frame_seed(0, "000.png") == kinseg.frame_seed(0, "000.png") != kinseg.frame_seed(1, "000.png")


def test_smoke_errors():
    frames = np.zeros((2, 8, 8, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match=r"alpha: 1.5: expected a smoke intensity in \[0, 1\]"):
        kinseg.smoke(frames, 0, 1.5)
    with pytest.raises(ValueError, match="names: 1 names for 2 frames"):
        kinseg.smoke(frames, 0, names=["a.png"])
    with pytest.raises(TypeError, match="names: expected a list of 2 frame names"):
        kinseg.smoke(frames, 0, names=[1, 2])
    with pytest.raises(OverflowError):
        kinseg.smoke(frames, -1)
    with pytest.raises(ValueError, match="have no pixels"):
        kinseg.smoke(np.zeros((2, 0, 8, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="height, width"):
        kinseg.fbm_noise(0, 10, 1)


def test_png_and_preprocess_helpers(tmp_path):
    rng = np.random.default_rng(2)
    rgb = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    gray = rng.integers(0, 256, (30, 40), dtype=np.uint8)
    kinseg.write_png(tmp_path / "rgb.png", rgb)
    kinseg.write_png(tmp_path / "gray.png", gray)
    write_png(tmp_path / "ours.png", rgb)
    np.testing.assert_array_equal(kinseg.read_rgb(tmp_path / "rgb.png"), rgb)
    np.testing.assert_array_equal(kinseg.read_rgb(tmp_path / "ours.png"), rgb)
    np.testing.assert_array_equal(kinseg.read_gray(tmp_path / "gray.png"), gray)
    np.testing.assert_array_equal(kinseg.read_image(tmp_path / "gray.png"), gray)
    # Ground truth: the union of label images, 0/255.
    a, b = np.zeros((30, 40), np.uint8), np.zeros((30, 40), np.uint8)
    a[2:5, 3:9], b[10:12, 1:4] = 10, 30
    write_png(tmp_path / "a.png", a)
    write_png(tmp_path / "b.png", b)
    np.testing.assert_array_equal(kinseg.load_ground_truth([tmp_path / "a.png", tmp_path / "b.png"]), ((a | b) > 0) * 255)
    with pytest.raises(ValueError, match="not a readable PNG"):
        (tmp_path / "bad.png").write_bytes(b"not a png")
        kinseg.read_rgb(tmp_path / "bad.png")
    with pytest.raises(ValueError, match=r"image: expected shape \(H, W\) or \(H, W, 3\), got shape \(30, 40, 4\)"):
        kinseg.write_png(tmp_path / "x.png", np.zeros((30, 40, 4), np.uint8))
    # Masks resize with nearest neighbour on pixel centres: out (ox, oy) ← in (cx + ⌊(2·ox + 1)·cw / 2W⌋, …).
    pre = kinseg.Preprocess()
    assert (pre.height, pre.width, pre.crop) == (256, 320, (36, 29, 648, 518))
    mask = rng.integers(0, 256, (576, 720), dtype=np.uint8)
    sx = 36 + ((2 * np.arange(320) + 1) * 648) // 640
    sy = 29 + ((2 * np.arange(256) + 1) * 518) // 512
    np.testing.assert_array_equal(pre.mask(mask), mask[sy][:, sx])
    frames = rng.integers(0, 256, (2, 576, 720, 3), dtype=np.uint8)
    small = pre.frame(frames)
    assert small.shape == (2, 256, 320, 3)
    np.testing.assert_array_equal(small[1], pre.frame(frames[1]))
    assert kinseg.Preprocess.for_frame_size(720, 576) == pre
    assert kinseg.Preprocess.for_frame_size(1920, 1080).crop == (320, 28, 1280, 1024)
    assert kinseg.Preprocess.for_frame_size(100, 80, height=80, width=100).crop is None
    same = kinseg.Preprocess(80, 100, crop=None)
    assert same.crop is None and kinseg.Preprocess(crop="endovis").crop == (320, 28, 1280, 1024)
    np.testing.assert_array_equal(same.frame(frames[0, :80, :100]), frames[0, :80, :100])
    with pytest.raises(ValueError, match="crop: unknown crop"):
        kinseg.Preprocess(crop="square")
    with pytest.raises(TypeError, match=r"crop: expected \(x, y, width, height\)"):
        kinseg.Preprocess(crop=(1, 2))
    import pickle

    for p in (pre, same, kinseg.Preprocess(64, 64, crop=(1, 2, 30, 40))):
        assert pickle.loads(pickle.dumps(p)) == p
    with pytest.raises(ValueError, match="frames: crop 648×518 at \\(36, 29\\) does not fit a 100×80 image"):
        pre.frame(frames[0, :80, :100])
