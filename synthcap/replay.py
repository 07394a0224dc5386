"""Kinematic replay: a Motion drives a humanoid's qpos, MuJoCo computes the world pose.

qpos is built for all frames at once (numpy). With ``L`` a joint's local rotation, ``Q`` the
humanoid's frame offsets (body frame = joint frame * Q; identity for
:func:`~synthcap.body.humanoid.build_humanoid`) and ``p`` the parent: the free root joint
gets the root position and ``L_root Q_root``; a ball joint gets
``body_quat^-1 Q_p^-1 L Q`` (exactly ``L`` for ``build_humanoid``, whose body quats are
identity); a body with hinge joints gets the hinge angles closest to that rotation
(:func:`project_onto_hinges`; exact for three hinges about distinct coordinate axes, as on
dm_control's CMU humanoid, a projection otherwise). Then, per frame, ``mj_kinematics``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from synthcap import rotations
from synthcap.body.humanoid import Humanoid
from synthcap.errors import SynthcapError
from synthcap.motion.skeleton import Motion

HINGE_SWEEPS = 30  # coordinate-ascent sweeps for hinge sets without a closed form


class ReplayError(SynthcapError, ValueError):
    """A motion does not fit the model it is replayed on."""


@dataclass
class ReplayResult:
    """World pose of every joint and body per frame (metres, wxyz, Z up).

    Attributes:
        joint_names: the skeleton's joint names.
        joint_positions: ``(T, J, 3)`` from the model's joint sites.
        joint_orientations: ``(T, J, 4)`` joint frames, from the body frames times the inverse
            frame offsets (an End Site has its parent's).
        segment_names: names of the model's bodies that carry a skeleton joint, in skeleton
            order (the joint names, sanitised).
        segment_positions: ``(T, B, 3)`` world origins of those bodies.
        segment_orientations: ``(T, B, 4)`` world orientations of those bodies (MuJoCo body
            frames; equal to the joint frames for :func:`~synthcap.body.humanoid.build_humanoid`).
        fps: frames per second of the motion.
    """

    joint_names: tuple[str, ...]
    joint_positions: np.ndarray
    joint_orientations: np.ndarray
    segment_names: tuple[str, ...]
    segment_positions: np.ndarray
    segment_orientations: np.ndarray
    fps: float


@dataclass(frozen=True)
class _HingeBody:
    joint: int  # skeleton joint index
    pre: np.ndarray  # (4,) body_quat^-1 Q_parent^-1
    post: np.ndarray  # (4,) Q_joint
    axes: np.ndarray  # (k, 3) hinge axes in the body frame, in qpos order
    cols: np.ndarray  # (k,) qpos addresses


class KinematicReplay:
    """Replays Motions of ``humanoid.skeleton`` on ``model`` (standalone or attached with ``prefix``).

    Holds index tables and one MjData for :meth:`run`; no other state changes between calls.
    """

    def __init__(self, model: mujoco.MjModel, humanoid: Humanoid, prefix: str = ""):
        self.model = model
        self.humanoid = humanoid
        self.prefix = prefix
        self.data = mujoco.MjData(model)
        sk = humanoid.skeleton
        self._site_ids = np.array([self._id(mujoco.mjtObj.mjOBJ_SITE, n) for n in humanoid.site_names])
        self._frame_body_ids = np.array([self._id(mujoco.mjtObj.mjOBJ_BODY, n) for n in humanoid.body_names])
        self._bodies = np.flatnonzero(~sk.is_end_site)
        self._segment_ids = self._frame_body_ids[self._bodies]
        # per joint, the index of its frame's body among the segments (End Sites: the parent's)
        self._joint_to_segment = np.array([list(self._segment_ids).index(b) for b in self._frame_body_ids])
        self._root_cols = self._root_columns(self._frame_body_ids[0])
        self._q = np.asarray(humanoid.frame_offsets, dtype=np.float64)
        self._ball_joints, self._ball_pre, self._ball_cols, self._hinges = self._joint_tables()
        identity = np.array([1.0, 0.0, 0.0, 0.0])
        # build_humanoid's models: qpos is the local rotation itself, skip the products
        self._plain_frames = bool(np.all(self._q == identity))
        self._plain_balls = self._plain_frames and bool(np.all(self._ball_pre == identity))
        self.columns = np.concatenate([self._root_cols, self._ball_cols.ravel(), *[h.cols for h in self._hinges]])

    def _id(self, kind: mujoco.mjtObj, name: str) -> int:
        i = mujoco.mj_name2id(self.model, kind, self.prefix + name)
        if i < 0:
            raise ReplayError(f"model has no {kind.name[6:].lower()} {self.prefix + name!r}: was it built for this humanoid (prefix {self.prefix!r})?")
        return i

    def _root_columns(self, root_body: int) -> np.ndarray:
        m = self.model
        for b in (root_body, int(m.body_parentid[root_body])):
            for jnt in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                if m.jnt_type[jnt] == mujoco.mjtJoint.mjJNT_FREE:
                    if b != root_body and (np.any(m.body_pos[root_body] != 0) or np.any(m.body_quat[root_body] != [1, 0, 0, 0])):
                        raise ReplayError("the humanoid's root body must sit at the origin of its attachment frame")
                    return m.jnt_qposadr[jnt] + np.arange(7)
        raise ReplayError(
            "the humanoid's root has no free joint: use Humanoid.to_model() or attach_humanoid()"
        )

    def _joint_tables(self):
        m = self.model
        parents = self.humanoid.skeleton.parents
        ball_j, ball_pre, ball_cols, hinges = [], [], [], []
        for j in self._bodies[1:]:
            b = int(self._frame_body_ids[j])
            pre = rotations.conjugate(rotations.multiply(self._q[parents[j]], m.body_quat[b]))
            jnts = range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b])
            types = [m.jnt_type[k] for k in jnts]
            if types == [mujoco.mjtJoint.mjJNT_BALL]:
                ball_j.append(j)
                ball_pre.append(pre)
                ball_cols.append(m.jnt_qposadr[jnts[0]] + np.arange(4))
            elif types and all(t == mujoco.mjtJoint.mjJNT_HINGE for t in types):
                cols = np.array([m.jnt_qposadr[k] for k in jnts])
                hinges.append(_HingeBody(int(j), pre, self._q[j], m.jnt_axis[list(jnts)].copy(), cols))
            elif types:
                raise ReplayError(f"body {m.body(b).name!r} mixes joint types {types}: only one ball or hinges are supported")
        cols = np.array(ball_cols, dtype=np.int64).reshape(-1, 4)
        return np.array(ball_j, dtype=np.int64), np.array(ball_pre).reshape(-1, 4), cols, hinges

    def _check(self, motion: Motion) -> None:
        sk, mine = motion.skeleton, self.humanoid.skeleton
        if sk is mine:
            return
        if sk.names != mine.names or not np.allclose(sk.offsets, mine.offsets, atol=1e-9, rtol=0):
            raise ReplayError(
                f"motion {motion.name!r} has a different skeleton ({sk.num_joints} joints) than the humanoid "
                f"({mine.num_joints} joints): build the humanoid from the motion's skeleton"
            )

    def _values(self, root_positions: np.ndarray, local_rotations: np.ndarray) -> np.ndarray:
        """``(T, len(columns))`` qpos entries of the humanoid, in the order of :attr:`columns`."""
        root = local_rotations[:, 0] if self._plain_frames else rotations.multiply(local_rotations[:, 0], self._q[0])
        parts = [root_positions, root]
        if len(self._ball_joints):
            j = self._ball_joints
            rel = local_rotations[:, j]
            if not self._plain_balls:
                rel = rotations.multiply(rotations.multiply(self._ball_pre, rel), self._q[j])
            parts.append(rel.reshape(len(rel), -1))
        for h in self._hinges:
            rel = rotations.multiply(rotations.multiply(h.pre, local_rotations[:, h.joint]), h.post)
            parts.append(project_onto_hinges(rel, h.axes))
        return np.concatenate(parts, axis=1)

    def qpos(self, motion: Motion) -> np.ndarray:
        """``(T, model.nq)`` qpos of every frame of ``motion``; entries not of the humanoid keep ``model.qpos0``.

        Raises:
            ReplayError: ``motion`` is not on the humanoid's skeleton.
        """
        self._check(motion)
        out = np.tile(self.model.qpos0, (motion.num_frames, 1))
        out[:, self.columns] = self._values(motion.root_positions, motion.rotations)
        return out

    def set_frame(self, data: mujoco.MjData, motion: Motion, t: int) -> None:
        """Write frame ``t`` of ``motion`` into ``data.qpos`` (other entries untouched) and pose the model.

        Runs ``mj_kinematics`` and ``mj_camlight`` (camera and light poses, which a render needs).

        Args:
            data: the model's MjData (``model`` of this replay), posed in place.
            motion: a Motion on the humanoid's skeleton.
            t: the frame index (negative counts from the end).

        Raises:
            ReplayError: another skeleton, or ``t`` outside the motion.
        """
        self._check(motion)
        if not -motion.num_frames <= t < motion.num_frames:
            raise ReplayError(f"frame {t} outside motion {motion.name!r} of {motion.num_frames} frames")
        data.qpos[self.columns] = self._values(motion.root_positions[t : t + 1], motion.rotations[t : t + 1])[0]
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_camlight(self.model, data)

    def run(self, motion: Motion) -> ReplayResult:
        """Replay every frame of ``motion``; world joint and body poses from the model.

        Returns:
            A :class:`ReplayResult` (metres, wxyz, Z up).

        Raises:
            ReplayError: ``motion`` is not on the humanoid's skeleton.
        """
        qpos = self.qpos(motion)
        m, d = self.model, self.data
        t_count = motion.num_frames
        # copy whole arrays per frame (cheap) and select rows once afterwards
        site_xpos = np.empty((t_count, m.nsite, 3))
        xquat = np.empty((t_count, m.nbody, 4))
        for t in range(t_count):
            d.qpos[:] = qpos[t]
            mujoco.mj_kinematics(m, d)
            site_xpos[t] = d.site_xpos
            xquat[t] = d.xquat
        sites = site_xpos[:, self._site_ids]
        xpos = sites[:, self._bodies]  # a body's joint site sits at its origin
        xquat = xquat[:, self._segment_ids]
        names = tuple(self.humanoid.body_names[j] for j in self._bodies)
        orientations = xquat[:, self._joint_to_segment]
        if not self._plain_frames:
            orientations = rotations.multiply(orientations, rotations.conjugate(self._q))
        return ReplayResult(motion.skeleton.names, sites, orientations, names, xpos, xquat, motion.fps)


def project_onto_hinges(q: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Hinge angles ``(T, k)`` (radians) whose chained rotation is closest to ``q`` ``(T, 4)``.

    The hinges rotate in qpos order, each about its axis in the frame left by the previous
    ones (MuJoCo's convention): ``R = R(a_1, t_1) R(a_2, t_2) ...``. One hinge: the exact
    closest angle ``2 atan2(v . a, w)``. Three hinges about distinct coordinate axes: the
    intrinsic Euler decomposition (exact for every rotation). Otherwise coordinate ascent,
    (``q`` wxyz; ``axes`` ``(k, 3)`` in the body frame, any length),
    each step the exact best angle for one hinge with the others fixed.
    """
    q = rotations.normalize(q)
    axes = np.asarray(axes, dtype=np.float64) / np.linalg.norm(axes, axis=1, keepdims=True)
    letters = _coordinate_axes(axes)
    if letters is not None and len(set(letters)) == 3:
        euler = Rotation.from_quat(q, scalar_first=True).as_euler("".join(letters).upper())
        return euler * np.array([np.sign(axes[i]).sum() for i in range(3)])
    angles = np.zeros((len(q), len(axes)))
    for _ in range(1 if len(axes) == 1 else HINGE_SWEEPS):
        for i, a in enumerate(axes):
            before = _chain(angles[:, :i], axes[:i])
            after = _chain(angles[:, i + 1 :], axes[i + 1 :])
            target = rotations.multiply(rotations.multiply(rotations.conjugate(before), q), rotations.conjugate(after))
            angles[:, i] = 2.0 * np.arctan2(target[:, 1:] @ a, target[:, 0])
    return (angles + np.pi) % (2 * np.pi) - np.pi


def _coordinate_axes(axes: np.ndarray) -> list[str] | None:
    """``["z", "y", "x"]`` if every axis is a signed coordinate axis, else None."""
    out = []
    for a in axes:
        k = int(np.argmax(np.abs(a)))
        if abs(abs(a[k]) - 1.0) > 1e-9:
            return None
        out.append("xyz"[k])
    return out


def _chain(angles: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Quaternions ``(T, 4)`` of hinges chained in order (identity for none)."""
    out = np.zeros((len(angles), 4))
    out[:, 0] = 1.0
    for i, a in enumerate(axes):
        half = angles[:, i : i + 1] / 2
        out = rotations.multiply(out, np.concatenate([np.cos(half), np.sin(half) * a], axis=1))
    return out
