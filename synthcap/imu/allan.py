"""Allan deviation and reading noise parameters off it (IEEE Std 952 conventions).

- angle / velocity random walk N: the -1/2 slope line's value at tau = 1 s;
- bias instability B: the curve's minimum divided by 0.664;
- rate random walk K: the +1/2 slope line's value at tau = 3 s.
"""

from __future__ import annotations

import numpy as np

from synthcap.imu.noise import ALLAN_FLOOR


def allan_deviation(samples: np.ndarray, fs: float, taus: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Overlapping Allan deviation of a rate signal (gyro rad/s, accelerometer m/s^2, ...).

    Args:
        samples: ``(N, ...)`` samples, time on axis 0, in the signal's units.
        fs: sample rate, Hz.
        taus: wanted averaging times, s (rounded to whole samples, deduplicated, kept below
            N / (2 fs)); None: up to 60 log-spaced from 1/fs to N/(10 fs).

    Returns:
        ``(taus, adev)``: ``(M,)`` averaging times, s, and ``(M, ...)`` Allan deviations in the
        signal's units.
    """
    y = np.asarray(samples, dtype=np.float64)
    n = y.shape[0]
    if taus is None:
        m = np.unique(np.logspace(0, np.log10(max(n // 10, 2)), 60).astype(np.int64))
    else:
        m = np.unique(np.maximum(np.round(np.asarray(taus) * fs).astype(np.int64), 1))
    m = m[2 * m < n]
    theta = np.concatenate([np.zeros((1,) + y.shape[1:]), np.cumsum(y, axis=0)]) / fs
    out = np.empty((m.shape[0],) + y.shape[1:])
    for i, mi in enumerate(m):
        tau = mi / fs
        d = theta[2 * mi :] - 2.0 * theta[mi:-mi] + theta[: -2 * mi]
        out[i] = np.sqrt(np.mean(d**2, axis=0) / (2.0 * tau**2))
    return m / fs, out


def _line_at(taus: np.ndarray, adev: np.ndarray, slope: float, tau_at: float, window: slice | np.ndarray) -> float:
    """Fit ``adev = c tau^slope`` on the chosen points and return its value at ``tau_at``."""
    logc = np.mean(np.log(adev[window]) - slope * np.log(taus[window]))
    return float(np.exp(logc) * tau_at**slope)


def read_random_walk(taus: np.ndarray, adev: np.ndarray, max_tau: float) -> float:
    """Noise density N (units/sqrt(Hz)) from the -1/2 slope region.

    Args:
        taus: ``(M,)`` averaging times, s (from :func:`allan_deviation`).
        adev: ``(M,)`` Allan deviation of one axis.
        max_tau: the last tau (s) of the white-noise region fitted.

    Returns:
        The -1/2 slope line's value at tau = 1 s.
    """
    return _line_at(taus, adev, -0.5, 1.0, taus <= max_tau)


def read_bias_instability(taus: np.ndarray, adev: np.ndarray) -> float:
    """Bias instability B (units) = the minimum of the Allan deviation ``adev`` ``(M,)`` / 0.664
    (``taus`` is not used; kept for the common signature).
    """
    return float(np.min(adev) / ALLAN_FLOOR)


def read_rate_random_walk(taus: np.ndarray, adev: np.ndarray, min_tau: float) -> float:
    """Rate random walk K (units/s/sqrt(Hz)) from the +1/2 slope region.

    Args:
        taus: ``(M,)`` averaging times, s (from :func:`allan_deviation`).
        adev: ``(M,)`` Allan deviation of one axis.
        min_tau: the first tau (s) of the random-walk region fitted.

    Returns:
        The +1/2 slope line's value at tau = 3 s.
    """
    return _line_at(taus, adev, 0.5, 3.0, taus >= min_tau)
