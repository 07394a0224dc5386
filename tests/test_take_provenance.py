"""A take knows what made it: its resolved input tables and digest, resume by digest (a
changed user preset remakes the take and says what changed), ``inspect`` of the tables, and
the stored performer that the solve, Tri-CPM and the export read instead of the simulator."""

from __future__ import annotations

import argparse
import dataclasses
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from synthcap.baselines.tri_cpm import TriCpmConfig, tri_cpm_predictions
from synthcap.data.hdf5_take import open_take, read_take, take_inputs_of, write_take
from synthcap.data.inspect_take import schema_lines
from synthcap.data.provenance import NOT_RECORDED, inputs_digest
from synthcap.errors import InputFormatError
from synthcap.motion.rest_frames import rest_frames
from synthcap.solve.take_solve import TakeSolveConfig, performer, solve_take, take_motion
from synthcap.synth.generate import generate
from synthcap.cli.generate import add_generate_parser
from synthcap.synth.generate_config import config_from_dict
from synthcap.synth.synthesis import SYNTHESIS_VERSION, TakeSpec, TakeSynthesizer, input_record, load_take_motion

REPO = Path(__file__).resolve().parents[1]
ASSETS = REPO / "sim_assets"
BVH = REPO.parent / "shared" / "mocap" / "cmu_02_03.bvh"

# (asset copy, line in the shipped file, its edit, the table and key the summary must name)
EDITS = {
    "imu": ("imu/xsens.toml", "rate_random_walk = 1.0e-5      # assumed", "rate_random_walk = 5.0e-4",
            "imu: accelerometer.rate_random_walk"),
    "rig": ("rigs/human36m.toml", "fx = 1147.247", "fx = 1247.247", "rig: cameras"),
    "body": ("bodies/male.toml", "pelvis_width = 0.165", "pelvis_width = 0.185", "body: pelvis_width"),
    "plate": ("plates/studio.toml", "headlight_ambient = 0.25", "headlight_ambient = 0.35", "plate: headlight_ambient"),
    "detector": ("detectors/openpose_like.toml", "jitter = 0.5 ", "jitter = 0.9 ", "detector: jitter"),
    "faults": ("vision/studio.toml", "blobs = 1.0 ", "blobs = 3.0 ", "faults: holes.blobs"),
}


@pytest.fixture
def assets(tmp_path: Path) -> dict[str, Path]:
    """User copies of shipped assets (the job config names these paths, not the shipped files)."""
    out = {}
    for kind, (rel, *_rest) in EDITS.items():
        out[kind] = tmp_path / "assets" / kind / Path(rel).name
        out[kind].parent.mkdir(parents=True)
        shutil.copy(ASSETS / rel, out[kind])
    return out


def _table(tmp_path: Path, assets: dict[str, Path]) -> dict:
    return {"seed": 4,
            "output": {"dir": str(tmp_path / "out"), "width": 40, "height": 40},
            "takes": {"per_motion": 1, "frames": [0, 6]},
            "motions": [{"source": "procedural:walk?seconds=3&seed=1"}],
            "body": {"shapes": [str(assets["body"])], "girth_sd": 0.0},
            "cameras": {"rigs": [str(assets["rig"])], "plates": [str(assets["plate"])]},
            "imu": {"presets": [str(assets["imu"])]},
            "vision": {"faults": [str(assets["faults"])], "detector": str(assets["detector"]), "occluders": [0, 0]}}


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, 1))


def _run(tmp_path: Path, assets: dict[str, Path]):
    return generate(config_from_dict(_table(tmp_path, assets), "test"), in_process=True, progress=False)


def test_a_changed_user_asset_remakes_the_take_and_the_summary_names_it(tmp_path, assets):
    first = _run(tmp_path, assets)
    assert len(first.written) == 1
    path = tmp_path / "out" / f"{first.written[0]}.h5"
    again = _run(tmp_path, assets)
    assert again.skipped == first.written and not again.written and not again.remade
    with open_take(path) as take:
        acc_before = np.asarray(take.imu_acceleration).copy()
    for kind, (_, old, new, named) in EDITS.items():
        _edit(assets[kind], old, new)
        digest_before = take_inputs_of(path)["inputs_digest"]
        summary = _run(tmp_path, assets)
        assert summary.written == first.written, kind
        assert summary.remade == [(first.written[0], (named,))], (kind, summary.remade)
        assert any(line.startswith("remade") and named in line for line in summary.lines()), summary.lines()
        assert take_inputs_of(path)["inputs_digest"] != digest_before
        assert _run(tmp_path, assets).skipped == first.written  # now current again
    record = take_inputs_of(path)
    assert record["inputs"]["imu"]["accelerometer"]["rate_random_walk"] == 5.0e-4
    assert record["inputs"]["body"]["pelvis_width"] == 0.185
    assert record["inputs"]["detector"]["jitter"] == 0.9
    with open_take(path) as take:  # the remade take was made with the changed preset
        assert not np.array_equal(np.asarray(take.imu_acceleration), acc_before)


def test_generate_command_says_why_a_take_is_remade(tmp_path, assets, capsys):
    _run(tmp_path, assets)
    _edit(assets["imu"], *EDITS["imu"][1:3])
    config = tmp_path / "job.toml"
    table = _table(tmp_path, assets)
    config.write_text(_toml(table))
    parser = argparse.ArgumentParser()
    add_generate_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["generate", str(config), "--workers", "1", "--no-progress"])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "1 written, 0 already complete" in out
    assert "remade      synth_000000: inputs changed: imu: accelerometer.rate_random_walk" in out


def _toml(table: dict) -> str:
    import json

    lines = [f"seed = {table['seed']}"]
    for section in ("output", "takes", "body", "cameras", "imu", "vision"):
        lines.append(f"[{section}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in table[section].items()]
    for m in table["motions"]:
        lines += ["[[motions]]"] + [f"{k} = {json.dumps(v)}" for k, v in m.items()]
    return "\n".join(lines) + "\n"


def _strip_provenance(path: Path) -> None:
    """Make ``path`` what an older synthcap wrote: no input tables, digest or performer (the only
    differences between a take of SYNTHESIS_VERSION 2 and 3, checked against main's writer)."""
    with h5py.File(path, "r+") as f:
        for key in ("inputs", "inputs_digest"):
            del f.attrs[key]
        del f["performer"]


def test_a_take_of_an_older_synthcap_is_remade_and_inspect_says_not_recorded(tmp_path, assets):
    name = _run(tmp_path, assets).written[0]
    path = tmp_path / "out" / f"{name}.h5"
    _strip_provenance(path)
    assert f"  @inputs             {NOT_RECORDED}" in schema_lines(path)
    with pytest.raises(InputFormatError, match="older synthcap"):
        performer(read_take(path))
    with pytest.raises(InputFormatError, match="older synthcap"):
        tri_cpm_predictions(read_take(path), TriCpmConfig())
    summary = _run(tmp_path, assets)
    assert summary.remade == [(name, (NOT_RECORDED,))]
    assert take_inputs_of(path) is not None


def test_inspect_shows_the_tables_and_a_digest_that_matches_them(tmp_path, assets):
    name = _run(tmp_path, assets).written[0]
    path = tmp_path / "out" / f"{name}.h5"
    lines = schema_lines(path)
    record = take_inputs_of(path)
    assert f"  @inputs_digest      sha256 {record['inputs_digest']} (matches its tables)" in lines
    assert "  @inputs             imu.accelerometer.rate_random_walk = 1e-05" in lines
    assert "  @inputs             body.pelvis_width = 0.165" in lines
    assert any(line.startswith("  @inputs             rig.cameras = [{") for line in lines)
    assert record["synthesis_version"] == SYNTHESIS_VERSION
    assert inputs_digest(record["inputs"], record["spec"], SYNTHESIS_VERSION) == record["inputs_digest"]
    with h5py.File(path, "r+") as f:  # a table edited in the file no longer matches its digest
        f.attrs["inputs"] = f.attrs["inputs"].replace('"pelvis_width":0.165', '"pelvis_width":0.2')
    assert any("does NOT match its tables" in line for line in schema_lines(path))


SPECS = [
    TakeSpec("walk", "procedural:walk?seconds=3&seed=2", 5, width=48, height_px=40, rig="human36m", frames=(0, 20),
             proportion_sd=0.03, height=1.7, imu_preset="realistic"),
    pytest.param(TakeSpec("cmu", str(BVH), 9, width=48, height_px=40, rig="random", frames=(5, 25), detector="noisy",
                          semantic_sigma=2.0),
                 marks=pytest.mark.skipif(not BVH.is_file(), reason="needs ../shared/mocap")),
]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.name)
def test_the_stored_performer_is_the_simulators_motion_bit_for_bit(tmp_path, spec):
    with TakeSynthesizer(spec) as synth:
        path = write_take(tmp_path / "t.h5", synth)
    expected = load_take_motion(spec)
    take = read_take(path)
    got = take_motion(take)
    for a, b in ((got.root_positions, expected.root_positions), (got.rotations, expected.rotations),
                 (got.skeleton.offsets, expected.skeleton.offsets), (got.skeleton.parents, expected.skeleton.parents),
                 (got.skeleton.is_end_site, expected.skeleton.is_end_site)):
        assert a.dtype == b.dtype and np.array_equal(a, b)
    assert got.skeleton.names == expected.skeleton.names and got.fps == expected.fps == 60.0
    from_info, from_spec = performer(take.info), rest_frames(expected.skeleton, expected)
    assert np.array_equal(from_info.rest.frames, from_spec.frames)
    assert np.array_equal(from_info.skeleton.offsets, expected.skeleton.offsets)
    # the solve on the file equals the solve on a take that carries the simulator's motion itself
    direct = dataclasses.replace(take, info=dataclasses.replace(take.info, performer=expected))
    config = TakeSolveConfig(method="orientation")
    assert np.array_equal(solve_take(take, config), solve_take(direct, config))
    assert take.info.attrs["inputs_digest"] == input_record(spec)["inputs_digest"]


def test_tri_cpm_uses_the_recorded_detector_not_the_preset_file(tmp_path, assets):
    spec = TakeSpec("d", "procedural:walk?seconds=3&seed=2", 3, width=64, height_px=48, rig="human36m",
                    frames=(0, 10), detector=str(assets["detector"]), semantic_sigma=3.0)
    with TakeSynthesizer(spec) as synth:
        take = read_take(write_take(tmp_path / "d.h5", synth))
    before = tri_cpm_predictions(take, TriCpmConfig())
    # the same detections as the shipped preset it copies (sigma_scale: belief width only)
    assert np.array_equal(before, tri_cpm_predictions(take, TriCpmConfig(detector="openpose_like")), equal_nan=True)
    _edit(assets["detector"], "jitter = 0.5 ", "jitter = 4.0 ")
    assert np.array_equal(tri_cpm_predictions(take, TriCpmConfig()), before, equal_nan=True)
    changed = tri_cpm_predictions(take, TriCpmConfig(detector=str(assets["detector"])))
    assert not np.array_equal(changed, before, equal_nan=True)
