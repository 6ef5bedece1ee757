"""kinseg.fk against the published golden values (SPEC §2) and against `kinseg fk` (to 1e-12)."""

import numpy as np
import pytest

import kinseg
from conftest import EXAMPLES, KIN_FIXTURES

PSM_QS = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.12, 0.0, 0.0, 0.0],
    [0.3, -0.2, 0.15, 0.5, -0.4, 0.6],
    [-1.2, 0.8, 0.21, -3.1, 1.2, -1.0, 0.7],
]
ECM_QS = [[0.2, -0.3, 0.12, 0.4], [0.0, 0.0, 0.0, 0.0], [-1.1, 0.9, 0.2, 1.3]]


def test_golden_values_of_the_spec():
    t = kinseg.fk("psm", [0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(t[:3, 3], [0, 0, 0.0065], atol=1e-5)
    # 1e-5 apart: the dVRK's literal 1.5708 for π/2 in the offsets (SPEC §2).
    np.testing.assert_allclose(t[:3, :3], [[0, 1, 0], [1, 0, 0], [0, 0, -1]], atol=2e-5)
    assert abs(kinseg.fk("psm", [0, 0, 0.12, 0, 0, 0])[2, 3] - -0.1135) < 1e-5
    t = kinseg.fk("psm", [0.3, -0.2, 0.15, 0.5, -0.4, 0.6])
    np.testing.assert_allclose(t[:3, 3], [0.042795, 0.031415, -0.132593], atol=1e-5)
    np.testing.assert_allclose(
        t[:3, :3],
        [[0.261610, 0.475175, 0.840100], [0.714825, -0.680242, 0.162158], [0.648525, 0.558103, -0.517625]],
        atol=1e-5,
    )
    t = kinseg.fk("ecm", [0.2, -0.3, 0.12, 0.4])
    np.testing.assert_allclose(t[:3, 3], [0.022909, 0.035670, -0.113010], atol=1e-5)
    np.testing.assert_allclose(
        t[:3, :3],
        [[0.925564, -0.327578, 0.189799], [-0.372025, -0.879922, 0.295524], [0.070202, -0.344136, -0.936292]],
        atol=1e-5,
    )
    assert t.dtype == np.float64 and t.shape == (4, 4)
    np.testing.assert_array_equal(t[3], [0, 0, 0, 1])


@pytest.mark.parametrize("q", PSM_QS)
def test_psm_equals_cli(cli, q):
    want = np.array(cli.json("fk", "--arm", "psm", "--q", ",".join(map(repr, q)))["tip_in_base"])
    np.testing.assert_allclose(kinseg.fk("psm", q), want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("scope", ["straight", "up", "down"])
@pytest.mark.parametrize("q", ECM_QS)
def test_ecm_equals_cli(cli, q, scope):
    want = np.array(cli.json("fk", "--arm", "ecm", "--scope", scope, "--q", ",".join(map(repr, q)))["tip_in_base"])
    np.testing.assert_allclose(kinseg.fk("ecm", q, scope=scope), want, rtol=0, atol=1e-12)


def test_batches_equal_cli_on_the_example_recording(cli, example_q):
    psm1, _, ecm = example_q
    want = np.array(cli.json("fk", "--arm", "psm", "--file", EXAMPLES / "psm1.txt"))
    got = kinseg.fk("psm", psm1)
    assert got.shape == (60, 4, 4)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    want = np.array(cli.json("fk", "--arm", "ecm", "--file", EXAMPLES / "ecm.txt"))
    np.testing.assert_allclose(kinseg.fk("ecm", ecm), want, rtol=0, atol=1e-12)
    # A batch is its steps, one by one; the jaw column is ignored.
    np.testing.assert_array_equal(got[17], kinseg.fk("psm", psm1[17]))
    np.testing.assert_array_equal(got, kinseg.fk("psm", psm1[:, :6]))


def test_dvrk_json_files_equal_cli(cli):
    d = KIN_FIXTURES / "dvrk_json"
    q = [0.3, -0.2, 0.15, 0.5, -0.4, 0.6]
    for tool in ["LARGE_NEEDLE_DRIVER_400006.json", "LONG_WRIST_TOOL.json"]:
        out = cli.run("fk", "--arm", "psm", "--q", ",".join(map(str, q)), "--dvrk-arm", d / "psm.json",
                      "--dvrk-tool", d / tool, "--allow-out-of-limits")
        want = np.array(__import__("json").loads(out.stdout)["tip_in_base"])
        got = kinseg.fk("psm", q, dvrk_arm=d / "psm.json", dvrk_tool=d / tool, allow_out_of_limits=True)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # dVRK 1.x: arm and tool in one file, given alone; the same chain as the built-in Large Needle Driver.
    combined = KIN_FIXTURES / "dvrk" / "1.5.0" / "share" / "psm-large-needle-driver.json"
    want = np.array(cli.json("fk", "--arm", "psm", "--q", ",".join(map(str, q)), "--dvrk-arm", combined)["tip_in_base"])
    np.testing.assert_allclose(kinseg.fk("psm", q, dvrk_arm=combined), want, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(kinseg.fk("psm", q, dvrk_arm=combined), kinseg.fk("psm", q))
    want = np.array(cli.json("fk", "--arm", "ecm", "--q", "0.2,-0.3,0.12,0.4", "--dvrk-ecm", d / "ecm.json")["tip_in_base"])
    np.testing.assert_allclose(kinseg.fk("ecm", [0.2, -0.3, 0.12, 0.4], dvrk_ecm=d / "ecm.json"), want, rtol=0, atol=1e-12)


def test_inputs_of_any_numeric_kind():
    want = kinseg.fk("psm", np.array([0.3, -0.2, 0.15, 0.5, -0.4, 0.6]))
    np.testing.assert_array_equal(kinseg.fk("PSM1", (0.3, -0.2, 0.15, 0.5, -0.4, 0.6)), want)
    np.testing.assert_array_equal(kinseg.fk("psm", np.array([[3, -2, 15, 5, -4, 6]]) / np.array([10, 10, 100, 10, 10, 10]))[0], want)
    strided = np.zeros((3, 12))
    strided[:, ::2] = [0.3, -0.2, 0.15, 0.5, -0.4, 0.6]
    np.testing.assert_array_equal(kinseg.fk("psm", strided[:, ::2]), np.stack([want] * 3))
    assert kinseg.fk("psm", np.zeros((0, 6))).shape == (0, 4, 4)
    assert kinseg.fk("ecm", [0, 0, 0, 0]).shape == (4, 4)


def test_bad_inputs_name_the_argument_and_the_shape():
    with pytest.raises(ValueError, match=r"q: expected PSM joint values of shape \(6,\) or \(7,\) or \(N, 6\) or \(N, 7\), got shape \(5,\)"):
        kinseg.fk("psm", [0.1] * 5)
    with pytest.raises(ValueError, match=r"q: .*\(4,\) or \(N, 4\), got shape \(2, 6\)"):
        kinseg.fk("ecm", np.zeros((2, 6)))
    with pytest.raises(ValueError, match=r"got shape \(2, 3, 6\)"):
        kinseg.fk("psm", np.zeros((2, 3, 6)))
    with pytest.raises(TypeError, match=r"q: expected PSM joint values as numbers"):
        kinseg.fk("psm", ["a", "b", "c", "d", "e", "f"])
    with pytest.raises(TypeError, match="got None"):
        kinseg.fk("psm", None)
    with pytest.raises(ValueError, match=r"q\[2\]: joint 3 .*is NaN, expected a finite number"):
        kinseg.fk("psm", [0, 0, float("nan"), 0, 0, 0])
    with pytest.raises(ValueError, match=r"q\[1, 2\]"):
        kinseg.fk("psm", [[0, 0, 0.1, 0, 0, 0], [0, 0, 0.5, 0, 0, 0]])
    # Out of the joint limits: refused unless asked for, as the CLI does.
    with pytest.raises(ValueError, match=r"q\[2\]"):
        kinseg.fk("psm", [0, 0, 0.5, 0, 0, 0])
    assert kinseg.fk("psm", [0, 0, 0.5, 0, 0, 0], allow_out_of_limits=True).shape == (4, 4)
    with pytest.raises(ValueError, match='arm: unknown arm "mtm"'):
        kinseg.fk("mtm", [0] * 6)
    with pytest.raises(ValueError, match="scope: applies to the ECM only"):
        kinseg.fk("psm", [0] * 6, scope="up")
    with pytest.raises(ValueError, match="unknown scope"):
        kinseg.fk("ecm", [0] * 4, scope="sideways")
    # A 2.x arm file needs its tool file (a 1.x combined file does not).
    with pytest.raises(ValueError, match="tool file"):
        kinseg.fk("psm", [0] * 6, dvrk_arm=KIN_FIXTURES / "dvrk_json" / "psm.json")
    with pytest.raises(ValueError, match="dvrk_tool: needs dvrk_arm"):
        kinseg.fk("psm", [0] * 6, dvrk_tool=KIN_FIXTURES / "dvrk_json" / "psm.json")
    with pytest.raises(FileNotFoundError, match="no_such.json"):
        kinseg.fk("ecm", [0] * 4, dvrk_ecm="no_such.json")
