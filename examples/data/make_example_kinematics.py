#!/usr/bin/env python3
"""Writes the bundled example recording: psm1.txt, psm2.txt (7×N) and ecm.txt (4×N), the paper's matrix layout
(rows = joints, columns = time steps), N = 60 steps of 150 ms.

Smooth motions inside the in-view ranges of SPEC §2 (default rig, 720×576, 60° HFOV): PSM1 around
q = [0.75, 0, 0.16], PSM2 around q = [-0.65, -0.05, 0.16], jaws opening and closing, the ECM still.
Run: python3 make_example_kinematics.py (no dependencies).
"""
import math
import pathlib

N = 60
DT = 0.15


def psm(centre, phase):
    rows = [[] for _ in range(7)]
    for i in range(N):
        t = i * DT
        q = [
            centre[0] + 0.12 * math.sin(0.7 * t + phase),
            centre[1] + 0.15 * math.sin(0.5 * t + 2 * phase),
            centre[2] - 0.03 * (1 - math.cos(0.4 * t + phase)),
            0.6 * math.sin(0.3 * t + phase),
            0.5 * math.sin(0.9 * t + phase),
            0.4 * math.sin(1.1 * t + 3 * phase),
            0.5 + 0.45 * math.sin(1.3 * t + phase),
        ]
        for r, v in zip(rows, q):
            r.append(v)
    return rows


def write(name, rows, header):
    path = pathlib.Path(__file__).with_name(name)
    lines = [f"# {header}"] + [" ".join(f"{v:.6f}" for v in r) for r in rows]
    path.write_text("\n".join(lines) + "\n")


write("psm1.txt", psm([0.75, 0.0, 0.16], 0.0), "PSM1, 7 x 60 (yaw pitch insertion roll wrist_pitch wrist_yaw jaw)")
write("psm2.txt", psm([-0.65, -0.05, 0.16], 1.3), "PSM2, 7 x 60")
write("ecm.txt", [[0.0] * N, [0.0] * N, [0.0] * N, [0.0] * N], "ECM, 4 x 60 (yaw pitch insertion roll), still")
