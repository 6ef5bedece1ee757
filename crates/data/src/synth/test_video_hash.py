#!/usr/bin/env python3
"""The reference value of `tests.rs`'s `test_videos_are_the_generators_before_training_variation`.

Usage: test_video_hash.py DATASET VIDEO FRAMES

DATASET was written by the generator as it was before training videos got tool tints, gloss and tissue covers
(commit 251af58), with `kinseg synth --out DATASET --videos 3 --frames 3 --seed 21 --size 96x80`; VIDEO is its
test video (video03). Prints the FNV-1a 64 hash (hex) of, in this order: for each frame the decoded pixels of
frames/, ground_truth/ and simulation/ (PNG decoded here with zlib, independently of the `image` crate), then the
bytes of the video's text files (manifest.toml is left out: it is the whole dataset's, and other fields may join it).
Standard library only.
"""

import os
import struct
import sys
import zlib

TEXT_FILES = [
    "meta.csv",
    "kinematics/psm1.txt",
    "kinematics/psm2.txt",
    "kinematics/ecm.txt",
    "rig.toml",
    "rig_true.toml",
    "camera.toml",
]


def png_pixels(path):
    """Decoded 8-bit gray or RGB pixels (non-interlaced), row-major, channels interleaved."""
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    pos, idat, width, height, channels = 8, b"", 0, 0, 0
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            width, height, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert depth == 8 and interlace == 0 and colour in (0, 2), (path, depth, colour)
            channels = 1 if colour == 0 else 3
        elif kind == b"IDAT":
            idat += body
    raw = zlib.decompress(idat)
    stride = width * channels
    out = bytearray()
    prev = bytearray(stride)
    for y in range(height):
        ftype = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b = prev[i]
            c = prev[i - channels] if i >= channels else 0
            if ftype == 1:
                line[i] = (line[i] + a) & 255
            elif ftype == 2:
                line[i] = (line[i] + b) & 255
            elif ftype == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif ftype == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[i] = (line[i] + pred) & 255
            else:
                assert ftype == 0, (path, ftype)
        out += line
        prev = line
    return bytes(out)


def fnv1a64(chunks):
    h = 0xCBF29CE484222325
    for chunk in chunks:
        for byte in chunk:
            h ^= byte
            h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def main():
    dataset, video, frames = sys.argv[1], sys.argv[2], int(sys.argv[3])
    chunks = []
    for f in range(frames):
        for folder in ("frames", "ground_truth", "simulation"):
            chunks.append(png_pixels(os.path.join(dataset, video, folder, f"{f:03}.png")))
    for name in TEXT_FILES:
        chunks.append(open(os.path.join(dataset, video, name), "rb").read())
    print(f"{fnv1a64(chunks):#018x}")


if __name__ == "__main__":
    main()
