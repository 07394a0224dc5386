"""Running a sweep: the plan's jobs on the engine, then the outputs.

:func:`run_sweep` plans the cells (:mod:`synthcap.sweep.cells`), keeps those whose
``result.json`` is there with the same definition, and submits the rest: the base job (when
the spec has a recipe), the data jobs the remaining cells need, and one job per cell after
its data jobs and the base job. A data job is one job per take (one CPU each: the engine's
workers make the takes, as a generate pool's workers would, and run the cells after with their
imports done) and an index job after them (no CPU); the base and cell jobs declare the spec's
``cpus`` (and ``gpus``).
``results.csv`` is rewritten after each finished cell; at the end ``tables.md``
(:mod:`synthcap.sweep.tables`), ``plots/mpjpe_<axis>.png`` and, for axes that change the
IMUs, ``plots/time_since_calibration.png`` (:mod:`synthcap.sweep.plots`). A killed sweep
rerun with the same command continues: finished cells are kept, generation and training
resume from what they left.

What runs beside what: a fresh sweep (no ``plan.json`` yet) starts the engine (Ray's processes,
seconds) while a thread makes the plan (which loads the simulator's modules to compare the
cells' generate configs); the tables and plots are drawn in that thread while the engine stops.

Output folder::

    DIR/plan.json                 the cells, their folders and data jobs
    DIR/presets/                  derived IMU / detector presets and rigs (TOML)
    DIR/data/<role>-<digest>/     a data job: config.toml (rerun by hand with synthcap generate), takes, index.json
    DIR/cells/<cell>/             predictions/, eval/ (synthcap evaluate's tables and plots), train/ (retrained
                                  stages), result.json
    DIR/results.csv, DIR/tables.md, DIR/plots/*.png
"""

from __future__ import annotations

import contextlib
import json
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from synthcap.sweep.cells import Cell, base_stage_tables, base_tables, data_jobs, plan
from synthcap.job_engine import Engine, progress_bar
from synthcap.sweep.jobs import JobOptions, index_takes, make_take, prepare_base, run_cell, write_data_config
from synthcap.sweep.results import CSV_FILE, read_result, results_csv
from synthcap.sweep.spec import SweepSpec
from synthcap.sweep.tables import tables_markdown
from synthcap.text_output import write_text_atomic

TABLES_FILE = "tables.md"
PLAN_FILE = "plan.json"


@dataclass
class SweepRun:
    """What :func:`run_sweep` did and wrote."""

    cells: list[Cell]
    results: dict[str, dict] = field(default_factory=dict)
    computed: list[str] = field(default_factory=list)
    kept: list[str] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    seconds: float = 0.0


def base_value(spec: SweepSpec) -> Any:
    """The base value of ``spec``'s first axis: the spec's, else its identity when it is one of
    the values (else None); the relative tables divide by it."""
    first = spec.axes[0]
    if first.base is not None:
        return first.base
    if first.axis.identity is None:
        return None
    value = first.axis.identity(base_tables(spec)["test"], base_stage_tables(spec))
    return value if value in first.values else None


def _write_plan(spec: SweepSpec, out: Path, cells: list[Cell]) -> Path:
    cells_json = [{"cell": c.id, "folder": c.folder, "values": c.definition["values"], "seed": c.seed,
                   "data": {j.role: j.folder for j in c.data_jobs()}} for c in cells]
    return write_text_atomic(out / PLAN_FILE, json.dumps({"spec": spec.source, "name": spec.name,
                                                  "axes": [a.name for a in spec.axes], "cells": cells_json}, indent=1))


def write_outputs(spec: SweepSpec, out: Path, cells: list[Cell], results: dict[str, dict], final: bool = True) -> list[Path]:
    """Write the sweep's outputs under ``out``.

    Args:
        spec: the sweep spec.
        out: the sweep's folder.
        cells: every cell of the plan.
        results: cell id -> result of the finished cells.
        final: also write the tables and the plots (when every cell is done).

    Returns:
        The files written: ``results.csv``, then ``tables.md`` and the PNG plots.
    """
    from synthcap.sweep.plots import plot_against_axis, plot_against_time  # deferred: cv2 is heavy (eval.plots)

    done = [(c, results[c.id]) for c in cells if c.id in results]
    written = [write_text_atomic(out / CSV_FILE, results_csv([a.name for a in spec.axes], done))]
    if not final or len(done) < len(cells):
        return written
    written.append(write_text_atomic(out / TABLES_FILE, tables_markdown(spec, done, base_value(spec))))
    for i, a in enumerate(spec.axes):
        written.append(plot_against_axis(spec, done, i, out / "plots" / f"mpjpe_{a.name}.png"))
    if "imu" in spec.axes[0].axis.streams:
        written.append(plot_against_time(spec, done, out / "plots" / "time_since_calibration.png"))
    return written


def run_sweep(spec: SweepSpec, out: str | Path, engine: Engine, progress: bool = True,
              log: Callable[[str], None] = print) -> SweepRun:
    """Run every cell of ``spec`` not yet done into ``out`` (see the module doc).

    Args:
        spec: the sweep spec.
        out: the sweep's folder (a rerun keeps the cells whose stored result has the same definition).
        engine: the Ray or process engine, started here.
        progress: show progress bars.
        log: called with the progress lines.

    Returns:
        The :class:`SweepRun` (results, kept cells, files written, seconds).

    Raises:
        JobError: a job failed.
        ConfigError: a bad base or plan.
    """
    start = time.perf_counter()
    out = Path(out).resolve()
    fresh = not (out / PLAN_FILE).is_file()  # no plan yet: no cell is done, every one will run
    with ThreadPoolExecutor(1, thread_name_prefix="sweep-plan") as pool, contextlib.ExitStack() as started:
        planned = pool.submit(_planned, spec, out)
        if fresh:  # the engine starts (Ray: its processes, seconds) while the plan is made
            started.enter_context(engine)
        run = planned.result()
        todo = [c for c in run.cells if c.id not in run.results]
        log(f"sweep {spec.name}: {len(run.cells)} cells, {len(run.kept)} done before, {len(todo)} to run -> {out}")
        if todo:
            if not fresh:
                started.enter_context(engine)
            _run_jobs(spec, out, engine, todo, run, progress, log)
        outputs = pool.submit(write_outputs, spec, out, run.cells, run.results)  # drawn while the engine stops
    run.files = outputs.result()
    run.seconds = time.perf_counter() - start
    return run


def _planned(spec: SweepSpec, out: Path) -> SweepRun:
    """The plan of ``spec`` in ``out`` (written to ``plan.json``) and the results stored there
    with the same definition (the cells kept)."""
    cells = plan(spec, out)
    _write_plan(spec, out, cells)
    run = SweepRun(cells)
    for cell in cells:
        stored = read_result(cell.folder, cell.definition)
        if stored is not None:
            run.results[cell.id] = stored
            run.kept.append(cell.id)
    return run


def _run_jobs(spec: SweepSpec, out: Path, engine: Engine, todo: list[Cell], run: SweepRun, progress: bool,
              log: Callable[[str], None]) -> None:
    """Submit the jobs of the cells ``todo`` to the started ``engine`` and collect their results into ``run``."""
    options = JobOptions(cpus=spec.cpus, device="cuda" if spec.gpus > 0 else "cpu", ray_bars=engine.uses_ray,
                         progress=progress)
    base = [engine.submit("base", prepare_base, spec, options, cpus=spec.cpus, gpus=spec.gpus)] \
        if spec.base.recipe else []
    data: dict[str, Any] = {}
    takes_of: dict[str, list[dict]] = {}  # data job key -> its take jobs' results so far
    key_of: dict[str, str] = {}  # take job name -> its data job's key
    for j in data_jobs(todo):  # a job's IMU donor job comes before it
        after = (data[j.donor.key],) if j.donor is not None and j.donor.generate else ()
        n = write_data_config(j)
        takes = tuple(engine.submit(f"take {j.key} {k + 1}/{n}", make_take, j, k, n, options, cpus=1, after=after)
                      for k in range(n))
        takes_of[j.key] = []
        key_of.update((t.name, j.key) for t in takes)
        data[j.key] = engine.submit(f"data {j.key}", index_takes, j, cpus=0, after=takes or after)
    cell_jobs = {}
    for cell in todo:
        after = tuple(base) + tuple(data[j.key] for j in cell.data_jobs() if j.generate)
        cell_jobs[engine.submit(f"cell {cell.id}", run_cell, spec, cell, options, cpus=spec.cpus, gpus=spec.gpus,
                                after=after).name] = cell
    bar = progress_bar(len(todo), f"sweep {spec.name}: cells", engine.uses_ray, progress)
    try:
        for job, result in engine.as_completed():
            if job.name in cell_jobs:
                cell = cell_jobs[job.name]
                run.results[cell.id] = result
                run.computed.append(cell.id)
                write_outputs(spec, out, run.cells, run.results, final=False)
                bar.update(1)
            elif job.name in key_of:
                takes_of[key_of[job.name]].append(result)
            elif job.name.startswith("data "):
                log(_data_line(job.name, takes_of[job.name[len("data "):]], result["end"]))
    finally:
        bar.close()


def _data_line(name: str, takes: list[dict], end: float) -> str:
    """The log line of the finished data job ``name``: its takes' counts (the :func:`make_take`
    results ``takes``) and its wall seconds, from its first take's start to ``end`` (its index)."""
    written, kept, reused = (sum(t[k] for t in takes) for k in ("written", "kept", "reused"))
    seconds = end - min((t["start"] for t in takes), default=end)
    return f"{name}: {written} takes written, {kept} kept, {reused} from their IMU donor ({seconds:.0f} s)"


__all__ = ["PLAN_FILE", "SweepRun", "TABLES_FILE", "base_value", "run_sweep", "write_outputs"]
