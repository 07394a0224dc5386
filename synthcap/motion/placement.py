"""Placing a motion's floor path inside a capture volume (a rigid turn about the vertical + a shift).

Mocap clips are recorded in studios of every size: a Bandai walk or run crosses 4 m or more,
the TotalCapture-like rig's volume is 8 m x 4 m. A take whose performer leaves the volume has
frames no camera set can reconstruct (the PVH centring searches the volume only), so the
generator turns and shifts each motion to fit: the turn (a yaw about the world Z axis, chosen
from a fixed set of angles: the least overflow, then the most room to the nearest edge) lays
the path's long side along the volume's long side, the shift centres the path's bounding box
on the volume's centre.
Heights are kept. The motion stays the same motion: every joint moves rigidly, so joint
angles, speeds and the IMUs' readings in the body frames are unchanged (world headings turn).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthcap import rotations
from synthcap.motion.skeleton import Motion

YAW_STEP_DEG = 5.0  # candidate turns: 0, 5, ..., 175 degrees (the box is symmetric under 180)


@dataclass(frozen=True)
class Placement:
    """How a motion was placed: ``yaw`` (radians, about +Z through the world origin, applied
    first), ``shift`` ``(2,)`` metres (x, y, applied after the turn) and the share of frames
    whose root stays outside the usable area afterwards (0 when the path fits)."""

    yaw: float
    shift: tuple[float, float]
    outside_fraction: float

    def to_dict(self) -> dict:
        """JSON-ready: ``yaw_deg`` (degrees), ``shift_m`` (x, y metres), ``outside_fraction``."""
        return {"yaw_deg": float(np.degrees(self.yaw)), "shift_m": list(self.shift),
                "outside_fraction": self.outside_fraction}


def _turn(xy: np.ndarray, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return xy @ np.array([[c, s], [-s, c]])


def fit_path(root_xy: np.ndarray, centre: tuple[float, float], size: tuple[float, float], margin: float = 0.5) -> Placement:
    """The placement of a floor path ``root_xy`` ``(T, 2)`` (root x, y, metres) in the box of
    horizontal ``size`` (x, y metres) around ``centre`` (x, y metres) shrunk by ``margin``
    metres on each side (the body's reach beyond its root). Among the candidate turns, the one with the least overflow of the
    bounding box wins, then the one leaving the most room on its tighter axis (the first of
    equals: 0 before 5 degrees)."""
    usable = np.maximum(np.asarray(size, np.float64) - 2 * margin, 0.0)
    best = None
    for yaw in np.radians(np.arange(0.0, 180.0, YAW_STEP_DEG)):
        turned = _turn(root_xy, yaw)
        slack = usable - (turned.max(0) - turned.min(0))
        score = (round(float(np.maximum(-slack, 0.0).sum()), 9), -round(float(slack.min()), 9))
        if best is None or score < best[0]:
            best = (score, yaw, turned)
    _, yaw, turned = best
    shift = np.asarray(centre, np.float64) - (turned.max(0) + turned.min(0)) / 2
    placed = turned + shift
    outside = np.any(np.abs(placed - np.asarray(centre)) > usable / 2 + 1e-9, axis=1)
    return Placement(float(yaw), (float(shift[0]), float(shift[1])), float(outside.mean()))


def placed_motion(motion: Motion, placement: Placement) -> Motion:
    """``motion`` moved by ``placement``: turned by its ``yaw`` (radians) about the world Z
    axis and shifted by its ``shift`` (x, y metres): root path and root rotation; the
    skeleton is kept."""
    q = rotations.from_axis_angle(np.array([0.0, 0.0, placement.yaw]))
    root = motion.root_positions.copy()
    root[:, :2] = _turn(root[:, :2], placement.yaw) + np.asarray(placement.shift)
    rot = motion.rotations.copy()
    rot[:, 0] = rotations.multiply(np.broadcast_to(q, rot[:, 0].shape), rot[:, 0])
    return Motion(motion.skeleton, root, rot, motion.fps, motion.name)


def fit_motion(motion: Motion, centre: tuple[float, float], size: tuple[float, float],
               margin: float = 0.5) -> tuple[Motion, Placement]:
    """:func:`fit_path` on the root path of ``motion`` (``centre``, ``size``, ``margin`` as
    there), then :func:`placed_motion`; returns the placed motion and its Placement."""
    placement = fit_path(motion.root_positions[:, :2], centre, size, margin)
    return placed_motion(motion, placement), placement
