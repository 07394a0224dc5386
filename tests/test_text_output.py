"""Atomic text writes: a failed write leaves the old file and no temporary file."""

import pytest

from synthcap.cameras.calibration_file import read_calibration, write_calibration
from synthcap.cameras.rigs import load_rig
from synthcap.text_output import write_text_atomic


def test_write_creates_folders_and_replaces_the_whole_file(tmp_path):
    target = tmp_path / "a" / "b.txt"
    assert write_text_atomic(target, "first\n") == target
    write_text_atomic(target, "second\n")
    assert target.read_text() == "second\n"
    assert [p.name for p in target.parent.iterdir()] == ["b.txt"]


def test_a_failed_write_keeps_the_old_file_and_leaves_no_partial(tmp_path):
    target = tmp_path / "calibration.txt"
    write_text_atomic(target, "old\n")
    with pytest.raises(UnicodeEncodeError):
        write_text_atomic(target, "new \ud800\n")  # a lone surrogate cannot be encoded: fails mid-write
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["calibration.txt"]


def test_calibration_writer_goes_through_it(tmp_path):
    cameras = load_rig("totalcapture", 160, 90)
    path = tmp_path / "calibration.cal"
    write_calibration(path, cameras)
    assert len(read_calibration(path)) == len(cameras)
    assert [p.name for p in tmp_path.iterdir()] == ["calibration.cal"]
