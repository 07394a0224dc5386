"""Our filter and sensor model against a real recording (a BROAD trial).

Real: the orientation filters (ours, ``vqf``, ``imufusion``) on the trial's raw gyro,
accelerometer and magnetometer, scored against the optical truth with the publication's
metric. Simulated: the sensor model of :mod:`synthcap.imu.simulate` driven by the same
trial's optical motion with the preset measured on that trial
(:func:`synthcap.imu.sensor_fit.fitted_preset`), the same filters on its readings, scored
against the motion it was given. If the simulator errs like the sensor, the two errors agree.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from synthcap import rotations
from synthcap.imu.ahrs import run_ahrs
from synthcap.imu.broad import ENU_FROM_NWU, BroadTrial, broad_errors
from synthcap.imu.config import AhrsConfig, ImuConfig, OrientationConfig
from synthcap.imu.library_filters import LIBRARY_FILTERS
from synthcap.imu.sensor_fit import fitted_preset, rest_field, sensor_trajectory
from synthcap.imu.simulate import random_streams, resolve_config, simulate_sites

FILTER_NAMES = ("ours", "vqf", "imufusion")


@dataclass(frozen=True)
class FilterRun:
    """One filter on one recording: its BROAD errors (degrees) and speed (samples/s)."""

    errors: dict[str, float]
    samples_per_s: float


def run_filter(name: str, gyro: np.ndarray, acc: np.ndarray, mag: np.ndarray, fs: float, field_norm: float,
               dip_deg: float, ahrs_cfg: AhrsConfig) -> tuple[np.ndarray, float]:
    """One orientation filter over one sensor's readings, timed.

    Args:
        name: ``"ours"`` (:func:`~synthcap.imu.ahrs.run_ahrs`), ``"vqf"`` or ``"imufusion"``.
        gyro: ``(N, 3)`` angular rate, rad/s, sensor frame.
        acc: ``(N, 3)`` specific force, m/s^2, sensor frame.
        mag: ``(N, 3)`` magnetic field, sensor frame, in units whose Earth norm is ``field_norm``.
        fs: sample rate, Hz.
        field_norm: the Earth field's norm in ``mag``'s units (uT for BROAD, 1 for simulated a.u.).
        dip_deg: the Earth field's inclination, degrees (``"ours"`` only).
        ahrs_cfg: our filter's gains (``"ours"`` only).

    Returns:
        ``(q, speed)``: ``(N, 4)`` wxyz sensor -> ENU world, and samples per second of wall time.
    """
    start = time.perf_counter()
    if name == "ours":
        inc = rotations.from_axis_angle(gyro / fs)[:, None]
        q = run_ahrs(inc, acc[:, None], gyro[:, None], mag[:, None], fs, dip_deg, ahrs_cfg, field_norm=field_norm)[:, 0]
    else:
        q = LIBRARY_FILTERS[name](gyro, acc, mag, fs)
    speed = gyro.shape[0] / (time.perf_counter() - start)
    return rotations.multiply(ENU_FROM_NWU, q), speed


def real_runs(trial: BroadTrial, ahrs_cfg: AhrsConfig, names: tuple[str, ...] = FILTER_NAMES) -> dict[str, FilterRun]:
    """Each filter on the trial's real readings against its optical truth.

    Args:
        trial: the BROAD trial.
        ahrs_cfg: our filter's gains.
        names: the filters (:data:`FILTER_NAMES`).

    Returns:
        ``{name: FilterRun}`` (errors in degrees over the movement samples).
    """
    earth = rest_field(trial)
    runs = {}
    for name in names:
        q, speed = run_filter(name, trial.gyro, trial.acc, trial.mag, trial.fs, earth.magnitude_uT, earth.inclination_deg, ahrs_cfg)
        runs[name] = FilterRun(broad_errors(q, trial.quat, trial.movement), speed)
    return runs


def simulated_readings(trial: BroadTrial, seed: int = 0, preset: ImuConfig | None = None):
    """The sensor model's readings for the trial's optical motion (its filter is not run here).

    Args:
        trial: the BROAD trial.
        seed: the noise streams' seed.
        preset: the sensor model; None: the one measured on the trial (:func:`fitted_preset`).

    Returns:
        ``(outputs, truth)``: the one-sensor :class:`SensorOutputs` at the trial's samples
        (magnetometer in a.u.) and the motion's ``(N, 4)`` wxyz sensor -> ENU orientations.
    """
    cfg = resolve_config(replace(preset or fitted_preset(trial), orientation=OrientationConfig(mode="true")))
    traj = sensor_trajectory(trial)
    out = simulate_sites(traj, cfg, traj.times, random_streams(seed))
    return out, out.true_orientation[:, 0]


def simulated_runs(trial: BroadTrial, ahrs_cfg: AhrsConfig, seed: int = 0, names: tuple[str, ...] = FILTER_NAMES,
                   preset: ImuConfig | None = None) -> dict[str, FilterRun]:
    """Each filter on the simulated readings of the trial (:func:`simulated_readings`), fed
    as the real readings are (rates, not the simulator's strapdown increments), against the
    motion the readings were made from.

    Args:
        trial: the BROAD trial.
        ahrs_cfg: our filter's gains.
        seed: the noise streams' seed.
        names: the filters (:data:`FILTER_NAMES`).
        preset: the sensor model; None: the one measured on the trial.

    Returns:
        ``{name: FilterRun}`` (errors in degrees over the movement samples).
    """
    cfg = preset or fitted_preset(trial)
    out, truth = simulated_readings(trial, seed, cfg)
    runs = {}
    for name in names:
        q, speed = run_filter(name, out.gyro[:, 0], out.acceleration[:, 0], out.magnetometer[:, 0], trial.fs, 1.0,
                              cfg.earth_field.inclination_deg, ahrs_cfg)
        runs[name] = FilterRun(broad_errors(q, truth, trial.movement), speed)
    return runs
