"""``synthcap sweep SPEC.toml --out DIR``: a robustness / ablation sweep in local processes or on Ray.

The parser only: the job is :func:`synthcap.sweep.cli.run_sweep_command`, imported when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_engine_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--ray``, ``--processes``, ``--cpus`` to the parser ``p`` (the engine of ``sweep``: :func:`synthcap.sweep.cli.engine_from_args` reads them)."""
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="auto|ADDRESS",
                   help="run the jobs on Ray: a local Ray instance on this machine (--ray alone), the cluster this "
                   "machine joined with 'ray start' (auto) or the one at ADDRESS (HOST:PORT, ray://HOST:PORT); "
                   "default: plain processes on this machine (no Ray to start: faster on a small machine)")
    p.add_argument("--processes", action="store_true", help="plain processes on this machine (the default without "
                   "--ray)")
    p.add_argument("--cpus", type=int, default=None, help="CPUs of the process pool or the local Ray instance "
                   "(default: the available cores)")


def add_sweep_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand (sets ``func``) to ``subparsers``; returns its parser."""
    p = subparsers.add_parser(
        "sweep", help="run a sweep (one or two axes x seeds) of generate -> predict -> evaluate (or retrain) cells "
        "in local processes or on Ray: CSV, paper-layout tables, plots",
        description="Run the cells of a sweep spec (training/sweeps/*.toml): for each value of one or two axes (IMU "
        "drift, magnetic disturbance, dropouts, time offset, occluders, matte faults, detector, miss rate, cameras, "
        "voxels, training-data fraction, look-back, take length) and seed, generate the test takes, retrain the "
        "stages the value touches (the checkpoint provenance skips the unchanged ones), predict the rows and "
        "evaluate them. Each take and cell is a job of a local process pool (or, with --ray, a Ray task) with its CPUs / GPUs declared; a rerun continues a "
        "killed sweep. Writes DIR/results.csv (every cell), DIR/tables.md (the paper's Table 7/8/9 layout, absolute "
        "and relative to the base), DIR/plots/*.png.")
    p.add_argument("spec", type=Path, help="sweep spec (TOML or YAML)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    add_engine_arguments(p)
    p.add_argument("--dry-run", action="store_true", help="list the cells and data jobs, run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap sweep`` with the parsed ``args`` (:func:`synthcap.sweep.cli.run_sweep_command`); returns its exit status."""
    from synthcap.sweep.cli import run_sweep_command  # deferred: the sweep loads ray, torch and the simulator

    return run_sweep_command(args)
