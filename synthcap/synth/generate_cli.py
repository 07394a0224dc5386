"""``synthcap generate``'s job: :func:`run_generate` (its parser is :mod:`synthcap.cli.generate`).

Kept apart from :mod:`synthcap.synth.generate` so that the generator does not import the Ray sharding
(:mod:`synthcap.synth.shards`), which itself runs :func:`~synthcap.synth.generate.generate`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from synthcap.errors import SynthcapError

MAX_WORKERS = 256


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
    if args.imu_from is not None and not args.imu_from.is_dir():
        raise SynthcapError(f"--imu-from {args.imu_from}: no such folder of donor takes")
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
                                       args.ray_shards, args.workers or 1, args.strict, not args.no_progress,
                                       imu_from=args.imu_from)
    else:
        summary = generate(config, args.out, args.workers, shard, args.strict, not args.no_progress,
                           imu_from=args.imu_from)
    out = Path(args.out if args.out is not None else config.output.dir)
    for line in summary.lines():
        print(line)
    print(f"index       {out / INDEX_FILE}")
    if args.contact_sheets:
        for name in summary.written + summary.skipped:
            print(f"wrote       {write_take_contact_sheet(out / f'{name}.h5')}")
    return 0
