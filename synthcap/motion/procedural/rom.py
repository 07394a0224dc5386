"""A TotalCapture-like range-of-motion take: each joint in turn through its range.

Every move starts and ends in the T-pose (neutral); between keys the anatomical angles
follow C2 smoothstep transitions (:func:`.profiles.keyframes`). Legs are exercised one at
a time while standing on the other (the root height keeps the lowest point on the floor);
hip flexion is done with the knee bent, hip adduction and rotation with the hip flexed
(as clinicians test them), the ankle with the leg lifted, so the moving foot stays clear
of the floor and of the other leg.
"""

from __future__ import annotations

import numpy as np

from synthcap.errors import ConfigError
from synthcap.motion.joint_sets import TC21
from synthcap.motion.procedural.limits import JOINT_LIMITS, anatomical_to_local
from synthcap.motion.procedural.pose import frame_times, grounded_motion, resolve_skeleton
from synthcap.motion.procedural.profiles import keyframes
from synthcap.motion.skeleton import Motion, Skeleton

# A key pose: joint -> {axis index: angle in degrees}; a move: the key poses visited
# between two neutral poses.
KeyPose = dict[str, dict[int, float]]
SPINE = ("Spine", "Spine1", "Spine2", "Spine3")
CERVICAL = ("Neck", "Head")
HOLD_SECONDS = 1.0  # T-pose at the start and the end
MIN_TRANSITION_SECONDS = 0.25


def _extreme(joints: tuple[str, ...], axis: int, upper: bool, fraction: float) -> KeyPose:
    out: KeyPose = {}
    for j in joints:
        lim = JOINT_LIMITS[j]
        out[j] = {axis: fraction * (lim.hi_deg[axis] if upper else lim.lo_deg[axis])}
    return out


def _sweep(joints: tuple[str, ...], axis: int, f: float, base: KeyPose | None = None) -> list[KeyPose]:
    """The upper then the lower end of ``axis`` (times ``f``), on top of ``base``.

    With a base pose, the move goes there first and comes back to it at the end (so a leg
    is lifted before its ankle or rotation is exercised).
    """
    keys = [] if base is None else [base]
    for upper in (True, False):
        key = {j: dict(v) for j, v in (base or {}).items()}
        for j, ax in _extreme(joints, axis, upper, f).items():
            key.setdefault(j, {}).update(ax)
        keys.append(key)
    return keys if base is None else keys + [base]


def _arm_moves(side: str, f: float) -> list[list[KeyPose]]:
    clav, arm, fore, hand = (f"{side}{n}" for n in ("Shoulder", "Arm", "ForeArm", "Hand"))
    return [
        _sweep((clav,), 0, f),
        _sweep((clav,), 1, f),
        _sweep((arm,), 0, f),
        _sweep((arm,), 1, f),
        _sweep((arm,), 2, f),
        _sweep((fore,), 0, f)[:1],  # elbow: flex only (its extension end is the T-pose)
        _sweep((fore,), 2, f, base={fore: {0: 90.0}}),
        _sweep((hand,), 0, f),
        _sweep((hand,), 1, f),
    ]


def _leg_moves(side: str, f: float) -> list[list[KeyPose]]:
    hip, knee, ankle = (f"{side}{n}" for n in ("UpLeg", "Leg", "Foot"))
    hip_lim = JOINT_LIMITS[hip]
    flexed = {hip: {0: -60.0}, knee: {0: 60.0}}  # shin vertical, foot well in front of the other leg
    lifted = {hip: {0: -45.0}, knee: {0: 45.0}}
    bent = {hip: {0: -20.0}, knee: {0: 30.0}, ankle: {0: -15.0}}  # toes up: the foot clears the floor
    return [
        [{hip: {0: f * hip_lim.lo_deg[0]}, knee: {0: 100.0}}],
        [{hip: {0: f * hip_lim.hi_deg[0]}, ankle: {0: -20.0}}],  # toes up so they clear the floor
        [{hip: {1: f * hip_lim.hi_deg[1]}}],
        [{hip: {0: -35.0, 1: f * hip_lim.lo_deg[1]}}],
        _sweep((hip,), 2, f, base=flexed),
        [bent, {hip: {0: 10.0}, knee: {0: f * JOINT_LIMITS[knee].hi_deg[0]}, ankle: {0: -15.0}}, bent],
        _sweep((ankle,), 0, f, base=lifted),
        _sweep((ankle,), 1, f, base=lifted),
        _sweep((ankle,), 2, f, base=lifted),
    ]


def rom_moves(fraction: float = 0.85) -> list[list[KeyPose]]:
    """The moves of the take in order: neck, spine, right arm, left arm, right leg, left leg.

    Args:
        fraction: the fraction of each joint range a sweep reaches.

    Returns:
        One list of key poses per move; a key pose maps a TC21 joint name to
        ``{anatomical axis index: angle in degrees}`` (unnamed joints and axes at 0).
    """
    moves = [_sweep(CERVICAL, a, fraction) for a in range(3)]
    moves += [_sweep(SPINE, a, fraction) for a in range(3)]
    for side in ("Right", "Left"):
        moves += _arm_moves(side, fraction)
    for side in ("Right", "Left"):
        moves += _leg_moves(side, fraction)
    return moves


def _key_array(key: KeyPose) -> np.ndarray:
    out = np.zeros((len(TC21), 3))
    for j, axes in key.items():
        for ax, deg in axes.items():
            out[TC21.index(j), ax] = np.radians(deg)
    return out


def range_of_motion(seconds: float = 120.0, seed: int = 0, skeleton: Skeleton | None = None) -> Motion:
    """The ROM take at 60 Hz: T-pose, then every move of :func:`rom_moves`, then T-pose.

    Args:
        seconds: total duration; transitions get time in proportion to 0.5 rad plus the
            largest angle change, so bigger swings take longer.
        seed: jitters the fraction of each range reached (0.8-0.92) and the timing (+-15%).
        skeleton: a TC21 skeleton with a T-pose rest pose (default skeleton if None).
    """
    skel = resolve_skeleton(skeleton)
    t = frame_times(seconds, "range_of_motion", minimum=2 * HOLD_SECONDS + 1.0)
    rng = np.random.default_rng(seed)
    keys = [np.zeros((len(TC21), 3))]
    for move in rom_moves(float(rng.uniform(0.8, 0.92))):
        keys += [_key_array(k) for k in move] + [np.zeros((len(TC21), 3))]
    keys = np.array(keys)
    change = np.abs(np.diff(keys, axis=0)).reshape(len(keys) - 1, -1).max(axis=1)
    weight = (0.5 + change) * rng.uniform(0.85, 1.15, len(change))
    durations = weight * (t[-1] - 2 * HOLD_SECONDS) / weight.sum()
    if durations.min() < MIN_TRANSITION_SECONDS:
        raise ConfigError(
            f"range_of_motion: seconds={seconds} is too short for {len(change)} transitions "
            f"of at least {MIN_TRANSITION_SECONDS} s (use >= {seconds * MIN_TRANSITION_SECONDS / durations.min():.0f})"
        )
    key_times = HOLD_SECONDS + np.concatenate([[0.0], np.cumsum(durations)])
    angles = keyframes(key_times, keys, t)
    root_xy = np.tile(skel.offsets[0, :2], (len(t), 1))
    return grounded_motion(skel, root_xy, anatomical_to_local(angles), f"procedural:rom(seed={seed})")
