"""Analytic two-bone (hip-knee-ankle) inverse kinematics, vectorised over frames.

The knee is a hinge about the thigh's local X axis (flexion > 0 swings the shin
backward, see :mod:`.limits`); the leg plane contains the hip-ankle line and the foot's
forward direction, so the knee points where the foot points.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthcap import rotations
from synthcap.motion.procedural.profiles import saturate

DOWN = np.array([0.0, 0.0, -1.0])


@dataclass(frozen=True)
class LegGeometry:
    """Rest offsets of one leg: knee in the hip-joint frame, ankle in the knee frame (metres)."""

    knee_offset: np.ndarray
    ankle_offset: np.ndarray

    @property
    def thigh(self) -> float:
        """Thigh length (metres): hip joint to knee."""
        return float(np.linalg.norm(self.knee_offset))

    @property
    def shin(self) -> float:
        """Shin length (metres): knee to ankle."""
        return float(np.linalg.norm(self.ankle_offset))

    def reach(self, min_knee_flexion: float) -> float:
        """Hip-ankle distance (metres) with the knee flexed by ``min_knee_flexion`` radians."""
        a, b = self.thigh, self.shin
        return float(np.sqrt(a * a + b * b + 2.0 * a * b * np.cos(min_knee_flexion)))


def _align(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Smallest rotation matrix taking unit vector ``a`` onto unit vector ``b``."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(a @ b)
    if np.linalg.norm(v) < 1e-12:
        return np.eye(3) if c > 0 else rotations.to_matrix(rotations.from_axis_angle(np.array([np.pi, 0.0, 0.0])))
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


SOFT_MARGIN = 0.005  # metres


def solve_leg(
    geom: LegGeometry, hip: np.ndarray, ankle: np.ndarray, forward: np.ndarray, min_knee_flexion: float
) -> tuple[np.ndarray, np.ndarray]:
    """Thigh world rotation and knee local rotation putting the ankle at ``ankle``.

    Args:
        geom: the leg's rest offsets.
        hip, ankle: ``(T, 3)`` world positions of the hip joint and the ankle target.
        forward: ``(T, 3)`` the foot's forward direction (defines the leg plane).
        min_knee_flexion: radians; the knee never straightens beyond this. Targets within
            ``SOFT_MARGIN`` of that reach or beyond are drawn in along the hip-ankle line by
            a C2 saturation (``tanh``), so the leg never snaps straight.

    Returns:
        ``(thigh (T, 3, 3) world rotation matrices, knee (T, 4) local wxyz)``.
    """
    a, b = geom.thigh, geom.shin
    v = ankle - hip
    d = saturate(np.linalg.norm(v, axis=-1), -np.inf, geom.reach(min_knee_flexion), SOFT_MARGIN)
    u = _unit(v)
    knee = np.arccos(np.clip((d * d - a * a - b * b) / (2 * a * b), -1.0, 1.0))
    alpha = np.arccos(np.clip((a * a + d * d - b * b) / (2 * a * d), -1.0, 1.0))
    w = _unit(forward - np.sum(forward * u, -1, keepdims=True) * u)
    thigh_dir = np.cos(alpha)[:, None] * u + np.sin(alpha)[:, None] * w
    z = -thigh_dir
    y = -_unit(w - np.sum(w * thigh_dir, -1, keepdims=True) * thigh_dir)
    x = np.cross(y, z)
    ideal = np.stack([x, y, z], axis=-1)
    # Skeletons whose rest bones are not exactly vertical: rotate the ideal frames so the
    # actual rest offsets land on the solved bone directions.
    c_thigh = _align(DOWN, geom.knee_offset)
    c_shin = _align(DOWN, geom.ankle_offset)
    thigh = ideal @ c_thigh.T
    hinge = rotations.to_matrix(rotations.from_axis_angle(knee[:, None] * np.array([1.0, 0.0, 0.0])))
    knee_local = rotations.from_matrix(c_thigh @ hinge @ c_shin.T)
    return thigh, knee_local
