"""The TotalCapture protocol: the paper's splits, joint sets, camera subsets, frame step, and
the deterministic fraction selection of the Table 8 study."""

from __future__ import annotations

import numpy as np
import pytest

from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.datasets.totalcapture.protocol import (
    TEST,
    TRAIN,
    Protocol,
    missing_sequences,
    parse_cameras,
    select_fraction,
    sequence_detections,
    split_sequences,
    subject_split,
)
from synthcap.errors import ConfigError
from synthcap.motion.joint_sets import JOINT_SETS

# What the dataset holds (DESIGN.md): S1-S3 acting, freestyle, rom, walking 1-3; S4, S5 five sequences.
FULL = [(f"S{s}", f"{w}{n}") for s in (1, 2, 3) for w in ("acting", "freestyle", "rom", "walking") for n in (1, 2, 3)]
FULL += [(f"S{s}", q) for s in (4, 5) for q in ("acting3", "freestyle1", "freestyle3", "rom3", "walking2")]


def test_the_paper_splits_on_the_whole_dataset():
    train = split_sequences(TRAIN, FULL)
    assert len(train) == 27 and ("S1", "rom2") in train and ("S3", "walking3") in train
    assert not {("S1", "walking2"), ("S2", "freestyle3"), ("S3", "acting3")} & set(train)
    assert all(s in ("S1", "S2", "S3") for s, _ in train)  # S4/S5 freestyle1 and rom3 are never trained on
    test = split_sequences(TEST, FULL)
    assert len(test) == 15 and test[:3] == [("S1", "walking2"), ("S1", "freestyle3"), ("S1", "acting3")]
    assert not set(train) & set(test)
    assert missing_sequences(TRAIN, FULL) == [] and missing_sequences(TEST, FULL) == []
    assert [subject_split(s) for s in ("S1", "s3", "S4", "s5")] == ["seen", "seen", "unseen", "unseen"]


def test_a_partial_dataset_gives_what_it_has_in_its_own_spelling():
    have = [("s4", "acting3"), ("S1", "walking2"), ("S1", "Walking1"), ("S9", "walking2"), ("S2", "rom1")]
    assert split_sequences(TEST, have) == [("S1", "walking2"), ("s4", "acting3")]
    assert split_sequences("train", have) == [("S1", "Walking1"), ("S2", "rom1")]
    missing = missing_sequences(TEST, have)
    assert len(missing) == 13 and ("S1", "freestyle3") in missing and ("S4", "acting3") not in missing


def test_protocol_validation_and_reader_options():
    p = Protocol(subjects=("s4",), joint_set="tc16", cameras=(1, 3, 5, 7), frame_step=2)
    assert p.subjects == ("S4",) and p.sequences(FULL) == [("S4", "walking2"), ("S4", "freestyle3"), ("S4", "acting3")]
    options = p.reader_options(TotalCaptureOptions(matte="subtract"))
    assert (options.cameras, options.frame_step, options.matte) == ((1, 3, 5, 7), 2, "subtract")
    assert len(JOINT_SETS[p.joint_set]) == 16 and len(JOINT_SETS[Protocol().joint_set]) == 17
    for bad, message in ((dict(joint_set="tc21"), "joint_set"), (dict(cameras=(0, 1)), "cameras 1-8"),
                         (dict(cameras=(2,)), "at least 2"), (dict(cameras=(1, 1)), "repeated"),
                         (dict(frame_step=0), "frame_step"), (dict(split="val"), "split"),
                         (dict(split="train", subjects=("S4",)), "not S4"), (dict(subjects=("S6",)), "S6")):
        with pytest.raises(ConfigError, match=message):
            Protocol(**bad)


def test_camera_subsets():
    assert parse_cameras("all") == () and parse_cameras("odd") == (1, 3, 5, 7)
    assert parse_cameras(" 2,4, 6 ") == (2, 4, 6)
    with pytest.raises(ConfigError, match="comma-separated"):
        parse_cameras("1;3")
    with pytest.raises(ConfigError, match="cameras 1-8"):
        parse_cameras("1,9")


def test_fraction_selection_is_deterministic_and_nested():
    a = select_fraction(1000, 0.2, seed=5)
    assert len(a) == 200 and np.array_equal(a, select_fraction(1000, 0.2, seed=5))
    assert np.all(np.diff(a) > 0) and a.min() >= 0 and a.max() < 1000
    assert set(a) <= set(select_fraction(1000, 0.5, seed=5))  # nested subsets for one seed
    assert not np.array_equal(a, select_fraction(1000, 0.2, seed=6))
    assert len(select_fraction(3, 0.01)) == 1 and np.array_equal(select_fraction(7, 1.0), np.arange(7))
    for bad in (0.0, 1.5, -0.1):
        with pytest.raises(ConfigError, match="fraction"):
            select_fraction(10, bad)


def test_per_sequence_detections_template():
    assert sequence_detections("op/{take}", ("s1", "Walking2")) == "op/s1_walking2"
    assert sequence_detections("d/{subject}/{sequence}.npz", ("S4", "acting3")) == "d/S4/acting3.npz"
    assert sequence_detections("one.npz", ("S4", "acting3")) == "one.npz"
    with pytest.raises(ConfigError, match="placeholders"):
        sequence_detections("d/{camera}.npz", ("S1", "walking2"))
