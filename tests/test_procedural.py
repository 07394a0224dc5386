"""The built-in procedural motions: skeleton, joint limits, T-pose, ROM, walking, random.

Everything is measured on the generated Motion through plain numpy forward kinematics;
stance, contact and heading are detected from the motion itself, not from the generator.
"""

from __future__ import annotations

import numpy as np

from synthcap.motion.tpose import prepend_tpose
import pytest

from synthcap.errors import ConfigError
from synthcap.motion.joint_sets import TC21
from synthcap.motion.procedural import (
    JOINT_LIMITS,
    anatomical_to_local,
    default_motion,
    default_skeleton,
    limit_violations,
    local_to_anatomical,
    random_motion,
    range_of_motion,
    tpose,
    walking,
)
from synthcap.motion.procedural import plausibility as P
from synthcap.motion.skeleton import Motion, Skeleton

FLOOR_TOL = 0.01  # m, lowest point never below -1 cm
LEG_TOL = 0.005  # m, leg capsules may touch by 5 mm at most
CONTACT = 3e-4  # m, "on the floor" for stance detection
# small accessory movements the ROM take leaves alone: clavicle axial rotation, carrying
# angle, wrist twist, knee varus and tibial rotation
NOT_EXERCISED = {("Shoulder", 2), ("ForeArm", 1), ("Hand", 2), ("Leg", 1), ("Leg", 2)}


@pytest.fixture(scope="module")
def walk() -> Motion:
    return walking(10.0, speed=1.3, turn_degrees=90.0, seed=0)


@pytest.fixture(scope="module")
def rom() -> Motion:
    return range_of_motion(seed=0)


@pytest.fixture(scope="module")
def rand() -> Motion:
    return random_motion(12.0, seed=3)


# --- skeleton -------------------------------------------------------------------------


@pytest.mark.parametrize("height", [1.75, 1.6, 1.9])
def test_skeleton_is_tc21_first_with_end_sites_and_height(height: float) -> None:
    sk = default_skeleton(height)
    assert sk.names[:21] == TC21 and sk.num_joints > 21
    assert not sk.is_end_site[:21].any() and sk.is_end_site[21:].all()
    for end in ("HeadTop_End", "RightHand_End", "LeftHand_End", "RightToe_End", "LeftToe_End"):
        assert end in sk.names
    assert abs(sk.height() - height) < 0.01
    rest = sk.rest_positions()
    assert abs(rest[:, 2].min()) < 1e-9  # toes on the floor
    assert abs(rest[sk.index("HeadTop_End"), 2] - height) < 0.01


def test_skeleton_sidedness_facing_and_t_pose() -> None:
    sk = default_skeleton()
    rest = sk.rest_positions()
    for name in TC21:
        x = rest[sk.index(name), 0]
        if name.startswith("Left"):
            assert x > 0.01, name  # the subject's left is +X
        elif name.startswith("Right"):
            assert x < -0.01, name
    for side in ("Left", "Right"):  # toes point forward, -Y
        assert rest[sk.index(f"{side}Toe_End"), 1] < rest[sk.index(f"{side}Foot"), 1] - 0.1
        arm = rest[[sk.index(f"{side}{n}") for n in ("Arm", "ForeArm", "Hand", "Hand_End")]]
        assert np.ptp(arm[:, 2]) < 1e-9  # T-pose: horizontal arm
    span = rest[sk.index("LeftHand_End"), 0] - rest[sk.index("RightHand_End"), 0]
    assert 0.95 < span / sk.height() < 1.2
    assert rest[sk.index("RightUpLeg"), 2] / sk.height() == pytest.approx(0.53, abs=0.01)  # Winter


def test_bad_height_and_non_tc21_skeleton_are_rejected() -> None:
    with pytest.raises(ConfigError, match="height"):
        default_skeleton(7.0)
    sk = default_skeleton()
    names = ("Pelvis",) + sk.names[1:]
    other = Skeleton(names, sk.parents, sk.offsets, sk.is_end_site)
    with pytest.raises(ConfigError, match="joint 0 is 'Pelvis', expected 'Hips'"):
        walking(4.0, skeleton=other)


# --- limits ---------------------------------------------------------------------------


def test_anatomical_angles_round_trip_inside_limits() -> None:
    rng = np.random.default_rng(0)
    lo = np.array([JOINT_LIMITS[n].lo for n in TC21])
    hi = np.array([JOINT_LIMITS[n].hi for n in TC21])
    lo[0, 0], hi[0, 0] = -3.1, 3.1
    ang = rng.uniform(lo, hi, (200, 21, 3))
    back = local_to_anatomical(anatomical_to_local(ang))
    np.testing.assert_allclose(back, ang, atol=1e-9)


def test_left_and_right_angles_mean_mirror_image_movements() -> None:
    sk = default_skeleton()
    ang = np.zeros((1, 21, 3))
    rng = np.random.default_rng(1)
    for part in ("Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot"):
        lim = JOINT_LIMITS[f"Right{part}"]
        a = rng.uniform(lim.lo, lim.hi)
        ang[0, TC21.index(f"Right{part}")] = a
        ang[0, TC21.index(f"Left{part}")] = a
    local = np.concatenate([anatomical_to_local(ang), np.tile([1.0, 0, 0, 0], (1, sk.num_joints - 21, 1))], axis=1)
    pos = Motion(sk, sk.offsets[:1], local, 60.0).joint_positions()[0]
    for name in sk.names:
        if name.startswith("Left"):
            mirror = pos[sk.index(name.replace("Left", "Right", 1))] * [-1, 1, 1]
            np.testing.assert_allclose(pos[sk.index(name)], mirror, atol=1e-9)


def test_limit_violations_name_the_joint_and_movement() -> None:
    base = tpose(0.5)
    rot = base.rotations.copy()
    ang = np.zeros((len(rot), 21, 3))
    ang[10:, TC21.index("RightLeg"), 0] = np.radians(-12.0)  # knee hyperextension
    ang[:, TC21.index("LeftArm"), 2] = np.radians(100.0)  # arm twisted too far
    rot[:, :21] = anatomical_to_local(ang)
    bad = limit_violations(Motion(base.skeleton, base.root_positions, rot, 60.0))
    found = {(v.joint, v.movement) for v in bad}
    assert found == {("RightLeg", "flexion"), ("LeftArm", "axial rotation")}
    knee = next(v for v in bad if v.joint == "RightLeg")
    assert knee.frame == 10 and knee.value_deg == pytest.approx(-12.0) and "allowed 0..135" in str(knee)


# --- common plausibility checks, every motion -----------------------------------------


def _check_human(m: Motion, max_acc: float) -> None:
    assert m.fps == 60.0 and m.skeleton.names[:21] == TC21
    assert limit_violations(m) == []
    assert P.floor_clearance(m).min() >= -FLOOR_TOL
    assert P.leg_clearance(m).min() >= 2 * P.LEG_RADIUS - LEG_TOL
    assert P.peak_angular_acceleration(m).max() < max_acc
    h = m.skeleton.height()
    # from a crouch (random motion bends both knees) to standing on tiptoe (rest 0.56 h)
    assert np.all((m.root_positions[:, 2] > 0.4 * h) & (m.root_positions[:, 2] < 0.6 * h))


def test_tpose_holds_the_rest_pose_on_the_floor() -> None:
    m = tpose(2.0)
    assert m.num_frames == 120
    _check_human(m, 1e-9)
    rest = np.broadcast_to(m.skeleton.rest_positions(), (120, 26, 3))
    np.testing.assert_allclose(m.joint_positions(), rest, atol=1e-12)


def test_rom_is_human_and_moves_every_joint_through_its_range(rom: Motion) -> None:
    _check_human(rom, max_acc=60.0)  # rad/s^2
    ang = local_to_anatomical(rom.rotations)
    for j, name in enumerate(TC21[1:], start=1):
        lim = JOINT_LIMITS[name]
        for k in range(3):
            span = (ang[:, j, k].max() - ang[:, j, k].min()) / (lim.hi[k] - lim.lo[k])
            if (name.removeprefix("Left").removeprefix("Right"), k) in NOT_EXERCISED:
                continue
            assert span > 0.5, (name, lim.movements[k], span)
    # starts and ends in the T-pose, and passes through it between moves
    neutral = np.abs(ang).reshape(len(ang), -1).max(axis=1) < 1e-2
    assert neutral[0] and neutral[-1]
    entries = np.count_nonzero(np.diff(neutral.astype(int)) == 1)
    assert entries >= 30


def test_random_motion_is_human_standing_and_deterministic(rand: Motion) -> None:
    _check_human(rand, max_acc=100.0)
    low = P.floor_clearance(rand)
    assert np.all(np.abs(low) <= FLOOR_TOL)  # standing on the floor in every frame
    speed = np.linalg.norm(np.diff(rand.root_positions[:, :2], axis=0), axis=1) * rand.fps
    assert speed.max() < 0.5  # the root drifts slowly
    again = random_motion(12.0, seed=3)
    np.testing.assert_array_equal(again.rotations, rand.rotations)
    np.testing.assert_array_equal(again.root_positions, rand.root_positions)
    other = random_motion(12.0, seed=4)
    assert np.abs(other.rotations - rand.rotations).max() > 0.1


# --- walking --------------------------------------------------------------------------


def _mean_heading_change(m: Motion) -> float:
    h = P.heading(m)
    n = int(0.5 * m.fps)
    return float(np.degrees(h[-n:].mean() - h[:n].mean()))


def test_walking_is_human(walk: Motion) -> None:
    _check_human(walk, max_acc=1000.0)  # rad/s^2; peaks at heel strike
    knee = np.degrees(local_to_anatomical(walk.rotations)[:, [TC21.index("RightLeg"), TC21.index("LeftLeg")], 0])
    assert knee.min() > 3.0  # never straight, never hyperextended
    assert 50.0 < knee.max() < 80.0  # swing-phase knee flexion of a normal gait (~60 deg)


@pytest.mark.parametrize("rise", [0.05, 0.25, 0.5])
def test_eased_travel_goes_from_0_to_1_with_the_stated_peak_speed(rise: float) -> None:
    from synthcap.motion.procedural.profiles import eased_travel

    x = np.linspace(-0.2, 1.2, 140001)
    p = eased_travel(x, rise)
    assert p[x <= 0].max() == 0.0 and np.allclose(p[x >= 1], 1.0, atol=1e-12) and np.all(np.diff(p) >= -1e-15)
    speed = np.gradient(p, x)
    assert speed.max() == pytest.approx(1.0 / (1.0 - rise), rel=1e-4)
    inside = (x > 0) & (x < 1)
    accel = np.gradient(speed, x)
    assert abs(accel[inside][0]) < 1e-2 and abs(accel[inside][-1]) < 1e-2  # C2: at rest, not accelerating, at both ends
    with pytest.raises(ValueError, match="rise"):
        eased_travel(x, 0.6)


def test_walking_swing_feet_are_as_fast_as_measured_ones() -> None:
    # The Bandai walks in ../shared/mocap (1.2-1.5 m/s) peak at 4.3-5.4 m/s at the toe tips,
    # 3.6-4.5 m/s at the ankles (99.5th percentile of frame-to-frame speeds); a quintic
    # smoothstep swing gave 7.9 and 7.2 here (a turn's outer foot is the fastest).
    m = walking(10.0, speed=1.3, turn_degrees=180.0, seed=3)
    speed = np.linalg.norm(np.diff(m.joint_positions(), axis=0), axis=-1) * m.fps
    for side in ("Right", "Left"):
        toe, ankle = (speed[:, m.skeleton.index(f"{side}{n}")].max() for n in ("Toe_End", "Foot"))
        assert 4.0 < toe < 5.8 and 3.5 < ankle < 5.5, (side, toe, ankle)


@pytest.mark.parametrize("side", ["Right", "Left"])
def test_walking_feet_do_not_slide_and_stand_on_the_floor(walk: Motion, side: str) -> None:
    contact = P.foot_contact(walk, side, CONTACT)
    assert contact.ankle_speed_flat < 0.05 and contact.toe_speed_down < 0.05
    assert 0.3 < contact.flat.mean() < 0.7
    # every frame at least one foot touches the floor: walking has no flight phase
    pos = walk.joint_positions()
    toes = pos[:, [walk.skeleton.index("RightToe_End"), walk.skeleton.index("LeftToe_End")], 2]
    assert np.all(toes.min(axis=1) < 0.01)


@pytest.mark.parametrize(("speed", "turn"), [(1.3, 90.0), (0.8, -45.0), (1.4, 180.0), (1.0, 0.0)])
def test_walking_speed_and_turn(speed: float, turn: float) -> None:
    m = walking(12.0, speed=speed, turn_degrees=turn, seed=1)
    path = np.linalg.norm(np.diff(m.root_positions[:, :2], axis=0), axis=1).sum()
    assert abs(path / m.duration - speed) < 0.15 * speed
    assert abs(_mean_heading_change(m) - turn) < 10.0
    assert limit_violations(m) == []
    assert P.floor_clearance(m).min() >= -FLOOR_TOL
    assert P.leg_clearance(m).min() >= 2 * P.LEG_RADIUS - LEG_TOL
    for side in ("Right", "Left"):
        contact = P.foot_contact(m, side, CONTACT)
        assert contact.ankle_speed_flat < 0.05 and contact.toe_speed_down < 0.05


def test_walking_heading_follows_the_path(walk: Motion) -> None:
    vel = np.gradient(walk.root_positions[:, :2], axis=0)
    moving = np.linalg.norm(vel, axis=1) * walk.fps > 0.8
    travel = np.arctan2(vel[:, 0], -vel[:, 1])  # heading 0 = walking towards -Y
    diff = np.angle(np.exp(1j * (travel - P.heading(walk))))
    assert moving.mean() > 0.6
    assert np.degrees(np.abs(diff[moving])).max() < 15.0


def test_walking_on_another_tc21_skeleton_and_determinism(walk: Motion) -> None:
    small = default_skeleton(1.55)
    m = walking(6.0, seed=2, skeleton=small)
    assert m.skeleton is small
    _check_human(m, max_acc=1000.0)
    again = walking(10.0, speed=1.3, turn_degrees=90.0, seed=0)
    np.testing.assert_array_equal(again.rotations, walk.rotations)
    np.testing.assert_array_equal(again.root_positions, walk.root_positions)


def test_walking_rejects_bad_arguments() -> None:
    with pytest.raises(ConfigError, match="speed"):
        walking(5.0, speed=3.0)
    with pytest.raises(ConfigError, match="turn_degrees"):
        walking(5.0, turn_degrees=400.0)
    with pytest.raises(ConfigError, match="seconds"):
        walking(1.0)


def test_prepend_tpose_holds_a_t_pose_and_blends_smoothly() -> None:
    walk = walking(5.0, turn_degrees=-90.0, seed=4)
    m = prepend_tpose(walk, seconds=2.0, blend_seconds=1.0)
    assert m.num_frames == walk.num_frames + 180
    np.testing.assert_array_equal(m.rotations[180:], walk.rotations)
    local = m.rotations[:120, 1:]
    np.testing.assert_allclose(np.abs(local[..., 0]), 1.0, atol=1e-12)  # rest pose held
    assert np.ptp(m.root_positions[:120], axis=0).max() < 1e-12
    _check_human(m, max_acc=1000.0)
    w = P.local_angular_velocity(m)
    assert np.linalg.norm(w[100:200], axis=-1).max() < 4.0  # rad/s: arms lowered in a second, no jump
    assert P.floor_clearance(m)[:120].min() == pytest.approx(P.floor_clearance(walk)[0], abs=1e-9)


# --- dispatch -------------------------------------------------------------------------


def test_default_motion_dispatch() -> None:
    assert default_motion("tpose", 1.0).name == "procedural:tpose"
    assert default_motion("walk", 4.0, seed=5).name.startswith("procedural:walk")
    assert default_motion("random", 2.0, seed=5).name == "procedural:random(seed=5)"
    assert default_motion("rom").num_frames == 7200
    with pytest.raises(ConfigError, match="too short"):
        default_motion("rom", 30.0)
    with pytest.raises(ConfigError, match="unknown kind 'dance'"):
        default_motion("dance")
