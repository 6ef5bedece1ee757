"""The GIL is released while rendering (and in the other long calls): Python threads run meanwhile, and
calls from several threads run in parallel."""

import os
import threading
import time

import numpy as np
import pytest

import kinseg


def workload(example_q, steps=240):
    """Both PSMs' example recording tiled to `steps` steps, rendered at 320×256."""
    psm1, psm2, _ = example_q
    reps = steps // len(psm1)
    return np.tile(psm1, (reps, 1)), np.tile(psm2, (reps, 1)), kinseg.Camera().resized(320, 256)


def count_until(done: threading.Event) -> int:
    """Pure-Python work: advances only while this thread holds the GIL."""
    ticks = 0
    while not done.is_set():
        ticks += 1
    return ticks


def test_python_runs_while_rendering(example_q):
    psm1, psm2, _ = example_q
    q1, q2 = np.tile(psm1, (8, 1)), np.tile(psm2, (8, 1))  # 480 steps at 720×576: 0.1 to 0.5 s on one thread

    # The loop's rate alone (the other thread sleeps, which releases the GIL).
    done = threading.Event()
    timer = threading.Timer(0.2, done.set)
    t0 = time.perf_counter()
    timer.start()
    alone = count_until(done) / (time.perf_counter() - t0)

    done = threading.Event()

    def render():
        # Rendered again until the renders have lasted long enough to tell, however fast the machine: each call
        # releases the GIL for its whole length, and takes it back only between calls.
        end = time.perf_counter() + 0.5
        while time.perf_counter() < end:
            kinseg.render_masks(q1, q2, num_threads=1)
        done.set()

    t = threading.Thread(target=render)
    t0 = time.perf_counter()
    t.start()
    ticks = count_until(done)
    t.join()
    elapsed = time.perf_counter() - t0
    share = ticks / elapsed / alone
    print(f"the Python loop ran at {share:.0%} of its own speed during a {elapsed:.2f} s render")
    # Had the render held the GIL, the loop would have run between the calls only (one switch interval, 5 ms,
    # per call of 0.1 s or more): < 5 %.
    assert share > 0.25, f"{share:.1%} of the loop's speed while rendering for {elapsed:.2f} s"


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="needs two cores")
def test_threads_render_in_parallel(example_q):
    """Two threads' renders give the single-threaded result; the speed-up over running them one after the other is
    printed, and asserted only with KINSEG_TIMING_TESTS=1 on a quiet machine (the test command never gates on
    wall-clock time: a busy machine, as a CI runner can be, gives none)."""
    q1, q2, cam = workload(example_q, 600)
    want = kinseg.render_masks(q1, q2, camera=cam)
    results = []

    def one():
        results.append(kinseg.render_masks(q1, q2, camera=cam, num_threads=1))

    def timed(f):
        t0 = time.perf_counter()
        f()
        return time.perf_counter() - t0

    def sequential():
        one()
        one()

    def threaded():
        ts = [threading.Thread(target=one) for _ in range(2)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()

    one()  # warm up
    # Whether two cores are free at all: rayon's own speed-up on the same work (a busy machine gives none).
    rayon = timed(lambda: kinseg.render_masks(q1, q2, camera=cam, num_threads=1)) / timed(
        lambda: kinseg.render_masks(q1, q2, camera=cam, num_threads=2)
    )
    # Best of three; two threads on two cores take about half the sequential time.
    speedups = []
    for _ in range(3):
        speedups.append(timed(sequential) / timed(threaded))
        if speedups[-1] > 1.4:
            break
    assert len(results) == 1 + 2 * 2 * len(speedups)
    for r in results:
        np.testing.assert_array_equal(r, want)
    print(f"two Python threads vs one after the other: {max(speedups):.2f}x (rayon, 2 threads: {rayon:.2f}x)")
    if os.environ.get("KINSEG_TIMING_TESTS") == "1":
        if rayon < 1.3:
            pytest.skip(f"no second core free (rayon's own speed-up is {rayon:.2f}x)")
        assert max(speedups) > 1.3, speedups
