"""The PVH grid on real takes (issue 15): ``import-totalcapture --pvh-resolution / --pvh-size``
stores the volume on that grid with its grid record, so a convnet trained on a 16^3 synthetic
grid (Table 9) can be evaluated on TotalCapture and one of another grid is refused, naming the
file and both grids; ``evaluate --dataset totalcapture`` and ``finetune --root`` import on the
checkpoint's grid.

The real-format takes are the exporter's: synthetic takes (real rendering) written in
TotalCapture's layout and read back through the real-data reader."""

from __future__ import annotations

import contextlib
import io
import json

import h5py
import numpy as np
import pytest

from synthcap.cli import main
from synthcap.data.hdf5_take import open_take, read_pvh, stored_grid, write_take
from synthcap.datasets.totalcapture.export import export_totalcapture
from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.errors import ConfigError
from synthcap.eval.evaluate import load_predictions
from synthcap.models.config import stage_config_from_dict
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
from synthcap.training import checkpoint_path, run_stage

FRAMES = 8
TINY = {"pvh_net": {"conv": [8, 8, 8, 8], "fc": [32, 32]}}
SMALL_GRID = {"resolution": [16, 16, 16], "size": [1.8, 1.8, 1.8]}
PAPER_GRID = {"resolution": [30, 30, 30], "size": [2.0, 2.0, 2.0]}

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _synthetic(folder, name: str, **grid):
    spec = TakeSpec(name=name, motion="procedural:walk?seconds=3&seed=2", seed=4, width=64, height_px=48,
                    frames=(0, FRAMES), imu_preset="xsens", detector="none", store_rgb=True, pvh=True, **grid)
    folder.mkdir(parents=True, exist_ok=True)
    with TakeSynthesizer(spec) as synth:
        return write_take(folder / f"{name}.h5", synth)


def _convnet(out, train):
    """A matte-channel convnet trained for one step on the takes of ``train`` (real takes without
    2D detections carry the matte channel only)."""
    run_stage(stage_config_from_dict({
        "stage": "pvh_net", "size": "small", "out_dir": str(out), "seed": 3, "model": TINY,
        "data": {"train": str(train), "pvh_channels": "matte"}, "log": {"progress": False, "checkpoint_every": 0},
        "optim": {"batch_size": 4, "steps": 1}}), resume=False, device="cpu")
    return checkpoint_path(out)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """A TotalCapture root (S1 walking1, walking2: one synthetic take exported twice), a 16^3 /
    1.8 m convnet and a 30^3 / 2 m one, each trained on synthetic takes of its grid."""
    base = tmp_path_factory.mktemp("tc_grid")
    paper = _synthetic(base / "paper", "s1_walk")
    small = _synthetic(base / "small", "s1_walk16", pvh_resolution=16, pvh_size=1.8)
    export_totalcapture([paper, paper], base / "tc", subject="S1")
    return {"root": base / "tc", "base": base,
            "small_net": _convnet(base / "net16", small.parent), "paper_net": _convnet(base / "net30", paper.parent)}


def _synthcap(*argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def small_cache(world):
    """``synthcap import-totalcapture ROOT --out CACHE --pvh-resolution 16 --pvh-size 1.8``."""
    cache = world["base"] / "cache16"
    code, out, err = _synthcap("import-totalcapture", world["root"], "--out", cache, "--sequences", "s1_walking2",
                               "--pvh-resolution", 16, "--pvh-size", 1.8)
    assert code == 0, err
    return cache


def test_import_stores_the_pvh_on_the_grid_asked_for(small_cache):
    (path,) = sorted(small_cache.glob("*.h5"))
    volumes, centres = read_pvh(path)
    assert volumes.shape == (FRAMES, 1, 16, 16, 16) and centres.shape == (FRAMES, 3)
    assert 0.0 < float(volumes.max()) <= 1.0  # a hull, not an empty volume
    with h5py.File(path, "r") as f:
        assert stored_grid(f) == SMALL_GRID
        options = json.loads(f.attrs["attrs"])["options"]
    assert (options["pvh_resolution"], options["pvh_size"]) == (16, 1.8)  # the cache key holds the grid


def test_a_default_import_keeps_the_papers_grid_and_the_old_cache_key(world, tmp_path):
    code, _, err = _synthcap("import-totalcapture", world["root"], "--out", tmp_path, "--sequences", "s1_walking1")
    assert code == 0, err
    (path,) = sorted(tmp_path.glob("*.h5"))
    with h5py.File(path, "r") as f:
        assert stored_grid(f) == PAPER_GRID and f["pvh"].shape[2:] == (30, 30, 30)
        options = json.loads(f.attrs["attrs"])["options"]
    assert "pvh_resolution" not in options and "pvh_size" not in options  # files cached before the key stay valid


def test_the_same_volume_on_both_grids(world, small_cache, tmp_path):
    """The 16^3 / 1.8 m and 30^3 / 2 m volumes of the same frames hold the same hull (m^3)."""
    code, _, err = _synthcap("import-totalcapture", world["root"], "--out", tmp_path, "--sequences", "s1_walking2")
    assert code == 0, err
    small, _ = read_pvh(next(small_cache.glob("*.h5")))
    paper, _ = read_pvh(next(tmp_path.glob("*.h5")))
    hull = [float(v[:, 0].astype(np.float64).sum()) * (edge / n) ** 3 / FRAMES
            for v, edge, n in ((small, 1.8, 16), (paper, 2.0, 30))]
    assert hull[1] > 0.02 and hull[0] == pytest.approx(hull[1], rel=0.1)


def test_a_checkpoint_of_another_grid_is_refused_naming_the_file_and_both_grids(world, small_cache, tmp_path):
    (path,) = sorted(small_cache.glob("*.h5"))
    code, _, err = _synthcap("predict-rows", small_cache, "--checkpoint", world["paper_net"], "--out", tmp_path / "p.npz")
    assert code == 2
    assert err.startswith(f"synthcap predict-rows: error: {path}: the convnet was trained on PVH volumes of 30^3 voxels "
                          "over 2 m, take 's1_walking2' has 16^3 voxels over 1.8 m")
    assert "--pvh-resolution / --pvh-size of import-totalcapture" in err and err.count("\n") == 1


def test_a_net_of_the_takes_grid_predicts_them(world, small_cache, tmp_path):
    code, out, err = _synthcap("predict-rows", small_cache, "--checkpoint", world["small_net"], "--out", tmp_path / "p.npz")
    assert code == 0, err
    (path,) = sorted(small_cache.glob("*.h5"))
    with open_take(path) as take:
        joints = load_predictions(tmp_path / "p_pvh.npz", take, "tc17")  # one file per row: the PVH row
    assert joints.shape == (FRAMES, 17, 3) and np.isfinite(joints).all()


def test_evaluate_totalcapture_imports_on_the_checkpoints_grid(world, tmp_path):
    cache = tmp_path / "cache"
    code, out, err = _synthcap("evaluate", "--dataset", "totalcapture", "--root", world["root"], "--checkpoint",
                               world["small_net"], "--cache", cache, "--subjects", "S1", "--out", tmp_path / "eval")
    assert code == 0, err
    (path,) = sorted(cache.glob("*.h5"))
    with h5py.File(path, "r") as f:
        assert stored_grid(f) == SMALL_GRID
    assert "PVH" in (tmp_path / "eval" / "table.csv").read_text()
    # an explicit grid is the user's: the convnet refuses it, naming the cached take and both grids
    code, _, err = _synthcap("evaluate", "--dataset", "totalcapture", "--root", world["root"], "--checkpoint",
                             world["small_net"], "--cache", cache, "--subjects", "S1", "--out", tmp_path / "eval30",
                             "--pvh-resolution", 30)
    assert code == 2
    line = err.splitlines()[-1]  # after the import's progress bars
    assert line.startswith("synthcap evaluate: error: ") and ".h5: the convnet was trained on PVH volumes of 16^3" in line
    assert "16^3 voxels over 1.8 m, take 's1_walking2' has 30^3 voxels over 2 m" in line


def test_finetune_imports_the_split_on_the_pretrained_convnets_grid(world, tmp_path):
    cache = tmp_path / "cache"
    code, out, err = _synthcap("finetune", world["small_net"], "--out", tmp_path / "ft", "--root", world["root"],
                               "--cache", cache, "--subjects", "S1", "--steps", "1", "--device", "cpu")
    assert code == 0, err
    paths = sorted(cache.glob("*.h5"))
    assert paths
    for path in paths:
        with h5py.File(path, "r") as f:
            assert stored_grid(f) == SMALL_GRID


def test_bad_grid_options_are_refused():
    for kwargs, message in (({"pvh_resolution": 4}, r"pvh_resolution must be a whole number of voxels in \[8, 128\]"),
                            ({"pvh_resolution": 16.0}, "pvh_resolution must be a whole number"),
                            ({"pvh_size": 0.1}, r"pvh_size must be an edge in metres in \[0.5, 10.0\]")):
        with pytest.raises(ConfigError, match=f"^TotalCaptureOptions: {message}"):
            TotalCaptureOptions(**kwargs)
    code, _, err = _synthcap("evaluate", "takes", "--out", "x", "--pvh-size", 1.5)
    assert code == 2 and "--pvh-size need --dataset totalcapture" in err
