"""The realistic detector's persistent errors, each against its parameters, on the joints of
the procedural walk seen by the TotalCapture-like rig: keypoint offsets (mean and spread in
the body frame), OU drift (sd and autocorrelation time), Markov swaps (run lengths, the
stationary fraction, more from behind), missed bursts (run lengths; occlusion misses at
their rate, persistent), confidence against the error (correlation, high on swaps), lures
(event lengths, keypoints on the prop), absent joints; the preset files; and the synthesizer's
detections reproduced from a stored take."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from synthcap.cameras import load_rig
from synthcap.synth.synthesis import tc21_positions
from synthcap.errors import ConfigError
from synthcap.motion.joint_sets import TC17, TC21
from synthcap.motion.procedural import default_motion
from synthcap.vision.detector2d import JOINT_SIZE_M, detector_preset, simulate_detections
from synthcap.vision.detector_config import (
    BurstConfig,
    DetectorConfig,
    DriftConfig,
    KeypointOffsets,
    LureConfig,
    SwapConfig,
    load_detector_config,
)
from synthcap.vision.detector_track import body_frames, facing_cosine, markov_runs, run_lengths, simulate_track

W, H = 240, 136
FPS = 60.0


@pytest.fixture(scope="module")
def walk():
    """``(T, 17, 3)`` joints of a 20 s walk (tiled 5 s) and the 8 rig cameras at 240x136."""
    joints = tc21_positions(default_motion("walk", 5.0, 0))[:, [TC21.index(n) for n in TC17]]
    return np.concatenate([joints] * 4), load_rig("totalcapture", W, H)


@pytest.fixture(scope="module")
def still(walk):
    """The walk's frame 0 held for 5 minutes (18000 frames): long chains, fixed geometry."""
    joints, cameras = walk
    return np.repeat(joints[:1], 18000, axis=0), cameras


def _track(walk, seed=0, props=None, **sections):
    joints, cameras = walk
    config = DetectorConfig("t", **sections)
    return simulate_track(config, joints, TC17, cameras, np.random.default_rng(seed), FPS, props), config


# ---------------------------------------------------------------------------- offsets
def test_body_frames_are_orthonormal_and_point_the_way_the_body_does():
    from synthcap.motion.procedural import default_skeleton

    sk = default_skeleton()  # T-pose facing -Y, subject's left = +X, up = +Z
    rest = sk.rest_positions()[None, [sk.names.index(n) for n in TC17]]
    frames = body_frames(rest, TC17)
    eye = np.einsum("tjab,tjac->tjbc", frames, frames)
    np.testing.assert_allclose(eye, np.broadcast_to(np.eye(3), eye.shape), atol=1e-9)
    left = frames[0, [TC17.index("LeftUpLeg"), TC17.index("Hips")]]  # out = the subject's left there
    np.testing.assert_allclose(np.cross(left[..., 0], left[..., 2]), left[..., 1], atol=1e-9)  # forward = left x up
    out, forward, up = (frames[0, TC17.index("RightUpLeg"), :, k] for k in range(3))
    np.testing.assert_allclose(out, [-1, 0, 0], atol=1e-9)     # the right hip's "out" is the subject's right
    np.testing.assert_allclose(forward, [0, -1, 0], atol=1e-9)  # facing -Y
    np.testing.assert_allclose(up, [0, 0, 1], atol=1e-9)
    knee_up = frames[0, TC17.index("LeftLeg"), :, 2]
    np.testing.assert_allclose(knee_up, [0, 0, 1], atol=1e-9)  # knee -> hip
    elbow_up = frames[0, TC17.index("LeftForeArm"), :, 2]
    np.testing.assert_allclose(elbow_up, [-1, 0, 0], atol=1e-9)  # T-pose: elbow -> shoulder points to the midline


def test_keypoint_offsets_have_their_mean_in_the_body_frame_and_their_spread_per_performer(walk):
    offsets = KeypointOffsets(hip=(30.0, 0.0, 25.0), knee=(0.0, 30.0, 15.0), wrist=(0.0, 0.0, 10.0))
    track, _ = _track(walk, offsets=offsets)
    joints, _ = walk
    frames = body_frames(joints, TC17)
    back = np.einsum("tjab,tja->tjb", frames, track.offsets) * 1000  # world offsets back in the body frame, mm
    for name, expected in (("RightUpLeg", (30, 0, 25)), ("LeftLeg", (0, 30, 15)), ("RightHand", (0, 0, 10)),
                           ("Neck", (0, 0, 0))):
        np.testing.assert_allclose(back[:, TC17.index(name)], np.broadcast_to(expected, (len(joints), 3)), atol=1e-6)
    size = np.linalg.norm(track.offsets[:, TC17.index("LeftUpLeg")], axis=-1)
    np.testing.assert_allclose(size, np.hypot(0.030, 0.025), rtol=1e-9)  # 39 mm, Needham's 30-50
    # the right and left hips' offsets mirror each other across the body's midline
    lateral = frames[:, TC17.index("LeftUpLeg"), :, 0]
    r, l = track.offsets[:, TC17.index("RightUpLeg")], track.offsets[:, TC17.index("LeftUpLeg")]
    np.testing.assert_allclose((r * lateral).sum(-1), -(l * lateral).sum(-1), atol=1e-9)
    spread = dataclasses.replace(offsets, performer_sd=8.0)
    draws = np.stack([_track(walk, seed, offsets=spread)[0].body_offsets for seed in range(300)]) * 1000
    hip = draws[:, TC17.index("RightUpLeg")]
    assert np.abs(hip.mean(0) - (30, 0, 25)).max() < 4 * 8 / np.sqrt(300)
    assert np.abs(hip.std(0) - 8.0).max() < 8.0 * 4 / np.sqrt(2 * 300)
    np.testing.assert_array_equal(draws[:, TC17.index("LeftUpLeg")], hip)  # one draw per kind, both sides
    assert (draws[:, TC17.index("RightHand"), :2] == 0).all()  # along the bone only


def test_offset_keypoints_triangulate_to_the_offset_point(walk):
    from synthcap.baselines.triangulation import Triangulator, strongest_peaks

    joints, cameras = walk
    config = DetectorConfig("o", offsets=KeypointOffsets(hip=(30.0, 0.0, 25.0), ankle=(5.0, 5.0, 5.0)))
    track = simulate_track(config, joints[:5], TC17, cameras, np.random.default_rng(0), FPS)
    det = simulate_detections(joints[3], cameras, config, np.random.default_rng(1), track=track.frame(3))
    points = Triangulator(cameras)(*(a[:, None] for a in strongest_peaks(det))).points[0]
    np.testing.assert_allclose(points, joints[3] + track.offsets[3], atol=1e-6)


# ---------------------------------------------------------------------------- drift
def test_drift_has_its_sd_and_correlation_time(walk):
    track, _ = _track(walk, drift=DriftConfig(sd=0.4, correlation_time=0.3))
    x = track.drift.astype(np.float64)  # (T, V, J, 2)
    assert abs(x.std() - 0.4) < 0.02
    tau = 0.3 * FPS
    for lag in (6, 18, 36):
        r = (x[lag:] * x[:-lag]).mean() / x.var()
        assert abs(r - np.exp(-lag / tau)) < 0.04, (lag, r)
    # the 5-frame window a look-back LSTM sees: its mean keeps nearly all the error
    window = x[: len(x) // 5 * 5].reshape(-1, 5, *x.shape[1:]).mean(axis=1)
    assert window.std() > 0.9 * 0.4


# ---------------------------------------------------------------------------- swaps
def test_markov_runs_have_their_mean_length_and_stationary_fraction():
    states = markov_runs(0.01, 30.0, (400,), 3000, np.random.default_rng(0))
    runs = run_lengths(states)
    assert abs(runs.mean() - 30.0) < 1.5 and runs.min() >= 1
    assert abs(states.mean() - 0.01 / (0.01 + 1 / 30)) < 0.01
    # geometric: P(L > 60) = (1 - 1/30)^60
    assert abs((runs > 60).mean() - (1 - 1 / 30) ** 60) < 0.02


def test_swaps_persist_with_their_run_length_and_are_more_likely_from_behind(still):
    """A performer standing still: each view's chain has a fixed onset, blended from the
    facing cosine, so its stationary swap fraction is known."""
    cameras = still[1]
    swaps = SwapConfig(onset=0.002, back_factor=5.0, mean_frames=30.0)
    track, _ = _track(still, swaps=swaps)
    runs = run_lengths(track.swapped)
    assert len(runs) > 500 and abs(runs.mean() - 30.0) < 3
    back = np.clip(facing_cosine(still[0][:1], TC17, cameras)[0], 0, 1)  # (V,)
    onset = 0.002 * (1 + 4 * back)
    expected = onset / (onset + 1 / 30)
    measured = track.swapped.mean(axis=(0, 2))
    assert np.abs(measured - expected).max() < 0.03, (measured, expected)
    assert back.max() > 0.8 and back.min() == 0  # some views see the back, some the front
    assert measured[back.argmax()] > 2.5 * measured[back.argmin()]


def test_swapped_limbs_keep_their_confidence(walk):
    joints, cameras = walk
    config = DetectorConfig("s", confidence=0.7, confidence_sd=0.15, swaps=SwapConfig(onset=0.01, mean_frames=30.0))
    track = simulate_track(config, joints[:600], TC17, cameras, np.random.default_rng(0), FPS)
    swapped_conf, other = [], []
    hand = TC17.index("RightHand")
    for t in range(0, 600, 3):
        det = simulate_detections(joints[t], cameras, config, np.random.default_rng(t), track=track.frame(t))
        arms = det.swapped[:, 0]
        truth = np.stack([c.project(joints[t, [TC17.index("LeftHand")]]).pixels[0] for c in cameras])
        np.testing.assert_allclose(det.pixels[arms, hand], truth[arms])  # the right hand reported at the left one
        ok = det.detected[:, hand]
        swapped_conf += det.confidence[arms & ok, hand].tolist()
        other += det.confidence[~arms & ok, hand].tolist()
    assert len(swapped_conf) > 50
    assert abs(np.mean(swapped_conf) - np.mean(other)) < 0.04  # as sure of a swapped limb as of a right one


# ---------------------------------------------------------------------------- bursts
def test_missed_bursts_have_their_lengths(still):
    track, _ = _track(still, bursts=BurstConfig(view_onset=0.002, view_mean_frames=20.0))
    view_lost = track.lost[:, :, 0]
    assert (track.lost == view_lost[..., None]).all()  # a lost view loses every joint
    runs = run_lengths(view_lost)
    assert len(runs) > 200 and abs(runs.mean() - 20.0) < 3
    assert abs(view_lost.mean() - 0.002 / (0.002 + 1 / 20)) < 0.01
    track, _ = _track(still, bursts=BurstConfig(joint_onset=0.002, joint_mean_frames=15.0))
    runs = run_lengths(track.lost)
    assert len(runs) > 3000 and abs(runs.mean() - 15.0) < 1
    assert abs(track.lost.mean() - 0.002 / (0.002 + 1 / 15)) < 0.005


def test_occlusion_misses_keep_their_rate_and_persist(still):
    track, _ = _track(still, bursts=BurstConfig(occlusion_correlation_time=0.3))
    u = track.occlusion_draw.astype(np.float64)
    hist, _ = np.histogram(u, bins=10, range=(0, 1))
    assert np.abs(hist / u.size - 0.1).max() < 0.01  # uniform: an occluded joint is missed with miss_occluded
    # persistent: the latent Gaussian has the OU's autocorrelation, and a joint at the median
    # draw (miss_occluded = 0.5) changes state between frames with probability arccos(rho) / pi
    from scipy.special import ndtri

    z = ndtri(np.clip(u, 1e-7, 1 - 1e-7))
    rho = np.exp(-1 / (0.3 * FPS))
    assert abs((z[1:] * z[:-1]).mean() / z.var() - rho) < 0.01
    missed = u < 0.5
    assert abs((missed[1:] != missed[:-1]).mean() - np.arccos(rho) / np.pi) < 0.01
    runs = run_lengths(missed)
    assert abs(runs.mean() - np.pi / np.arccos(rho)) < 0.5  # 9.5 frames (2 for draws anew each frame)


# ---------------------------------------------------------------------------- confidence
def test_confidence_correlates_with_minus_the_error_as_configured(walk):
    joints, cameras = walk
    for rho in (0.0, 0.5):
        config = DetectorConfig("c", jitter=0.3, confidence=0.5, confidence_sd=0.1, confidence_error_correlation=rho,
                                drift=DriftConfig(sd=0.4, correlation_time=0.3))
        track = simulate_track(config, joints, TC17, cameras, np.random.default_rng(0), FPS)
        conf, err = [], []
        for t in range(0, len(joints), 3):
            det = simulate_detections(joints[t], cameras, config, np.random.default_rng(t), track=track.frame(t))
            truth = np.stack([c.project(joints[t]).pixels for c in cameras])
            size = np.array([c.fy for c in cameras])[:, None] / np.stack([c.project(joints[t]).depth for c in cameras])
            size = size * np.array([JOINT_SIZE_M[n] for n in TC17])[None]
            ok = det.detected
            conf += det.confidence[ok].tolist()
            err += (np.linalg.norm(det.pixels - truth, axis=-1) / size)[ok].tolist()
        r = np.corrcoef(conf, err)[0, 1]
        assert abs(r + rho) < 0.05, (rho, r)


# ---------------------------------------------------------------------------- lures
def test_lures_put_a_limb_on_the_prop_for_their_event_length(walk):
    joints, cameras = walk
    prop = joints[0, TC17.index("RightHand")] + np.array([0.4, 0.3, 0.0])  # within reach of the walk's start
    lures = LureConfig(onset=0.002, mean_frames=20.0, joints=("RightHand", "LeftHand"), prop_reach=20.0)
    track, config = _track(walk, lures=lures, props=prop[None])
    e = track.lures
    lengths = e.stop - e.start
    assert len(lengths) > 30 and abs(lengths.mean() - 20.0) < 5
    np.testing.assert_allclose(e.point, np.broadcast_to(prop, e.point.shape))  # every event on the prop (reach 20 m)
    assert ((e.confidence >= 0.5) & (e.confidence <= 0.9)).all()
    seen = [i for i in range(len(lengths)) if cameras[int(e.view[i])].project(prop[None]).in_image[0]]
    assert len(seen) > 10
    for i in seen[:5]:
        t, v, j = int(e.start[i]), int(e.view[i]), int(e.joint[i])
        det = simulate_detections(joints[t], cameras, config, np.random.default_rng(0), track=track.frame(t))
        assert det.lured[v, j] and det.detected[v, j]
        np.testing.assert_allclose(det.pixels[v, j], cameras[v].project(prop[None]).pixels[0])
        assert det.confidence[v, j] == pytest.approx(e.confidence[i], abs=1e-6)
    before = simulate_detections(joints[0], cameras, config, np.random.default_rng(0), track=track.frame(int(e.stop[0])))
    assert (0 if before.lured is None else int(before.lured.sum())) == sum(1 for i in range(len(e.start)) if e.start[i] <= e.stop[0] < e.stop[i]
                                          and cameras[int(e.view[i])].project(prop[None]).in_image[0])
    clutter, _ = _track(walk, lures=dataclasses.replace(lures, prop_reach=0.0), props=prop[None])
    d = np.linalg.norm(clutter.lures.point - joints[clutter.lures.start, clutter.lures.joint], axis=-1)
    assert ((d >= 0.2 - 1e-9) & (d <= 0.6 + 1e-9)).all()  # clutter points near the joint


# ---------------------------------------------------------------------------- absent joints, presets
def test_absent_joints_are_not_reported(walk):
    joints, cameras = walk
    config = detector_preset("realistic")
    det = simulate_detections(joints[0], cameras, config, np.random.default_rng(0))
    assert "Spine1" not in det.joint_names and "Spine3" not in det.joint_names and len(det.joint_names) == 15
    assert det.pixels.shape == (8, 15, 2) and det.confidence.shape == (8, 15)
    from synthcap.vision.semantic import semantic_channels_from_detections

    channels = semantic_channels_from_detections(det, W, H, "groups", missing="abstain")
    assert channels.shape == (8, 5, H, W) and (channels[:, 0] < 1).any()  # the torso group from Hips, Neck, Head


def test_preset_files_keep_the_earlier_numbers_and_refuse_bad_keys(tmp_path):
    op = detector_preset("openpose_like")
    assert (op.jitter, op.swap_probability, op.miss_occluded, op.miss_visible, op.false_detections,
            op.false_confidence, op.confidence, op.confidence_sd) == (0.5, 0.03, 0.9, 0.01, 0.5, (0.05, 0.3), 0.8, 0.1)
    noisy = detector_preset("noisy")
    assert (noisy.sigma_scale, noisy.jitter, noisy.swap_probability, noisy.miss_occluded, noisy.miss_visible,
            noisy.false_detections, noisy.confidence, noisy.confidence_sd) == (1.5, 1.5, 0.15, 1.0, 0.08, 3.0, 0.6, 0.2)
    assert detector_preset("perfect") == DetectorConfig("perfect")
    assert not op.temporal and detector_preset("realistic").temporal
    bad = tmp_path / "bad.toml"
    bad.write_text("[drift]\nsd = -1.0\n")
    with pytest.raises(ConfigError, match=r"bad.toml: drift.sd must be >= 0"):
        load_detector_config(bad)
    bad.write_text("[swaps]\nonset = 0.1\nspeed = 2\n")
    with pytest.raises(ConfigError, match=r"bad.toml: unknown key\(s\) swaps.speed"):
        load_detector_config(bad)
    bad.write_text("[offsets]\nelbow = [10.0, 0.0, 5.0]\n")
    with pytest.raises(ConfigError, match="along-bone"):
        load_detector_config(bad)
    bad.write_text('absent = ["Tail"]\n')
    with pytest.raises(ConfigError, match="Tail"):
        load_detector_config(bad)
    with pytest.raises(ConfigError, match="unknown detector preset"):
        detector_preset("magic")


def test_a_stored_take_reproduces_the_synthesizers_realistic_detections(tmp_path):
    """Tri-CPM re-simulates the detections of a take file: the same as the synthesizer's
    (labels occlusion, the take's detector track and props)."""
    from synthcap.baselines.tri_cpm import TriCpmConfig, take_detections, tri_cpm_predictions
    from synthcap.data.hdf5_take import open_take, write_take
    from synthcap.random_streams import frame_rng
    from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
    from synthcap.vision.semantic import semantic_channels_from_detections

    spec = TakeSpec("r", "procedural:walk?seconds=3", seed=7, rig="totalcapture", width=120, height_px=68,
                    frames=(0, 24), occlusion="labels", store_labels=True, detector="realistic", occluders=1,
                    semantic_missing="abstain")
    path = tmp_path / "r.h5"
    with TakeSynthesizer(spec) as synth:
        write_take(path, synth)
        assert synth.info.attrs["props"] and len(synth.info.semantic_channels) == 5
        own = []
        for t in (0, 11, 23):
            frame = synth.render(t)
            track = synth._vision._track.frame(t)
            det = simulate_detections(synth.joints[t, [TC21.index(n) for n in TC17]], synth.scene.cameras,
                                      synth._vision.detector, frame_rng(spec.seed, "detector", t), frame["labels"],
                                      np.zeros(frame["labels"].shape, np.float32), TC17, tuple(synth.scene.segment_names),
                                      track=track)
            own.append(det)
            expected = semantic_channels_from_detections(det, spec.width, spec.height_px, "groups", missing="abstain")
            np.testing.assert_array_equal(synth.sample(t).semantic, expected)
    with open_take(path) as take:
        again = list(take_detections(take, TriCpmConfig()))
        points = tri_cpm_predictions(take, TriCpmConfig())
        held = tri_cpm_predictions(take, TriCpmConfig(fill_absent=False))
    # the synthesizer's detector has the take's semantic_sigma; pixels, confidences and misses do not depend on it
    for t, det in zip((0, 11, 23), own):
        np.testing.assert_array_equal(again[t].pixels, det.pixels)
        np.testing.assert_array_equal(again[t].confidence, det.confidence)
        np.testing.assert_array_equal(again[t].detected, det.detected)
    spine = [TC17.index("Spine1"), TC17.index("Spine3")]
    assert np.isnan(held[:, spine]).all() and np.isfinite(points[:, spine]).mean() > 0.5
    ok = np.isfinite(points[:, [0, 3]]).all(axis=(1, 2))
    from synthcap.vision.openpose import spine_fractions

    np.testing.assert_allclose(points[ok, spine[0]],
                               points[ok, 0] + spine_fractions()["Spine1"] * (points[ok, 3] - points[ok, 0]))
