"""Regression tests of the crashes, hangs and accepted garbage that issue 17 lists (each case
as the issue found it; the env cases are in test_env_validation.py, the skipped-take record
and the index of a killed run in test_generate.py)."""

from __future__ import annotations

import importlib.util
import os
import shutil
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import h5py  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from fuzz.seeds import ASF, _amc, write_seeds  # noqa: E402

from synthcap.cameras.calibration_file import read_calibration  # noqa: E402
from synthcap.cli import main  # noqa: E402
from synthcap.synth.generate_config import config_from_dict, load_config  # noqa: E402
from synthcap.data.hdf5_take import TakeFileError, open_take, read_take  # noqa: E402
from synthcap.errors import CalibrationFormatError, ConfigError, MotionFormatError, SensorFormatError  # noqa: E402
from synthcap.imu.formats import read_calibration_file, read_sensors  # noqa: E402
from synthcap.motion.asf_amc import load_asf_amc  # noqa: E402
from synthcap.motion.bvh import load_bvh  # noqa: E402
from synthcap.motion.dm_cmu import list_clips, load_dm_cmu  # noqa: E402
from synthcap.motion.sources import load_motion  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
TRAJECTORIES = Path(importlib.util.find_spec("dm_control").submodule_search_locations[0]) / "locomotion" / "mocap" / \
    "test_trajectories.h5"


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return write_seeds(tmp_path_factory.mktemp("seeds"))


def _copy(src: Path, dst: Path, old: bytes = b"", new: bytes = b"", count: int = 1) -> Path:
    data = src.read_bytes()
    if old:
        assert old in data
        data = data.replace(old, new, count)
    dst.write_bytes(data)
    return dst


def _line_of(path: Path, needle: bytes) -> int:
    return path.read_bytes().split(needle)[0].count(b"\n") + 1


# ---------------------------------------------------------------------- the 8 distinct crashes
def test_non_utf8_byte_in_calib_imu_file(seeds, tmp_path):  # UnicodeDecodeError at imu/formats.py:164
    path = _copy(seeds["imu_calibration"][1], tmp_path / "s1_x_calib_imu_bone.txt", b"\n", b"\xe9\n")
    with pytest.raises(CalibrationFormatError, match=r"calib_imu_bone.txt:1: byte 0xe9 at column 3 is not UTF-8"):
        read_calibration_file(path)


def test_superscript_digit_in_sensors_header(seeds, tmp_path):  # int() at imu/formats.py:92
    path = _copy(seeds["sensors"][0], tmp_path / "s.sensors", b"13\t6", "13\t6\u00b2".encode())
    with pytest.raises(SensorFormatError, match=r"s.sensors:1: header must be 'n_sensors<TAB>n_frames'"):
        read_sensors(path)


@pytest.mark.parametrize("old, new, words", [
    (b"Frames: 12", b"Frames: 1\xb22", "expected a positive whole number of frames"),  # bvh.py:565, latin-1 0xB2
    (b"Frames: 12", "Frames: 1\u00b22".encode(), "expected a positive whole number of frames"),
    (b"CHANNELS 3", b"CHANNELS \xb3", "expected 'CHANNELS n name1 .. namen'"),  # bvh.py:483
    (b"CHANNELS 3", "CHANNELS \u0663".encode(), "expected 'CHANNELS n name1 .. namen'"),  # an Arabic-Indic 3
])  # fmt: skip
def test_unicode_digits_in_bvh_counts(seeds, tmp_path, old, new, words):
    path = _copy(seeds["bvh"][0], tmp_path / "x.bvh", old, new)
    with pytest.raises(MotionFormatError) as err:
        load_bvh(path)
    assert f"x.bvh:{_line_of(path, new)}: {words}" in str(err.value)


def test_superscript_frame_number_in_amc(tmp_path):  # asf_amc.py:500
    asf = tmp_path / "fuzz.asf"
    asf.write_text(ASF)
    amc = tmp_path / "fuzz.amc"
    amc.write_text(_amc().replace("\n3\n", "\n3\u00b2\n"))
    with pytest.raises(MotionFormatError, match=r"fuzz.amc:\d+: frame number '3²' is not a whole number in ASCII"):
        load_asf_amc(asf, amc)


def test_dangling_link_in_dm_control_file(tmp_path):  # KeyError at dm_cmu.py:165
    path = Path(shutil.copyfile(TRAJECTORIES, tmp_path / "t.h5"))
    with h5py.File(path, "r+") as f:
        f["broken"] = h5py.SoftLink("/nowhere")
        f["cmuv2019_001/walkers/walker_0/position_link"] = h5py.SoftLink("/nowhere")
    assert list_clips(path) == ["cmuv2019_001", "cmuv2019_002"]
    with h5py.File(path, "r+") as f:
        del f["cmuv2019_001/walkers/walker_0/position"]
        f["cmuv2019_001/walkers/walker_0/position"] = h5py.SoftLink("/nowhere")
    with pytest.raises(MotionFormatError, match=r"t.h5: (dataset .*/position is missing|damaged or malformed)"):
        load_dm_cmu(path, "cmuv2019_001")


def test_corrupted_chunk_in_dm_control_file(tmp_path):  # OSError at dm_cmu.py:175
    path = Path(shutil.copyfile(TRAJECTORIES, tmp_path / "t.h5"))
    with h5py.File(path, "r+") as f:
        g = f["cmuv2019_001/walkers/walker_0"]
        data = g["body_quaternions"][()]
        del g["body_quaternions"]
        g.create_dataset("body_quaternions", data=data, compression="gzip", chunks=data.shape)
        offset = g["body_quaternions"].id.get_chunk_info(0).byte_offset
    raw = bytearray(path.read_bytes())
    raw[offset + 10:offset + 60] = b"\x00" * 50
    path.write_bytes(bytes(raw))
    with pytest.raises(MotionFormatError, match=r"t.h5: damaged or malformed trajectory file \(OSError"):
        load_dm_cmu(path, "cmuv2019_001")


@pytest.mark.parametrize("data, words", [
    ({"motions": [{"source": "procedural:walk", "weight": float("inf")}]}, "'motions[0].weight' must be a finite number"),
    ({"motions": [{"source": "procedural:walk", "weight": float("nan")}]}, "'motions[0].weight' must be a finite number"),
    ({"seed": -1}, "key 'seed' must lie in [0, 4294967295], got -1"),  # generate_config.py:344
    ({"output": {1: 2}}, "[output] has the non-string key 1"),  # :184
    ({1: 2}, "[top level] has the non-string key 1"),  # :235
])  # fmt: skip
def test_generator_config_crashes(data, words):  # generate_config.py:358 (weight inf / nan)
    with pytest.raises(ConfigError) as err:
        config_from_dict(data, "gen.yaml")
    assert words in str(err.value)


def test_yaml_config_with_a_number_as_a_key(tmp_path):
    path = tmp_path / "gen.yaml"
    path.write_text("output: {1: 2}\n")
    with pytest.raises(ConfigError, match=r"gen.yaml: \[output\] has the non-string key 1"):
        load_config(path)


# ---------------------------------------------------------------------- hangs
def test_an_unbounded_plan_is_refused_at_once():
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=r"'takes.per_motion' must lie in \[1, 10000\], got 999999999"):
        config_from_dict({"takes": {"per_motion": 999999999}})
    with pytest.raises(ConfigError, match=r"the plan has 500000 takes.*at most 100000"):
        config_from_dict({"takes": {"per_motion": 10000}, "motions": [{"source": "procedural:walk", "weight": 50}]})
    assert time.perf_counter() - start < 1.0


@pytest.mark.parametrize("source, words", [
    ("procedural:walk?seconds=1e9", "key 'seconds' must be a number in [0.01667, 600]"),
    ("procedural:rom?seconds=1e7", "key 'seconds'"),
    ("procedural:walk?seed=-1", "key 'seed' must be a whole number in [0, 4294967295], got '-1'"),
    ("procedural:walk?seconds=3&speed=fast", "unknown key 'speed'; allowed keys: seconds, seed"),  # sources.py:116
])  # fmt: skip
def test_procedural_sources_are_checked_before_any_motion_is_made(source, words):
    start = time.perf_counter()
    with pytest.raises(ConfigError) as err:
        load_motion(source)
    assert words in str(err.value) and time.perf_counter() - start < 1.0
    with pytest.raises(ConfigError, match=r"key 'motions\[0\].source'"):  # generate refuses it before any take
        config_from_dict({"motions": [{"source": source}]}, "gen.toml")


def test_resampling_to_an_absurd_frame_count_is_refused():
    with pytest.raises(ConfigError, match=r"fps"):
        load_motion("procedural:tpose?seconds=1", fps=1e9)
    with pytest.raises(ConfigError, match=r"at most 1000000 frames"):
        load_motion("procedural:tpose?seconds=600", fps=10000)


# ---------------------------------------------------------------------- accepted garbage
@pytest.mark.parametrize("quaternion, words", [
    ("nan 0 0 1", "norm nan"), ("inf 0 0 0", "norm nan"), ("0 0 0 0", "norm 0;"), ("0.5 0 0 0.5", "norm 0.707107"),
    ("2 0 0 0", "norm 2;"),
])  # fmt: skip
def test_calib_imu_quaternions_must_be_unit(seeds, tmp_path, quaternion, words):
    lines = seeds["imu_calibration"][0].read_text().splitlines()
    name = lines[5].split()[0]
    lines[5] = f"{name} {quaternion}"
    path = tmp_path / "s1_x_calib_imu_ref.txt"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(CalibrationFormatError) as err:
        read_calibration_file(path)
    assert f"calib_imu_ref.txt:6: sensor {name!r}: quaternion" in str(err.value) and words in str(err.value)


def test_calib_imu_quaternions_rounded_to_three_decimals_are_taken_and_normalised(seeds, tmp_path):
    lines = seeds["imu_calibration"][0].read_text().splitlines()
    lines[1:] = [ln.split()[0] + " " + " ".join(f"{float(v):.3f}" for v in ln.split()[1:]) for ln in lines[1:]]
    path = tmp_path / "s1_x_calib_imu_ref.txt"
    path.write_text("\n".join(lines) + "\n")
    np.testing.assert_allclose(np.linalg.norm(read_calibration_file(path), axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("line, value, words", [
    (3, "1e308 1e308 960 540", "focal lengths fx=1e+308"),
    (3, "1e-3 1291 960 540", "focal lengths fx=0.001"),
    (4, "1e6", "k1 = 1000000.0"),
    (8, "0 0 1e308", "translation"),
    (2, "0 99999 0 1919", "image of 1920x100000 pixels"),
])  # fmt: skip
def test_camera_calibration_values_outside_physical_ranges(seeds, tmp_path, line, value, words):
    lines = seeds["camera_calibration"][0].read_text().splitlines()
    lines[line - 1] = value
    path = tmp_path / "calibration.cal"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(CalibrationFormatError) as err:
        read_calibration(path)
    assert f"calibration.cal:{line}: camera index 0: " in str(err.value) and words in str(err.value)


@pytest.mark.parametrize("data, words", [
    ({"vision": {"semantic_sigma": float("inf")}}, "'vision.semantic_sigma' must be a finite number"),
    ({"vision": {"occluders": [0, 10**12]}}, "'vision.occluders' must be a count in [0, 20]"),
    ({"output": {"width": 10**6}}, "'output.width' must lie in [16, 4096], got 1000000"),
])  # fmt: skip
def test_generator_config_garbage_is_refused(data, words):
    with pytest.raises(ConfigError) as err:
        config_from_dict(data, "gen.toml")
    assert words in str(err.value)


# ---------------------------------------------------------------------- damaged take files
def _damage(src: Path, dst: Path, change) -> Path:
    shutil.copyfile(src, dst)
    with h5py.File(dst, "r+") as f:
        change(f)
    return dst


@pytest.mark.parametrize("change, words", [
    (lambda f: f.attrs.__setitem__("cameras", "[{not json"), "JSONDecodeError"),
    (lambda f: f.attrs.__setitem__("schema_version", "1"), "schema_version must be an integer"),
    (lambda f: f.attrs.__delitem__("fps"), "KeyError"),
    (lambda f: f.__delitem__("imu/gyro"), "dataset imu/gyro is missing"),
    (lambda f: (f.__delitem__("joints"), f.create_dataset("joints", data=np.zeros((3, 5)))), "dataset joints has shape"),
    (lambda f: (f.__delitem__("mattes"), f.create_dataset("mattes", data=np.zeros((3, 2, 12, 16)))), "dataset mattes has"),
    (lambda f: f.attrs.__setitem__("num_views", 9), "num_views=9"),
])  # fmt: skip
def test_damaged_take_files_raise_take_file_errors(seeds, tmp_path, change, words):
    path = _damage(seeds["take"][0], tmp_path / "t.h5", change)
    for read in (read_take, open_take):
        with pytest.raises(TakeFileError) as err:
            read(path)
        assert str(err.value).startswith(f"{path}: ") and words in str(err.value)


def test_a_damaged_chunk_of_a_lazily_read_take_is_a_take_file_error(seeds, tmp_path):
    path = tmp_path / "t.h5"
    shutil.copyfile(seeds["take"][0], path)
    with h5py.File(path, "r") as f:
        offset = f["mattes"].id.get_chunk_info(1).byte_offset
    raw = bytearray(path.read_bytes())
    raw[offset:offset + 40] = b"\xff" * 40
    path.write_bytes(bytes(raw))
    with open_take(path) as take:
        take.mattes[2]  # other chunks still read
        with pytest.raises(TakeFileError, match=r"t.h5: damaged or malformed dataset /mattes \(OSError"):
            take.mattes[0]


def _zero_free_space_of_global_heap(path: Path) -> None:
    """Set the free-space object of the file's first global heap collection to size 0."""
    import struct

    raw = bytearray(path.read_bytes())
    start = raw.index(b"GCOL\x01\x00\x00\x00")
    p, end = start + 16, start + struct.unpack_from("<Q", raw, start + 8)[0]
    while struct.unpack_from("<H", raw, p)[0] != 0:
        p += 16 + -(-struct.unpack_from("<Q", raw, p + 8)[0] // 8) * 8
    assert p < end
    struct.pack_into("<Q", raw, p + 8, 0)
    path.write_bytes(bytes(raw))


def test_a_global_heap_libhdf5_would_loop_on_is_refused_before_any_read(seeds, tmp_path):
    """The atheris run's timeout: libhdf5 spins forever on a size-0 free-space object of a
    global heap collection (the vlen string attributes); the readers refuse it in time."""
    import subprocess
    import sys

    broad = sorted((REPO.parent / "shared" / "broad").glob("*.hdf5"))
    if not broad:
        pytest.skip("../shared/broad not here")
    take, trial = tmp_path / "t.h5", tmp_path / broad[0].name
    shutil.copyfile(seeds["take"][0], take)
    shutil.copyfile(broad[0], trial)
    for path in (take, trial):
        _zero_free_space_of_global_heap(path)
    code = f"""
from synthcap.data.hdf5_take import TakeFileError, is_complete, read_take
from synthcap.errors import MotionFormatError
from synthcap.errors import InputFormatError
from synthcap.imu.broad import load_trial
assert not is_complete({str(take)!r})
for read, path, error in ((read_take, {str(take)!r}, TakeFileError), (load_trial, {str(trial)!r}, InputFormatError)):
    try:
        read(path)
    except error as exc:
        print(exc)
    else:
        raise SystemExit("accepted")
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 2 and all("damaged HDF5 global heap at byte" in line for line in lines), lines


# ---------------------------------------------------------------------- the command line
@pytest.mark.parametrize("argv, words", [
    (["replay", "procedural:walk?seconds=3&speed=fast"], "unknown key 'speed'"),
    (["replay", "procedural:tpose?seconds=1", "--units", "cm"], "importer options ['units'] do not apply"),
    (["demo", "--seconds", "1e9"], "--seconds must lie in"),
    (["imu", "procedural:tpose?seconds=1", "--tpose-seconds", "1e9"], "--tpose-seconds must lie in"),
])  # fmt: skip
def test_the_cli_prints_one_line_and_exits_2(tmp_path, capsys, argv, words):
    out = ["--out", str(tmp_path / "o")] if argv[0] in ("demo", "imu") else []
    assert main([*argv, *out]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"synthcap {argv[0]}: error: ") and words in lines[0], lines
