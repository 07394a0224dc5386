"""``synthcap generate CONFIG --ray [auto|ADDRESS]``: a large dataset's shards as Ray tasks.

The takes are split as ``--shard i/N`` splits them (take ``k`` in shard ``k % N``), and shard
``i`` is one job of the job engine (:class:`~synthcap.job_engine.Engine`, as a sweep's cells) declaring the
``workers`` CPUs its generate pool uses, so a cluster runs ``N`` shards wherever it has CPUs.
Every node writes into the same output folder (a shared file system); each take file is
atomic and each shard resumable, so a rerun makes only what is missing. ``index.json`` is
rebuilt from every complete take at the end, with the shards' failed takes.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from synthcap.errors import ConfigError
from synthcap.job_engine import progress_bar, ray_bar_class
from synthcap.synth.generate import GenerateSummary, generate, write_index


def make_shard(config, out: str, shard: tuple[int, int], workers: int, strict: bool, ray_bars: bool,
               imu_from: str | None = None) -> dict[str, Any]:
    """Generate shard ``(i, N)`` of ``config`` into ``out`` (a job).

    Args:
        config: the generate config.
        out: the output folder.
        shard: ``(i, N)``, this shard of N.
        workers: the shard's worker processes (1: in this process).
        strict: stop at the first failed take.
        ray_bars: show Ray's progress bar.
        imu_from: a folder of donor takes (:func:`~synthcap.synth.generate.generate`'s ``imu_from``).

    Returns:
        The :class:`~synthcap.synth.generate.GenerateSummary` fields as a dict (all but
        ``seconds``).
    """
    summary = generate(config, out, workers, shard, strict, progress=ray_bars, bar=ray_bar_class() if ray_bars else None,
                       desc=f"shard {shard[0]}/{shard[1]}: ", in_process=workers == 1, imu_from=imu_from)
    return {"planned": summary.planned, "written": summary.written, "skipped": summary.skipped,
            "failed": summary.failed, "frames": summary.frames, "bytes": summary.bytes,
            "setup_cpu": summary.setup_cpu, "frames_cpu": summary.frames_cpu, "remade": summary.remade,
            "reused": summary.reused, "no_donor": summary.no_donor}


def generate_with_engine(config, out: str | Path, engine, shards: int | None = None, workers: int = 1,
                         strict: bool = False, progress: bool = True, imu_from: str | Path | None = None):
    """Every take of ``config`` made by ``shards`` jobs of ``workers`` CPUs on ``engine``
    (default: as many shards as the engine's CPUs hold).

    Args:
        config: the generate config.
        out: the output folder (its index is written once every shard is done).
        engine: the Ray or process engine, started here.
        shards: the number of jobs (None: the engine's CPUs // ``workers``).
        workers: worker processes per shard.
        strict: stop at the first failed take.
        progress: show the bar over the shards.
        imu_from: a folder of donor takes (:func:`~synthcap.synth.generate.generate`'s ``imu_from``).

    Returns:
        The :class:`~synthcap.synth.generate.GenerateSummary` of them all.

    Raises:
        ConfigError: ``workers`` or ``shards`` below 1.
        JobError: a shard failed.
    """
    if workers < 1 or (shards is not None and shards < 1):
        raise ConfigError(f"--workers and --ray-shards must be >= 1, got {workers} and {shards}")
    start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = GenerateSummary(imu_from="" if imu_from is None else str(imu_from))
    with engine:
        n = shards or max(1, engine.cpus // workers)
        for i in range(n):
            engine.submit(f"shard {i}/{n}", make_shard, config, str(out), (i, n), workers, strict, engine.uses_ray,
                          None if imu_from is None else str(imu_from), cpus=workers)
        bar = progress_bar(n, "shards", engine.uses_ray, progress)
        for _, part in engine.as_completed():
            summary.planned += part["planned"]
            for key in ("written", "skipped", "failed", "remade", "reused", "no_donor"):
                getattr(summary, key).extend(part[key])
            for key in ("frames", "bytes", "setup_cpu", "frames_cpu"):
                setattr(summary, key, getattr(summary, key) + part[key])
            bar.update(1)
        bar.close()
    write_index(out, [{"name": n_, "motion": m, "error": e} for n_, m, e in sorted(summary.failed)])
    summary.seconds = time.perf_counter() - start
    return summary


__all__ = ["generate_with_engine", "make_shard"]
