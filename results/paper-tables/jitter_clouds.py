#!/usr/bin/env python3
"""Eval-time jitter stress: a copy of an sgdor dataset whose validation clouds carry Gaussian XYZ noise.

    jitter_clouds.py SRC DST SIGMA_M SEED

DST gets SRC's manifest.json and, per scene, symbolic links to SRC's files, except that every
validation scene's cloud.ply is rewritten with each point moved by N(0, SIGMA_M^2) per axis
(instance, class and shoot columns unchanged, so labels and organ identities stay those of the
clean scene). `sgdor eval DST --split val ...` then scores rankers on jittered input against the
clean ground truth. This is NOT the paper's Table III (which trains with 4 mm jitter and tests on
clean data); it stresses a model trained with 2 mm jitter at test time. Needs numpy only.
"""

import json
import os
import sys

import numpy as np

# The vertex layout sgdor writes (cloud/ply.rs); anything else is refused, not guessed.
HEADER_PROPERTIES = [
    b"property float x",
    b"property float y",
    b"property float z",
    b"property uint instance",
    b"property uchar class",
    b"property uchar shoot",
]
VERTEX = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("instance", "<u4"), ("class", "u1"), ("shoot", "u1")])


def jitter_cloud(src: str, dst: str, sigma: float, rng: np.random.Generator) -> None:
    data = open(src, "rb").read()
    end = data.find(b"end_header\n")
    if end < 0:
        sys.exit(f"error: {src}: no PLY end_header")
    header = data[: end + len(b"end_header\n")]
    lines = header.split(b"\n")
    if lines[0] != b"ply" or lines[1] != b"format binary_little_endian 1.0":
        sys.exit(f"error: {src}: not a binary little-endian PLY")
    counts = [ln for ln in lines if ln.startswith(b"element ")]
    props = [ln for ln in lines if ln.startswith(b"property ")]
    if len(counts) != 1 or not counts[0].startswith(b"element vertex ") or props != HEADER_PROPERTIES:
        sys.exit(f"error: {src}: unexpected PLY layout {counts} {props}")
    n = int(counts[0].split()[2])
    body = data[len(header) :]
    if len(body) != n * VERTEX.itemsize:
        sys.exit(f"error: {src}: {len(body)} bytes of vertices, expected {n * VERTEX.itemsize}")
    v = np.frombuffer(body, dtype=VERTEX).copy()
    for axis in ("x", "y", "z"):
        v[axis] += rng.normal(0.0, sigma, n).astype(np.float32)
    tmp = dst + ".tmp"
    with open(tmp, "wb") as f:
        f.write(header)
        f.write(v.tobytes())
    os.replace(tmp, dst)


def main() -> None:
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    src, dst, sigma, seed = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4])
    if not (0.0 <= sigma <= 0.05):
        sys.exit(f"error: SIGMA_M {sigma} outside [0, 0.05] m")
    manifest = json.load(open(os.path.join(src, "manifest.json")))
    val = set(manifest["split"]["val"])
    os.makedirs(os.path.join(dst, "scenes"), exist_ok=False)
    with open(os.path.join(dst, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=2)
    rng = np.random.default_rng(seed)
    for i in range(manifest["scenes"]):
        name = f"{i:05}"
        s, d = os.path.join(src, "scenes", name), os.path.join(dst, "scenes", name)
        os.makedirs(d)
        for file in sorted(os.listdir(s)):
            if file == "cloud.ply" and i in val:
                jitter_cloud(os.path.join(s, file), os.path.join(d, file), sigma, rng)
            else:
                os.symlink(os.path.abspath(os.path.join(s, file)), os.path.join(d, file))
    print(f"{dst}: {len(val)} validation clouds jittered with sigma {sigma} m (seed {seed})")


if __name__ == "__main__":
    main()
