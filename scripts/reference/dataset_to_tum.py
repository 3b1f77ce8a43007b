"""Writes a cotnav dataset v1 folder in the TUM RGB-D benchmark layout (numpy and PIL only).

rgb/<stamp>.png and depth/<stamp>.png (16-bit, 5000 units per metre, or FACTOR), rgb.txt and depth.txt
(`timestamp file`), groundtruth.txt (camera poses world_T_camera = world_T_base * base_T_camera at
every trajectory sample, `timestamp tx ty tz qx qy qz qw`), and power.csv copied beside them: the
independent writer behind the `cotnav ingest tum` test.

Usage: dataset_to_tum.py DATASET OUT [FACTOR] [--distort=K1,K2,P1,P2,K3 OPENCV_DIR]

--distort writes the images a camera with the dataset's K and that plumb_bob distortion takes,
as a freiburg1 or freiburg2 camera's are (lens.py, OpenCV), and OpenCV's rectification of them
in OPENCV_DIR as <id>.png and <id>-depth.png (millimetres), with the raw colour as <id>-raw.png.
"""

import csv
import shutil
import sys
import tomllib
from pathlib import Path

import numpy as np
from PIL import Image

from lens import Lens


def quat_mul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def rotate(q, v):
    qv = np.array([v[0], v[1], v[2], 0.0])
    conj = np.array([-q[0], -q[1], -q[2], q[3]])
    return quat_mul(quat_mul(q, qv), conj)[:3]


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--distort=")]
    distort = [a.split("=", 1)[1] for a in sys.argv[1:] if a.startswith("--distort=")]
    if distort:
        distort, reference = [float(v) for v in distort[0].split(",")], Path(args.pop())
    root, out = Path(args[0]), Path(args[1])
    factor = float(args[2]) if len(args) > 2 else 5000.0
    lens = None
    (out / "rgb").mkdir(parents=True)
    (out / "depth").mkdir()
    spec = tomllib.loads((root / "dataset.toml").read_text())
    mount = spec["camera"]["base_T_camera"]
    t_bc, q_bc = np.array(mount["translation"]), np.array(mount["quaternion_xyzw"])
    scale = spec["camera"]["depth_scale"]
    with open(root / "keyframes.csv", newline="") as f:
        keyframes = list(csv.DictReader(f))
    rgb_lines, depth_lines = ["# color images"], ["# depth maps"]
    for k in keyframes:
        stamp = k["timestamp"]
        rgb = np.asarray(Image.open(root / k["rgb"]).convert("RGB"))
        raw = np.asarray(Image.open(root / k["depth"]))
        if distort:
            lens = lens or Lens(spec["camera"], rgb.shape[:2], distort)
            rgb = lens.distort(rgb, k["id"], reference, raw)
            raw = lens.raw_depth
        Image.fromarray(rgb).save(out / "rgb" / f"{stamp}.png")
        raw = raw.astype(np.float64)
        tum = np.round(raw * scale * factor).clip(0, 65535).astype(np.uint16)
        Image.fromarray(tum).save(out / "depth" / f"{stamp}.png")
        rgb_lines.append(f"{stamp} rgb/{stamp}.png")
        depth_lines.append(f"{stamp} depth/{stamp}.png")
    (out / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (out / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    with open(root / "trajectory.csv", newline="") as f:
        for r in csv.DictReader(f):
            t_wb = np.array([float(r["tx"]), float(r["ty"]), float(r["tz"])])
            q_wb = np.array([float(r["qx"]), float(r["qy"]), float(r["qz"]), float(r["qw"])])
            t = t_wb + rotate(q_wb, t_bc)
            q = quat_mul(q_wb, q_bc)
            lines.append(r["timestamp"] + " " + " ".join(repr(float(v)) for v in [*t, *q]))
    (out / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    shutil.copy(root / "power.csv", out / "power.csv")


if __name__ == "__main__":
    main()
