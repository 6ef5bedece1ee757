"""Shared fixtures: the repository's example data and the ``kinseg`` CLI the bindings are compared against.

The CLI is ``$KINSEG_BIN`` (CI sets it to the binary ``cargo test --workspace`` built), else
``target/debug/kinseg`` or ``target/release/kinseg`` of this checkout. When ``KINSEG_BIN`` is set and missing the
comparisons fail; when it is unset and no binary exists they are skipped (build one with
``cargo build --bin kinseg``).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

try:
    import kinseg  # noqa: F401
except ImportError as e:  # the source folder shadows the installed package, or nothing is installed
    raise ImportError(
        f"kinseg is not importable here ({e}): install it (`pip install ./python` from the repository root, or "
        "`cd python && maturin develop --release`) and run pytest from the repository root"
    ) from e

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples" / "data"
KIN_FIXTURES = REPO / "crates" / "kinematics" / "tests" / "fixtures"


def _find_cli() -> Path | None:
    env = os.environ.get("KINSEG_BIN")
    if env:
        return Path(env)
    for profile in ("release", "debug"):
        p = REPO / "target" / profile / "kinseg"
        if p.is_file():
            return p
    return None


class Cli:
    """Runs the ``kinseg`` binary."""

    def __init__(self, path: Path):
        self.path = path

    def run(self, *args: object, check: bool = True) -> subprocess.CompletedProcess:
        cmd = [str(self.path), *map(str, args)]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if check and proc.returncode != 0:
            raise AssertionError(f"{' '.join(cmd)} exited {proc.returncode}:\n{proc.stderr}")
        return proc

    def json(self, *args: object):
        return json.loads(self.run(*args).stdout)


@pytest.fixture(scope="session")
def cli() -> Cli:
    path = _find_cli()
    if path is None:
        pytest.skip("no kinseg binary: set KINSEG_BIN or run `cargo build --bin kinseg`")
    if not path.is_file():
        pytest.fail(f"KINSEG_BIN={path} does not exist")
    return Cli(path)


@pytest.fixture(scope="session")
def example_q():
    """The bundled example recording: PSM1, PSM2 (60 × 7) and ECM (60 × 4) joint values, as numpy parses them."""

    def load(name: str) -> np.ndarray:
        return np.loadtxt(EXAMPLES / name, comments="#").T.copy()

    return load("psm1.txt"), load("psm2.txt"), load("ecm.txt")


def png_paths(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix == ".png")
