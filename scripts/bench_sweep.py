"""Benchmark: the overhead of one test-time ``synthcap sweep`` cell over the three commands it wraps.

Issue 15's goal: a test-time sweep cell takes no more than the ``synthcap generate`` +
``synthcap predict-rows`` + ``synthcap evaluate`` it wraps (overhead <= 10 %). Both sides run
as the user would run them, as CLI subprocesses (each pays its Python start-up and imports):

- ``sweep``: ``synthcap sweep SPEC --out DIR --cpus N --no-progress`` of a one-cell spec
  (axis ``imu_drift`` at ``--drift``, seed 0, the base checkpoint, no recipe: nothing trains),
  in plain processes (``--engine processes``, the command's default) or on a local Ray instance
  (``--engine ray``: ``synthcap sweep --ray``; its start and stop are counted);
- ``by hand``: ``synthcap generate`` of the cell's own test config (the ``config.toml`` the
  sweep writes for its data job, made here from the same plan) with ``--workers N``, then
  ``synthcap predict-rows`` of the spec's pipeline rows and ``synthcap evaluate`` of them (with
  Tri-CPM when a row, the spec's unseen subjects).

A one-cell sweep generates its cell's takes directly (as the user by hand). ``--shared`` then
measures a second case, printed as its own figure after the one-cell one: a two-cell sweep
(``imu_drift`` at ``--drift`` and 10x it) whose cells' test configs differ from the base's only
in ``[imu]``, so the sweep makes the base test takes once and both cells' takes from them
(``synthcap generate --imu-from``: renders, mattes, detections, PVH copied, IMUs simulated
anew), against the two cells' three commands by hand (two full generates). Each of its repeats
also runs ``reuse``: ``synthcap generate`` of the first cell's config with ``--imu-from`` the
sweep's base takes, timed against that cell's full ``generate`` by hand (its takes must equal
the full generate's in every dataset and attribute), and prints the generate seconds with and
without the reuse and the cell's (generate + predict-rows + evaluate) too.

The two sides alternate ``--repeats`` times in ABBA order (sweep first in even repeats, the commands
by hand first in odd ones; fresh output folders each time) so the host's load hits both alike.
Every repeat prints the wall seconds of each, the sweep's split (its data jobs, as their log
lines give them, in whole seconds; its cell jobs, predict + evaluate, from ``result.json``; the
rest: start-up, planning, the engine's start and stop, the CSV / tables / plots; the data
jobs' seconds run from their first take's start, the workers' imports included), the by-hand split
(each command's wall, start-up included) and the overhead (sweep / by hand - 1); at the end
the overhead of all repeats together against the goal. The two must give the same numbers: every take's
MPJPE and coverage of every row in ``eval/summary.json`` equal, each cell's pooled MPJPE and
PA-MPJPE equal to ``table.csv`` / ``pa_table.csv``'s ``Mean``.

The base checkpoint: ``--checkpoint`` (e.g. the synthetic benchmark's), else the sweep demo's
base (``training/sweeps/demo.toml``: 4 small training takes, a small raw IMU-LSTM) made once
in ``--work``/base through the sweep's own base job and kept for later runs.

Usage (defaults: the demo's 2 test takes of 2 s, 2 repeats, plain processes; a few minutes on 2 cores):

    MUJOCO_GL=egl .venv/bin/python scripts/bench_sweep.py [--work out/bench_sweep] [--engine processes|ray] [--shared]

The synthetic benchmark's 6-take test set (make it first: ``bash scripts/synthetic_benchmark.sh
out/benchmark``; 8 views at 480x270, 4 s takes: about 10 minutes per side on 2 cores):

    MUJOCO_GL=egl .venv/bin/python scripts/bench_sweep.py --test training/benchmark/dataset_test.toml \\
        --takes 6 --frames 240 --checkpoint out/benchmark/train/fusion/checkpoints/last.pt \\
        --rows "PVH-LSTM" "Solved IMU" "IMU-LSTM" "Dense fusion" --unseen-subjects heavy
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "training" / "sweeps" / "demo"
DEMO_ROWS = ["Tri-CPM", "Solved IMU", "IMU-LSTM"]
GOAL = 0.10


def _synthcap() -> list[str]:
    return [sys.executable, "-m", "synthcap"]


def _toml(path: Path, table: dict, comment: str) -> Path:
    from synthcap.sweep.toml_write import write_toml

    return Path(write_toml(path, table, comment))


def test_config(args: argparse.Namespace, work: Path) -> Path:
    """The test generate config: ``--test`` with its first ``--takes`` motions and ``--frames`` frames."""
    from synthcap.assets import read_config_file
    from synthcap.errors import ConfigError
    from synthcap.sweep.spec import with_overrides

    table = read_config_file(args.test, "generator config")
    motions = table.get("motions", [])
    takes = args.takes or len(motions)
    if not 1 <= takes <= len(motions):
        raise ConfigError(f"{args.test}: --takes {takes}: the config has {len(motions)} motions")
    # motion paths in the config are relative to the working directory (the repository root)
    table = with_overrides(table, {"takes": {"frames": [0, args.frames]}})
    table["motions"] = motions[:takes]
    return _toml(work / f"test_{takes}takes_{args.frames}f.toml", table,
                 f"bench_sweep: {args.test} with {takes} motions of {args.frames} frames")


def base_checkpoint(args: argparse.Namespace, work: Path) -> str:
    """``--checkpoint``, else the demo's base made (or kept) in ``work/base`` by the sweep's base job."""
    if args.checkpoint:
        return str(Path(args.checkpoint).resolve())
    from synthcap.sweep.jobs import JobOptions, base_checkpoint as checkpoint_of, prepare_base
    from synthcap.sweep.spec import spec_from_dict

    spec = spec_from_dict({"name": "bench_base", "rows": DEMO_ROWS, "cpus": args.cpus, "axes": [{"name": "imu_drift", "values": [1]}],
                           "base": {"root": str(work / "base"), "test": str(DEMO / "test.toml"),
                                    "train": str(DEMO / "train.toml"), "recipe": [str(DEMO / "lstm_imu.toml")]}},
                          str(work / "base.toml"))
    start = time.perf_counter()
    prepare_base(spec, JobOptions(cpus=args.cpus, progress=True))
    print(f"base        {checkpoint_of(spec)} ready in {time.perf_counter() - start:.1f} s (kept in {work / 'base'})")
    return checkpoint_of(spec)


def write_spec(args: argparse.Namespace, path: Path, test: Path, checkpoint: str, drifts: list[float]) -> Path:
    """A test-time sweep spec at ``path``: imu_drift at ``drifts`` (one cell each), seed 0, the base checkpoint."""
    return _toml(path, {
        "name": "bench_sweep", "seeds": [0], "rows": list(args.rows), "cpus": args.cpus,
        "base": {"root": str(path.parent), "test": str(test), "checkpoint": checkpoint,
                 "unseen_subjects": list(args.unseen_subjects)},
        "axes": [{"name": "imu_drift", "values": drifts}]}, f"bench_sweep: {len(drifts)} test-time cell(s)")


def run_timed(cmd: list[str], env: dict[str, str], log: Path) -> float:
    """Run ``cmd`` (stdout and stderr to ``log``); its wall seconds. Raises on a non-zero exit."""
    start = time.perf_counter()
    with open(log, "w") as out:
        rc = subprocess.run(cmd, cwd=REPO, env=env, stdout=out, stderr=subprocess.STDOUT).returncode
    seconds = time.perf_counter() - start
    if rc:
        sys.exit(f"bench_sweep: {' '.join(cmd[2:4])} failed (exit {rc}); see {log}:\n{log.read_text()[-3000:]}")
    return seconds


def by_hand(spec, cell, out: Path, env: dict[str, str], cpus: int) -> dict[str, float]:
    """The cell's generate, predict-rows and evaluate as three commands into ``out``; seconds of each."""
    from synthcap.predict.cli_infer import output_paths
    from synthcap.sweep.spec import TRI_CPM
    from synthcap.sweep.toml_write import write_toml

    config = out / "config.toml"
    write_toml(config, cell.test.table, "bench_sweep: the cell's test config (as the sweep's data job writes it)")
    takes, pred = out / "takes", out / "predictions" / "rows.npz"
    seconds = {"generate": run_timed(_synthcap() + ["generate", str(config), "--out", str(takes), "--workers", str(cpus),
                                                    "--no-progress"], env, out / "generate.log")}
    rows = list(spec.pipeline_rows)
    seconds["predict-rows"] = run_timed(_synthcap() + ["predict-rows", str(takes), "--checkpoint", spec.base.checkpoint,
                                                       "--out", str(pred), "--rows", *rows], env, out / "predict.log")
    files = output_paths(pred, tuple(rows))
    evaluate = ["evaluate", str(takes), "--out", str(out / "eval"), "--unseen-subjects", ",".join(spec.base.unseen_subjects),
                "--predictions", *(f"{row}={files[row]}" for row in rows)]
    if TRI_CPM not in spec.rows:
        evaluate.append("--no-tri-cpm")
    seconds["evaluate"] = run_timed(_synthcap() + evaluate, env, out / "evaluate.log")
    return seconds


def _means(path: Path) -> dict[str, str]:
    with open(path, newline="") as f:
        return {r["Approach"]: r["Mean"] for r in csv.DictReader(f)}


def check_same(spec, cell_folder: Path, hand: Path) -> dict[str, float]:
    """Exits unless the sweep cell and the commands by hand give the same numbers; the pooled MPJPE per row (mm)."""
    result = json.loads((cell_folder / "result.json").read_text())["rows"]
    mine, theirs = (json.loads((f / "eval" / "summary.json").read_text()) for f in (cell_folder, hand))
    problems = [f"{k}: sweep {mine.get(k)} vs by hand {theirs.get(k)}" for k in sorted(set(mine) | set(theirs))
                if {m: (mine.get(k) or {}).get(m) for m in ("mpjpe_mm", "coverage")}
                != {m: (theirs.get(k) or {}).get(m) for m in ("mpjpe_mm", "coverage")}]
    table, pa = _means(hand / "eval" / "table.csv"), _means(hand / "eval" / "pa_table.csv")
    for row in spec.rows:
        if f"{result[row]['mpjpe_mm']:.1f}" != table[row] or f"{result[row]['pa_mpjpe_mm']:.1f}" != pa[row]:
            problems.append(f"{row}: sweep {result[row]['mpjpe_mm']:.2f} / PA {result[row]['pa_mpjpe_mm']:.2f} mm vs by "
                            f"hand Mean {table[row]} / {pa[row]}")
    if problems:
        sys.exit("bench_sweep: the sweep and the commands by hand disagree:\n  " + "\n  ".join(problems))
    return {row: result[row]["mpjpe_mm"] for row in spec.rows}


def sweep_parts(log: Path, cells) -> tuple[float, float]:
    """The sweep's data jobs' seconds (their log lines, whole seconds, summed: with a shared base,
    the base's takes, then the cells' from them) and its cell jobs' seconds (``result.json``, summed)."""
    found = re.findall(r"^data \S+: \d+ takes written, \d+ kept, \d+ from their IMU donor \((\d+) s\)$", log.read_text(),
                       re.MULTILINE)
    seconds = sum(json.loads((Path(c.folder) / "result.json").read_text())["seconds"] for c in cells)
    return (sum(map(float, found)) if found else float("nan")), float(seconds)


def generate_seconds(log: Path) -> float:
    """The seconds a ``synthcap generate`` log's summary gives (the takes' making, start-up aside)."""
    match = re.search(r"^time +([0-9.]+) s$", log.read_text(), re.MULTILINE)
    return float(match.group(1)) if match else float("nan")


def reuse(cell, out: Path, env: dict[str, str], cpus: int, full: Path) -> float:
    """``synthcap generate`` of the cell's test config into ``out`` with ``--imu-from`` its donor
    takes (the sweep's base takes); its wall seconds. Exits unless every take reused its donor and
    equals the full generate's in ``full`` (every dataset and attribute)."""
    from synthcap.data.hdf5_take import file_contents

    config = out.parent / "config.toml"  # by_hand wrote it: the cell's test config
    seconds = run_timed(_synthcap() + ["generate", str(config), "--out", str(out), "--workers", str(cpus), "--no-progress",
                                       "--imu-from", cell.test.donor.folder], env, out.parent / "reuse.log")
    if not re.search(r"^reused      (\d+) of \1 takes written from their donor", (out.parent / "reuse.log").read_text(),
                     re.MULTILINE):
        sys.exit(f"bench_sweep: generate --imu-from did not reuse every take; see {out.parent / 'reuse.log'}")
    differ = [p.name for p in sorted(full.glob("*.h5")) if file_contents(p) != file_contents(out / p.name)]
    if differ:
        sys.exit(f"bench_sweep: the takes made with --imu-from differ from the full generate's: {', '.join(differ)}")
    return seconds


def measure(args: argparse.Namespace, label: str, spec_path: Path, env: dict[str, str], engine: list[str]) -> None:
    """The ABBA repeats of the sweep of ``spec_path`` against its cells' commands by hand; prints a
    line per repeat and the overhead of all repeats (``label``: the case's name), and with IMU
    donors in the plan the ``generate --imu-from`` reuse against the full generate."""
    from synthcap.sweep.cells import plan
    from synthcap.sweep.spec import load_spec

    spec = load_spec(spec_path)
    work = spec_path.parent
    print(f"{'repeat':>6} {'sweep s':>8} {'(data':>6} {'cells':>6} {'rest)':>6} {'by hand s':>10} {'(generate':>10} "
          f"{'predict':>8} {'evaluate)':>10} {'overhead':>9}  goal <= {100 * GOAL:.0f} %")
    totals = {"sweep": 0.0, "hand": 0.0, "reuse": 0.0, "full": 0.0, "rest": 0.0, "reuse_takes": 0.0, "full_takes": 0.0}
    overheads = []
    for k in range(args.repeats):
        out = work / f"run{k}"
        shutil.rmtree(out, ignore_errors=True)
        sweep_dir = out / "sweep"
        sweep_cmd = _synthcap() + ["sweep", str(spec_path), "--out", str(sweep_dir), "--cpus", str(args.cpus),
                                   "--no-progress", *engine]
        cells = plan(spec, sweep_dir)
        hands = [out / "by_hand" / c.id for c in cells]
        for h in hands:
            h.mkdir(parents=True)
        # ABBA order: the sweep first in even repeats, the commands by hand first in odd ones
        if k % 2:
            each = [by_hand(spec, c, h, env, args.cpus) for c, h in zip(cells, hands)]
            sweep_s = run_timed(sweep_cmd, env, out / "sweep.log")
        else:
            sweep_s = run_timed(sweep_cmd, env, out / "sweep.log")
            each = [by_hand(spec, c, h, env, args.cpus) for c, h in zip(cells, hands)]
        parts = {key: sum(p[key] for p in each) for key in each[0]}
        hand_s = sum(parts.values())
        mpjpe = {c.id: check_same(spec, Path(c.folder), h) for c, h in zip(cells, hands)}
        for cell, hand, mine in zip(cells, hands, each):
            if cell.test.donor is not None:  # one cell made from the shared base is enough
                totals["reuse"] += reuse(cell, hand / "reused", env, args.cpus, hand / "takes")
                totals["full"] += mine["generate"]
                totals["rest"] += mine["predict-rows"] + mine["evaluate"]
                totals["reuse_takes"] += generate_seconds(hand / "reuse.log")
                totals["full_takes"] += generate_seconds(hand / "generate.log")
                break
        data_s, cell_s = sweep_parts(out / "sweep.log", cells)
        overhead = sweep_s / hand_s - 1
        overheads.append(overhead)
        totals["sweep"] += sweep_s
        totals["hand"] += hand_s
        print(f"{k:>6} {sweep_s:>8.1f} {data_s:>6.0f} {cell_s:>6.1f} {sweep_s - data_s - cell_s:>6.1f} {hand_s:>10.1f} "
              f"{parts['generate']:>10.1f} {parts['predict-rows']:>8.1f} {parts['evaluate']:>10.1f} "
              f"{100 * overhead:>8.1f} %  {'met' if overhead <= GOAL else 'NOT met'}")
    print("same numbers: every take's MPJPE and coverage equal; pooled MPJPE (mm) " + "; ".join(
        f"{cid}: " + ", ".join(f"{row} {v:.2f}" for row, v in rows.items()) for cid, rows in mpjpe.items()))
    total = totals["sweep"] / totals["hand"] - 1
    n = len(cells) * args.repeats
    per_cell = f"; per cell {totals['sweep'] / n:.1f} s vs {totals['hand'] / n:.1f} s" if len(cells) > 1 else ""
    print(f"overhead    {label} ({', '.join(c.id for c in cells)}): per repeat "
          f"{', '.join(f'{100 * o:.1f} %' for o in overheads)}; all repeats {100 * total:.1f} % ({totals['sweep']:.1f} s "
          f"sweep vs {totals['hand']:.1f} s by hand{per_cell}; goal <= {100 * GOAL:.0f} %: "
          f"{'met' if total <= GOAL else 'NOT met'})")
    if totals["reuse"]:
        full, reused, rest = totals["full"], totals["reuse"], totals["rest"]
        print(f"imu reuse   generate of a cell's takes: {full:.1f} s in full, {reused:.1f} s with --imu-from the sweep's "
              f"base takes ({full / reused:.1f}x faster; the same takes, every dataset and attribute; the takes' making "
              f"without the start-up {totals['full_takes']:.1f} s vs {totals['reuse_takes']:.1f} s, "
              f"{totals['full_takes'] / totals['reuse_takes']:.0f}x); the cell (generate + predict + evaluate): "
              f"{full + rest:.1f} s vs {reused + rest:.1f} s ({(full + rest) / (reused + rest):.1f}x), "
              f"all {args.repeats} repeats")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                epilog="Benchmark's 6-take test set: --test training/benchmark/dataset_test.toml --takes 6 "
                                "--frames 240 --checkpoint out/benchmark/train/fusion/checkpoints/last.pt --rows PVH-LSTM "
                                "'Solved IMU' IMU-LSTM 'Dense fusion' (see the module doc)")
    p.add_argument("--work", type=Path, default=REPO / "out" / "bench_sweep",
                   help="kept folder: the base (made once), the specs, each repeat's outputs")
    p.add_argument("--test", type=Path, default=DEMO / "test.toml", help="test generate config (default: the demo's)")
    p.add_argument("--takes", type=int, default=None, help="test takes: the config's first N motions (default: all; demo 2)")
    p.add_argument("--frames", type=int, default=120, help="frames per test take (after the calibration T-pose)")
    p.add_argument("--repeats", type=int, default=2, help="sweep / by-hand pairs, alternating")
    p.add_argument("--checkpoint", type=Path, default=None, help="base checkpoint (default: the demo's base, made in --work)")
    p.add_argument("--rows", nargs="+", default=DEMO_ROWS, help="rows of the cell")
    p.add_argument("--unseen-subjects", nargs="*", default=["child"], help="subjects of the unseen split")
    p.add_argument("--drift", type=float, default=10.0, help="the cell's imu_drift value (x the preset's drift)")
    p.add_argument("--shared", action="store_true",
                   help="also measure a two-cell sweep (imu_drift --drift and 10x it) whose cells share the base "
                   "takes as IMU donors, against the two cells by hand (printed after the one-cell figure)")
    p.add_argument("--engine", choices=("processes", "ray"), default="processes",
                   help="the sweep's engine: plain processes (default, as synthcap sweep) or a local Ray instance (--ray)")
    p.add_argument("--cpus", type=int, default=2, help="cores: the sweep's --cpus and the spec's cpus, generate --workers")
    args = p.parse_args()
    if args.repeats < 1 or args.frames < 1 or args.cpus < 1:
        p.error("--repeats, --frames and --cpus must be >= 1")

    from synthcap.assets import read_config_file
    from synthcap.host import describe, load_line

    print(describe())
    work = args.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    checkpoint = base_checkpoint(args, work)
    test = test_config(args, work)
    env = {**os.environ, "OMP_NUM_THREADS": str(args.cpus), "MUJOCO_GL": os.environ["MUJOCO_GL"],
           "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH", "")]))}
    engine = ["--ray"] if args.engine == "ray" else []
    takes = len(read_config_file(test, "generator config")["motions"])
    print(f"cells       seed 0, {takes} test takes of {args.frames} frames ({test}), rows {', '.join(args.rows)}; "
          f"sweep engine: {'local Ray' if engine else 'plain processes'}, {args.cpus} CPUs")
    measure(args, "one cell", write_spec(args, work / "spec.toml", test, checkpoint, [args.drift]), env, engine)
    if args.shared:
        shared = work / "shared"
        shared.mkdir(exist_ok=True)
        measure(args, "two cells sharing the base takes",
                write_spec(args, shared / "spec.toml", test, checkpoint, [args.drift, 10 * args.drift]), env, engine)
    print(load_line())


if __name__ == "__main__":
    main()
