"""The jobs of a sweep, each run by the engine (a Ray task or a pool process):

- :func:`make_take`: one take of a data job (:func:`synthcap.synth.generate.generate` of that
  take, in the job's process; resumable: a complete take is kept), its config written first by
  :func:`write_data_config`; :func:`index_takes` after the job's takes: its ``index.json``;
- :func:`prepare_base`: the base's training takes and recipe stages, when not yet made
  (as ``scripts/synthetic_benchmark.sh`` or the demo would make them);
- :func:`run_cell`: a cell: the stages it trains again (:mod:`synthcap.sweep.stages`), then
  ``predict-rows`` over its test takes (:func:`synthcap.eval.predict_rows.predict_rows`, the
  predictions files written as that command writes them) and ``evaluate``
  (:func:`synthcap.eval.evaluate.evaluate_folder`: tables, per-frame plots, overlays under
  ``<cell>/eval``), then ``result.json``.

Each job shows one progress bar (Ray's when it runs in a Ray worker).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from synthcap.assets import read_config_file
from synthcap.errors import ConfigError, SynthcapError
from synthcap.eval.predict_rows import predict_rows
from synthcap.sweep.cells import Cell, DataJob, base_stage_tables, base_takes_complete
from synthcap.job_engine import progress_bar, ray_bar_class
from synthcap.sweep.results import summarise, write_result
from synthcap.sweep.spec import TRI_CPM, SweepSpec
from synthcap.sweep.stages import (
    CellTraining, data_folders, stage_edits, stage_name, train_base, train_stages, under_root,
)
from synthcap.sweep.toml_write import write_toml


@dataclass(frozen=True)
class JobOptions:
    """cpus: generate workers and torch threads of a job (a take job: one); device: torch device of training
    (``cuda`` when the spec gives GPUs); ray_bars: Ray progress bars; progress: bars at all."""

    cpus: int = 2
    device: str = "cpu"
    ray_bars: bool = False
    progress: bool = True


def _threads(cpus: int) -> None:
    import torch  # deferred: torch is heavy (the sweep parser imports this module)

    torch.set_num_threads(max(1, cpus))
    torch.set_flush_denormal(True)  # sparse PVH products give subnormals (synthcap train does the same)


def write_data_config(job: DataJob) -> int:
    """Write the generate config of data job ``job`` (its ``config.toml``: ``synthcap generate``
    of that file makes the same takes) and return the number of takes it plans (run by the
    sweep's driver before it submits the job's takes, :func:`make_take`)."""
    from synthcap.synth.generate_config import load_config, plan_takes  # deferred: the simulator's assets

    path = write_toml(job.config_path, job.table, f"generate config of sweep data job {job.key}\n"
                      f"  synthcap generate {job.config_path} makes these takes")
    return len(plan_takes(load_config(path)))


def _as_a_generate_worker() -> None:
    """Put this process in the state of a ``synthcap generate`` pool worker before it makes a take:
    one torch thread, one llvmpipe thread (unless ``LP_NUM_THREADS`` is set), denormals kept (a
    cell job run before in the same worker flushes them; the takes must not depend on that)."""
    import torch  # deferred: torch is heavy (the sweep parser imports this module)

    os.environ.setdefault("LP_NUM_THREADS", "1")
    torch.set_num_threads(1)
    torch.set_flush_denormal(False)


def make_take(job: DataJob, take: int, takes: int, options: JobOptions) -> dict[str, Any]:
    """Make take ``take`` (take index, from 0) of the ``takes`` that data job ``job`` plans, in this
    process (a job of one CPU; its config written by :func:`write_data_config`): the take
    ``synthcap generate`` of the job's config makes, kept when complete and current, made from
    its IMU donor (``job.donor``'s takes) when it differs from it only in the IMUs.

    The takes of a data job are jobs of their own (not a pool inside one job): the engine's
    workers, started once, make them and then run the cells, with their imports done.

    Returns:
        ``{"written", "kept", "reused", "start", "end"}``: the takes written (0 or 1), kept, written
        from the donor; wall-clock start and end (s since the epoch).

    Raises:
        SynthcapError: the take failed (its name, motion and error).
    """
    start = time.time()
    # deferred: mujoco and cv2 (the simulator) are heavy
    from synthcap.synth.generate import generate
    from synthcap.synth.generate_config import load_config

    _as_a_generate_worker()
    bar = ray_bar_class() if options.ray_bars else None
    # in plain processes the bars of several jobs would overwrite each other: Ray's only
    summary = generate(load_config(job.config_path), job.folder, shard=(take, takes),
                       progress=options.progress and options.ray_bars, bar=bar,
                       desc=f"{job.key} take {take + 1}/{takes}: ", in_process=True,
                       imu_from=job.donor.folder if job.donor is not None else None)
    if summary.failed:
        name, source, error = summary.failed[0]
        raise SynthcapError(f"data job {job.key}: take {name} (motion {source}) failed: {error}")
    return {"written": len(summary.written), "kept": len(summary.skipped), "reused": len(summary.reused),
            "start": start, "end": time.time()}


def index_takes(job: DataJob) -> dict[str, Any]:
    """Rebuild ``index.json`` of data job ``job``'s folder from its complete takes (a job, after
    every take of the job: each take job rewrites the index as it goes, the last word is this
    one's); ``{"folder", "end"}`` (end: wall clock, s since the epoch)."""
    from synthcap.synth.generate import write_index  # deferred: h5py

    write_index(job.folder)
    return {"folder": job.folder, "end": time.time()}


def base_checkpoint(spec: SweepSpec) -> str:
    """The checkpoint of ``spec`` whose chain gives the rows: ``base.checkpoint``, else the recipe's last stage's."""
    if spec.base.checkpoint:
        return spec.base.checkpoint
    from synthcap.training.trainer import checkpoint_path  # deferred: torch is heavy

    return str(checkpoint_path(under_root(base_stage_tables(spec)[-1]["out_dir"], spec.base.root)))


def prepare_base(spec: SweepSpec, options: JobOptions) -> dict[str, str]:
    """Make what the base lacks: its training / validation takes (from ``base.train`` /
    ``base.val`` into the folders the recipe reads) and its recipe stages (a job; ``options``:
    CPUs, device, bars).

    Args:
        spec: the sweep spec.
        options: the job's CPUs, device and bars.

    Returns:
        Stage name -> checkpoint ({} without a recipe).

    Raises:
        ConfigError: ``base.checkpoint`` missing, or a recipe folder missing with no config to make it.
    """
    # deferred: mujoco and cv2 (the simulator) are heavy
    from synthcap.synth.generate import generate
    from synthcap.synth.generate_config import config_from_dict

    _threads(options.cpus)
    tables = base_stage_tables(spec)
    if not tables:
        if not Path(spec.base.checkpoint).is_file():
            raise ConfigError(f"{spec.source}: base.checkpoint {spec.base.checkpoint} does not exist")
        return {}
    for role, folders in data_folders(tables, spec.base.root).items():
        config_file = getattr(spec.base, role)
        for folder in sorted(folders):
            if not config_file:
                if not Path(folder).is_dir():
                    raise ConfigError(f"{spec.source}: the recipe reads {folder}, which is missing: make it, or give "
                                      f"base.{role} (its generate config)")
                continue
            table = read_config_file(config_file, "generator config")
            if not base_takes_complete(table, folder, config_file):
                generate(config_from_dict(table, config_file), folder, workers=options.cpus,
                         progress=options.progress and options.ray_bars, bar=ray_bar_class() if options.ray_bars else None,
                         desc="base: ", in_process=options.cpus == 1)
    return train_base(tables, spec.base.root, options.device)


def _cell_training(spec: SweepSpec, cell: Cell, options: JobOptions):
    """The :class:`~synthcap.sweep.stages.CellTraining` of a cell (solving its regenerated
    training takes' IMUs when a stage reads solved joints)."""
    streams = frozenset().union(*(a.axis.streams for a in spec.axes if a.changes_training_data))
    solved = ""
    tables = base_stage_tables(spec)
    if "imu" in streams and any(t.get("data", {}).get("imu_input") == "solved" for t in tables):
        solved = _solve(spec, cell, tables)
    return CellTraining(stage_edits(zip(spec.axes, cell.values)), streams, cell.train.folder if cell.train else "",
                        cell.val.folder if cell.val else "", solved, cell.seed, cell.folder)


def _solve(spec: SweepSpec, cell: Cell, tables: list[dict]) -> str:
    """Solve the IMUs of the cell's training and validation takes as the base IMU-LSTM's
    solved files were (their stored solve config); returns the folder."""
    # deferred: torch is heavy
    from synthcap.predict.pipeline import PipelineCheckpoints
    from synthcap.solve.solved_files import write_solved_dir
    from synthcap.training.trainer import checkpoint_path

    lstm = next(t for t in tables if t.get("stage") == "lstm_imu" and t.get("data", {}).get("imu_input") == "solved")
    solve = PipelineCheckpoints.from_checkpoint(checkpoint_path(under_root(lstm["out_dir"], spec.base.root))).solve
    out = Path(cell.folder) / "solved"
    for job in (cell.train, cell.val):
        if job is not None:
            write_solved_dir(job.folder, out, solve)
    return str(out)


def run_cell(spec: SweepSpec, cell: Cell, options: JobOptions) -> dict[str, Any]:
    """Train what the cell changes, predict the rows over its test takes, evaluate them and
    write ``result.json`` (a job).

    Args:
        spec: the sweep spec.
        cell: the cell (its test takes are generated by then).
        options: the job's CPUs, device and bars.

    Returns:
        The result (:func:`~synthcap.sweep.results.summarise`: per-row MPJPE mm, plus ``cell``,
        ``checkpoint``, ``test`` and ``seconds``).
    """
    # deferred: h5py, torch, cv2 and mujoco are heavy
    from synthcap.data.hdf5_take import open_take, take_paths
    from synthcap.eval.evaluate import EvalConfig, evaluate_folder
    from synthcap.predict.cli_infer import output_paths
    from synthcap.predict.pipeline import write_predictions
    from synthcap.training.trainer import checkpoint_path

    _threads(options.cpus)
    start = time.perf_counter()
    folder = Path(cell.folder)
    takes = take_paths(cell.test.folder)
    tables = base_stage_tables(spec) if spec.trains else []
    bar = progress_bar(len(tables) + 2 * len(takes), cell.id, options.ray_bars, options.progress)
    checkpoint = base_checkpoint(spec)
    if tables:
        log = lambda line: bar.set_description(f"{cell.id}: {line}")  # noqa: E731
        resolved = train_stages(tables, spec.base.root, _cell_training(spec, cell, options), options.device, log)
        bar.update(len(tables))
        by_path = {str(checkpoint_path(under_root(t["out_dir"], spec.base.root))): resolved[stage_name(t)] for t in tables}
        checkpoint = by_path.get(checkpoint, resolved[stage_name(tables[-1])])
    bar.set_description(f"{cell.id}: predict")
    predictions = {}
    if spec.pipeline_rows:
        per_row = predict_rows(cell.test.folder, checkpoint, spec.pipeline_rows, progress=lambda name: bar.update(1))
        for row, path in output_paths(folder / "predictions" / "rows.npz", tuple(per_row)).items():
            predictions[row] = write_predictions(path, per_row[row])
    else:
        bar.update(len(takes))
    bar.set_description(f"{cell.id}: evaluate")
    config = EvalConfig(tri_cpm=TRI_CPM in spec.rows, unseen_subjects=spec.base.unseen_subjects,
                        predictions={row: predictions[row] for row in spec.pipeline_rows})
    evaluation = evaluate_folder(cell.test.folder, folder / "eval", config, progress=lambda name: bar.update(1))
    with open_take(takes[0]) as take:
        fps = float(take.info.fps)
    result = summarise(evaluation, spec.rows, fps)
    result.update(cell=cell.id, checkpoint=checkpoint, test=cell.test.folder, seconds=time.perf_counter() - start)
    write_result(folder, cell.definition, result)
    bar.close()
    return result


__all__ = ["JobOptions", "base_checkpoint", "index_takes", "make_take", "prepare_base", "run_cell",
           "write_data_config"]
