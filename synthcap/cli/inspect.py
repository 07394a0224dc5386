"""``synthcap inspect TAKE.h5``: a take file's schema and a contact sheet PNG.

The parser only: the job is :func:`synthcap.data.inspect_take.run_inspect`, imported when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_inspect_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``synthcap inspect <take.h5> [--frame N] [--out PNG]`` to ``subparsers`` (``func``: :func:`run`) and return its parser."""
    p = subparsers.add_parser(
        "inspect",
        help="print a take file's schema summary and write a contact sheet PNG of one frame",
        description="Print the attributes and datasets (shape, dtype, chunks, compression) of a synthcap "
        "HDF5 take and write a contact sheet: per view the matte with the projected ground-truth "
        "skeleton, the semantic channels, RGB / labels if stored, and the IMU traces over the take.",
    )
    p.add_argument("take", type=Path, help="take file (.h5)")
    p.add_argument("--frame", type=int, default=None, help="frame to show (default: the middle one)")
    p.add_argument("--out", type=Path, default=None, help="PNG path (default: <take>.png beside it)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap inspect`` with the parsed ``args`` (:func:`synthcap.data.inspect_take.run_inspect`); returns its exit status."""
    from synthcap.data.inspect_take import run_inspect  # deferred: h5py and matplotlib are heavy

    return run_inspect(args)
