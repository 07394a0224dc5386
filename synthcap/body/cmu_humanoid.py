"""dm_control's CMU humanoid (``humanoid_CMU_V2020.xml``) as an alternative body for CMU data.

The skeleton is :func:`synthcap.motion.dm_cmu.cmu_walker`'s: one joint per walker body
(names as the CMU ASF bones: ``lfemur``, ``ltibia``, ``lhumerus``, ...) plus End Sites at
the leaf tips, with joint frames chosen so the identity pose stands upright in the Z-up
world; a body's MuJoCo frame is ``joint frame * rest_quaternion`` (kept as
:attr:`Humanoid.frame_offsets`, which :class:`~synthcap.replay.KinematicReplay` applies).

The walker's bodies carry 1 to 3 hinges each (``lhipjoint``/``rhipjoint``: none), so it
cannot take every pose a ball-jointed skeleton can. Replay onto it projects each local
rotation onto the body's hinges (:func:`synthcap.replay.project_onto_hinges`): exact for
bodies with three hinges (femurs, humeri, spine, neck, head), the closest reachable
rotation for the others (knees, elbows, feet, clavicles, wrists, hands, fingers, toes), and
the fixed rest rotation for the hinge-free hip bodies. A Motion that comes from walker qpos
(:func:`motion_from_qpos`, or ``dm_cmu.load_dm_cmu`` clips) lies on the hinges and replays
exactly. Joint limits are not enforced (kinematic replay). The file pivots the finger
hinges (``lfingersrx``, ``rfingersrx``) 15 mm off their body origins; the loader moves every
hinge pivot to its body origin, where the skeleton's joint is, so that replay is exact.

Geoms keep dm_control's shapes; each is tagged with its segment (through the CMU name
table) and made kinematic only (contype = conaffinity = 0). Cameras and lights of the file
are removed.
"""

from __future__ import annotations

import mujoco
import numpy as np
from dm_control import mjcf

from synthcap import rotations
from synthcap.body.humanoid import SEGMENT_TAG, Humanoid, GEOM_ATTRS, SITE_ATTRS
from synthcap.body.segments import SEGMENTS, classify
from synthcap.errors import SynthcapError
from synthcap.motion.asf_amc import CMU_NAME_TABLE
from synthcap.motion.dm_cmu import CmuWalker, cmu_walker
from synthcap.motion.skeleton import Motion

V2020 = 4  # dm_cmu walker model id of humanoid_CMU_V2020.xml
SITE_SUFFIX = "_joint"  # site names: "<body>_joint" (the file already has a site "root")


def load_cmu_humanoid(walker: CmuWalker | None = None) -> Humanoid:
    """dm_control's CMU humanoid with segment-tagged geoms and a site at every skeleton joint.

    Args:
        walker: the walker whose model file and skeleton to use; None takes
            ``cmu_walker(4)`` (V2020, unscaled). Its skeleton must match the model file (a
            subtree-scaled walker does not).

    Returns:
        The humanoid, :attr:`Humanoid.frame_offsets` the walker's rest orientations.

    Raises:
        SynthcapError: the skeleton's rest pose does not put its joints on the model's sites
            (beyond 1e-9 m).
    """
    walker = walker or cmu_walker(V2020)
    root = mjcf.from_path(str(walker.model_file))
    root.model = "humanoid"
    for element in root.find_all("camera") + root.find_all("light"):
        element.remove()
    root.size.nuser_geom = 2
    for joint in root.find_all("joint"):
        joint.pos = None  # hinge pivots at the body origin, where the skeleton's joints are
    sk = walker.skeleton
    cls = classify(sk, CMU_NAME_TABLE)
    n_bodies = len(walker.body_names)
    for j, name in enumerate(walker.body_names):
        body = root.find("body", name)
        label = SEGMENTS.index(cls.segments[j]) + 1
        for geom in body.get_children("geom"):
            geom.set_attributes(user=[label, SEGMENT_TAG], **GEOM_ATTRS)
        body.add("site", name=name + SITE_SUFFIX, pos=[0, 0, 0], **SITE_ATTRS)
    offsets = np.array(walker.rest_quaternions)
    frame_offsets = [offsets[j] for j in range(n_bodies)]
    body_names = list(walker.body_names)
    for j in range(n_bodies, sk.num_joints):  # End Sites: a site in the parent body
        p = int(sk.parents[j])
        pos = rotations.rotate(rotations.conjugate(offsets[p]), sk.offsets[j])
        root.find("body", walker.body_names[p]).add("site", name=sk.names[j] + SITE_SUFFIX, pos=pos, **SITE_ATTRS)
        frame_offsets.append(offsets[p])
        body_names.append(walker.body_names[p])
    site_names = tuple(n + SITE_SUFFIX for n in sk.names)
    humanoid = Humanoid(sk, None, root, SEGMENTS, cls.segments, site_names, tuple(body_names), cls, np.array(frame_offsets))
    _check_matches_model(humanoid)
    return humanoid


def _check_matches_model(humanoid: Humanoid) -> None:
    """The skeleton's rest pose must put every joint on its site in the model's zero pose."""
    model = humanoid.to_model()
    data = mujoco.MjData(model)
    data.qpos[:] = 0.0
    data.qpos[3:7] = humanoid.frame_offsets[0]
    mujoco.mj_kinematics(model, data)
    sites = [model.site(n).id for n in humanoid.site_names]
    err = np.abs(data.site_xpos[sites] - humanoid.skeleton.rest_positions()).max()
    if err > 1e-9:
        raise SynthcapError(f"CMU walker skeleton does not match its model file (max joint offset {err:.3g} m); scaled walkers are not supported")


def motion_from_qpos(humanoid: Humanoid, qpos: np.ndarray, fps: float, name: str = "") -> Motion:
    """The Motion of walker qpos on the CMU humanoid.

    Local rotation of joint j with parent p: ``L = Q_p body_quat H Q_j^-1`` with ``H`` the
    chained hinge rotations; the root's is ``qpos_quat Q_root^-1``.

    Args:
        humanoid: the CMU humanoid (:func:`load_cmu_humanoid`).
        qpos: ``(T, nq)`` qpos of ``humanoid.to_model()``: root position (m, world Z-up), root
            wxyz quaternion, hinge angles (rad).
        fps: frame rate (Hz).
        name: the motion's name.

    Returns:
        The motion on ``humanoid.skeleton``: root positions ``(T, 3)`` (m), local wxyz
        rotations ``(T, J, 4)``.

    Raises:
        SynthcapError: ``qpos`` is not ``(T, nq)``.
    """
    model = humanoid.to_model()
    qpos = np.asarray(qpos, dtype=np.float64)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise SynthcapError(f"qpos must be (T, {model.nq}) for the CMU humanoid, got {qpos.shape}")
    sk, q = humanoid.skeleton, humanoid.frame_offsets
    t_count = len(qpos)
    local = np.tile([1.0, 0.0, 0.0, 0.0], (t_count, sk.num_joints, 1))
    local[:, 0] = rotations.multiply(rotations.normalize(qpos[:, 3:7]), rotations.conjugate(q[0]))
    for j in range(1, sk.num_joints):
        if sk.is_end_site[j]:
            continue
        b = model.body(humanoid.body_names[j]).id
        hinge = np.tile([1.0, 0.0, 0.0, 0.0], (t_count, 1))
        for jnt in range(model.body_jntadr[b], model.body_jntadr[b] + model.body_jntnum[b]):
            half = qpos[:, model.jnt_qposadr[jnt], None] / 2
            hinge = rotations.multiply(hinge, np.concatenate([np.cos(half), np.sin(half) * model.jnt_axis[jnt]], axis=1))
        fixed = rotations.multiply(q[sk.parents[j]], model.body_quat[b])
        local[:, j] = rotations.multiply(rotations.multiply(fixed, hinge), rotations.conjugate(q[j]))
    return Motion(sk, qpos[:, :3], rotations.normalize(local), fps, name)
