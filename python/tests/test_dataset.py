"""synth against `kinseg synth`, open_dataset, and kinseg.torch.KinsegDataset (numpy always, torch when
installed)."""

import filecmp
import pickle

import numpy as np
import pytest

import kinseg
from kinseg.torch import IMAGENET_MEAN, IMAGENET_STD, KinsegDataset, have_torch


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth") / "data"
    summaries = kinseg.synth(root, videos=3, frames=4, seed=1)
    assert [s["split"] for s in summaries] == ["train", "val", "test"]
    return root


def test_synth_equals_cli(cli, dataset, tmp_path):
    cli.run("synth", "--out", tmp_path / "cli", "--videos", 3, "--frames", 4, "--seed", 1)
    cmp = filecmp.dircmp(dataset, tmp_path / "cli")

    def same(c):
        assert not (c.left_only or c.right_only or c.diff_files or c.funny_files), (c.left_only, c.right_only, c.diff_files)
        _, mismatch, errors = filecmp.cmpfiles(c.left, c.right, c.common_files, shallow=False)
        assert not (mismatch or errors)
        for sub in c.subdirs.values():
            same(sub)

    same(cmp)


def test_open_dataset(dataset):
    info = kinseg.open_dataset(dataset)
    assert [v["name"] for v in info["videos"]] == ["video01", "video02", "video03"]
    v = info["videos"][0]
    assert v["split"] == "train" and v["frame_size"] == (720, 576) and len(v["frames"]) == 4
    # Synthetic frames have no side artefacts: the manifest says the networks see the whole frame.
    assert v["crop"] is None
    assert v["frames"][0]["name"] == "000" and v["frames"][0]["frame"].endswith("video01/frames/000.png")
    assert v["kinematics"]["layout"] == "joints-by-rows" and v["rig"].endswith("rig.toml")
    with pytest.raises(FileNotFoundError, match="manifest.toml"):
        kinseg.open_dataset(dataset / "video01")


def test_samples_are_the_files_preprocessed(dataset):
    ds = KinsegDataset(dataset, "train", to_tensor=False)
    assert len(ds) == 4
    s = ds[1]
    assert (s["video"], s["name"], s["index"]) == ("video01", "001", 1)
    assert s["frame"].dtype == np.float32 and s["frame"].shape == (3, 256, 320)
    assert s["ground_truth"].shape == (1, 256, 320) and set(np.unique(s["ground_truth"])) <= {0.0, 1.0}
    assert s["sim"].shape == (1, 256, 320)
    rec = ds.videos[0]["frames"][1]
    pre = kinseg.Preprocess(256, 320, crop=None)
    frame = pre.frame(kinseg.read_rgb(rec["frame"]))
    np.testing.assert_array_equal(s["frame"], frame.transpose(2, 0, 1).astype(np.float32) / np.float32(255))
    np.testing.assert_array_equal(s["ground_truth"][0] * 255, pre.mask(kinseg.read_gray(rec["ground_truth"][0])))
    np.testing.assert_array_equal(s["sim"][0] * 255, pre.mask(kinseg.read_gray(rec["simulation"])))
    psm1 = kinseg.read_matrix(ds.videos[0]["kinematics"]["psm1"]).positions
    np.testing.assert_array_equal(s["kinematics"]["PSM1"], psm1[1])
    assert set(s["kinematics"]) == {"PSM1", "PSM2", "ECM"}
    raw = KinsegDataset(dataset, "train", raw=True)[1]
    np.testing.assert_array_equal(raw["frame"], frame)
    assert raw["sim"].dtype == np.uint8
    norm = KinsegDataset(dataset, "train", normalize=True, to_tensor=False)[1]
    np.testing.assert_array_equal(norm["frame"], ((frame.astype(np.float32) / np.float32(255) - IMAGENET_MEAN) / IMAGENET_STD).transpose(2, 0, 1))
    native = KinsegDataset(dataset, ["val", "test"], size=None, sim=None, to_tensor=False)
    assert len(native) == 8 and native[5]["video"] == "video03" and native[0]["frame"].shape == (3, 576, 720)
    assert "sim" not in native[0]
    assert native[-1]["index"] == 7
    with pytest.raises(IndexError):
        native[8]


def test_rendered_sims_equal_the_files_and_perturb(dataset):
    files = KinsegDataset(dataset, None, to_tensor=False)
    rendered = KinsegDataset(dataset, None, sim="render", to_tensor=False)
    for i in range(len(files)):
        np.testing.assert_array_equal(rendered[i]["sim"], files[i]["sim"])
        mask, used = rendered.render_sim(i)
        vi, fi = rendered.items[i]
        np.testing.assert_array_equal(mask, kinseg.read_gray(rendered.videos[vi]["frames"][fi]["simulation"]))
    moved = KinsegDataset(dataset, None, sim="render", base_error_mm=4.0, joint_noise_std=[0.01] * 6 + [0.0], seed=3, to_tensor=False)
    a, b = moved[2], moved[2]
    np.testing.assert_array_equal(a["sim"], b["sim"])  # seeded: the same sample every time
    assert not np.array_equal(a["sim"], files[2]["sim"])
    assert not np.array_equal(a["kinematics_used"]["PSM1"], a["kinematics"]["PSM1"])
    np.testing.assert_array_equal(a["kinematics_used"]["PSM1"][6], a["kinematics"]["PSM1"][6])  # jaw std 0
    moved.set_epoch(1)
    assert not np.array_equal(moved[2]["sim"], a["sim"])
    fresh = KinsegDataset(dataset, None, sim="render", base_error_mm=4.0, to_tensor=False)
    draws = [fresh[2]["sim"] for _ in range(3)]
    assert not (np.array_equal(draws[0], draws[1]) and np.array_equal(draws[1], draws[2]))  # unseeded: fresh
    # Picklable (DataLoader workers with the spawn start method), before and after use.
    again = pickle.loads(pickle.dumps(moved))
    np.testing.assert_array_equal(again[2]["sim"], moved[2]["sim"])


def test_dataset_arguments(dataset):
    with pytest.raises(ValueError, match="sim: 'both'"):
        KinsegDataset(dataset, sim="both")
    with pytest.raises(ValueError, match="pass sim='render'"):
        KinsegDataset(dataset, base_error_mm=2.0)
    with pytest.raises(ValueError, match="split: unknown"):
        KinsegDataset(dataset, "training")
    with pytest.raises(ValueError, match="size"):
        KinsegDataset(dataset, size=(256,))
    with pytest.raises(ValueError, match="joint_noise_std"):
        KinsegDataset(dataset, sim="render", joint_noise_std=-1.0)
    with pytest.raises(FileNotFoundError):
        KinsegDataset(dataset / "missing")


def test_pickled_rig_and_camera_are_exact():
    rig = kinseg.Rig().with_base_offset("PSM1", [1e-3, -2e-3, 0.5e-3])
    cam = kinseg.Camera.from_intrinsics(500.5, 501.25, 160.1, 128.2, 320, 256, distortion=(-0.1, 0.02, 0.001, 0, 0), baseline_m=0.0055)
    assert pickle.loads(pickle.dumps(rig)) == rig
    # Joint-zero offsets (a `kinseg calibrate --dof base+joints` rig) survive pickling.
    text = rig.to_toml().replace('[arms.PSM2]\n', '[arms.PSM2]\njoint_offsets = [0.001, -0.002, 0.0005, 0, 0, 0.003]\n')
    offset = kinseg.Rig.from_toml_str(text)
    assert offset.joint_offsets("PSM2") == (0.001, -0.002, 0.0005, 0.0, 0.0, 0.003)
    assert offset.joint_offsets("PSM1") == (0.0,) * 6
    assert offset != rig
    again = pickle.loads(pickle.dumps(offset))
    assert again == offset
    assert again.joint_offsets("PSM2") == offset.joint_offsets("PSM2")
    assert pickle.loads(pickle.dumps(cam)) == cam
    assert pickle.loads(pickle.dumps(kinseg.Camera())) == kinseg.Camera()


@pytest.mark.skipif(not have_torch(), reason="torch is not installed")
def test_torch_tensors_and_dataloader(dataset):
    import torch
    from torch.utils.data import DataLoader

    ds = KinsegDataset(dataset, "train", sim="render")
    assert isinstance(ds, torch.utils.data.Dataset)
    s = ds[0]
    assert isinstance(s["frame"], torch.Tensor) and s["frame"].dtype == torch.float32
    batch = next(iter(DataLoader(ds, batch_size=2, num_workers=2)))
    assert batch["frame"].shape == (2, 3, 256, 320) and batch["sim"].shape == (2, 1, 256, 320)
    assert batch["kinematics"]["PSM1"].shape == (2, 7) and batch["name"] == ["000", "001"]
    np.testing.assert_array_equal(batch["sim"][1].numpy(), KinsegDataset(dataset, "train", to_tensor=False)[1]["sim"])
