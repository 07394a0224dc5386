"""Regression tests of what the issue-17 fuzz harness found beyond the first pass: damaged or
malformed ``.npz`` files (2D detections, clean plates, predictions, pose priors: BadZipFile
and wrong dtypes were tracebacks, 1e308 pixels were accepted) raise the package's error naming
the file, through one reader (:mod:`synthcap.npz_input`); a block of rows lost from an
AuxFields ``.sensors`` file is reported at the gap, not at the file's end."""

from __future__ import annotations

import os
import random
import zipfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from fuzz.harness import SENSOR_RECORD_LINES, make_input  # noqa: E402
from fuzz.mutate import mutate_rows  # noqa: E402
from fuzz.seeds import write_seeds  # noqa: E402
from fuzz.targets import TARGETS, run_trial  # noqa: E402

from synthcap.cli import main  # noqa: E402
from synthcap.datasets.totalcapture import reader  # noqa: E402
from synthcap.datasets.totalcapture.detections import load_detections  # noqa: E402
from synthcap.errors import InputFormatError, SensorFormatError  # noqa: E402
from synthcap.imu.formats import SensorFile, read_sensors, write_sensors  # noqa: E402
from synthcap.motion.joint_sets import IMU_NAMES  # noqa: E402
from synthcap.npz_input import NpzArrays, read_npz  # noqa: E402
from synthcap.solve.pose_prior import PriorFormatError, load_prior  # noqa: E402


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return write_seeds(tmp_path_factory.mktemp("seeds"))


def _truncated(src: Path, dst: Path, keep: float = 0.5) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: int(len(data) * keep)])
    return dst


def _damaged_member(dst: Path) -> Path:
    """A compressed npz whose array bytes are damaged (the archive's directory intact)."""
    np.savez_compressed(dst, pixels=np.random.default_rng(0).normal(size=(8, 4, 17, 2)))
    data = bytearray(dst.read_bytes())
    with zipfile.ZipFile(dst) as z:
        info = z.getinfo("pixels.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    for k in range(start + 20, start + 60):
        data[k] ^= 0x5A
    dst.write_bytes(bytes(data))
    return dst


# ---------------------------------------------------------------------- 2D detections npz (was 114 crashes)
def test_a_truncated_detections_archive_names_the_file(seeds, tmp_path):  # BadZipFile at detections.py:118
    path = _truncated(seeds["detections"][0], tmp_path / "cut.npz")
    with pytest.raises(InputFormatError, match=r"cut\.npz: not a readable detections npz .*BadZipFile"):
        load_detections(path, [1, 2])


def test_a_damaged_array_in_the_archive_names_the_array(tmp_path):  # BadZipFile / zlib.error on reading a member
    path = _damaged_member(tmp_path / "damaged.npz")
    with pytest.raises(InputFormatError, match=r"damaged\.npz: array 'pixels' of the detections npz is damaged"):
        load_detections(path, [1])


@pytest.mark.parametrize("key, value, words", [
    ("frames", np.arange(4) * 2.5, "frames has shape (4,) and dtype float64, expected 1 dimensions of whole numbers"),
    ("cameras", np.array(["a", "b"] * 4), "cameras has shape (8,) and dtype <U1"),
    ("joints", np.arange(17), "joints has shape (17,) and dtype int64, expected 1 dimensions of strings"),
    ("pixels", np.full((8, 4, 17, 2), 1e308), "pixels must be finite and within +-1e+06 px"),
    ("frames", np.arange(4) - 2, "increasing frame numbers from 0 on"),
])  # fmt: skip
def test_malformed_detection_arrays_are_refused(seeds, tmp_path, key, value, words):
    arrays = read_npz(seeds["detections"][0])
    arrays[key] = value
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(InputFormatError, match=r"bad\.npz: ") as err:
        load_detections(tmp_path / "bad.npz", [1, 2])
    assert words in str(err.value)


# ---------------------------------------------------------------------- clean plates npz (was 93 crashes)
def test_a_truncated_clean_plate_archive_names_the_file(seeds, tmp_path):  # BadZipFile at reader.py:87 / :90
    path = _truncated(seeds["clean_plates"][0], tmp_path / "plates.npz", 0.7)
    with pytest.raises(InputFormatError, match=r"plates\.npz: not a readable clean-plate npz"):
        reader._load_plates(str(path), [1, 2], [(16, 9)] * 2)
    np.savez(tmp_path / "empty.npz", plates=np.zeros((8, 0, 16, 3), np.uint8))
    with pytest.raises(InputFormatError, match=r"empty\.npz: plates must be"):
        reader._load_plates(str(tmp_path / "empty.npz"), [1], [(16, 9)])


# ---------------------------------------------------------------------- predictions and priors through the CLI
@pytest.mark.parametrize("argv", [
    ["evaluate", "TAKES", "--out", "OUT", "--no-tri-cpm", "--predictions", "X=GARBAGE"],
    ["solve-imu", "TAKES", "--out", "OUT", "--prior", "GARBAGE"],
])
def test_garbage_npz_on_the_command_line_is_one_line(seeds, tmp_path, capsys, argv):  # BadZipFile tracebacks
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"PK\x03\x04" + b"\x00" * 100)  # the harness's: a zip header and nothing else
    subs = {"TAKES": str(seeds["take"][0]), "OUT": str(tmp_path / "o"), "GARBAGE": str(garbage)}
    argv = [a.replace("GARBAGE", str(garbage)) if "GARBAGE" in a else subs.get(a, a) for a in argv]
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"synthcap {argv[0]}: error: {garbage}: not a readable"), lines


def test_the_npz_reader_names_the_file_and_the_array(tmp_path):
    np.save(tmp_path / "single.npy", np.zeros(3))
    (tmp_path / "single.npz").write_bytes((tmp_path / "single.npy").read_bytes())
    with pytest.raises(InputFormatError, match=r"single\.npz: not a readable x: a single \.npy array"):
        NpzArrays(tmp_path / "single.npz", "x")
    with pytest.raises(InputFormatError, match=r"nowhere\.npz: no such x"):
        NpzArrays(tmp_path / "nowhere.npz", "x")
    np.savez(tmp_path / "ok.npz", a=np.ones(2))
    with NpzArrays(tmp_path / "ok.npz", "x") as data:
        assert data.files == ["a"] and data.get("b") is None
        with pytest.raises(InputFormatError, match=r"ok\.npz: x lacks the array 'b' \(has a\)"):
            data["b"]
    with pytest.raises(PriorFormatError, match=r"ok\.npz: pose prior lacks the arrays"):
        load_prior(tmp_path / "ok.npz")


# ---------------------------------------------------------------------- rows lost from an AuxFields file
def _aux_file(path: Path, frames: int = 20) -> Path:
    rng = np.random.default_rng(3)
    s = len(IMU_NAMES)
    q = rng.normal(size=(frames, s, 4))
    write_sensors(path, SensorFile(IMU_NAMES, q / np.linalg.norm(q, axis=-1, keepdims=True),
                                   rng.normal(0, 2, (frames, s, 3)), rng.normal(0, 1, (frames, s, 3)),
                                   rng.normal(0, 0.5, (frames, s, 3))))
    return path


def _without_lines(src: Path, dst: Path, start: int, count: int) -> Path:
    """``src`` without ``count`` lines from 1-based line ``start``."""
    lines = src.read_text().splitlines(keepends=True)
    dst.write_text("".join(lines[: start - 1] + lines[start - 1 + count:]))
    return dst


def test_lost_frames_are_reported_at_the_gap(tmp_path):  # was the file's last line
    full = _aux_file(tmp_path / "s1_walking1_Xsens_AuxFields.sensors")
    frame5 = 2 + 4 * SENSOR_RECORD_LINES  # line of the frame number 5
    cut = _without_lines(full, tmp_path / "cut_Xsens_AuxFields.sensors", frame5, 3 * SENSOR_RECORD_LINES)
    with pytest.raises(SensorFormatError, match=rf"cut_Xsens_AuxFields\.sensors:{frame5}: expected frame number 5, "
                                                r"got 8: frames 5 to 7 missing"):
        read_sensors(cut)


@pytest.mark.parametrize("first, count", [(3, 2), (0, 1), (12, 1), (5, 8)])
def test_sensor_lines_lost_inside_a_frame_are_reported_where_they_were(tmp_path, first, count):
    full = _aux_file(tmp_path / "full_Xsens_AuxFields.sensors")
    start = 2 + 6 * SENSOR_RECORD_LINES + 1 + first  # frame 7's sensor line number `first`
    cut = _without_lines(full, tmp_path / "rows_Xsens_AuxFields.sensors", start, count)
    lost = ", ".join(IMU_NAMES[first:first + count])
    with pytest.raises(SensorFormatError, match=rf"rows_Xsens_AuxFields\.sensors:{start}: frame 7 lacks the sensor "
                                                rf"line\(s\) of {lost}$"):
        read_sensors(cut)


def test_a_file_cut_inside_a_frame_ends_there(tmp_path):
    full = _aux_file(tmp_path / "full_Xsens_AuxFields.sensors", 3)
    lines = full.read_text().splitlines(keepends=True)
    (tmp_path / "end.sensors").write_text("".join(lines[:-4]))
    with pytest.raises(SensorFormatError, match=rf"end\.sensors:{len(lines) - 4}: frame 3 lacks the sensor line\(s\) "
                                                "of L_LowLeg, R_LowLeg, L_Foot, R_Foot"):
        read_sensors(tmp_path / "end.sensors")


def test_the_gap_target_counts_an_error_at_another_line_as_misplaced(seeds, tmp_path):
    target = TARGETS["aux_gap"]
    for index in range(30):
        value, files, line = make_input(target, seeds, tmp_path / "trial", 0, index)
        assert run_trial(target, value, files, line) == ("error", "SensorFormatError")
    value, files, line = make_input(target, seeds, tmp_path / "trial", 0, 0)
    assert run_trial(target, value, files, line + 1)[0] == "misplaced"
    data, line = mutate_rows(Path(seeds["aux_long"][0]).read_bytes(), random.Random(1), SENSOR_RECORD_LINES)
    assert 2 <= line <= len(data.split(b"\n"))
