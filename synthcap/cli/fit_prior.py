"""``synthcap fit-prior TAKES --out PRIOR.npz``: the IMU solve's PCA pose prior.

The parser only: the job is :func:`synthcap.solve.solved_files.run_fit_prior`, imported when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_fit_prior_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``fit-prior`` subcommand to ``subparsers`` (sets ``func``); returns its parser."""
    p = subparsers.add_parser(
        "fit-prior", help="fit the IMU solve's PCA pose prior on training takes",
        description="PCA of the local joint rotations of the training takes' motions (Malleson et al. "
        "2017), keeping the components that explain --variance; written as .npz for solve-imu --prior.")
    p.add_argument("takes", type=Path, help="folder of training take files (*.h5)")
    p.add_argument("--out", type=Path, required=True, help="prior file (.npz)")
    p.add_argument("--variance", type=float, default=0.95, help="fraction of the pose variance kept (default 0.95)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap fit-prior`` with the parsed ``args`` (:func:`synthcap.solve.solved_files.run_fit_prior`); returns its exit status."""
    from synthcap.solve.solved_files import run_fit_prior  # deferred: the solve package loads torch and scipy

    return run_fit_prior(args)
