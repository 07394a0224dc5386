"""Checks that a TC21 motion looks human: floor, leg self-penetration, foot sliding, smoothness.

All quantities in SI units in the Z-up world. These are measurements, not generators:
tests and the procedural generators use them to verify (and, for random motion, to
reject) poses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthcap import rotations
from synthcap.motion.skeleton import Motion

LEG_RADIUS = 0.06  # metres, capsule radius of thighs and shins for the self-penetration check


def floor_clearance(motion: Motion) -> np.ndarray:
    """``(T,)`` lowest world height (metres, z) over all joints and end sites of ``motion`` per frame."""
    return motion.joint_positions()[..., 2].min(axis=1)


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
    """Shortest distance between segments ``p0``-``p1`` and ``q0``-``q1``.

    Args:
        p0, p1: ``(..., 3)`` end points of the first segments.
        q0, q1: ``(..., 3)`` end points of the second segments (broadcast against the first).

    Returns:
        ``(...)`` distances, in the unit of the points.
    """
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    b = np.sum(d1 * d2, -1)
    c = np.sum(d1 * r, -1)
    f = np.sum(d2 * r, -1)
    denom = a * e - b * b
    s = np.where(denom > 1e-12, np.clip((b * f - c * e) / np.maximum(denom, 1e-12), 0.0, 1.0), 0.0)
    t = (b * s + f) / e
    s = np.where(t < 0.0, np.clip(-c / a, 0.0, 1.0), np.where(t > 1.0, np.clip((b - c) / a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    gap = p0 + s[..., None] * d1 - (q0 + t[..., None] * d2)
    return np.linalg.norm(gap, axis=-1)


def leg_clearance(motion: Motion) -> np.ndarray:
    """``(T,)`` smallest axis distance (metres) between a left and a right leg segment (thigh, shin).

    Legs modelled as capsules of radius :data:`LEG_RADIUS` intersect when this is below
    ``2 * LEG_RADIUS``.

    Args:
        motion: a motion whose skeleton has the TC21 leg joints (``RightUpLeg``, ``RightLeg``,
            ``RightFoot`` and their left counterparts).
    """
    pos = motion.joint_positions()
    sk = motion.skeleton

    def segments(side: str) -> list[tuple[np.ndarray, np.ndarray]]:
        hip, knee, ankle = (pos[:, sk.index(f"{side}{n}")] for n in ("UpLeg", "Leg", "Foot"))
        return [(hip, knee), (knee, ankle)]

    dists = [segment_distance(*a, *b) for a in segments("Right") for b in segments("Left")]
    return np.min(dists, axis=0)


def horizontal_speed(motion: Motion, joint: str) -> np.ndarray:
    """``(T,)`` horizontal (world XY) speed (m/s) of joint ``joint`` of ``motion``, by central
    differences (one-sided at the ends) at the motion's frame rate."""
    xy = motion.joint_positions()[:, motion.skeleton.index(joint), :2]
    return np.linalg.norm(np.gradient(xy, axis=0), axis=-1) * motion.fps


@dataclass(frozen=True)
class FootContact:
    """How a foot touches the floor over a motion, detected from joint positions alone.

    Attributes:
        flat: ``(T,)`` the foot lies flat: toe tip on the floor and ankle at its rest height
            (both within the tolerance).
        toe_down: ``(T,)`` the toe tip touches the floor.
        ankle_speed_flat: largest horizontal ankle speed (m/s) over the flat frames.
        toe_speed_down: largest horizontal toe-tip speed (m/s) over the toe-down frames.
    """

    flat: np.ndarray
    toe_down: np.ndarray
    ankle_speed_flat: float
    toe_speed_down: float


def foot_contact(motion: Motion, side: str, tolerance: float = 3e-4) -> FootContact:
    """Floor contact of one foot of a motion, from its joint positions.

    Args:
        motion: the motion (Z-up world, metres, floor z = 0); its skeleton needs the
            ``<side>Foot`` joint and the ``<side>Toe_End`` end site.
        side: ``"Right"`` or ``"Left"``.
        tolerance: metres; the toe tip is down below this height, and the foot flat when, in
            addition, the ankle is within this of its rest height above the rest pose's lowest
            point.

    Returns:
        The :class:`FootContact` (per-frame masks ``(T,)`` and the peak sliding speeds, m/s).
    """
    sk = motion.skeleton
    pos = motion.joint_positions()
    rest = sk.rest_positions()
    ankle, toe = sk.index(f"{side}Foot"), sk.index(f"{side}Toe_End")
    height = rest[ankle, 2] - rest[:, 2].min()
    toe_down = pos[:, toe, 2] < tolerance
    flat = toe_down & (np.abs(pos[:, ankle, 2] - height) < tolerance)
    v_ankle = horizontal_speed(motion, f"{side}Foot")
    v_toe = horizontal_speed(motion, f"{side}Toe_End")
    return FootContact(
        flat, toe_down, float(v_ankle[flat].max(initial=0.0)), float(v_toe[toe_down].max(initial=0.0))
    )


def local_angular_velocity(motion: Motion) -> np.ndarray:
    """``(T-1, J, 3)`` angular velocity (rad/s, axis-angle vector in the joint's own frame at
    the earlier frame) of ``motion``'s local rotations between consecutive frames."""
    q = motion.rotations
    step = rotations.multiply(rotations.conjugate(q[:-1]), q[1:])
    return rotations.to_axis_angle(rotations.canonical(step)) * motion.fps


def peak_angular_acceleration(motion: Motion) -> np.ndarray:
    """``(J,)`` largest local angular acceleration (rad/s^2) of each joint over ``motion``
    (zeros for fewer than 3 frames)."""
    w = local_angular_velocity(motion)
    if len(w) < 2:
        return np.zeros(motion.skeleton.num_joints)
    return np.linalg.norm(np.diff(w, axis=0), axis=-1).max(axis=0) * motion.fps


def heading(motion: Motion) -> np.ndarray:
    """``(T,)`` unwrapped heading (rad) of ``motion``'s root: the yaw of its forward axis -Y, 0
    facing -Y, positive counter-clockwise seen from above."""
    fwd = rotations.rotate(motion.rotations[:, 0], np.array([0.0, -1.0, 0.0]))
    return np.unwrap(np.arctan2(fwd[:, 0], -fwd[:, 1]))
