"""``synthcap sweep SPEC.toml --out DIR [--ray auto|ADDRESS] [--processes] [--cpus N]``: run a
robustness / ablation sweep (:mod:`synthcap.sweep`) and write its CSV, tables and plots.

Engines: no flag starts a local Ray instance on this machine (``--cpus``: its size, default
the available cores); ``--ray auto`` joins the Ray cluster this machine belongs to (``ray start``),
``--ray HOST:PORT`` / ``ray://HOST:PORT`` a given one; ``--processes`` runs the jobs in plain
processes of this machine, without Ray.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from synthcap.sweep.cells import data_jobs, plan
from synthcap.job_engine import Engine
from synthcap.sweep.run import run_sweep
from synthcap.sweep.spec import load_spec


def add_engine_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--ray``, ``--processes``, ``--cpus`` to the parser ``p`` (shared by ``sweep`` and ``generate --ray``)."""
    p.add_argument("--ray", default=None, metavar="auto|ADDRESS", help="run on an existing Ray cluster: 'auto' (the one "
                   "this machine joined with 'ray start') or its address (HOST:PORT, ray://HOST:PORT); default: a local "
                   "Ray instance on this machine")
    p.add_argument("--processes", action="store_true", help="plain processes on this machine instead of Ray")
    p.add_argument("--cpus", type=int, default=None, help="CPUs of the local Ray instance or process pool "
                   "(default: the available cores)")


def engine_from_args(args: argparse.Namespace):
    """The :class:`~synthcap.job_engine.Engine` the parsed ``args`` ask for (``--ray``, ``--processes``, ``--cpus``)."""
    return Engine(address=args.ray, processes=args.processes, num_cpus=args.cpus)


def add_sweep_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``sweep`` subcommand (sets ``func``) to ``subparsers``; returns its parser."""
    p = subparsers.add_parser(
        "sweep", help="run a sweep (one or two axes x seeds) of generate -> predict -> evaluate (or retrain) cells "
        "on Ray: CSV, paper-layout tables, plots",
        description="Run the cells of a sweep spec (training/sweeps/*.toml): for each value of one or two axes (IMU "
        "drift, magnetic disturbance, dropouts, time offset, occluders, matte faults, detector, miss rate, cameras, "
        "voxels, training-data fraction, look-back, take length) and seed, generate the test takes, retrain the "
        "stages the value touches (the checkpoint provenance skips the unchanged ones), predict the rows and "
        "evaluate them. Each cell is a Ray task (or a process) with its CPUs / GPUs declared; a rerun continues a "
        "killed sweep. Writes DIR/results.csv (every cell), DIR/tables.md (the paper's Table 7/8/9 layout, absolute "
        "and relative to the base), DIR/plots/*.png.")
    p.add_argument("spec", type=Path, help="sweep spec (TOML or YAML)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    add_engine_arguments(p)
    p.add_argument("--dry-run", action="store_true", help="list the cells and data jobs, run nothing")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.set_defaults(func=run_sweep_command)
    return p


def run_sweep_command(args: argparse.Namespace) -> int:
    """``synthcap sweep`` with the parsed ``args`` (``--dry-run``: list the cells and data jobs only); returns 0."""
    spec = load_spec(args.spec)
    engine = engine_from_args(args)
    if args.dry_run:
        cells = plan(spec, args.out)
        for cell in cells:
            print(f"cell  {cell.id}  test takes {cell.test.folder}")
        for job in data_jobs(cells):
            print(f"data  {job.key}  -> {job.folder}")
        return 0
    run = run_sweep(spec, args.out, engine, progress=not args.no_progress)
    print(f"cells       {len(run.computed)} run, {len(run.kept)} kept, of {len(run.cells)}")
    print(f"time        {run.seconds:.1f} s")
    for path in run.files:
        print(f"wrote       {path}")
    return 0


__all__ = ["add_engine_arguments", "add_sweep_parser", "engine_from_args", "run_sweep_command"]
