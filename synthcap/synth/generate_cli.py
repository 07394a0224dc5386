"""``synthcap generate``'s command line: :func:`add_generate_parser` and :func:`run_generate`.

Kept apart from :mod:`synthcap.synth.generate` so that building the CLI parser imports no
simulator, and so that the generator does not import the Ray sharding
(:mod:`synthcap.synth.shards`), which itself runs :func:`~synthcap.synth.generate.generate`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from synthcap.errors import SynthcapError

MAX_WORKERS = 256


def add_generate_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``synthcap generate [config.toml]`` to ``subparsers`` (``func``: :func:`run_generate`)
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
    p.add_argument("--ray", nargs="?", const="local", default=None, metavar="auto|ADDRESS",
                   help="spread the takes over Ray tasks (one shard each, --workers CPUs): a local Ray instance "
                   "(--ray alone), the cluster this machine joined (auto) or one at ADDRESS; the output folder must "
                   "be on a file system every node sees")
    p.add_argument("--ray-shards", type=int, default=None, help="shards (Ray tasks) of --ray (default: the cluster's "
                   "CPUs / --workers)")
    p.set_defaults(func=run_generate)
    return p


def run_generate(args: argparse.Namespace) -> int:
    """Run ``synthcap generate`` with the parsed ``args``: prints the summary; returns 0.

    Raises:
        SynthcapError: a bad ``--workers`` / ``--shard`` / ``--ray`` combination, an invalid
            config, or (``--strict``) the first take that fails.
    """
    # deferred: the generator loads mujoco, h5py and the simulator; building the parser must not
    from synthcap.data.hdf5_take import INDEX_FILE
    from synthcap.data.inspect_take import write_take_contact_sheet
    from synthcap.synth.generate import generate
    from synthcap.synth.generate_config import load_config, parse_shard

    config = load_config(args.config)
    shard = parse_shard(args.shard)
    if args.workers is not None and not 1 <= args.workers <= MAX_WORKERS:
        raise SynthcapError(f"--workers must lie in [1, {MAX_WORKERS}], got {args.workers}")
    if args.ray is not None:
        if shard != (0, 1):
            raise SynthcapError("--shard i/N (array jobs) and --ray (Ray tasks) are two ways to split a dataset: use one")
        from synthcap.job_engine import Engine  # deferred: only --ray needs the sweep engine
        from synthcap.synth.shards import generate_with_engine  # deferred: as the generator above

        engine = Engine(address=None if args.ray == "local" else args.ray)
        summary = generate_with_engine(config, args.out if args.out is not None else config.output.dir, engine,
                                       args.ray_shards, args.workers or 1, args.strict, not args.no_progress)
    else:
        summary = generate(config, args.out, args.workers, shard, args.strict, not args.no_progress)
    out = Path(args.out if args.out is not None else config.output.dir)
    for line in summary.lines():
        print(line)
    print(f"index       {out / INDEX_FILE}")
    if args.contact_sheets:
        for name in summary.written + summary.skipped:
            print(f"wrote       {write_take_contact_sheet(out / f'{name}.h5')}")
    return 0
