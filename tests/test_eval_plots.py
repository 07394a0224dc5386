"""Evaluation figures: a per-frame error plot (Fig. 10) and skeleton overlays on a rendered
view (Fig. 11) are written as PNGs with the skeleton colours at the projected joints."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from synthcap.data.sample import joint_indices
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
from synthcap.errors import InputFormatError
from synthcap.eval.plots import GT_COLOUR, joint_set_bones, method_colour, overlay_skeletons, plot_per_frame_errors, save_rgb_png
from synthcap.motion.joint_sets import TC16, TC17


@pytest.fixture(scope="module")
def frame():
    spec = TakeSpec("walk", "procedural:walk?seconds=3&seed=1", seed=3, rig="totalcapture", width=480, height_px=270,
                    detector="none", store_rgb=True)
    with TakeSynthesizer(spec) as synth:
        sample = synth.sample(40)
        return sample, synth.info.cameras


def read_rgb(path):
    return cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)


def test_bones_connect_each_joint_to_its_nearest_ancestor_in_the_set():
    bones = {(TC17[c], TC17[p]) for c, p in joint_set_bones("tc17")}
    assert len(bones) == 16
    assert ("Spine1", "Hips") in bones and ("RightArm", "Spine3") in bones and ("RightHand", "RightForeArm") in bones
    assert ("LeftArm", "Spine3") in bones and ("LeftFoot", "LeftLeg") in bones
    assert {(TC16[c], TC16[p]) for c, p in joint_set_bones("tc16")} >= {("Spine", "Hips"), ("Neck", "Spine")}


@pytest.mark.parametrize("background", ["rgb", "matte"])
def test_overlay_draws_each_skeleton_at_its_projected_joints(frame, tmp_path, background):
    sample, cameras = frame
    view = 1
    gt = sample.joints[joint_indices("tc17")]
    image = sample.rgb[view] if background == "rgb" else sample.mattes[view]
    base = image if background == "rgb" else np.repeat(np.round(image * 255).astype(np.uint8)[..., None], 3, -1)
    for name, joints, colour in (("GT", gt, GT_COLOUR), ("Tri-CPM", gt + [0.0, 0.0, 0.1], method_colour(0))):
        out = overlay_skeletons(image, cameras[view], {name: joints}, legend=False)
        written = read_rgb(save_rgb_png(tmp_path / f"overlay_{background}_{name}.png", out))
        np.testing.assert_array_equal(written, out)  # lossless PNG
        px = np.round(cameras[view].project(joints).pixels).astype(int)
        assert ((px >= 0) & (px < [480, 270])).all()
        drawn = written[px[:, 1], px[:, 0]].astype(int)
        assert (np.abs(drawn - np.array(colour)).max(axis=1) <= 10).all(), drawn
        changed = (written != base).any(-1).mean()
        assert 0.002 < changed < 0.05  # the skeleton, and the image everywhere else
    both = overlay_skeletons(image, cameras[view], {"GT": gt, "Tri-CPM": gt + [0.0, 0.0, 0.1]})
    save_rgb_png(tmp_path / f"overlay_{background}.png", both)


def test_cropped_overlay_zooms_onto_the_person(frame, tmp_path):
    sample, cameras = frame
    gt = sample.joints[joint_indices("tc17")]
    full = cameras[2].project(gt).pixels
    out = overlay_skeletons(sample.rgb[2], cameras[2], {"GT": gt}, crop_margin=0.2, out_height=360, legend=False)
    save_rgb_png(tmp_path / "crop.png", out)
    assert out.shape[0] == 360 and out.shape[1] < 480
    # joints map by the crop's scale: the skeleton spans about 360 / 1.4 rows
    span = np.ptp(full[:, 1]) * 360 / (np.ceil(full[:, 1].max() + 0.2 * np.ptp(full[:, 1])) - np.floor(full[:, 1].min() - 0.2 * np.ptp(full[:, 1])))
    assert 220 < span < 280
    green = (np.abs(out.astype(int) - GT_COLOUR).max(-1) <= 10)
    rows = np.flatnonzero(green.any(axis=1))
    assert rows.max() - rows.min() == pytest.approx(span, abs=12)


def test_overlay_checks_the_image_size(frame):
    sample, cameras = frame
    with pytest.raises(InputFormatError, match="Camera.scaled"):
        overlay_skeletons(sample.mattes[0][::2, ::2], cameras[0], {"GT": sample.joints[joint_indices("tc17")]})


def test_per_frame_plot_is_written_with_one_line_per_method(tmp_path):
    t = np.arange(120)
    errors = {"Tri-CPM": 60 + 20 * np.sin(t / 10), "Fusion": 30 + 5 * np.cos(t / 7)}
    errors["Tri-CPM"][50:55] = np.nan  # gaps are allowed
    path = plot_per_frame_errors(errors, tmp_path / "take_errors.png", "walk", fps=60)
    image = read_rgb(path)
    assert image.shape == (360, 1000, 3)
    for k in range(2):
        colour = np.array(method_colour(k))
        assert (np.abs(image.astype(int) - colour).max(axis=-1) < 30).sum() > 300  # the curve's pixels
    with pytest.raises(InputFormatError):
        plot_per_frame_errors({}, tmp_path / "none.png")
