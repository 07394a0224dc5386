"""The PVH grid as a config key (issue 15, item 4): ``[output] pvh_resolution / pvh_size`` of
the generate config, stored in the take file and read back; the env's observation follows it;
the convnet is built for the takes' grid and its checkpoint refuses another one (takes,
a pipeline config, the downstream stages). Tiny takes generated here (real rendering, real PVH)."""

from __future__ import annotations

import argparse
from pathlib import Path

import h5py
import numpy as np
import pytest

from synthcap.synth.generate import generate
from synthcap.synth.generate_config import OutputConfig, config_from_dict, load_config
from synthcap.data.hdf5_take import open_take, read_pvh, read_take, stored_grid, take_spec_of
from synthcap.synth.synthesis import TakeSpec
from synthcap.envs.mocap_replay import MocapReplayEnv
from synthcap.errors import ConfigError, InputFormatError
from synthcap.eval.evaluate import load_predictions
from synthcap.models.config import stage_config_from_dict
from synthcap.predict import PVH, PosePipeline
from synthcap.cli.infer import add_infer_parser
from synthcap.sweep.axes import axis
from synthcap.training import build_task, checkpoint_path, load_model, run_stage
from synthcap.training.finetune import load_checkpoint, load_pretrained
from synthcap.training.provenance import StaleCheckpointError
from synthcap.vision.voxel_grid import VoxelGrid

REPO = Path(__file__).resolve().parents[1]
FRAMES = 8
TINY = {"pvh_net": {"conv": [8, 8, 8, 8], "fc": [32, 32]}, "temporal": {"hidden": 16}}

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _generate_config(out: Path, prefix: str, **output) -> dict:
    return {"seed": 5, "motions": [{"source": "procedural:walk?seconds=3"}],
            "output": {"dir": str(out), "prefix": prefix, "width": 96, "height": 80, "store_pvh": True, **output},
            "takes": {"per_motion": 1, "frames": [0, FRAMES]}, "cameras": {"rigs": ["human36m"]},
            "vision": {"occlusion": "labels"}}


@pytest.fixture(scope="module")
def takes(tmp_path_factory) -> dict[int, Path]:
    """One take of a 16^3 grid over 1.8 m and one of 12^3 over 2 m, each in its own folder."""
    root = tmp_path_factory.mktemp("grids")
    folders = {}
    for voxels, size in ((16, 1.8), (12, 2.0)):
        config = config_from_dict(_generate_config(root / f"g{voxels}", f"g{voxels}", pvh_resolution=voxels,
                                                   pvh_size=size), f"g{voxels}.toml")
        summary = generate(config, progress=False, in_process=True)
        assert len(summary.written) == 1, summary
        folders[voxels] = root / f"g{voxels}"
    return folders


def _take(folder: Path) -> Path:
    (path,) = sorted(folder.glob("*.h5"))
    return path


def _stage(out: Path, stage: str, train: Path, **data):
    return stage_config_from_dict({
        "stage": stage, "size": "small", "out_dir": str(out / stage), "seed": 3, "model": TINY,
        "data": {"train": str(train), **data}, "log": {"progress": False, "checkpoint_every": 0},
        "optim": {"batch_size": 4, "steps": 1}, "inputs": {"pvh_net": str(checkpoint_path(out / "pvh_net"))}})


@pytest.fixture(scope="module")
def convnet(takes, tmp_path_factory) -> Path:
    """A convnet trained for a step on the 16^3 take (the stage config's pvh_net.grid is the default 30)."""
    out = tmp_path_factory.mktemp("convnet")
    run_stage(_stage(out, "pvh_net", takes[16]), resume=False, device="cpu")
    return out


# ---------------------------------------------------------------------- the config key
def test_defaults_are_the_papers_30_cubed_over_2_m():
    assert (OutputConfig().pvh_resolution, OutputConfig().pvh_size) == (30, 2.0)
    shipped = load_config(REPO / "training" / "generate_default.toml").output
    assert (shipped.pvh_resolution, shipped.pvh_size) == (30, 2.0)
    spec = TakeSpec("t", "procedural:walk", 1, pvh=True)
    assert spec.grid == VoxelGrid(30, 2.0)
    assert "pvh_resolution" not in spec.to_dict() and "pvh_size" not in spec.to_dict()  # older takes' specs compare equal


@pytest.mark.parametrize("output, message", [
    ({"pvh_resolution": 4}, "'output.pvh_resolution' must lie in [8, 128], got 4"),
    ({"pvh_resolution": 256}, "'output.pvh_resolution' must lie in [8, 128], got 256"),
    ({"pvh_resolution": 16.5}, "output.pvh_resolution' must be an integer"),
    ({"pvh_resolution": True}, "output.pvh_resolution' must be an integer"),
    ({"pvh_size": 0.0}, "'output.pvh_size' must lie in [0.5, 10.0], got 0.0"),
    ({"pvh_size": 50}, "'output.pvh_size' must lie in [0.5, 10.0], got 50"),
    ({"pvh_size": "2m"}, "output.pvh_size' must be a finite number"),
    ({"pvh_voxels": 16}, "pvh_voxels"),
])
def test_bad_grid_values_are_refused_naming_the_file_and_key(tmp_path, output, message):
    with pytest.raises(ConfigError, match="^cfg.toml") as err:
        config_from_dict(_generate_config(tmp_path, "x", **output), "cfg.toml")
    assert message in str(err.value)


def test_take_spec_and_env_refuse_a_bad_grid():
    with pytest.raises(ConfigError, match=r"TakeSpec: pvh_resolution must be a whole number of voxels in \[8, 128\]"):
        TakeSpec("t", "procedural:walk", 1, pvh_resolution=2)
    for kwargs, message in (({"pvh_resolution": 7}, "pvh_resolution"), ({"pvh_resolution": "16"}, "pvh_resolution"),
                            ({"pvh_size": float("nan")}, "pvh_size"), ({"pvh_size": -2.0}, "pvh_size")):
        with pytest.raises(ConfigError, match=f"^MocapReplayEnv: {message} must be"):
            MocapReplayEnv(include_pvh=True, **kwargs)


# ---------------------------------------------------------------------- stored and read back
def test_the_take_file_stores_its_grid(takes):
    path = _take(takes[16])
    with h5py.File(path, "r") as f:
        assert stored_grid(f) == {"resolution": [16, 16, 16], "size": [1.8, 1.8, 1.8]}
    volumes, _ = read_pvh(path)
    assert volumes.shape[0] == FRAMES and volumes.shape[2:] == (16, 16, 16)
    spec = take_spec_of(path)
    assert (spec["pvh_resolution"], spec["pvh_size"]) == (16, 1.8)
    assert TakeSpec.from_dict(spec).grid == VoxelGrid(16, 1.8)
    # the same config again: the take is recognised as made (its stored spec, grid included), not rendered again
    config = config_from_dict(_generate_config(takes[16], "g16", pvh_resolution=16, pvh_size=1.8), "g16.toml")
    assert generate(config, progress=False, in_process=True).skipped == [path.stem]


def _env(**grid) -> MocapReplayEnv:
    return MocapReplayEnv(motions=("procedural:walk?seconds=3",), rigs=("human36m",), width=64, height=48,
                          semantic_mode=None, include_pvh=True, **grid)


def test_the_env_observes_the_pvh_on_its_grid():
    env, default = _env(pvh_resolution=16, pvh_size=2.0), _env()
    try:
        assert env.observation_space["pvh"].shape == (1, 16, 16, 16)
        assert default.observation_space["pvh"].shape == (1, 30, 30, 30)
        obs, info = env.reset(seed=1)
        assert obs["pvh"].shape == (1, 16, 16, 16) and env.observation_space.contains(obs)
        assert TakeSpec.from_dict(info["take"]).grid == VoxelGrid(16, 2.0)  # the episode regenerates on its grid
        fine, _ = default.reset(seed=1)
        # the same hull on 125 mm and 67 mm voxels of the same volume: its volume (occupancy x voxel volume, m^3) agrees
        volumes = [float(o["pvh"].sum()) * (2.0 / n) ** 3 for o, n in ((obs, 16), (fine, 30))]
        assert volumes[1] > 0.05 and volumes[0] == pytest.approx(volumes[1], rel=0.05)
        obs, *_ = env.step(np.zeros((17, 3), np.float32))
        assert env.observation_space.contains(obs)
    finally:
        env.close()
        default.close()


# ---------------------------------------------------------------------- the convnet follows the data
def test_a_16_cubed_take_is_trained_and_predicted_end_to_end(takes, convnet, tmp_path):
    path = checkpoint_path(convnet / "pvh_net")
    net = load_model(path)
    assert net.config.grid == 16
    assert net.checkpoint["model_meta"]["grid"] == {"resolution": [16, 16, 16], "size": [1.8, 1.8, 1.8]}
    pipeline = PosePipeline.load(path, grid=VoxelGrid(16, 1.8))
    with open_take(_take(takes[16])) as take:
        stored = pipeline.predict_take(take)[PVH]
    assert stored.shape == (FRAMES, 17, 3) and np.isfinite(stored).all()
    # without a stored PVH the pipeline computes it from the mattes on the convnet's grid
    take = read_take(_take(takes[16]))
    assert pipeline.hull_for(take.info).grid == VoxelGrid(16, 1.8)
    live = pipeline.predict_take(take)[PVH]
    assert float(np.abs(live - stored).max()) < 0.05  # float16 storage, uint8 images
    parser = argparse.ArgumentParser()
    add_infer_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["infer", str(takes[16]), "--checkpoint", str(path), "--out", str(tmp_path / "p.npz"),
                              "--no-progress"])
    assert args.func(args) == 0
    np.testing.assert_allclose(load_predictions(tmp_path / "p_pvh.npz", take, "tc17"), stored, atol=1e-4)


def test_a_checkpoint_refuses_another_grid(takes, convnet):
    path = checkpoint_path(convnet / "pvh_net")
    other = _take(takes[12])
    with pytest.raises(InputFormatError) as err, open_take(other) as take:
        PosePipeline.load(path).predict_take(take)
    assert str(err.value).startswith(f"{other}: the convnet was trained on PVH volumes of 16^3 voxels over 1.8 m, "
                                     "take 'g12_000000' has 12^3 voxels over 2 m")
    assert "\n" not in str(err.value)
    with pytest.raises(InputFormatError, match=r"16\^3 voxels over 1.8 m, the pipeline config has 30\^3 voxels over 2 m"):
        PosePipeline.load(path, grid=VoxelGrid())
    with pytest.raises(InputFormatError, match=r"^.*g12.*this data has 12\^3 voxels over 2 m"):
        run_stage(_stage(convnet, "lstm_vision", takes[12]), resume=False, device="cpu")


def test_fine_tuning_or_resuming_on_another_grid_is_refused(takes, convnet, tmp_path):
    path = checkpoint_path(convnet / "pvh_net")
    task = build_task(_stage(tmp_path, "pvh_net", takes[12]))
    with pytest.raises(InputFormatError, match=r"16\^3 voxels over 1.8 m, the fine-tuning takes has 12\^3 voxels"):
        load_pretrained(task, load_checkpoint(path), str(path))
    # the same config on a data folder regenerated on another grid: not resumed (the weights would not fit)
    data = tmp_path / "data"
    data.mkdir()
    (data / "take.h5").symlink_to(_take(takes[16]))
    run_stage(_stage(tmp_path, "pvh_net", data), resume=False, device="cpu")
    (data / "take.h5").unlink()
    (data / "take.h5").symlink_to(_take(takes[12]))
    with pytest.raises(StaleCheckpointError, match=r"PVH grid: 16\^3 voxels over 1.8 m then, 12\^3 voxels over 2 m now"):
        run_stage(_stage(tmp_path, "pvh_net", data), resume=True, device="cpu")


def test_takes_of_mixed_grids_are_refused_naming_both_files(takes, tmp_path):
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for voxels in (16, 12):
        (mixed / _take(takes[voxels]).name).symlink_to(_take(takes[voxels]))
    with pytest.raises(InputFormatError, match="takes of mixed PVH grids") as err:
        run_stage(_stage(tmp_path, "pvh_net", mixed), resume=False, device="cpu")
    assert "g12_000000.h5" in str(err.value) and "g16_000000.h5" in str(err.value)


def test_the_sweep_voxels_axis_sets_the_key(tmp_path):
    voxels = axis("voxels")
    table = voxels.data(_generate_config(tmp_path, "s"), voxels.check(16, "spec"), tmp_path)
    assert config_from_dict(table, "cell.toml").output.pvh_resolution == 16
    with pytest.raises(ConfigError, match=r"\[8, 128\]"):
        voxels.check(4, "spec")

