"""Taps and knocks on a sensor's housing (:class:`ShockConfig`).

A tap is a short mechanical impulse: the housing is accelerated for a few milliseconds and
the board rings at its resonance, so the accelerometer reads a decaying oscillation, tens
of g at its peak (it can saturate), while the sensor's orientation hardly changes (the
optical truth and the gyro see at most a small push). Orientation filters meet it as a
burst of specific force that is not gravity. Measured on the real BROAD tapping trial
(``synthcap.imu.sensor_fit.fit_shocks``): 0.2-0.3 taps/s, peaks 20-120 m/s^2 along the
housing's normal, ringing near 90 Hz for about 10 ms.
"""

from __future__ import annotations

import numpy as np

from synthcap.imu.config import ShockConfig

DECAYS_KEPT = 8.0  # an impulse is cut off after this many decay times


def shock_acceleration(times: np.ndarray, n_sensors: int, cfg: ShockConfig, rng: np.random.Generator) -> np.ndarray:
    """The specific force of taps on the housing: per sensor Poisson taps, each a decaying
    sinusoid along ``cfg.axis`` with a log-normal peak of random sign.

    Args:
        times: ``(N,)`` uniform sample times, seconds.
        n_sensors: ``S``.
        cfg: rate per second, peak (m/s^2) and its log sd, axis (sensor frame), ring (Hz), decay (s).
        rng: the draws.

    Returns:
        ``(N, S, 3)`` m/s^2, sensor frame (zeros at rate 0 or under 2 samples).
    """
    out = np.zeros((times.shape[0], n_sensors, 3))
    if cfg.rate_per_s <= 0 or times.shape[0] < 2:
        return out
    axis = np.asarray(cfg.axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    dt = float(times[1] - times[0])
    span = int(np.ceil(DECAYS_KEPT * cfg.decay_s / dt)) + 1
    duration = float(times[-1] - times[0])
    for s in range(n_sensors):
        starts = times[0] + rng.uniform(0.0, duration, rng.poisson(cfg.rate_per_s * duration))
        peaks = cfg.peak_mps2 * np.exp(rng.normal(0.0, cfg.peak_log_sd, starts.shape)) * rng.choice([-1.0, 1.0], starts.shape)
        for t0, peak in zip(starts, peaks):
            i0 = int(np.ceil((t0 - times[0]) / dt))
            u = times[i0 : i0 + span] - t0
            out[i0 : i0 + span, s] += (peak * np.exp(-u / cfg.decay_s) * np.sin(2.0 * np.pi * cfg.ring_hz * u))[:, None] * axis
    return out
