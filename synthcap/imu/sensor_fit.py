"""An IMU preset measured on a real recording with optical truth (a BROAD trial).

Everything the simulator then does with the trial's optical motion (held still where the
sensor's readings say it lies still: :func:`sensor_trajectory`) comes from these
measurements of the real sensor and its surroundings, never from the filter's error:

- noise (:func:`fit_noise`): per sensor the Allan deviation of the rest samples before the
  movement phase (IEEE Std 952 read-off, :mod:`synthcap.imu.allan`): white-noise density N
  from the -1/2 slope part, bias instability B from the curve's floor; the gyro's constant
  bias is its mean at rest; the accelerometer's comes with its axes (below); the full scales are the datasheet's (+/-16 g,
  +/-2000 deg/s); quantisation is left out (the readings' steps are below their noise);
- timing (:func:`fit_delays`): each sensor's latency against the optical motion (the delay
  that best lines up its readings with the ideal ones derived from the optical poses), and
  the magnetometer's own sample rate (its readings repeat between its samples);
- Earth field: norm, dip and the horizontal direction of north in the optical ENU world,
  from the rest samples;
- the magnetometer's calibration residual (:func:`fit_iron`): soft-iron matrix and
  hard-iron offset against the Earth field turned by the optical orientation;
- the inertial sensors' axes (:func:`fit_axes`): each one's scale-factor / cross-axis /
  misalignment matrix against the optical frame, the accelerometer's on the quasi-static
  samples (gravity, whose direction the optical orientation gives exactly) with its bias, the
  gyro's over the movement phase;
- the gyro's motion bias (:func:`fit_motion_bias`): how its bias in motion differs from its
  bias at rest (which the filters learn), read off the drift of its strapdown orientation
  from the optical one over the whole movement phase (:func:`strapdown_drift`; in
  independent windows the optical pose's own noise at their ends dominates), not off the
  mean of its rate residual: hand-held motion has a body-frame mean rate of degrees per
  second (a swing's rectified coning), along which a rate-domain bias and the axes matrix
  trade off;
- the room (:func:`fit_gradient`): the field's gradient along the optical positions;
- magnetic disturbances (:func:`fit_carried_magnet`, :func:`fit_dipole`): a magnet carried
  with the sensor is a constant sensor-frame field over the stretch where the field's norm
  departs from the Earth's, brought and taken away along its measured path; a magnet lying
  in the room is a dipole fitted (position and moment) to the world-frame field residual
  along the optical positions;
- taps (:func:`fit_shocks`): the high-passed accelerometer's impulses: their rate, median
  peak and spread, axis, ring frequency and decay.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.optimize import least_squares
from scipy.signal import butter, sosfiltfilt

from synthcap import rotations
from synthcap.imu.allan import allan_deviation, read_bias_instability, read_random_walk
from synthcap.imu.broad import BroadTrial, optical_trajectory
from synthcap.imu.config import (
    CarriedMagnet, Dipole, EarthFieldConfig, FieldGradientConfig, ImuConfig, InertialSensorConfig, MagnetometerConfig, SamplingConfig,
    ShockConfig,
)
from synthcap.imu.ideal import SiteSplines, SiteTrajectory
from synthcap.imu.magnetic import MU0_OVER_4PI_UT, gradient_field
from synthcap.imu.noise import MOTION_FORCE, MOTION_RATE, motion_activity

G = 9.81
OPTICAL_CUTOFF_HZ = 15.0  # low-pass of the optical poses (best agreement with the real gyro)
WHITE_TAU_S = 0.1  # the -1/2 slope is read on tau <= this
ACC_RANGE = 16.0 * G  # myon aktos-t full scales: +/-16 g, +/-2000 deg/s
GYRO_RANGE = np.radians(2000.0)
CARRIED_NORM_DEV = 0.15  # a carried magnet: a sensor-frame residual field above this share of the Earth's
# its path in and out: the residual low-passed at this rate (Hz), sampled every this many s,
# from where it rises above this share of the Earth field (the undisturbed residual stays
# under 0.03) to where it comes within this share of the plateau
PATH_LOWPASS_HZ = 5.0
PATH_STEP_S = 0.05
PATH_ONSET = 0.05
PATH_SETTLE = 0.1
REST_FIELD_DEV = 0.03  # the rest phase ends early where the world-frame field leaves its start by this share
IRON_RIDGE = 0.01  # pull of the soft-iron fit towards identity, per sample (relative to |b|^2)
DIPOLE_MIN_UT = 6.0  # a room magnet: a world-frame residual above this (the undisturbed trials stay under 4 uT)
SHOCK_HP_HZ = 15.0
SHOCK_THRESHOLD = 20.0  # m/s^2 of high-passed specific force
SHOCK_GAP_S = 0.05  # impulses closer than this are one tap
AXES_LOWPASS_HZ = 1.0  # the axes are fitted on readings and optical ideals low-passed here
AXES_RIDGE = 0.01  # pull of the axes fits towards identity, per sample (relative to the signal's mean square)
STATIC_ACC = 0.5  # m/s^2: quasi-static samples have an optical linear acceleration below this
STATIC_RATE = 0.5  # rad/s ... and an angular rate below this
GAP_MARGIN_S = 1.0  # samples this near an optical gap (filled by interpolation) are not used
STILL_SMOOTH_S = 0.2  # the still test looks at moving means this long (s), as the filter's rest test
STILL_MIN_S = 1.0  # and at stretches at least this long (s)
# the motion bias's strapdown steps (s): the drift is read off the optical pose this often
MOTION_BIAS_STEP_S = 0.5


@dataclass(frozen=True)
class NoiseFit:
    """White-noise density and bias instability of one sensor (units as the readings)."""

    noise_density: float
    bias_instability: float


def fit_noise(samples: np.ndarray, fs: float) -> NoiseFit:
    """Allan-deviation figures of rest samples, axes pooled. The rest phases last 26-46 s, so
    the floor is read on tau up to about a thirtieth of that (the default taus reach a tenth;
    those above a third of the largest rest on a handful of clusters and are left out): B is
    then an upper bound (the curve may fall further at longer tau).

    Args:
        samples: ``(N, 3)`` readings at rest (rad/s, m/s^2 or uT), sensor frame.
        fs: the sample rate, Hz.

    Returns:
        The :class:`NoiseFit` (density in units/sqrt(Hz), instability in units).
    """
    taus, adev = allan_deviation(samples - samples.mean(axis=0), fs)
    pooled = np.sqrt(np.mean(adev**2, axis=1))
    keep = taus <= taus[-1] / 3  # the last taus rest on a handful of clusters
    return NoiseFit(read_random_walk(taus, pooled, WHITE_TAU_S), read_bias_instability(taus[keep], pooled[keep]))


def rest_field(trial: BroadTrial) -> EarthFieldConfig:
    """The Earth field at rest before the movement.

    Args:
        trial: the BROAD trial.

    Returns:
        The :class:`EarthFieldConfig`: norm (uT), dip (degrees, from the accelerometer's up)
        and north's heading in the ENU world (degrees from +x towards +y, by the optical orientation).
    """
    still = _finite_rest(trial)
    world = rotations.rotate(trial.quat[still], trial.mag[still]).mean(axis=0)
    up, mag = trial.acc[still].mean(axis=0), trial.mag[still].mean(axis=0)
    dip = np.degrees(np.arcsin(-np.dot(up, mag) / np.linalg.norm(up) / np.linalg.norm(mag)))
    return EarthFieldConfig(float(np.linalg.norm(trial.mag[still], axis=-1).mean()), float(dip),
                            float(np.degrees(np.arctan2(world[1], world[0]))))


def fit_delays(trial: BroadTrial, splines: SiteSplines, earth: EarthFieldConfig) -> tuple[float, float, float]:
    """The latency of the accelerometer, gyro and magnetometer against the optical motion: the
    delay in [0, 10] samples (to an eighth of a sample) that minimises the RMS difference of
    the readings from the ideal ones over the movement phase.

    Args:
        trial: the BROAD trial.
        splines: the splines of its optical trajectory (:func:`optical_trajectory`).
        earth: the rest field (:func:`rest_field`).

    Returns:
        ``(acc, gyro, mag)`` delays, seconds.
    """
    ok = np.flatnonzero(trial.movement & np.isfinite(trial.quat).all(axis=-1))[::3]
    times = ok / trial.fs
    rest = _finite_rest(trial)
    gyro_bias = trial.gyro[rest].mean(axis=0)
    field_world = rotations.rotate(trial.quat[rest], trial.mag[rest]).mean(axis=0)

    def rms(lag: float) -> np.ndarray:
        ideal = splines.sample(times - lag / trial.fs, earth)
        residuals = (trial.acc[ok] - ideal.specific_force[:, 0], trial.gyro[ok] - gyro_bias - ideal.angular_rate[:, 0],
                     rotations.rotate(ideal.orientations[:, 0], trial.mag[ok]) - field_world)
        return np.array([np.sqrt(np.mean(np.sum(r**2, axis=-1))) for r in residuals])

    cache: dict[float, np.ndarray] = {}

    def cost(lag: float) -> np.ndarray:
        if lag not in cache:
            cache[lag] = rms(lag)
        return cache[lag]

    delays = []
    for j in range(3):
        centre = min(np.arange(0.0, 10.01, 1.0), key=lambda lag: cost(float(lag))[j])
        fine = np.clip(centre + np.arange(-0.875, 0.876, 0.125), 0.0, None)
        delays.append(float(min(fine, key=lambda lag: cost(float(lag))[j]) / trial.fs))
    return delays[0], delays[1], delays[2]


def _finite_rest(trial: BroadTrial) -> np.ndarray:
    """Indices of the rest samples before the movement phase with a finite optical pose,
    up to where the world-frame field leaves that of their first seconds (a magnet brought
    near before the movement starts)."""
    rest = np.arange(trial.num_samples)[trial.rest_slices()[0]]
    rest = rest[np.isfinite(trial.quat[rest]).all(axis=-1)]
    world = rotations.rotate(trial.quat[rest], trial.mag[rest])
    width = int(trial.fs)
    smooth = np.stack([np.convolve(world[:, d], np.ones(width) / width, mode="same") for d in range(3)], axis=-1)
    first = world[: int(5 * trial.fs)].mean(axis=0)
    moved = np.flatnonzero(np.linalg.norm(smooth - first, axis=-1)[width:-width] > REST_FIELD_DEV * np.linalg.norm(first))
    return rest[: moved[0]] if moved.size else rest


def still_samples(trial: BroadTrial) -> np.ndarray:
    """Where the sensor lies still, by its own readings: outside the movement phase, stretches
    of at least ``STILL_MIN_S`` whose gyro (less its rest bias) and specific force (less g),
    as ``STILL_SMOOTH_S`` moving means, stay under the simulator's motion thresholds
    (:data:`~synthcap.imu.noise.MOTION_RATE`, :data:`~synthcap.imu.noise.MOTION_FORCE`).

    Args:
        trial: the BROAD trial.

    Returns:
        ``(N,)`` bool.
    """
    width = max(1, int(round(STILL_SMOOTH_S * trial.fs)))
    gyro = uniform_filter1d(trial.gyro - trial.gyro[_finite_rest(trial)].mean(axis=0), width, axis=0, mode="nearest")
    acc = uniform_filter1d(trial.acc, width, axis=0, mode="nearest")
    quiet = ~trial.movement & (np.linalg.norm(gyro, axis=-1) < MOTION_RATE) & (np.abs(np.linalg.norm(acc, axis=-1) - G) < MOTION_FORCE)
    edges = np.flatnonzero(np.diff(np.r_[0, quiet.astype(int), 0]))
    still = np.zeros(trial.num_samples, bool)
    for a, b in zip(edges[::2], edges[1::2]):
        if (b - a) / trial.fs >= STILL_MIN_S:
            still[a:b] = True
    return still


def sensor_trajectory(trial: BroadTrial) -> SiteTrajectory:
    """The motion the sensor experiences: the optical one (:func:`optical_trajectory`,
    ``OPTICAL_CUTOFF_HZ``), held still where the sensor's readings say it lies still
    (:func:`still_samples`)."""
    return optical_trajectory(trial, OPTICAL_CUTOFF_HZ, still_samples(trial))


def held_rate(samples: np.ndarray, fs: float) -> float:
    """The rate at which a sensor really samples when its readings at ``fs`` repeat between samples.

    Args:
        samples: ``(N, 3)`` readings at ``fs``.
        fs: the recording's rate, Hz.

    Returns:
        Hz; 0 when under 1 % of the samples repeat the one before.
    """
    repeats = float(np.mean(np.all(samples[1:] == samples[:-1], axis=-1)))
    return 0.0 if repeats < 0.01 else fs * (1.0 - repeats)


def magnetometer_residual(trial: BroadTrial, orientation: np.ndarray, earth: EarthFieldConfig) -> tuple[np.ndarray, np.ndarray]:
    """What the magnetometer reads beyond the Earth field.

    Args:
        trial: the BROAD trial (``mag`` in uT).
        orientation: ``(N, 4)`` wxyz sensor -> ENU poses the readings belong to (the optical
            poses a magnetometer latency earlier).
        earth: the rest field.

    Returns:
        ``(sensor, world)``: the residual, uT, ``(N, 3)`` in the sensor frame and in the ENU world.
    """
    earth_s = rotations.rotate(rotations.conjugate(orientation), _earth_vector(earth))
    sensor = trial.mag - earth_s
    return sensor, rotations.rotate(orientation, sensor)


def fit_carried_magnet(trial: BroadTrial, orientation: np.ndarray, earth: EarthFieldConfig,
                       delay_s: float = 0.0) -> CarriedMagnet | None:
    """A magnet carried with the sensor: the longest stretch where the sensor-frame residual
    field (low-passed at 1 Hz) exceeds ``CARRIED_NORM_DEV`` of the Earth field. Unlike the
    field's norm, this residual is constant while the magnet rides along, whatever the
    sensor's orientation: its plateau is the residual's mean there. The magnet's arrival and
    departure are its measured path (:func:`_magnet_path`): brought by hand, it comes along a
    path on which its field at the sensor turns and grows (trial 33: first along the sensor's
    x axis, 0.3-0.5 Earth fields for 2 s, before it settles along z).

    Args:
        trial: the BROAD trial.
        orientation: ``(N, 4)`` wxyz sensor -> ENU poses of the readings.
        earth: the rest field.
        delay_s: the magnetometer's latency (the reading at t is of the field at t - delay_s), s.

    Returns:
        The :class:`CarriedMagnet` (its plateau, a.u., sensor frame; start / end s where the
        stretch begins and ends; the path's keyframes), or None when no stretch lasts 2 s.
    """
    sensor, _ = magnetometer_residual(trial, orientation, earth)
    sos = butter(2, 1.0 / (0.5 * trial.fs), output="sos")
    strength = sosfiltfilt(sos, np.linalg.norm(sensor, axis=-1)) / earth.magnitude_uT
    on = strength > CARRIED_NORM_DEV
    edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
    runs = [(a, b) for a, b in zip(edges[::2], edges[1::2]) if (b - a) / trial.fs >= 2.0]
    if not runs:
        return None
    start, stop = max(runs, key=lambda r: r[1] - r[0])
    plateau, path_s, path_au = _magnet_path(sensor / earth.magnitude_uT, start, stop, trial.fs)
    return CarriedMagnet(tuple(float(v) for v in plateau), float(start / trial.fs - delay_s), float(stop / trial.fs - delay_s),
                         ramp_s=1.0, path_s=tuple(float(v - delay_s) for v in path_s),
                         path_au=tuple(float(v) for v in path_au.ravel()))


def _magnet_path(residual: np.ndarray, start: int, stop: int, fs: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A carried magnet's plateau and path from the sensor-frame residual ``(N, 3)`` (a.u.)
    and its stretch ``[start, stop)`` (samples).

    The residual is low-passed at ``PATH_LOWPASS_HZ``; the plateau is the residual's mean
    where it stays within ``PATH_SETTLE`` of it (from the stretch's inner part, refined once);
    the keyframes are zero where the residual last rises above ``PATH_ONSET`` before the
    stretch, the residual every ``PATH_STEP_S`` until it settles, the plateau until it last
    leaves it, the residual again, and zero where it falls under the onset.

    Returns:
        ``(plateau (3,), times (K,) s of the readings, keys (K, 3))``, a.u., sensor frame.
    """
    sos = butter(2, PATH_LOWPASS_HZ / (0.5 * fs), output="sos")
    smooth = sosfiltfilt(sos, residual, axis=0)
    second = int(fs)
    first, last = start + second, max(stop - second, start + second + 1)
    for _ in range(2):
        plateau = residual[first:last].mean(axis=0)
        near = np.flatnonzero(np.linalg.norm(smooth[start:stop] - plateau, axis=-1) < PATH_SETTLE * np.linalg.norm(plateau))
        if near.size < 2:  # never settles: the inner part's mean, over the inner part
            break
        first, last = start + near[0], start + near[-1] + 1
    weak = np.flatnonzero(np.linalg.norm(smooth, axis=-1) < PATH_ONSET)
    before, after = weak[weak < start], weak[weak >= stop]
    # the keyframes must increase where the stretch touches the recording's ends
    arrive = min(before[-1] if before.size else 0, first - 1)
    departed = max(after[0] if after.size else residual.shape[0] - 1, last)
    step = max(1, int(round(PATH_STEP_S * fs)))
    ramp_in = np.arange(arrive + step, first, step)
    ramp_out = np.arange(last - 1 + step, departed, step)
    index = np.r_[arrive, ramp_in, first, last - 1, ramp_out, departed]
    keys = np.vstack([np.zeros(3), smooth[ramp_in], plateau, plateau, smooth[ramp_out], np.zeros(3)])
    return plateau, index / fs, keys


def _earth_vector(earth: EarthFieldConfig) -> np.ndarray:
    """Earth field (uT) in the ENU world of an :class:`EarthFieldConfig`."""
    psi, inc = np.radians(earth.north_heading_deg), np.radians(earth.inclination_deg)
    return earth.magnitude_uT * np.array([np.cos(inc) * np.cos(psi), np.cos(inc) * np.sin(psi), -np.sin(inc)])


def _usable(trial: BroadTrial, exclude: CarriedMagnet | None) -> np.ndarray:
    """Samples with an optical pose and no carried magnet nearby (within ``ramp_s`` of its
    path, or of its stretch)."""
    ok = np.isfinite(trial.quat).all(axis=-1)
    if exclude is not None:
        t = np.arange(trial.num_samples) / trial.fs
        first, last = (exclude.path_s[0], exclude.path_s[-1]) if exclude.path_s else (exclude.start_s, exclude.end_s)
        ok &= (t < first - exclude.ramp_s) | (t > last + exclude.ramp_s)
    return ok


def _affine_towards_identity(x: np.ndarray, y: np.ndarray, ridge: float, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Least squares ``y ~ A x + h`` over rows ``x, y (N, 3)``, with A pulled towards I by
    ``ridge`` per sample relative to ``scale^2`` (the signal's mean square): ``(A (3, 3), h (3,))``."""
    weight = np.sqrt(ridge * x.shape[0]) * scale
    design = np.vstack([np.c_[x, np.ones(x.shape[0])], np.c_[weight * np.eye(3), np.zeros(3)]])
    target = np.vstack([y, weight * np.eye(3)])
    w = np.linalg.lstsq(design, target, rcond=None)[0]
    return w[:3].T, w[3]


def fit_iron(trial: BroadTrial, orientation: np.ndarray, earth: EarthFieldConfig,
             exclude: CarriedMagnet | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The magnetometer's calibration residual ``m = A R^T b + h`` (soft-iron matrix A,
    hard-iron offset h), fitted over the samples without a carried magnet and with a
    world-frame residual under ``DIPOLE_MIN_UT`` (a room magnet's close passes are not the
    sensor's), ridge-pulled towards A = I (``IRON_RIDGE`` per sample) so that orientations
    the trial barely visits do not decide it.

    Args:
        trial: the BROAD trial.
        orientation: ``(N, 4)`` wxyz sensor -> ENU poses of the readings.
        earth: the rest field (b, uT).
        exclude: a carried magnet whose stretch (with its ramps) is left out.

    Returns:
        ``(A, h)``: ``(3, 3)`` and ``(3,)`` uT, sensor frame.
    """
    _, world = magnetometer_residual(trial, orientation, earth)
    ok = _usable(trial, exclude) & (np.linalg.norm(world, axis=-1) < DIPOLE_MIN_UT)
    x = rotations.rotate(rotations.conjugate(orientation[ok]), _earth_vector(earth))
    return _affine_towards_identity(x, trial.mag[ok], IRON_RIDGE, earth.magnitude_uT)


def fit_axes(readings: np.ndarray, ideal: np.ndarray, use: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    """A sensor's axes against the reference frame of ``ideal``: ``readings ~ M ideal + b``,
    both low-passed at ``AXES_LOWPASS_HZ`` (the optical ideals carry noise and the
    interpolation of its gaps above that), M ridge-pulled towards I (``AXES_RIDGE`` per sample).

    Args:
        readings: ``(N, 3)`` real readings, sensor frame.
        ideal: ``(N, 3)`` ideal readings of the optical motion, same units.
        use: ``(N,)`` bool, the samples fitted.
        fs: the sample rate, Hz.

    Returns:
        ``(M, b)``: ``(3, 3)`` and ``(3,)`` in the readings' units.
    """
    sos = butter(2, AXES_LOWPASS_HZ / (0.5 * fs), output="sos")
    x, y = sosfiltfilt(sos, ideal, axis=0)[use], sosfiltfilt(sos, readings, axis=0)[use]
    return _affine_towards_identity(x, y, AXES_RIDGE, float(np.sqrt(np.mean(np.sum(x * x, axis=-1)))))


def _near_gap(trial: BroadTrial) -> np.ndarray:
    """``(N,)`` bool: samples within ``GAP_MARGIN_S`` of a sample the optical system lost."""
    margin = int(GAP_MARGIN_S * trial.fs)
    gap = ~np.isfinite(trial.quat).all(axis=-1)
    return np.convolve(gap.astype(float), np.ones(2 * margin + 1), mode="same") > 0


def fit_inertial_axes(trial: BroadTrial, splines: SiteSplines, earth: EarthFieldConfig, acc_delay: float,
                      gyro_delay: float) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """:func:`fit_axes` of the accelerometer on the quasi-static samples (optical linear
    acceleration under ``STATIC_ACC``, rate under ``STATIC_RATE``) and of the gyro over the
    movement phase, both on samples at least ``GAP_MARGIN_S`` from an optical gap, each sensor
    against the ideal readings of the optical motion its delay earlier.

    Args:
        trial: the BROAD trial.
        splines: the splines of its optical trajectory.
        earth: the rest field.
        acc_delay: the accelerometer's latency, seconds (:func:`fit_delays`).
        gyro_delay: the gyro's latency, seconds.

    Returns:
        ``((M_acc, b_acc), (M_gyro, b_gyro))``: ``(3, 3)`` matrices and ``(3,)`` biases (m/s^2;
        rad/s, the gyro's bias in motion).
    """
    times = np.arange(trial.num_samples) / trial.fs
    near_gap = _near_gap(trial)
    acc_ideal = splines.sample(times - acc_delay, earth)
    gyro_ideal = splines.sample(times - gyro_delay, earth)
    sos = butter(2, AXES_LOWPASS_HZ / (0.5 * trial.fs), output="sos")
    linear = np.linalg.norm(sosfiltfilt(sos, splines.positions(times - acc_delay, 2)[:, 0], axis=0), axis=-1)
    rate = np.linalg.norm(sosfiltfilt(sos, acc_ideal.angular_rate[:, 0], axis=0), axis=-1)
    static = ~near_gap & (linear < STATIC_ACC) & (rate < STATIC_RATE)
    acc = fit_axes(trial.acc, acc_ideal.specific_force[:, 0], static, trial.fs)
    gyro = fit_axes(trial.gyro, gyro_ideal.angular_rate[:, 0], ~near_gap & trial.movement, trial.fs)
    return acc, gyro


@dataclass(frozen=True)
class StrapdownDrift:
    """How far the gyro's strapdown orientation drifts from the optical one over the movement
    phase, every ``MOTION_BIAS_STEP_S`` (:func:`strapdown_drift`).

    Attributes:
        times: ``(K,)`` s, the ends of the usable steps.
        error: ``(K, 3)`` rad, world frame (ENU): the error rotation accumulated over the
            run's steps up to each end (first order: the steps' error rotations summed).
        design: ``(K, 3, 3)`` s: ``int u R dt`` over the same steps (u the motion activity,
            R sensor -> world), so that a sensor-frame rate error d while moving adds
            ``design @ d`` to ``error``.
        run: ``(K,)`` int: steps that follow each other without an optical gap share a run.
    """

    times: np.ndarray
    error: np.ndarray
    design: np.ndarray
    run: np.ndarray


def strapdown_drift(trial: BroadTrial, splines: SiteSplines, earth: EarthFieldConfig, gyro_delay: float,
                    axes: np.ndarray, rest_bias: np.ndarray) -> StrapdownDrift:
    """The strapdown drift of the gyro's readings less ``rest_bias``, with the ``axes`` matrix
    undone, from the optical orientation (``splines``), over consecutive steps of
    ``MOTION_BIAS_STEP_S`` in the movement phase whose ends are at least ``GAP_MARGIN_S`` from
    an optical gap; each step starts from the optical pose, and its error rotation is summed
    along the run it belongs to.

    Args:
        trial: the BROAD trial.
        splines: the splines of its optical trajectory.
        earth: the rest field.
        gyro_delay: the gyro's latency, seconds (:func:`fit_delays`).
        axes: ``(3, 3)`` the gyro's axes matrix M (:func:`fit_inertial_axes`).
        rest_bias: ``(3,)`` its bias at rest, rad/s.

    Returns:
        The :class:`StrapdownDrift` (no rows when the movement phase is shorter than a step).
    """
    n = int(round(MOTION_BIAS_STEP_S * trial.fs))
    dt = 1.0 / trial.fs
    idx = np.flatnonzero(trial.movement)
    near_gap = _near_gap(trial)
    starts = np.arange(idx[0], idx[-1] + 1 - n, n)
    usable = ~near_gap[starts] & ~near_gap[starts + n]
    starts = starts[usable]
    if starts.size == 0:
        return StrapdownDrift(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros(0, int))
    # reading i is the mean rate over [t_i - delay - dt/2, t_i - delay + dt/2]
    times = np.arange(trial.num_samples) / trial.fs - gyro_delay
    ideal = splines.sample(times, earth)
    activity = motion_activity(ideal.angular_rate, ideal.specific_force, trial.fs)[:, 0]
    rate = np.linalg.solve(axes, (trial.gyro - rest_bias).T).T
    window = starts[:, None] + np.arange(n)
    inc = rotations.from_axis_angle(rate[window] * dt)  # (W, n, 4)
    q = inc[:, 0]
    for j in range(1, n):
        q = rotations.multiply(q, inc[:, j])
    ends = splines.orientations(np.stack([times[starts], times[starts + n]]).ravel() - 0.5 * dt)[:, 0].reshape(2, -1, 4)
    optical = rotations.multiply(rotations.conjugate(ends[0]), ends[1])
    error = rotations.rotate(ends[1], rotations.to_axis_angle(rotations.multiply(rotations.conjugate(optical), q)))
    design = np.einsum("wn,wnij->wij", activity[window], rotations.to_matrix(ideal.orientations[window, 0])) * dt
    run = np.cumsum(~usable)[usable]  # an unusable step between two usable ones breaks the run
    for r in np.unique(run):
        error[run == r] = np.cumsum(error[run == r], axis=0)
        design[run == r] = np.cumsum(design[run == r], axis=0)
    return StrapdownDrift((starts + n) / trial.fs, error, design, run)


def fit_motion_bias(trial: BroadTrial, splines: SiteSplines, earth: EarthFieldConfig, gyro_delay: float,
                    axes: np.ndarray, rest_bias: np.ndarray) -> np.ndarray:
    """The gyro's bias change in motion, as its orientation drift shows it over the whole
    movement phase: the strapdown integral of the readings less the rest bias, with the axes
    matrix undone, is compared with the optical orientation every ``MOTION_BIAS_STEP_S``
    (steps whose ends are at least ``GAP_MARGIN_S`` from an optical gap). A bias d (scaled by
    the motion activity u(t), :func:`~synthcap.imu.noise.motion_activity`, as the simulator
    applies it) makes the world-frame error rotation accumulated from the phase's start to t
    ``(int_0^t u R dt) M^-1 d`` (first order); that trajectory, less its mean over each run of
    consecutive usable steps (the optical pose it starts from is itself off), is solved for d
    by least squares. This is the drift an orientation filter integrates; the mean of the
    rate residual (:func:`fit_axes`'s bias) is not, where the body-frame rate has a mean that
    the axes matrix and the bias share.

    Why the whole trajectory and not independent windows: the optical orientation differs
    from the strapdown by its own noise and bandwidth, 0.06-0.25 deg RMS per axis over 0.1 s
    already on the BROAD trials (more under fast rotation), where the gyro's noise integrates
    to 0.003 deg and its bias in motion to 0.005. A window's drift carries that error at both
    its ends, so consecutive windows' drifts are anti-correlated (they change sign window by
    window, +/-0.3 deg per 10 s on trial 07) and a bias solved from a dozen of them is off by
    it (trial 07's x axis: 0.071 deg/s from 10 s windows, 0.046 from its trajectory); the
    trajectory sees each optical pose once, as an error that does not accumulate. Over that
    trajectory a constant bias in motion leaves 0.12-0.15 deg RMS on the undisturbed trials
    02, 11 and 16 (0.28 on 07), about the optical noise; terms in the rate (scale factors
    unequal for + and - rates, |rate|, rate^2, cross-axis products, the angular
    acceleration), or in the acceleration, add nothing that holds across trials or from one
    half of a trial to the other.

    Args:
        trial, splines, earth, gyro_delay, axes, rest_bias: as :func:`strapdown_drift`.

    Returns:
        ``(3,)`` rad/s, sensor frame; zeros when no two consecutive steps are usable.
    """
    drift = strapdown_drift(trial, splines, earth, gyro_delay, axes, rest_bias)
    if drift.run.size < 2:
        return np.zeros(3)
    error, design = drift.error.copy(), drift.design.copy()
    for r in np.unique(drift.run):  # each run starts from an optical pose that is itself off
        error[drift.run == r] -= error[drift.run == r].mean(axis=0)
        design[drift.run == r] -= design[drift.run == r].mean(axis=0)
    solution = np.linalg.lstsq(design.reshape(-1, 3), error.reshape(-1), rcond=None)[0]
    return axes @ solution


def fit_gradient(trial: BroadTrial, orientation: np.ndarray, earth: EarthFieldConfig,
                 exclude: CarriedMagnet | None = None) -> FieldGradientConfig:
    """The room's field gradient about the first optical position: least squares of the
    world-frame residual (low-passed at 1 Hz) on the displacement, over the samples where that
    residual is under ``DIPOLE_MIN_UT`` (a magnet's close passes are the dipole's).

    Args:
        trial: the BROAD trial (its magnetometer corrected for A and h).
        orientation: ``(N, 4)`` wxyz sensor -> ENU poses of the readings.
        earth: the rest field.
        exclude: a carried magnet whose stretch is left out.

    Returns:
        The :class:`FieldGradientConfig` (uT/m, world ENU; origin metres).
    """
    _, world = magnetometer_residual(trial, orientation, earth)
    sos = butter(2, 1.0 / (0.5 * trial.fs), output="sos")
    smooth = sosfiltfilt(sos, world, axis=0)
    ok = _usable(trial, exclude) & (np.linalg.norm(smooth, axis=-1) < DIPOLE_MIN_UT)
    origin = trial.pos[np.flatnonzero(np.isfinite(trial.pos).all(axis=-1))[0]]
    g = np.linalg.lstsq(trial.pos[ok] - origin, smooth[ok], rcond=None)[0].T
    return FieldGradientConfig(tuple(float(v) for v in g.ravel()), tuple(float(v) for v in origin))


def fit_dipole(trial: BroadTrial, orientation: np.ndarray, earth: EarthFieldConfig, exclude: CarriedMagnet | None = None,
               gradient: FieldGradientConfig | None = None, min_field_ut: float = DIPOLE_MIN_UT) -> Dipole | None:
    """A magnet lying in the room: the dipole whose field best explains the world-frame
    residual of the magnetometer (beyond the room ``gradient``) along the optical positions
    (robust least squares from six starts around the strongest residual).

    Args:
        trial: the BROAD trial (its magnetometer corrected for A and h).
        orientation: ``(N, 4)`` wxyz sensor -> ENU poses of the readings (as in
            :func:`magnetometer_residual`).
        earth: the rest field.
        exclude: a carried magnet whose stretch is left out.
        gradient: the room gradient removed first; None: none.
        min_field_ut: the residual (low-passed at 5 Hz) must exceed this, uT.

    Returns:
        The :class:`Dipole` (position m, moment A m^2, ENU world), or None.
    """
    _, world = magnetometer_residual(trial, orientation, earth)
    if gradient is not None:
        world = world - earth.magnitude_uT * gradient_field(trial.pos, gradient, earth)
    ok = _usable(trial, exclude)
    sos = butter(2, 5.0 / (0.5 * trial.fs), output="sos")
    strength = sosfiltfilt(sos, np.linalg.norm(world, axis=-1))
    if strength[ok].max() < min_field_ut:
        return None
    step = max(1, int(trial.fs / 50))  # 50 Hz is plenty for a static field along the path
    pos_s, res_s = trial.pos[ok][::step], world[ok][::step]

    def model(p: np.ndarray) -> np.ndarray:
        r = pos_s - p[:3]
        d = np.maximum(np.linalg.norm(r, axis=-1, keepdims=True), 0.02)
        rh = r / d
        return MU0_OVER_4PI_UT * (3.0 * rh * np.sum(rh * p[3:], axis=-1, keepdims=True) - p[3:]) / d**3

    peak = trial.pos[ok][np.argmax(strength[ok])]
    starts = [np.r_[peak + offset, 0.0, 0.0, 0.0] for offset in 0.1 * np.vstack([np.eye(3), -np.eye(3)])]
    sol = min((least_squares(lambda p: (model(p) - res_s).ravel(), x0, loss="soft_l1", f_scale=2.0) for x0 in starts),
              key=lambda r: r.cost)
    return Dipole(tuple(float(v) for v in sol.x[:3]), tuple(float(v) for v in sol.x[3:]))


def fit_shocks(trial: BroadTrial) -> ShockConfig:
    """Taps in the movement phase: impulses of the high-passed specific force above
    ``SHOCK_THRESHOLD``.

    Args:
        trial: the BROAD trial.

    Returns:
        The :class:`ShockConfig`: rate per second of movement, log-normal peaks (m/s^2), the
        mean axis (sensor frame), ring frequency (Hz, zero crossings in the decay) and decay
        time (s, e-folding of the envelope); only the rate when under 3 taps are found.
    """
    sos = butter(2, SHOCK_HP_HZ / (0.5 * trial.fs), output="sos")
    hp = trial.acc - sosfiltfilt(sos, trial.acc, axis=0)
    norm = np.linalg.norm(hp, axis=-1)
    peaks = np.flatnonzero((norm[1:-1] > SHOCK_THRESHOLD) & (norm[1:-1] >= norm[:-2]) & (norm[1:-1] >= norm[2:])) + 1
    events: list[int] = []
    for p in peaks:
        if trial.movement[p] and (not events or p - events[-1] > SHOCK_GAP_S * trial.fs):
            events.append(p)
        elif events and p - events[-1] <= SHOCK_GAP_S * trial.fs and norm[p] > norm[events[-1]]:
            events[-1] = p
    moving_s = trial.movement.sum() / trial.fs
    if len(events) < 3:
        return ShockConfig(rate_per_s=len(events) / moving_s)
    ev = np.asarray(events)
    span = int(SHOCK_GAP_S * trial.fs)
    axis = np.abs(hp[ev] / norm[ev, None]).mean(axis=0)
    decay, ring = _ring_down(hp, ev, span, axis / np.linalg.norm(axis), trial.fs)
    # the configured peak is the envelope's; the sampled oscillation reaches about its first maximum
    u = np.linspace(0.0, 0.5 / ring, 200)
    first_max = np.max(np.exp(-u / decay) * np.sin(2.0 * np.pi * ring * u))
    return ShockConfig(rate_per_s=len(events) / moving_s, peak_mps2=float(np.median(norm[ev]) / first_max),
                       peak_log_sd=float(np.std(np.log(norm[ev]))), axis=tuple(float(v) for v in axis / np.linalg.norm(axis)),
                       ring_hz=ring, decay_s=decay)


def _ring_down(hp: np.ndarray, events: np.ndarray, span: int, axis: np.ndarray, fs: float) -> tuple[float, float]:
    """Decay time (s) and ring frequency (Hz) of the impulses along ``axis``: the mean
    absolute ring-down after the peaks fitted by an exponential, and its zero crossings."""
    along = np.stack([hp[e : e + span] @ axis for e in events if e + span <= hp.shape[0]])
    envelope = np.abs(along).mean(axis=0)
    t = np.arange(span) / fs
    keep = envelope > 0.05 * envelope[0]
    slope = np.polyfit(t[keep], np.log(envelope[keep]), 1)[0]
    crossings = np.mean([np.sum(np.diff(np.sign(a[: max(3, int(3 * fs * -1 / slope))])) != 0) for a in along])
    window = max(3, int(3 * fs * -1 / slope)) / fs
    return float(-1.0 / slope), float(max(crossings, 1.0) / (2.0 * window))


def fitted_preset(trial: BroadTrial, name: str | None = None) -> ImuConfig:
    """The preset of this trial's sensor and room (module docstring), at the trial's rate.

    Args:
        trial: the BROAD trial.
        name: the preset's name; None: ``broad_<trial name>``.

    Returns:
        The :class:`ImuConfig` (magnetometer in a.u. of the rest field's norm; internal rate 2 fs).
    """
    rest = _finite_rest(trial)
    earth = rest_field(trial)
    splines = SiteSplines(sensor_trajectory(trial))
    acc_delay, gyro_delay, mag_delay = fit_delays(trial, splines, earth)
    mag_rate = held_rate(trial.mag, trial.fs)
    fits = {key: fit_noise(getattr(trial, key)[rest], trial.fs) for key in ("acc", "gyro", "mag")}
    (acc_axes, acc_bias), (gyro_axes, _) = fit_inertial_axes(trial, splines, earth, acc_delay, gyro_delay)
    gyro_bias = trial.gyro[rest].mean(axis=0)
    motion_bias = fit_motion_bias(trial, splines, earth, gyro_delay, gyro_axes, gyro_bias)
    b = earth.magnitude_uT
    mag_q = splines.orientations(np.arange(trial.num_samples) / trial.fs - mag_delay)[:, 0]  # the poses it read
    # a held sample's delay is, on average, half a sample of the magnetometer's own rate
    mag_delay = max(mag_delay - (0.5 / mag_rate if mag_rate else 0.0), 0.0)
    carried = fit_carried_magnet(trial, mag_q, earth, mag_delay)
    iron, offset = fit_iron(trial, mag_q, earth, exclude=carried)
    corrected = replace(trial, mag=np.linalg.solve(iron, (trial.mag - offset).T).T)
    gradient = fit_gradient(corrected, mag_q, earth, exclude=carried)
    dipole = fit_dipole(corrected, mag_q, earth, exclude=carried, gradient=gradient)
    return ImuConfig(
        name=name or f"broad_{trial.name}",
        sampling=SamplingConfig(internal_rate_hz=2.0 * trial.fs, output_fps=trial.fs),
        earth_field=earth,
        accelerometer=_inertial(fits["acc"], acc_bias, acc_delay, ACC_RANGE, acc_axes),
        gyroscope=_inertial(fits["gyro"], gyro_bias, gyro_delay, GYRO_RANGE, gyro_axes, motion_bias),
        magnetometer=MagnetometerConfig(noise_density=fits["mag"].noise_density / b, delay_s=mag_delay, rate_hz=mag_rate,
                                        matrix=tuple(float(v) for v in iron.ravel()), offset=tuple(float(v) for v in offset / b)),
        field_gradient=gradient,
        dipoles=(dipole,) if dipole is not None else (),
        carried_magnets=(carried,) if carried is not None else (),
        shocks=fit_shocks(trial),
    )


def _inertial(fit: NoiseFit, bias: np.ndarray, delay_s: float, saturation: float, axes: np.ndarray,
              motion_bias: np.ndarray = np.zeros(3)) -> InertialSensorConfig:
    return InertialSensorConfig(noise_density=fit.noise_density, bias_instability=fit.bias_instability, saturation=saturation,
                                bias=tuple(float(v) for v in bias), delay_s=delay_s, matrix=tuple(float(v) for v in axes.ravel()),
                                motion_bias=tuple(float(v) for v in motion_bias))


def with_filter(cfg: ImuConfig, filter_cfg: ImuConfig) -> ImuConfig:
    """``cfg`` with the orientation filter settings of ``filter_cfg``."""
    return replace(cfg, orientation=filter_cfg.orientation)
