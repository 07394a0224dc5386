"""The default TotalCapture-like 21-joint skeleton, built from anthropometric proportions.

Frame (rest pose = T-pose): world Z up, metres; the subject FACES -Y, so +X is the
subject's LEFT and -X the right (the Z-up image of the usual Y-up BVH convention: facing
+Z with the left arm on +X). Arms are horizontal along +-X, palms down; legs vertical;
feet flat on the floor z = 0 with the toes pointing -Y. All rest rotations are identity,
so every joint's local frame is aligned with the world at rest: X = subject's left,
Y = backward, Z = up.

Segment lengths are fractions of stature H from Winter, "Biomechanics and Motor Control
of Human Movement" (4th ed., 2009), Fig. 4.1 (after Drillis & Contini, 1966):
greater trochanter (hip) 0.530, knee 0.285, ankle 0.039, shoulder 0.818, chin 0.870,
shoulder width 0.259, upper arm 0.186, forearm 0.146, hand 0.108, foot length 0.152.
Where Winter gives no joint centre (hip-joint separation, spine levels, neck, head) the
values below are stated assumptions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthcap.errors import ConfigError
from synthcap.motion.joint_sets import TC21, TC21_PARENTS, find_name_table
from synthcap.motion.rest_frames import rest_frames
from synthcap.motion.skeleton import Motion, Skeleton

END_SITES: tuple[tuple[str, str], ...] = (
    ("HeadTop_End", "Head"),
    ("RightHand_End", "RightHand"),
    ("LeftHand_End", "LeftHand"),
    ("RightToe_End", "RightFoot"),
    ("LeftToe_End", "LeftFoot"),
)


@dataclass(frozen=True)
class Proportions:
    """Joint heights and segment lengths as fractions of stature (see module docstring)."""

    hip_joint: float = 0.530  # Winter: greater trochanter height ~ hip joint centre
    knee: float = 0.285
    ankle: float = 0.039
    shoulder: float = 0.818
    shoulder_width: float = 0.259  # between the two shoulder (gleno-humeral) joints
    upper_arm: float = 0.186
    forearm: float = 0.146
    hand: float = 0.108
    foot_length: float = 0.152
    heel_to_ankle: float = 0.25  # ankle sits a quarter of the foot length in front of the heel
    # Assumptions (no Winter value): inter-hip-joint distance ~0.55 x Winter's hip width 0.191.
    hip_separation: float = 0.105
    pelvis: float = 0.560  # Hips root, a little above the hip joints
    spine: tuple[float, float, float, float] = (0.600, 0.655, 0.710, 0.765)  # Spine..Spine3
    neck: float = 0.840  # C7, just above the shoulders
    head: float = 0.880  # skull base, near Winter's chin height 0.870
    clavicle_inset: float = 0.02  # sterno-clavicular joint's distance from the midline
    clavicle_height: float = 0.810


def default_skeleton(height: float = 1.75, proportions: Proportions = Proportions()) -> Skeleton:
    """The TC21 skeleton (TC21 order) plus end sites, standing in a T-pose.

    Args:
        height: stature in metres, floor to head top (the skeleton's ``height()``).
        proportions: fractions of stature.

    Returns:
        A Skeleton whose first 21 joints are :data:`TC21` in order, followed by the end
        sites HeadTop_End, RightHand_End, LeftHand_End, RightToe_End, LeftToe_End. The
        root (Hips) rest offset is its world position; the toe tips touch z = 0.
    """
    if not (np.isfinite(height) and 0.5 <= height <= 2.5):
        raise ConfigError(f"default_skeleton: height must be in [0.5, 2.5] metres, got {height!r}")
    world = _rest_positions(proportions)
    names = TC21 + tuple(n for n, _ in END_SITES)
    parents = TC21_PARENTS + tuple(TC21.index(p) for _, p in END_SITES)
    offsets = np.array([world[n] - (world[names[p]] if p >= 0 else 0.0) for n, p in zip(names, parents)])
    ends = np.array([False] * len(TC21) + [True] * len(END_SITES))
    return Skeleton(names, np.array(parents), offsets * height, ends)


def _rest_positions(p: Proportions) -> dict[str, np.ndarray]:
    """World rest positions in units of stature, keyed by joint name (right side on -X)."""
    toe_forward = p.foot_length * (1.0 - p.heel_to_ankle)
    pos: dict[str, tuple[float, float, float]] = {
        "Hips": (0.0, 0.0, p.pelvis),
        "Spine": (0.0, 0.0, p.spine[0]),
        "Spine1": (0.0, 0.0, p.spine[1]),
        "Spine2": (0.0, 0.0, p.spine[2]),
        "Spine3": (0.0, 0.0, p.spine[3]),
        "Neck": (0.0, 0.0, p.neck),
        "Head": (0.0, 0.0, p.head),
        "HeadTop_End": (0.0, 0.0, 1.0),
    }
    for side, sign in (("Right", -1.0), ("Left", 1.0)):
        shoulder_x = p.shoulder_width / 2.0
        hip_x = p.hip_separation / 2.0
        pos[f"{side}Shoulder"] = (sign * p.clavicle_inset, 0.0, p.clavicle_height)
        pos[f"{side}Arm"] = (sign * shoulder_x, 0.0, p.shoulder)
        pos[f"{side}ForeArm"] = (sign * (shoulder_x + p.upper_arm), 0.0, p.shoulder)
        pos[f"{side}Hand"] = (sign * (shoulder_x + p.upper_arm + p.forearm), 0.0, p.shoulder)
        pos[f"{side}Hand_End"] = (sign * (shoulder_x + p.upper_arm + p.forearm + p.hand), 0.0, p.shoulder)
        pos[f"{side}UpLeg"] = (sign * hip_x, 0.0, p.hip_joint)
        pos[f"{side}Leg"] = (sign * hip_x, 0.0, p.knee)
        pos[f"{side}Foot"] = (sign * hip_x, 0.0, p.ankle)
        pos[f"{side}Toe_End"] = (sign * hip_x, -toe_forward, 0.0)
    return {k: np.array(v) for k, v in pos.items()}


# ---------------------------------------------------------------------------- performers that differ
# A performer's skeleton is a clip's skeleton with its segments scaled, one log-normal factor
# per segment class (both sides alike), then scaled as a whole to a sampled stature.
# Stature: adult stature sd is about 6.5-7 cm (US Army ANSUR 1988: men 175.6 +- 6.7 cm;
# women about 163 +- 6.4 cm): a log-sd of ~0.038 around a body shape's height (the generator's
# `[body] height_sd`). Proportions: segment lengths relative to stature vary by a few percent
# between adults (`[body] proportion_sd`, log-sd per class; chosen 0.03, independent classes).
SEGMENT_CLASSES: tuple[str, ...] = (
    "trunk", "head", "shoulder", "upper_arm", "forearm", "hand", "pelvis", "thigh", "shank", "foot",
)  # fmt: skip
# The class of the bone that ends at each TC21 joint (Hips: the root, scaled with the legs).
_BONE_CLASS: dict[str, str] = {
    "Spine": "trunk", "Spine1": "trunk", "Spine2": "trunk", "Spine3": "trunk", "Neck": "trunk", "Head": "head",
    **{f"{s}{p}": c for s in ("Right", "Left") for p, c in (
        ("Shoulder", "shoulder"), ("Arm", "shoulder"), ("ForeArm", "upper_arm"), ("Hand", "forearm"),
        ("UpLeg", "pelvis"), ("Leg", "thigh"), ("Foot", "shank"))},
}  # fmt: skip
# Bones below these joints (fingers, toes, end sites) belong to the extremity.
_EXTREMITY: dict[str, str] = {"Head": "head", "RightHand": "hand", "LeftHand": "hand", "RightFoot": "foot", "LeftFoot": "foot"}
HEAD_TOP_FRACTION = Proportions().head  # the Head joint's height as a fraction of stature


@dataclass(frozen=True)
class SegmentScales:
    """Length factors per segment class (:data:`SEGMENT_CLASSES`), 1 = the clip's own."""

    trunk: float = 1.0
    head: float = 1.0
    shoulder: float = 1.0
    upper_arm: float = 1.0
    forearm: float = 1.0
    hand: float = 1.0
    pelvis: float = 1.0
    thigh: float = 1.0
    shank: float = 1.0
    foot: float = 1.0

    def as_dict(self) -> dict[str, float]:
        """The factors keyed by segment class, in :data:`SEGMENT_CLASSES` order."""
        return {c: float(getattr(self, c)) for c in SEGMENT_CLASSES}


def sample_segment_scales(rng: np.random.Generator, sd: float) -> SegmentScales:
    """Independent log-normal factors of log-sd ``sd`` per class, clipped to [0.8, 1.25].

    Args:
        rng: the generator the factors are drawn from (one normal draw per class, in
            :data:`SEGMENT_CLASSES` order; none when ``sd`` is 0).
        sd: log-space standard deviation, in [0, 0.2]; 0 gives all factors 1.

    Returns:
        The sampled :class:`SegmentScales`.

    Raises:
        ConfigError: ``sd`` is not finite or outside [0, 0.2].
    """
    if not (np.isfinite(sd) and 0 <= sd <= 0.2):
        raise ConfigError(f"segment proportion sd must lie in [0, 0.2], got {sd!r}")
    draws = np.clip(np.exp(rng.normal(0.0, sd, len(SEGMENT_CLASSES))), 0.8, 1.25) if sd > 0 else np.ones(len(SEGMENT_CLASSES))
    return SegmentScales(**dict(zip(SEGMENT_CLASSES, draws.tolist())))


def bone_classes(skeleton: Skeleton) -> tuple[str, ...]:
    """The segment class of the bone that ends at each joint of ``skeleton`` (``"root"`` for
    the root and the joints above the rig's Hips), through the rig's name table: mapped joints
    by their TC21 name; joints below a hand, foot or head that extremity; other unmapped joints
    the class of their nearest mapped descendant (the trunk's when one of those is a trunk joint)."""
    names = skeleton.names
    tc_of = {src: tc for tc, src in find_name_table(names).targets.items() if src in names}
    classes: list[str | None] = [None] * len(names)
    for j, name in enumerate(names):
        p, extremity = skeleton.parents[j], None
        while p >= 0 and extremity is None:
            extremity = _EXTREMITY.get(tc_of.get(names[p], ""))
            p = skeleton.parents[p]
        tc = tc_of.get(name)
        classes[j] = "root" if tc == "Hips" else _BONE_CLASS.get(tc or "") or extremity
    for j in reversed(range(len(names))):  # children come after parents: fill unmapped joints bottom-up
        if classes[j] is None:
            below = [classes[c] for c in skeleton.children(j) if classes[c] is not None]
            classes[j] = "trunk" if "trunk" in below else (below[0] if below else "root")
    return tuple(c or "root" for c in classes)


def proportioned_skeleton(skeleton: Skeleton, scales: SegmentScales) -> Skeleton:
    """``skeleton`` with every bone scaled by its class's factor (:func:`bone_classes`); root
    bones by the mean of the thigh and shank factors (the hips' height follows the legs).

    Args:
        skeleton: any rig :func:`~synthcap.motion.joint_sets.find_name_table` recognises
            (offsets in metres, parent frame).
        scales: the factor of each segment class.

    Returns:
        A new Skeleton with the same names, parents and end sites, each offset ``(3,)``
        multiplied by its bone's factor (directions unchanged).

    Raises:
        NameTableError: no joint-name table matches ``skeleton``'s names.
    """
    factor = {**scales.as_dict(), "root": 0.5 * (scales.thigh + scales.shank)}
    k = np.array([factor[c] for c in bone_classes(skeleton)])
    return Skeleton(skeleton.names, skeleton.parents, skeleton.offsets * k[:, None], skeleton.is_end_site)


def _tpose_heights(skeleton: Skeleton) -> tuple[np.ndarray, tuple[str, ...]]:
    canonical = rest_frames(skeleton).canonical_skeleton()
    return canonical.rest_positions()[:, 2], canonical.names


def standing_height(skeleton: Skeleton) -> float:
    """The stature (m) of ``skeleton``: floor to head top standing in the canonical T-pose
    (:mod:`synthcap.motion.rest_frames`), the floor at its lowest joint; a rig without a
    head-top end site (its highest point the Head joint) gets the head top from the Head
    joint's height at :data:`HEAD_TOP_FRACTION` of stature (Winter's skull base)."""
    z, names = _tpose_heights(skeleton)
    floor = float(z.min())
    head = names.index(find_name_table(names).source("Head"))
    if z.max() - z[head] < 0.02:  # no head top above the Head joint
        return float((z[head] - floor) / HEAD_TOP_FRACTION)
    return float(z.max() - floor)


def hip_height(skeleton: Skeleton) -> float:
    """Height (m) of the hip joints of ``skeleton`` above the floor in the canonical T-pose: the
    mean of the two UpLeg joints' heights above the lowest joint."""
    z, names = _tpose_heights(skeleton)
    table = find_name_table(names)
    return float(np.mean([z[names.index(table.source(n))] for n in ("RightUpLeg", "LeftUpLeg")]) - z.min())


def performer_motion(motion, scales: SegmentScales):
    """``motion`` performed by a body of other proportions: bone offsets scaled
    (:func:`proportioned_skeleton`), local rotations kept, the root's path scaled by the
    ratio of the hips' heights (strides follow the legs), then lifted or lowered so that the
    feet's lowest point over the motion keeps its height above the floor, scaled by that ratio.

    Args:
        motion: a :class:`~synthcap.motion.skeleton.Motion` (Z up, metres, floor z = 0).
        scales: the segment factors.
    Returns:
        A new Motion on the proportioned skeleton.
    """
    skeleton = proportioned_skeleton(motion.skeleton, scales)
    legs = hip_height(skeleton) / hip_height(motion.skeleton)
    moved = Motion(skeleton, motion.root_positions * legs, motion.rotations, motion.fps, motion.name)
    lowest_before = motion.joint_positions()[..., 2].min()
    lowest_after = moved.joint_positions()[..., 2].min()
    root = moved.root_positions.copy()
    root[:, 2] += lowest_before * legs - lowest_after
    return Motion(skeleton, root, motion.rotations, motion.fps, motion.name)
