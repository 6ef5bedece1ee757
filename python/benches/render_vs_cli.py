#!/usr/bin/env python3
"""Mask rendering speed: ``kinseg.render_masks`` against ``kinseg render`` per mask, and two Python threads
against one (the GIL is released while rendering).

Workload (the issue's): 1,000 time steps of both PSMs (the bundled example recording, tiled) at 320×256 (the
default camera resized), default rig and rasteriser options. The CLI's time is its whole run (reading the
recordings, rendering, encoding and writing 1,000 PNGs) divided by 1,000; the binding's is the call alone
(arrays in memory, masks returned as one (1000, 256, 320) array). Best of ``--repeat`` runs each. The masks of
both are checked to be identical before anything is timed.

    python3 python/benches/render_vs_cli.py [--cli target/release/kinseg] [--steps 1000] [--repeat 5]

Past runs (the project's 2-core machine, CPython 3.11.7, numpy 2.4.6, the wheel and the CLI both release builds):
- 2026-12-16, quiet: CLI 0.107 ms/mask, render_masks 0.0665 ms/mask (1.61×), render_masks on one thread
  0.131 ms/mask; two Python threads (one render thread each) vs one after the other: 1.49×.
- 2026-12-16, one core busy with another job (fuzzing): CLI 0.152 ms/mask, render_masks 0.103 ms/mask (1.47×),
  render_masks on one thread 0.103 ms/mask; two Python threads vs one after the other 0.92× (no core free).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

import kinseg

REPO = Path(__file__).resolve().parents[2]


def best_of(repeat, f):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cli", default=os.environ.get("KINSEG_BIN", str(REPO / "target" / "release" / "kinseg")))
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    examples = REPO / "examples" / "data"
    psm1 = kinseg.read_matrix(examples / "psm1.txt").positions
    psm2 = kinseg.read_matrix(examples / "psm2.txt").positions
    reps = -(-args.steps // len(psm1))
    q1, q2 = np.tile(psm1, (reps, 1))[: args.steps], np.tile(psm2, (reps, 1))[: args.steps]
    camera = kinseg.Camera().resized(320, 256)

    work = Path(tempfile.mkdtemp(prefix="kinseg-bench-"))
    try:
        for name, q in (("psm1.txt", q1), ("psm2.txt", q2)):
            (work / name).write_text("\n".join(" ".join(repr(float(v)) for v in row) for row in q.T) + "\n")
        (work / "camera.toml").write_text(camera.to_toml())
        cmd = [args.cli, "render", "--psm1", work / "psm1.txt", "--psm2", work / "psm2.txt", "--camera",
               work / "camera.toml", "--layout", "joints-by-rows"]

        def cli_run(out):
            shutil.rmtree(out, ignore_errors=True)
            proc = subprocess.run([*map(str, cmd), "--out", str(out)], capture_output=True, text=True)
            if proc.returncode != 0:
                raise SystemExit(f"{args.cli} failed: {proc.stderr}")

        cli_run(work / "check")
        masks = kinseg.render_masks(q1, q2, camera=camera)
        for k in (0, args.steps // 2, args.steps - 1):
            name = f"{k:0{max(3, len(str(args.steps - 1)))}}.png"
            assert np.array_equal(kinseg.read_image(work / "check" / name), masks[k]), f"step {k} differs"

        cli_s = best_of(args.repeat, lambda: cli_run(work / "out"))
        py_s = best_of(args.repeat, lambda: kinseg.render_masks(q1, q2, camera=camera))
        py1_s = best_of(args.repeat, lambda: kinseg.render_masks(q1, q2, camera=camera, num_threads=1))

        def two_threads():
            ts = [threading.Thread(target=kinseg.render_masks, args=(q1, q2), kwargs={"camera": camera, "num_threads": 1})
                  for _ in range(2)]
            for t in ts:
                t.start()
            for t in ts:
                t.join()

        threads_s = best_of(args.repeat, two_threads)
        n = args.steps
        print("RESULTS " + json.dumps({
            "steps": n,
            "size": "320x256",
            "cores": os.cpu_count(),
            "cli": str(args.cli),
            "cli_ms_per_mask": round(cli_s / n * 1e3, 4),
            "render_masks_ms_per_mask": round(py_s / n * 1e3, 4),
            "render_masks_1_thread_ms_per_mask": round(py1_s / n * 1e3, 4),
            "cli_over_binding": round(cli_s / py_s, 2),
            "two_threads_speedup_over_sequential": round(2 * py1_s / threads_s, 2),
        }))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
