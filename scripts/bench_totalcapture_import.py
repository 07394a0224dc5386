"""Benchmark: importing a TotalCapture-sized sequence vs decoding its videos alone, same run.

The sequence: a synthetic take (procedural walk, ``--frames`` frames) exported in the
distributed layout, whose matte videos are then replaced by full-size 1920 x 1080 mp4v
videos of a moving ellipse and whose ``calibration.cal`` by the same cameras at that size,
so every file has the real dataset's size and kind.

Baseline: decoding the 8 matte videos frame by frame at native size, one after another
(``cv2.VideoCapture.read``, nothing else). Measured: ``import_totalcapture`` of the
sequence into a fresh cache (provided mattes, ``--width`` output, no PVH; then with the
PVH), i.e. decode + resize + IMU / Vicon parsing + HDF5 writing. Printed: frames per
second and the ratio import / decode.

    MUJOCO_GL=egl .venv/bin/python scripts/bench_totalcapture_import.py --frames 60 --width 480
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from synthcap.cameras import format_calibration, read_calibration  # noqa: E402
from synthcap.datasets.totalcapture.export import export_totalcapture  # noqa: E402
from synthcap.data.hdf5_take import write_take  # noqa: E402
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer  # noqa: E402
from synthcap.datasets.totalcapture import TotalCaptureOptions, import_totalcapture  # noqa: E402
from synthcap.host import describe, load_line  # noqa: E402

FULL = (1920, 1080)


def build(root: Path, frames: int) -> Path:
    spec = TakeSpec(name="bench", motion="procedural:walk?seconds=4&seed=1", seed=0, width=64, height_px=36,
                    frames=(0, frames), detector="none", store_rgb=True)  # fmt: skip
    with TakeSynthesizer(spec) as synth:
        take = write_take(root / "bench.h5", synth)
    out = root / "tc"
    export_totalcapture(take, out, subject="S1")
    cams = [c.scaled(*FULL) for c in read_calibration(out / "calibration.cal")]
    (out / "calibration.cal").write_text(format_calibration(cams))
    for path in sorted((out / "S1" / "mattes" / "walking1").glob("*.mp4")):
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 60.0, FULL)
        for t in range(frames):
            image = np.zeros((FULL[1], FULL[0], 3), np.uint8)
            cv2.ellipse(image, (600 + 8 * t, 540), (120, 380), 0, 0, 360, (255, 255, 255), -1)
            writer.write(image)
        writer.release()
    return out


def decode_only(out: Path) -> int:
    n = 0
    for path in sorted((out / "S1" / "mattes" / "walking1").glob("*.mp4")):
        cap = cv2.VideoCapture(str(path))
        while cap.read()[0]:
            n += 1
        cap.release()
    return n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--width", type=int, default=480)
    args = parser.parse_args()
    print(describe())
    with tempfile.TemporaryDirectory() as tmp:
        out = build(Path(tmp), args.frames)
        t0 = time.perf_counter()
        decoded = decode_only(out)
        t_decode = time.perf_counter() - t0
        timings = {}
        for pvh in (False, True):
            options = TotalCaptureOptions(width=args.width, pvh=pvh)
            t0 = time.perf_counter()
            import_totalcapture(out, Path(tmp) / f"cache_{pvh}", ["s1_walking1"], options, progress=False)
            timings[pvh] = time.perf_counter() - t0
    per_take = decoded / 8
    print(f"decode only : {decoded} frames of 1920x1080 (8 views x {per_take:.0f}) in {t_decode:.2f} s "
          f"= {per_take / t_decode:.1f} take frames/s")
    for pvh, t in timings.items():
        print(f"import{' + PVH' if pvh else '      '}: {per_take / t:.1f} take frames/s (8 views, width {args.width}), "
              f"ratio import / decode = {t / t_decode:.2f}")
    print(load_line())


if __name__ == "__main__":
    main()
