"""The built wheel is a working install: it holds every asset of sim_assets/ and every module,
and ``synthcap demo`` runs from it in a fresh virtual environment, away from the repository.

The fresh venv has no network: its dependencies come from this environment's site-packages
through a ``.pth`` line (a path added that way does not run that folder's own ``.pth`` files,
so the repository's editable-install finder stays inactive); the test checks that
``synthcap`` is imported from the installed wheel.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest
from setuptools import find_packages

from synthcap.assets import read_toml

REPO = Path(__file__).resolve().parents[1]
SOURCES = ("pyproject.toml", "README.md", "synthcap", "sim_assets")


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None, timeout: float = 600) -> str:
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{' '.join(map(str, cmd))} failed:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


def _files(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file() and "__pycache__" not in p.parts}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """``pip wheel .`` of a copy of the sources (building in the checkout would leave build/ there)."""
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:
        if (REPO / name).is_dir():
            shutil.copytree(REPO / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(REPO / name, src / name)
    out = tmp_path_factory.mktemp("dist")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-q",
          "-w", str(out), str(src)], cwd=src)  # fmt: skip
    (path,) = out.glob("synthcap-*.whl")
    return path


def test_the_package_list_is_the_source_tree():
    """pyproject.toml lists the packages (the assets mapping needs it): a new subpackage must be added."""
    listed = read_toml(REPO / "pyproject.toml")["tool"]["setuptools"]["packages"]
    kinds = sorted(f"synthcap.sim_assets.{p.name}" for p in (REPO / "sim_assets").iterdir() if p.is_dir())
    assert sorted(listed) == sorted(find_packages(str(REPO), include=["synthcap*"]) + ["synthcap.sim_assets", *kinds])


def test_the_wheel_holds_every_asset_and_module(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assets = {f"synthcap/sim_assets/{f}" for f in _files(REPO / "sim_assets")}
    modules = {f"synthcap/{f}" for f in _files(REPO / "synthcap") if f.endswith(".py")}
    assert len(assets) >= 20 and assets <= names, sorted(assets - names)
    assert modules <= names, sorted(modules - names)


@pytest.mark.slow  # about 1 minute of CPU (the demo renders 3 s of 8 views); 3 minutes on a loaded host
def test_the_installed_wheel_runs_the_demo_elsewhere(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    site = Path(_run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp_path).strip())
    (site / "deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env["MUJOCO_GL"] = env.get("MUJOCO_GL", "egl")
    _run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)], tmp_path, env)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    where = _run([str(python), "-c", "import synthcap, synthcap.assets as a; print(synthcap.__file__); print(a.SIM_ASSETS)"],
                 elsewhere, env).split()  # fmt: skip
    assert all(Path(p).is_relative_to(site) for p in where), where
    assert sorted(_files(Path(where[1]))) == sorted(_files(REPO / "sim_assets"))
    out = elsewhere / "demo"
    _run([str(env_dir / "bin" / "synthcap"), "demo", "--seconds", "3", "--out", str(out)], elsewhere, env)
    written = _files(out)
    assert written and any(f.endswith(".png") for f in written), sorted(written)
