#!/usr/bin/env python3
"""OpenCV reference for `kinseg groundtruth`: the same job, end to end, for the speed comparison.

For every PNG in FRAMES: imread, absdiff against the background, sum over the three channels, threshold
(strictly greater than T), imwrite a 0/255 PNG of the same name into OUT. Single process, as a user would write it.

    python3 opencv_groundtruth.py BACKGROUND.png FRAMES_DIR OUT_DIR [THRESHOLD]

Prints the wall time. Compare with:

    time kinseg groundtruth --background BACKGROUND.png --frames FRAMES_DIR --out OUT_DIR2 --threshold 90
"""
import os
import sys
import time

import cv2
import numpy as np


def main():
    bg_path, frames, out = sys.argv[1:4]
    threshold = int(sys.argv[4]) if len(sys.argv) > 4 else 90
    os.makedirs(out, exist_ok=True)
    start = time.perf_counter()
    bg = cv2.imread(bg_path, cv2.IMREAD_COLOR)
    names = sorted(n for n in os.listdir(frames) if n.lower().endswith(".png"))
    for name in names:
        frame = cv2.imread(os.path.join(frames, name), cv2.IMREAD_COLOR)
        diff = cv2.absdiff(frame, bg)
        l1 = diff.astype(np.uint16).sum(axis=2)
        mask = np.where(l1 > threshold, 255, 0).astype(np.uint8)
        cv2.imwrite(os.path.join(out, name), mask)
    elapsed = time.perf_counter() - start
    print(f"opencv {cv2.__version__}: {len(names)} frames in {elapsed:.2f} s ({len(names) / elapsed:.1f} frames/s)")


if __name__ == "__main__":
    main()
