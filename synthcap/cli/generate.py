"""``synthcap generate [CONFIG]``: a synthetic dataset, one HDF5 file per take.

The parser only: the job is :func:`synthcap.synth.generate_cli.run_generate`, imported when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_generate_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``synthcap generate [config.toml]`` to ``subparsers`` (``func``: :func:`run`)
    and return its parser."""
    p = subparsers.add_parser(
        "generate",
        help="generate a synthetic dataset (one HDF5 file per take) from a TOML or YAML config",
        description="Plan the takes of a config (motions x body shapes x rigs x noise presets), make "
        "this shard's missing ones in parallel worker processes and write one HDF5 file per take plus "
        "index.json. Reruns keep complete takes made from the same inputs (spec, asset contents, synthcap "
        "version: one digest) and remake the others, saying which input changed. Without a config, the built-in default (procedural "
        "walking) is used; training/generate_default.toml documents every key.",
    )
    p.add_argument("config", nargs="?", type=Path, default=None, help="generator config (TOML or YAML)")
    p.add_argument("--out", type=Path, default=None, help="output folder (default: the config's output.dir)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: available cores)")
    p.add_argument("--shard", default="0/1", help="i/N: make only takes with index %% N == i (cluster array jobs)")
    p.add_argument("--strict", action="store_true", help="stop at the first take whose motion fails to import")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--contact-sheets", action="store_true", help="also write <take>.png contact sheets")
    p.add_argument("--imu-from", type=Path, default=None, metavar="DONOR_DIR",
                   help="a folder of takes of the same config but for the [imu] settings: a take whose namesake there "
                   "differs only in its IMU preset (by its recorded spec and inputs) is made from it, its renders, mattes, "
                   "detections and PVH copied and its IMUs simulated anew (the same file, in seconds); the others are "
                   "made in full and the summary says why")
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="auto|ADDRESS",
                   help="spread the takes over Ray tasks (one shard each, --workers CPUs): a local Ray instance "
                   "(--ray alone), the cluster this machine joined (auto) or one at ADDRESS; the output folder must "
                   "be on a file system every node sees")
    p.add_argument("--ray-shards", type=int, default=None, help="shards (Ray tasks) of --ray (default: the cluster's "
                   "CPUs / --workers)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap generate`` with the parsed ``args`` (:func:`synthcap.synth.generate_cli.run_generate`); returns its exit status."""
    from synthcap.synth.generate_cli import run_generate  # deferred: the generator loads mujoco, h5py and the simulator

    return run_generate(args)
