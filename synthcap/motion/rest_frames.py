"""Each joint's rest rotation: the frame it has when the rig stands in synthcap's canonical T-pose.

The canonical T-pose is the procedural default skeleton's rest pose
(:mod:`synthcap.motion.procedural.anthropometry`): world Z up, the performer facing -Y, arms
horizontal along +-X, legs vertical, feet forward, and every joint frame aligned with the
world: x the performer's left, y back, z up.

A rig's own rest pose (every local rotation the identity) need not be that pose.
TotalCapture's Vicon skeleton rests in a T-pose whose joint frames are x right, y back,
z down (the spine runs along -z of its frames; after the reader's Y-up -> Z-up change of
frame, along +y), so its identity pose lies on its back. The Bandai-Namco BVH rig folds every
bone onto its own frame's x axis: its identity pose is no pose at all. :func:`rest_frames`
finds, for every joint j, G_j: the world orientation of the rig's own frame j when the rig
stands in the canonical T-pose. With wxyz quaternions, column vectors (``v_world = R v_local``),
p the parent of j, F_j the world frame and L_j = F_p^-1 F_j the rig's local rotation:

- canonical frame of joint j: C_j = F_j G_j^-1 (the identity in the T-pose);
- canonical local rotation: l_j = G_p L_j G_j^-1; the root's: L_0 G_0^-1 (its canonical world
  orientation);
- canonical offsets: o'_j = G_p o_j: :meth:`RestFrames.canonical_skeleton` is the rig whose
  identity pose is the T-pose; forward kinematics of (o', l) gives the joint positions of (o, L).

Finding G (only the skeleton's rest pose, plus, for the twist of bones, the rig's motion):

1. body axes of the rest pose: up from Hips to Head, left from RightUpLeg to LeftUpLeg
   (through the rig's name table); W0 maps them to +Z and +X, snapped to the nearest
   axis-aligned rotation when within :data:`SNAP_DEG` (rigs are built axis-aligned). G_root = W0.
2. joints in tree order, each starting from its parent's G (its rest local rotation kept):
   the chest (Spine3) takes the frame that turns its rest up (to Head) and shoulder line
   (RightArm to LeftArm) to +Z and +X when the kept one is more than :data:`KEEP_DEG` off;
   each limb and spine bone (:data:`BONE_DIRECTIONS`) is swung by the smallest rotation onto
   its T-pose direction (arms along +-X, legs down, spine and neck up, feet forward and 27 deg down) when its
   kept direction is more than :data:`KEEP_DEG` off (a bone pointing the opposite way turns
   180 deg about the body's back axis). A rig whose rest pose is a T-pose keeps every frame
   (G = W0): the procedural default skeleton, the CMU BVH rigs and TotalCapture's.
3. twist: a bone's frame can turn about the bone without moving any joint, so positions alone
   cannot say how a rig's frames sit on a limb (Bandai's right leg and spine frames are
   turned 180 and 90 deg about the bone from its left leg's and pelvis's). Given the rig's
   motion, each upper arm and thigh takes the turn about its bone, a multiple of 90 deg, that
   puts the mean rotation of its elbow or knee (flexion: one-sided, so it has a direction)
   along the T-pose's flexion axis (:data:`HINGES`); the spine, neck and clavicles
   (:data:`TWISTING`; and a hinge whose motion hardly flexes it) the turn that makes their
   canonical local rotation smallest over the motion (the median angle), when that beats
   keeping the frame by :data:`TWIST_MARGIN_DEG`. The bones below keep their rest rotation
   relative to these (forearm to upper arm, shank to thigh, ...).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthcap import rotations
from synthcap.errors import MotionFormatError
from synthcap.motion.joint_sets import NameTableError, find_name_table
from synthcap.motion.skeleton import Motion, Skeleton

LEFT, BACK, UP = np.eye(3)
# Ankle to toe in the T-pose: forward and down by atan(1/2) = 27 deg, the default skeleton's
# flat foot (its toe tip on the floor), so feet within KEEP_DEG of a neutral foot keep theirs.
FOOT = -(2.0 * BACK + UP) / np.sqrt(5.0)
KEEP_DEG = 35.0
SNAP_DEG = 25.0
TWIST_MARGIN_DEG = 30.0
MIN_FLEXION_DEG = 3.0  # mean elbow / knee flexion (swing) that says which way the joint bends
_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _bone_directions() -> dict[str, tuple[tuple[str, ...], np.ndarray]]:
    """TC21 joint -> (TC21 joints its bone may end at, nearest first; () for the rig's own
    child) and the bone's direction in the canonical T-pose."""
    spine = ("Spine", "Spine1", "Spine2", "Spine3")
    out = {name: (spine[i + 1:], UP) for i, name in enumerate(spine[:-1])}
    out |= {"Neck": (("Head",), UP), "Head": ((), UP)}
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        arm = tuple(f"{side}{p}" for p in ("Shoulder", "Arm", "ForeArm", "Hand"))
        leg = tuple(f"{side}{p}" for p in ("UpLeg", "Leg", "Foot"))
        out |= {name: (arm[i + 1:], sign * LEFT) for i, name in enumerate(arm)}
        out |= {name: (leg[i + 1:], -UP) for i, name in enumerate(leg[:-1])}
        out[leg[-1]] = ((), FOOT)
    return out


BONE_DIRECTIONS = _bone_directions()


@dataclass(frozen=True)
class _Hinge:
    """The joint below an upper arm or thigh (elbow, knee) and its flexion axis in the
    T-pose: the rotation that bends it (forearm forward, shank back)."""

    child: int
    axis: np.ndarray


# The joints whose frames may sit turned about their bone on a rig (Bandai's spine, clavicles
# and right thigh): their twist is settled from the motion; the bones below them keep their
# rest rotation relative to them.
TWISTING = ("Spine", "Spine1", "Spine2", "Neck", "LeftShoulder", "RightShoulder")
# TC21 upper arm / thigh -> (its hinge child, the flexion axis in the canonical T-pose).
HINGES = {"LeftArm": ("LeftForeArm", -UP), "RightArm": ("RightForeArm", UP),
          "LeftUpLeg": ("LeftLeg", LEFT), "RightUpLeg": ("RightLeg", LEFT)}


@dataclass(frozen=True)
class RestFrames:
    """The rest rotations of one rig.

    Attributes:
        skeleton: the rig.
        frames: ``(J, 4)`` wxyz G_j: the world orientation of each joint's own frame in the
            canonical T-pose (facing -Y, Z up), per joint of ``skeleton``.
    """

    skeleton: Skeleton
    frames: np.ndarray

    @property
    def _parent_frames(self) -> np.ndarray:
        """``(J, 4)`` G of each joint's parent (the identity for the root)."""
        parents = self.skeleton.parents
        return np.where((parents >= 0)[:, None], self.frames[np.maximum(parents, 0)], _IDENTITY)

    def is_identity(self) -> bool:
        """True when the rig's rest pose is the canonical T-pose (every G the identity)."""
        return bool(np.all(rotations.angle_between(self.frames, _IDENTITY) < 1e-9))

    def tpose_local(self) -> np.ndarray:
        """``(J, 4)`` the rig's local rotations of the T-pose, L_j = G_p^-1 G_j (root: G_0)."""
        return rotations.canonical(rotations.multiply(rotations.conjugate(self._parent_frames), self.frames))

    def to_canonical(self, local: np.ndarray) -> np.ndarray:
        """Rig local rotations ``local`` ``(..., J, 4)`` wxyz -> canonical ones, l_j = G_p L_j G_j^-1."""
        out = rotations.multiply(rotations.multiply(self._parent_frames, local), rotations.conjugate(self.frames))
        return rotations.canonical(out)

    def from_canonical(self, local: np.ndarray) -> np.ndarray:
        """Canonical local rotations ``local`` ``(..., J, 4)`` wxyz -> the rig's, L_j = G_p^-1 l_j G_j."""
        out = rotations.multiply(rotations.multiply(rotations.conjugate(self._parent_frames), local), self.frames)
        return rotations.canonical(out)

    def canonical_skeleton(self) -> Skeleton:
        """The rig with offsets o'_j = G_p o_j: its identity pose is the canonical T-pose."""
        sk = self.skeleton
        offsets = sk.offsets.copy()
        offsets[1:] = rotations.rotate(self._parent_frames[1:], sk.offsets[1:])
        return Skeleton(sk.names, sk.parents, offsets, sk.is_end_site)

    def canonical_motion(self, motion: Motion) -> Motion:
        """``motion`` (of this rig) on :meth:`canonical_skeleton`: the same joint positions."""
        return Motion(self.canonical_skeleton(), motion.root_positions, self.to_canonical(motion.rotations),
                      motion.fps, motion.name)


def rest_frames(skeleton: Skeleton, motion: Motion | None = None) -> RestFrames:
    """The rest rotations of ``skeleton`` (see the module notes); ``motion`` (of this rig)
    settles the twist of its bones.

    Raises:
        MotionFormatError: the rig has no name table, or its rest pose gives no up and left
            axes (Hips, Head, LeftUpLeg, RightUpLeg coincide): its T-pose is undetermined.
    """
    roles, axes = _roles(skeleton)
    joints = _rig_joints(skeleton)
    hinges = {joints[tc]: _Hinge(joints[child], axis) for tc, (child, axis) in HINGES.items()
              if tc in joints and child in joints and joints[child] != joints[tc]}
    twisting = {joints[tc] for tc in TWISTING if tc in joints} - {joints["Hips"]}
    rest = skeleton.rest_positions()
    frames = np.empty((skeleton.num_joints, 4))
    for j in range(skeleton.num_joints):
        p = skeleton.parents[j]
        frame = _body_rotation(rest, axes) if p < 0 else frames[p]
        role = roles.get(j)
        if role is not None:
            frame = role(frame, rest)
        if motion is not None and j in hinges:
            frame = _hinge_twist(skeleton, rest, j, frame, frames[p], motion.rotations[:, j], hinges[j],
                                 _chain_rotation(skeleton, motion, j, hinges[j].child))
        elif motion is not None and j in twisting:
            frame = _settle_twist(skeleton, rest, j, frame, frames[p], motion.rotations[:, j])
        frames[j] = frame
    return RestFrames(skeleton, rotations.canonical(frames))


# ---------------------------------------------------------------------------- the steps
def _rig_joints(skeleton: Skeleton) -> dict[str, int]:
    """TC21 name -> index of the rig joint standing for it (only those the rig has)."""
    try:
        table = find_name_table(skeleton.names)
    except NameTableError as exc:
        raise MotionFormatError(f"cannot find the T-pose of this rig: {exc}") from None
    return {tc: skeleton.names.index(src) for tc, src in table.targets.items() if src in skeleton.names}


def _roles(skeleton: Skeleton) -> tuple[dict[int, "_ChestFrame | _BoneSwing"], tuple[int, int, int, int]]:
    """Rig joint index -> the correction of its frame (chest or bone; see the module notes),
    and the rig joints of Hips, Head, LeftUpLeg, RightUpLeg (the body axes)."""
    joints = _rig_joints(skeleton)
    for needed in ("Hips", "Head", "LeftUpLeg", "RightUpLeg"):
        if needed not in joints:
            raise MotionFormatError(f"cannot find the T-pose of this rig: it has no joint for {needed}")
    roles: dict[int, _ChestFrame | _BoneSwing] = {}
    rest = skeleton.rest_positions()
    for tc, (ends, direction) in BONE_DIRECTIONS.items():
        j = joints.get(tc)
        if j is None or j in roles or j == joints["Hips"]:
            continue
        # the nearest joint of the chain away from j (a rig's missing spine joints sit on their parents)
        end = next((joints[e] for e in ends if e in joints and np.linalg.norm(rest[joints[e]] - rest[j]) > 1e-6), None)
        if end is None and not ends:
            end = _own_child(skeleton, j)
        if end is not None:
            roles[j] = _BoneSwing(j, end, direction)
    if "Spine3" in joints and "LeftArm" in joints and "RightArm" in joints:
        chest = joints["Spine3"]
        if chest != joints["Hips"]:
            roles[chest] = _ChestFrame(chest, joints["Head"], joints["LeftArm"], joints["RightArm"])
    return roles, (joints["Hips"], joints["Head"], joints["LeftUpLeg"], joints["RightUpLeg"])


def _own_child(skeleton: Skeleton, j: int) -> int | None:
    """The first child of rig joint ``j`` with a non-zero rest offset (an end site counts)."""
    return next((c for c in skeleton.children(j) if np.linalg.norm(skeleton.offsets[c]) > 1e-6), None)


def _body_rotation(rest: np.ndarray, axes: tuple[int, int, int, int]) -> np.ndarray:
    """W0: the rotation taking the rest pose's left and up to +X and +Z, snapped to the
    nearest axis-aligned rotation when within SNAP_DEG."""
    hips, head, left_leg, right_leg = axes
    up, left = rest[head] - rest[hips], rest[left_leg] - rest[right_leg]
    if np.linalg.norm(up) < 1e-6 or np.linalg.norm(np.cross(up, left)) < 1e-6 * max(np.linalg.norm(left), 1e-9):
        raise MotionFormatError("cannot find the T-pose of this rig: its rest pose gives no up (Hips to Head) and "
                                "left (RightUpLeg to LeftUpLeg) axes")
    matrix = _triad(up, left, UP, LEFT)
    snapped = np.zeros((3, 3))
    rows = np.argmax(np.abs(matrix), axis=1)
    snapped[np.arange(3), rows] = np.sign(matrix[np.arange(3), rows])
    if len(set(rows)) == 3 and np.linalg.det(snapped) > 0:
        angle = np.degrees(np.arccos(np.clip((np.trace(snapped.T @ matrix) - 1.0) / 2.0, -1.0, 1.0)))
        if angle < SNAP_DEG:
            matrix = snapped
    return rotations.from_matrix(matrix)


def _triad(primary: np.ndarray, secondary: np.ndarray, to_primary: np.ndarray, to_secondary: np.ndarray) -> np.ndarray:
    """The rotation matrix taking unit ``primary`` exactly to ``to_primary`` and the part of
    ``secondary`` orthogonal to it onto the part of ``to_secondary`` orthogonal to that."""
    def basis(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        a = a / np.linalg.norm(a)
        b = b - np.dot(b, a) * a
        b = b / np.linalg.norm(b)
        return np.stack([a, b, np.cross(a, b)], axis=1)

    return basis(to_primary, to_secondary) @ basis(primary, secondary).T


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    cos = np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


@dataclass(frozen=True)
class _ChestFrame:
    """Spine3: up to the head, shoulder line to the left (see the module notes)."""

    chest: int
    head: int
    left_arm: int
    right_arm: int

    def __call__(self, frame: np.ndarray, rest: np.ndarray) -> np.ndarray:
        up, left = rest[self.head] - rest[self.chest], rest[self.left_arm] - rest[self.right_arm]
        if np.linalg.norm(np.cross(up, left)) < 1e-9:
            return frame
        kept = rotations.to_matrix(frame)
        if max(_angle_deg(kept @ up, UP), _angle_deg(kept @ left, LEFT)) <= KEEP_DEG:
            return frame
        return rotations.from_matrix(_triad(up, left, UP, LEFT))


@dataclass(frozen=True)
class _BoneSwing:
    """A bone from rig joint ``start`` to ``end`` swung onto its T-pose ``direction``."""

    start: int
    end: int
    direction: np.ndarray

    def __call__(self, frame: np.ndarray, rest: np.ndarray) -> np.ndarray:
        now = rotations.rotate(frame, rest[self.end] - rest[self.start])
        angle = _angle_deg(now, self.direction)
        if angle <= KEEP_DEG:
            return frame
        if angle > 175.0:  # opposite: half a turn about the body's back axis (or left, for a bone along it)
            axis = BACK if abs(np.dot(self.direction, BACK)) < 0.9 else LEFT
            swing = rotations.from_axis_angle(np.pi * axis)
        else:
            axis = np.cross(now, self.direction)
            swing = rotations.from_axis_angle(axis / np.linalg.norm(axis) * np.radians(angle))
        return rotations.multiply(swing, frame)


def _bone_axis(skeleton: Skeleton, rest: np.ndarray, j: int) -> np.ndarray | None:
    """Unit direction (rig joint j's frame at rest) of its bone when all its children lie on
    one line from it (a single-child joint); None otherwise (no child, or a branching joint)."""
    children = [c for c in skeleton.children(j) if np.linalg.norm(skeleton.offsets[c]) > 1e-6]
    if not children:
        return None
    axis = skeleton.offsets[children[0]] / np.linalg.norm(skeleton.offsets[children[0]])
    for c in children[1:]:
        if np.linalg.norm(np.cross(axis, skeleton.offsets[c])) > 1e-3 * np.linalg.norm(skeleton.offsets[c]):
            return None
    return axis


def _settle_twist(skeleton: Skeleton, rest: np.ndarray, j: int, frame: np.ndarray, parent: np.ndarray,
                  local: np.ndarray) -> np.ndarray:
    """``frame`` turned about joint j's bone by the multiple of 90 deg that makes its canonical
    local rotations ``G_p L_j G_j^-1`` over the motion smallest (median angle), if that beats
    the unturned frame by TWIST_MARGIN_DEG."""
    axis = _bone_axis(skeleton, rest, j)
    if axis is None or not len(local):
        return frame
    turns = _turns(frame, axis)
    lifted = rotations.multiply(parent, local)
    spread = [float(np.median(rotations.angle_between(lifted, turn[None]))) for turn in turns]
    best = int(np.argmin(spread))
    return turns[best] if spread[best] < spread[0] - np.radians(TWIST_MARGIN_DEG) else frame


def _swing(q: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The swing part of rotations ``q (..., 4)``: q with its twist about unit ``axis`` taken
    off (q = swing twist; the forearm's pronation about itself is no elbow flexion)."""
    twist = np.concatenate([q[..., :1], (q[..., 1:] @ axis)[..., None] * axis], axis=-1)
    norm = np.linalg.norm(twist, axis=-1, keepdims=True)
    twist = np.where(norm > 1e-9, twist / np.maximum(norm, 1e-12), np.array([1.0, 0.0, 0.0, 0.0]))
    return rotations.multiply(q, rotations.conjugate(twist))


def _chain_rotation(skeleton: Skeleton, motion: Motion, top: int, bottom: int) -> np.ndarray:
    """``(T, 4)`` rotation of rig joint ``bottom``'s frame relative to ``top``'s (its ancestor)."""
    out = motion.rotations[:, bottom]
    j = skeleton.parents[bottom]
    while j != top:
        out = rotations.multiply(motion.rotations[:, j], out)
        j = skeleton.parents[j]
    return out


def _turns(frame: np.ndarray, axis: np.ndarray) -> list[np.ndarray]:
    """``frame`` turned about its local ``axis`` by 0, 90, 180 and 270 deg."""
    return [rotations.multiply(frame, rotations.from_axis_angle(k * np.pi / 2 * axis)) for k in range(4)]


def _hinge_twist(skeleton: Skeleton, rest: np.ndarray, j: int, frame: np.ndarray, parent: np.ndarray,
                 local: np.ndarray, hinge: "_Hinge", child_local: np.ndarray) -> np.ndarray:
    """``frame`` of an upper arm or thigh turned about its bone (a multiple of 90 deg) so that
    its child's mean rotation over the motion, the flexion of the elbow or knee (one-sided,
    so its mean has a direction), lies along the T-pose's flexion axis; when the motion
    hardly flexes the joint, as :func:`_settle_twist`."""
    axis = _bone_axis(skeleton, rest, j)
    if axis is None:
        return frame
    flexion = rotations.to_axis_angle(_swing(child_local, axis)).mean(axis=0)  # in frame j's coordinates
    if np.linalg.norm(flexion) < np.radians(MIN_FLEXION_DEG):
        return _settle_twist(skeleton, rest, j, frame, parent, local)
    turns = _turns(frame, axis)
    fit = [float(np.dot(rotations.rotate(turn, flexion), hinge.axis)) for turn in turns]
    return turns[int(np.argmax(fit))]
