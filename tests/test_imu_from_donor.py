"""``synthcap generate --imu-from DONOR_DIR``: a take that differs from an existing one only in its
IMU settings, made from it (renders, mattes, detections, PVH copied; IMUs simulated anew), equals
the full generate of the same config in every dataset and attribute; a donor that differs in
anything else, or is damaged, is not used (the take is made in full, the summary says why)."""

from __future__ import annotations

import copy
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from synthcap.cli import main as synthcap_main
from synthcap.data.hdf5_take import TakeFileError, write_take_copy
from synthcap.synth.generate import generate, take_is_current
from synthcap.synth.generate_config import config_from_dict, plan_takes

# Two takes of 12 frames, 4 views at 48x40, every per-frame array the writer has (mattes with
# studio faults, semantic channels, RGB, labels, a 16^3 PVH) and the xsens IMUs.
BASE = {"seed": 5, "output": {"prefix": "t", "width": 48, "height": 40, "store_rgb": True, "store_labels": True,
                              "store_pvh": True, "pvh_resolution": 16},
        "takes": {"per_motion": 2, "frames": [0, 12]}, "motions": [{"source": "procedural:walk?seconds=3&seed=4"}],
        "body": {"shapes": ["male", "female"]}, "cameras": {"rigs": ["human36m"]},
        "vision": {"faults": ["studio"]}, "imu": {"presets": ["xsens"]}}


def _config(**sections):
    table = copy.deepcopy(BASE)
    for key, value in sections.items():
        table[key] = value if not isinstance(value, dict) else {**table.get(key, {}), **value}
    return config_from_dict(table, "test config")


def _generate(config, out: Path, **kwargs):
    return generate(config, out, progress=False, in_process=True, **kwargs)


@pytest.fixture(scope="module")
def donor(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("donor")
    summary = _generate(_config(), out)
    assert len(summary.written) == 2
    return out


HARSH = {"imu": {"presets": ["harsh"]}}  # another preset: drift, dipoles, dropouts, another skeleton estimate


@pytest.fixture(scope="module")
def full(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("full")
    _generate(_config(**HARSH), out)
    return out


def test_a_take_from_its_donor_equals_the_full_generate(donor, full, tmp_path, take_contents):
    """Compared: every group's attributes and every dataset's shape, dtype, chunks, filters,
    attributes and decoded bytes (``hdf5_take.file_contents``). Allowed to differ, and not
    compared: the file's byte layout (where HDF5 puts each object and chunk: the copy writes the
    chunks dataset by dataset, the synthesizer frame by frame). There are no creation timestamps
    to differ (h5py writes none: ``track_times`` is off by default)."""
    config = _config(**HARSH)
    summary = _generate(config, tmp_path, imu_from=donor)
    assert sorted(summary.reused) == sorted(summary.written) == ["t_000000", "t_000001"] and not summary.no_donor
    assert any("2 of 2 takes written from their donor" in line for line in summary.lines())
    for spec in plan_takes(config):
        mine, theirs = tmp_path / f"{spec.name}.h5", full / f"{spec.name}.h5"
        assert take_is_current(mine, spec)  # a rerun of synthcap generate keeps it
        got, want = take_contents(mine), take_contents(theirs)
        assert sorted(got) == sorted(want)
        for name in want:  # every dataset (shape, dtype, layout, attributes, bytes) and every attribute
            assert got[name] == want[name], name
        # the IMUs were simulated anew (the harsh preset's, not the donor's xsens ones)
        original = take_contents(donor / f"{spec.name}.h5")
        assert original["imu/gyro"] != got["imu/gyro"] and original["mattes"] == got["mattes"]
        assert original["/"][1]["inputs_digest"] != got["/"][1]["inputs_digest"]


def test_the_cli_reuses_and_says_so(donor, tmp_path, capsys):
    config = tmp_path / "harsh.toml"
    from synthcap.sweep.toml_write import write_toml

    write_toml(config, {**copy.deepcopy(BASE), **HARSH}, "test")
    assert synthcap_main(["generate", str(config), "--out", str(tmp_path / "out"), "--imu-from", str(donor),
                          "--no-progress", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert f"reused      2 of 2 takes written from their donor in {donor}" in out and "0 made in full" in out
    assert synthcap_main(["generate", str(config), "--out", str(tmp_path / "x"), "--imu-from",
                          str(tmp_path / "nowhere")]) == 2


@pytest.mark.parametrize("change, why", [
    ({"body": {"shapes": ["female", "male"]}}, "spec: body"),  # the body shapes drawn the other way round
    ({"seed": 6}, "spec: "),  # another seed: another take (seed, and what it draws)
    ({"vision": {"faults": ["clean"]}}, "faults"),
])  # fmt: skip
def test_a_donor_that_differs_in_more_than_the_imus_is_not_used(donor, tmp_path, change, why):
    config = _config(**change, **HARSH)
    summary = _generate(config, tmp_path, imu_from=donor)
    assert not summary.reused and sorted(summary.written) == ["t_000000", "t_000001"]
    assert [name for name, _ in summary.no_donor] == ["t_000000", "t_000001"]
    for name, reason in summary.no_donor:
        assert str(donor / f"{name}.h5") in reason and "differs in more than its IMU settings" in reason and why in reason
    lines = summary.lines()
    assert any(line.startswith("no donor    t_000000: ") and why in line for line in lines)
    assert any("0 of 2 takes written from their donor" in line and "2 made in full" in line for line in lines)
    for spec in plan_takes(config):
        assert take_is_current(tmp_path / f"{spec.name}.h5", spec)


def test_a_truncated_donor_is_skipped_with_its_name(donor, full, tmp_path, take_contents):
    """A donor only spares work (the take made in full is the same file), so a damaged one is
    skipped with a message naming it, not an error that stops the run."""
    damaged = tmp_path / "donor"
    shutil.copytree(donor, damaged)
    path = damaged / "t_000001.h5"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    summary = _generate(_config(**HARSH), tmp_path / "out", imu_from=damaged)
    assert summary.reused == ["t_000000"] and summary.written == ["t_000000", "t_000001"]
    ((name, reason),) = summary.no_donor
    assert name == "t_000001" and str(path) in reason
    assert take_contents(tmp_path / "out" / "t_000001.h5") == take_contents(full / "t_000001.h5")


def test_a_damaged_chunk_is_found_while_copying(donor, full, tmp_path, take_contents):
    """A donor whose attributes read but whose image data is damaged (bytes of a matte chunk
    changed) is refused by the copy, which inflates every chunk it copies: the take is made in full."""
    damaged = tmp_path / "donor"
    shutil.copytree(donor, damaged)
    path = damaged / "t_000000.h5"
    with h5py.File(path, "r") as f:
        chunk = f["mattes"].id.get_chunk_info(5)
    data = bytearray(path.read_bytes())
    start = chunk.byte_offset + chunk.size // 2
    data[start:start + 8] = bytes(255 - b for b in data[start:start + 8])
    path.write_bytes(bytes(data))
    with pytest.raises(TakeFileError, match=r"t_000000\.h5.*dataset /mattes"):
        write_take_copy(path, tmp_path / "copy.h5", _info_of(full / "t_000000.h5"), _imu_of(full / "t_000000.h5"))
    assert not list(tmp_path.glob("copy.h5*"))  # nothing left behind
    summary = _generate(_config(**HARSH), tmp_path / "out", imu_from=damaged)
    assert summary.reused == ["t_000001"]
    ((name, reason),) = summary.no_donor
    assert name == "t_000000" and str(path) in reason and "dataset /mattes" in reason
    assert take_contents(tmp_path / "out" / "t_000000.h5") == take_contents(full / "t_000000.h5")


def _info_of(path: Path):
    from synthcap.data.hdf5_take import take_info_of

    return take_info_of(path)


def _imu_of(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        return {k: f[f"imu/{k}"][()] for k in ("orientation", "acceleration", "gyro", "magnetometer", "valid")}
