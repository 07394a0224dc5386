"""Prefixing a take with the calibration pose: a held upright T-pose, then a smooth blend
into the motion's first frame (IMU calibration needs the known pose; the sensors need
continuity, so there is no jump).

The T-pose is the rig's canonical T-pose (:mod:`synthcap.motion.rest_frames`): the rig's own
rest pose where that is an upright T-pose (the procedural default skeleton, the CMU BVH rigs),
otherwise its rest pose turned upright and its limbs swung out (TotalCapture's Vicon skeleton,
whose identity pose lies on its back; the Bandai-Namco rig, whose identity pose folds every
bone onto one axis). A rig whose T-pose cannot be found (no name table, no up and left axes)
is refused with a MotionFormatError."""

from __future__ import annotations

import numpy as np

from synthcap import rotations
from synthcap.motion.rest_frames import rest_frames
from synthcap.motion.skeleton import Motion, forward_kinematics


def heading_rotation(q: np.ndarray) -> np.ndarray:
    """The twist about world Z of wxyz rotations ``q`` ``(..., 4)``: the heading part, wxyz."""
    q = np.asarray(q, dtype=np.float64)
    twist = np.zeros_like(q)
    twist[..., 0] = q[..., 0]
    twist[..., 3] = q[..., 3]
    return rotations.normalize(twist)


def tpose_pose(motion: Motion, blend_seconds: float = 0.5, pose_error: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The held pose of :func:`prepend_tpose`: root position ``(3,)`` metres and local
    rotations ``(J, 4)`` wxyz of the rig's joints (the rig's own frames).

    ``pose_error`` ``(J, 4)`` wxyz: a performer's deviation from the ideal T-pose, per joint
    the error of its world orientation, in its own frame (world orientation ideal * error):
    each segment is aimed on its own, so the errors do not add up along a chain (the local
    rotation becomes parent error^-1 * ideal local * own error); None: the ideal T-pose.
    ``motion``: the clip whose first frame the pose stands at (heading and floor position);
    ``blend_seconds``: the blend of :func:`prepend_tpose` into the motion (seconds).

    Raises:
        MotionFormatError: the rig's T-pose cannot be found (see the module notes).
    """
    sk = motion.skeleton
    first_rot, first_root = motion.rotations[0], motion.root_positions[0]
    frames = rest_frames(sk, motion)
    rest = frames.tpose_local()
    # The root turned to the first frame's facing: heading of its canonical orientation C_0 = F_0 G_0^-1.
    facing = heading_rotation(rotations.multiply(first_rot[0], rotations.conjugate(frames.frames[0])))
    rest[0] = rotations.multiply(facing, frames.frames[0])
    if pose_error is not None:
        if np.shape(pose_error) != rest.shape:
            raise ValueError(f"pose_error must be ({rest.shape[0]}, 4) wxyz, one per joint, got {np.shape(pose_error)}")
        error = np.asarray(pose_error, np.float64)
        parent_error = np.where((sk.parents >= 0)[:, None], error[np.maximum(sk.parents, 0)], [1.0, 0.0, 0.0, 0.0])
        rest = rotations.multiply(rotations.conjugate(parent_error), rotations.multiply(rest, error))
    span = (int(round(blend_seconds * motion.fps)) + 1) / motion.fps  # s, from the last held frame to the motion's first frame
    lowest = lambda root, rot: forward_kinematics(sk, root[None], rot[None])[0][0, :, 2].min()  # noqa: E731
    root_vel, _ = _initial_derivatives(motion.root_positions, motion.fps)
    rest_root = first_root.copy()
    rest_root[:2] -= 0.5 * span * root_vel[:2]
    rest_root[2] += lowest(first_root, first_rot) - lowest(first_root, rest)
    return rest_root, rest


def prepend_tpose(motion: Motion, seconds: float = 1.5, blend_seconds: float = 0.5,
                  pose_error: np.ndarray | None = None) -> Motion:
    """``motion`` preceded by ``seconds`` of held T-pose and a ``blend_seconds`` transition.

    The T-pose (the "rest pose" below; the module notes) has the heading about Z of the first
    frame's canonical root orientation (the body's facing) and its lowest joint at
    the first frame's lowest-joint height; it stands where a smooth start from rest would
    begin: half the blend's duration times the motion's initial horizontal root speed
    behind the first frame (on the spot for a motion that starts at rest). ``pose_error``
    ``(J, 4)``: the pose a performer holds instead of the ideal one (:func:`tpose_pose`).

    The blend joins the rest pose to the motion with continuous position, velocity and
    acceleration at both ends (so simulated accelerometers see no spike at the join): every
    channel, the root position and each joint's local rotation as a rotation vector from
    its rest rotation, follows the quintic Hermite curve from the rest value (velocity and
    acceleration 0) to the first frame's value, velocity and acceleration, the latter two
    from the least-squares quadratic over the motion's first ``FIT_SECONDS`` (captured
    motion is noisy frame to frame). A motion of fewer than three frames, or a joint whose
    rotation vector jumps between them (a turn through 180 deg from the rest rotation),
    gets velocity and acceleration 0 there. The motion's own frames follow unchanged.

    Raises:
        MotionFormatError: the rig's T-pose cannot be found (see the module notes).
    """
    if seconds < 0 or blend_seconds < 0:
        raise ValueError(f"T-pose and blend durations must be >= 0, got {seconds} s and {blend_seconds} s")
    n_hold = int(round(seconds * motion.fps))
    n_blend = int(round(blend_seconds * motion.fps))
    sk = motion.skeleton
    first_root = motion.root_positions[0]
    rest_root, rest = tpose_pose(motion, blend_seconds, pose_error)
    span = (n_blend + 1) / motion.fps  # s, from the last held frame to the motion's first frame
    root_vel, root_acc = _initial_derivatives(motion.root_positions, motion.fps)
    s = np.arange(1, n_blend + 1) / (n_blend + 1.0)
    moving = _quintic(s, rest_root, first_root, root_vel * span, root_acc * span**2)
    # Rotation vectors from the rest rotations, joint by joint, over the fitted frames.
    fitted = motion.rotations[: _fit_frames(motion.fps)]
    steps = rotations.to_axis_angle(rotations.multiply(rotations.conjugate(rest)[None], fitted))
    step_vel, step_acc = _initial_derivatives(steps, motion.fps)
    if len(steps) >= 3:
        jumps = np.linalg.norm(np.diff(steps, axis=0), axis=-1).max(axis=0) > MAX_STEP_RAD
        step_vel[jumps] = 0.0
        step_acc[jumps] = 0.0
    theta = _quintic(s, np.zeros_like(steps[0]), steps[0], step_vel * span, step_acc * span**2)
    blended = rotations.multiply(rest[None], rotations.from_axis_angle(theta))
    rot = np.concatenate([np.broadcast_to(rest, (n_hold,) + rest.shape), rotations.normalize(blended), motion.rotations])
    root = np.concatenate([np.broadcast_to(rest_root, (n_hold, 3)), moving, motion.root_positions])
    return Motion(sk, root, rot, motion.fps, f"tpose+{motion.name}")


# A rotation vector changing by more than this between two frames (rad) has wrapped around.
MAX_STEP_RAD = 1.0
FIT_SECONDS = 0.1  # the motion's initial velocity and acceleration come from this much of it


def _fit_frames(fps: float) -> int:
    return max(3, int(round(FIT_SECONDS * fps)))


def _initial_derivatives(x: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration (per second) at frame 0 of ``x (T, ...)``: the least-squares
    quadratic over the first ``FIT_SECONDS`` (at least three frames, so frame-to-frame noise of
    captured motion is averaged out); zero for fewer than three frames."""
    n = min(len(x), _fit_frames(fps))
    if n < 3:
        return np.zeros_like(x[0]), np.zeros_like(x[0])
    t = np.arange(n) / fps
    design = np.stack([np.ones(n), t, 0.5 * t * t], axis=1)
    coef = np.linalg.lstsq(design, x[:n].reshape(n, -1), rcond=None)[0]
    return coef[1].reshape(x.shape[1:]), coef[2].reshape(x.shape[1:])


def _quintic(s: np.ndarray, start: np.ndarray, end: np.ndarray, end_velocity: np.ndarray,
             end_acceleration: np.ndarray) -> np.ndarray:
    """Quintic Hermite curve at ``s (N,)`` in (0, 1): value ``start`` with zero first and
    second derivative at 0; ``end`` with derivatives ``end_velocity``, ``end_acceleration``
    (per unit of ``s``) at 1. Returns ``(N,) + start.shape``."""
    s = s.reshape((-1,) + (1,) * np.ndim(start))
    s3, s4, s5 = s**3, s**4, s**5
    h_end = 10 * s3 - 15 * s4 + 6 * s5
    h_vel = -4 * s3 + 7 * s4 - 3 * s5
    h_acc = 0.5 * s3 - s4 + 0.5 * s5
    return start + h_end * (end - start) + h_vel * end_velocity + h_acc * end_acceleration
