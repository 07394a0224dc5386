"""synthcap generate: config validation, plan and shards, determinism, bad motions, resume after a kill."""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from synthcap.synth.generate import generate
from synthcap.cli.generate import add_generate_parser
from synthcap.synth.generate_config import config_from_dict, load_config, plan_takes, shard_takes
from synthcap.data.hdf5_take import PARTIAL_SUFFIX, TakeFileError, is_complete, open_take, read_take
from synthcap.errors import ConfigError, SynthcapError

REPO = Path(__file__).resolve().parents[1]
SMALL = {"output": {"width": 48, "height": 40}, "cameras": {"rigs": ["human36m"]},
         "vision": {"faults": ["clean", "studio"]}, "body": {"shapes": ["male", "female"]}}


def _config(tmp_path: Path, motions: list[dict], per_motion: int = 2, frames=(0, 12)) -> Path:
    lines = ["seed = 3", "[output]", "width = 48", "height = 40", f"dir = '{tmp_path / 'out'}'",
             "[takes]", f"per_motion = {per_motion}", f"frames = [{frames[0]}, {frames[1]}]",
             "[cameras]", "rigs = ['human36m']", "[vision]", "faults = ['clean', 'studio']"]
    for m in motions:
        lines += ["[[motions]]"] + [f"{k} = {json.dumps(v)}" for k, v in m.items()]
    path = tmp_path / "gen.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser()
    add_generate_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["generate", *argv])
    return args.func(args)


# ---------------------------------------------------------------------- config errors
@pytest.mark.parametrize("data, key, allowed", [
    ({"vision": {"fualts": ["clean"]}}, "vision.fualts", "faults"),
    ({"cameras": {"rigs": ["nowhere"]}}, "cameras.rigs", "totalcapture"),
    ({"vision": {"semantic_mode": "blobs"}}, "vision.semantic_mode", "groups"),
    ({"vision": {"detector": "yolo"}}, "vision.detector", "openpose_like"),
    ({"imu": {"presets": ["cheap"]}}, "imu.presets", "xsens"),
    ({"output": {"width": "wide"}}, "output.width", "integer"),
    ({"takes": {"frames": [10, 5]}}, "takes.frames", "start < stop"),
    ({"output": {"store_pvh": 1}}, "output.store_pvh", "true or false"),
    ({"vision": {"occlusion": "xray"}}, "vision.occlusion", "labels"),
    ({"vision": {"semantic_missing": "skip"}}, "vision.semantic_missing", "abstain"),
    ({"vision": {"semantic_mode": "label", "semantic_missing": "abstain"}}, "vision.semantic_missing", "groups"),
    ({"vision": {"semantic_sigma": -1.0}}, "vision.semantic_sigma", "[0.01, 10.0]"),
    ({"motions": [{"source": "procedural:dance"}]}, "motions[0].source", "procedural:walk"),
    ({"motions": [{"folder": "/no/such/folder"}]}, "motions[0].folder", "no such folder"),
    ({"sed": 1}, "sed", "seed"),
])  # fmt: skip
def test_invalid_config_names_the_key_and_allowed_values(data, key, allowed):
    with pytest.raises(ConfigError) as err:
        config_from_dict({**SMALL, **data}, "cfg.toml")
    message = str(err.value)
    assert "cfg.toml" in message and key in message and allowed in message


def test_documented_example_config_is_valid():
    config = load_config(REPO / "training" / "generate_default.toml")
    specs = plan_takes(config)
    assert len(specs) == 4 and specs[0].width == 480
    assert plan_takes(config) == specs  # the plan is deterministic
    benchmark = plan_takes(load_config(REPO / "training" / "benchmark" / "dataset_train.toml"))
    assert {(s.semantic_missing, s.semantic_sigma, s.width) for s in benchmark} == {("abstain", 3.0, 480)}


def test_shards_cover_every_take_exactly_once():
    config = config_from_dict({**SMALL, "takes": {"per_motion": 5},
                               "motions": [{"source": "procedural:walk"}, {"source": "procedural:rom", "weight": 1.4}]})
    names = [s.name for s in plan_takes(config)]
    assert len(names) == 12 and len(set(names)) == 12
    shards = [[s.name for s in shard_takes(plan_takes(config), (i, 5))] for i in range(5)]
    assert sorted(sum(shards, [])) == sorted(names)
    assert sum(len(s) for s in shards) == len(names)


# ---------------------------------------------------------------------- generation
def _arrays(path: Path) -> dict[str, np.ndarray]:
    take = read_take(path)
    return {k: getattr(take, k) for k in ("mattes", "semantic", "joints", "imu_orientation", "imu_acceleration",
                                          "imu_gyro", "imu_magnetometer", "imu_valid")}


def test_generate_is_deterministic_sharded_and_skips_bad_motions(tmp_path, capsys):
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n")
    cfg = _config(tmp_path, [{"source": "procedural:walk?seconds=3"}, {"source": str(bad)}])
    a, b = tmp_path / "a", tmp_path / "b"
    assert _run_cli([str(cfg), "--out", str(a), "--workers", "2", "--no-progress"]) == 0
    captured = capsys.readouterr()
    printed = captured.out
    assert "2 written" in printed and "2 failed" in printed and "broken.bvh" in printed
    warnings = [ln for ln in captured.err.splitlines() if "warning: skipped take" in ln]
    assert len(warnings) == 2 and all("broken.bvh" in ln and "MotionFormatError" in ln for ln in warnings)
    config = load_config(cfg)
    for i in (0, 1):
        summary = generate(config, b, workers=1, shard=(i, 2), progress=False)
        assert len(summary.written) == 1 and len(summary.failed) == 1
    index = json.loads((a / "index.json").read_text())
    assert [t["name"] for t in index["takes"]] == ["synth_000000", "synth_000001"]
    assert [f["name"] for f in index["failed"]] == ["synth_000002", "synth_000003"]
    assert all(f["motion"] == str(bad) and f"{bad}:" in f["error"] for f in index["failed"])
    for name in ("synth_000000", "synth_000001"):
        x, y = _arrays(a / f"{name}.h5"), _arrays(b / f"{name}.h5")
        for key in x:
            assert np.array_equal(x[key], y[key], equal_nan=True), (name, key)
    assert not np.array_equal(_arrays(a / "synth_000000.h5")["mattes"], _arrays(a / "synth_000001.h5")["mattes"])
    again = generate(config, a, workers=1, progress=False)
    assert again.written == [] and again.skipped == ["synth_000000", "synth_000001"]


def test_strict_stops_on_a_bad_motion(tmp_path):
    bad = tmp_path / "broken.bvh"
    bad.write_text("not a bvh\n")
    config = load_config(_config(tmp_path, [{"source": str(bad)}], per_motion=1))
    with pytest.raises(SynthcapError, match="broken.bvh.*--strict"):
        generate(config, tmp_path / "out", workers=1, strict=True, progress=False)


def _worker_pids(parent: int) -> list[int]:
    """Pids of the generator's spawned worker processes (not multiprocessing's resource tracker)."""
    pids = []
    for task in Path(f"/proc/{parent}/task").iterdir():
        for child in (task / "children").read_text().split():
            cmdline = Path(f"/proc/{child}/cmdline").read_bytes().replace(b"\0", b" ")
            if b"spawn_main" in cmdline and b"resource_tracker" not in cmdline:
                pids.append(int(child))
    return pids


def test_killed_worker_stops_the_run_clearly_and_a_rerun_resumes(tmp_path):
    cfg = _config(tmp_path, [{"source": "procedural:walk?seconds=3"}], per_motion=3, frames=(0, 40))
    out = tmp_path / "out"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.Popen([sys.executable, "-m", "synthcap", "generate", str(cfg), "--workers", "1",
                             "--no-progress"], env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and proc.poll() is None and not list(out.glob(f"*{PARTIAL_SUFFIX}")):
        time.sleep(0.02)
    assert proc.poll() is None, proc.stderr.read().decode()
    workers = _worker_pids(proc.pid)
    assert len(workers) == 1
    os.kill(workers[0], signal.SIGKILL)  # the worker dies mid-take; the parent lives on
    _, err = proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert "worker process died" in err.decode() and "rerun" in err.decode()
    assert "Traceback" not in err.decode()
    for p in out.glob(f"*{PARTIAL_SUFFIX}"):
        with pytest.raises(TakeFileError):
            open_take(p)
    summary = generate(load_config(cfg), out, workers=1, progress=False)
    assert len(summary.written) + len(summary.skipped) == 3
    assert all(is_complete(p) for p in out.glob("*.h5")) and len(list(out.glob("*.h5"))) == 3
    assert list(out.glob(f"*{PARTIAL_SUFFIX}")) == []


def _indexed(out: Path) -> list[str]:
    """The take files index.json lists (empty before it exists)."""
    try:
        return sorted(t["file"] for t in json.loads((out / "index.json").read_text())["takes"])
    except FileNotFoundError:
        return []


def test_resume_after_the_generator_is_killed_mid_take(tmp_path):
    cfg = _config(tmp_path, [{"source": "procedural:walk?seconds=3"}], per_motion=3, frames=(0, 30))
    out = tmp_path / "out"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.Popen([sys.executable, "-m", "synthcap", "generate", str(cfg), "--workers", "1",
                             "--no-progress"], env=env, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 180  # a loaded 2-core host takes a minute to spawn and start a take
    partials: list[Path] = []
    while time.monotonic() < deadline and proc.poll() is None:
        partials = list(out.glob(f"*{PARTIAL_SUFFIX}"))
        if list(out.glob("*.h5")) and partials and _indexed(out):
            break
        time.sleep(0.02)
    assert proc.poll() is None, proc.stderr.read().decode()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    time.sleep(0.5)  # the worker dies with its parent (PR_SET_PDEATHSIG)
    leftovers = list(out.glob(f"*{PARTIAL_SUFFIX}"))
    assert leftovers, "expected the take in progress to be left as a temporary file"
    for p in leftovers:
        with pytest.raises(TakeFileError):
            open_take(p)
    done_before = sorted(p.name for p in out.glob("*.h5") if is_complete(p))
    assert 1 <= len(done_before) < 3
    assert _indexed(out) == done_before  # the index written after each take lists what the killed run finished
    summary = generate(load_config(cfg), out, workers=1, progress=False)
    assert sorted(summary.skipped) == [n[:-3] for n in done_before]
    assert len(summary.written) == 3 - len(done_before)
    assert sorted(p.name for p in out.glob("*.h5")) == ["synth_000000.h5", "synth_000001.h5", "synth_000002.h5"]
    assert all(is_complete(p) for p in out.glob("*.h5"))
    assert list(out.glob(f"*{PARTIAL_SUFFIX}")) == []
    assert len(json.loads((out / "index.json").read_text())["takes"]) == 3
