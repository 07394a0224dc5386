"""Where the 13 Xsens-like sensors sit on the body, and how each is oriented on its segment.

Frames. A *segment frame* is the world orientation FK gives the segment's joint
(:meth:`Motion.global_transforms`); in the skeleton's rest pose (identity local rotations)
every segment frame is aligned with the world, so directions measured in the rest pose are
directions in the segment frame. The *sensor frame* of each site is:

- x along the bone, from the segment's joint towards its child (for the pelvis: up the
  spine; for the feet: towards the toes; for the head: to the head top);
- z out of the skin, at the body side where Xsens suits put the sensor (forehead, sternum,
  sacrum, lateral upper arm and thigh, back of the wrist, front of the shin, top of the foot);
- y = z cross x.

The site sits ``fraction`` of the way along the bone, pushed ``radius_m`` out along z.
Placement jitter (seeded) moves the site and rotates the sensor on its segment (the fixed
sensor-to-bone misalignment).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthcap import rotations
from synthcap.imu.config import PlacementConfig
from synthcap.motion.joint_sets import IMU_NAMES, IMU_SEGMENTS, TC21, TC21_PARENTS, find_name_table
from synthcap.motion.skeleton import Skeleton

# Per sensor: fraction along the bone, and the outward (skin normal) direction in the body
# frame of the rest pose (F forward, L left, U up; signs give back / right / down).
SITE_LAYOUT: dict[str, tuple[float, str]] = {
    "Head": (0.5, "+F"),
    "Sternum": (0.3, "+F"),
    "Pelvis": (0.3, "-F"),
    "L_UpArm": (0.5, "+U"),
    "R_UpArm": (0.5, "+U"),
    "L_LowArm": (0.8, "+U"),
    "R_LowArm": (0.8, "+U"),
    "L_UpLeg": (0.5, "+L"),
    "R_UpLeg": (0.5, "-L"),
    "L_LowLeg": (0.4, "+F"),
    "R_LowLeg": (0.4, "+F"),
    "L_Foot": (0.4, "+U"),
    "R_Foot": (0.4, "+U"),
}


@dataclass(frozen=True)
class SensorPlacement:
    """The 13 sensor sites on one skeleton.

    Attributes:
        names: sensor names (``IMU_NAMES`` order).
        segments: ``(S,)`` skeleton joint index of each sensor's segment.
        offsets: ``(S, 3)`` site position in the segment frame, metres.
        mount: ``(S, 4)`` wxyz sensor-to-segment rotation (sensor orientation in the segment frame).
        nominal_mount: ``(S, 4)`` the same without the placement jitter.
        children: ``(S,)`` joint index of the segment's child along the bone (-1: none).
        parents: ``(S,)`` joint index of the segment's parent (-1: the root).
        bone_axes: ``(S, 3)`` unit bone direction in the segment frame.
    """

    names: tuple[str, ...]
    segments: np.ndarray
    offsets: np.ndarray
    mount: np.ndarray
    nominal_mount: np.ndarray
    children: np.ndarray
    parents: np.ndarray
    bone_axes: np.ndarray

    @property
    def num_sensors(self) -> int:
        """The number ``S`` of sensors."""
        return len(self.names)


def place_sensors(skeleton: Skeleton, config: PlacementConfig, rng: np.random.Generator) -> SensorPlacement:
    """Place the 13 sensors on a skeleton: each on its TotalCapture segment at a fixed share of
    the bone, pushed out to the skin, x along the bone and z outward, then jittered.

    Args:
        skeleton: the performer's rig (rest pose; reached through its name table).
        config: skin radius (m) and the per-take position (m) and orientation (deg) jitter sd.
        rng: the jitter draws (``(13, 3)`` positions, then ``(13, 3)`` rotation vectors).

    Returns:
        The :class:`SensorPlacement`, sensors in ``IMU_NAMES`` order (offsets metres, segment frame).

    Raises:
        NameTableError: the rig has no name table or lacks a sensor's segment.
    """
    table = find_name_table(skeleton.names)
    rest = skeleton.rest_positions()
    body = _body_axes(skeleton, table, rest)
    segs, offs, mounts, children = [], [], [], []
    for name in IMU_NAMES:
        seg = skeleton.index(table.source(IMU_SEGMENTS[name]))
        fraction, side = SITE_LAYOUT[name]
        child, bone = _bone_vector(skeleton, table, seg, IMU_SEGMENTS[name], rest, body["U"])
        children.append(child)
        x = bone / np.linalg.norm(bone)
        outward = body[side[1]] * (1.0 if side[0] == "+" else -1.0)
        z = _orthogonal_unit(outward, x, fallback=body["F"])
        mounts.append(rotations.from_matrix(np.stack([x, np.cross(z, x), z], axis=1)))
        segs.append(seg)
        offs.append(fraction * bone + config.radius_m * z)
    nominal = np.asarray(mounts)
    offsets = np.asarray(offs) + rng.normal(0.0, config.position_jitter_m, (len(IMU_NAMES), 3))
    jitter = rotations.from_axis_angle(rng.normal(0.0, np.radians(config.orientation_jitter_deg), (len(IMU_NAMES), 3)))
    mount = rotations.multiply(nominal, jitter)
    segs = np.asarray(segs, dtype=np.int64)
    axes = rotations.rotate(nominal, np.array([1.0, 0.0, 0.0]))
    return SensorPlacement(IMU_NAMES, segs, offsets, mount, nominal, np.asarray(children, dtype=np.int64),
                           np.asarray(skeleton.parents)[segs].astype(np.int64), axes)


def _body_axes(skeleton: Skeleton, table, rest: np.ndarray) -> dict[str, np.ndarray]:
    """Forward / left / up unit vectors of the body in the rest pose (right-handed)."""
    def at(tc: str) -> np.ndarray:
        return rest[skeleton.index(table.source(tc))]

    up = at("Head") - at("Hips")
    up /= np.linalg.norm(up)
    left = _orthogonal_unit(at("LeftUpLeg") - at("RightUpLeg"), up, fallback=np.array([0.0, 1.0, 0.0]))
    return {"F": np.cross(left, up), "L": left, "U": up}


def _bone_vector(skeleton: Skeleton, table, seg: int, tc_name: str, rest: np.ndarray, up: np.ndarray) -> tuple[int, np.ndarray]:
    """The segment's child joint (its TC21 child if mapped; -1: none) and the rest-pose
    vector from the segment's joint to it."""
    tc_children = [TC21[c] for c in range(len(TC21)) if TC21_PARENTS[c] == TC21.index(tc_name)]
    for tc_child in tc_children[:1]:
        child = table.targets.get(tc_child)
        if child in skeleton.names:
            vec = rest[skeleton.index(child)] - rest[seg]
            if np.linalg.norm(vec) > 1e-6:
                return skeleton.index(child), vec
    for child in skeleton.children(seg):
        vec = rest[child] - rest[seg]
        if np.linalg.norm(vec) > 1e-6:
            return child, vec
    return -1, 0.1 * up  # a childless head: point up


def _orthogonal_unit(v: np.ndarray, axis: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit part of ``v`` orthogonal to unit ``axis`` (``fallback`` when ``v`` is nearly parallel)."""
    for cand in (v, fallback, np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])):
        w = cand - np.dot(cand, axis) * axis
        n = np.linalg.norm(w)
        if n > 0.2 * np.linalg.norm(cand):
            return w / n
    raise AssertionError("unreachable: two of the candidate axes are always non-parallel")
