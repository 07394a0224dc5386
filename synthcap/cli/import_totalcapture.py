"""``synthcap import-totalcapture ROOT --out CACHE``: the real dataset cached as HDF5 takes.

The parser only: the job is :func:`synthcap.datasets.totalcapture.cli.run_import`, imported when the command runs."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from synthcap.datasets.totalcapture.options import IMU_CALIBRATIONS, MATTE_SOURCES, TotalCaptureOptions
from synthcap.vision.grid_keys import RESOLUTION_RANGE, SIZE_RANGE


def _cameras(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(c) for c in text.split(",") if c.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"--cameras: comma-separated camera numbers (1-based), got {text!r}") from None


def _offset(text: str) -> tuple[str, int]:
    key, sep, value = text.partition("=")
    try:
        return key.strip(), int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--offset: expected TAKE[.STREAM]=FRAMES (s1_walking2.video=3), got {text!r}") from None


class _Defaults:
    """The option defaults, read from the dataclass fields (building an instance would import
    the semantic-channel code just to list the parser's defaults)."""

    def __getattr__(self, name: str):
        f = TotalCaptureOptions.__dataclass_fields__[name]
        return f.default_factory() if f.default is dataclasses.MISSING else f.default


def add_import_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``import-totalcapture`` to the ``synthcap`` subcommands.

    Args:
        subparsers: the ``synthcap`` parser's subcommands.

    Returns:
        The new subcommand's parser (its ``func`` runs the import).
    """
    p = subparsers.add_parser(
        "import-totalcapture",
        help="read the TotalCapture dataset (either layout) into a cache of HDF5 takes",
        description="Discover the TotalCapture sequences under ROOT (as distributed: S1/video, S1/mattes, S1/vicon, "
        "S1/imu, S1/gyro_mag and calibration.cal at the root; or one folder per sequence, s1/walking2/), "
        "report what is missing, and write one HDF5 take per sequence to --out (mattes, semantic channels, "
        "IMU, ground truth, optional PVH), the same schema as synthetic takes. A rerun reuses files whose "
        "options match.",
    )
    d = _Defaults()
    p.add_argument("root", type=Path, help="the dataset root")
    p.add_argument("--out", type=Path, default=None, help="cache folder for the take files (not needed with --list)")
    p.add_argument("--sequences", nargs="+", metavar="SEQ", help="e.g. s1_walking2 S4/acting3 (default: all complete)")
    p.add_argument("--list", action="store_true", help="only list the sequences found and what is missing")
    p.add_argument("--cameras", type=_cameras, default=d.cameras, help="comma-separated camera numbers, e.g. 1,3,5,7 (default: all)")
    p.add_argument("--matte", choices=MATTE_SOURCES, default=d.matte, help="the dataset's mattes or background subtraction")
    p.add_argument("--matte-snap", type=float, default=d.matte_snap, help="snap provided mattes within this of 0/1")
    p.add_argument("--clean-plate", default=d.clean_plate, help="folder of cam<k>.png or plates .npz (default: per-pixel median)")
    p.add_argument("--plate-samples", type=int, default=d.plate_samples, help="frames the estimated clean plate is the median of")
    p.add_argument("--subtraction-threshold", type=float, default=d.subtraction_threshold, help="HSV distance threshold")
    p.add_argument("--subtraction-presmooth", type=float, default=d.subtraction_presmooth, help="Gaussian pre-smoothing, px")
    p.add_argument("--detections", default=d.detections, help="OpenPose folder (one sub-folder per camera) or .npz")
    p.add_argument("--semantic-mode", default=d.semantic_mode, help="semantic channel mode (as synthetic takes)")
    p.add_argument("--semantic-missing", choices=("zero", "abstain"), default=d.semantic_missing,
                   help="a camera that misses a joint: zero its channel, or abstain (as [vision] semantic_missing)")
    p.add_argument("--semantic-sigma", type=float, default=d.semantic_sigma,
                   help="belief width factor (as [vision] semantic_sigma; match the synthetic pretraining data)")
    p.add_argument("--imu-calibration", choices=IMU_CALIBRATIONS, default=d.imu_calibration,
                   help="the dataset's calib_imu files, or estimate one reference rotation for all sensors and an "
                   "offset per sensor from the Vicon and IMU orientations of a window of motion")
    p.add_argument("--calibration-start", type=int, default=d.calibration_start,
                   help="first frame of the estimate's window (default 0)")
    p.add_argument("--calibration-frames", type=int, default=d.calibration_frames,
                   help="frames of the estimate's window (default 600: 10 s)")
    p.add_argument("--frame-step", type=int, default=d.frame_step, help="keep every n-th frame")
    p.add_argument("--max-frames", type=int, default=d.max_frames, help="at most this many frames per take (0: all)")
    p.add_argument("--offset", type=_offset, action="append", default=[], metavar="TAKE[.STREAM]=N",
                   help="drop N frames at the start of a stream (video, vicon, imu) of a take; repeatable")
    p.add_argument("--width", type=int, default=d.width, help="output image width (0: native 1920); cameras scaled")
    p.add_argument("--no-pvh", dest="pvh", action="store_false", help="do not store the PVH of each frame")
    p.add_argument("--pvh-resolution", type=int, default=d.pvh_resolution,
                   help=f"voxels per axis of the PVH grid, {RESOLUTION_RANGE[0]} to {RESOLUTION_RANGE[1]} (default "
                   f"{d.pvh_resolution}; as [output] pvh_resolution: a convnet needs its training takes' grid)")
    p.add_argument("--pvh-size", type=float, default=d.pvh_size,
                   help=f"edge of the PVH's cubic volume in metres, {SIZE_RANGE[0]:g} to {SIZE_RANGE[1]:g} (default "
                   f"{d.pvh_size:g}; as [output] pvh_size)")
    p.add_argument("--rgb", action="store_true", help="also store the RGB frames")
    p.add_argument("--overwrite", action="store_true", help="rewrite files even when their options match")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap import-totalcapture`` with the parsed ``args`` (:func:`synthcap.datasets.totalcapture.cli.run_import`); returns its exit status."""
    from synthcap.datasets.totalcapture.cli import run_import  # deferred: the reader and the cache load torch, cv2 and h5py

    return run_import(args)
