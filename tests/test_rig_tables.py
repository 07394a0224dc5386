"""Rig name tables: coverage of tc17 / tc16 / IMU segments on every shared rig, and geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from synthcap.motion import joint_sets
from synthcap.motion.bvh import load_bvh
from synthcap.motion.joint_sets import IMU_SEGMENTS, TC16, TC17, TC21, NameTable, NameTableError, find_name_table
from synthcap.motion.skeleton import Skeleton

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "mocap"
BANDAI = sorted((MOCAP / "bandai1").glob("*.bvh"))

RIG_OF = {
    "cmu_02_03.bvh": "cmu_bvh",
    "cmu_09_08.bvh": "cmu_bvh",
    "cmu_16_49.bvh": "cmu_bvh",
    "freebvh.bvh": "mixamo",
    "mocapbank_30hz.bvh": "mocapbank",
    "pymo_walk_120hz.bvh": "pymo",
    "bandai1/dataset-1_walk_normal_001.bvh": "bandai",
}
# TC names that share one rig joint, as documented in joint_sets.py (anything else is a bug)
REUSED = {
    "cmu_bvh": [],
    "mixamo": [],
    "pymo": [("Spine", "Spine1", "Spine3"), ("LeftShoulder", "Neck")],
    "mocapbank": [("Spine", "Spine1")],
    "bandai": [("Spine", "Spine1")],
}
TC21_MAPPED = tuple(n for n in TC21 if n != "Spine2")
needs_data = pytest.mark.skipif(not MOCAP.exists(), reason="shared mocap folder missing")


def by_name(positions: np.ndarray, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    return {n: positions[:, i] for i, n in enumerate(names)}


@pytest.mark.parametrize("rig", sorted(REUSED))
def test_reuse_is_only_where_documented(rig):
    table = joint_sets.NAME_TABLES[rig]
    groups: dict[str, list[str]] = {}
    for tc, src in table.targets.items():
        groups.setdefault(src, []).append(tc)
    shared = sorted(tuple(sorted(g, key=TC21.index)) for g in groups.values() if len(g) > 1)
    assert shared == sorted(tuple(sorted(g, key=TC21.index)) for g in REUSED[rig])
    assert "Spine2" not in table.targets


@needs_data
@pytest.mark.parametrize("rel", sorted(RIG_OF))
def test_table_resolves_joint_sets_and_imus(rel):
    motion = load_bvh(MOCAP / rel)
    names = motion.skeleton.names
    table = find_name_table(names)
    assert table.rig == RIG_OF[rel]
    assert find_name_table(names).rig == RIG_OF[rel]  # the lead's chooser agrees
    for joint_set, size in (("tc17", 17), ("tc16", 16)):
        assert len(table.indices(names, joint_set)) == size
    imu = table.indices(names, tuple(IMU_SEGMENTS.values()))
    assert len(set(imu)) == len(IMU_SEGMENTS)  # 13 sensors on 13 different segments


def facing(motion, table: NameTable) -> np.ndarray:
    """(T, 3) horizontal forward direction: where the toes point (ankle to the foot's leaf),
    or for Bandai (whose toe joint sits under the ankle) the direction of travel."""
    sk = motion.skeleton
    if table.rig == "bandai":
        d = motion.root_positions[-1] - motion.root_positions[0]
        fwd = np.tile(d, (motion.num_frames, 1))
    else:
        pos = motion.joint_positions()
        fwd = 0
        for side in ("Left", "Right"):
            j = leaf = sk.index(table.source(side + "Foot"))
            while sk.children(leaf):
                leaf = sk.children(leaf)[0]
            fwd = fwd + pos[:, leaf] - pos[:, j]
    fwd = fwd * np.array([1.0, 1.0, 0.0])
    return fwd / np.linalg.norm(fwd, axis=1, keepdims=True)


# Bandai clips that travel forward (walk, run, dash in every style), for the facing test
FORWARD_BANDAI = [f"bandai1/{p.name}" for p in BANDAI if p.name.split("_")[1] in ("walk", "run", "dash")]


@needs_data
@pytest.mark.parametrize("rel", sorted(RIG_OF) + FORWARD_BANDAI[::4])
def test_left_is_on_the_left_and_head_on_top(rel):
    motion = load_bvh(MOCAP / rel)
    table = find_name_table(motion.skeleton.names)
    j = by_name(joint_sets.joint_set_positions(motion, joint_set=TC21_MAPPED, table=table.rig), TC21_MAPPED)
    left = np.cross([0.0, 0.0, 1.0], facing(motion, table))
    for limb in ("UpLeg", "Arm", "Hand"):  # feet cross the midline in running
        side = np.sum((j["Left" + limb] - j["Right" + limb]) * left, axis=1)
        assert np.mean(side > 0) > 0.9, limb
    # frame 0 is upright in every one of these clips: the spine rises to the head
    z0 = {n: p[0, 2] for n, p in j.items()}
    assert z0["Head"] == max(z0[n] for n in TC17)
    assert z0["Head"] > z0["Neck"] >= z0["Spine3"] >= z0["Spine1"] >= z0["Spine"] > z0["Hips"] - 0.01
    for side in ("Left", "Right"):  # a leg in stance (its foot at its lowest; a runner's swing foot may be above the knee)
        stance = {n: p[np.argmin(j[side + "Foot"][:, 2]), 2] for n, p in j.items()}
        assert stance["Hips"] > stance[side + "Leg"] > stance[side + "Foot"]


@needs_data
@pytest.mark.parametrize("rel", [r for r, rig in RIG_OF.items() if rig != "bandai"])
def test_head_is_highest_in_rest_pose(rel):
    """Bandai's rest pose has its bones along X (not standing); the others stand."""
    motion = load_bvh(MOCAP / rel)
    rest = joint_sets.joint_set_positions(motion.skeleton.rest_positions(), motion.skeleton, "tc17")[0]
    assert int(np.argmax(rest[:, 2])) == TC17.index("Head")


@pytest.mark.skipif(not BANDAI, reason="bandai1 clips missing")
def test_every_bandai_clip_resolves():
    for path in BANDAI[::7]:
        motion = load_bvh(path)
        assert joint_sets.joint_set_positions(motion, joint_set="tc16").shape == (motion.num_frames, 16, 3)


@needs_data
def test_joint_set_positions_inputs():
    motion = load_bvh(MOCAP / "cmu_09_08.bvh")
    sk = motion.skeleton
    full = motion.joint_positions()
    from_motion = joint_sets.joint_set_positions(motion, joint_set="tc16")
    from_array = joint_sets.joint_set_positions(full, sk, "tc16", table=joint_sets.CMU_BVH)
    assert from_motion.shape == (motion.num_frames, 16, 3)
    assert np.array_equal(from_motion, from_array)
    assert np.array_equal(from_motion[:, TC16.index("Neck")], full[:, sk.index("Neck1")])
    one = joint_sets.joint_set_positions(full[3], sk, ("LeftHand", "Head"))
    assert np.array_equal(one[0], full[3, [sk.index("LeftHand"), sk.index("Head")]])
    with pytest.raises(ValueError, match="expected"):
        joint_sets.joint_set_positions(full[:, :5], sk)
    with pytest.raises(NameTableError, match="unknown name table"):
        joint_sets.joint_set_positions(motion, table="nope")


def test_missing_joint_is_a_name_table_error():
    sk = Skeleton(("Hips", "Spine"), [-1, 0], np.zeros((2, 3)))
    with pytest.raises(NameTableError, match="no name table fits"):
        find_name_table(sk.names)
    assert find_name_table(sk.names, required=False) is None
    with pytest.raises(NameTableError, match="which the skeleton lacks"):
        joint_sets.joint_set_positions(np.zeros((2, 3)), sk, "tc17", table=joint_sets.BANDAI)


def test_mixamo_prefix_variants():
    table = joint_sets.mixamo_table("mixamorig1:", rig="mixamo1")
    assert table.targets["Spine3"] == "mixamorig1:Spine2"
    assert set(joint_sets.MIXAMO.targets) == set(table.targets)
