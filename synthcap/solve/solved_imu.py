"""The orientation-only "Solved IMU" pose (paper Eq. 10-11 and forward kinematics).

Measured sensor orientations become bone orientations by the calibration (Eq. 10), each
measured bone's rotation relative to its nearest measured ancestor gives its local rotation
(Eq. 11), spread evenly over the chain of joints without a sensor below it where that is the
spine (the sternum's rotation from the pelvis over Spine, Spine1, Spine2, Spine3) and the neck
(the head's from the sternum over Neck and Head), and the other TC21 joints without a sensor
(shoulders, hands) stay at the rest pose. The root position is not observed by orientations: joints are
given with the root at the skeleton's rest root position (evaluate root-relative).
Causal (:class:`BoneStream`): an unusable sample (dropout, NaN, a sensor lost during the
T-pose calibration) holds the sensor's last usable one; before its first, its bone stays at
rest relative to its IMU parent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthcap import rotations
from synthcap.data.sample import select_joints
from synthcap.errors import SynthcapError
from synthcap.imu.calibration import IMU_PARENTS, bone_orientations, local_rotations
from synthcap.imu.readings import ImuCalibration, ImuReadings
from synthcap.motion.joint_sets import IMU_NAMES, IMU_SEGMENTS, TC21, TC21_PARENTS
from synthcap.motion.skeleton import Skeleton, forward_kinematics
from synthcap.solve.kinematics_torch import Tc21Body

SENSOR_JOINTS = np.array([TC21.index(IMU_SEGMENTS[n]) for n in IMU_NAMES], dtype=np.int64)


@dataclass(frozen=True)
class SolvedPose:
    """A solved TC21 pose sequence.

    Attributes:
        rotations: ``(T, 21, 4)`` wxyz local rotations (TC21 parents; the root's is world).
        joints: ``(T, 21, 3)`` world joint positions, metres, root at ``root_positions``.
        root_positions: ``(T, 3)`` metres (the rest root position unless integrated).
    """

    rotations: np.ndarray
    joints: np.ndarray
    root_positions: np.ndarray

    def joint_set(self, name: str = "tc17", root_relative: bool = True) -> np.ndarray:
        """The solved joints of one TotalCapture joint set.

        Args:
            name: ``"tc21"``, ``"tc17"`` or ``"tc16"``.
            root_relative: subtract the Hips (root) position from every joint.

        Returns:
            ``(T, J, 3)`` joint positions, metres, world frame (Z-up), J = 21 / 17 / 16.
        """
        return select_joints(self.joints, name, root_relative)


def tc21_skeleton(body: Tc21Body) -> Skeleton:
    """The 21-joint skeleton with ``body``'s offsets (for numpy FK)."""
    return Skeleton(TC21, np.asarray(TC21_PARENTS), body.offsets)


def solved_pose(body: Tc21Body, local: np.ndarray, root_positions: np.ndarray | None = None) -> SolvedPose:
    """Forward kinematics of TC21 local rotations on ``body``.

    Args:
        body: the performer's TC21 tree (offsets in metres).
        local: ``(T, 21, 4)`` wxyz local rotations (joint -> TC21 parent; the root's: root -> world).
        root_positions: ``(T, 3)`` root positions, metres, world frame; None: the rest root
            position ``body.offsets[0]`` at every frame.

    Returns:
        The :class:`SolvedPose` (``joints`` ``(T, 21, 3)`` world metres).
    """
    t = local.shape[0]
    root = np.broadcast_to(body.offsets[0], (t, 3)).copy() if root_positions is None else root_positions
    return SolvedPose(local, forward_kinematics(tc21_skeleton(body), root, local)[0], root)


def usable_calibration(readings: ImuReadings, calibration: ImuCalibration | None = None) -> ImuCalibration:
    """The calibration the solve uses: ``calibration`` if given, else the readings' own.

    Args:
        readings: the 13 TotalCapture sensors' readings.
        calibration: an explicit T-pose calibration (overrides ``readings.calibration``).

    Returns:
        The :class:`ImuCalibration` (``(13, 4)`` ``ref`` and ``bone``).

    Raises:
        SynthcapError: there is no calibration, or the readings are not the 13 sensors
            ``IMU_NAMES`` in that order.
    """
    calib = calibration if calibration is not None else readings.calibration
    if calib is None:
        raise SynthcapError("the IMU readings carry no T-pose calibration: simulate with calibrate=True or pass one")
    if tuple(readings.names) != IMU_NAMES:
        raise SynthcapError(f"IMU readings must hold the 13 sensors {IMU_NAMES}, got {readings.names}")
    return calib


def calibrated_sensors(calibration: ImuCalibration) -> np.ndarray:
    """Which sensors have a usable calibration (one lost during the T-pose has NaN).

    Args:
        calibration: ``ref`` and ``bone`` ``(S, 4)`` wxyz.

    Returns:
        ``(S,)`` bool, True where both quaternions are finite.
    """
    return np.all(np.isfinite(calibration.bone), axis=-1) & np.all(np.isfinite(calibration.ref), axis=-1)


def usable_samples(orientation: np.ndarray, valid: np.ndarray, calibrated: np.ndarray) -> np.ndarray:
    """Where a sample is usable: flagged valid, finite, and its sensor calibrated.

    Args:
        orientation: ``(K, S, 4)`` wxyz sensor -> IMU world orientations.
        valid: ``(K, S)`` the readings' valid flags.
        calibrated: ``(S,)`` bool, from :func:`calibrated_sensors`.

    Returns:
        ``(K, S)`` bool.
    """
    return np.asarray(valid, bool) & np.all(np.isfinite(orientation), axis=-1) & calibrated[None, :]


def valid_orientations(readings: ImuReadings, calibration: ImuCalibration) -> np.ndarray:
    """Where a reading is usable: valid, finite, and its sensor calibrated (a sensor lost
    during the T-pose has a NaN calibration and is never usable).

    Args:
        readings: ``K`` samples of ``S`` sensors.
        calibration: the T-pose calibration used.

    Returns:
        ``(K, S)`` bool.
    """
    return usable_samples(readings.orientation, readings.valid, calibrated_sensors(calibration))


def measured_bones(readings: ImuReadings, calibration: ImuCalibration | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 10 bone -> world orientations of every IMU frame, causally held
    (:class:`BoneStream` over all the frames: an unusable sample holds the last usable one).

    Args:
        readings: the 13 sensors' readings, ``K`` samples.
        calibration: overrides ``readings.calibration`` (see :func:`usable_calibration`).

    Returns:
        ``(bones, usable)``: ``(K, 13, 4)`` wxyz bone -> world (Z-up) and the ``(K, 13)`` bool
        usable mask.

    Raises:
        SynthcapError: no calibration, or not the 13 TotalCapture sensors.
    """
    return BoneStream(usable_calibration(readings, calibration)).push(readings.orientation, readings.valid)


IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _imu_tree_order() -> list[tuple[int, int]]:
    """(sensor, IMU parent sensor or -1) with every parent before its children."""
    order: list[tuple[int, int]] = []
    while len(order) < len(IMU_NAMES):
        done = {i for i, _ in order}
        for i, name in enumerate(IMU_NAMES):
            parent = IMU_PARENTS[name]
            p = -1 if parent is None else IMU_NAMES.index(parent)
            if i not in done and (p < 0 or p in done):
                order.append((i, p))
    return order


class BoneStream:
    """Eq. 10 bone orientations pushed frame by frame (or in chunks), causally: an unusable
    sample (:func:`valid_orientations`) holds its sensor's last usable one, and a sensor not
    yet usable leaves its bone at rest relative to its IMU parent (Eq. 11 identity; the
    pelvis: the world axes), so chunking cannot change the result.

    Args:
        calibration: the T-pose calibration, ``(13, 4)`` wxyz ``ref`` and ``bone`` (NaN rows:
            sensors never usable).
    """

    ORDER = _imu_tree_order()

    def __init__(self, calibration: ImuCalibration):
        self.calibrated = calibrated_sensors(calibration)
        self.calibration = ImuCalibration(*(np.where(np.isfinite(a), a, IDENTITY) for a in (calibration.ref, calibration.bone)))
        self.held = np.full((len(self.calibrated), 4), np.nan)  # last usable sample per sensor (NaN: none yet)

    def push(self, orientation: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Push the next samples: sensor orientations -> Eq. 10 bone orientations.

        Args:
            orientation: ``(K, S, 4)`` wxyz sensor -> IMU world samples (K may be 0 or 1).
            valid: ``(K, S)`` bool valid flags.

        Returns:
            ``(bones, usable)``: ``(K, S, 4)`` wxyz bone -> world (Z-up; held or at rest where
            unusable) and the ``(K, S)`` usable mask (:func:`usable_samples`).
        """
        usable = usable_samples(orientation, valid, self.calibrated)
        k, s = usable.shape
        last = np.maximum.accumulate(np.where(usable, np.arange(k)[:, None], -1), axis=0)
        picked = orientation[np.maximum(last, 0), np.arange(s)[None, :]]
        held = np.where((last >= 0)[..., None], picked, self.held[None])
        if k:
            self.held = held[-1]
        seen = np.all(np.isfinite(held), axis=-1)
        bones = bone_orientations(np.where(seen[..., None], held, IDENTITY), self.calibration)
        for i, p in self.ORDER:
            bones[:, i] = np.where(seen[:, i, None], bones[:, i], IDENTITY if p < 0 else bones[:, p])
        return bones, usable


def orientation_local_rotations(bones: np.ndarray) -> np.ndarray:
    """Eq. 11 on the TC21 tree: measured bone orientations -> TC21 local rotations, the spine and
    neck chains spread evenly (:data:`SOLVED_CHAINS`), the other unmeasured joints at identity.

    Args:
        bones: ``(K, 13, 4)`` wxyz bone -> world, sensors in ``IMU_NAMES`` order.

    Returns:
        ``(K, 21, 4)`` wxyz local rotations (joint -> TC21 parent; the root's: root -> world).
    """
    local = np.zeros((bones.shape[0], len(TC21), 4))
    local[..., 0] = 1.0
    local[:, SENSOR_JOINTS] = local_rotations(bones)
    return spread_chains(local, SOLVED_CHAINS)


# Chains of TC21 joints whose only sensor sits at the chain's end: the sternum's rotation from
# the pelvis bends the spine evenly over its four joints, the head's from the sternum the
# neck and the head half each (a spine hinged at the sternum alone misplaces the chest and
# everything above it by centimetres).
SPINE = ("Spine", "Spine1", "Spine2", "Spine3")
SOLVED_CHAINS = (SPINE, ("Neck", "Head"))


def spread_chains(local: np.ndarray, chains: tuple[tuple[str, ...], ...] = (SPINE,)) -> np.ndarray:
    """Give each chain's joints the same rotation, an even share (the same axis, 1/n of the
    angle) of the chain's total (the product of its joints' rotations).

    Args:
        local: ``(..., 21, 4)`` wxyz TC21 local rotations.
        chains: tuples of consecutive TC21 joint names, parent first.

    Returns:
        ``(..., 21, 4)`` float64 wxyz local rotations, canonical (w >= 0).
    """
    out = np.array(local, dtype=np.float64)
    for chain in chains:
        idx = [TC21.index(n) for n in chain]
        total = out[..., idx[0], :]
        for j in idx[1:]:
            total = rotations.multiply(total, out[..., j, :])
        out[..., idx, :] = rotations.from_axis_angle(rotations.to_axis_angle(total) / len(idx))[..., None, :]
    return rotations.canonical(out)


def solve_orientation_only(
    readings: ImuReadings, body: Tc21Body, calibration: ImuCalibration | None = None
) -> SolvedPose:
    """The orientation-only "Solved IMU" pose (Eq. 10-11 + FK) of every IMU frame.

    Args:
        readings: the 13 sensors' readings, ``K`` samples.
        body: the performer's TC21 tree.
        calibration: overrides ``readings.calibration``.

    Returns:
        The :class:`SolvedPose`, ``K`` frames, root at its rest position (compare root-relative).

    Raises:
        SynthcapError: no calibration, or not the 13 TotalCapture sensors.
    """
    return solved_pose(body, orientation_local_rotations(measured_bones(readings, calibration)[0]))
