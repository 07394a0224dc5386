"""Motions are turned and shifted rigidly into the capture volume; stored specs keep their placement."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synthcap.synth.synthesis import TakeSpec, capture_area, load_take_motion
from synthcap.errors import ConfigError
from synthcap.motion.placement import fit_path, placed_motion

BANDAI = Path(__file__).resolve().parents[1].parent / "shared" / "mocap" / "bandai1"
RUN = BANDAI / "dataset-1_run_active_001.bvh"


def _inside(xy: np.ndarray, centre, size, margin=0.5) -> np.ndarray:
    return np.all(np.abs(xy - np.asarray(centre)) <= (np.asarray(size) - 2 * margin) / 2 + 1e-9, axis=1)


def test_a_long_path_across_the_narrow_side_is_turned_to_fit():
    path = np.stack([np.zeros(50), np.linspace(-3.0, 3.0, 50)], 1) + [5.0, 1.0]  # 6 m along y: 3 m usable
    placement = fit_path(path, (0.0, 0.0), (8.0, 4.0))
    assert placement.outside_fraction == 0.0
    assert 45.0 < np.degrees(placement.yaw) <= 90.0
    placed = path @ np.array([[np.cos(placement.yaw), np.sin(placement.yaw)], [-np.sin(placement.yaw), np.cos(placement.yaw)]])
    placed = placed + placement.shift
    assert _inside(placed, (0, 0), (8, 4)).all()
    room = np.array([7.0, 3.0]) - (placed.max(0) - placed.min(0))
    assert room.min() >= 1.0 - 1e-9  # at least the room of the 90-degree turn (7 - 6 m)
    np.testing.assert_allclose((placed.max(0) + placed.min(0)) / 2, 0.0, atol=1e-12)


def test_a_path_too_long_for_the_volume_reports_the_frames_outside():
    path = np.stack([np.linspace(-10.0, 10.0, 101), np.zeros(101)], 1)
    placement = fit_path(path, (0.0, 0.0), (8.0, 4.0))
    assert 0.5 < placement.outside_fraction < 0.8  # 7 m of 20 m fit


def test_placement_moves_every_joint_rigidly():
    motion = load_take_motion(TakeSpec("t", "procedural:walk?seconds=3&seed=1", 0, placement="as_is"))
    placement = fit_path(motion.root_positions[:, :2] + 3.0, (0.0, 0.0), (8.0, 4.0))
    moved = placed_motion(motion, placement)
    before, after = motion.joint_positions(), moved.joint_positions()
    c, s = np.cos(placement.yaw), np.sin(placement.yaw)
    expected = before @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    expected[..., :2] += placement.shift
    np.testing.assert_allclose(after, expected, atol=1e-12)
    np.testing.assert_array_equal(moved.rotations[:, 1:], motion.rotations[:, 1:])


def test_a_bandai_run_leaves_the_volume_as_recorded_and_stays_inside_when_placed():
    centre, size = capture_area("totalcapture")
    assert size == (8.0, 4.0)
    as_is = load_take_motion(TakeSpec("r", str(RUN), 0, placement="as_is")).root_positions[:, :2]
    placed = load_take_motion(TakeSpec("r", str(RUN), 0)).root_positions[:, :2]
    assert (~_inside(as_is, centre, size)).mean() > 0.2
    assert _inside(placed, centre, size).all()
    np.testing.assert_allclose(np.linalg.norm(np.diff(placed, axis=0), axis=1),
                               np.linalg.norm(np.diff(as_is, axis=0), axis=1), atol=1e-12)  # same speeds


def test_specs_without_a_placement_read_back_as_recorded_and_bad_values_are_refused():
    spec = TakeSpec("t", "procedural:walk", 0)
    assert spec.placement == "volume"
    stored = spec.to_dict()
    del stored["placement"]
    assert TakeSpec.from_dict(stored).placement == "as_is"
    with pytest.raises(ConfigError, match="placement"):
        TakeSpec("t", "procedural:walk", 0, placement="centre")
