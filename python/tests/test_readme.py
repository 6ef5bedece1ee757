"""The README's Python example runs as written and shows what it says."""

import re
import subprocess
import sys

import numpy as np

import kinseg
from conftest import REPO


def test_readme_example(tmp_path):
    text = (REPO / "README.md").read_text()
    section = text.split("\n## Python\n", 1)[1].split("\n## ", 1)[0]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(code.strip().splitlines()) <= 10
    subprocess.run([sys.executable, "-c", code], cwd=tmp_path, check=True)
    img = kinseg.read_image(tmp_path / "frame_and_mask.png")
    assert img.shape == (576, 1440, 3)
    frame, mask = img[:, :720], img[:, 720:, 0]
    assert set(np.unique(mask)) == {0, 255} and 0.005 < (mask > 0).mean() < 0.5
    # The mask sits on the tools: the tool pixels of the frame's ground truth mostly carry the mask.
    gt = kinseg.read_gray(tmp_path / "demo" / "video01" / "ground_truth" / "004.png") > 0
    assert (mask[gt] > 0).mean() > 0.5
    np.testing.assert_array_equal(frame, kinseg.read_rgb(tmp_path / "demo" / "video01" / "frames" / "004.png"))
