"""Assembling procedural Motions on a TC21 skeleton: grounding the root and the T-pose."""

from __future__ import annotations

import numpy as np


from synthcap.errors import ConfigError
from synthcap.motion.procedural.anthropometry import default_skeleton
from synthcap.motion.procedural.limits import require_tc21
from synthcap.motion.skeleton import Motion, Skeleton, forward_kinematics

FPS = 60.0
GROUND_SOFTNESS = 0.003  # metres; the lowest point ends up within softness * ln(J) above z = 0


def resolve_skeleton(skeleton: Skeleton | None) -> Skeleton:
    """``skeleton`` checked by :func:`require_tc21` (ConfigError), or :func:`default_skeleton` if None."""
    if skeleton is None:
        return default_skeleton()
    require_tc21(skeleton)
    return skeleton


def frame_times(seconds: float, what: str, minimum: float = 1.0 / FPS) -> np.ndarray:
    """Times (s) of the frames of a ``seconds`` long take at :data:`FPS`.

    Args:
        seconds: the take's duration (s).
        what: the generator's name, for the error message.
        minimum: the shortest allowed duration (s).

    Returns:
        ``(T,)`` times ``0, 1/FPS, ...`` with ``T = round(seconds * FPS)``.

    Raises:
        ConfigError: ``seconds`` is not finite or below ``minimum``.
    """
    if not (np.isfinite(seconds) and seconds >= minimum):
        raise ConfigError(f"{what}: seconds must be a number >= {minimum:g}, got {seconds!r}")
    return np.arange(int(round(seconds * FPS))) / FPS


def full_rotations(skeleton: Skeleton, tc21_local: np.ndarray) -> np.ndarray:
    """``(T, J, 4)`` local wxyz rotations of ``skeleton``: the given ``tc21_local`` ``(T, 21, 4)``
    first, identity for any further joints (end sites)."""
    t = tc21_local.shape[0]
    out = np.zeros((t, skeleton.num_joints, 4))
    out[..., 0] = 1.0
    out[:, : tc21_local.shape[1]] = tc21_local
    return out


def floor_offset(skeleton: Skeleton) -> float:
    """Height (metres) of ``skeleton``'s root above its lowest joint in the rest pose."""
    rest = skeleton.rest_positions()
    return float(rest[0, 2] - rest[:, 2].min())


def grounded_root_heights(skeleton: Skeleton, root_xy: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Root heights ``(T,)`` that put the lowest joint of each frame on the floor z = 0.

    The lowest point is a soft minimum (log-sum-exp, :data:`GROUND_SOFTNESS`), which keeps
    the root height smooth when the lowest point passes from one foot to the other; the
    true minimum then sits between 0 and a few millimetres above the floor.

    Args:
        skeleton: the skeleton (offsets in metres).
        root_xy: ``(T, 2)`` world XY of the root (metres).
        local: ``(T, J, 4)`` local wxyz rotations (the root's is its world orientation).

    Returns:
        ``(T,)`` root heights z (metres).
    """
    root = np.column_stack([root_xy, np.zeros(len(root_xy))])
    z = forward_kinematics(skeleton, root, local)[0][..., 2]
    lowest = z.min(axis=1, keepdims=True)
    soft = lowest[:, 0] - GROUND_SOFTNESS * np.log(np.sum(np.exp(-(z - lowest) / GROUND_SOFTNESS), axis=1))
    return -soft


def grounded_motion(skeleton: Skeleton, root_xy: np.ndarray, tc21_local: np.ndarray, name: str) -> Motion:
    """A 60 Hz Motion whose root height keeps the lowest joint on the floor in every frame.

    Args:
        skeleton: a TC21 skeleton (its first 21 joints TC21, in order).
        root_xy: ``(T, 2)`` world XY of the root (metres).
        tc21_local: ``(T, 21, 4)`` local wxyz rotations of the TC21 joints; further joints
            get identity (:func:`full_rotations`).
        name: the motion's name.

    Returns:
        The Motion, root heights from :func:`grounded_root_heights`.
    """
    local = full_rotations(skeleton, tc21_local)
    z = grounded_root_heights(skeleton, root_xy, local)
    return Motion(skeleton, np.column_stack([root_xy, z]), local, FPS, name)


def tpose(seconds: float = 2.0, skeleton: Skeleton | None = None) -> Motion:
    """The rest T-pose held for ``seconds`` at 60 Hz, standing on the floor at the origin.

    Args:
        seconds: duration.
        skeleton: a TC21 skeleton whose rest pose is a T-pose; the default skeleton if None.

    Raises:
        ConfigError: ``seconds`` shorter than one frame, or a skeleton not starting with TC21.
    """
    skel = resolve_skeleton(skeleton)
    n = len(frame_times(seconds, "tpose"))
    root = np.tile([skel.offsets[0, 0], skel.offsets[0, 1], floor_offset(skel)], (n, 1))
    rot = np.zeros((n, skel.num_joints, 4))
    rot[..., 0] = 1.0
    return Motion(skel, root, rot, FPS, "procedural:tpose")
