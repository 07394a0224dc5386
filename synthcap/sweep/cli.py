"""``synthcap sweep SPEC.toml --out DIR [--ray [auto|ADDRESS]] [--processes] [--cpus N]``: run a
robustness / ablation sweep (:mod:`synthcap.sweep`) and write its CSV, tables and plots.

Engines: no flag (or ``--processes``) runs the jobs in plain processes of this machine (``--cpus``:
the pool's size, default the available cores); ``--ray`` alone starts a local Ray instance
instead, ``--ray auto`` joins the Ray cluster this machine belongs to (``ray start``), ``--ray
HOST:PORT`` / ``ray://HOST:PORT`` a given one. Plain processes are the local default because
a local Ray instance costs its start (seconds of its own processes' start-up on a small machine)
and runs the same takes slower there (``scripts/bench_sweep.py``, README "Benchmarks").

The job (:func:`run_sweep_command`); its parser is :mod:`synthcap.cli.sweep`.
"""

from __future__ import annotations

import argparse

from synthcap.errors import ConfigError
from synthcap.sweep.cells import data_jobs, plan
from synthcap.job_engine import Engine
from synthcap.sweep.run import run_sweep
from synthcap.sweep.spec import load_spec


def engine_from_args(args: argparse.Namespace) -> Engine:
    """The :class:`~synthcap.job_engine.Engine` the parsed ``args`` ask for: plain processes without
    ``--ray``; with it a local Ray instance (``--ray`` alone) or a cluster (``auto`` / an address).

    Raises:
        ConfigError: ``--ray`` and ``--processes`` together.
    """
    if args.ray is not None and args.processes:
        raise ConfigError("--processes runs plain processes on this machine: leave out --ray (or --processes)")
    if args.ray is None:
        return Engine(processes=True, num_cpus=args.cpus)
    return Engine(address=None if args.ray == "local" else args.ray, num_cpus=args.cpus)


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


__all__ = ["engine_from_args", "run_sweep_command"]
