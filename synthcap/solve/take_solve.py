"""The IMU kinematic solve of a whole :class:`~synthcap.data.sample.Take` (synthetic or real).

:func:`solve_take` turns a take's 13 IMU readings and its calibration
(``TakeInfo.imu_calibration``) into TC21 joints, root-relative metres (Hips at 0), on the
performer's own skeleton (:func:`performer`: a synthetic take's rig, a TotalCapture take's
Vicon skeleton with its bone lengths and joint frames), in that rig's canonical frames (the
upright T-pose its identity pose; :mod:`synthcap.motion.rest_frames`). ``TakeSolveConfig.method`` picks the
orientation-only "Solved IMU" pose (Eq. 10-11 + FK) or the full energy E_R + E_A + E_PP + E_PD
(:class:`~synthcap.solve.imu_solver.ImuSolver`, the PCA prior of ``prior`` when given).
Both are causal: frame t depends on frames <= t only; :class:`TakeSolveStream` is the
frame-by-frame form and gives the same numbers. A sensor sample that is invalid (dropout,
NaN) holds the sensor's last usable one; before its first, the bone stays at rest.

:func:`fit_take_prior` fits the PCA pose prior on training takes' motions.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import torch

from synthcap import rotations
from synthcap.data.hdf5_take import open_take
from synthcap.data.sample import Sample, Take, TakeInfo
from synthcap.errors import ConfigError, InputFormatError
from synthcap.imu.readings import ImuCalibration
from synthcap.motion.joint_sets import IMU_NAMES, TC21_PARENTS
from synthcap.motion.rest_frames import RestFrames, rest_frames
from synthcap.motion.skeleton import Motion, Skeleton
from synthcap.motion.totalcapture_gt import motion_from_globals
from synthcap.solve.imu_solver import EnergyWeights, ImuSolver, SolverConfig, site_offsets
from synthcap.solve.kinematics_torch import Tc21Body, forward_kinematics
from synthcap.solve.pose_prior import PosePrior, fit_prior, load_prior
from synthcap.solve.solved_imu import (
    SENSOR_JOINTS, BoneStream, calibrated_sensors, orientation_local_rotations, usable_samples,
)
from synthcap.solve.validity import SolveTrust, acceleration_tail
from synthcap.validity import JointTrust

METHODS = ("full", "orientation")


@dataclass(frozen=True)
class TakeSolveConfig:
    """How a take's IMUs are solved.

    Attributes:
        method: ``"full"`` (ImuSolver, E_R + E_A + the priors when ``prior`` is set) or
            ``"orientation"`` (the "Solved IMU" pose of Eq. 10-11 + FK,
            :func:`~synthcap.solve.solved_imu.solve_orientation_only`).
        prior: a ``.npz`` from :func:`~synthcap.solve.pose_prior.save_prior` (``""``: no prior;
            the joints without a sensor then stay at the rest pose).
        orientation, acceleration, projection, deviation: the energy weights
            (:class:`~synthcap.solve.imu_solver.EnergyWeights`).
        window, iterations, acceleration_sweeps: the LM settings of
            :class:`~synthcap.solve.imu_solver.SolverConfig`.
        true_skeleton: solve on the performer's true bone lengths even when the take
            carries the estimate a real capture would have (``TakeInfo.attrs
            ["skeleton_estimate"]``, :func:`estimated_skeleton`); off: the estimate.
    """

    method: str = "full"
    prior: str = ""
    orientation: float = EnergyWeights.orientation
    acceleration: float = EnergyWeights.acceleration
    projection: float = EnergyWeights.projection
    deviation: float = EnergyWeights.deviation
    window: int = SolverConfig.window
    iterations: int = SolverConfig.iterations
    acceleration_sweeps: int = SolverConfig.acceleration_sweeps
    true_skeleton: bool = False

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ConfigError(f"TakeSolveConfig.method must be one of {METHODS}, got {self.method!r}")

    def solver_config(self) -> SolverConfig:
        """The :class:`~synthcap.solve.imu_solver.SolverConfig` of these weights and LM settings."""
        weights = EnergyWeights(self.orientation, self.acceleration, self.projection, self.deviation)
        return SolverConfig(weights, window=self.window, iterations=self.iterations,
                            acceleration_sweeps=self.acceleration_sweeps)

    def load_prior(self) -> PosePrior | None:
        """The pose prior of ``prior`` (None when ``""``); raises PriorFormatError for an
        unreadable file."""
        return load_prior(self.prior) if self.prior else None


# ---------------------------------------------------------------------------- the performer
@dataclass(frozen=True)
class Performer:
    """The performer of a take: the rig its bone frames (and so its IMU calibration) refer to,
    and that rig's rest frames (:mod:`synthcap.motion.rest_frames`).

    The solve runs on :attr:`canonical` (the rig with the upright T-pose as its identity pose)
    so that the pose prior, fitted on any rig, means the same there; :meth:`calibration`
    turns the take's calibration (sensor -> the rig's own bone frames) to the canonical
    bone frames.
    """

    skeleton: Skeleton
    rest: RestFrames

    @property
    def canonical(self) -> Skeleton:
        """The performer's rig with the upright T-pose as its identity pose (offsets in metres)."""
        return self.rest.canonical_skeleton()

    def body(self) -> Tc21Body:
        """The TC21 body the solve runs forward kinematics on (canonical frames)."""
        return Tc21Body.from_skeleton(self.canonical)

    def calibration(self, calibration: ImuCalibration) -> ImuCalibration:
        """The take's ``calibration`` with R_ib turned to the canonical bone frames.

        R_bone' = R_bone G^-1 = R_iw R_m (G R_ib)^-1, with G the rest frame of each sensor's
        segment; R_iw is unchanged and a lost sensor's NaN stays NaN.

        Args:
            calibration: ``ref`` (R_iw) and ``bone`` (R_ib) ``(13, 4)`` wxyz, in the order of
                ``IMU_NAMES``, relative to the rig's own bone frames.

        Returns:
            The calibration relative to the :attr:`canonical` bone frames, float64.
        """
        segments = self.body().rig_indices[SENSOR_JOINTS]
        bone = rotations.multiply(self.rest.frames[segments], calibration.bone)  # NaN stays NaN (a lost sensor)
        return ImuCalibration(np.asarray(calibration.ref, np.float64), bone)


def performer(take: Take | TakeInfo) -> Performer:
    """The performer of a take.

    Synthetic takes: the performer's motion the take stores (``TakeInfo.performer``: the rig
    the IMUs were simulated on; a :class:`TakeInfo` is enough), its rest frames settled by
    that motion. Other takes (TotalCapture): the performer's own Vicon skeleton, built from
    the take's ground-truth joints and joint orientations (:func:`~synthcap.motion.
    totalcapture_gt.motion_from_globals`: bone lengths and the Vicon joint frames the
    calibration refers to).

    Args:
        take: the take, or only its info (synthetic takes).

    Returns:
        The :class:`Performer` (skeleton offsets in metres, rest frames wxyz).

    Raises:
        InputFormatError: a synthetic take that does not store its performer (made by an
            older synthcap), a non-synthetic take without joint orientations (or only its info).
    """
    info = take if isinstance(take, TakeInfo) else take.info
    if info.source == "synthetic":
        motion = stored_performer(info)
    elif isinstance(take, TakeInfo):
        raise InputFormatError(f"take {info.name!r}: the performer's skeleton of a {info.source!r} take comes "
                               "from its ground-truth joints: pass the take, not only its info")
    else:
        motion = _ground_truth_motion(take)
    return Performer(motion.skeleton, rest_frames(motion.skeleton, motion))


def stored_performer(info: TakeInfo) -> Motion:
    """The performer's motion the synthetic take of ``info`` stores (``TakeInfo.performer``, 60 Hz:
    root positions m, local wxyz rotations, the performer's skeleton); InputFormatError naming
    the take when it stores none (a take made by an older synthcap: generate it again)."""
    if info.performer is None:
        raise InputFormatError(f"take {info.name!r} stores no performer (made by an older synthcap): the solve "
                               "reads the performer's skeleton from the take; generate it again")
    return info.performer


def _ground_truth_motion(take: Take) -> Motion:
    """The TC21 motion of a take's ground-truth joints and joint frames (the frames where all
    are finite), on the skeleton they define."""
    if take.joint_orientations is None:
        raise InputFormatError(
            f"take {take.info.name!r} ({take.info.source}) stores no joint orientations: the performer's skeleton "
            "and the bone frames its IMU calibration refers to come from them (a TotalCapture take imported "
            "before they were stored: import it again)")
    glob = np.asarray(take.joint_orientations, np.float64)
    joints = np.asarray(take.joints, np.float64)
    ok = np.all(np.isfinite(glob), axis=(1, 2)) & np.all(np.isfinite(joints), axis=(1, 2))
    if not ok.any():
        raise InputFormatError(f"take {take.info.name!r}: no frame with all ground-truth joints and orientations finite")
    return motion_from_globals(joints[ok], glob[ok], take.info.fps, take.info.name)


def performer_skeleton(take: Take | TakeInfo) -> Skeleton:
    """The rig of the :func:`performer` of ``take`` (its own frames, as the take's calibration;
    offsets in metres); raises InputFormatError as :func:`performer`."""
    return performer(take).skeleton


def performer_body(take: Take) -> Tc21Body:
    """The TC21 body of ``take`` the solve runs forward kinematics on (:meth:`Performer.body`);
    raises InputFormatError as :func:`performer`."""
    return performer(take).body()


def estimated_skeleton(canonical: Skeleton, bone_scale: np.ndarray) -> Skeleton:
    """``canonical`` with each TC21 bone's length times its factor in ``bone_scale``.

    Every rig joint on the path from a TC21 joint's TC21 parent down to it has its offset
    scaled by that bone's factor; the root's rest position and the joints beyond the TC21
    tree (end sites, fingers, toes) by the root's (the stature's); directions are kept.

    Args:
        canonical: the performer's canonical rig (:attr:`Performer.canonical`).
        bone_scale: ``(21,)`` estimated / true length per TC21 joint's bone, TC21 order
            (:func:`synthcap.imu.skeleton_estimate.estimate_bone_scale`; entry 0: the root).

    Returns:
        The scaled :class:`~synthcap.motion.skeleton.Skeleton` (offsets in metres).

    Raises:
        InputFormatError: ``bone_scale`` is not 21 finite positive factors.
    """
    scale = np.asarray(bone_scale, np.float64)
    if scale.shape != (len(TC21_PARENTS),) or not np.all(np.isfinite(scale) & (scale > 0)):
        raise InputFormatError(f"skeleton estimate: bone_scale must be {len(TC21_PARENTS)} positive factors, got {scale}")
    idx = Tc21Body.from_skeleton(canonical).rig_indices
    factor = np.full(canonical.num_joints, scale[0])
    for j in range(1, len(TC21_PARENTS)):
        k, top = int(idx[j]), int(idx[TC21_PARENTS[j]])
        while k != top and k >= 0:
            factor[k] = scale[j]
            k = int(canonical.parents[k])
    return Skeleton(canonical.names, canonical.parents, canonical.offsets * factor[:, None], canonical.is_end_site)


def take_bone_scale(info: TakeInfo) -> np.ndarray | None:
    """The skeleton estimate of the take of ``info`` (``attrs["skeleton_estimate"]["bone_scale"]``,
    float64, checked by :func:`estimated_skeleton`), None when it carries none (the solve then
    has the true skeleton, as for TotalCapture's Vicon one); InputFormatError when the entry
    has no readable ``bone_scale`` list."""
    estimate = info.attrs.get("skeleton_estimate") if isinstance(info.attrs, dict) else None
    if not estimate:
        return None
    try:
        return np.asarray(estimate["bone_scale"], np.float64)
    except (KeyError, TypeError, ValueError):
        raise InputFormatError(f"take {info.name!r}: attrs['skeleton_estimate'] needs a 'bone_scale' list of "
                               f"{len(TC21_PARENTS)} factors, got {estimate!r}") from None


# ---------------------------------------------------------------------------- solve
def take_calibration(info: TakeInfo) -> ImuCalibration:
    """The T-pose calibration of the take of ``info``: ``ref`` (R_iw) and ``bone`` (R_ib)
    ``(13, 4)`` float64 wxyz in ``IMU_NAMES`` order; InputFormatError naming the take when it has
    none, its arrays are not ``(13, 4)`` or its sensors are not the 13 TotalCapture IMUs."""
    if tuple(info.imu_names) != IMU_NAMES:
        raise InputFormatError(f"take {info.name!r}: the IMU solve needs the 13 sensors {IMU_NAMES}, got {info.imu_names}")
    calib = info.imu_calibration
    if calib is None:
        raise InputFormatError(
            f"take {info.name!r} has no IMU calibration (imu/calibration_ref, imu/calibration_bone): "
            "the IMU solve needs the T-pose calibration (synthetic takes carry it; for TotalCapture "
            "import the calibration files or estimate it)")
    if np.shape(calib.ref) != (13, 4) or np.shape(calib.bone) != (13, 4):
        raise InputFormatError(f"take {info.name!r}: IMU calibration must be (13, 4) wxyz, "
                               f"got {np.shape(calib.ref)}, {np.shape(calib.bone)}")
    return ImuCalibration(np.asarray(calib.ref, np.float64), np.asarray(calib.bone, np.float64))


class TakeSolveStream:
    """The IMU solve of one take, pushed frame by frame (or in chunks) in order: the same
    numbers as :func:`solve_take` whatever the chunking (both solves are causal).

    Args:
        info: the take's constant parts (its calibration, fps).
        performer: the take's :func:`performer`; a bare skeleton: its rest frames from its
            rest pose alone (no motion to settle the twist of its bones).
        config: the solve; ``prior`` overrides ``config.prior`` (an already loaded prior).
    """

    def __init__(self, info: TakeInfo, performer: Performer | Skeleton, config: TakeSolveConfig = TakeSolveConfig(),
                 prior: PosePrior | None = None):
        if isinstance(performer, Skeleton):
            performer = Performer(performer, rest_frames(performer))
        calibration = performer.calibration(take_calibration(info))
        canonical = performer.canonical
        scale = None if config.true_skeleton else take_bone_scale(info)
        if scale is not None:
            canonical = estimated_skeleton(canonical, scale)
        self.body = Tc21Body.from_skeleton(canonical)
        self._offsets = torch.as_tensor(self.body.offsets, dtype=torch.float64)
        self._calibrated = calibrated_sensors(calibration)
        if config.method == "orientation":
            self._bones, self._solve = BoneStream(calibration), None
        else:
            prior = prior if prior is not None else config.load_prior()
            solver = ImuSolver(self.body, site_offsets(canonical), prior, config.solver_config())
            self._bones, self._solve = None, solver.stream(calibration, info.fps)
        self.uses_prior = self._solve is not None and self._solve.solver.problem.prior is not None
        self._trust = SolveTrust(self.uses_prior, 0 if self._solve is None else acceleration_tail(self._solve.sweeps - 1))

    def push(self, orientation: np.ndarray, acceleration: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Solve the next ``K`` frames (after those pushed before).

        Args:
            orientation: ``(K, 13, 4)`` wxyz sensor -> IMU-world orientations, as a take stores them.
            acceleration: ``(K, 13, 3)`` specific force, m/s^2, sensor frame (unused by the
                ``"orientation"`` method).
            valid: ``(K, 13)`` bool; an invalid sample holds the sensor's last usable one.

        Returns:
            ``(K, 21, 3)`` float64 TC21 joints, root-relative metres (Hips at the origin).
        """
        orientation = np.asarray(orientation, np.float64)
        if self._solve is None:
            local = orientation_local_rotations(self._bones.push(orientation, np.asarray(valid, bool))[0])
        else:
            local = self._solve.push(orientation, np.asarray(acceleration, np.float64), np.asarray(valid, bool))
        # FK on rotation matrices (torch, as the solver's): a tenth of the per-frame cost of the
        # quaternion FK of motion.skeleton when streaming one frame at a time.
        matrices = torch.as_tensor(rotations.to_matrix(local))
        root = torch.zeros((len(local), 3), dtype=torch.float64)  # Hips at the origin
        return forward_kinematics(self._offsets, root, matrices)[0].numpy()

    def trust(self, orientation: np.ndarray, valid: np.ndarray) -> JointTrust:
        """The ``(K, 21)`` trust of the joints :meth:`push` gives for the same frames
        (:class:`~synthcap.solve.validity.SolveTrust`), from their ``orientation`` ``(K, 13, 4)``
        wxyz and ``valid`` ``(K, 13)`` bool: call it once per frame, in order, as :meth:`push`
        (the full solve's flags reach past a lost sample); any chunking agrees."""
        return self._trust.push(usable_samples(np.asarray(orientation), valid, self._calibrated))

    def push_sample(self, sample: Sample) -> np.ndarray:
        """:meth:`push` of the one frame ``sample``: its ``(21, 3)`` TC21 joints, root-relative metres."""
        return self.push(sample.imu_orientation[None], sample.imu_acceleration[None], sample.imu_valid[None])[0]


def solve_take(take: Take, config: TakeSolveConfig = TakeSolveConfig()) -> np.ndarray:
    """The IMU solve of a whole take.

    Args:
        take: the take (its IMU readings, calibration and performer, :func:`performer`).
        config: the solve.

    Returns:
        ``(T, 21, 3)`` float64 TC21 joints, root-relative metres (Hips at 0), on the
        performer's skeleton (or its estimate, :func:`take_bone_scale`).

    Raises:
        InputFormatError: a take without a usable calibration (:func:`take_calibration`),
            performer (:func:`performer`) or skeleton estimate.
        PriorFormatError: ``config.prior`` is not a readable prior.
    """
    return solve_take_trusted(take, config)[0]


def solve_take_trusted(take: Take, config: TakeSolveConfig = TakeSolveConfig()) -> tuple[np.ndarray, JointTrust]:
    """:func:`solve_take` of ``take`` with ``config``, and the ``(T, 21)`` trust of its joints
    (:mod:`synthcap.solve.validity`); raises as :func:`solve_take`."""
    stream = TakeSolveStream(take.info, performer(take), config)
    orientation, valid = np.asarray(take.imu_orientation), np.asarray(take.imu_valid)
    return stream.push(orientation, take.imu_acceleration, valid), stream.trust(orientation, valid)


# ---------------------------------------------------------------------------- prior
def take_motion(take: Take) -> Motion:
    """The performer's motion of a take, on the performer's own rig (:func:`performer`).

    Args:
        take: a synthetic take (its stored performer's motion, :func:`stored_performer`) or a
            TotalCapture one (the motion its ground-truth joint orientations define on the
            performer's Vicon skeleton).

    Returns:
        The :class:`~synthcap.motion.skeleton.Motion` (root m, local wxyz rotations, take fps).

    Raises:
        InputFormatError: the take stores neither a performer nor joint orientations.
    """
    if take.info.source == "synthetic":
        return stored_performer(take.info)
    if take.joint_orientations is None:
        raise InputFormatError(f"take {take.info.name!r}: fitting a pose prior needs its motion "
                               "(a synthetic take's stored performer or ground-truth joint orientations)")
    return _ground_truth_motion(take)


def fit_take_prior(takes: Sequence[Take | str | Path], variance: float = 0.95, stride: int = 2) -> PosePrior:
    """The PCA pose prior of the training takes' motions (:func:`take_motion`).

    Args:
        takes: takes in memory or take files (opened and closed here).
        variance: share of the total variance the kept components explain, in (0, 1].
        stride: use every ``stride``-th frame of each motion.

    Returns:
        The :class:`~synthcap.solve.pose_prior.PosePrior` (radians), each pose relative to its
        rig's own T-pose (:func:`~synthcap.solve.pose_prior.pose_vectors`).

    Raises:
        ConfigError: ``takes`` is empty.
        TakeFileError: a take file does not open (:func:`~synthcap.data.hdf5_take.open_take`).
        InputFormatError: a take stores neither a performer nor joint orientations.
        ValueError: ``variance`` outside (0, 1] (:func:`~synthcap.solve.pose_prior.fit_prior`).
    """
    motions = []
    for item in takes:
        if isinstance(item, Take):
            motions.append(take_motion(item))
            continue
        with open_take(item) as take:
            motions.append(take_motion(take))
    if not motions:
        raise ConfigError("fit_take_prior: no training takes given")
    return fit_prior(motions, variance, stride)
