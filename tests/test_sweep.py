"""synthcap sweep on tiny takes the project generates: a 2x2 sweep on a local Ray instance (a
test-time and a training-time axis), the CSV and tables against the same cells run by hand with
``synthcap generate`` / ``predict-rows`` / ``evaluate``, resume after a kill, ``generate --ray``,
the spec's errors and the example specs."""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import h5py
import pytest

from synthcap.cli import main as synthcap_main
from synthcap.errors import ConfigError
from synthcap.sweep.cells import plan
from synthcap.job_engine import Engine
from synthcap.sweep.run import run_sweep
from synthcap.sweep.spec import load_spec, spec_from_dict

tomllib = pytest.importorskip("tomllib")
REPO = Path(__file__).resolve().parents[1]
ROWS = ["Tri-CPM", "Solved IMU", "IMU-LSTM"]

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _generate_config(path: Path, seed: int, prefix: str, motion: str) -> Path:
    path.write_text(f"""seed = {seed}
[output]
prefix = "{prefix}"
width = 64
height = 48
store_labels = true
[takes]
frames = [0, 12]
[[motions]]
source = "{motion}"
[body]
shapes = ["male"]
[cameras]
rigs = ["human36m"]
[vision]
faults = ["clean"]
occlusion = "labels"
""")
    return path


@pytest.fixture(scope="module")
def base(tmp_path_factory) -> dict:
    """A tiny base: a training take, a raw IMU-LSTM recipe trained on it, a test config."""
    root = tmp_path_factory.mktemp("base")
    train = _generate_config(root / "train.toml", 1, "train", "procedural:walk?seconds=3&seed=1")
    test = _generate_config(root / "test.toml", 7, "test", "procedural:walk?seconds=3&seed=4")
    recipe = root / "lstm_imu.toml"
    recipe.write_text("""stage = "lstm_imu"
size = "small"
out_dir = "train/lstm_imu"
[data]
train = "data/train"
imu_input = "raw"
[model.temporal]
hidden = 16
[optim]
batch_size = 4
steps = 20
[log]
checkpoint_every = 0
progress = false
""")
    return {"root": root, "train": train, "test": test, "recipe": recipe}


def _spec(base: dict, axes: list[dict], seeds=(0,), rows=ROWS, **extra) -> dict:
    return {"name": "tiny", "seeds": list(seeds), "rows": list(rows), "cpus": 1,
            "base": {"root": str(base["root"]), "test": str(base["test"]), "train": str(base["train"]),
                     "recipe": [str(base["recipe"])], **extra}, "axes": axes}


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False)
    yield
    ray.shutdown()


GRID = [{"name": "imu_drift", "values": [1, 8]}, {"name": "lookback", "values": [2, 5]}]


@pytest.fixture(scope="module")
def swept(base, local_ray, tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("sweep")
    spec = spec_from_dict(_spec(base, GRID), str(base["root"] / "spec.toml"))
    lines: list[str] = []
    run = run_sweep(spec, out, Engine(), progress=False, log=lines.append)
    return {"spec": spec, "out": out, "run": run, "log": lines}


def _csv(path: Path) -> list[dict]:
    return list(csv.DictReader(io.StringIO(path.read_text())))


# ---------------------------------------------------------------------------- the 2x2 sweep on Ray
def test_2x2_sweep_on_local_ray(swept, base):
    out, run = swept["out"], swept["run"]
    assert sorted(run.computed) == sorted(c.id for c in run.cells) and len(run.cells) == 4
    rows = _csv(out / "results.csv")
    assert len(rows) == 4 * len(ROWS)
    assert list(rows[0]) == ["imu_drift", "lookback", "seed", "row", "mpjpe_mm", "pa_mpjpe_mm", "coverage", "frames",
                             "takes", "cell"]
    got = {(r["imu_drift"], r["lookback"], r["row"]): r for r in rows}
    for drift in ("1", "8"):
        # the vision of a take does not depend on its IMU preset: Tri-CPM is the same for both drifts
        assert got[("1", "5", "Tri-CPM")]["mpjpe_mm"] == got[(drift, "2", "Tri-CPM")]["mpjpe_mm"]
        # the look-back changes the IMU-LSTM only (retrained), not the solve
        assert got[(drift, "2", "Solved IMU")]["mpjpe_mm"] == got[(drift, "5", "Solved IMU")]["mpjpe_mm"]
        assert got[(drift, "2", "IMU-LSTM")]["mpjpe_mm"] != got[(drift, "5", "IMU-LSTM")]["mpjpe_mm"]
    assert got[("1", "5", "Solved IMU")]["mpjpe_mm"] != got[("8", "5", "Solved IMU")]["mpjpe_mm"]  # drift changes the IMUs
    for r in rows:
        assert float(r["mpjpe_mm"]) > 0 and float(r["pa_mpjpe_mm"]) <= float(r["mpjpe_mm"]) and r["frames"] == "12"
    # the derived IMU preset scales the xsens bias instability and rate random walk
    preset = tomllib.loads((out / "presets" / "imu" / "xsens_drift8.toml").read_text())
    xsens = tomllib.loads((REPO / "sim_assets" / "imu" / "xsens.toml").read_text())
    for sensor in ("gyroscope", "accelerometer"):
        for key in ("bias_instability", "rate_random_walk"):
            assert preset[sensor][key] == pytest.approx(8 * xsens[sensor][key])
        assert preset[sensor]["noise_density"] == xsens[sensor]["noise_density"]
    assert len(list((out / "data").iterdir())) == 2  # the look-back cells share the test takes of their drift


def test_training_axis_reuses_the_unchanged_checkpoint(swept, base):
    results = swept["run"].results
    base_ckpt = base["root"] / "train" / "lstm_imu" / "checkpoints" / "last.pt"
    assert Path(results["imu_drift=1_lookback=5_seed0"]["checkpoint"]) == base_ckpt  # lookback 5 is the base's
    retrained = Path(results["imu_drift=1_lookback=2_seed0"]["checkpoint"])
    assert retrained.is_relative_to(swept["out"] / "cells") and retrained.is_file()
    import torch

    state = torch.load(retrained, map_location="cpu", weights_only=False)
    assert state["config"]["temporal"]["lookback"] == 2 and state["step"] == 20


def test_tables_and_plots(swept):
    out = swept["out"]
    text = (out / "tables.md").read_text()
    assert "## Solved IMU, Look-back (frames) = 5" in text and "| IMU drift (x preset) | Seen walk (mm) | Mean (mm) |" in text
    results = swept["run"].results
    rows = {(f"{c.values[0]:g}", str(c.values[1]), row): results[c.id]["rows"][row]["mpjpe_mm"]
            for c in swept["run"].cells for row in ROWS}
    block = text.split("## Solved IMU, Look-back (frames) = 5")[1]
    absolute, relative = block.split("Relative to the base (%):")[:2]
    line8 = next(ln for ln in absolute.splitlines() if ln.startswith("| 8 |"))
    assert line8.split("|")[-2].strip() == f"{rows[('8', '5', 'Solved IMU')]:.1f}"
    rel8 = next(ln for ln in relative.splitlines() if ln.startswith("| 8 |"))
    assert float(rel8.split("|")[-2]) == pytest.approx(100 * rows[("1", "5", "Solved IMU")] / rows[("8", "5", "Solved IMU")],
                                                       abs=0.1)
    for name in ("mpjpe_imu_drift.png", "mpjpe_lookback.png", "time_since_calibration.png"):
        png = (out / "plots" / name).read_bytes()
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_the_imu_cells_take_the_base_takes_as_donors(swept):
    """The drift-8 cells' test config differs from the base's only in [imu]: its take is made from
    the base test take (generated first: the spec has no base.test_data), not rendered again."""
    cells = {c.id: c for c in swept["run"].cells}
    base_job, drift_job = cells["imu_drift=1_lookback=5_seed0"].test, cells["imu_drift=8_lookback=5_seed0"].test
    assert drift_job.donor == base_job and base_job.generate and base_job.donor is None
    data = {line.split(":")[0]: line for line in swept["log"] if line.startswith("data ")}
    assert data[f"data {base_job.key}"].endswith("1 takes written, 0 kept, 0 from their IMU donor (%s)"
                                                 % data[f"data {base_job.key}"].rsplit("(", 1)[1][:-1])
    assert ": 1 takes written, 0 kept, 1 from their IMU donor (" in data[f"data {drift_job.key}"]
    assert list(data) == [f"data {base_job.key}", f"data {drift_job.key}"]  # the donor first


def test_imu_donors_in_the_plan(swept, base, tmp_path):
    """With a complete base.test_data the IMU cells take their donors there (nothing to generate
    first); cells of another seed or a non-IMU axis generate in full, as before."""
    from synthcap.sweep.cells import data_jobs

    cells = {c.id: c for c in swept["run"].cells}
    test_data = cells["imu_drift=1_lookback=5_seed0"].test.folder
    spec = spec_from_dict(_spec(base, [{"name": "imu_drift", "values": [1, 8]}], seeds=(0, 1), test_data=test_data),
                          "spec.toml")
    planned = {c.id: c.test for c in plan(spec, tmp_path)}
    assert not planned["imu_drift=1_seed0"].generate and planned["imu_drift=1_seed0"].folder == test_data
    donor = planned["imu_drift=8_seed0"].donor
    assert donor.folder == test_data and not donor.generate
    assert planned["imu_drift=8_seed1"].donor is None and planned["imu_drift=1_seed1"].donor is None  # seed + 1
    assert [j.key for j in data_jobs(plan(spec, tmp_path))] == [planned[k].key for k in
                                                                 ("imu_drift=1_seed1", "imu_drift=8_seed0", "imu_drift=8_seed1")]
    occluders = spec_from_dict(_spec(base, [{"name": "occluders", "values": [0, 2]}], test_data=test_data), "spec.toml")
    assert all(c.test.donor is None for c in plan(occluders, tmp_path))


def test_the_donor_base_is_made_only_when_it_pays(swept, base, tmp_path):
    """One IMU cell of its own generates in full (the base takes would be a full generate more);
    two IMU cells share the base as their donor; one cell takes it when its takes are made already."""
    from synthcap.sweep.cells import data_jobs

    def planned(values, out):
        cells = plan(spec_from_dict(_spec(base, [{"name": "imu_drift", "values": values}]), "spec.toml"), out)
        return cells, data_jobs(cells)

    (one,), jobs = planned([8], tmp_path / "one")
    assert one.test.donor is None and jobs == [one.test]
    two, jobs = planned([4, 8], tmp_path / "two")
    (donor,) = {c.test.donor.key for c in two}
    assert [j.key for j in jobs] == [donor] + [c.test.key for c in two]  # the base first, then the two cells from it
    made = next(c for c in swept["run"].cells if c.id == "imu_drift=1_lookback=5_seed0").test  # the base's takes
    assert made.key == donor
    shutil.copytree(made.folder, tmp_path / "made" / "data" / made.key)
    (one,), jobs = planned([8], tmp_path / "made")
    assert one.test.donor.key == donor and [j.key for j in jobs] == [donor, one.test.key]


def test_a_one_cell_sweep_generates_its_takes_directly(swept, base, local_ray, tmp_path, take_contents):
    """A one-cell IMU sweep makes no base takes: one data job, its take generated in full, every
    dataset equal to the 2x2 sweep's take of that cell made from its donor, and the same numbers.
    (The root's attributes differ: they record the derived IMU preset's path, under each sweep's folder.)"""
    lines: list[str] = []
    spec = spec_from_dict(_spec(base, [{"name": "imu_drift", "values": [8]}]), str(base["root"] / "spec.toml"))
    run = run_sweep(spec, tmp_path, Engine(), progress=False, log=lines.append)
    (cell,) = run.cells
    data = [line for line in lines if line.startswith("data ")]
    assert len(data) == 1 and data[0].startswith(f"data {cell.test.key}: 1 takes written, 0 kept, 0 from their IMU donor")
    assert [p.name for p in (tmp_path / "data").iterdir()] == [cell.test.key]
    theirs = next(c for c in swept["run"].cells if c.id == "imu_drift=8_lookback=5_seed0")
    assert theirs.test.donor is not None
    mine_take, their_take = (take_contents(next(Path(f).glob("*.h5"))) for f in (cell.test.folder, theirs.test.folder))
    assert len(mine_take) > 10 and {k: v for k, v in mine_take.items() if k != "/"} == \
        {k: v for k, v in their_take.items() if k != "/"}
    assert run.results[cell.id]["rows"] == swept["run"].results[theirs.id]["rows"]  # lookback 5 is the base's


def test_csv_matches_the_commands_run_by_hand(swept, tmp_path, take_contents):
    out, run = swept["out"], swept["run"]
    cell = next(c for c in run.cells if c.id == "imu_drift=8_lookback=5_seed0")
    takes, pred, ev = tmp_path / "takes", tmp_path / "pred" / "rows.npz", tmp_path / "eval"
    checkpoint = run.results[cell.id]["checkpoint"]
    assert synthcap_main(["generate", cell.test.config_path, "--out", str(takes), "--workers", "1", "--no-progress"]) == 0
    assert synthcap_main(["predict-rows", str(takes), "--checkpoint", checkpoint, "--out", str(pred),
                          "--rows", "Solved IMU", "IMU-LSTM"]) == 0
    assert synthcap_main(["evaluate", str(takes), "--out", str(ev), "--predictions",
                          f"Solved IMU={pred.with_name('rows_solved_imu.npz')}",
                          f"IMU-LSTM={pred.with_name('rows_imu_lstm.npz')}"]) == 0
    from synthcap.data.hdf5_take import read_take

    mine, theirs = read_take(next(takes.glob("*.h5"))), read_take(next(Path(cell.test.folder).glob("*.h5")))
    np.testing.assert_array_equal(mine.imu_orientation, theirs.imu_orientation)
    np.testing.assert_array_equal(mine.mattes, theirs.mattes)
    # the sweep made this cell's take from the base take (IMU donor): the same file as the full generate
    assert cell.test.donor is not None
    assert take_contents(next(takes.glob("*.h5"))) == take_contents(next(Path(cell.test.folder).glob("*.h5")))
    summary = json.loads((ev / "summary.json").read_text())
    result = run.results[cell.id]["rows"]
    by_hand = {r["Approach"]: r for r in _csv(ev / "table.csv")}
    pa = {r["Approach"]: r for r in _csv(ev / "pa_table.csv")}
    sweep_csv = {r["row"]: r for r in _csv(out / "results.csv") if r["cell"] == cell.id}
    for row in ROWS:
        take = next(k for k in summary if k.startswith(row + "/"))
        assert result[row]["mpjpe_mm"] == pytest.approx(summary[take]["mpjpe_mm"], rel=1e-12)
        assert result[row]["coverage"] == pytest.approx(summary[take]["coverage"], rel=1e-12)
        assert f"{result[row]['mpjpe_mm']:.1f}" == by_hand[row]["Mean"]
        assert f"{result[row]['pa_mpjpe_mm']:.1f}" == pa[row]["Mean"]
        assert sweep_csv[row]["mpjpe_mm"] == f"{summary[take]['mpjpe_mm']:.2f}"


def test_a_data_jobs_takes_are_jobs_of_one_cpu_each(swept, base, tmp_path, monkeypatch, take_contents):
    """The takes of a data job are engine jobs of their own, one CPU each (made in the engine's
    workers, no generate pool inside a job), its index a job after them and the cell after the
    index; the takes and the index are those ``synthcap generate`` of the job's config makes."""
    submitted = []
    submit = Engine.submit

    def recording(self, name, fn, *args, cpus=1, gpus=0, after=()):
        submitted.append((name, cpus, tuple(j.name for j in after)))
        return submit(self, name, fn, *args, cpus=cpus, gpus=gpus, after=after)

    monkeypatch.setattr(Engine, "submit", recording)
    spec = spec_from_dict(_spec(base, [{"name": "imu_drift", "values": [8]}], test_overrides={"takes": {"per_motion": 2}}),
                          str(base["root"] / "spec.toml"))
    lines: list[str] = []
    run = run_sweep(spec, tmp_path / "sweep", Engine(processes=True, num_cpus=2), progress=False, log=lines.append)
    ((cell_id, _),) = run.results.items()
    key = run.cells[0].test.key
    takes = (f"take {key} 1/2", f"take {key} 2/2")
    assert submitted == [("base", 1, ()), *((t, 1, ()) for t in takes), (f"data {key}", 0, takes),
                         (f"cell {cell_id}", 1, ("base", f"data {key}"))]
    assert [line for line in lines if line.startswith("data ")][0].startswith(
        f"data {key}: 2 takes written, 0 kept, 0 from their IMU donor (")
    hand = tmp_path / "hand"
    assert synthcap_main(["generate", run.cells[0].test.config_path, "--out", str(hand), "--workers", "2",
                          "--no-progress"]) == 0
    folder = Path(run.cells[0].test.folder)
    names = sorted(p.name for p in hand.glob("*.h5"))
    assert len(names) == 2 and sorted(p.name for p in folder.glob("*.h5")) == names
    assert all(take_contents(folder / n) == take_contents(hand / n) for n in names)
    assert json.loads((folder / "index.json").read_text()) == json.loads((hand / "index.json").read_text())


def test_a_take_job_runs_as_a_generate_pool_worker(monkeypatch):
    """A take job puts its (reused) worker in a generate pool worker's state: one torch thread,
    one llvmpipe thread, denormals kept, whatever a cell job run there before set."""
    import torch

    from synthcap.sweep.jobs import _as_a_generate_worker

    monkeypatch.delenv("LP_NUM_THREADS", raising=False)
    torch.set_num_threads(2)
    torch.set_flush_denormal(True)  # as a cell job leaves it
    try:
        _as_a_generate_worker()
        assert torch.get_num_threads() == 1 and os.environ["LP_NUM_THREADS"] == "1"
        assert torch.tensor([1e-40], dtype=torch.float32).item() != 0.0  # a denormal survives
    finally:
        torch.set_flush_denormal(False)


# ---------------------------------------------------------------------------- resume
def test_a_killed_sweep_resumes_where_it_stopped(swept, base, local_ray, tmp_path):
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(_toml(_spec(base, [{"name": "imu_drift", "values": [1, 8]}, {"name": "lookback", "values": [2, 5]}])))
    out = tmp_path / "out"
    shutil.copytree(swept["out"] / "data", out / "data")  # the takes are made: this test is about the cells
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "synthcap", "sweep", str(spec_file), "--out", str(out),
                             "--processes", "--cpus", "1", "--no-progress"], cwd=REPO, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 240
        while not list((out / "cells").glob("*/result.json")) and time.time() < deadline and proc.poll() is None:
            time.sleep(0.2)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    first = {p.parent.name: p.stat().st_mtime_ns for p in (out / "cells").glob("*/result.json")}
    assert 1 <= len(first) < 4, "the kill came after the first cell and before the last"
    run = run_sweep(load_spec(spec_file), out, Engine(), progress=False, log=lambda _: None)  # on Ray this time
    assert sorted(run.kept) == sorted(first) and len(run.computed) == 4 - len(first)
    assert {p.parent.name: p.stat().st_mtime_ns for p in (out / "cells").glob("*/result.json") if p.parent.name in first} == first
    # the same numbers as the uninterrupted Ray run (deterministic per cell, whatever the engine)
    strip = lambda rows: [{k: v for k, v in r.items()} for r in rows]  # noqa: E731
    assert strip(_csv(out / "results.csv")) == strip(_csv(swept["out"] / "results.csv"))


def _toml(table: dict) -> str:
    from synthcap.sweep.toml_write import dumps

    return dumps(table)


# ---------------------------------------------------------------------------- generate --ray
def test_generate_with_ray_shards(local_ray, base, tmp_path):
    from synthcap.synth.generate_config import load_config, plan_takes
    from synthcap.data.hdf5_take import is_complete, take_spec_of
    from synthcap.data.provenance import NOT_RECORDED
    from synthcap.synth.shards import generate_with_engine

    config_file = base["root"] / "two.toml"
    text = _generate_config(tmp_path / "one.toml", 2, "two", "procedural:walk?seconds=3&seed=5").read_text()
    config_file.write_text(text + '\n[[motions]]\nsource = "procedural:random?seconds=3&seed=6"\n')
    config = load_config(config_file)
    summary = generate_with_engine(config, tmp_path / "takes", Engine(), shards=2, workers=1, progress=False)
    assert sorted(summary.written) == ["two_000000", "two_000001"] and not summary.failed
    for spec in plan_takes(config):
        path = tmp_path / "takes" / f"{spec.name}.h5"
        assert is_complete(path) and take_spec_of(path) == spec.to_dict()
    index = json.loads((tmp_path / "takes" / "index.json").read_text())
    assert [t["name"] for t in index["takes"]] == ["two_000000", "two_000001"] and index["failed"] == []
    with h5py.File(tmp_path / "takes" / "two_000001.h5", "r+") as f:  # as an older synthcap wrote it
        for key in ("inputs", "inputs_digest"):
            del f.attrs[key]
    again = generate_with_engine(config, tmp_path / "takes", Engine(), shards=2, workers=1, progress=False)
    assert again.skipped == ["two_000000"] and again.remade == [("two_000001", (NOT_RECORDED,))]
    assert synthcap_main(["generate", str(config_file), "--out", str(tmp_path / "x"), "--ray", "--shard", "0/2"]) == 2


# ---------------------------------------------------------------------------- specs
@pytest.mark.parametrize("change, message", [
    ({"axes": [{"name": "wobble", "values": [1]}]}, "unknown axis 'wobble'"),
    ({"axes": [{"name": "imu_drift", "values": [1, -2]}]}, "axes[0].values[1]"),
    ({"axes": [{"name": "imu_drift", "values": [1, 1]}]}, "has a value twice"),
    ({"axes": [{"name": "imu_drift", "values": [1], "base": 3}]}, "is not one of the values"),
    ({"axes": [{"name": "lookback", "values": [1], "retrain": True}]}, "always retrains"),
    ({"rows": ["PVH", "Best fusion"]}, "'Best fusion': rows are"),
    ({"seeds": [0, 0]}, "'seeds'"),
    ({"colour": "red"}, "'colour': unknown"),
    ({"axes": [{"name": "cameras", "values": [[1, 1]]}]}, "distinct 1-based camera numbers"),
])
def test_spec_errors_name_the_file_and_key(base, change, message):
    table = {**_spec(base, [{"name": "imu_drift", "values": [1]}]), **change}
    with pytest.raises(ConfigError, match=f"spec.toml: .*{__import__('re').escape(message)}"):
        spec_from_dict(table, "spec.toml")


def test_base_paths_are_checked(base):
    table = _spec(base, [{"name": "imu_drift", "values": [1]}])
    table["base"]["test"] = "no/such/test.toml"
    with pytest.raises(ConfigError, match="base.test': no such file"):
        spec_from_dict(table, "spec.toml")


def test_unseen_subjects_must_be_body_shapes_of_the_test_takes(base, tmp_path):
    spec = spec_from_dict(_spec(base, [{"name": "imu_drift", "values": [1]}], unseen_subjects=["child"]),
                          "spec.toml")
    with pytest.raises(ConfigError, match=r"spec.toml: key 'base.unseen_subjects': 'child' is not a body shape"
                                          r" of the test takes .*test.toml: body.shapes = \['male'\]"):
        plan(spec, tmp_path)
    assert plan(spec_from_dict(_spec(base, [{"name": "imu_drift", "values": [1]}], unseen_subjects=["male"]),
                               "spec.toml"), tmp_path)


@pytest.mark.parametrize("path", sorted((REPO / "training" / "sweeps").glob("*.toml")), ids=lambda p: p.stem)
def test_example_specs_plan(path, tmp_path, monkeypatch):
    monkeypatch.chdir(REPO)  # their paths are relative to the repository, as the benchmark's
    spec = load_spec(path)
    cells = plan(spec, tmp_path)
    assert len(cells) == len(spec.seeds) * int(np.prod([len(a.values) for a in spec.axes]))
    for cell in cells:
        from synthcap.synth.generate_config import config_from_dict

        config_from_dict(cell.test.table, "cell test config")  # every derived config is valid


def test_toml_writer_round_trips_through_tomllib():
    from synthcap.sweep.toml_write import dumps

    table = {"name": "x y", "seed": 3, "f": 1e-05, "inf": float("inf"), "on": True, "list": [1, 2.5, "a"],
             "nested": {"a": {"b": [[1, 2], [3]]}, "q": "quo\"te"}, "dipoles": [{"position_m": [1.0, 0.0, 0.5]}, {"x": 1}],
             "odd key": {"k.k": 1}}
    assert tomllib.loads(dumps(table)) == table


def test_camera_counts_pick_totalcapture_odd_cameras():
    from synthcap.datasets.totalcapture.protocol import CAMERA_SUBSETS
    from synthcap.sweep.axes import camera_subset

    assert tuple(k + 1 for k in camera_subset(4, 8)) == tuple(CAMERA_SUBSETS["odd"])
    assert camera_subset(8, 8) == tuple(range(8)) and camera_subset((2, 5), 8) == (1, 4)
    with pytest.raises(ConfigError, match="the rig has 4"):
        camera_subset(6, 4)


def test_a_derived_preset_is_loaded_back_so_a_bad_base_fails_at_planning(tmp_path):
    from synthcap.assets import find
    from synthcap.sweep.axes import AXES

    base = tmp_path / "mine.toml"
    base.write_text(find("imu", "xsens").read_text() + "\n[typo_section]\nx = 1\n")
    with pytest.raises(ConfigError, match=r"mine_drift8\.toml: unknown key\(s\) typo_section"):
        AXES["imu_drift"].data({"imu": {"presets": [str(base)]}}, 8.0, tmp_path / "presets")
    good = AXES["imu_drift"].data({"imu": {"presets": ["xsens"]}}, 8.0, tmp_path / "presets")
    assert Path(good["imu"]["presets"][0]).name == "xsens_drift8.toml"
