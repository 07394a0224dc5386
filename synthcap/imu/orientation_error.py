"""Orientation error split into heading (about world up) and tilt (the rest)."""

from __future__ import annotations

import numpy as np

from synthcap import rotations


def heading_tilt_error(estimate: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Heading and tilt error of orientations against the truth, both in the same world frame.

    The error rotation E = estimate * truth^-1 (world frame) is split by swing-twist about
    Z: the twist angle (signed) is the heading error, the swing angle the tilt error.

    Args:
        estimate: ``(..., 4)`` wxyz sensor -> world.
        truth: ``(..., 4)`` wxyz sensor -> world.

    Returns:
        ``(heading, tilt)``, each ``(...)`` degrees; heading signed in [-180, 180), tilt >= 0.
    """
    e = rotations.multiply(estimate, rotations.conjugate(truth))
    e = rotations.canonical(e)
    twist = rotations.normalize(np.stack([e[..., 0], 0 * e[..., 0], 0 * e[..., 0], e[..., 3]], axis=-1))
    heading = 2.0 * np.arctan2(twist[..., 3], twist[..., 0])
    heading = (heading + np.pi) % (2 * np.pi) - np.pi
    tilt = rotations.angle_between(e, twist)
    return np.degrees(heading), np.degrees(tilt)


def world_orientation(orientation: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Sensor -> world from sensor -> IMU world ``orientation`` ``(K, S, 4)`` and the reference
    R_iw ``ref`` ``(S, 4)`` (wxyz): R_iw R_m, ``(K, S, 4)``.
    """
    return rotations.multiply(ref, orientation)
