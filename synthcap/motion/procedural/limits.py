"""Anatomical joint limits of the TC21 skeleton and the angle parameterisation they use.

Parameterisation ("anatomical angles"): each joint's local rotation (relative to its
parent, rest = identity, axes X = subject's left, Y = backward, Z = up, see
:mod:`.anthropometry`) is an INTRINSIC Euler decomposition in a per-joint axis order,
``R = R_a1(e1) R_a2(e2) R_a3(e3)`` for ``order = a1 a2 a3``. The order is chosen so the
middle angle's range lies strictly inside (-90, 90) degrees: the decomposition is then
unique and continuous over the whole allowed range, and a box on the three angles is a
well-defined limit. Angles are stated for the RIGHT side and for midline joints; a LEFT
joint's anatomical angles are the sagittal mirror image of its Euler angles (signs +1, -1,
-1 on the X, Y, Z axis angles), so the same numbers mean the same movement on both sides.

Sign conventions on the right side (and midline): hip X < 0 is flexion (thigh forward),
Y > 0 abduction, Z > 0 internal rotation; knee X > 0 flexion (no hyperextension: lower
bound 0); ankle X > 0 plantarflexion, Y < 0 inversion; spine/neck/head X > 0 flexion
(forward bend), Y lateral bend, Z axial rotation; clavicle Y > 0 elevation, Z > 0
protraction; shoulder Y elevation in the frontal plane (-90 hanging, +90 overhead), Z > 0
flexion out of that plane (forward), X axial rotation; elbow Z > 0 flexion, X
pronation/supination; wrist Y > 0 extension (palm-down T-pose), Z > 0 radial deviation.
The root (Hips) is the pelvis's world orientation: yaw free, tilt and list bounded.

Ranges: normal active ranges of the American Academy of Orthopaedic Surgeons, "Joint
Motion: Method of Measuring and Recording" (1965) / Greene & Heckman (1994): hip flexion
120, extension 30, abduction 45, adduction 30, rotation 45/45; knee 0-135; ankle
plantarflexion 50, inversion 35, eversion 15, dorsiflexion raised from the non-weight-
bearing 20 to 35, below the weight-bearing lunge-test range (~40, Bennell et al.
1998), since stance loads it; thoracolumbar
flexion 80, extension 25, lateral bend 35, rotation 45 (split over the four spine
joints); cervical flexion/extension 50, lateral 45, rotation 70 (split over neck and
head); elbow 0-145, pronation/supination 80; wrist flexion 80, extension 70, radial 20,
ulnar 30. The shoulder box keeps the arm on its own side of the body (no horizontal
adduction across the chest, forward flexion below 85 degrees out of the frontal plane):
a conservative subset of the shoulder's range that the box parameterisation can express.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from synthcap import rotations
from synthcap.errors import ConfigError
from synthcap.motion.joint_sets import TC21
from synthcap.motion.skeleton import Motion, Skeleton


@dataclass(frozen=True)
class JointLimit:
    """Box limit on one joint's anatomical angles (degrees), in Euler ``order``."""

    order: str
    lo_deg: tuple[float, float, float]
    hi_deg: tuple[float, float, float]
    movements: tuple[str, str, str]

    @property
    def lo(self) -> np.ndarray:
        """Lower bounds in radians."""
        return np.radians(self.lo_deg)

    @property
    def hi(self) -> np.ndarray:
        """Upper bounds in radians."""
        return np.radians(self.hi_deg)


_SPINE = JointLimit("XYZ", (-7, -9, -12), (20, 9, 12), ("flexion", "lateral bend", "axial rotation"))
_CERVICAL = JointLimit("XYZ", (-25, -22, -35), (25, 22, 35), ("flexion", "lateral bend", "axial rotation"))

# Right side and midline; left joints use their right counterpart (mirrored, see module doc).
_LIMITS: dict[str, JointLimit] = {
    "Hips": JointLimit("ZXY", (-180, -30, -20), (180, 30, 20), ("heading", "tilt", "list")),
    "Spine": _SPINE,
    "Spine1": _SPINE,
    "Spine2": _SPINE,
    "Spine3": _SPINE,
    "Neck": _CERVICAL,
    "Head": _CERVICAL,
    "RightShoulder": JointLimit("YZX", (-10, -15, -10), (30, 20, 10), ("elevation", "protraction", "axial rotation")),
    "RightArm": JointLimit("YZX", (-90, -50, -75), (90, 85, 75), ("elevation", "flexion", "axial rotation")),
    "RightForeArm": JointLimit("ZYX", (0, -5, -80), (145, 5, 80), ("flexion", "carrying angle", "pronation")),
    "RightHand": JointLimit("YZX", (-80, -30, -10), (70, 20, 10), ("extension", "radial deviation", "twist")),
    "RightUpLeg": JointLimit("XYZ", (-120, -30, -45), (30, 45, 45), ("extension", "abduction", "internal rotation")),
    "RightLeg": JointLimit("XYZ", (0, -5, -15), (135, 5, 15), ("flexion", "varus", "tibial rotation")),
    "RightFoot": JointLimit("XYZ", (-35, -35, -25), (50, 15, 25), ("plantarflexion", "eversion", "adduction")),
}

MIRROR_SIGNS = {"X": 1.0, "Y": -1.0, "Z": -1.0}


def joint_limit(name: str) -> JointLimit:
    """The limit of TC21 joint ``name`` (left joints share the right side's numbers)."""
    key = name.replace("Left", "Right", 1) if name.startswith("Left") else name
    try:
        return _LIMITS[key]
    except KeyError:
        raise ConfigError(f"no joint limit for {name!r}; limits exist for the TC21 joints: {', '.join(TC21)}") from None


JOINT_LIMITS: dict[str, JointLimit] = {n: joint_limit(n) for n in TC21}


def _signs(name: str) -> np.ndarray:
    order = JOINT_LIMITS[name].order
    if not name.startswith("Left"):
        return np.ones(3)
    return np.array([MIRROR_SIGNS[a] for a in order])


def require_tc21(skeleton: Skeleton) -> None:
    """Raise :class:`ConfigError` unless the first 21 joints of ``skeleton`` are TC21 in order;
    the message names the first joint index that differs."""
    head = skeleton.names[: len(TC21)]
    if head != TC21:
        bad = next((i for i, (a, b) in enumerate(zip(head, TC21)) if a != b), len(head))
        got = head[bad] if bad < len(head) else "<missing>"
        raise ConfigError(
            "skeleton must start with the 21 TotalCapture joints in TC21 order; "
            f"joint {bad} is {got!r}, expected {TC21[bad]!r}"
        )


def joint_rotation(name: str, angles: np.ndarray) -> np.ndarray:
    """Local wxyz rotations ``(..., 4)`` of TC21 joint ``name`` from its anatomical ``angles`` ``(..., 3)``
    (radians, in the joint's Euler order; left joints mirrored, see the module docstring)."""
    return rotations.from_euler(np.asarray(angles, dtype=np.float64) * _signs(name), JOINT_LIMITS[name].order)


def joint_angles(name: str, local: np.ndarray) -> np.ndarray:
    """Anatomical angles ``(..., 3)`` (radians) of TC21 joint ``name``'s ``local`` wxyz rotations ``(..., 4)``."""
    local = np.asarray(local, dtype=np.float64)
    e = Rotation.from_quat(local.reshape(-1, 4), scalar_first=True).as_euler(JOINT_LIMITS[name].order)
    return (e * _signs(name)).reshape(local.shape[:-1] + (3,))


def anatomical_to_local(angles: np.ndarray) -> np.ndarray:
    """Local wxyz rotations ``(..., 21, 4)`` of the TC21 joints from anatomical ``angles`` ``(..., 21, 3)`` (radians)."""
    angles = np.asarray(angles, dtype=np.float64)
    return np.stack([joint_rotation(n, angles[..., j, :]) for j, n in enumerate(TC21)], axis=-2)


def local_to_anatomical(local: np.ndarray) -> np.ndarray:
    """Anatomical angles ``(..., 21, 3)`` (radians) of the first 21 ``local`` wxyz rotations ``(..., J, 4)``
    (J >= 21, TC21 order)."""
    local = np.asarray(local, dtype=np.float64)
    return np.stack([joint_angles(n, local[..., j, :]) for j, n in enumerate(TC21)], axis=-2)


@dataclass(frozen=True)
class LimitViolation:
    """The worst excursion of one joint angle outside its range over a motion."""

    joint: str
    movement: str
    frame: int
    value_deg: float
    range_deg: tuple[float, float]

    def __str__(self) -> str:
        lo, hi = self.range_deg
        return f"{self.joint} {self.movement} = {self.value_deg:.1f} deg at frame {self.frame} (allowed {lo:g}..{hi:g})"


def limit_violations(motion: Motion, tolerance_deg: float = 0.5) -> list[LimitViolation]:
    """Every TC21 joint angle of ``motion`` that leaves its range by more than ``tolerance_deg``.

    The motion's skeleton must start with the TC21 joints and have a T-pose rest pose in
    the frame of :mod:`.anthropometry`. The root's heading is free.
    """
    require_tc21(motion.skeleton)
    ang = np.degrees(local_to_anatomical(motion.rotations))
    out = []
    for j, name in enumerate(TC21):
        lim = JOINT_LIMITS[name]
        for k in range(3):
            lo, hi = lim.lo_deg[k], lim.hi_deg[k]
            if lo <= -180 and hi >= 180:
                continue
            excess = np.maximum(lo - ang[:, j, k], ang[:, j, k] - hi)
            f = int(np.argmax(excess))
            if excess[f] > tolerance_deg:
                out.append(LimitViolation(name, lim.movements[k], f, float(ang[f, j, k]), (lo, hi)))
    return out
