"""Performers that differ: segment proportions applied to real clips (Bandai-Namco BVH, CMU
BVH) and the procedural skeleton, stature of rigs whose rest pose is no pose, the sampled
statures and proportions against their parameters, the benchmark's test performers unseen
in training, and the estimated skeleton a solve may use."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from synthcap.synth.synthesis import MEASURED_HEIGHT_SD, TakeSpec, load_take_motion, performer_record
from synthcap.errors import ConfigError
from synthcap.motion.joint_sets import find_name_table
from synthcap.motion.procedural.anthropometry import (
    SEGMENT_CLASSES,
    SegmentScales,
    bone_classes,
    hip_height,
    performer_motion,
    proportioned_skeleton,
    sample_segment_scales,
    standing_height,
)
from synthcap.motion.sources import load_motion

ROOT = Path(__file__).resolve().parents[1]
BANDAI = ROOT.parent / "shared/mocap/bandai1/dataset-1_walk_normal_001.bvh"
CMU = ROOT.parent / "shared/mocap/cmu_02_03.bvh"
needs_clips = pytest.mark.skipif(not BANDAI.exists() or not CMU.exists(), reason="../shared/mocap clips not here")


def _tc_lengths(skeleton, pairs):
    table = find_name_table(skeleton.names)
    pos = {n: skeleton.rest_positions()[skeleton.names.index(table.source(n))] for pair in pairs for n in pair}
    return np.array([np.linalg.norm(pos[a] - pos[b]) for a, b in pairs])


@needs_clips
def test_proportions_scale_each_segment_and_keep_the_rotations():
    motion = load_motion(str(BANDAI)).frames(0, 120)
    scales = SegmentScales(thigh=1.1, shank=0.9, upper_arm=1.05, trunk=0.95)
    moved = performer_motion(motion, scales)
    pairs = [("RightUpLeg", "RightLeg"), ("RightLeg", "RightFoot"), ("LeftArm", "LeftForeArm"), ("LeftForeArm", "LeftHand")]
    ratio = _tc_lengths(moved.skeleton, pairs) / _tc_lengths(motion.skeleton, pairs)
    np.testing.assert_allclose(ratio, [1.1, 0.9, 1.05, 1.0], rtol=1e-9)
    np.testing.assert_array_equal(moved.rotations, motion.rotations)  # joint angles kept
    # the feet keep their lowest point over the clip, scaled with the legs; strides follow the legs
    legs = hip_height(moved.skeleton) / hip_height(motion.skeleton)
    assert moved.joint_positions()[..., 2].min() == pytest.approx(motion.joint_positions()[..., 2].min() * legs, abs=1e-9)
    step = np.linalg.norm(np.diff(moved.root_positions[:, :2], axis=0), axis=1).sum()
    assert step == pytest.approx(legs * np.linalg.norm(np.diff(motion.root_positions[:, :2], axis=0), axis=1).sum())


@needs_clips
def test_bone_classes_follow_the_name_table_on_three_rigs():
    for source in (str(BANDAI), str(CMU), "procedural:walk?seconds=3"):
        sk = load_motion(source).skeleton
        classes = dict(zip(sk.names, bone_classes(sk)))
        table = find_name_table(sk.names)
        for tc, expected in (("Hips", "root"), ("RightLeg", "thigh"), ("LeftFoot", "shank"), ("RightHand", "forearm"),
                             ("LeftForeArm", "upper_arm"), ("Neck", "trunk"), ("Head", "head")):
            assert classes[table.source(tc)] == expected, (source, tc, classes[table.source(tc)])
        assert set(classes.values()) <= set(SEGMENT_CLASSES) | {"root"}


@needs_clips
def test_stature_of_a_rig_whose_rest_pose_is_no_pose():
    from synthcap.body.shapes import scale_to_height
    from synthcap.motion.procedural import default_skeleton

    bandai = load_motion(str(BANDAI)).skeleton
    assert bandai.height() < 0.3  # its identity pose folds every bone onto x: no standing height
    assert 1.45 < standing_height(bandai) < 1.75
    assert standing_height(scale_to_height(bandai, 1.8)) == pytest.approx(1.8)
    assert standing_height(default_skeleton(1.62)) == pytest.approx(1.62)


def test_sampled_proportions_and_statures_have_their_spread():
    draws = np.array([list(sample_segment_scales(np.random.default_rng(s), 0.03).as_dict().values()) for s in range(400)])
    assert np.abs(np.log(draws).std(axis=0) - 0.03).max() < 0.03 * 4 / np.sqrt(2 * 400)
    assert np.abs(np.log(draws).mean(axis=0)).max() < 4 * 0.03 / np.sqrt(400)
    assert len({tuple(d) for d in draws}) == 400
    with pytest.raises(ConfigError, match="proportion sd"):
        sample_segment_scales(np.random.default_rng(0), 0.5)
    from synthcap.synth.generate_config import GenerateConfig, config_from_dict, plan_takes

    config = config_from_dict({"motions": [{"source": "procedural:walk?seconds=3"}], "takes": {"per_motion": 600},
                               "body": {"shapes": ["male"], "height_sd": 0.038, "proportion_sd": 0.03}})
    assert isinstance(config, GenerateConfig)
    heights = np.array([s.height for s in plan_takes(config)])
    # ANSUR 1988 men: 175.6 +- 6.7 cm
    assert abs(heights.std() - 0.067) < 0.006 and abs(np.median(heights) - 1.78) < 0.01
    assert {s.proportion_sd for s in plan_takes(config)} == {0.03}


@needs_clips
def test_the_benchmarks_test_performers_are_not_the_training_ones(monkeypatch):
    from synthcap.synth.generate_config import load_config, plan_takes

    monkeypatch.chdir(ROOT)  # the configs' clip paths are relative to the repository root

    def skeletons(name):
        out = []
        for spec in plan_takes(load_config(f"training/benchmark/{name}.toml")):
            spec = dataclasses.replace(spec, frames=(0, 2), placement="as_is")
            motion = load_take_motion(spec)
            out.append(_tc_lengths(motion.skeleton, [("RightUpLeg", "RightLeg"), ("RightLeg", "RightFoot"),
                                                     ("RightArm", "RightForeArm"), ("Hips", "Neck")]))
        return np.array(out)

    train, test = skeletons("dataset_train"), skeletons("dataset_test")
    assert len({tuple(np.round(t, 4)) for t in train}) == len(train)  # every training take its own performer
    nearest = np.abs(test[:, None] - train[None]).max(axis=-1).min(axis=1)  # m, per test performer
    assert nearest.min() > 0.005, nearest  # no test skeleton within 5 mm (every bone) of a training one
    # today's Bandai clips share one skeleton: without sampling they would all coincide
    assert np.ptp(train[:, 0]) > 0.02


@needs_clips
def test_the_take_records_its_performer():
    # (The bone lengths a solve uses are the IMU preset's skeleton estimate, which the take
    # carries as attrs["skeleton_estimate"]: tests/test_imu_estimated_calibration.py.)
    spec = TakeSpec("p", str(BANDAI), seed=11, height=1.72, proportion_sd=0.03, frames=(0, 30))
    true = load_take_motion(spec)
    record = performer_record(spec, true)
    assert record["stature_m"] == pytest.approx(1.72)
    assert abs(record["measured_stature_m"] - 1.72) < 4 * MEASURED_HEIGHT_SD
    bones_true = np.linalg.norm(true.skeleton.offsets[1:], axis=1)
    np.testing.assert_allclose(record["bone_lengths_m"], bones_true, atol=1e-6)
    template = load_motion(str(BANDAI)).skeleton
    k = true.skeleton.offsets[1:] / np.where(template.offsets[1:] == 0, np.nan, template.offsets[1:])
    assert np.nanstd(k) > 0.005  # the performer's proportions differ from the clip's own
    base = dataclasses.replace(spec, proportion_sd=0.0, height=None)
    assert performer_record(base, load_take_motion(base))["segment_scales"] == SegmentScales().as_dict()
    with pytest.raises(ConfigError, match="proportion_sd"):
        TakeSpec("p", str(BANDAI), seed=1, proportion_sd=0.3)


def test_proportioned_procedural_skeleton_keeps_its_names_and_root():
    from synthcap.motion.procedural import default_skeleton

    sk = default_skeleton()
    moved = proportioned_skeleton(sk, SegmentScales(thigh=1.2, shank=1.0))
    assert moved.names == sk.names
    np.testing.assert_allclose(moved.offsets[0], sk.offsets[0] * 1.1)  # the root rises with the legs
