"""The MuJoCo humanoid built from any :class:`Skeleton`, with geoms sized by a :class:`BodyShape`.

Model layout (``dm_control.mjcf``, model name ``"humanoid"``):

- one body per skeleton joint that is not an End Site, named after the joint (sanitised,
  see :func:`sanitize_names`); body ``pos`` = the joint's rest offset in its parent's frame,
  body ``quat`` = identity. So a body's frame *is* the joint's frame of
  :func:`~synthcap.motion.skeleton.forward_kinematics`.
- a ball joint (same name) in every body but the root; its qpos is exactly the Motion's local
  rotation (wxyz). The root body carries no joint in :attr:`Humanoid.mjcf_root`, because
  MuJoCo allows free joints only in top-level bodies: :meth:`Humanoid.to_model` adds a free
  joint to the root body, :func:`attach_humanoid` adds it to the attachment frame of a scene
  (the dm_control convention). The root body sits at the origin of its parent, so either way
  the free joint's qpos is the root's world position and orientation.
- End Sites are sites only (no body): a site in the parent body at the End Site's offset.
- a site at every skeleton joint, named like the joint, at the body origin.
- geoms (capsules, ellipsoids, boxes; kinematic only: contype = conaffinity = 0) whose sizes
  come from the BodyShape scaled to the skeleton's height, each tagged with its segment:
  name ``<segment>_<n>`` and ``user = (label, SEGMENT_TAG)`` with ``label`` 1-based into
  :data:`~synthcap.body.segments.SEGMENTS`.

Geometry is laid out in a standing *layout pose* (T- or A-pose, Z up): the rest pose by
default (all body frames equal the world frame there), or ``pose`` (local rotations, e.g.
a clip's first frame) for rigs whose rest pose is not standing, like Bandai-Namco's, whose
bones all lie along local X. Geoms are built in the world frame of that pose and carried
into each body's frame, so the body looks the same whatever the rig's rest convention.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass, field

import mujoco
import numpy as np
from dm_control import mjcf

from synthcap import rotations
from synthcap.body.segments import SEGMENTS, UP, Classification, classify, pose_height, segment_kind
from synthcap.body.shapes import BodyShape, load_body_shape
from synthcap.errors import SynthcapError
from synthcap.motion.joint_sets import NameTable
from synthcap.motion.skeleton import Motion, Skeleton, forward_kinematics

SEGMENT_TAG = 7001.0  # second geom user value: marks a geom as a synthcap segment geom
MIN_BONE = 1e-4  # metres; shorter bones (zero-length chains like CMU LowerBack) get no geom
MIN_STANDING = 0.6  # a layout pose's height must be this share of the longest leaf-to-leaf path

COLOURS: dict[str, tuple[float, float, float, float]] = {
    "skin": (0.87, 0.70, 0.58, 1.0),
    "shirt": (0.22, 0.38, 0.66, 1.0),
    "trousers": (0.23, 0.24, 0.30, 1.0),
    "shoes": (0.12, 0.09, 0.07, 1.0),
}
KIND_COLOUR: dict[str, str] = {
    "pelvis": "trousers", "torso": "shirt", "neck": "skin", "head": "skin",
    "upper_arm": "shirt", "forearm": "skin", "hand": "skin",
    "thigh": "trousers", "shin": "trousers", "foot": "shoes",
}  # fmt: skip
LIMB_RADIUS: dict[str, str] = {
    "neck": "neck_radius", "upper_arm": "upper_arm_radius", "forearm": "forearm_radius",
    "thigh": "thigh_radius", "shin": "shin_radius",
}  # fmt: skip


@dataclass
class Humanoid:
    """A humanoid body and how it maps onto its skeleton.

    Attributes:
        skeleton: the skeleton it was built for (motions must use it).
        shape: the body shape (``None`` for bodies not built from a shape, e.g. dm_control's).
        mjcf_root: the MJCF model, ``model="humanoid"``; attach it with :func:`attach_humanoid`.
        segment_names: part label ``k`` (1-based) is ``segment_names[k - 1]``; 0 = background.
        joint_segments: per skeleton joint, the segment it drives.
        site_names: per skeleton joint, its site in ``mjcf_root``.
        body_names: per skeleton joint, the body whose frame is the joint's frame (an End
            Site's is its parent's body).
        classification: how segments were assigned (name table or proportions).
        frame_offsets: ``(J, 4)`` wxyz, body frame = joint frame * this (constant); identity
            for :func:`build_humanoid`, the walker's rest orientations for dm_control's CMU
            humanoid. An End Site has its parent's.
    """

    skeleton: Skeleton
    shape: BodyShape | None
    mjcf_root: mjcf.RootElement
    segment_names: tuple[str, ...]
    joint_segments: tuple[str, ...]
    site_names: tuple[str, ...]
    body_names: tuple[str, ...]
    classification: Classification | None = field(default=None, repr=False)
    frame_offsets: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        if self.frame_offsets is None:
            self.frame_offsets = np.tile([1.0, 0.0, 0.0, 0.0], (self.skeleton.num_joints, 1))

    def to_model(self) -> mujoco.MjModel:
        """Standalone compiled model: the humanoid with a free root joint, no floor, no cameras.

        Returns:
            The ``mujoco.MjModel``; its free joint's qpos is the root's world position (m) and
            wxyz orientation.
        """
        spec = mujoco.MjSpec.from_string(self.mjcf_root.to_xml_string(), assets=self.mjcf_root.get_assets())
        body = spec.body(self.body_names[0])
        if not _has_free_joint(self.mjcf_root.find("body", self.body_names[0])):
            body.add_freejoint(name=f"{self.body_names[0]}_free")
            body.pos = self.skeleton.offsets[0]
        return spec.compile()


def _has_free_joint(body: mjcf.Element) -> bool:
    return bool(body.get_children("freejoint")) or any(j.type == "free" for j in body.get_children("joint"))


def attach_humanoid(scene: mjcf.RootElement, humanoid: Humanoid) -> mjcf.Element:
    """Attach a humanoid to a scene's worldbody with a free joint on the attachment frame.

    A copy of ``humanoid.mjcf_root`` is attached, so one Humanoid can go into several scenes.
    Names inside the humanoid then carry the prefix ``"<model>/"`` (``"humanoid/"``); pass that
    prefix to :class:`~synthcap.replay.KinematicReplay` and :func:`geom_segment_labels`.

    Args:
        scene: the scene's MJCF root (modified).
        humanoid: the humanoid to attach.

    Returns:
        The attachment frame element.
    """
    frame = scene.worldbody.attach(copy.deepcopy(humanoid.mjcf_root))
    if not _has_free_joint(humanoid.mjcf_root.find("body", humanoid.body_names[0])):
        frame.add("freejoint", name=f"{humanoid.mjcf_root.model}_free")
        frame.pos = humanoid.skeleton.offsets[0]
    return frame


def sanitize_names(names: tuple[str, ...]) -> tuple[str, ...]:
    """MJCF-safe, unique names: characters outside ``[A-Za-z0-9_.-]`` (``:``, ``/``, spaces)
    become ``_``; a repeat gets ``_2``, ``_3``, ...

    Args:
        names: joint names, in order.

    Returns:
        The names, same length and order.
    """
    out: list[str] = []
    for name in names:
        base = re.sub(r"[^A-Za-z0-9_.\-]", "_", name) or "joint"
        candidate, k = base, 2
        while candidate in out:
            candidate, k = f"{base}_{k}", k + 1
        out.append(candidate)
    return tuple(out)


def build_humanoid(
    skeleton: Skeleton,
    shape: BodyShape | str = "male",
    name_table: NameTable | None = None,
    pose: np.ndarray | None = None,
) -> Humanoid:
    """Build the humanoid for ``skeleton`` (see the module doc for the model layout).

    Args:
        skeleton: any rig; zero-length bones are allowed.
        shape: a :class:`BodyShape` or a preset name (:func:`load_body_shape`); geoms are
            scaled to the layout pose's height.
        name_table: maps the rig onto TC21 for segment classification (default: the
            registered table that fits, else classification by proportions).
        pose: ``(J, 4)`` local wxyz rotations of a standing pose to lay the geoms out in
            (default: the rest pose).

    Returns:
        The humanoid (identity :attr:`Humanoid.frame_offsets`).

    Raises:
        NotStandingError: the layout pose is not standing (height under
            :data:`MIN_STANDING` of the longest leaf-to-leaf bone path).
        SynthcapError: the root is an End Site, ``pose`` has the wrong shape, or the pose
            has zero height.
        ConfigError: ``shape`` names no body-shape preset or a bad file.
    """
    if isinstance(shape, str):
        shape = load_body_shape(shape)
    if skeleton.is_end_site[0]:
        raise SynthcapError("the skeleton's root cannot be an End Site")
    positions, orientations = _layout_pose(skeleton, pose)
    cls = classify(skeleton, name_table, positions)
    layout = _Layout(skeleton, shape, cls, positions, orientations)
    names = sanitize_names(skeleton.names)
    root = mjcf.RootElement(model="humanoid")
    root.size.nuser_geom = 2
    bodies: list[mjcf.Element] = []
    body_names: list[str] = []
    counts = {s: 0 for s in SEGMENTS}
    for j in range(skeleton.num_joints):
        parent = int(skeleton.parents[j])
        if skeleton.is_end_site[j]:
            holder = bodies[parent]
            holder.add("site", name=names[j], pos=skeleton.offsets[j], **SITE_ATTRS)
            bodies.append(holder)
            body_names.append(body_names[parent])
            continue
        where = root.worldbody if parent < 0 else bodies[parent]
        body = where.add("body", name=names[j], pos=np.zeros(3) if parent < 0 else skeleton.offsets[j])
        if parent >= 0:
            body.add("joint", name=names[j], type="ball")
        body.add("inertial", pos=[0, 0, 0], mass=1.0, diaginertia=[1e-3, 1e-3, 1e-3])
        body.add("site", name=names[j], pos=[0, 0, 0], **SITE_ATTRS)
        seg = cls.segments[j]
        label = SEGMENTS.index(seg) + 1
        for geom in layout.body_geoms(j):
            body.add("geom", name=f"{seg}_{counts[seg]}", user=[label, SEGMENT_TAG], **GEOM_ATTRS, **geom,
                     rgba=COLOURS[KIND_COLOUR[segment_kind(seg)]])  # fmt: skip
            counts[seg] += 1
        bodies.append(body)
        body_names.append(names[j])
    return Humanoid(skeleton, shape, root, SEGMENTS, cls.segments, names, tuple(body_names), cls)


def build_humanoid_for_motion(
    motion: Motion, shape: BodyShape | str = "male", name_table: NameTable | None = None
) -> Humanoid:
    """:func:`build_humanoid` for ``motion.skeleton``, laid out in the rest pose if it stands,
    else in the motion's most upright frame (:func:`standing_frame`).

    Args:
        motion: the motion the humanoid will replay.
        shape: a :class:`BodyShape` or a preset name.
        name_table: as for :func:`build_humanoid`.

    Returns:
        The humanoid.

    Raises:
        NotStandingError: not even the most upright frame stands.
        SynthcapError, ConfigError: as for :func:`build_humanoid`.
    """
    try:
        return build_humanoid(motion.skeleton, shape, name_table)
    except NotStandingError:
        pose = motion.rotations[standing_frame(motion)]
        return build_humanoid(motion.skeleton, shape, name_table, pose=pose)


def standing_frame(motion: Motion, samples: int = 200) -> int:
    """The most upright frame of a motion: the largest vertical joint extent.

    Args:
        motion: the motion (world Z-up).
        samples: how many evenly spaced frames to look at (all if the motion has fewer).

    Returns:
        The 0-based frame index.
    """
    idx = np.unique(np.linspace(0, motion.num_frames - 1, min(samples, motion.num_frames)).astype(int))
    pos, _ = forward_kinematics(motion.skeleton, motion.root_positions[idx], motion.rotations[idx])
    return int(idx[np.argmax(np.ptp(pos[..., 2], axis=1))])


class NotStandingError(SynthcapError, ValueError):
    """A humanoid's layout pose does not stand upright along Z."""


def _layout_pose(skeleton: Skeleton, pose: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions ``(J, 3)`` and orientations ``(J, 4)`` of the layout pose, checked to stand."""
    rot = np.tile([1.0, 0.0, 0.0, 0.0], (skeleton.num_joints, 1)) if pose is None else np.asarray(pose, float)
    if rot.shape != (skeleton.num_joints, 4):
        raise SynthcapError(f"layout pose must be ({skeleton.num_joints}, 4) local rotations, got {rot.shape}")
    pos, ori = forward_kinematics(skeleton, skeleton.offsets[:1], rotations.normalize(rot)[None])
    span = _longest_path(skeleton)
    height = pose_height(pos[0])
    if not height >= MIN_STANDING * span:
        which = "rest pose" if pose is None else "given layout pose"
        raise NotStandingError(
            f"the skeleton's {which} is not standing upright along Z (height {height:.3f} m, longest "
            f"bone path {span:.3f} m): pass pose= local rotations of a standing frame, or use build_humanoid_for_motion"
        )
    return pos[0], ori[0]


def _longest_path(skeleton: Skeleton) -> float:
    """Longest path (metres, along bones) between two joints of the tree."""
    lengths = np.linalg.norm(skeleton.offsets, axis=1)
    lengths[0] = 0.0
    down = np.zeros(skeleton.num_joints)  # longest path from a joint down into its subtree
    best = 0.0
    for j in range(skeleton.num_joints - 1, -1, -1):
        branches = sorted((down[c] + lengths[c] for c in skeleton.children(j)), reverse=True)[:2]
        down[j] = branches[0] if branches else 0.0
        best = max(best, sum(branches))
    return float(best)


SITE_ATTRS = dict(size=[0.01], group=4, rgba=[1, 0, 0, 0])  # joint sites: hidden in renders
GEOM_ATTRS = dict(contype=0, conaffinity=0, group=1)  # kinematic only: never collide


def geom_segment_labels(model: mujoco.MjModel, prefix: str = "") -> np.ndarray:
    """The part label of every geom of a compiled model.

    A geom counts as the humanoid's when its name starts with ``prefix`` and its user data
    carries :data:`SEGMENT_TAG` (set by :func:`build_humanoid` and the CMU humanoid loader).

    Args:
        model: the compiled scene or humanoid.
        prefix: the humanoid's name prefix in ``model`` (``"humanoid/"`` in a scene,
            :func:`attach_humanoid`).

    Returns:
        ``(ngeom,)`` int64: a humanoid geom's 1-based :data:`SEGMENTS` label, 0 for the rest.
    """
    labels = np.zeros(model.ngeom, dtype=np.int64)
    if model.nuser_geom < 2:
        return labels
    user = model.geom_user
    for g in range(model.ngeom):
        if user[g, 1] == SEGMENT_TAG and model.geom(g).name.startswith(prefix):
            labels[g] = int(user[g, 0])
    return labels


def _frame_quat(z_axis: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """Wxyz quaternion of the frame with ``z`` along ``z_axis`` and ``x`` as close to ``x_hint`` as possible."""
    z = z_axis / np.linalg.norm(z_axis)
    x = x_hint - (x_hint @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    return rotations.from_matrix(np.stack([x, np.cross(z, x), z], axis=1))


class _Layout:
    """Geoms of each body, built in world axes of the layout pose, then put in the body's frame."""

    def __init__(self, skeleton: Skeleton, shape: BodyShape, cls: Classification, positions: np.ndarray, orientations: np.ndarray):
        self.sk = skeleton
        self.seg = cls.segments
        self.fwd = cls.forward
        self.left = cls.left
        self.rest = positions
        self.frames = orientations
        self.h = pose_height(positions)
        self.s = shape.scale_for(self.h)
        self.shape = shape
        seg = np.array(self.seg)
        starts = [j for j in range(skeleton.num_joints) if self._starts_segment(j)]
        self.thigh_roots = [j for j in starts if segment_kind(self.seg[j]) == "thigh"]
        arm_roots = [j for j in starts if segment_kind(self.seg[j]) == "upper_arm"]
        hip_z = self.rest[self.thigh_roots, 2].mean() if self.thigh_roots else self.rest[0, 2]
        top = self.rest[arm_roots, 2].mean() if arm_roots else self.rest[seg == "torso", 2].max(initial=hip_z)
        self.torso_span = (hip_z, max(top, hip_z + 1e-6))
        self.sole = {side: self.rest[seg == f"{side}_foot", 2].min(initial=np.inf) for side in ("left", "right")}

    def size(self, name: str) -> float:
        return getattr(self.shape, name) * self.s

    def _starts_segment(self, j: int) -> bool:
        p = self.sk.parents[j]
        return p < 0 or self.seg[p] != self.seg[j]

    def _bone(self, j: int, c: int) -> np.ndarray:
        """World vector of the bone from joint ``j`` to its child ``c`` in the layout pose."""
        return self.rest[c] - self.rest[j]

    def _bones(self, j: int) -> list[np.ndarray]:
        """World vectors of the bones from ``j`` to its children, zero-length ones dropped."""
        return [b for b in (self._bone(j, c) for c in self.sk.children(j)) if np.linalg.norm(b) > MIN_BONE]

    def body_geoms(self, j: int) -> list[dict]:
        """Geoms of joint ``j``'s body, in the body's frame."""
        q_inv = rotations.conjugate(self.frames[j])
        out = []
        for g in self.geoms(j):
            g = dict(g)
            if "fromto" in g:
                g["fromto"] = rotations.rotate(q_inv, g["fromto"].reshape(2, 3)).ravel()
            if "pos" in g:
                g["pos"] = rotations.rotate(q_inv, g["pos"])
            if "quat" in g:
                g["quat"] = rotations.multiply(q_inv, g["quat"])
            out.append(g)
        return out

    def geoms(self, j: int) -> list[dict]:
        """Geoms of joint ``j``'s body: positions relative to the joint, world axes of the layout pose."""
        kind = segment_kind(self.seg[j])
        if kind in LIMB_RADIUS:
            r = self.size(LIMB_RADIUS[kind])
            return [dict(type="capsule", fromto=np.r_[np.zeros(3), b], size=[r]) for b in self._bones(j)]
        return getattr(self, f"_{kind}")(j)

    def _hand(self, j: int) -> list[dict]:
        if not self._starts_segment(j):  # finger bones
            r = self.size("finger_radius")
            return [dict(type="capsule", fromto=np.r_[np.zeros(3), b], size=[r]) for b in self._bones(j)]
        bones = self._bones(j)
        dirs = [b / np.linalg.norm(b) for b in bones]
        if dirs:
            d = np.mean(dirs, axis=0)
        elif j > 0 and np.linalg.norm(self._bone(int(self.sk.parents[j]), j)) > MIN_BONE:
            d = self._bone(int(self.sk.parents[j]), j)
        else:
            d = self.left * (1 if self.seg[j].startswith("left") else -1)
        d /= np.linalg.norm(d)
        has_fingers = any(self.sk.children(c) for c in self.sk.children(j))
        half_len = self.size("hand_length") * (0.3 if has_fingers else 0.5)
        return [dict(type="ellipsoid", pos=d * half_len * 0.9, quat=_frame_quat(d, UP),
                     size=[self.size("hand_thickness"), self.size("hand_width"), half_len])]  # fmt: skip

    def _head(self, j: int) -> list[dict]:
        if not self._starts_segment(j):
            return []
        half_h = self.size("head_height")
        tops = [k for k in range(self.sk.num_joints) if self.seg[k] == "head" and k != j]
        d, reach = UP.copy(), 0.0
        if tops:
            far = max(tops, key=lambda k: np.linalg.norm(self.rest[k] - self.rest[j]))
            v = self.rest[far] - self.rest[j]
            if np.linalg.norm(v) > 0.3 * half_h:
                reach = float(np.linalg.norm(v))
                d = v / reach
        centre = max(reach - half_h, 0.9 * half_h) if reach else 0.9 * half_h
        return [dict(type="ellipsoid", pos=d * centre, quat=_frame_quat(d, self.fwd),
                     size=[self.size("head_depth"), self.size("head_width"), half_h])]  # fmt: skip

    def _torso_ellipsoid(self, j: int, bone: np.ndarray, into_neck: bool = False) -> dict:
        lo, hi = self.torso_span
        mid_z = self.rest[j, 2] + bone[2] / 2
        t = float(np.clip((mid_z - lo) / (hi - lo), 0.0, 1.0))
        width = (1 - t) * self.size("waist_width") + t * self.size("chest_width")
        depth = (1 - t) * self.size("waist_depth") + t * self.size("chest_depth")
        length = float(np.linalg.norm(bone))
        # overlap neighbours so the torso reads as one volume, but leave the neck visible
        half = 0.5 * length + (0.4 if into_neck else 0.9) * depth
        return dict(type="ellipsoid", pos=bone / 2, quat=_frame_quat(bone, self.fwd), size=[depth, width, half])

    def _is_up(self, bone: np.ndarray) -> bool:
        return bone @ UP > 0.5 * np.linalg.norm(bone)

    def _torso(self, j: int) -> list[dict]:
        out = []
        for c in self.sk.children(j):
            bone = self._bone(j, c)
            if np.linalg.norm(bone) <= MIN_BONE:
                continue
            sideways = abs(bone @ self.left) > 0.6 * np.linalg.norm(bone) or segment_kind(self.seg[c]) == "upper_arm"
            if sideways:
                out.append(dict(type="capsule", fromto=np.r_[np.zeros(3), bone], size=[self.size("shoulder_radius")]))
            elif self._is_up(bone):
                out.append(self._torso_ellipsoid(j, bone, segment_kind(self.seg[c]) in ("neck", "head")))
        return out

    def _pelvis(self, j: int) -> list[dict]:
        out = []
        if self._starts_segment(j):
            centre = np.zeros(3)
            if self.thigh_roots:
                centre = self.rest[self.thigh_roots].mean(axis=0) - self.rest[j]
            centre = centre + UP * 0.35 * self.size("pelvis_height")
            size = [self.size("pelvis_depth"), self.size("pelvis_width"), self.size("pelvis_height")]
            out.append(dict(type="ellipsoid", pos=centre, quat=_frame_quat(UP, self.fwd), size=size))
        for c in self.sk.children(j):
            bone = self._bone(j, c)
            if np.linalg.norm(bone) > MIN_BONE and self._is_up(bone) and segment_kind(self.seg[c]) in ("torso", "pelvis"):
                out.append(self._torso_ellipsoid(j, bone))
        return out

    def _foot(self, j: int) -> list[dict]:
        side = "left" if self.seg[j].startswith("left") else "right"
        kids = self.sk.children(j)
        if kids:
            target = max(kids, key=lambda c: np.linalg.norm(self._bone(j, c)[:2]))
            v = self._bone(j, target)
            cap = 0.3 * self.size("foot_height") if self.sk.is_end_site[target] else 0.0
        else:
            v, cap = self.fwd * 0.12 * self.h, 0.0
        v[2] = 0.0
        reach = float(np.linalg.norm(v))
        x = v / reach if reach > 0.02 * self.h else self.fwd
        reach = max(reach, 0.05 * self.h)
        heel = 0.35 * reach if self._starts_segment(j) else 0.0
        fh = self.size("foot_height")
        bottom = min(self.sole[side] - self.rest[j, 2], 0.0)
        top = bottom + max(2 * fh, min(-bottom, 4 * fh))
        centre = x * (reach + cap - heel) / 2 + UP * (bottom + top) / 2
        size = [(reach + cap + heel) / 2, self.size("foot_width"), (top - bottom) / 2]
        return [dict(type="box", pos=centre, quat=_frame_quat(UP, x), size=size)]
