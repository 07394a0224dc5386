"""Sensor error models: accelerometer and gyroscope (:class:`InertialSensorConfig`) and
magnetometer (:class:`MagnetometerConfig`).

An inertial reading at the internal rate fs is

    y = M x + b_0 + u(t) b_m + b_f(t) + b_w(t) + n,     then clipped at +/- saturation,

with M = K (I + scale-factor diagonal + cross-axis misalignment (drawn per sensor)), K the
configured known ``matrix`` (identity by default), b_0 the turn-on bias (a random draw plus
the configured known ``bias``), b_m the bias change while the sensor moves (known
``motion_bias`` plus a draw of sd ``motion_bias_sd``) and u(t) in [0, 1] how much it moves
(:func:`motion_activity`), b_f a flicker-like bias (the sum of Gauss-Markov processes with correlation
times spread over three decades around ``bias_correlation_time_s``, scaled so that the Allan
deviation floor is 0.664 B, the IEEE definition of bias instability B), b_w a random walk of
strength K (rate random walk), and n white noise of density N (std N sqrt(fs) per sample).
Quantisation is applied to the output-rate readings (:func:`quantise`).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

from synthcap.imu.config import InertialSensorConfig, MagnetometerConfig

FLICKER_SPREAD = np.logspace(-1.5, 1.5, 7)  # correlation times, multiples of the centre one
ALLAN_FLOOR = 0.664  # Allan deviation floor of flicker noise per unit of bias instability
# A sensor moves while its angular rate or its specific force's departure from g exceeds these
# (rad/s, m/s^2; above a hand-held or body-worn sensor's tremor at rest, below any deliberate
# motion); the activity follows with this time constant (s).
MOTION_RATE = 0.1
MOTION_FORCE = 0.3
MOTION_TAU_S = 1.0
G = 9.81


def gauss_markov_adev(tau: np.ndarray, sigma: float, corr_time: float) -> np.ndarray:
    """Analytic Allan deviation of a first-order Gauss-Markov process.

    Args:
        tau: averaging times, seconds (any shape).
        sigma: the process's std, in its units.
        corr_time: its correlation time, seconds.

    Returns:
        The Allan deviation at each ``tau``, ``sigma``'s units, float64.
    """
    x = np.asarray(tau, dtype=np.float64) / corr_time
    avar = 2.0 * sigma**2 / x * (1.0 - (3.0 - 4.0 * np.exp(-x) + np.exp(-2.0 * x)) / (2.0 * x))
    return np.sqrt(np.maximum(avar, 0.0))


def flicker_component_sigma(bias_instability: float, corr_time: float) -> float:
    """The std of each Gauss-Markov component so that the summed Allan deviation's plateau is
    0.664 B: the summed curve is flat within about 10% for tau from 0.1 to 30 correlation
    times; it is scaled so that its top equals the floor of a flicker process of instability B.

    Args:
        bias_instability: B, in the signal's units (rad/s or m/s^2).
        corr_time: the centre correlation time, seconds (the components' spread over
            :data:`FLICKER_SPREAD` times it).

    Returns:
        The per-component std, B's units.
    """
    times = corr_time * FLICKER_SPREAD
    band = np.logspace(np.log10(times[0]), np.log10(times[-1]), 50)
    unit = np.sqrt(sum(gauss_markov_adev(band, 1.0, t) ** 2 for t in times))
    return float(ALLAN_FLOOR * bias_instability / unit.max())


def gauss_markov(n: int, shape: tuple[int, ...], sigma: float, corr_time: float, fs: float, rng: np.random.Generator) -> np.ndarray:
    """Stationary first-order Gauss-Markov samples (the first one drawn from the stationary law).

    Args:
        n: the number of samples (time axis).
        shape: the shape of each sample.
        sigma: the std, in the process's units.
        corr_time: the correlation time, seconds.
        fs: the sample rate, Hz.
        rng: the draws.

    Returns:
        ``(n, *shape)`` float64.
    """
    phi = np.exp(-1.0 / (fs * corr_time))
    drive = rng.standard_normal((n,) + shape) * sigma * np.sqrt(1.0 - phi**2)
    start = rng.standard_normal(shape) * sigma
    out, _ = lfilter([1.0], [1.0, -phi], drive, axis=0, zi=(phi * start)[None])
    return out


def bias_processes(n: int, shape: tuple[int, ...], cfg: InertialSensorConfig, fs: float, rng: np.random.Generator) -> np.ndarray:
    """The time-varying bias: flicker-like bias instability (the :data:`FLICKER_SPREAD`
    Gauss-Markov sum) plus rate random walk.

    Args:
        n: the number of samples at ``fs``.
        shape: per-sample shape, e.g. ``(S, 3)``.
        cfg: ``bias_instability`` (units), ``bias_correlation_time_s`` (s),
            ``rate_random_walk`` (units/s/sqrt(Hz)).
        fs: the internal sample rate, Hz.
        rng: the draws.

    Returns:
        ``(n, *shape)`` in the sensor's units (rad/s or m/s^2), sensor frame.
    """
    bias = np.zeros((n,) + shape)
    if cfg.bias_instability > 0:
        sigma = flicker_component_sigma(cfg.bias_instability, cfg.bias_correlation_time_s)
        for tc in cfg.bias_correlation_time_s * FLICKER_SPREAD:
            bias += gauss_markov(n, shape, sigma, tc, fs, rng)
    if cfg.rate_random_walk > 0:
        bias += np.cumsum(rng.standard_normal((n,) + shape) * cfg.rate_random_walk / np.sqrt(fs), axis=0)
    return bias


def error_matrices(n_sensors: int, scale_factor: float, misalignment_rad: float, rng: np.random.Generator) -> np.ndarray:
    """Per-sensor error matrices: I + scale-factor diagonal + off-diagonal cross-axis terms.

    Args:
        n_sensors: ``S``.
        scale_factor: the scale-factor error's sd (a fraction, 0.01 = 1 %).
        misalignment_rad: the cross-axis terms' sd, radians.
        rng: the draws.

    Returns:
        ``(S, 3, 3)`` float64, applied to sensor-frame column vectors.
    """
    m = np.eye(3) + np.eye(3) * rng.normal(0.0, scale_factor, (n_sensors, 3, 1))
    off = rng.normal(0.0, misalignment_rad, (n_sensors, 3, 3)) * (1.0 - np.eye(3))
    return m + off


def motion_activity(rate: np.ndarray, force: np.ndarray, fs: float) -> np.ndarray:
    """How much each sensor moves: 1 while the rate exceeds ``MOTION_RATE`` or the specific
    force departs from g by more than ``MOTION_FORCE``, 0 otherwise, first-order low-passed
    with time constant ``MOTION_TAU_S`` (starting from the first sample's value).

    Args:
        rate: ``(N, S, 3)`` true angular rate, rad/s, sensor frame.
        force: ``(N, S, 3)`` true specific force, m/s^2, sensor frame.
        fs: the sample rate, Hz.

    Returns:
        ``(N, S)`` float64 in [0, 1].
    """
    moving = (np.linalg.norm(rate, axis=-1) > MOTION_RATE) | (np.abs(np.linalg.norm(force, axis=-1) - G) > MOTION_FORCE)
    a = min(1.0 / (fs * MOTION_TAU_S), 1.0)
    x = moving.astype(np.float64)
    out, _ = lfilter([a], [1.0, a - 1.0], x, axis=0, zi=((1.0 - a) * x[:1]))
    return out


def corrupt_inertial(true: np.ndarray, cfg: InertialSensorConfig, fs: float, rng: np.random.Generator,
                     activity: np.ndarray | None = None) -> np.ndarray:
    """Apply every error term of the module docstring except quantisation.

    Args:
        true: ``(N, S, 3)`` true readings (rad/s or m/s^2), sensor frame.
        cfg: the sensor's error model.
        fs: the sample rate of ``true``, Hz (the white noise's std is N sqrt(fs)).
        rng: the draws.
        activity: ``(N, S)`` (:func:`motion_activity`) scales the motion bias; None: no motion bias.

    Returns:
        ``(N, S, 3)`` float64, clipped at +/- ``cfg.saturation``.
    """
    n, s = true.shape[:2]
    m = error_matrices(s, cfg.scale_factor, np.radians(cfg.misalignment_deg), rng)
    if cfg.matrix:
        m = np.asarray(cfg.matrix, np.float64).reshape(3, 3) @ m
    out = np.einsum("sij,nsj->nsi", m, true)
    out += rng.normal(0.0, cfg.turn_on_bias, (s, 3)) + np.asarray(cfg.bias)
    out += bias_processes(n, (s, 3), cfg, fs, rng)
    out += rng.standard_normal(true.shape) * (cfg.noise_density * np.sqrt(fs))
    if activity is not None:
        shift = np.asarray(cfg.motion_bias, np.float64) + (rng.normal(0.0, cfg.motion_bias_sd, (s, 3)) if cfg.motion_bias_sd > 0 else 0.0)
        out += activity[..., None] * shift
    return np.clip(out, -cfg.saturation, cfg.saturation)


def corrupt_magnetic(true: np.ndarray, cfg: MagnetometerConfig, fs: float, rng: np.random.Generator) -> np.ndarray:
    """Soft iron, hard iron (known and random parts), white noise and saturation.

    Args:
        true: ``(N, S, 3)`` true field, a.u., sensor frame.
        cfg: the magnetometer's error model (a.u.).
        fs: the sample rate, Hz.
        rng: the draws.

    Returns:
        ``(N, S, 3)`` float64, a.u., clipped at +/- ``cfg.saturation``.
    """
    s = true.shape[1]
    known = np.asarray(cfg.matrix).reshape(3, 3) if cfg.matrix else np.eye(3)
    soft = known @ (np.eye(3) + rng.normal(0.0, cfg.soft_iron, (s, 3, 3)))
    out = np.einsum("sij,nsj->nsi", soft, true) + rng.normal(0.0, cfg.hard_iron, (s, 3)) + np.asarray(cfg.offset)
    out += rng.standard_normal(true.shape) * (cfg.noise_density * np.sqrt(fs))
    return np.clip(out, -cfg.saturation, cfg.saturation)


def quantise(x: np.ndarray, step: float) -> np.ndarray:
    """``x`` rounded to multiples of ``step`` (in ``x``'s units; ``step`` <= 0: ``x`` unchanged)."""
    return x if step <= 0 else np.round(x / step) * step
