"""``synthcap import-totalcapture ROOT --out CACHE [options]``: cache sequences as HDF5 takes."""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from synthcap.datasets.totalcapture.layout import discover
from synthcap.datasets.totalcapture.options import IMU_CALIBRATIONS, MATTE_SOURCES, TotalCaptureOptions
from synthcap.errors import ConfigError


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
    p.add_argument("--rgb", action="store_true", help="also store the RGB frames")
    p.add_argument("--overwrite", action="store_true", help="rewrite files even when their options match")
    p.set_defaults(func=_run_import)
    return p


def options_from_args(args: argparse.Namespace) -> TotalCaptureOptions:
    """The reader options given on an ``import-totalcapture`` command line.

    Args:
        args: the parsed command line of :func:`add_import_parser`'s subcommand.

    Returns:
        The validated options.

    Raises:
        ConfigError: an option is out of range (:class:`TotalCaptureOptions` checks them).
    """
    return TotalCaptureOptions(
        cameras=args.cameras, matte=args.matte, matte_snap=args.matte_snap, clean_plate=args.clean_plate, plate_samples=args.plate_samples,
        subtraction_threshold=args.subtraction_threshold, subtraction_presmooth=args.subtraction_presmooth,
        detections=args.detections,
        semantic_mode=args.semantic_mode, semantic_missing=args.semantic_missing, semantic_sigma=args.semantic_sigma,
        imu_calibration=args.imu_calibration, calibration_start=args.calibration_start,
        calibration_frames=args.calibration_frames, frame_step=args.frame_step, max_frames=args.max_frames,
        offsets=dict(args.offset), width=args.width, pvh=args.pvh, rgb=args.rgb,
    )  # fmt: skip


def _run_import(args: argparse.Namespace) -> int:
    # deferred: the cache loads torch, cv2 and h5py, and this module is on the CLI parser path
    from synthcap.datasets.totalcapture.cache import import_totalcapture

    index = discover(args.root)
    print(f"found       {len(index.sequences)} sequence(s) under {args.root} ({index.layout} layout)")
    for line in index.missing:
        print(f"missing     {line}")
    if args.list:
        for subject, sequence in index.sequences:
            kind = "IMU and Vicon only (no video: the IMU rows)" if index.sources[(subject, sequence)].imu_only else ""
            print(f"sequence    {subject} {sequence}" + (f"   {kind}" if kind else ""))
        return 0
    if args.out is None:
        raise ConfigError("import-totalcapture: --out CACHE is needed to import (only --list works without it)")
    options = options_from_args(args)
    if options.width == 0 and options.pvh:
        print("note        native 1920x1080 images: consider --width 480 to keep the cache small")
    paths = import_totalcapture(args.root, args.out, args.sequences, options, progress=True, overwrite=args.overwrite)
    for path in paths:
        print(f"take        {path}")
    print(f"wrote       {len(paths)} take file(s) under {args.out}")
    return 0


__all__ = ["add_import_parser", "options_from_args"]
