"""The simulator's output type, :class:`ImuReadings`, and the calibration type.

Frames (DESIGN.md): *sensor frame* as in :mod:`placement`; *IMU world* is north-west-up
(x magnetic north, z up), the frame Xsens orientations are reported in; *world* is
synthcap's Z-up world. R_iw (``ImuCalibration.ref``) rotates IMU-world vectors into the world.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ImuCalibration:
    """Per-sensor calibration of paper Eq. 10 (R_bone = R_iw R_m R_ib^-1 in our column-vector
    convention; TotalCapture writes it R(q_ref) R(q_sensor) R(q_bone)^T).

    Attributes:
        ref: ``(S, 4)`` wxyz R_iw, IMU world -> world.
        bone: ``(S, 4)`` wxyz R_ib, sensor -> bone (the sensor's orientation in the bone frame).
    """

    ref: np.ndarray
    bone: np.ndarray


@dataclass(frozen=True)
class ImuReadings:
    """Simulated Xsens-like output, ``K`` samples of ``S`` = 13 sensors.

    Attributes:
        names: sensor names (``IMU_NAMES``).
        fps: output rate, Hz.
        times: ``(K,)`` video time of each IMU sample, seconds (k / fps plus clock offset and jitter).
        orientation: ``(K, S, 4)`` wxyz sensor -> IMU world (from the AHRS or the drift model).
        acceleration: ``(K, S, 3)`` specific force in the sensor frame, m/s^2, gravity included.
        gyro: ``(K, S, 3)`` angular rate in the sensor frame, rad/s.
        magnetometer: ``(K, S, 3)`` magnetic field in the sensor frame, a.u. (Earth field = 1).
        valid: ``(K, S)`` bool; where false the four arrays above are NaN.
        true_orientation: ``(K, S, 4)`` exact sensor -> world at the IMU sample times.
        true_bone: ``(K, S, 4)`` exact segment (bone) -> world at the IMU sample times.
        true_calibration: the exact R_iw and the mounting R_ib at the start of the take.
        calibration: the T-pose estimate (None if the take was not calibrated).
        slips: (sensor index, time s) of the slip events.
        bone_scale: ``(21,)`` the skeleton estimate the take's IMU solve gets, per TC21 bone
            its estimated / true length (:mod:`synthcap.imu.skeleton_estimate`); None: the
            true skeleton.
    """

    names: tuple[str, ...]
    fps: float
    times: np.ndarray
    orientation: np.ndarray
    acceleration: np.ndarray
    gyro: np.ndarray
    magnetometer: np.ndarray
    valid: np.ndarray
    true_orientation: np.ndarray
    true_bone: np.ndarray
    true_calibration: ImuCalibration
    calibration: ImuCalibration | None = None
    slips: tuple[tuple[int, float], ...] = ()
    bone_scale: np.ndarray | None = None

    @property
    def num_frames(self) -> int:
        """The number ``K`` of output samples."""
        return int(self.orientation.shape[0])
