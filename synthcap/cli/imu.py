"""``synthcap imu SOURCE``: simulate the 13 Xsens-like IMUs of a motion, TotalCapture-format files."""

from __future__ import annotations

import argparse
from pathlib import Path

from synthcap.cli.options import check_options


def add_imu_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``imu`` to the ``synthcap`` subcommands ``sub`` (``func``: :func:`run`); returns its parser."""
    p = sub.add_parser(
        "imu",
        help="simulate the 13 Xsens-like IMUs of a motion and write TotalCapture-format IMU files",
        description="Replay a motion source (T-pose prepended for calibration), simulate the 13 IMUs "
        "with a noise preset (ideal, xsens, harsh or a TOML file), and write <stem>_Xsens.sensors, "
        "<stem>_Xsens_AuxFields.sensors, <stem>_calib_imu_ref.txt, <stem>_calib_imu_bone.txt and "
        "a PNG of the heading / tilt error per sensor.",
    )
    p.add_argument("source", help="motion file, folder or procedural:<kind>")
    p.add_argument("--out", type=Path, default=Path("out/imu"), help="output folder")
    p.add_argument("--stem", default="s1_synthetic1", help="file-name stem, TotalCapture style")
    p.add_argument("--preset", default="xsens", help="IMU error preset name or TOML file")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tpose-seconds", type=float, default=1.5, help="T-pose prepended for calibration")
    p.add_argument("--skip-frames", type=int, default=0, help="leading frames to drop after import (the CMU cgspeed BVH T-pose frame is already dropped by the reader)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap imu`` with the parsed ``args``: simulate, write the files, list them; returns 0.

    Raises:
        ConfigError: an option out of range (checked before anything is imported).
        SynthcapError: an unreadable motion source or preset.
    """
    check_options(args, "tpose_seconds", "skip_frames", "seed")
    from synthcap.imu.take import simulate_take  # deferred: matplotlib and scipy are heavy

    readings, paths = simulate_take(
        args.source, args.out, args.stem, args.preset, args.seed, args.tpose_seconds, args.skip_frames
    )
    valid = readings.valid.mean() * 100
    print(f"simulated   {len(readings.names)} IMUs x {readings.orientation.shape[0]} frames at {readings.fps:g} Hz ({valid:.1f}% valid)")
    for path in paths.values():
        print(f"wrote       {path}")
    return 0
