"""Projection speed of CameraArray (torch and numpy) against a per-camera cv2.projectPoints loop.

Usage: .venv/bin/python scripts/bench_cameras.py [--points 27000] [--repeats 50]
Prints milliseconds per call of projecting N world points into the 8 TotalCapture-rig
cameras (with k1 distortion, pixels + depth + masks), and the speed-up over the baseline
measured in the same run.
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np
import torch

from synthcap.cameras import CameraArray, load_rig
from synthcap.host import describe, load_line, mean_call_ms


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=27000)
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    print(describe())
    cams = load_rig("totalcapture", 480, 270)
    arr = CameraArray.from_cameras(cams)
    pts = np.random.default_rng(0).uniform([-1, -1, 0], [1, 1, 2], (args.points, 3))
    pts_t32 = torch.from_numpy(pts).float()
    pts_t64 = torch.from_numpy(pts)
    rvecs = [cv2.Rodrigues(c.R)[0] for c in cams]

    def baseline():
        for c, rvec in zip(cams, rvecs):
            cv2.projectPoints(pts, rvec, c.t, c.K, np.array([c.k1, 0.0, 0.0, 0.0]))

    base = mean_call_ms(baseline, args.repeats)
    print(f"{args.points} points x {len(cams)} cameras, torch threads {torch.get_num_threads()}")
    print(f"  baseline cv2.projectPoints loop  {base:8.3f} ms")
    for label, fn in [
        ("CameraArray numpy float64", lambda: arr.project(pts)),
        ("CameraArray torch float64", lambda: arr.project(pts_t64)),
        ("CameraArray torch float32", lambda: arr.project(pts_t32)),
    ]:
        ms = mean_call_ms(fn, args.repeats)
        print(f"  {label:32s} {ms:8.3f} ms   {base / ms:5.2f}x baseline")
    print(load_line())


if __name__ == "__main__":
    main()
