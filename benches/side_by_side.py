"""kinseg against PyTorch on the CPU, interleaved on the same machine (issue 17's comparison).

    cargo build --release
    python3 benches/side_by_side.py [--rounds 2] [--runs 5] [--threads 2] [--kinseg target/release/kinseg]

For every network (ternausnet11, rasnet, dual) at two settings, width 1.0 at 256×320 with batch 2 and the CPU preset
of the README command (width 0.125, 128×160, batch 4), it runs `kinseg bench --train` and
`crates/model/benches/pytorch_bench.py --train` (same architectures, same protocol: random input, 1 untimed then
`--runs` timed repetitions, median; forward in eval mode, a training step = train-mode forward, loss, backward,
Adam), alternating kinseg, PyTorch, kinseg, PyTorch over `--rounds` rounds, each run a fresh process. Per side it
keeps the best median over the rounds and the largest peak resident memory (the process's `ru_maxrss`: weights,
activations, gradients and optimiser state of the training step, plus the runtime). Prints one Markdown table:
times in ms and the ratios kinseg / PyTorch (below 1: kinseg faster), then the machine and the date.

Needs torch (`pip install torch`); PyTorch runs with `--threads` threads (default 2, the CI machine's cores),
kinseg with rayon's default (all cores: 2 here). Run it on a quiet machine.

# Past runs
2026-12-23 17:20 UTC, the same VM and code as the three runs below, TernausNet-11 alone (`--models ternausnet11
--rounds 5`), to read its width-1.0 cell again: kinseg's training step won three of the five rounds (2920 / 3047,
2908 / 3060, 2935 / 2915, 3005 / 3138 and 3697 / 3202 ms, kinseg / PyTorch), a tie at the best medians.

| setting | model | kinseg fwd | PyTorch fwd | ratio | kinseg train | PyTorch train | ratio | kinseg peak MiB | PyTorch peak MiB |
|---|---|---:|---:|---:|---:|---:|---:|---:|---:|
| width 1.0, 256×320, batch 2 | ternausnet11 | 892.6 | 955.1 | 0.93 | 2908.3 | 2915.2 | 1.00 | 994 | 2345 |
| CPU preset: width 0.125, 128×160, batch 4 | ternausnet11 | 18.3 | 26.1 | 0.70 | 57.7 | 63.8 | 0.91 | 75 | 897 |

2026-12-23, three runs at 16:24, 16:40 and 16:51 UTC, the 2-core AMD EPYC VM with AVX2 and no AVX-512, PyTorch 2.16.0
(2 threads), kinseg with the direct forward kernel for stride-1 layers of at most 16 output channels, a transposed
convolution's two gradients from one im2col, channel slices read in contiguous runs and no second zero fill of the
input gradient (the same bits: the regression hashes hold, and the README command's seed 0 reproduces
docs/results-synthetic/). 3 rounds × (1 + 5) repetitions per run, best median per side. In the 16:24 and 16:51 runs
every cell is at most PyTorch's time; the 16:40 run fell in a slow phase of the VM (the same kinseg binary took
5057, 4784 and 3189 ms for TernausNet-11's width-1.0 training step in its three rounds) and has TernausNet-11 at width
1.0 above 1.0 (1.09 / 1.04), a cell this work barely touches (its layers are too wide for the direct kernel; only
its transposed convolutions' backward pass changed). Peak
memory is lower than PyTorch's in every cell of every run.

16:51 UTC:

| setting | model | kinseg fwd | PyTorch fwd | ratio | kinseg train | PyTorch train | ratio | kinseg peak MiB | PyTorch peak MiB |
|---|---|---:|---:|---:|---:|---:|---:|---:|---:|
| width 1.0, 256×320, batch 2 | ternausnet11 | 939.5 | 982.5 | 0.96 | 3177.3 | 3257.0 | 0.98 | 994 | 2324 |
| width 1.0, 256×320, batch 2 | rasnet | 401.6 | 581.4 | 0.69 | 1321.5 | 1714.7 | 0.77 | 1222 | 2263 |
| width 1.0, 256×320, batch 2 | dual | 1014.2 | 1105.0 | 0.92 | 3094.1 | 3782.9 | 0.82 | 2001 | 3440 |
| CPU preset: width 0.125, 128×160, batch 4 | ternausnet11 | 25.7 | 35.2 | 0.73 | 61.2 | 66.6 | 0.92 | 73 | 911 |
| CPU preset: width 0.125, 128×160, batch 4 | rasnet | 16.5 | 30.8 | 0.54 | 58.5 | 83.0 | 0.70 | 82 | 895 |
| CPU preset: width 0.125, 128×160, batch 4 | dual | 26.6 | 48.9 | 0.54 | 103.5 | 126.8 | 0.82 | 115 | 954 |

16:40 UTC (slow phase):

| setting | model | kinseg fwd | PyTorch fwd | ratio | kinseg train | PyTorch train | ratio | kinseg peak MiB | PyTorch peak MiB |
|---|---|---:|---:|---:|---:|---:|---:|---:|---:|
| width 1.0, 256×320, batch 2 | ternausnet11 | 1188.6 | 1089.8 | 1.09 | 3188.9 | 3067.8 | 1.04 | 994 | 2321 |
| width 1.0, 256×320, batch 2 | rasnet | 411.6 | 555.7 | 0.74 | 1380.9 | 1771.7 | 0.78 | 1223 | 2213 |
| width 1.0, 256×320, batch 2 | dual | 983.0 | 1188.6 | 0.83 | 3062.8 | 4678.0 | 0.65 | 2002 | 3299 |
| CPU preset: width 0.125, 128×160, batch 4 | ternausnet11 | 19.7 | 26.3 | 0.75 | 62.5 | 65.9 | 0.95 | 75 | 903 |
| CPU preset: width 0.125, 128×160, batch 4 | rasnet | 17.0 | 34.1 | 0.50 | 69.3 | 98.0 | 0.71 | 84 | 899 |
| CPU preset: width 0.125, 128×160, batch 4 | dual | 36.4 | 42.8 | 0.85 | 120.7 | 124.5 | 0.97 | 115 | 953 |

16:24 UTC:

| setting | model | kinseg fwd | PyTorch fwd | ratio | kinseg train | PyTorch train | ratio | kinseg peak MiB | PyTorch peak MiB |
|---|---|---:|---:|---:|---:|---:|---:|---:|---:|
| width 1.0, 256×320, batch 2 | ternausnet11 | 909.9 | 979.4 | 0.93 | 2983.4 | 3065.1 | 0.97 | 994 | 2347 |
| width 1.0, 256×320, batch 2 | rasnet | 394.0 | 545.7 | 0.72 | 1251.8 | 1628.8 | 0.77 | 1222 | 2164 |
| width 1.0, 256×320, batch 2 | dual | 929.9 | 1102.4 | 0.84 | 3018.3 | 3757.9 | 0.80 | 2002 | 3399 |
| CPU preset: width 0.125, 128×160, batch 4 | ternausnet11 | 20.9 | 27.1 | 0.77 | 60.2 | 65.3 | 0.92 | 76 | 897 |
| CPU preset: width 0.125, 128×160, batch 4 | rasnet | 16.0 | 25.7 | 0.62 | 53.7 | 84.7 | 0.63 | 84 | 906 |
| CPU preset: width 0.125, 128×160, batch 4 | dual | 28.8 | 44.6 | 0.65 | 86.6 | 121.1 | 0.71 | 113 | 951 |

Before it:
2026-12-23 14:29 UTC, the 2-core AMD EPYC VM with AVX2 and no AVX-512, quiet, PyTorch 2.16.0 (2 threads), kinseg
with the stride-1 im2col copying a tap's rows at once, the 2×2 max-pool fast path and small im2col / col2im chunks
run on one thread (the same bits: the regression hashes hold, and the README command's seed 0 reproduces
docs/results-synthetic/). 3 rounds × (1 + 5) repetitions, best median per side. Every cell is at most PyTorch's
time except TernausNet-11's training step at the CPU preset (1.10×; kinseg's three rounds 88.1 / 75.7 / 67.9 ms
against PyTorch's 65.7 / 61.6 / 64.5); peak memory is lower in every cell.

| setting | model | kinseg fwd | PyTorch fwd | ratio | kinseg train | PyTorch train | ratio | kinseg peak MiB | PyTorch peak MiB |
|---|---|---:|---:|---:|---:|---:|---:|---:|---:|
| width 1.0, 256×320, batch 2 | ternausnet11 | 922.0 | 950.9 | 0.97 | 2912.5 | 3066.7 | 0.95 | 994 | 2325 |
| width 1.0, 256×320, batch 2 | rasnet | 393.5 | 540.1 | 0.73 | 1267.9 | 1588.4 | 0.80 | 1223 | 2238 |
| width 1.0, 256×320, batch 2 | dual | 903.9 | 1045.1 | 0.86 | 2936.0 | 3405.6 | 0.86 | 2029 | 3306 |
| CPU preset: width 0.125, 128×160, batch 4 | ternausnet11 | 18.4 | 25.4 | 0.72 | 67.9 | 61.6 | 1.10 | 74 | 904 |
| CPU preset: width 0.125, 128×160, batch 4 | rasnet | 17.4 | 25.0 | 0.70 | 59.8 | 80.1 | 0.75 | 85 | 899 |
| CPU preset: width 0.125, 128×160, batch 4 | dual | 29.1 | 40.7 | 0.72 | 89.4 | 115.3 | 0.77 | 114 | 952 |

Half an hour earlier (13:58), the same code gave the same picture, with that cell at 1.03× (61.7 against 60.2 ms); the
other cells were within 0.05 of the ratios above. At 13:24, before these changes, TernausNet-11 was 0.94 / 0.97
at width 1.0 and 0.75 / 1.16 at the CPU preset (67.1 against 57.8 ms). On this VM a cell near 1.0 moves between
runs by as much as these changes gain.

Before it:
2026-12-22 18:36 UTC, the 2-core AMD EPYC VM with AVX2 and no AVX-512 (torch reports AVX2; the runs below were on
the same VM when it had AVX-512), in a slow phase (kinseg and PyTorch both ~1.5× slower than at 00:01), PyTorch
2.16.0 (2 threads), kinseg with the test-phase work of that evening (no kernel changed since the 00:01 run). 3 rounds ×
(1 + 5) repetitions, best median per side. TernausNet-11 at width 1.0 is slower than PyTorch on AVX2 (forward
1.08×, training step 1.09×); every other cell is at most PyTorch's time, and peak memory is lower in every cell.

| setting | model | kinseg fwd | PyTorch fwd | ratio | kinseg train | PyTorch train | ratio | kinseg peak MiB | PyTorch peak MiB |
|---|---|---:|---:|---:|---:|---:|---:|---:|---:|
| width 1.0, 256×320, batch 2 | ternausnet11 | 1242.6 | 1155.5 | 1.08 | 3842.1 | 3531.1 | 1.09 | 994 | 2259 |
| width 1.0, 256×320, batch 2 | rasnet | 508.3 | 652.4 | 0.78 | 1644.6 | 1993.5 | 0.82 | 1222 | 2211 |
| width 1.0, 256×320, batch 2 | dual | 1275.1 | 1350.7 | 0.94 | 3977.5 | 4242.3 | 0.94 | 1992 | 3312 |
| CPU preset: width 0.125, 128×160, batch 4 | ternausnet11 | 29.3 | 31.1 | 0.94 | 83.7 | 87.3 | 0.96 | 72 | 888 |
| CPU preset: width 0.125, 128×160, batch 4 | rasnet | 23.7 | 26.8 | 0.88 | 75.2 | 107.6 | 0.70 | 84 | 884 |
| CPU preset: width 0.125, 128×160, batch 4 | dual | 35.9 | 49.2 | 0.73 | 117.2 | 151.5 | 0.77 | 113 | 927 |

Before it, on the AVX-512 VM:
2026-12-22 00:01 UTC, the same 2-core AMD EPYC in a quick phase, PyTorch 2.16.0 (2 threads), kinseg as committed
with this table (fused Adam, freed memory kept, no zero-filled gradient accumulators, `bench` on kinseg's Adam);
"dual" is kinseg's `DUAL` on both sides. 3 rounds × (1 + 5) repetitions, best median per side. Every forward
pass is faster than PyTorch's; every training step but TernausNet-11's at width 1.0 (1.02×, within this VM's
noise) is at most PyTorch's time; peak memory is lower in every cell.

| setting | model | kinseg fwd | PyTorch fwd | ratio | kinseg train | PyTorch train | ratio | kinseg peak MiB | PyTorch peak MiB |
|---|---|---:|---:|---:|---:|---:|---:|---:|---:|
| width 1.0, 256×320, batch 2 | ternausnet11 | 749.6 | 785.7 | 0.95 | 2410.0 | 2363.2 | 1.02 | 977 | 2156 |
| width 1.0, 256×320, batch 2 | rasnet | 296.7 | 410.1 | 0.72 | 985.8 | 1265.4 | 0.78 | 1164 | 2136 |
| width 1.0, 256×320, batch 2 | dual | 726.3 | 847.9 | 0.86 | 2395.2 | 3016.0 | 0.79 | 1980 | 3452 |
| CPU preset: width 0.125, 128×160, batch 4 | ternausnet11 | 14.0 | 22.6 | 0.62 | 57.9 | 57.8 | 1.00 | 75 | 923 |
| CPU preset: width 0.125, 128×160, batch 4 | rasnet | 12.3 | 19.8 | 0.62 | 50.3 | 64.5 | 0.78 | 86 | 898 |
| CPU preset: width 0.125, 128×160, batch 4 | dual | 20.2 | 26.8 | 0.75 | 87.0 | 90.0 | 0.97 | 116 | 961 |

Earlier run (before this work, and with the paper's dual design on both sides as "dual"):
2026-12-21, the quiet 2-core AMD EPYC development machine (torch reports AVX-512), PyTorch 2.16.0 (the PyPI wheel, 2
threads), kinseg at commit 86dd1b8 plus `bench --infer`, 2 rounds × (1 + 5) repetitions, best median per side (the
two rounds differed by up to 30 % on single cells, so read ratios near 1 as ties). PyTorch's peak memory includes the
pages of its libraries it touches (about 0.85 GiB at the small setting).

| setting | model | kinseg fwd | PyTorch fwd | ratio | kinseg train | PyTorch train | ratio | kinseg peak MiB | PyTorch peak MiB |
|---|---|---:|---:|---:|---:|---:|---:|---:|---:|
| width 1.0, 256×320, batch 2 | ternausnet11 | 1030.8 | 893.1 | 1.15 | 3522.1 | 2764.3 | 1.27 | 980 | 2194 |
| width 1.0, 256×320, batch 2 | rasnet | 360.2 | 477.5 | 0.75 | 1935.2 | 1372.2 | 1.41 | 1372 | 2217 |
| width 1.0, 256×320, batch 2 | dual | 992.0 | 1033.0 | 0.96 | 5639.3 | 3409.6 | 1.65 | 2481 | 3392 |
| CPU preset: width 0.125, 128×160, batch 4 | ternausnet11 | 27.0 | 31.7 | 0.85 | 100.2 | 77.4 | 1.30 | 76 | 925 |
| CPU preset: width 0.125, 128×160, batch 4 | rasnet | 18.9 | 31.5 | 0.60 | 92.6 | 83.9 | 1.10 | 85 | 918 |
| CPU preset: width 0.125, 128×160, batch 4 | dual | 31.9 | 26.2 | 1.22 | 146.5 | 101.2 | 1.45 | 110 | 951 |
"""
import argparse
import datetime
import json
import os
import platform
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
PYTORCH_BENCH = os.path.join(ROOT, "crates", "model", "benches", "pytorch_bench.py")
MODELS = ["ternausnet11", "rasnet", "dual"]
SETTINGS = [
    {"name": "width 1.0, 256×320, batch 2", "width": "1.0", "size": "256x320", "batch": "2"},
    {"name": "CPU preset: width 0.125, 128×160, batch 4", "width": "0.125", "size": "128x160", "batch": "4"},
]


def run_measured(cmd):
    """Runs `cmd`; returns (its last JSON line, peak resident memory in MiB)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Read both pipes to the end before reaping, so that the child never blocks on a full pipe.
    out = proc.stdout.read()
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)}: exit {proc.returncode}\n{err}")
    lines = [l for l in out.splitlines() if l.startswith("{")]
    if not lines:
        sys.exit(f"{' '.join(cmd)}: no JSON line in its output\n{out}\n{err}")
    return json.loads(lines[-1]), usage.ru_maxrss / 1024.0


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--kinseg", default=os.path.join(ROOT, "target", "release", "kinseg"))
    ap.add_argument("--models", default=",".join(MODELS))
    a = ap.parse_args()
    if a.rounds < 1 or a.runs < 1:
        sys.exit("--rounds and --runs must be at least 1")
    if not os.access(a.kinseg, os.X_OK):
        sys.exit(f"{a.kinseg}: not an executable (cargo build --release first, or --kinseg PATH)")
    models = a.models.split(",")
    for m in models:
        if m not in MODELS:
            sys.exit(f"--models: unknown network {m!r} (expected {', '.join(MODELS)})")
    best = {}  # (setting, model, side) -> {"fwd": ms, "train": ms, "rss": MiB}
    for r in range(a.rounds):
        for s in SETTINGS:
            for m in models:
                common = ["--model", m, "--width", s["width"], "--size", s["size"], "--batch", s["batch"],
                          "--train", "--runs", str(a.runs), "--warmup", "1"]
                sides = {
                    "kinseg": [a.kinseg, "bench"] + common,
                    "pytorch": [sys.executable, PYTORCH_BENCH] + common + ["--threads", str(a.threads)],
                }
                for side, cmd in sides.items():
                    res, rss = run_measured(cmd)
                    key = (s["name"], m, side)
                    b = best.setdefault(key, {"fwd": float("inf"), "train": float("inf"), "rss": 0.0})
                    b["fwd"] = min(b["fwd"], res["forward_ms_median"])
                    b["train"] = min(b["train"], res["train_step_ms_median"])
                    b["rss"] = max(b["rss"], rss)
                    print(f"round {r + 1}/{a.rounds}: {m}, {s['name']}, {side}: forward {res['forward_ms_median']:.1f} ms,"
                          f" train step {res['train_step_ms_median']:.1f} ms, peak {rss:.0f} MiB", file=sys.stderr)
    try:
        import torch

        torch_version = torch.__version__
    except ImportError:
        torch_version = "?"
    print("| setting | model | kinseg fwd | PyTorch fwd | ratio | kinseg train | PyTorch train | ratio |"
          " kinseg peak MiB | PyTorch peak MiB |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for s in SETTINGS:
        for m in models:
            k, p = best[(s["name"], m, "kinseg")], best[(s["name"], m, "pytorch")]
            print(f"| {s['name']} | {m} | {k['fwd']:.1f} | {p['fwd']:.1f} | {k['fwd'] / p['fwd']:.2f} |"
                  f" {k['train']:.1f} | {p['train']:.1f} | {k['train'] / p['train']:.2f} |"
                  f" {k['rss']:.0f} | {p['rss']:.0f} |")
    print()
    print(f"{cpu_name()}, {os.cpu_count()} cores; PyTorch {torch_version} ({a.threads} threads); "
          f"{a.rounds} rounds × (1 + {a.runs}) repetitions, best median per side; "
          f"{datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')}")


if __name__ == "__main__":
    main()
