"""``synthcap finetune``: a stage pretrained on synthetic takes, trained again on a TotalCapture
train split that the project exported from other synthetic takes and read back through the
real-data importer; from the pretrained weights, from scratch, and on a fraction of it."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
import torch

from synthcap.datasets.totalcapture.export import export_totalcapture
from synthcap.data.hdf5_take import write_take
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.datasets.totalcapture.protocol import Protocol, import_split, select_fraction
from synthcap.errors import ConfigError, InputFormatError
from synthcap.models.config import stage_config_from_dict
from synthcap.training import checkpoint_path, run_stage
from synthcap.cli.finetune import add_finetune_parser
from synthcap.training.finetune import FinetuneConfig, run_finetune

FRAMES = 8
LOOKBACK = 5


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _take(folder, name, motion, seed, body="male"):
    spec = TakeSpec(name=name, motion=motion, seed=seed, body=body, width=64, height_px=48, frames=(0, FRAMES),
                    imu_preset="xsens", detector="none", store_rgb=True)
    with TakeSynthesizer(spec) as synth:
        return write_take(folder / f"{name}.h5", synth)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Pretraining takes, a raw IMU-LSTM checkpoint trained on them, and the imported S1 train split."""
    base = tmp_path_factory.mktemp("finetune")
    (base / "synthetic").mkdir()
    _take(base / "synthetic", "pre_walk", "procedural:walk?seconds=3&seed=1", 1)
    _take(base / "synthetic", "pre_random", "procedural:random?seconds=3&seed=2", 2)
    (base / "real").mkdir()
    walk = _take(base / "real", "walk", "procedural:walk?seconds=3&seed=7", 7, "female")
    rand = _take(base / "real", "random", "procedural:random?seconds=3&seed=8", 8, "female")
    export_totalcapture([walk, walk, rand, rand], base / "tc", subject="S1")  # walking1, 2, freestyle1, 2
    table = {"stage": "lstm_imu", "size": "small", "out_dir": str(base / "pretrained"), "seed": 3,
             "model": {"temporal": {"hidden": 16, "lookback": LOOKBACK}}, "data": {"train": str(base / "synthetic")},
             "optim": {"batch_size": 4, "steps": 8}, "log": {"progress": False, "checkpoint_every": 0}}
    run_stage(stage_config_from_dict(table), resume=False, device="cpu")
    options = TotalCaptureOptions(pvh=False)
    takes = import_split(base / "tc", base / "cache", Protocol(split="train"), options, log=lambda _: None)
    return base, checkpoint_path(base / "pretrained"), takes


def _cli(argv):
    parser = argparse.ArgumentParser(prog="synthcap")
    add_finetune_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def _weights(path):
    return torch.load(path, weights_only=False)["model"]


def _distance(a, b) -> float:
    return float(sum((a[k].float() - b[k].float()).norm() ** 2 for k in a) ** 0.5)


def test_import_gives_the_train_split(data):
    _, _, takes = data
    assert [p.name for p in takes] == ["s1_walking1.h5", "s1_freestyle1.h5", "s1_freestyle2.h5"]


def test_finetune_from_pretrained_and_from_scratch(data, tmp_path):
    base, pretrained, takes = data
    common = ["--takes", *map(str, takes), "--steps", "3", "--lr", "1e-4", "--device", "cpu"]
    assert _cli(["finetune", str(pretrained), "--out", str(tmp_path / "ft"), *common]) == 0
    assert _cli(["finetune", str(pretrained), "--out", str(tmp_path / "scratch"), "--from-scratch", *common]) == 0
    start = _weights(pretrained)
    tuned, scratch = _weights(checkpoint_path(tmp_path / "ft")), _weights(checkpoint_path(tmp_path / "scratch"))
    # Three small RMSprop steps move the pretrained weights a little; from scratch is elsewhere.
    near, far = _distance(tuned, start), _distance(scratch, start)
    assert 0 < near < 0.2 * far, (near, far)
    state = torch.load(checkpoint_path(tmp_path / "ft"), weights_only=False)
    assert state["step"] == 3 and state["stage"] == "lstm_imu"
    assert state["config"]["data"]["train"] == str(tmp_path / "ft" / "train_takes")
    record = json.loads((tmp_path / "ft" / "finetune.json").read_text())
    assert record["mode"] == "pretrained" and record["stage"] == "lstm_imu"
    assert record["train_takes"] == [str(p.resolve()) for p in takes]
    assert record["items_total"] == record["items_used"] == 3 * (FRAMES - LOOKBACK + 1)
    assert json.loads((tmp_path / "scratch" / "finetune.json").read_text())["mode"] == "from_scratch"
    # the other start, or another share of the frames, into the same folder: not resumed
    with pytest.raises(ConfigError, match=r"finetune.pretrained: [0-9a-f]{16} then, none \(--from-scratch\) now"):
        _cli(["finetune", str(pretrained), "--out", str(tmp_path / "ft"), "--from-scratch", *common])
    with pytest.raises(ConfigError, match=r"finetune.fraction: 1.0 then, 0.5 \(seed 0\) now"):
        _cli(["finetune", str(pretrained), "--out", str(tmp_path / "ft"), "--fraction", "0.5", *common])
    with pytest.raises(ConfigError, match=r"finetune.train_takes: [0-9a-f]{16} then, [0-9a-f]{16} now"):
        _cli(["finetune", str(pretrained), "--out", str(tmp_path / "ft"), *common[:3], *common[4:]])  # one take fewer
    longer = [*common[:common.index("--steps") + 1], "4", *common[common.index("--steps") + 2:]]
    assert _cli(["finetune", str(pretrained), "--out", str(tmp_path / "ft"), *longer]) == 0  # the same run, longer
    assert torch.load(checkpoint_path(tmp_path / "ft"), weights_only=False)["step"] == 4


def test_fraction_is_a_deterministic_subset(data, tmp_path):
    base, pretrained, takes = data
    runs = []
    for name in ("a", "b"):
        config = FinetuneConfig(pretrained=str(pretrained), train=tuple(map(str, takes)), out_dir=str(tmp_path / name),
                                fraction=0.4, fraction_seed=11, steps=2, progress=False)
        metrics = run_finetune(config, device="cpu", resume=False)
        assert np.isfinite(metrics["train/loss"])
        runs.append(_weights(checkpoint_path(tmp_path / name)))
    record = json.loads((tmp_path / "a" / "finetune.json").read_text())
    total = 3 * (FRAMES - LOOKBACK + 1)
    assert record["items_total"] == total and record["items_used"] == len(select_fraction(total, 0.4, 11)) == 5
    assert _distance(runs[0], runs[1]) == 0.0  # the same items in the same order: the same weights


def test_finetune_imports_the_split_from_a_root(data, tmp_path):
    base, pretrained, _ = data
    assert _cli(["finetune", str(pretrained), "--out", str(tmp_path / "o"), "--root", str(base / "tc"),
                 "--cache", str(base / "cache"), "--no-pvh", "--steps", "1", "--device", "cpu"]) == 0
    record = json.loads((tmp_path / "o" / "finetune.json").read_text())
    assert [p.rsplit("/", 1)[1] for p in record["train_takes"]] == ["s1_walking1.h5", "s1_freestyle1.h5", "s1_freestyle2.h5"]


def test_bad_inputs_are_named(data, tmp_path):
    base, pretrained, takes = data
    with pytest.raises(ConfigError, match="fraction"):
        FinetuneConfig(pretrained=str(pretrained), train=("x",), out_dir=str(tmp_path), fraction=0.0)
    with pytest.raises(InputFormatError, match="no such checkpoint"):
        run_finetune(FinetuneConfig(pretrained=str(tmp_path / "none.pt"), train=(str(takes[0]),), out_dir=str(tmp_path)))
    with pytest.raises(ConfigError, match="either --root"):
        _cli(["finetune", str(pretrained), "--out", str(tmp_path / "o")])
    [test_take] = import_split(base / "tc", base / "cache", Protocol(), TotalCaptureOptions(pvh=False), lambda _: None)
    assert test_take.name == "s1_walking2.h5"
    with pytest.raises(ConfigError, match="s1_walking2.*test split"):
        _cli(["finetune", str(pretrained), "--out", str(tmp_path / "t"), "--takes", *map(str, takes), str(test_take)])
    bad = tmp_path / "bad.pt"
    torch.save({"weights": 1}, bad)
    with pytest.raises(InputFormatError, match="not a synthcap stage checkpoint"):
        run_finetune(FinetuneConfig(pretrained=str(bad), train=(str(takes[0]),), out_dir=str(tmp_path)))
