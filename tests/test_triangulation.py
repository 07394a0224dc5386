"""Tri-CPM triangulation on the procedural walk seen by the TotalCapture rig (480x270, k1 != 0):
exact from perfect detections, outlier-view rejection (wrong detection, left/right swap),
missing views, and the openpose_like detector on rendered frames."""

from __future__ import annotations

import numpy as np
import pytest

from synthcap.baselines import PLAIN_DLT, TriangulationConfig, Triangulator, average_fusion, triangulate_detections
from synthcap.baselines.triangulation import strongest_peaks
from synthcap.cameras import load_rig
from synthcap.data.sample import joint_indices, select_joints
from synthcap.random_streams import frame_rng
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer, tc21_positions
from synthcap.errors import ConfigError, InputFormatError
from synthcap.eval.metrics import mpjpe
from synthcap.motion.joint_sets import TC17
from synthcap.motion.procedural import default_motion
from synthcap.vision.detector2d import detector_preset, simulate_detections

W, H = 480, 270


@pytest.fixture(scope="module")
def walk():
    """TC17 world joints (T, 17, 3) of the procedural walk, every 10th frame."""
    return select_joints(tc21_positions(default_motion("walk", 3.0, 1)), "tc17")[::10]


@pytest.fixture(scope="module")
def cameras():
    cams = load_rig("totalcapture", W, H)
    assert any(abs(c.k1) > 0.01 for c in cams)  # distortion really exercised
    return cams


def perfect(joints, cameras, seed=0):
    return simulate_detections(joints, cameras, detector_preset("perfect"), np.random.default_rng(seed))


def test_perfect_detections_give_the_exact_joints(walk, cameras):
    for joints in walk[:5]:
        result = triangulate_detections(perfect(joints, cameras), cameras)
        assert result.valid.all()
        assert np.abs(result.points - joints).max() < 1e-3  # < 1 mm
        assert (result.num_inliers == len(cameras)).all()


def test_batched_frames_equal_frame_by_frame(walk, cameras):
    dets = [perfect(j, cameras) for j in walk]
    for d in dets:
        d.pixels += np.random.default_rng(1).normal(0, 2.0, d.pixels.shape)
    pixels = np.stack([strongest_peaks(d)[0] for d in dets], axis=1)  # (V, T, J, 2)
    conf = np.stack([strongest_peaks(d)[1] for d in dets], axis=1)
    batch = Triangulator(cameras)(pixels, conf)
    assert batch.points.shape == walk.shape and batch.inliers.shape == (len(cameras),) + walk.shape[:2]
    for t, d in enumerate(dets):
        np.testing.assert_allclose(batch.points[t], triangulate_detections(d, cameras).points, atol=1e-9)


def test_a_wrong_detection_in_one_view_is_rejected(walk, cameras):
    joints = walk[3]
    det = perfect(joints, cameras)
    hand = TC17.index("RightHand")
    det.pixels[2, hand] += (60.0, -40.0)
    robust = triangulate_detections(det, cameras)
    plain = triangulate_detections(det, cameras, PLAIN_DLT)
    assert np.linalg.norm(robust.points[hand] - joints[hand]) < 1e-3
    assert np.linalg.norm(plain.points[hand] - joints[hand]) > 0.02
    assert not robust.inliers[2, hand] and robust.inliers[:, hand].sum() == len(cameras) - 1
    assert robust.reprojection_error[2, hand] > 50


def test_a_left_right_swap_in_one_view_is_rejected(walk, cameras):
    joints = walk[5]
    det = perfect(joints, cameras)
    r, l = [TC17.index(n) for n in ("RightForeArm", "RightHand", "RightArm")], [TC17.index(n) for n in ("LeftForeArm", "LeftHand", "LeftArm")]
    det.pixels[4, r], det.pixels[4, l] = det.pixels[4, l].copy(), det.pixels[4, r].copy()
    robust = triangulate_detections(det, cameras).points
    plain = triangulate_detections(det, cameras, PLAIN_DLT).points
    rel = lambda p: mpjpe(p[None], joints[None])  # noqa: E731
    assert rel(robust) < 1.0  # mm
    assert rel(plain) > 10.0


def test_missing_detections_and_too_few_views(walk, cameras):
    joints = walk[0]
    det = perfect(joints, cameras)
    det.detected[:, 0] = False  # Hips: nowhere
    det.detected[1:, 1] = False  # Spine1: one view only
    det.detected[2:, 2] = False  # Spine3: two views
    det.confidence[~det.detected] = 0
    det.pixels[~det.detected] = np.nan
    result = triangulate_detections(det, cameras)
    assert not result.valid[0] and np.isnan(result.points[0]).all()
    assert not result.valid[1] and np.isnan(result.points[1]).all()
    assert result.valid[2] and np.linalg.norm(result.points[2] - joints[2]) < 1e-3
    assert result.valid[3:].all()
    assert np.isnan(result.reprojection_error[:, 0]).all()
    # A stricter minimum-views rule turns the two-view joint invalid too.
    strict = triangulate_detections(det, cameras, TriangulationConfig(min_views=3))
    assert not strict.valid[2] and strict.valid[3:].all()


def test_one_camera_or_no_points_give_nan_without_crashing(cameras):
    one = Triangulator(cameras[:1])(np.zeros((1, 4, 2)), np.ones((1, 4)))
    assert np.isnan(one.points).all() and not one.valid.any()
    empty = Triangulator(cameras)(np.zeros((len(cameras), 0, 2)), np.zeros((len(cameras), 0)))
    assert empty.points.shape == (0, 3)


def test_low_confidence_views_are_dropped(walk, cameras):
    joints = walk[2]
    det = perfect(joints, cameras)
    det.pixels[0, 4] += 80
    det.confidence[0, 4] = 0.05  # below min_confidence: not even a candidate
    result = triangulate_detections(det, cameras, PLAIN_DLT)
    assert np.linalg.norm(result.points[4] - joints[4]) < 1e-3


def test_a_confident_clutter_peak_replaces_a_missed_detection():
    det = perfect(np.array([[0.0, 0.0, 1.0]] * 17), load_rig("totalcapture", W, H))
    det.detected[3, 7] = False
    det.clutter = np.array([[3.0, 7.0, 10.0, 20.0], [3.0, 8.0, 11.0, 21.0]])
    det.clutter_confidence = np.array([0.2, 0.1], np.float32)
    pixels, conf = strongest_peaks(det)
    assert tuple(pixels[3, 7]) == (10.0, 20.0) and conf[3, 7] == pytest.approx(0.2)
    assert conf[3, 8] == pytest.approx(1.0)  # the true detection is stronger


def test_bad_input_and_config_raise():
    cams = load_rig("totalcapture", W, H)
    with pytest.raises(InputFormatError, match="expected pixels"):
        Triangulator(cams)(np.zeros((3, 17, 2)), np.ones((3, 17)))
    with pytest.raises(ConfigError):
        TriangulationConfig(min_views=1)
    with pytest.raises(ConfigError):
        TriangulationConfig(threshold_fraction=0)


def test_average_fusion_skips_missing_streams():
    a = np.array([[[0.0, 0, 0], [1, 1, 1]]])
    b = np.array([[[2.0, 2, 2], [np.nan, np.nan, np.nan]]])
    fused = average_fusion([a, b])
    np.testing.assert_allclose(fused, [[[1, 1, 1], [1, 1, 1]]])
    np.testing.assert_allclose(average_fusion([a, b], [3, 1])[0, 0], [0.5, 0.5, 0.5])
    with pytest.raises(InputFormatError):
        average_fusion([a, b], [1])


@pytest.fixture(scope="module")
def rendered_walk():
    """Rendered labels/depth of 12 frames of the procedural walk (TotalCapture rig, 480x270)."""
    spec = TakeSpec("walk", "procedural:walk?seconds=3&seed=1", seed=3, rig="totalcapture", width=W, height_px=H,
                    detector="openpose_like")
    with TakeSynthesizer(spec) as synth:
        frames = list(range(0, synth.num_frames, 15))
        renders = [synth.render(t) for t in frames]
        joints = synth.joints[frames][:, joint_indices("tc17")]
        return spec, frames, renders, joints, tuple(synth.scene.cameras), tuple(synth.scene.segment_names)


def test_openpose_like_on_rendered_frames_is_plausible_and_beats_plain_dlt(rendered_walk):
    spec, frames, renders, joints, cameras, segments = rendered_walk
    config = detector_preset("openpose_like")
    robust, plain, occluded = [], [], 0
    for t, frame, j in zip(frames, renders, joints):
        det = simulate_detections(j, cameras, config, frame_rng(spec.seed, "detector", t), frame["labels"],
                                  frame["depth"], TC17, segments)
        occluded += int(det.occluded.sum())
        robust.append(triangulate_detections(det, cameras).points)
        plain.append(triangulate_detections(det, cameras, PLAIN_DLT).points)
    e_robust, e_plain = mpjpe(np.array(robust), joints), mpjpe(np.array(plain), joints)
    print(f"Tri-CPM openpose_like MPJPE {e_robust:.1f} mm (plain DLT {e_plain:.1f} mm), {occluded} occluded joint-views")
    assert occluded > 0  # occlusion comes from the render
    assert 10.0 < e_robust < 60.0
    assert e_robust < e_plain
    assert not np.isnan(np.array(robust)).any()

