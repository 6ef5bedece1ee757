"""PyTorch CPU counterpart of `kinseg bench` (kept; PyTorch is not a CI dependency).

    python3 crates/model/benches/pytorch_bench.py --model rasnet --width 1.0 --size 256x320 --batch 2 --train

Same architectures (tests/fixtures/kinseg_torch.py, kinseg-model's layer tables), same protocol: random input,
`--warmup` untimed then `--runs` timed repetitions, median; forward in eval mode under no_grad, a training step
= train-mode forward, BCE + (1 − soft IoU), backward, Adam (lr 1e-3, no weight decay). Threads: `--threads`
(default 2, the CI machine's cores). Prints one JSON line with the keys of `kinseg bench` plus "framework".
`--model dual` is kinseg's `dual` (`DUAL`: the mask path and at least 16 sim-stem channels), `dual-paper` the
paper's design (`DUAL_PAPER`); the tables below predate the mask path and timed the paper's design as "dual".

Past run (2026-12-13, the project's 2-core AVX-512 CPU machine, 256x320, batch 2, width 1.0, 1 warm-up + 5 runs,
median ms; candle 0.11.1 via `cargo run --release -p kinseg-model --example bench_networks -- M 1.0 256x320 2
--train`, the same `kinseg_model::bench::bench` as `kinseg bench`; PyTorch 2.15.0 CPU, 2 threads):

| model | candle forward | PyTorch forward | candle train step | PyTorch train step |
|---|---|---|---|---|
| ternausnet11 | 4684 | 1824 | 20857 | 5732 |
| rasnet | 2366 | 823 | 11701 | 2542 |
| dual | 4195 | 1846 | 22282 | 5915 |

With kinseg's CPU kernels (crates/model/src/ops: im2col/col2im + gemm custom ops, fused batch norm; 2026-12-13,
the 2-core AVX2 EPYC development machine, 256x320, batch 2, width 1.0, load average ≈ 2 from other work;
kinseg 1 warm-up + 5 runs, "candle alone" = `KINSEG_CANDLE_KERNELS=1` with 1 + 3; PyTorch 1 + 5, 2 threads):

| model | candle alone fwd / train | kinseg fwd / train | PyTorch fwd / train | ratio fwd / train |
|---|---|---|---|---|
| ternausnet11 | 4946 / 21248 | 1914 / 6377 | 1790 / 5771 | 1.07 / 1.10 |
| rasnet | 2341 / 11716 | 756 / 3128 | 810 / 2550 | 0.93 / 1.23 |
| dual | 4288 / 22922 | 1792 / 7547 | 1835 / 5929 | 0.98 / 1.27 |
"""
import argparse
import json
import os
import statistics
import sys
import time

import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests", "fixtures"))
from kinseg_torch import DualNet, RasNet, TernausNet11, loss_bce_soft_iou  # noqa: E402

MODELS = {
    "ternausnet11": TernausNet11,
    "rasnet": RasNet,
    # kinseg's `dual` (DUAL: the mask path and at least 16 sim-stem channels) and `dual-paper` (DUAL_PAPER).
    "dual": lambda width: DualNet(width, min_sim_stem=16, mask_residual=True),
    "dual-paper": DualNet,
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--model", required=True, choices=MODELS)
    ap.add_argument("--width", type=float, default=1.0)
    ap.add_argument("--size", default="256x320")
    ap.add_argument("--batch", type=int, default=2)
    ap.add_argument("--train", action="store_true")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--warmup", type=int, default=1)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    h, w = (int(v) for v in a.size.lower().split("x"))
    net = MODELS[a.model](a.width)
    x = torch.randn(a.batch, 3, h, w)
    sim = (torch.rand(a.batch, 1, h, w) > 0.5).float()
    g = (torch.rand(a.batch, 1, h, w) > 0.7).float()
    net.eval()
    fwd = []
    with torch.no_grad():
        for i in range(a.warmup + a.runs):
            t = time.perf_counter()
            net(x, sim).sum().item()
            if i >= a.warmup:
                fwd.append((time.perf_counter() - t) * 1e3)
    step = None
    if a.train:
        net.train()
        opt = torch.optim.Adam(net.parameters(), lr=1e-3, betas=(0.9, 0.999), weight_decay=0.0)
        steps = []
        for i in range(a.warmup + a.runs):
            t = time.perf_counter()
            opt.zero_grad()
            loss_bce_soft_iou(net(x, sim), g).backward()
            opt.step()
            if i >= a.warmup:
                steps.append((time.perf_counter() - t) * 1e3)
        step = statistics.median(steps)
    print(json.dumps({"framework": f"pytorch {torch.__version__}", "threads": a.threads, "model": a.model,
                      "width": a.width, "size": f"{h}x{w}", "batch": a.batch,
                      "forward_ms_median": statistics.median(fwd), "train_step_ms_median": step}))


if __name__ == "__main__":
    main()
