"""``synthcap export-totalcapture SOURCE OUT``: generated takes in TotalCapture's on-disk layout.

The parser only: the job is :func:`synthcap.datasets.totalcapture.export.run_export`, imported when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path

from synthcap.datasets.totalcapture.layout import LAYOUTS


def add_export_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``synthcap export-totalcapture <take or folder> <out> [--subject S1] [--layout distributed]``
    to ``subparsers`` and return its parser."""
    p = subparsers.add_parser(
        "export-totalcapture",
        help="write generated takes in TotalCapture's on-disk layout (videos, mattes, Vicon, IMU, calibration)",
        description="Export one take file or a generated folder as a TotalCapture subject: calibration.cal, "
        "per-camera RGB and matte mp4 videos, gt_skel_gbl_pos/ori.txt, Xsens .sensors and IMU calibration "
        "files. Takes need RGB stored (store_rgb) and must share one camera rig.",
    )
    p.add_argument("source", type=Path, help="a take .h5 file or a generated folder")
    p.add_argument("out", type=Path, help="output root (the TotalCapture dataset folder)")
    p.add_argument("--subject", default="S1", help="subject id the takes are written as (S<n>)")
    p.add_argument("--layout", default="distributed", choices=LAYOUTS, help="folder layout (see docs)")
    p.add_argument("--overwrite", action="store_true", help="replace files of an earlier export")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap export-totalcapture`` with the parsed ``args`` (:func:`synthcap.datasets.totalcapture.export.run_export`); returns its exit status."""
    from synthcap.datasets.totalcapture.export import run_export  # deferred: the exporter loads cv2, h5py and the motion code

    return run_export(args)
