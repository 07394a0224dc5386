"""T-pose calibration of the IMUs (paper Eq. 10-11) and the T-pose a take starts with.

From a static, *known* pose the bone orientations R_bone are known. R_iw (IMU world ->
world) is NOT estimated from that pose: from a static pose alone R_iw and R_ib are not
separable (DESIGN.md, the calibration trap). It comes from what the sensors know: the
filter's IMU world is gravity-up and magnetic-north-x, and north's heading in the world is
known (``EarthFieldConfig.north_heading_deg``). Then R_ib = R_bone^-1 R_iw R_m with R_m the
measured orientation averaged over the pose, so R_ib carries the sensors' estimation
errors (noise, heading error, magnetic disturbance at the calibration spot).
"""

from __future__ import annotations

import numpy as np

from synthcap import rotations
from synthcap.errors import ConfigError
from synthcap.imu.ahrs import imu_world_to_world
from synthcap.imu.config import EarthFieldConfig, TposeErrorConfig
from synthcap.imu.readings import ImuCalibration
from synthcap.motion.joint_sets import IMU_NAMES, find_name_table
from synthcap.motion.skeleton import Skeleton
from synthcap.motion.tpose import prepend_tpose  # noqa: F401  (re-exported: the calibration pose)

# Eq. 11's parent bone of each sensor's bone: its nearest ancestor carrying an IMU.
IMU_PARENTS: dict[str, str | None] = {
    "Head": "Sternum", "Sternum": "Pelvis", "Pelvis": None,
    "L_UpArm": "Sternum", "R_UpArm": "Sternum", "L_LowArm": "L_UpArm", "R_LowArm": "R_UpArm",
    "L_UpLeg": "Pelvis", "R_UpLeg": "Pelvis", "L_LowLeg": "L_UpLeg", "R_LowLeg": "R_UpLeg",
    "L_Foot": "L_LowLeg", "R_Foot": "R_LowLeg",
}  # fmt: skip


def mean_rotation(q: np.ndarray) -> np.ndarray:
    """Chordal mean over the first axis of wxyz quaternions; NaN samples (dropouts) are ignored.

    Args:
        q: ``(W, S, 4)`` wxyz, any sign.

    Returns:
        ``(S, 4)`` unit wxyz; NaN for a sensor without any finite sample.
    """
    q = np.asarray(q, dtype=np.float64)
    finite = np.all(np.isfinite(q), axis=-1)
    ref = q[np.argmax(finite, axis=0), np.arange(q.shape[1])]
    aligned = np.where(np.sum(q * ref, axis=-1, keepdims=True) < 0, -q, q)
    total = np.where(finite[..., None], aligned, 0.0).sum(axis=0)
    total[~finite.any(axis=0)] = np.nan
    return rotations.normalize(total)


# The TC21 joints whose local rotation each TposeErrorConfig group perturbs.
TPOSE_GROUPS: dict[str, tuple[str, ...]] = {
    "pelvis": ("Hips",), "spine": ("Spine", "Spine1", "Spine2", "Spine3"), "neck": ("Neck", "Head"), "shoulder": ("RightShoulder", "LeftShoulder"),
    "arm": ("RightArm", "LeftArm"), "forearm": ("RightForeArm", "LeftForeArm"), "hand": ("RightHand", "LeftHand"),
    "upleg": ("RightUpLeg", "LeftUpLeg"), "leg": ("RightLeg", "LeftLeg"), "foot": ("RightFoot", "LeftFoot"),
}  # fmt: skip


def draw_pose_error(skeleton: Skeleton, config: TposeErrorConfig, rng: np.random.Generator) -> np.ndarray:
    """A performer's deviation from the ideal T-pose, per rig joint, the error of its world
    orientation in its own frame (:func:`synthcap.motion.tpose.tpose_pose`).

    Each joint of a group (``TPOSE_GROUPS``, through the rig's name table) gets a rotation
    vector with independent normal components of sd ``getattr(config, group)`` degrees (so
    its angle has RMS sqrt(3) sd); the other joints, and TC21 joints the rig leaves out, hold
    the ideal pose. Three normals are drawn per listed joint whatever the sd, so one group's
    setting does not change another's draw.

    Args:
        skeleton: the performer's rig (``J`` joints).
        config: the per-group sd, degrees.
        rng: the draw's stream (3 normals per TC21 joint of ``TPOSE_GROUPS``).

    Returns:
        ``(J, 4)`` wxyz.

    Raises:
        NameTableError: the rig has no name table.
    """
    table = find_name_table(skeleton.names)
    error = np.tile([1.0, 0.0, 0.0, 0.0], (skeleton.num_joints, 1))
    for group, joints in TPOSE_GROUPS.items():
        sd = np.radians(getattr(config, group))
        for tc in joints:
            draw = rng.standard_normal(3) * sd
            src = table.targets.get(tc)
            if src in skeleton.names:
                error[skeleton.names.index(src)] = rotations.from_axis_angle(draw)
    return error


def heading_error(sd_deg: float, rng: np.random.Generator) -> np.ndarray:
    """How far off a calibration estimates the IMU world's heading: a rotation about world Z by
    a normal angle of sd ``sd_deg`` degrees (one draw from ``rng`` whatever the sd); ``(4,)`` wxyz.
    """
    angle = np.radians(sd_deg) * rng.standard_normal()
    return rotations.from_axis_angle(np.array([0.0, 0.0, angle]))


def calibrate_tpose(
    orientation: np.ndarray, tpose_bone: np.ndarray, earth: EarthFieldConfig, heading: np.ndarray | None = None
) -> ImuCalibration:
    """Estimate the calibration from the static window of a pose assumed known.

    Args:
        orientation: ``(W, S, 4)`` measured sensor -> IMU world over the static window (NaN
            allowed; a sensor lost for the whole window gets a NaN bone offset).
        tpose_bone: ``(S, 4)`` the bone -> world orientations the calibration assumes for the
            pose (the ideal T-pose; the performer may hold another one).
        earth: the Earth field, whose ``north_heading_deg`` fixes R_iw.
        heading: ``(4,)`` wxyz error of the estimated R_iw's heading, world frame
            (:func:`heading_error`; None: exact).

    Returns:
        The :class:`ImuCalibration`: ``ref`` ``(S, 4)`` R_iw (the same for every sensor) and
        ``bone`` ``(S, 4)`` R_ib, wxyz.
    """
    s = orientation.shape[1]
    r_iw = imu_world_to_world(earth) if heading is None else rotations.multiply(heading, imu_world_to_world(earth))
    ref = np.broadcast_to(r_iw, (s, 4)).copy()
    measured = mean_rotation(orientation)
    bone = rotations.multiply(rotations.conjugate(tpose_bone), rotations.multiply(ref, measured))
    return ImuCalibration(ref=ref, bone=rotations.canonical(bone))


def bone_orientations(orientation: np.ndarray, calibration: ImuCalibration) -> np.ndarray:
    """Eq. 10: bone -> world orientations from measured sensor orientations, R_iw R_m R_ib^-1.

    Args:
        orientation: ``(K, S, 4)`` wxyz measured sensor -> IMU world.
        calibration: ``ref`` R_iw and ``bone`` R_ib, ``(S, 4)`` each.

    Returns:
        ``(K, S, 4)`` wxyz bone -> world (Z-up).
    """
    return rotations.multiply(rotations.multiply(calibration.ref, orientation), rotations.conjugate(calibration.bone))


def local_rotations(bones: np.ndarray, names: tuple[str, ...] = IMU_NAMES) -> np.ndarray:
    """Eq. 11: each bone's rotation relative to its IMU parent bone (:data:`IMU_PARENTS`; the
    pelvis, the root, keeps its world orientation).

    Args:
        bones: ``(K, S, 4)`` wxyz bone -> world.
        names: the sensor of each of the ``S`` columns (every IMU parent among them).

    Returns:
        ``(K, S, 4)`` float64 wxyz bone -> IMU parent bone.
    """
    out = np.array(bones, dtype=np.float64)
    for i, name in enumerate(names):
        parent = IMU_PARENTS[name]
        if parent is not None:
            out[:, i] = rotations.multiply(rotations.conjugate(bones[:, names.index(parent)]), bones[:, i])
    return out



# Rotations about one axis only leave R_iw free about that axis: refuse when the second
# principal spread of the paired rotation vectors is below this share of the first.
MIN_AXIS_SPREAD = 0.05
MOTION_LAGS = (5, 15, 45)
REFINE_ITERATIONS = 20


def _relative(q: np.ndarray, lags: tuple[int, ...]) -> np.ndarray:
    """``q_{t+lag} q_t^-1`` for every lag and t, stacked ``(P, 4)`` (NaN where a frame is NaN)."""
    parts = [rotations.multiply(q[lag:], rotations.conjugate(q[:-lag])) for lag in lags if 0 < lag < len(q)]
    return np.concatenate(parts) if parts else np.zeros((0, 4))


def _nearest_rotation(matrix: np.ndarray) -> np.ndarray:
    """The rotation ``(4,)`` wxyz nearest (Frobenius) to a 3x3 ``matrix`` (SVD, det +1)."""
    u, _, vt = np.linalg.svd(matrix)
    return rotations.from_matrix(u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt)


def _chordal_mean(q: np.ndarray) -> np.ndarray:
    """The rotation ``(4,)`` wxyz nearest to the mean rotation matrix of the finite wxyz
    quaternions ``q (N, 4)``: the minimiser of sum_i ||R - R_i||_F^2."""
    return _nearest_rotation(rotations.to_matrix(q[np.all(np.isfinite(q), axis=-1)]).mean(axis=0))


def calibrate_from_motion(orientation: np.ndarray, bones: np.ndarray, lags: tuple[int, ...] = MOTION_LAGS,
                          names: tuple[str, ...] = IMU_NAMES) -> ImuCalibration:
    """Estimate the calibration from a stretch of *motion* with known bone frames, as on a
    real stage: ONE reference rotation R_iw shared by all sensors (the Xsens sensors report in
    one IMU world) and one sensor-to-bone offset R_ib per sensor.

    With A_t the bone -> world orientation (e.g. Vicon) and B_t the measured sensor -> IMU
    world orientation of a sensor, Eq. 10 reads A_t = R_iw B_t R_ib^-1 (column vectors). The
    estimate is the least-squares (chordal) fit of sum over sensors and frames of
    ||A_t R_ib - R_iw B_t||_F^2: started from the Kabsch fit of R_iw to the rotation vectors of
    relative rotations (A_t A_s^-1 = R_iw (B_t B_s^-1) R_iw^-1, frames ``lag`` apart, all sensors
    pooled), then alternating the closed-form minimisers (R_ib = chordal mean of A_t^-1 R_iw B_t
    per sensor; R_iw = chordal mean of A_t R_ib B_t^-1 over every sensor and frame). Motion
    separates R_iw from R_ib, which a static pose cannot (the calibration trap in DESIGN.md);
    with R_iw shared it is enough that the sensors together turn about two axes: a sensor
    that stays still is calibrated by its one offset.

    Args:
        orientation: ``(K, S, 4)`` measured sensor -> IMU world, wxyz (NaN frames skipped).
        bones: ``(K, S, 4)`` bone -> world orientations of the same frames, wxyz.
        lags: frame gaps of the relative rotations the initial R_iw is fitted to.
        names: the sensor of each column (for error messages).

    Returns:
        ImuCalibration with ``ref`` the shared R_iw repeated per sensor.

    Raises:
        ConfigError: a sensor has no frame with both orientations finite, or the sensors'
            motion turns about one axis only (R_iw is then free about it).
    """

    orientation, bones = np.asarray(orientation, np.float64), np.asarray(bones, np.float64)
    ok = np.isfinite(orientation).all(-1) & np.isfinite(bones).all(-1)
    for s in np.flatnonzero(~ok.any(axis=0)):
        name = names[s] if s < len(names) else str(s)
        raise ConfigError(f"calibrate_from_motion: sensor {name} has no frame with both its reading and its bone "
                          f"orientation finite in these {len(orientation)} frames: its offset is not determined")
    a = np.concatenate([_relative(bones[:, s], lags) for s in range(bones.shape[1])])
    b = np.concatenate([_relative(orientation[:, s], lags) for s in range(orientation.shape[1])])
    pairs = np.isfinite(a).all(-1) & np.isfinite(b).all(-1)
    covariance = rotations.to_axis_angle(a[pairs]).T @ rotations.to_axis_angle(b[pairs])
    sv = np.linalg.svd(covariance, compute_uv=False)
    spread = sv[1] / max(sv[0], 1e-12)
    if not (sv[0] > 0 and spread >= MIN_AXIS_SPREAD):
        raise ConfigError(
            f"calibrate_from_motion: in these {len(orientation)} frames the sensors together turn about one axis only "
            f"(axis spread {spread:.3f} < {MIN_AXIS_SPREAD}): the shared reference R_iw is not determined")
    ref = _nearest_rotation(covariance)  # Kabsch: R_iw b ~ a
    for _ in range(REFINE_ITERATIONS):
        offset = rotations.multiply(rotations.conjugate(bones), rotations.multiply(ref, orientation))   # A^-1 R_iw B
        bone = np.stack([_chordal_mean(offset[ok[:, s], s]) for s in range(bones.shape[1])])
        world = rotations.multiply(rotations.multiply(bones, bone), rotations.conjugate(orientation))  # A R_ib B^-1
        ref = _chordal_mean(world[ok])
    return ImuCalibration(ref=np.broadcast_to(ref, bone.shape).copy(), bone=rotations.canonical(bone))


def calibration_residuals(orientation: np.ndarray, bones: np.ndarray, calibration: ImuCalibration) -> np.ndarray:
    """The angle between the calibrated sensor bone R_iw B_t R_ib^-1 (Eq. 10) and the known bone A_t.

    Args:
        orientation: ``(K, S, 4)`` wxyz measured sensor -> IMU world (B_t).
        bones: ``(K, S, 4)`` wxyz known bone -> world (A_t).
        calibration: the calibration tested.

    Returns:
        ``(K, S)`` degrees; NaN where either orientation is not finite.
    """
    return np.degrees(rotations.angle_between(bone_orientations(orientation, calibration), bones))


def find_calibration_window(orientation: np.ndarray, bones: np.ndarray, start: int, frames: int,
                            names: tuple[str, ...] = IMU_NAMES) -> tuple[int, int] | None:
    """The first window that :func:`calibrate_from_motion` accepts: the given start with 2, 4,
    8 ... times ``frames``, then later starts (steps of ``frames``) with ``frames`` frames.

    Args:
        orientation: ``(K, S, 4)`` wxyz measured sensor -> IMU world of the take.
        bones: ``(K, S, 4)`` wxyz bone -> world of the same frames.
        start: the first frame tried.
        frames: the window length tried first (doubled, then slid).
        names: the sensor of each column (for error messages).

    Returns:
        ``(start, frames)`` of the window (clipped to the take), or None when no window will do.
    """

    total = len(orientation)
    candidates = [(start, frames * 2**k) for k in range(1, 12) if start + frames * 2 ** (k - 1) < total]
    candidates += [(s, frames) for s in range(start + frames, total - 1, frames)]
    for s, n in candidates:
        try:
            calibrate_from_motion(orientation[s : s + n], bones[s : s + n], names=names)
        except ConfigError:
            continue
        return s, min(n, total - s)
    return None
