"""Published orientation filters from PyPI behind one signature, for comparison with ours
(:mod:`synthcap.imu.ahrs`) and as an alternative filter of the simulated sensors.

- ``vqf`` (Laidig & Seel, "VQF: Highly accurate IMU orientation estimation with bias
  estimation and magnetic disturbance rejection", Information Fusion 2023): its real-time
  C++ filter ``vqf.VQF`` with the package's default parameters (tauAcc 3 s, tauMag 9 s, rest
  and motion bias estimation, magnetic disturbance rejection); output frame ENU.
- ``imufusion`` (x-io Technologies' Fusion, Madgwick's revised AHRS): ``imufusion.Ahrs`` with
  the settings of its documented example (gain 0.5, 2000 deg/s range, acceleration and
  magnetic rejection 10 deg, 5 s rejection timeout), NWU convention.

Both run one sensor at a time. Inputs: gyro rad/s, acc m/s^2, mag any unit (both filters
use only its direction), ``(K, 3)`` at ``fps`` Hz; output ``(K, 4)`` wxyz sensor -> NWU
world (x magnetic north, z up), the frame of :func:`synthcap.imu.ahrs.run_ahrs`.
"""

from __future__ import annotations

import numpy as np
import vqf

from synthcap import rotations

G = 9.81
# ENU = Rz(90 deg) NWU: a quarter turn about up takes NWU vectors to ENU
_NWU_FROM_ENU = rotations.from_axis_angle(np.array([0.0, 0.0, -np.pi / 2]))


def run_vqf(gyro: np.ndarray, acc: np.ndarray, mag: np.ndarray, fps: float) -> np.ndarray:
    """``vqf.VQF`` (real time, default parameters) over one sensor's samples.

    Args:
        gyro: ``(K, 3)`` angular rate, rad/s, sensor frame.
        acc: ``(K, 3)`` specific force, m/s^2, sensor frame.
        mag: ``(K, 3)`` magnetic field, sensor frame (any unit).
        fps: sample rate, Hz.

    Returns:
        ``(K, 4)`` wxyz sensor -> NWU IMU world (VQF's ENU output turned a quarter about up).
    """
    out = vqf.VQF(1.0 / fps).updateBatch(*(np.ascontiguousarray(v, dtype=np.float64) for v in (gyro, acc, mag)))
    return rotations.multiply(_NWU_FROM_ENU, out["quat9D"])


def run_imufusion(gyro: np.ndarray, acc: np.ndarray, mag: np.ndarray, fps: float) -> np.ndarray:
    """``imufusion.Ahrs`` (its example's settings, NWU convention) over one sensor's samples.

    Args:
        gyro: ``(K, 3)`` angular rate, rad/s, sensor frame (fed in deg/s).
        acc: ``(K, 3)`` specific force, m/s^2, sensor frame (fed in g).
        mag: ``(K, 3)`` magnetic field, sensor frame (any unit).
        fps: sample rate, Hz.

    Returns:
        ``(K, 4)`` wxyz sensor -> NWU IMU world.

    Raises:
        ModuleNotFoundError: imufusion is not installed (the ``dev`` extra).
    """
    import imufusion  # deferred: imufusion is an optional (dev extra) dependency

    ahrs = imufusion.Ahrs()
    ahrs.set_settings(imufusion.AhrsSettings(
        sample_rate=fps, convention=imufusion.CONVENTION_NWU, gain=0.5, gyroscope_range=2000.0,
        acceleration_rejection=10.0, magnetic_rejection=10.0, rejection_timeout=5.0))
    gyro_dps, acc_g = np.degrees(gyro), np.asarray(acc) / G
    out = np.empty((gyro_dps.shape[0], 4))
    for i in range(out.shape[0]):
        ahrs.update(gyro_dps[i], acc_g[i], mag[i])
        out[i] = ahrs.get_quaternion()
    return out


LIBRARY_FILTERS = {"vqf": run_vqf, "imufusion": run_imufusion}


def run_per_sensor(name: str, increments: np.ndarray, acc: np.ndarray, mag: np.ndarray, fps: float) -> np.ndarray:
    """A library filter over every sensor, fed the strapdown increments as the rates that
    reproduce them (rotation vector / period), as a device's SDI output.

    Args:
        name: ``"vqf"`` or ``"imufusion"`` (:data:`LIBRARY_FILTERS`).
        increments: ``(K, S, 4)`` wxyz sensor-frame rotation from sample k-1 to k.
        acc: ``(K, S, 3)`` specific force, m/s^2, sensor frame.
        mag: ``(K, S, 3)`` magnetic field, sensor frame.
        fps: output rate, Hz.

    Returns:
        ``(K, S, 4)`` wxyz sensor -> NWU IMU world.
    """
    rates = rotations.to_axis_angle(np.concatenate([increments[1:2], increments[1:]])) * fps
    return np.stack([LIBRARY_FILTERS[name](rates[:, s], acc[:, s], mag[:, s], fps) for s in range(acc.shape[1])], axis=1)
