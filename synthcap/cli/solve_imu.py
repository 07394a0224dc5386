"""``synthcap solve-imu TAKES --out DIR``: the solved-IMU stream of a folder of takes.

The parser only: the job is :func:`synthcap.solve.solved_files.run_solve_imu`, imported when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path

from synthcap.cli.options import SOLVE_METHODS


# ---------------------------------------------------------------------------- commands
def add_solve_imu_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``solve-imu`` subcommand to ``subparsers`` (sets ``func``); returns its parser."""
    p = subparsers.add_parser(
        "solve-imu", help="solve the IMUs of a folder of takes into <take>.npz files (the solved-IMU stream)",
        description="Per take, the IMU kinematic solve (paper 3.4) from the take's readings and T-pose "
        "calibration: <take name>.npz with 'joints' (T, 21, 3) TC21 root-relative metres, the training "
        "data of imu_input = 'solved' and the 'Solved IMU' row, and 'valid' / 'confidence' (T, 21): False / "
        "below 1 where a sensor driving the joint had no usable sample. Files with the same settings are kept.")
    p.add_argument("takes", type=Path, help="folder of take files (*.h5) or one take")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--prior", default="", help="PCA pose prior .npz (synthcap fit-prior); default: none")
    p.add_argument("--method", default="full", choices=SOLVE_METHODS,
                   help="full energy E_R+E_A+E_PP+E_PD (default) or orientation-only (Eq. 10-11)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap solve-imu`` with the parsed ``args`` (:func:`synthcap.solve.solved_files.run_solve_imu`); returns its exit status."""
    from synthcap.solve.solved_files import run_solve_imu  # deferred: the solve package loads torch and scipy

    return run_solve_imu(args)
