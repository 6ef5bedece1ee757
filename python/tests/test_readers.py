"""Readers of recorded joint values: the paper's matrices, dVRK CSV exports and ROS bags, against numpy's own
parse of the files, the bag fixtures' independent expectations (numpy.interp) and the CLI."""

import csv
import json

import numpy as np
import pytest

import kinseg
from conftest import EXAMPLES, KIN_FIXTURES

PSM_NAMES = ["outer_yaw", "outer_pitch", "outer_insertion", "outer_roll", "outer_wrist_pitch", "outer_wrist_yaw", "jaw"]


def test_matrix_equals_numpys_parse(example_q):
    psm1, _, ecm = example_q
    t = kinseg.read_matrix(EXAMPLES / "psm1.txt")
    assert isinstance(t, kinseg.Trajectory)
    assert t.arm == "psm" and t.num_steps == 60 and t.num_joints == 7 and len(t) == 60
    assert t.joint_names == PSM_NAMES
    assert t.time_s is None
    assert t.source.endswith("psm1.txt")
    assert t.positions.dtype == np.float64 and t.positions.shape == (60, 7)
    np.testing.assert_array_equal(t.positions, psm1)
    np.testing.assert_array_equal(np.asarray(t), psm1)
    assert not t.positions.flags.writeable
    e = kinseg.read_matrix(EXAMPLES / "ecm.txt", "ecm")
    assert e.joint_names == ["yaw", "pitch", "insertion", "roll"]
    np.testing.assert_array_equal(e.positions, ecm)
    # The same file through the extension-based reader of `kinseg render --psm1`.
    np.testing.assert_array_equal(kinseg.read_trajectory(EXAMPLES / "psm1.txt", "PSM1").positions, psm1)


def test_matrix_layouts(tmp_path, example_q):
    psm1 = example_q[0]
    p = tmp_path / "nx7.txt"
    np.savetxt(p, psm1)  # N × 7: detected
    np.testing.assert_array_equal(kinseg.read_matrix(p).positions, psm1)
    sq = tmp_path / "square.txt"
    np.savetxt(sq, psm1[:7])
    with pytest.raises(ValueError, match="square.txt"):
        kinseg.read_matrix(sq)
    np.testing.assert_array_equal(kinseg.read_matrix(sq, layout="joints-by-columns").positions, psm1[:7])
    np.testing.assert_array_equal(kinseg.read_matrix(sq, layout="joints-by-rows").positions, psm1[:7].T)
    with pytest.raises(ValueError, match="unknown layout"):
        kinseg.read_matrix(sq, layout="diagonal")


def test_csv_equals_the_files_columns_and_the_cli(cli):
    path = KIN_FIXTURES / "csv" / "psm1_measured_js.csv"
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    want = np.array([[float(r[f"field.position{j}"]) for j in range(6)] for r in rows])
    t = kinseg.read_csv(path)
    np.testing.assert_array_equal(t.positions, want)
    assert t.joint_names == PSM_NAMES[:6]
    assert t.time_s is not None and t.time_s.shape == (len(rows),)
    poses = np.array(cli.json("fk", "--arm", "psm", "--file", path))
    np.testing.assert_allclose(kinseg.fk("psm", t.positions), poses, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    "bag, case, kwargs",
    [
        ("dvrk2x.bag", "period_0.15", {"period_s": 0.15}),
        ("dvrk2x.bag", "period_0.04", {"arms": ["PSM1", "ECM"], "period_s": 0.04}),
        ("dvrk2x.bag", "period_none_PSM1_first", {"arms": ["PSM1", "ECM"]}),
    ],
)
def test_bags_equal_the_fixtures_expectations(bag, case, kwargs):
    expected = json.loads((KIN_FIXTURES / "expected_bags.json").read_text())[bag][case]
    rec = kinseg.read_bag(KIN_FIXTURES / bag, **kwargs)
    assert sorted(rec) == sorted(expected["arms"])
    for arm, rows in expected["arms"].items():
        t = rec[arm]
        np.testing.assert_allclose(t.positions, np.array(rows), rtol=0, atol=1e-12)
        np.testing.assert_allclose(t.time_s, np.array(expected["time_ns"]) * 1e-9, rtol=0, atol=1e-6)
    assert rec["PSM1"].joint_names == PSM_NAMES


@pytest.mark.parametrize("container", ["two_arms.bag", "two_arms_mcap", "two_arms_db3/two_arms_db3.db3"])
@pytest.mark.parametrize("case, kwargs", [("period_50ms_all", {"period_s": 0.05}), ("default_all", {})])
def test_ros1_and_ros2_bags_equal_numpy_interp_of_the_written_messages(container, case, kwargs):
    # Written by the rosbags package (crates/kinematics/tests/fixtures/bags/make_bags.py), which also recorded
    # numpy.interp of every topic on the reader's grids.
    bags = KIN_FIXTURES / "bags"
    expected = json.loads((bags / "two_arms.json").read_text())["resampled"][case]
    rec = kinseg.read_bag(bags / container, **kwargs)
    assert sorted(rec) == sorted(expected["arms"])
    for arm, rows in expected["rows"].items():
        np.testing.assert_allclose(rec[arm].positions, np.array(rows), rtol=0, atol=1e-12)
        np.testing.assert_allclose(rec[arm].time_s, np.array(expected["time_ns"]) * 1e-9, rtol=0, atol=1e-6)


def test_reader_errors():
    with pytest.raises(FileNotFoundError, match="no_such_file.txt"):
        kinseg.read_matrix("no_such_file.txt")
    with pytest.raises(ValueError, match=r"not_a_number.csv:\d+:\d+"):
        kinseg.read_csv(KIN_FIXTURES / "csv" / "not_a_number.csv")
    # NaN reads (the readers keep what the file says); fk and rendering refuse it, naming the value.
    nan = kinseg.read_csv(KIN_FIXTURES / "csv" / "nan.csv")
    with pytest.raises(ValueError, match="expected a finite number"):
        kinseg.fk("psm", nan.positions)
    with pytest.raises(ValueError, match="ragged.csv"):
        kinseg.read_csv(KIN_FIXTURES / "csv" / "ragged.csv")
    with pytest.raises(ValueError, match="bag"):
        kinseg.read_trajectory(KIN_FIXTURES / "dvrk2x.bag")
    with pytest.raises(ValueError, match="bad.bag"):
        kinseg.read_bag(KIN_FIXTURES / "bad.bag")
    with pytest.raises(ValueError, match="period_s"):
        kinseg.read_bag(KIN_FIXTURES / "dvrk2x.bag", period_s=-1.0)
    with pytest.raises(ValueError, match="arm: unknown arm"):
        kinseg.read_matrix(EXAMPLES / "psm1.txt", "suj")
    with pytest.raises(ValueError, match=r"psm1.txt: a 7×60 matrix has neither 4 rows"):
        kinseg.read_matrix(EXAMPLES / "psm1.txt", "ecm")
