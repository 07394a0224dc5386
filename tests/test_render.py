"""Multi-view rendering: soft mattes, part labels, RGB over clean plates, depth, distortion,
invisible views, context lifetime, determinism. Real scenes: the default TC21 humanoid
walking (procedural motion) in the TotalCapture-like rig, at small resolutions."""

from __future__ import annotations

import dataclasses

import cv2
import mujoco
import numpy as np
import pytest

from synthcap.body.humanoid import build_humanoid
from synthcap.cameras import Camera, load_rig
from synthcap.errors import ConfigError
from synthcap.motion.procedural import default_motion, default_skeleton
from synthcap.render import MultiViewRenderer, Prop, RenderConfig, SceneConfig, build_scene, read_plate
from synthcap.render.scene import HUMAN_PREFIX
from synthcap.replay import KinematicReplay

W, H = 192, 108
ALL = ("matte", "labels", "rgb", "depth")


@pytest.fixture(scope="module")
def humanoid():
    return build_humanoid(default_skeleton())


@pytest.fixture(scope="module")
def motion():
    return default_motion("walk", 3.0, 0)


@pytest.fixture(scope="module")
def scene(humanoid):
    return build_scene(humanoid, load_rig("totalcapture", W, H))


def _posed(scene, motion, t=45):
    data = mujoco.MjData(scene.model)
    KinematicReplay(scene.model, scene.humanoid, prefix=HUMAN_PREFIX).set_frame(data, motion, t)
    return data


@pytest.fixture(scope="module")
def frame(scene, motion):
    data = _posed(scene, motion)
    with MultiViewRenderer(scene.model, scene.cameras, scene.geom_labels, RenderConfig(W, H)) as r:
        out = r.render(data, ALL)
        out["clean_plates"] = r.clean_plates(data)
    return out


def _joint_sites(scene, data):
    """World positions (J, 3) of the humanoid's joint sites (End Sites excluded)."""
    h = scene.humanoid
    names = [n for n, end in zip(h.site_names, h.skeleton.is_end_site) if not end]
    ids = [mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_SITE, HUMAN_PREFIX + n) for n in names]
    assert min(ids) >= 0
    return data.site_xpos[ids].copy()


def test_output_shapes_and_types(frame, scene):
    V = len(scene.cameras)
    assert frame["matte"].shape == (V, H, W) and frame["matte"].dtype == np.float32
    assert frame["labels"].shape == (V, H, W) and frame["labels"].dtype == np.uint8
    assert frame["rgb"].shape == (V, H, W, 3) and frame["rgb"].dtype == np.uint8
    assert frame["depth"].shape == (V, H, W) and frame["depth"].dtype == np.float32
    assert frame["visible"].all() and (frame["foreground_pixels"] > 20).all()


def test_matte_is_a_soft_occupancy(humanoid, motion):
    """2x2-supersampled mattes agree with a 4x4 reference: solid inside, 0 outside, soft edges."""
    sc = build_scene(humanoid, load_rig("totalcapture", 480, 270))
    data = _posed(sc, motion)
    mattes = {}
    for s, distort in ((2, False), (4, False), (2, True)):
        config = RenderConfig(480, 270, supersample=s, distort=distort)
        with MultiViewRenderer(sc.model, sc.cameras, sc.geom_labels, config) as r:
            mattes[s, distort] = r.render(data, ("matte",))["matte"]
    m2, ref = mattes[2, False], mattes[4, False]
    assert set(np.unique(m2).tolist()) == {0.0, 0.25, 0.5, 0.75, 1.0}  # coverage of 2 x 2 samples
    k = np.ones((3, 3), np.uint8)
    for v in range(len(sc.cameras)):
        edge = (m2[v] > 0) & (m2[v] < 1)
        assert edge.sum() > 50, "anti-aliased edge pixels strictly between 0 and 1"
        solid = cv2.erode((ref[v] == 1).astype(np.uint8), k) > 0
        assert solid.sum() > 100 and (m2[v][solid] == 1).all()
        outside = cv2.dilate((ref[v] > 0).astype(np.uint8), k) == 0
        assert (m2[v][outside] == 0).all()
        partial = edge | ((ref[v] > 0) & (ref[v] < 1))
        err = np.abs(m2[v] - ref[v])[partial]
        assert err.mean() < 0.15 and err.max() <= 0.75
    np.testing.assert_allclose(m2.sum(axis=(1, 2)), ref.sum(axis=(1, 2)), rtol=0.02)
    # After the k1 warp (linear interpolation) the matte stays a soft occupancy in [0, 1].
    md = mattes[2, True]
    assert md.min() == 0.0 and md.max() == 1.0
    for v in range(len(sc.cameras)):
        assert ((md[v] > 0) & (md[v] < 1)).sum() > 50 and (md[v] == 1).sum() > 100


def test_far_background_is_zero(frame, scene, motion):
    data = _posed(scene, motion)
    joints = _joint_sites(scene, data)
    for cam, m in zip(scene.cameras, frame["matte"]):
        uv = cam.project(joints).pixels
        lo, hi = uv.min(0), uv.max(0)
        margin = 0.5 * (hi - lo).max() + 4
        v, u = np.mgrid[0:H, 0:W]
        far = (u < lo[0] - margin) | (u > hi[0] + margin) | (v < lo[1] - margin) | (v > hi[1] + margin)
        assert far.sum() > 0.5 * H * W and m[far].max() == 0.0


def test_labels_cover_the_matte(scene, motion, frame):
    data = _posed(scene, motion)
    with MultiViewRenderer(scene.model, scene.cameras, scene.geom_labels, RenderConfig(W, H, distort=False)) as r:
        pinhole = r.render(data, ("matte", "labels"))
    # Pinhole: the label sample is one of the matte's samples, so both directions are exact.
    m, lab = pinhole["matte"], pinhole["labels"]
    assert (lab[m > 0.99] > 0).all()
    assert (m[lab > 0] > 0).all()
    # Distorted (linear matte, nearest labels): mostly.
    m, lab = frame["matte"], frame["labels"]
    assert (lab[m > 0.99] > 0).mean() > 0.99
    assert (m[lab > 0] > 0).mean() > 0.99


def test_labels_are_humanoid_segments(frame, scene):
    present = set(np.unique(frame["labels"]).tolist())
    allowed = {0} | set(np.unique(scene.geom_labels[scene.geom_labels > 0]).tolist())
    assert present <= allowed
    assert max(present) <= len(scene.segment_names)
    assert len(present) >= 12  # a walking person shows most of the 16 parts in 8 views


def test_floor_and_props_are_not_foreground(humanoid, motion):
    cams = load_rig("totalcapture", W, H)
    cam = cams[0]
    bare = build_scene(humanoid, cams)
    data = _posed(bare, motion)
    hips = _joint_sites(bare, data)[0]
    # A crate between camera 1 and the person hides the lower body.
    spot = 0.3 * cam.centre + 0.7 * hips
    crate = Prop("crate", "box", (0.3, 0.3, 0.45), (float(spot[0]), float(spot[1]), 0.45), (0.8, 0.2, 0.1, 1.0))
    props = build_scene(humanoid, cams, SceneConfig(props=(crate,)))
    config = RenderConfig(W, H)
    with MultiViewRenderer(bare.model, bare.cameras, bare.geom_labels, config) as r:
        without = r.render(data, ("matte", "labels"))
    data_p = _posed(props, motion)
    with MultiViewRenderer(props.model, props.cameras, props.geom_labels, config) as r:
        with_prop = r.render(data_p, ("matte", "labels", "rgb"))
    # The floor fills the lower image but is never foreground.
    assert (without["matte"] > 0).mean(axis=(1, 2)).max() < 0.1
    crate_px = np.round(cam.project(np.array(crate.pos)).pixels).astype(int)
    u, v = crate_px
    assert with_prop["matte"][0, v, u] == 0.0 and with_prop["labels"][0, v, u] == 0
    assert with_prop["rgb"][0, v, u, 0] > with_prop["rgb"][0, v, u, 2] + 30  # the red crate is drawn
    assert with_prop["foreground_pixels"][0] < 0.8 * without["foreground_pixels"][0]
    np.testing.assert_array_equal(with_prop["foreground_pixels"][2:6], without["foreground_pixels"][2:6])


def test_projected_joints_fall_on_the_body(frame, scene, motion):
    data = _posed(scene, motion)
    joints = _joint_sites(scene, data)
    for cam, lab in zip(scene.cameras, frame["labels"]):
        proj = cam.project(joints)
        assert proj.in_image.all()
        body = cv2.dilate((lab > 0).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        uv = np.round(proj.pixels).astype(int)
        assert body[uv[:, 1], uv[:, 0]].all(), f"{cam.name}: joints off the rendered body"


def test_distortion_moves_the_matte_like_the_camera_model(humanoid, motion):
    """The distorted matte's centroid is where Camera.project (with k1) maps the pinhole matte."""
    base = load_rig("totalcapture", W, H)[0]
    probe = build_scene(humanoid, [base])
    hips = _joint_sites(probe, _posed(probe, motion))[0]
    # Aim 2.5 m beside the person so it sits far off the optical axis, where k1 moves it most.
    cam = Camera.look_at("side", base.centre, hips + [2.5, 0.0, 0.0], fx=base.fx, fy=base.fy, cx=base.cx,
                         cy=base.cy, width=W, height=H, k1=-0.2)  # fmt: skip
    sc = build_scene(humanoid, [cam])
    data = _posed(sc, motion)
    out = {}
    for distort in (False, True):
        with MultiViewRenderer(sc.model, sc.cameras, sc.geom_labels, RenderConfig(W, H, distort=distort)) as r:
            out[distort] = r.render(data, ("matte",))["matte"][0]
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    pin = out[False]
    rays = cam.backproject(np.stack([u, v], -1).reshape(-1, 2), np.ones(H * W), distort=False)
    moved = cam.project(rays).pixels.reshape(H, W, 2)
    expected = (pin[..., None] * moved).sum((0, 1)) / pin.sum()
    dist = out[True]
    centroid = np.array([(dist * u).sum(), (dist * v).sum()]) / dist.sum()
    pinhole_centroid = np.array([(pin * u).sum(), (pin * v).sum()]) / pin.sum()
    assert np.linalg.norm(centroid - pinhole_centroid) > 2.0
    assert np.linalg.norm(centroid - expected) < 0.3


def test_clean_plate_equals_rgb_off_the_person(frame):
    rgb, plate, m = frame["rgb"].astype(int), frame["clean_plates"].astype(int), frame["matte"]
    off = m == 0
    assert np.abs(rgb - plate)[off].max() <= 1
    on = m == 1
    assert (np.abs(rgb - plate).sum(-1)[on] > 10).mean() > 0.8  # the person is drawn on top


def test_depth_of_floor_and_body(frame, scene, motion):
    data = _posed(scene, motion)
    cam = scene.cameras[0]
    depth, m = frame["depth"][0], frame["matte"][0]
    # Floor pixels in the lower image: depth = the camera z of the ray's floor intersection.
    pixels = np.array([[u, v] for v in range(H - 25, H - 5, 5) for u in range(20, W - 20, 15)], float)
    assert (m[pixels[:, 1].astype(int), pixels[:, 0].astype(int)] == 0).all()
    centre = cam.centre
    ray_pts = cam.backproject(pixels, np.ones(len(pixels)))
    t = -centre[2] / (ray_pts[:, 2] - centre[2])  # depth 1 * t reaches z = 0
    got = depth[pixels[:, 1].astype(int), pixels[:, 0].astype(int)]
    np.testing.assert_allclose(got, t, rtol=0.02)
    hips = _joint_sites(scene, data)[0]
    u, v = np.round(cam.project(hips).pixels).astype(int)
    z_hips = cam.project(hips).depth
    assert z_hips - 0.3 < depth[v, u] < z_hips


@pytest.mark.parametrize("supersample", [1, 2, 3])
def test_depth_at_equals_the_depth_channel(humanoid, scene, motion, supersample):
    """The sparse readback gives the full depth channel's values bit for bit, on the body,
    the floor, props, and the distorted corners that lie outside the pinhole image."""
    props = (Prop("crate", "box", (0.3, 0.3, 0.5), (1.0, 0.5, 0.5)),)
    scn = build_scene(humanoid, load_rig("totalcapture", W, H), SceneConfig(props=props))
    data = _posed(scn, motion)
    rng = np.random.default_rng(0)
    V = len(scn.cameras)
    view = rng.integers(V, size=(50, 9))
    row, col = rng.integers(H, size=(50, 9)), rng.integers(W, size=(50, 9))
    corners = (np.arange(V)[:, None], np.zeros((V, 1), int), np.zeros((V, 1), int))
    with MultiViewRenderer(scn.model, scn.cameras, scn.geom_labels, RenderConfig(W, H, supersample)) as r:
        full = r.render(data, ("matte", "depth", "rgb"), depth_at=(view, row, col))
        sparse = r.render(data, ("matte",), depth_at=(view, row, col))
        corner = r.render(data, ("matte", "depth"), depth_at=corners)
    assert sparse["depth_at"].shape == (50, 9) and sparse["depth_at"].dtype == np.float32
    np.testing.assert_array_equal(sparse["depth_at"], full["depth"][view, row, col])
    np.testing.assert_array_equal(full["depth_at"], full["depth"][view, row, col])
    assert np.isfinite(sparse["depth_at"]).mean() > 0.5  # the floor and backdrop are everywhere
    assert (corner["depth"][:, 0, 0] == 0).sum() >= 2  # strong k1 < 0: some corners have no pinhole source
    np.testing.assert_array_equal(corner["depth_at"], corner["depth"][:, :1, :1].reshape(V, 1))
    if supersample == 2:
        with MultiViewRenderer(scn.model, scn.cameras, scn.geom_labels, RenderConfig(W, H)) as r:
            with pytest.raises(ConfigError, match="depth_at: row indices"):
                r.render(data, ("matte",), depth_at=(view, row + H, col))


def test_camera_that_sees_nothing_is_recorded(humanoid, motion):
    cams = load_rig("totalcapture", W, H)[:2]
    away = Camera.look_at("away", (0.0, -4.5, 2.0), (0.0, -8.0, 2.5), fx=200, fy=200, cx=W / 2 - 0.5,
                          cy=H / 2 - 0.5, width=W, height=H)  # fmt: skip
    sc = build_scene(humanoid, [*cams, away])
    data = _posed(sc, motion)
    with MultiViewRenderer(sc.model, sc.cameras, sc.geom_labels, RenderConfig(W, H)) as r:
        out = r.render(data, ALL)
    assert out["visible"].tolist() == [True, True, False]
    assert out["foreground_pixels"][2] == 0 and out["matte"][2].max() == 0 and out["labels"][2].max() == 0
    assert out["rgb"][2].max() > 0  # the wall is still drawn


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


def test_no_leak_over_hundreds_of_renders(scene, motion):
    qpos = KinematicReplay(scene.model, scene.humanoid, prefix=HUMAN_PREFIX).qpos(motion)
    data = mujoco.MjData(scene.model)
    cams = scene.cameras[:2]
    # Keeping every output alive would add 300 x 207 kB = 62 MB: well above the bound.
    with MultiViewRenderer(scene.model, cams, scene.geom_labels, RenderConfig(W, H)) as r:
        for t in range(30):
            data.qpos[:] = qpos[t]
            mujoco.mj_kinematics(scene.model, data)
            r.render(data, ("matte", "labels"))
        before = _rss_bytes()
        for t in range(300):
            data.qpos[:] = qpos[t % len(qpos)]
            mujoco.mj_kinematics(scene.model, data)
            r.render(data, ("matte", "labels"))
        grown = _rss_bytes() - before
    assert grown < 20e6, f"RSS grew by {grown / 1e6:.1f} MB over 300 renders"
    # Opening and closing renderers (GL context + 1920x540 framebuffers, several MB each)
    # does not accumulate either.
    big = RenderConfig(480, 270)
    for _ in range(3):
        MultiViewRenderer(scene.model, cams, scene.geom_labels, big).close()
    before = _rss_bytes()
    for _ in range(15):
        with MultiViewRenderer(scene.model, cams, scene.geom_labels, big) as r:
            r.render(data)
    assert _rss_bytes() - before < 30e6
    with pytest.raises(RuntimeError):
        r.render(data)


def test_same_seed_same_rgb_other_seed_other_clothes(humanoid, motion):
    cams = load_rig("totalcapture", 96, 54)[:2]
    images = []
    for seed in (3, 3, 4):
        sc = build_scene(humanoid, cams, SceneConfig(appearance_seed=seed))
        with MultiViewRenderer(sc.model, sc.cameras, sc.geom_labels, RenderConfig(96, 54)) as r:
            images.append(r.render(_posed(sc, motion), ("rgb", "matte")))
    np.testing.assert_array_equal(images[0]["rgb"], images[1]["rgb"])
    on = images[0]["matte"] == 1
    assert np.abs(images[0]["rgb"].astype(int) - images[2]["rgb"].astype(int))[on].mean() > 5


def test_outdoor_plate_renders(humanoid, motion):
    sc = build_scene(humanoid, load_rig("outdoor", 96, 54), SceneConfig(plate="outdoor"))
    with MultiViewRenderer(sc.model, sc.cameras, sc.geom_labels, RenderConfig(96, 54)) as r:
        out = r.render(_posed(sc, motion), ("rgb", "matte"))
    top = out["rgb"][:, :3].reshape(-1, 3).mean(0)
    assert top[2] > top[0] + 20  # blue sky at the top of every view
    assert out["visible"].all()


def test_bad_input_is_reported(scene, tmp_path):
    with MultiViewRenderer(scene.model, scene.cameras[:1], scene.geom_labels, RenderConfig(32, 18)) as r:
        with pytest.raises(ValueError, match="unknown channels"):
            r.render(mujoco.MjData(scene.model), ("matte", "normals"))
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[[textures]]\nname = "t"\nkind = "marble"\nsize = 8\n')
    with pytest.raises(ConfigError, match=r"bad\.toml: textures\[0\]\.kind must be one of noise, tiles, curtain"):
        read_plate(bad)
    bad.write_text(
        '[[textures]]\nname = "t"\nkind = "noise"\nsize = 8\nbase = [1, 1]\naccent = [0, 0, 0]\nperiod = 4\n'
    )
    with pytest.raises(ConfigError, match=r"bad\.toml: textures\[0\]\.base must have 3 values"):
        read_plate(bad)
    with pytest.raises(ConfigError, match="unknown plate 'moonbase'; shipped: outdoor, studio"):
        read_plate("moonbase")
    other = Camera.look_at("nowhere", (0, -4, 2), (0, 0, 1), fx=50, fy=50, cx=15.5, cy=8.5, width=32, height=18)
    with pytest.raises(ConfigError, match="'nowhere' is not in the model"):
        MultiViewRenderer(scene.model, [other], scene.geom_labels, RenderConfig(32, 18))
    moved = dataclasses.replace(scene.cameras[0], t=scene.cameras[0].t + np.array([0.1, 0.0, 0.0]))
    with pytest.raises(ConfigError, match="'cam1' in the model is not the calibrated camera given: position"):
        MultiViewRenderer(scene.model, [moved], scene.geom_labels, RenderConfig(32, 18))
    with pytest.raises(ConfigError, match="aspect ratio"):
        MultiViewRenderer(scene.model, scene.cameras[:1], scene.geom_labels, RenderConfig(32, 32))
    with pytest.raises(ConfigError, match="supersample"):
        RenderConfig(supersample=0)
    with pytest.raises(ConfigError, match="camera names must be unique"):
        build_scene(scene.humanoid, [scene.cameras[0], scene.cameras[0]])
    with pytest.raises(ConfigError, match="prop 'rock': type"):
        build_scene(scene.humanoid, scene.cameras[:1], SceneConfig(props=(Prop("rock", "torus", (1.0,), (0, 0, 0)),)))


def test_shipped_plates_and_their_textures_are_seeded():
    from synthcap.render.plates import available_plates, texture_image

    assert {"studio", "outdoor"} <= set(available_plates())
    for name in ("studio", "outdoor"):
        spec = read_plate(name)
        assert spec.geoms and spec.textures and spec.lights
        for tex in spec.textures:
            a = texture_image(tex, np.random.default_rng(7))
            b = texture_image(tex, np.random.default_rng(7))
            c = texture_image(tex, np.random.default_rng(8))
            assert a.shape == (tex.size, tex.size, 3) and a.dtype == np.uint8
            np.testing.assert_array_equal(a, b)
            assert not np.array_equal(a, c) and a.std() > 1.0
