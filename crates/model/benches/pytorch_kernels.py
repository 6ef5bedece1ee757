"""PyTorch CPU counterpart of `cargo bench -p kinseg-model --bench kernels` (kept; not a CI dependency).

    python3 crates/model/benches/pytorch_kernels.py [--threads 2] [--runs 10]

Same shapes as benches/kernels.rs (batch 2), median ms of `--runs` after 2 warm-ups: forward, input gradient,
weight gradient (torch.ops.aten.convolution_backward with only that output), forward+backward of
sum(y·dy), and batch norm + ReLU (train) / 2×2 max-pool forward+backward. Prints one line per kernel.
"""
import argparse
import statistics
import time

import torch
import torch.nn.functional as F

CASES = [
    ("conv3x3_64to64_128x160", False, 64, 64, 3, 1, 1, (128, 160)),
    ("conv3x3_256to256_64x80", False, 256, 256, 3, 1, 1, (64, 80)),
    ("conv1x1_256to64_64x80", False, 256, 64, 1, 1, 0, (64, 80)),
    ("conv7x7s2_3to64_256x320", False, 3, 64, 7, 2, 3, (256, 320)),
    ("conv3x3s2_128to128_64x80", False, 128, 128, 3, 2, 1, (64, 80)),
    ("convT4s2_128to32_128x160", True, 128, 32, 4, 2, 1, (128, 160)),
    ("convT3s2_256to32_128x160", True, 256, 32, 3, 2, 0, (128, 160)),
]


def timed(f, runs):
    for _ in range(2):
        f()
    ts = []
    for _ in range(runs):
        t = time.perf_counter()
        f()
        ts.append((time.perf_counter() - t) * 1e3)
    return statistics.median(ts)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--runs", type=int, default=10)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    for name, tr, cin, cout, k, s, p, (h, w) in CASES:
        x = torch.randn(2, cin, h, w, requires_grad=True)
        if tr:
            wt = torch.randn(cin, cout, k, k, requires_grad=True)
            fwd = lambda: F.conv_transpose2d(x, wt, bias, stride=s, padding=p)
        else:
            wt = torch.randn(cout, cin, k, k, requires_grad=True)
            fwd = lambda: F.conv2d(x, wt, bias, stride=s, padding=p)
        bias = torch.randn(cout, requires_grad=True)
        y = fwd()
        dy = torch.randn_like(y)
        with torch.no_grad():
            t_fwd = timed(fwd, a.runs)
        # Input / weight gradients alone, as autograd runs them.
        def grad_of(which):
            def f():
                yy = fwd()
                torch.autograd.grad(yy, [which], dy)
            return f

        t_dx = timed(grad_of(x), a.runs) - t_fwd
        t_dw = timed(grad_of(wt), a.runs) - t_fwd

        def fb():
            x.grad = wt.grad = bias.grad = None
            (fwd() * dy).sum().backward()

        t_fb = timed(fb, a.runs)
        print(f"{name}: fwd {t_fwd:.2f} ms, grad_input ≈ {t_dx:.2f} ms, grad_weight ≈ {t_dw:.2f} ms, "
              f"fwd_bwd {t_fb:.2f} ms")
    bn = torch.nn.BatchNorm2d(256)
    bn.train()
    x = torch.randn(2, 256, 64, 80, requires_grad=True)
    dy = torch.randn_like(x)

    def bnf():
        x.grad = None
        (torch.relu(bn(x)) * dy).sum().backward()

    print(f"bn_relu_train_2x256x64x80: fwd_bwd {timed(bnf, a.runs):.2f} ms")
    bn.eval()
    with torch.no_grad():
        print(f"bn_relu_eval_2x256x64x80: fwd {timed(lambda: torch.relu(bn(x)), a.runs):.2f} ms")
    x = torch.randn(2, 64, 256, 320, requires_grad=True)
    dy = torch.randn(2, 64, 128, 160)

    def pf():
        x.grad = None
        (F.max_pool2d(x, 2) * dy).sum().backward()

    print(f"maxpool2x2_2x64x256x320: fwd_bwd {timed(pf, a.runs):.2f} ms")


if __name__ == "__main__":
    main()
