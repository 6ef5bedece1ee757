"""render_masks / render_depth against `kinseg render` (byte-identical masks, part labels and depth)."""

import numpy as np
import pytest

import kinseg
from conftest import EXAMPLES, png_paths

RIG_TOML = """
scope = "straight"
ecm_q = [0.0, 0.0, 0.0, 0.0]
[arms.PSM1]
frame = "camera"
rotation = [[0.6000, 0.7690, -0.2205], [0.7004, -0.3717, 0.6094], [0.3867, -0.5201, -0.7616]]
translation_m = [-0.0857, -0.0040, 0.0449]
[arms.PSM2]
frame = "world"
rotation = [[0.8406, -0.3689, 0.3965], [-0.5386, -0.6467, 0.5401], [0.0572, -0.6676, -0.7423]]
translation_m = [0.1266, 0.0201, 0.0476]
"""


def cli_masks(cli, out, *args, sub=None):
    cli.run("render", "--psm1", EXAMPLES / "psm1.txt", "--psm2", EXAMPLES / "psm2.txt", "--out", out, *args)
    folder = out if sub is None else out / sub
    return np.stack([kinseg.read_image(p) for p in png_paths(folder)])


def test_masks_equal_cli_byte_for_byte(cli, tmp_path, example_q):
    psm1, psm2, _ = example_q
    want = cli_masks(cli, tmp_path / "cli")
    got = kinseg.render_masks(psm1, psm2)
    assert got.dtype == np.uint8 and got.shape == (60, 576, 720)
    assert set(np.unique(got)) == {0, 255}
    np.testing.assert_array_equal(got, want)
    # One step alone is that step of the batch.
    np.testing.assert_array_equal(kinseg.render_masks(psm1[31], psm2[31]), got[31])
    # Trajectories straight from the readers; one arm alone.
    t1 = kinseg.read_matrix(EXAMPLES / "psm1.txt")
    np.testing.assert_array_equal(kinseg.render_masks(t1.positions, psm2), got)
    np.testing.assert_array_equal(kinseg.render_masks(t1, kinseg.read_matrix(EXAMPLES / "psm2.txt")), got)
    only1 = kinseg.render_masks(psm1)
    assert (only1 <= got).all() and only1.any()


def test_rig_camera_ecm_parts_depth_supersampling_equal_cli(cli, tmp_path, example_q):
    psm1, psm2, ecm = example_q
    rig_file = tmp_path / "rig.toml"
    rig_file.write_text(RIG_TOML)
    cam = kinseg.Camera().resized(320, 256)
    cam_file = tmp_path / "camera.toml"
    cam_file.write_text(cam.to_toml())
    rig, camera = kinseg.Rig(rig_file), kinseg.Camera(cam_file)
    assert camera == cam
    ecm_q = ecm.copy()
    ecm_q[:, 0] = np.linspace(-0.05, 0.05, 60)  # move the camera: PSM1 is fixed in it, PSM2 is not
    ecm_file = tmp_path / "ecm.txt"
    np.savetxt(ecm_file, ecm_q.T)
    out = tmp_path / "cli"
    masks = cli_masks(cli, out, "--rig", rig_file, "--camera", cam_file, "--ecm", ecm_file, "--parts", "--depth")
    got = kinseg.render_masks(psm1, psm2, rig, camera, ecm_q=ecm_q)
    assert got.shape == (60, 256, 320)
    np.testing.assert_array_equal(got, masks)
    labels = np.stack([kinseg.read_image(p) for p in png_paths(out / "parts")])
    got_labels = kinseg.render_masks(psm1, psm2, rig, camera, labels=True, ecm_q=ecm_q)
    assert set(np.unique(got_labels)) <= {0, 10, 20, 30}
    np.testing.assert_array_equal(got_labels, labels)
    np.testing.assert_array_equal(got_labels > 0, got > 0)
    depth16 = np.stack([kinseg.read_image(p) for p in png_paths(out / "depth")])
    assert depth16.dtype == np.uint16
    depth = kinseg.render_depth(psm1, psm2, rig, camera, ecm_q=ecm_q)
    assert depth.dtype == np.float32
    # The CLI's 16-bit PNG: round(depth · 1e4) in f64, clamped (see src/cmd/render.rs).
    np.testing.assert_array_equal(np.clip(np.round(depth.astype(np.float64) * 1e4), 0, 65535).astype(np.uint16), depth16)
    assert ((depth > 0) == (got > 0)).all()
    # Supersampling and the right view of a stereo pair.
    stereo = kinseg.Camera.from_intrinsics(cam.fx, cam.fy, cam.cx, cam.cy, 320, 256, baseline_m=0.005)
    stereo_file = tmp_path / "stereo.toml"
    stereo_file.write_text(stereo.to_toml())
    want = cli_masks(cli, tmp_path / "ss", "--camera", stereo_file, "--supersample", "3", "--view", "right")
    np.testing.assert_array_equal(kinseg.render_masks(psm1, psm2, camera=stereo, supersample=3, view="right"), want)


def test_out_threads_and_determinism(example_q):
    psm1, psm2, _ = example_q
    cam = kinseg.Camera().resized(160, 128)
    want = kinseg.render_masks(psm1, psm2, camera=cam)
    out = np.full((60, 128, 160), 7, dtype=np.uint8)
    assert kinseg.render_masks(psm1, psm2, camera=cam, out=out) is out
    np.testing.assert_array_equal(out, want)
    for n in (1, 2, 3):
        np.testing.assert_array_equal(kinseg.render_masks(psm1, psm2, camera=cam, num_threads=n), want)
    depth = np.zeros((60, 128, 160), dtype=np.float32)
    kinseg.render_depth(psm1, psm2, camera=cam, out=depth)
    assert ((depth > 0) == (want > 0)).all()
    assert kinseg.render_masks(np.zeros((0, 7)), camera=cam).shape == (0, 128, 160)


def test_render_errors(tmp_path, example_q):
    psm1, psm2, _ = example_q
    cam = kinseg.Camera().resized(64, 48)
    with pytest.raises(ValueError, match="nothing to render"):
        kinseg.render_masks()
    with pytest.raises(ValueError, match=r"psm1_q: expected PSM joint values of shape \(6,\) or \(7,\) or \(N, 6\) or \(N, 7\), got shape \(60, 4\)"):
        kinseg.render_masks(psm1[:, :4], camera=cam)
    with pytest.raises(ValueError, match="psm1_q has 60 time steps, psm2_q has 59 time steps"):
        kinseg.render_masks(psm1, psm2[:59], camera=cam)
    with pytest.raises(ValueError, match="psm1_q has one joint vector, psm2_q has 60 time steps"):
        kinseg.render_masks(psm1[0], psm2, camera=cam)
    bad = psm1.copy()
    bad[3, 2] = np.inf
    with pytest.raises(ValueError, match=r"psm1_q\[3, 2\]: joint 3 \(outer_insertion\) is inf"):
        kinseg.render_masks(bad, camera=cam)
    bad[3, 2] = 0.5
    with pytest.raises(ValueError, match=r"psm1_q\[3, 2\]"):
        kinseg.render_masks(bad, camera=cam)
    assert kinseg.render_masks(bad, camera=cam, allow_out_of_limits=True).shape == (60, 48, 64)
    with pytest.raises(ValueError, match=r"ecm_q: 3 time steps for 60 PSM time steps"):
        kinseg.render_masks(psm1, camera=cam, ecm_q=np.zeros((3, 4)))
    one_arm = kinseg.Rig.from_toml_str(RIG_TOML.split("[arms.PSM2]")[0])
    with pytest.raises(ValueError, match=r"rig: .*has no arm \"PSM2\" \(it has PSM1\)"):
        kinseg.render_masks(psm1, psm2, one_arm, cam)
    with pytest.raises(TypeError):
        kinseg.render_masks(psm1, rig="rig.toml")
    with pytest.raises(ValueError, match="supersample"):
        kinseg.render_masks(psm1, camera=cam, supersample=9)
    with pytest.raises(ValueError, match="z_near_m"):
        kinseg.render_masks(psm1, camera=cam, z_near_m=-1.0)
    with pytest.raises(ValueError, match="view: .*left or right"):
        kinseg.render_masks(psm1, camera=cam, view="middle")
    with pytest.raises(ValueError, match="baseline"):
        kinseg.render_masks(psm1, camera=cam, view="right")
    with pytest.raises(TypeError, match=r"out: expected dtype uint8 \(shape \(60, 48, 64\)\), got a float32 array of shape \(60, 48, 64\)"):
        kinseg.render_masks(psm1, camera=cam, out=np.zeros((60, 48, 64), dtype=np.float32))
    with pytest.raises(ValueError, match=r"out: expected shape \(60, 48, 64\)"):
        kinseg.render_masks(psm1, camera=cam, out=np.zeros((60, 64, 48), dtype=np.uint8))
    with pytest.raises(ValueError, match="C-contiguous"):
        kinseg.render_masks(psm1, camera=cam, out=np.zeros((60, 48, 128), dtype=np.uint8)[:, :, ::2])
    with pytest.raises(ValueError, match="num_threads"):
        kinseg.render_masks(psm1, camera=cam, num_threads=0)
    with pytest.raises(FileNotFoundError, match="tool.toml"):
        kinseg.render_masks(psm1, camera=cam, tool=tmp_path / "tool.toml")


def test_rig_and_camera_objects(tmp_path):
    rig = kinseg.Rig()
    assert rig.arms == ["PSM1", "PSM2"] and rig.scope == "straight" and rig.ecm_q == (0, 0, 0, 0)
    assert rig.mount_frame("PSM1") == "world"
    # SPEC §2: PSM1's base in the dVRK camera frame with the simulated set-up joints.
    b = rig.base_in_camera("PSM1", opencv=False)
    np.testing.assert_allclose(b[:3, 3], [-0.0877, -0.0060, 0.0429], atol=1e-12)
    np.testing.assert_allclose(b[:3, :3], [[0.6000, 0.7690, -0.2205], [0.7004, -0.3717, 0.6094], [0.3867, -0.5201, -0.7616]], atol=1e-4)
    # The OpenCV frame is the dVRK camera frame turned half about z: p_cv = (−x, −y, z).
    np.testing.assert_allclose(rig.base_in_camera("PSM1"), np.diag([-1.0, -1, 1, 1]) @ b, atol=1e-15)
    moved = rig.with_base_offset("PSM2", [0.001, 0.0, 0.0])
    assert moved != rig and rig == kinseg.Rig()
    d = moved.base_in_camera("PSM2", opencv=False) - rig.base_in_camera("PSM2", opencv=False)
    assert abs(np.linalg.norm(d[:3, 3]) - 0.001) < 1e-12 and np.abs(d[:3, :3]).max() == 0
    with pytest.raises(ValueError, match=r"arm: the rig has no arm \"PSM3\" \(it has PSM1, PSM2\)"):
        rig.with_base_offset("PSM3", [0, 0, 0])
    again = kinseg.Rig.from_toml_str(rig.to_toml())
    np.testing.assert_allclose(again.base_in_camera("PSM1"), rig.base_in_camera("PSM1"), atol=1e-12)
    p = tmp_path / "rig.toml"
    p.write_text("scope = 'up'\n[arms.PSM1]\nframe = 'camera'\nrotation = [[1, 0, 0], [0, 1, 0], [0, 0, 2]]\ntranslation_m = [0, 0, 0]\n")
    with pytest.raises(ValueError, match=r"rig.toml: arms.PSM1: rotation is not a rotation matrix"):
        kinseg.Rig(p)
    p.write_text("scope = 'sideways'\n")
    with pytest.raises(ValueError, match=r"rig.toml:1:9"):
        kinseg.Rig(p)
    cam = kinseg.Camera()
    assert (cam.width, cam.height, cam.shape) == (720, 576, (576, 720))
    assert abs(cam.fx - 360 / np.tan(np.radians(30))) < 1e-9 and (cam.cx, cam.cy) == (360, 288)
    np.testing.assert_allclose(cam.K, [[cam.fx, 0, 360], [0, cam.fy, 288], [0, 0, 1]])
    assert kinseg.Camera.from_hfov(720, 576, 60.0) == cam
    uv = cam.project([[0.0, 0.0, 0.1], [0.01, -0.02, 0.1], [0, 0, -1]])
    np.testing.assert_allclose(uv[:2], [[360, 288], [360 + cam.fx * 0.1, 288 - cam.fy * 0.2]], atol=1e-9)
    assert np.isnan(uv[2]).all()
    with pytest.raises(ValueError, match="camera field `width` = 0"):
        kinseg.Camera.from_intrinsics(500, 500, 10, 10, 0, 48)
    with pytest.raises(FileNotFoundError):
        kinseg.Camera(tmp_path / "none.toml")
