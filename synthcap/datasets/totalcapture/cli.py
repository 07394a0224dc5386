"""``synthcap import-totalcapture ROOT --out CACHE [options]``: cache sequences as HDF5 takes.

The job (:func:`run_import`); its parser is :mod:`synthcap.cli.import_totalcapture`.
"""

from __future__ import annotations

import argparse

from synthcap.datasets.totalcapture.cache import import_totalcapture
from synthcap.datasets.totalcapture.layout import discover
from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.errors import ConfigError


def options_from_args(args: argparse.Namespace) -> TotalCaptureOptions:
    """The reader options given on an ``import-totalcapture`` command line.

    Args:
        args: the parsed command line of ``synthcap import-totalcapture`` (:func:`synthcap.cli.import_totalcapture.add_import_parser`).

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
        pvh_resolution=args.pvh_resolution, pvh_size=args.pvh_size,
    )  # fmt: skip


def run_import(args: argparse.Namespace) -> int:
    """Run ``synthcap import-totalcapture`` with the parsed ``args``: list (``--list``) or import the sequences; returns 0.

    Raises:
        ConfigError: no ``--out`` to import into, or an option out of range.
        InputFormatError: a bad file of the dataset.
    """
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


__all__ = ["options_from_args", "run_import"]
