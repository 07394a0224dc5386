"""The command line answers without loading the library (issue 15): building the parser, every
``synthcap CMD --help`` and a refused option import none of the heavy modules, each in a fresh
interpreter; ``import synthcap`` leaves Gymnasium out and still registers the env once it loads."""

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("torch", "numpy", "scipy", "cv2", "mujoco", "h5py", "gymnasium", "matplotlib", "ray", "dm_control", "trimesh")

# Runs in a fresh interpreter: every subcommand's --help (in-process, so sys.modules is the one
# the parser built), then a few refused command lines; prints what it saw as JSON.
PROBE = r"""
import argparse, contextlib, io, json, sys
from synthcap.cli import build_parser, main

def run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return {"code": code, "stdout": out.getvalue(), "stderr": err.getvalue()}

HEAVY = %r
parser = build_parser()
after_build = [m for m in HEAVY if m in sys.modules]
sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
commands = list(sub.choices)
helps = {c: run([c, "--help"]) for c in commands}
after_help = [m for m in HEAVY if m in sys.modules]
refused = {" ".join(a): run(a) for a in (["demo", "--seconds", "0"], ["imu", "procedural:walk", "--seed", "-5"],
                                          ["generate", "--seed", "-1", "x"], ["train", "--device", "tpu", "x.toml"])}
print(json.dumps({"after_build": after_build, "commands": commands, "helps": helps, "after_help": after_help,
                  "refused": refused, "after_refused": [m for m in HEAVY if m in sys.modules]}))
""" % (HEAVY,)


def _python(code: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL="egl")
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=REPO, timeout=120)


@pytest.fixture(scope="module")
def seen() -> dict:
    """What :data:`PROBE` saw in a fresh interpreter."""
    done = _python(PROBE)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_the_parser_and_every_help_load_no_heavy_module(seen):
    assert seen["after_build"] == [], f"building the synthcap parser imported {seen['after_build']}"
    assert seen["after_help"] == [], f"synthcap CMD --help imported {seen['after_help']}"
    assert len(seen["commands"]) >= 15 and {"generate", "train", "sweep", "import-totalcapture"} <= set(seen["commands"])
    for command, result in seen["helps"].items():
        assert result["code"] == 0, (command, result["stderr"])
        assert result["stdout"].startswith(f"usage: synthcap {command}"), command


def test_a_bad_option_is_refused_before_any_heavy_import(seen):
    assert seen["after_refused"] == [], f"a refused command line imported {seen['after_refused']}"
    refused = seen["refused"]
    assert refused["demo --seconds 0"]["code"] == 2
    assert "synthcap demo: error: --seconds must lie in [0.0166667, 600], got 0.0" in refused["demo --seconds 0"]["stderr"]
    assert refused["imu procedural:walk --seed -5"]["code"] == 2
    assert "--seed must lie in [0, 4.29497e+09], got -5" in refused["imu procedural:walk --seed -5"]["stderr"]
    assert refused["generate --seed -1 x"]["code"] == 2  # argparse: generate has no --seed
    assert "unrecognized arguments" in refused["generate --seed -1 x"]["stderr"]
    assert refused["train --device tpu x.toml"]["code"] == 2
    assert "invalid choice: 'tpu'" in refused["train --device tpu x.toml"]["stderr"]


def test_the_entry_point_and_python_m_synthcap_answer_help():
    env = dict(os.environ, MUJOCO_GL="egl")
    script = Path(sysconfig.get_path("scripts")) / "synthcap"
    runs = [[sys.executable, "-m", "synthcap", "--help"], [sys.executable, "-m", "synthcap", "train", "--help"]]
    if script.is_file():  # the console script of the installed package
        runs.append([str(script), "--help"])
    for argv in runs:
        done = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=REPO, timeout=120)
        assert done.returncode == 0, (argv, done.stderr)
        assert done.stdout.startswith("usage: synthcap"), argv


def test_import_synthcap_leaves_gymnasium_out_and_registers_the_env_when_it_loads():
    done = _python("import sys, synthcap\n"
                   "print('gymnasium' in sys.modules, 'numpy' in sys.modules)\n"
                   "import gymnasium\n"
                   "print(gymnasium.spec('synthcap/MocapReplay-v0').entry_point)\n")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "False", "synthcap.envs.mocap_replay:MocapReplayEnv"]
    done = _python("import gymnasium, synthcap\nprint(gymnasium.spec('synthcap/MocapReplay-v0').max_episode_steps)\n")
    assert done.returncode == 0 and done.stdout.split() == ["6000"], done.stderr  # Gymnasium loaded first
