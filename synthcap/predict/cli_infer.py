"""``synthcap infer TAKES --checkpoint CKPT --out predictions.npz``: the whole pipeline
streamed frame by frame over take files (:func:`run_infer`; its parser is
:mod:`synthcap.cli.infer`).

Writes one predictions ``.npz`` per row (take name -> ``(T, J, 3)`` world metres and the
take's trust, ``<take>/valid`` and ``<take>/confidence`` ``(T, J)``: the format ``synthcap
evaluate --predictions NAME=FILE`` reads): with one row, ``--out`` itself; with several,
``<out stem>_<row>.npz`` beside it (e.g. ``predictions_dense_fusion.npz``).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from synthcap.data.hdf5_take import open_take, take_paths
from synthcap.errors import ConfigError
from synthcap.predict.pipeline import ROWS, PipelineCheckpoints, PosePipeline, row_file_name, write_predictions
from synthcap.predict.speed import NET_PARTS, check_speed_options, speed_up
from synthcap.predict.vision_process import VisionProcess, parts_left_here
from synthcap.validity import concatenate



def run_infer(args: argparse.Namespace) -> int:
    """``synthcap infer``: stream every take of ``args.takes`` through the pipeline and write
    each row's joints (world metres) and trust as ``--predictions`` files.

    Args:
        args: the parsed ``infer`` options.

    Returns:
        0 (the exit status).

    Raises:
        ConfigError: bad options (``--imu-in-worker`` without ``--vision-process``, a speed
            option refused, an unknown row).
        InputFormatError: a bad checkpoint chain or take file.
    """
    if args.imu_in_worker and not args.vision_process:
        raise ConfigError("--imu-in-worker goes with --vision-process")
    paths = take_paths(args.takes)
    checkpoints = PipelineCheckpoints.from_checkpoint(args.checkpoint)
    solve = checkpoints.solve
    if args.prior is not None:
        solve = dataclasses.replace(solve, prior=args.prior)
    if args.solve is not None:
        solve = dataclasses.replace(solve, method=args.solve)
    pipeline = PosePipeline.load(dataclasses.replace(checkpoints, solve=solve), args.device)
    rows = select_rows(pipeline.rows, args.rows)
    if rows != pipeline.rows:  # run only the parts the rows need
        pipeline = PosePipeline(pipeline.checkpoints, pipeline.nets, pipeline.device, rows)
    plain = pipeline.nets
    worker = args.vision_process and plain.pvh_net is not None
    threads = args.threads or (1 if worker else 0)
    if threads:
        torch.set_num_threads(threads)
    check_speed_options(plain, args.speed)  # every net, wherever it runs: refused before anything starts
    if args.speed:  # with a vision process, only to the nets left here (the worker converts its own)
        parts = parts_left_here(args.imu_in_worker) if worker else NET_PARTS
        pipeline = PosePipeline(pipeline.checkpoints, speed_up(plain, args.speed, parts), pipeline.device, rows)
    pipeline.parallel = args.parallel
    with contextlib.ExitStack() as stack:
        if worker:
            pipeline.vision_process = stack.enter_context(
                VisionProcess(plain, args.speed, threads or 1, imu=args.imu_in_worker))
        per_row: dict[str, dict] = {row: {} for row in rows}
        trust: dict[str, dict] = {row: {} for row in rows}
        for path in paths:
            with open_take(path) as take:
                frames, flags = [], []
                for frame in tqdm(pipeline.stream(take), total=take.num_frames, desc=take.info.name, unit="frame",
                                  disable=args.no_progress):
                    frames.append(frame)
                    flags.append(pipeline.last_trust)
                for row in rows:
                    per_row[row][take.info.name] = _stack(frames, row)
                    trust[row][take.info.name] = concatenate([f[row] for f in flags])
    outputs = output_paths(args.out, rows)
    for row in rows:
        write_predictions(outputs[row], per_row[row], trust[row])
        print(f"{row:16s} {len(per_row[row])} take(s) -> {outputs[row]}")
    return 0


def _stack(frames: list[dict], row: str):
    return np.stack([f[row] for f in frames])


def select_rows(available: tuple[str, ...], wanted: list[str] | None) -> tuple[str, ...]:
    """The rows asked for, in pipeline order.

    Args:
        available: the rows the checkpoints give, in pipeline order.
        wanted: row names or file slugs (any case); None or empty: every available row.

    Returns:
        The chosen rows, in the order of ``available``.

    Raises:
        ConfigError: an unknown row, or one the checkpoints cannot give.
    """
    if not wanted:
        return available
    keys = {k: r for r in ROWS for k in (r.lower(), row_file_name(r))}
    chosen = []
    for name in wanted:
        row = keys.get(name.lower()) or keys.get(row_file_name(name))
        if row is None:
            raise ConfigError(f"--rows: unknown row {name!r}; rows: {', '.join(ROWS)}")
        if row not in available:
            raise ConfigError(f"--rows: {row!r} needs checkpoints this one does not reach; available: {', '.join(available)}")
        chosen.append(row)
    return tuple(r for r in available if r in chosen)


def output_paths(out: Path, rows: tuple[str, ...]) -> dict[str, Path]:
    """Where each row's predictions go.

    Args:
        out: the ``--out`` ``.npz`` path.
        rows: the rows written.

    Returns:
        Row -> path: ``out`` itself for a single row, else ``<stem>_<row slug>.npz`` beside it.
    """
    if len(rows) == 1:
        return {rows[0]: out}
    return {row: out.with_name(f"{out.stem}_{row_file_name(row)}.npz") for row in rows}
