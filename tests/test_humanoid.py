"""The MuJoCo humanoid: built from every shared rig and preset, labelled, person-sized, renderable."""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest
from dm_control import mjcf

from synthcap.body.cmu_humanoid import load_cmu_humanoid
from synthcap.body.humanoid import (
    NotStandingError,
    attach_humanoid,
    build_humanoid,
    build_humanoid_for_motion,
    geom_segment_labels,
    sanitize_names,
    standing_frame,
)
from synthcap.body.segments import SEGMENTS, classify, classify_by_proportions
from synthcap.body.shapes import PRESETS, fit_skeleton, load_body_shape, random_body_shape, random_height, scale_to_height
from synthcap.errors import ConfigError, SynthcapError
from synthcap.motion.bvh import load_bvh
from synthcap.motion.procedural import default_skeleton
from synthcap.motion.skeleton import Skeleton

MOCAP = Path(__file__).resolve().parents[1].parent / "shared" / "mocap"
RIGS = sorted(MOCAP.glob("*.bvh")) + sorted((MOCAP / "bandai1").glob("*.bvh"))[:2]


def vertical_extent(model: mujoco.MjModel, data: mujoco.MjData, geoms) -> tuple[float, float]:
    """World (bottom, top) z of capsules, ellipsoids, boxes and spheres, exactly."""
    lo, hi = np.inf, -np.inf
    for g in geoms:
        row = data.geom_xmat[g].reshape(3, 3)[2]
        size, kind = model.geom_size[g], model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            e = abs(row[2]) * size[1] + size[0]
        elif kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            e = np.sqrt(((row * size) ** 2).sum())
        elif kind == mujoco.mjtGeom.mjGEOM_BOX:
            e = (np.abs(row) * size).sum()
        else:
            e = size[0]
        lo, hi = min(lo, data.geom_xpos[g, 2] - e), max(hi, data.geom_xpos[g, 2] + e)
    return lo, hi


def check_body(humanoid, pose=None, head_top=True):
    sk = humanoid.skeleton
    model = humanoid.to_model()
    labels = geom_segment_labels(model)
    assert np.all(labels > 0), "every geom of the humanoid carries a segment label"
    assert set(labels) == set(range(1, len(SEGMENTS) + 1)), "labels cover all 16 segments"
    n_ball = int(np.sum(model.jnt_type == mujoco.mjtJoint.mjJNT_BALL))
    assert n_ball == int((~sk.is_end_site).sum()) - 1
    assert model.nsite == sk.num_joints
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    data = mujoco.MjData(model)
    if pose is not None:
        data.qpos[3:7] = pose[0]
        data.qpos[7:] = pose[~sk.is_end_site][1:].ravel()
    mujoco.mj_kinematics(model, data)
    lo, hi = vertical_extent(model, data, range(model.ngeom))
    z = data.site_xpos[:, 2]
    skeleton_height = z.max() - z.min()
    # rigs without a head-top site end at the skull joint: the head geom rightly rises above it
    allowance = 0.0 if head_top else 2.2 * humanoid.shape.head_height * skeleton_height / humanoid.shape.reference_height
    assert 0.95 * skeleton_height <= hi - lo <= 1.10 * skeleton_height + allowance
    return model


@pytest.mark.parametrize("preset", PRESETS)
def test_presets_build_person_sized_bodies(preset):
    shape = load_body_shape(preset)
    sk = fit_skeleton(default_skeleton(), shape)
    assert sk.height() == pytest.approx(shape.suggested_height)
    humanoid = build_humanoid(sk, shape)
    assert humanoid.classification.method == "name_table:totalcapture"
    check_body(humanoid)


@pytest.mark.parametrize("path", RIGS, ids=lambda p: p.name)
def test_every_shared_rig_builds(path):
    motion = load_bvh(path)
    humanoid = build_humanoid_for_motion(motion, "male")
    pose = None if path.parent == MOCAP else motion.rotations[standing_frame(motion)]
    assert humanoid.classification.method.startswith("name_table:")
    ends = motion.skeleton.is_end_site
    head_top = bool(np.any(np.linalg.norm(motion.skeleton.offsets[ends], axis=1)[
        [humanoid.joint_segments[j] == "head" for j in np.flatnonzero(ends)]] > 0.03))  # fmt: skip
    check_body(humanoid, pose, head_top)


def test_non_standing_rest_pose_is_refused_with_advice():
    motion = load_bvh(RIGS[-1])  # Bandai: identity rotations lay every bone along X
    with pytest.raises(NotStandingError, match="not standing.*pose="):
        build_humanoid(motion.skeleton)
    assert isinstance(NotStandingError("x"), SynthcapError)
    with pytest.raises(SynthcapError, match=r"layout pose must be \(26, 4\)"):
        build_humanoid(motion.skeleton, pose=motion.rotations[0, :5])


def test_zero_length_bone_chains_build():
    names = ("root", "zero1", "zero2", "Hips", "Spine", "Head", "Head_End")
    offsets = np.array([[0, 0, 1.0], [0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0.3], [0, 0, 0.35], [0, 0, 0.2]])
    sk = Skeleton(names, np.array([-1, 0, 1, 2, 3, 4, 5]), offsets, np.array([0, 0, 0, 0, 0, 0, 1], bool))
    model = build_humanoid(sk).to_model()
    assert model.nbody == 1 + 6 and np.all(geom_segment_labels(model) > 0)


def test_names_are_sanitised_and_unique():
    assert sanitize_names(("mixamorig:Hips", "a/b", "a_b", "x y")) == ("mixamorig_Hips", "a_b", "a_b_2", "x_y")


def test_random_body_shapes_are_seeded():
    base = load_body_shape("female")
    a = random_body_shape(base, np.random.default_rng(3))
    b = random_body_shape(base, np.random.default_rng(3))
    c = random_body_shape(base, np.random.default_rng(4))
    assert a == b and a != c and a.name == "female~random"
    ratio = a.thigh_radius / base.thigh_radius
    assert 0.6 <= ratio <= 1.6 and ratio != 1.0
    sk = default_skeleton()
    xml_a = build_humanoid(sk, random_body_shape(base, np.random.default_rng(9))).mjcf_root.to_xml_string()
    xml_b = build_humanoid(sk, random_body_shape(base, np.random.default_rng(9))).mjcf_root.to_xml_string()
    assert xml_a == xml_b and xml_a != build_humanoid(sk, base).mjcf_root.to_xml_string()
    h = random_height(base, np.random.default_rng(3))
    assert h == random_height(base, np.random.default_rng(3)) and 1.4 < h < 1.9
    assert scale_to_height(default_skeleton(), h).height() == pytest.approx(h)


def test_bad_body_shape_files_name_file_and_key(tmp_path):
    text = (Path(__file__).resolve().parents[1] / "sim_assets" / "bodies" / "male.toml").read_text()
    missing = tmp_path / "missing.toml"
    missing.write_text(text.replace("thigh_radius = 0.080\n", ""))
    with pytest.raises(ConfigError, match=r"missing\.toml.*thigh_radius"):
        load_body_shape(missing)
    negative = tmp_path / "negative.toml"
    negative.write_text(text.replace("shin_radius = 0.055", "shin_radius = -0.05"))
    with pytest.raises(ConfigError, match=r"negative\.toml.*shin_radius"):
        load_body_shape(negative)
    with pytest.raises(ConfigError, match="unknown body shape .giant.; shipped: child, female, heavy, male"):
        load_body_shape("giant")


@pytest.mark.parametrize("path", [None, *RIGS], ids=lambda p: "default" if p is None else p.name)
def test_proportion_fallback_agrees_with_name_tables(path):
    """Without a name table, segments from tree shape and bone lengths match the table's."""
    if path is None:
        sk, positions = default_skeleton(), None
    else:
        motion = load_bvh(path)
        sk = motion.skeleton
        positions = motion.global_transforms()[0][standing_frame(motion)] if path.parent != MOCAP else None
    by_table = classify(sk, positions=positions).segments
    by_shape = classify_by_proportions(sk, positions).segments
    agree = np.mean([a == b for a, b in zip(by_table, by_shape)])
    assert agree >= 0.9, [(n, a, b) for n, a, b in zip(sk.names, by_table, by_shape) if a != b]


def test_attached_humanoid_labels_only_its_geoms():
    humanoid = build_humanoid(default_skeleton())
    scene = mjcf.RootElement(model="scene")
    scene.worldbody.add("geom", name="floor", type="plane", size=[5, 5, 0.1])
    prop = scene.worldbody.add("body", name="prop", pos=[1, 0, 0.5])
    prop.add("geom", name="box", type="box", size=[0.1, 0.1, 0.1])
    attach_humanoid(scene, humanoid)
    model = mujoco.MjModel.from_xml_string(scene.to_xml_string())
    labels = geom_segment_labels(model, "humanoid/")
    names = [model.geom(g).name for g in range(model.ngeom)]
    assert labels[names.index("floor")] == 0 and labels[names.index("box")] == 0
    assert np.all(labels[[n.startswith("humanoid/") for n in names]] > 0)


def test_cmu_humanoid_is_tagged_by_segment():
    humanoid = load_cmu_humanoid()
    model = humanoid.to_model()
    labels = geom_segment_labels(model)
    assert np.all(labels > 0) and set(labels) == set(range(1, 17))
    assert model.ncam == 0 and np.all(model.geom_contype == 0)
    seg = dict(zip(humanoid.skeleton.names, humanoid.joint_segments))
    assert seg["lfemur"] == "left_thigh" and seg["rradius"] == "right_forearm" and seg["lhipjoint"] == "pelvis"
    assert seg["thorax"] == "torso" and seg["head"] == "head" and seg["rtoes"] == "right_foot"


def test_front_render_shows_every_segment(tmp_path):
    """Segmentation render of the T-pose from the front: a person-shaped silhouette with all parts."""
    humanoid = build_humanoid(default_skeleton())
    fwd = humanoid.classification.forward
    scene = mjcf.RootElement(model="scene")
    left = np.cross([0, 0, 1], fwd)
    scene.worldbody.add("camera", name="front", pos=fwd * 3.5 + [0, 0, 1.0], xyaxes=np.r_[left, 0, 0, 1], fovy=45)
    attach_humanoid(scene, humanoid)
    model = mujoco.MjModel.from_xml_string(scene.to_xml_string())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    labels = geom_segment_labels(model, "humanoid/")
    with mujoco.Renderer(model, 240, 320) as renderer:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera="front")
        seg = renderer.render()
    geom_ids = np.where(seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM, seg[..., 0], -1)
    part = np.where(geom_ids >= 0, labels[np.clip(geom_ids, 0, None)], 0)
    assert set(np.unique(part)) == set(range(17))
    rows, cols = np.nonzero(part)
    height, width = np.ptp(rows), np.ptp(cols)
    assert 0.8 < width / height < 1.2, "T-pose: arm span about the height"
    torso_cols = np.nonzero(part == SEGMENTS.index("torso") + 1)[1]
    assert np.ptp(torso_cols) > 0.15 * width, "a real torso volume, not a stick"
