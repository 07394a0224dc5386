"""TakeSynthesizer: the one frame-producing code path (real renders, IMUs, detector)."""

from __future__ import annotations

import numpy as np
import pytest

from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
from synthcap.errors import ConfigError, MotionFormatError
from synthcap.motion.joint_sets import TC17, TC21

SPEC = TakeSpec("t", "procedural:walk?seconds=3&seed=2", seed=11, rig="human36m", width=64, height_px=64,
                faults="studio", frames=(10, 30), occluders=1)


@pytest.fixture(scope="module")
def synth():
    with TakeSynthesizer(SPEC) as s:
        yield s


def test_spec_round_trips_through_json_dict():
    assert TakeSpec.from_dict(SPEC.to_dict()) == SPEC
    with pytest.raises(ConfigError, match="unknown keys.*colour"):
        TakeSpec.from_dict({**SPEC.to_dict(), "colour": 1})
    with pytest.raises(ConfigError, match="matte_source"):
        TakeSpec("x", "procedural:walk", 0, matte_source="magic")


def test_sample_shapes_and_info(synth):
    s = synth.sample(0)
    assert synth.num_frames == 20
    assert s.mattes.shape == (4, 64, 64) and s.mattes.dtype == np.float32
    assert s.semantic.shape == (4, 5, 64, 64)
    assert synth.info.semantic_channels == ("head_torso", "left_arm", "right_arm", "left_leg", "right_leg")
    assert s.imu_orientation.shape == (13, 4) and s.imu_valid.shape == (13,)
    assert s.joints.shape == (len(TC21), 3)
    assert np.isfinite(s.joint_set("tc17")).all()
    assert synth.info.imu_calibration is not None
    assert synth.info.attrs["spec"] == SPEC.to_dict()


def test_random_access_equals_sequential(synth):
    frames = list(synth.samples())
    again = synth.sample(7)
    assert np.array_equal(frames[7].mattes, again.mattes)
    assert np.array_equal(frames[7].semantic, again.semantic)
    assert not np.array_equal(frames[7].mattes, frames[12].mattes)


def test_streamed_samples_equal_the_fresh_ones_and_recycle_the_semantic_buffer(synth):
    fresh = [synth.sample(t).semantic for t in range(synth.num_frames)]
    streamed, buffers = [], set()
    for s in synth.stream_samples():
        streamed.append(s.semantic.copy())
        buffers.add(id(s.semantic))
    assert len(buffers) == 1  # one array, redrawn frame by frame
    for a, b in zip(fresh, streamed):
        np.testing.assert_array_equal(a, b)


def test_sparse_depth_readback_gives_the_full_depth_images_detections(synth):
    """sample() reads the depth at the joints' patches only; render() returns the full depth
    image: the detector's occlusion test, so the semantic channels, come out the same."""
    from synthcap.random_streams import frame_rng
    from synthcap.vision.detector2d import detector_preset, simulate_detections
    from synthcap.vision.semantic import semantic_channels_from_detections

    occluded = 0
    for t in (0, 9, 19):
        frame = synth.render(t)
        assert frame["depth"].shape == frame["labels"].shape
        det = simulate_detections(synth.joints[t, [TC21.index(n) for n in TC17]], synth.scene.cameras,
                                  detector_preset(SPEC.detector), frame_rng(SPEC.seed, "detector", t), frame["labels"],
                                  frame["depth"], TC17, tuple(synth.scene.segment_names))
        occluded += int(det.occluded.sum())
        expected = semantic_channels_from_detections(det, SPEC.width, SPEC.height_px, SPEC.semantic_mode)
        np.testing.assert_array_equal(synth.sample(t).semantic, expected)
    assert occluded > 0  # the depth test decided something


def test_projected_hips_lie_on_the_matte_and_the_semantic_torso(synth):
    s = synth.sample(10)
    hips = s.joints[TC21.index("Hips")]
    hits = []
    for v, cam in enumerate(synth.info.cameras):
        proj = cam.project(hips[None])
        if not proj.in_image[0]:
            continue
        u, w = np.rint(proj.pixels[0]).astype(int)
        hits.append(s.mattes[v, max(w - 1, 0):w + 2, max(u - 1, 0):u + 2].max())
    assert len(hits) >= 3 and np.median(hits) > 0.5


def test_joints_follow_the_frame_range(synth):
    from synthcap.synth.synthesis import tc21_positions
    from synthcap.motion.sources import load_motion

    full = tc21_positions(load_motion(SPEC.motion))[10:30]
    # The take is the cut placed in the capture volume (motion.placement): a turn about Z
    # and a horizontal shift, so heights and every distance between joints are kept.
    assert np.allclose(synth.joints[..., 2], full[..., 2])
    distances = lambda j: np.linalg.norm(j[:, :, None] - j[:, None], axis=-1)  # noqa: E731
    assert np.allclose(distances(synth.joints), distances(full))
    assert len(TC17) == 17


def test_bad_motion_source_raises_motion_format_error(tmp_path):
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT\n")
    with pytest.raises(MotionFormatError, match="broken.bvh"):
        TakeSynthesizer(TakeSpec("b", str(bad), 0, rig="human36m", width=32, height_px=32))


def test_semantic_missing_and_sigma_reach_the_frames(synth):
    """abstain: views that miss a joint group give the neutral 1 there instead of 0;
    semantic_sigma widens every belief (more pixels above half its peak)."""
    import dataclasses

    assert TakeSpec.from_dict({k: v for k, v in SPEC.to_dict().items()
                               if k not in ("semantic_missing", "semantic_sigma")}) == SPEC  # old specs
    base = synth.sample(5).semantic
    wide_spec = dataclasses.replace(SPEC, semantic_sigma=3.0, semantic_missing="abstain")
    assert TakeSpec.from_dict(wide_spec.to_dict()) == wide_spec
    with TakeSynthesizer(wide_spec) as s:
        wide = s.sample(5).semantic
    full = (wide == 1.0).all(axis=(2, 3))  # (V, C) abstaining view-channels
    drawn = ~full & (base.max(axis=(2, 3)) > 0.3)
    assert drawn.any()
    assert (wide[drawn] > 0.5 * wide[drawn].max(axis=(1, 2), keepdims=True)).sum() > \
        2 * (base[drawn] > 0.5 * base[drawn].max(axis=(1, 2), keepdims=True)).sum()
    assert (base.max(axis=(2, 3))[full] < 1.0).all()  # zero rule: no all-ones channel
    with pytest.raises(ConfigError, match="semantic_sigma"):
        TakeSpec("x", "procedural:walk", 0, semantic_sigma=0.0)
    with pytest.raises(ConfigError, match="abstain"):
        with TakeSynthesizer(dataclasses.replace(SPEC, semantic_mode="label", semantic_missing="abstain")):
            pass
