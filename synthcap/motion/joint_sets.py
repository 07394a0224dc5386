"""The TotalCapture 21-joint skeleton, the evaluation joint sets and every rig's name table.

A *name table* maps TotalCapture joint names (the targets) onto one rig's joint names (the
sources). Every skeleton reaches the evaluation sets ``tc17`` / ``tc16`` and the 13 IMU
segments through its table. All the tables live here (one module, importing nothing else of
:mod:`synthcap.motion` but the skeleton type): TotalCapture's own, the CMU ASF bones (the
same names as dm_control's CMU humanoid bodies), and the BVH rigs of ``../shared/mocap``
(CMU cgspeed, Mixamo, PyMO, mocapbank, Bandai-Namco). :func:`find_name_table` picks the one
whose joints a skeleton has; :func:`joint_set_positions` gathers a joint set of any Motion.
A new rig adds its table here (or registers it with :func:`register_name_table` from its
format's module); :mod:`synthcap.motion.formats` says which tables each motion format uses.

Mapping rules of the rig tables, the same for every rig:

- Limbs: TC ``*Shoulder`` is the clavicle joint, ``*Arm`` the shoulder (glenohumeral)
  joint, ``*ForeArm`` the elbow, ``*Hand`` the wrist, ``*UpLeg`` the hip joint, ``*Leg``
  the knee, ``*Foot`` the ankle.
- Spine: TC ``Spine`` is the rig's lowest spine joint, ``Spine3`` the chest joint that
  carries the clavicles (the Sternum IMU's segment), ``Spine1`` the spine joint between
  them. A rig with too few spine joints reuses one (said per table below); ``Spine2`` is
  left out unless the rig has a fourth spine joint (none of these rigs has).
- ``Neck`` is the joint at the base of the neck, ``Head`` the joint the skull turns about.

Every rig table covers ``tc17``, ``tc16`` and the 13 IMU segments.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from synthcap.errors import SynthcapError
from synthcap.motion.skeleton import Motion, Skeleton

TC21: tuple[str, ...] = (
    "Hips", "Spine", "Spine1", "Spine2", "Spine3", "Neck", "Head",
    "RightShoulder", "RightArm", "RightForeArm", "RightHand",
    "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand",
    "RightUpLeg", "RightLeg", "RightFoot",
    "LeftUpLeg", "LeftLeg", "LeftFoot",
)  # fmt: skip

TC21_PARENTS: tuple[int, ...] = (
    -1, 0, 1, 2, 3, 4, 5,
    4, 7, 8, 9,
    4, 11, 12, 13,
    0, 15, 16,
    0, 18, 19,
)  # fmt: skip

TC17: tuple[str, ...] = (
    "Hips", "Spine1", "Spine3", "Neck", "Head",
    "RightArm", "LeftArm", "RightForeArm", "LeftForeArm", "RightHand", "LeftHand",
    "RightUpLeg", "LeftUpLeg", "RightLeg", "LeftLeg", "RightFoot", "LeftFoot",
)  # fmt: skip

TC16: tuple[str, ...] = (
    "Hips", "RightUpLeg", "RightLeg", "RightFoot", "LeftUpLeg", "LeftLeg", "LeftFoot",
    "Spine", "Neck", "Head", "LeftArm", "LeftForeArm", "LeftHand",
    "RightArm", "RightForeArm", "RightHand",
)  # fmt: skip

JOINT_SETS: dict[str, tuple[str, ...]] = {"tc21": TC21, "tc17": TC17, "tc16": TC16}

# The 13 Xsens sensors of TotalCapture and the TC21 segment each is worn on (DESIGN.md).
IMU_SEGMENTS: dict[str, str] = {
    "Head": "Head",
    "Sternum": "Spine3",
    "Pelvis": "Hips",
    "L_UpArm": "LeftArm",
    "R_UpArm": "RightArm",
    "L_LowArm": "LeftForeArm",
    "R_LowArm": "RightForeArm",
    "L_UpLeg": "LeftUpLeg",
    "R_UpLeg": "RightUpLeg",
    "L_LowLeg": "LeftLeg",
    "R_LowLeg": "RightLeg",
    "L_Foot": "LeftFoot",
    "R_Foot": "RightFoot",
}
IMU_NAMES: tuple[str, ...] = tuple(IMU_SEGMENTS)


class NameTableError(SynthcapError, KeyError):
    """A skeleton lacks a joint that a name table or a joint set needs."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


@dataclass(frozen=True)
class NameTable:
    """Maps TotalCapture joint names onto one rig's joint names.

    Attributes:
        rig: a short name of the rig (``"cmu_bvh"``, ``"mixamo"``, ...).
        targets: TC21 name -> the rig's joint name standing for it. A rig may leave out
            TC21 joints it has no counterpart for; joint sets needing them then fail with
            a :class:`NameTableError`.
    """

    rig: str
    targets: dict[str, str]

    def source(self, tc_name: str) -> str:
        """The rig joint standing for TC21 joint ``tc_name`` (NameTableError if unmapped)."""
        try:
            return self.targets[tc_name]
        except KeyError:
            raise NameTableError(
                f"name table {self.rig!r} has no entry for TotalCapture joint {tc_name!r} "
                f"(it maps: {', '.join(self.targets)})"
            ) from None

    def indices(self, skeleton_names: tuple[str, ...], joint_set: str | tuple[str, ...]) -> np.ndarray:
        """Indices into ``skeleton_names`` of the joints of ``joint_set`` (a name or a tuple)."""
        wanted = JOINT_SETS[joint_set] if isinstance(joint_set, str) else joint_set
        out = []
        for tc_name in wanted:
            src = self.source(tc_name)
            if src not in skeleton_names:
                raise NameTableError(
                    f"name table {self.rig!r} maps {tc_name!r} to {src!r}, which the skeleton lacks"
                )
            out.append(skeleton_names.index(src))
        return np.asarray(out, dtype=np.int64)

    def matches(self, skeleton_names: tuple[str, ...]) -> bool:
        """True if every source joint of the table is among ``skeleton_names``."""
        return all(src in skeleton_names for src in self.targets.values())


TOTALCAPTURE = NameTable("totalcapture", {n: n for n in TC21})

NAME_TABLES: dict[str, NameTable] = {TOTALCAPTURE.rig: TOTALCAPTURE}


def register_name_table(table: NameTable) -> NameTable:
    """Add ``table`` to :data:`NAME_TABLES` (rig modules call this at import)."""
    NAME_TABLES[table.rig] = table
    return table


def find_name_table(
    skeleton_names: tuple[str, ...], required: bool = True, tables: Iterable[NameTable] | None = None
) -> NameTable | None:
    """The registered table (or the one of ``tables``) that fits ``skeleton_names`` best.

    Among the tables whose source joints all exist, the one using the most distinct source
    joints wins, then the one covering the most TC21 joints (a rig whose names are a subset
    of another's, like pymo's of CMU's, would tie on TC21 coverage alone). The tables of the
    rigs are all registered when this module is imported.

    Args:
        skeleton_names: the skeleton's joint names.
        required: raise when no table fits (else return ``None``).
        tables: the candidates; ``None`` for every registered table, in registration order.

    Raises:
        NameTableError: no table fits and ``required``; otherwise ``None`` is returned.
    """
    names = tuple(skeleton_names)
    fits = [t for t in (NAME_TABLES.values() if tables is None else tables) if t.matches(names)]
    if not fits:
        if not required:
            return None
        shown = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
        raise NameTableError(
            f"no name table fits this skeleton (joints: {shown}); known rigs: {', '.join(NAME_TABLES)}"
        )
    return max(fits, key=lambda t: (len(set(t.targets.values())), len(t.targets)))


def gather_tc21(values: np.ndarray, skeleton_names: tuple[str, ...]) -> np.ndarray:
    """Per-joint values of a rig as TC21 joints through the rig's name table.

    Args:
        values: ``(..., J, k)`` per-joint values (positions in metres, quaternions, ...),
            ordered like ``skeleton_names``.
        skeleton_names: the rig's joint names (``J``).

    Returns:
        ``(..., 21, k)`` in :data:`TC21` order; NaN for TC21 joints the rig lacks.

    Raises:
        NameTableError: no registered table fits the skeleton.
    """
    names = tuple(skeleton_names)
    table = find_name_table(names)
    out = np.full(values.shape[:-2] + (len(TC21), values.shape[-1]), np.nan)
    for k, tc_name in enumerate(TC21):
        src = table.targets.get(tc_name)
        if src in names:
            out[..., k, :] = values[..., names.index(src), :]
    return out


# CMU bones (ASF) = dm_control humanoid_CMU bodies. A bone's joint sits at its start, so
# e.g. LeftForeArm (elbow) is the start of lradius and LeftHand (wrist) that of lwrist.
# Spine2 has no CMU counterpart between upperback and thorax and is left out.
CMU_NAME_TABLE = register_name_table(
    NameTable(
        "cmu_asf",
        {
            "Hips": "root",
            "Spine": "lowerback",
            "Spine1": "upperback",
            "Spine3": "thorax",
            "Neck": "lowerneck",
            "Head": "head",
            "RightShoulder": "rclavicle",
            "RightArm": "rhumerus",
            "RightForeArm": "rradius",
            "RightHand": "rwrist",
            "LeftShoulder": "lclavicle",
            "LeftArm": "lhumerus",
            "LeftForeArm": "lradius",
            "LeftHand": "lwrist",
            "RightUpLeg": "rfemur",
            "RightLeg": "rtibia",
            "RightFoot": "rfoot",
            "LeftUpLeg": "lfemur",
            "LeftLeg": "ltibia",
            "LeftFoot": "lfoot",
        },
    )
)

_LIMBS = ("Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot")


def _sided(rig_names: dict[str, str], left: str, right: str) -> dict[str, str]:
    """TC limb entries for both sides from ``{TC limb: rig name with '{side}'}``."""
    out = {}
    for limb in _LIMBS:
        out["Left" + limb] = rig_names[limb].format(side=left)
        out["Right" + limb] = rig_names[limb].format(side=right)
    return out


_STANDARD_LIMBS = {limb: "{side}" + limb for limb in _LIMBS}


def _rig_table(rig: str, spine: tuple[str, str, str], neck: str, head: str,
               limbs: dict[str, str] = _STANDARD_LIMBS, sides: tuple[str, str] = ("Left", "Right"),
               prefix: str = "") -> NameTable:
    """A rig's table: its joints for TC ``Spine``, ``Spine1``, ``Spine3`` (``spine``), ``Neck``
    and ``Head``, its limb names (``limbs``: TC limb -> name with ``{side}``, ``sides``: the
    left and right words), every name after ``prefix``; the root is ``Hips``."""
    core = {"Hips": "Hips", "Spine": spine[0], "Spine1": spine[1], "Spine3": spine[2], "Neck": neck, "Head": head,
            **_sided(limbs, *sides)}
    return NameTable(rig, {tc: prefix + name for tc, name in core.items()})


# CMU cgspeed BVH (Hahne's MotionBuilder-friendly release). LowerBack sits on the root
# (zero offset) but is the joint that bends the lower back, so it is TC Spine; Spine
# (upper back) is Spine1; Spine1 (thorax) carries the clavicles, so Spine3. cgspeed's Neck
# starts at the thorax (zero offset), Neck1 at the top of the chest above the shoulders,
# which is where TC's Neck is. LHipJoint / RHipJoint sit on the root; the hip joints are
# LeftUpLeg / RightUpLeg.
CMU_BVH = register_name_table(_rig_table("cmu_bvh", ("LowerBack", "Spine", "Spine1"), "Neck1", "Head"))

MIXAMO_PREFIX = "mixamorig:"


def mixamo_table(prefix: str = MIXAMO_PREFIX, rig: str = "mixamo") -> NameTable:
    """The Mixamo rig's table (Spine, Spine1, Spine2; Spine2 carries the clavicles and is TC Spine3).

    Args:
        prefix: what every joint name starts with (``"mixamorig:"``, ``"mixamorig1:"``, ...).
        rig: the table's name.
    """
    return _rig_table(rig, ("Spine", "Spine1", "Spine2"), "Neck", "Head", prefix=prefix)


MIXAMO = register_name_table(mixamo_table())

# PyMO's 23-joint rig (AV_8Walk_Meredith): Hips, Spine, Head and the limbs. One spine joint:
# it is Spine, Spine1 and Spine3 (reused twice; it carries the clavicles, so the Sternum IMU
# rides on it). No neck joint: both clavicle joints start on the midline at the base of the
# neck (offset (0, 9.96, 0) from Spine), so LeftShoulder also stands for TC Neck (a
# position-only use: Neck carries no IMU). Head is the skull-base joint (10 cm above the
# clavicles), as in the other rigs.
PYMO = register_name_table(_rig_table("pymo", ("Spine", "Spine", "Spine"), "LeftShoulder", "Head"))

# The mocapbank rig of 20tab/bvh-python's test file: Hips, Chest, Chest2, Left/RightCollar,
# Left/RightShoulder (the shoulder joint), Elbow, Wrist, Neck, Head, Hip, Knee, Ankle.
# Two spine joints: Chest is Spine and Spine1 (reused); Chest2 carries the collars: Spine3.
MOCAPBANK = register_name_table(_rig_table(
    "mocapbank", ("Chest", "Chest", "Chest2"), "Neck", "Head",
    {"Shoulder": "{side}Collar", "Arm": "{side}Shoulder", "ForeArm": "{side}Elbow", "Hand": "{side}Wrist",
     "UpLeg": "{side}Hip", "Leg": "{side}Knee", "Foot": "{side}Ankle"},
))

# Bandai-Namco Research Motiondataset-1: Hips, Spine, Chest, Neck, Head, Shoulder_L,
# UpperArm_L, LowerArm_L, Hand_L, UpperLeg_L, LowerLeg_L, Foot_L, Toes_L (and _R). Two spine
# joints: Spine is Spine and Spine1 (reused); Chest carries the clavicles: Spine3. The
# placeholder root joint_Root is merged into Hips by the BVH importer.
BANDAI = register_name_table(_rig_table(
    "bandai", ("Spine", "Spine", "Chest"), "Neck", "Head",
    {"Shoulder": "Shoulder_{side}", "Arm": "UpperArm_{side}", "ForeArm": "LowerArm_{side}", "Hand": "Hand_{side}",
     "UpLeg": "UpperLeg_{side}", "Leg": "LowerLeg_{side}", "Foot": "Foot_{side}"},
    ("L", "R"),
))

SHARED_RIGS: tuple[NameTable, ...] = (CMU_BVH, MIXAMO, PYMO, MOCAPBANK, BANDAI)


def joint_set_positions(
    motion_or_positions: Motion | np.ndarray,
    skeleton: Skeleton | None = None,
    joint_set: str | tuple[str, ...] = "tc17",
    table: NameTable | str | None = None,
) -> np.ndarray:
    """World positions of a joint set's joints, ``(T, n, 3)`` in metres (Z up).

    Args:
        motion_or_positions: a Motion (its forward kinematics is used), or joint positions
            ``(T, J, 3)`` / ``(J, 3)`` ordered like ``skeleton.names``.
        skeleton: the skeleton of the positions; taken from the Motion when one is given.
        joint_set: ``"tc21"``, ``"tc17"``, ``"tc16"`` or a tuple of TC21 names, in that order.
        table: a NameTable, a registered rig name, or ``None`` for :func:`joint_sets.find_name_table`.

    Raises:
        NameTableError: the table lacks a joint of the set or the skeleton lacks a source.
    """
    if isinstance(motion_or_positions, Motion):
        skeleton = motion_or_positions.skeleton if skeleton is None else skeleton
        positions = motion_or_positions.joint_positions()
    else:
        positions = np.asarray(motion_or_positions, dtype=np.float64)
        if skeleton is None:
            raise ValueError("joint_set_positions needs the skeleton when given positions instead of a Motion")
        if positions.ndim == 2:
            positions = positions[None]
    if positions.shape[1:] != (skeleton.num_joints, 3):
        raise ValueError(
            f"positions have shape {positions.shape}; expected (T, {skeleton.num_joints}, 3) for this skeleton"
        )
    if isinstance(table, str):
        if table not in NAME_TABLES:
            raise NameTableError(f"unknown name table {table!r}; registered: {', '.join(NAME_TABLES)}")
        table = NAME_TABLES[table]
    table = find_name_table(skeleton.names) if table is None else table
    wanted = JOINT_SETS[joint_set] if isinstance(joint_set, str) else tuple(joint_set)
    return positions[:, table.indices(skeleton.names, wanted)]
