"""Which anatomical segment (pelvis, torso, left thigh, ...) each skeleton joint drives.

Every rig maps onto one fixed list of 16 segments, :data:`SEGMENTS`, so part label ``k``
means the same body part whatever the rig (label ``k`` is ``SEGMENTS[k - 1]``, 0 is the
background). A joint's segment is the segment of the body that the joint rotates: the bones
from the joint to its children.

Classification goes through the skeleton's :class:`NameTable`: the rig joint a TC21 joint
maps to starts that TC21 joint's segment, and every unmapped joint inherits the segment of
its parent (CMU ``LHipJoint`` -> pelvis, ``LeftToeBase`` -> foot, ``Neck1`` -> neck). When no
table fits, :func:`classify_by_proportions` reads the rest pose instead (see there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthcap.errors import SynthcapError
from synthcap.motion.joint_sets import TC21, NameTable, NameTableError, find_name_table
from synthcap.motion.skeleton import Skeleton

SEGMENTS: tuple[str, ...] = (
    "pelvis", "torso", "neck", "head",
    "right_upper_arm", "right_forearm", "right_hand",
    "left_upper_arm", "left_forearm", "left_hand",
    "right_thigh", "right_shin", "right_foot",
    "left_thigh", "left_shin", "left_foot",
)  # fmt: skip

# The segment each TC21 joint starts (shoulder girdles belong to the torso).
TC21_SEGMENT: dict[str, str] = {
    "Hips": "pelvis", "Spine": "torso", "Spine1": "torso", "Spine2": "torso", "Spine3": "torso",
    "Neck": "neck", "Head": "head",
    "RightShoulder": "torso", "RightArm": "right_upper_arm", "RightForeArm": "right_forearm",
    "RightHand": "right_hand",
    "LeftShoulder": "torso", "LeftArm": "left_upper_arm", "LeftForeArm": "left_forearm",
    "LeftHand": "left_hand",
    "RightUpLeg": "right_thigh", "RightLeg": "right_shin", "RightFoot": "right_foot",
    "LeftUpLeg": "left_thigh", "LeftLeg": "left_shin", "LeftFoot": "left_foot",
}  # fmt: skip
assert set(TC21_SEGMENT) == set(TC21) and set(TC21_SEGMENT.values()) == set(SEGMENTS)

UP = np.array([0.0, 0.0, 1.0])


def segment_kind(segment: str) -> str:
    """The segment without its side: ``"left_thigh"`` -> ``"thigh"`` (axial ones unchanged).

    Args:
        segment: an entry of :data:`SEGMENTS`.

    Returns:
        The side-free kind (``"pelvis"``, ``"thigh"``, ``"upper_arm"``, ...).
    """
    return segment.split("_", 1)[1] if segment.startswith(("left_", "right_")) else segment


def segment_side(segment: str) -> int:
    """The side of a segment.

    Args:
        segment: an entry of :data:`SEGMENTS`.

    Returns:
        +1 for left segments, -1 for right ones, 0 for the axial ones.
    """
    return 1 if segment.startswith("left_") else -1 if segment.startswith("right_") else 0


@dataclass(frozen=True)
class Classification:
    """Segments of a skeleton's joints and the body's facing in the rest pose.

    Attributes:
        segments: per joint, the entry of :data:`SEGMENTS` it drives.
        forward: unit horizontal world vector the rest pose faces.
        left: unit horizontal world vector to the body's left (``UP x forward``).
        method: ``"name_table:<rig>"`` or ``"proportions"``.
    """

    segments: tuple[str, ...]
    forward: np.ndarray
    left: np.ndarray
    method: str


def classify(skeleton: Skeleton, table: NameTable | None = None, positions: np.ndarray | None = None) -> Classification:
    """Classify a skeleton's joints into :data:`SEGMENTS` through a name table.

    Falls back to :func:`classify_by_proportions` when ``table`` is None and no registered
    table fits the joint names.

    Args:
        skeleton: any rig.
        table: maps the rig onto TC21; None takes the registered table that fits.
        positions: ``(J, 3)`` world joint positions (Z-up, m) of a standing pose, for the
            facing; None takes the rest pose.

    Returns:
        The classification (segments, forward and left axes in the world frame, method).

    Raises:
        SynthcapError: the proportions fallback meets a skeleton of zero height.
    """
    rest = skeleton.rest_positions() if positions is None else positions
    if table is None:
        try:
            table = find_name_table(skeleton.names)
        except NameTableError:
            return classify_by_proportions(skeleton, rest)
    segments = _segments_from_table(skeleton, table)
    left = _left_axis(rest, segments)
    if left is None:
        forward = _forward_from_feet(skeleton, rest)
        left = np.cross(UP, forward)
    return Classification(segments, np.cross(left, UP), left, f"name_table:{table.rig}")


def _segments_from_table(skeleton: Skeleton, table: NameTable) -> tuple[str, ...]:
    start: dict[str, str] = {}
    for tc_name in TC21:  # proximal first, so a joint mapped twice keeps its proximal segment
        rig = table.targets.get(tc_name)
        if rig in skeleton.names and rig not in start:
            start[rig] = TC21_SEGMENT[tc_name]
    out: list[str] = []
    for j, name in enumerate(skeleton.names):
        parent = skeleton.parents[j]
        out.append(start.get(name, out[parent] if parent >= 0 else "pelvis"))
    return tuple(out)


def _left_axis(rest: np.ndarray, segments: tuple[str, ...]) -> np.ndarray | None:
    """Horizontal unit vector from the right limb roots to the left ones, if the rig has sides."""
    diff = np.zeros(3)
    for kind in ("thigh", "upper_arm"):
        lefts = [i for i, s in enumerate(segments) if s == f"left_{kind}"]
        rights = [i for i, s in enumerate(segments) if s == f"right_{kind}"]
        if lefts and rights:
            diff += rest[lefts[0]] - rest[rights[0]]
    diff[2] = 0.0
    n = np.linalg.norm(diff)
    return diff / n if n > 1e-6 else None


def pose_height(rest: np.ndarray) -> float:
    """Vertical extent of joint positions.

    Args:
        rest: ``(J, 3)`` world joint positions (Z-up, m).

    Returns:
        ``max z - min z`` (m).
    """
    return float(np.ptp(rest[:, 2]))


def _forward_from_feet(skeleton: Skeleton, rest: np.ndarray) -> np.ndarray:
    """Toes are in front of the hips: the horizontal mean of the two lowest leaves from the root.

    Falls back to -Y (a Y-up file facing +Z, converted to Z-up) when the feet give no direction.
    """
    leaves = [j for j in range(skeleton.num_joints) if not skeleton.children(j)]
    lowest = sorted(leaves, key=lambda j: rest[j, 2])[:2]
    v = (rest[lowest] - rest[0]).sum(axis=0)
    v[2] = 0.0
    n = np.linalg.norm(v)
    if n < 0.02 * max(pose_height(rest), 1e-9):
        return np.array([0.0, -1.0, 0.0])
    return v / n


def classify_by_proportions(skeleton: Skeleton, positions: np.ndarray | None = None) -> Classification:
    """Classify by the tree's shape and bone lengths, for rigs without a name table.

    With ``h`` the height and ``z`` a joint's height above the lowest joint divided by ``h``:

    - the *axial chain* is the path from the root to the highest joint: root -> pelvis,
      ``z <= 0.81`` torso, ``z <= 0.875`` neck, above head;
    - every branch off the axial chain is a *leg* if it reaches below ``z = 0.3``, an *arm*
      if its bones are longer than ``0.25 h`` in all, else it takes its parent's segment;
    - along a limb's main path (to its farthest leaf), the two longest consecutive bones
      (the most distal pair within 10 % of the longest) are upper arm + forearm (thigh +
      shin); joints before them are torso (pelvis), joints after them hand (foot); side
      branches (fingers) take their parent's segment.

    Sides come from the facing given by the toes (:func:`_forward_from_feet`).

    Args:
        skeleton: any rig.
        positions: ``(J, 3)`` world joint positions (Z-up, m) of a standing pose (arms spread
            or hanging); None takes the rest pose.

    Returns:
        The classification, method ``"proportions"``.

    Raises:
        SynthcapError: the pose has zero height.
    """
    rest = skeleton.rest_positions() if positions is None else positions
    h = pose_height(rest)
    if not h > 0:
        raise SynthcapError("cannot classify segments of a skeleton with zero rest height")
    z = (rest[:, 2] - rest[:, 2].min()) / h
    forward = _forward_from_feet(skeleton, rest)
    left = np.cross(UP, forward)
    axial = _ancestors(skeleton, int(np.argmax(rest[:, 2])))
    start: dict[int, str] = {}
    for j in range(1, skeleton.num_joints):
        if j not in axial and int(skeleton.parents[j]) in axial:
            start.update(_limb_segments(skeleton, rest, z, left, j))
    segments: list[str] = []
    for j in range(skeleton.num_joints):
        if j in axial:
            seg = "pelvis" if j == 0 else _axial_segment(z[j])
        else:
            seg = start.get(j, segments[int(skeleton.parents[j])] if j else "pelvis")
        segments.append(seg)
    return Classification(tuple(segments), forward, left, "proportions")


def _ancestors(skeleton: Skeleton, j: int) -> set[int]:
    out = {j}
    while skeleton.parents[j] >= 0:
        j = int(skeleton.parents[j])
        out.add(j)
    return out


def _subtree(skeleton: Skeleton, j: int) -> list[int]:
    out = [j]
    for k in range(j + 1, skeleton.num_joints):
        if skeleton.parents[k] in out:
            out.append(k)
    return out


def _axial_segment(z: float) -> str:
    return "torso" if z <= 0.81 else "neck" if z <= 0.875 else "head"


def _limb_segments(skeleton: Skeleton, rest: np.ndarray, z: np.ndarray, left: np.ndarray, root: int) -> dict[int, str]:
    """Segments starting along the main path of the branch that begins at ``root``."""
    members = _subtree(skeleton, root)
    attach = int(skeleton.parents[root])
    lengths = {j: float(np.linalg.norm(rest[j] - rest[skeleton.parents[j]])) for j in members}
    side = "left" if float(np.mean((rest[members] - rest[attach]) @ left)) > 0 else "right"
    is_leg = z[members].min() < 0.3
    if not is_leg and sum(lengths.values()) < 0.25 * pose_height(rest):
        return {}
    leaves = [j for j in members if not skeleton.children(j)]
    tip = max(leaves, key=lambda j: np.linalg.norm(rest[j] - rest[attach]))
    path = [tip]
    while path[-1] != root:
        path.append(int(skeleton.parents[path[-1]]))
    path = [attach] + path[::-1]  # path[k] -> path[k + 1] is bone k
    bones = [lengths[j] for j in path[1:]]
    pairs = np.array([a + b for a, b in zip(bones, bones[1:])])
    # long clavicles (CMU) rival the forearm: among near-best pairs take the most distal
    k = int(np.flatnonzero(pairs >= 0.9 * pairs.max())[-1]) if len(pairs) else 0
    names = ("pelvis", "thigh", "shin", "foot") if is_leg else ("torso", "upper_arm", "forearm", "hand")
    out = {}
    for i, j in enumerate(path[1:], start=1):  # joint path[i] starts bone i
        kind = names[0] if i < k else names[1] if i == k else names[2] if i == k + 1 else names[3]
        out[j] = kind if kind in ("pelvis", "torso") else f"{side}_{kind}"
    return out
