"""C2-smooth time profiles: quintic smoothstep, a C2 bump and keyframe interpolation.

All functions are vectorised; the quintic ``6x^5 - 15x^4 + 10x^3`` has zero first and
second derivatives at both ends, so profiles joined end to end are C2.
"""

from __future__ import annotations

import numpy as np


def smoothstep(x: np.ndarray) -> np.ndarray:
    """Elementwise: 0 for ``x`` <= 0, 1 for ``x`` >= 1, the C2 quintic in between (float64, shape of ``x``)."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def bump(x: np.ndarray) -> np.ndarray:
    """Elementwise ``64 x^3 (1-x)^3`` of ``x`` on [0, 1] (peak 1 at x = 0.5), 0 outside; C2 at the ends."""
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
    return 64.0 * (x * (1.0 - x)) ** 3


def eased_travel(x: np.ndarray, rise: float) -> np.ndarray:
    """0 for x <= 0, 1 for x >= 1: a travel whose speed rises by :func:`smoothstep` over the first
    ``rise`` (0 < rise <= 0.5) of the interval, holds, and falls over the last ``rise``. Its peak
    speed is ``1 / (1 - rise)`` times the mean (the quintic :func:`smoothstep`'s is 1.875); C2
    at the ends (speed and acceleration vanish there).

    Args:
        x: the fraction of the interval, any shape.
        rise: the fraction of the interval over which the speed rises (and falls).

    Returns:
        The travelled fraction in [0, 1], float64, the shape of ``x``.

    Raises:
        ValueError: ``rise`` outside (0, 0.5].
    """
    if not 0.0 < rise <= 0.5:
        raise ValueError(f"eased_travel: rise must be in (0, 0.5], got {rise!r}")
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)

    def eased(y):  # the integral of smoothstep over [0, y], y in [0, 1]
        return y**4 * (y * (y - 3.0) + 2.5)

    head = rise * eased(np.minimum(x, rise) / rise)
    middle = np.clip(x, rise, 1.0 - rise) - rise
    tail = rise * (0.5 - eased(np.clip((1.0 - x) / rise, 0.0, 1.0))) * (x > 1.0 - rise)
    return (head + middle + tail) / (1.0 - rise)


def ramp(t: np.ndarray, duration: float, rise: float) -> np.ndarray:
    """Elementwise at times ``t``: 1 on [``rise``, ``duration`` - ``rise``], rising/falling by
    :func:`smoothstep` over ``rise`` at each end, 0 outside [0, ``duration``] (all in the same time unit)."""
    t = np.asarray(t, dtype=np.float64)
    return smoothstep(t / rise) * smoothstep((duration - t) / rise)


def keyframes(key_times: np.ndarray, key_values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Piecewise-smoothstep interpolation of ``key_values (K, ...)`` at ``key_times (K,)``.

    Velocity and acceleration vanish at every key, so the result is C2; values hold
    before the first and after the last key.

    Args:
        key_times: ``(K,)`` increasing key times, K >= 2.
        key_values: ``(K, ...)`` the values at the keys.
        t: ``(N,)`` query times (same unit as ``key_times``).

    Returns:
        ``(N, ...)`` interpolated values, float64.
    """
    key_times = np.asarray(key_times, dtype=np.float64)
    key_values = np.asarray(key_values, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    i = np.clip(np.searchsorted(key_times, t, side="right") - 1, 0, len(key_times) - 2)
    span = key_times[i + 1] - key_times[i]
    w = smoothstep((t - key_times[i]) / span)
    w = w.reshape(w.shape + (1,) * (key_values.ndim - 1))
    return key_values[i] * (1.0 - w) + key_values[i + 1] * w


def random_smooth_signal(
    rng: np.random.Generator, t: np.ndarray, shape: tuple[int, ...], f_lo: float, f_hi: float, terms: int = 4
) -> np.ndarray:
    """Sums of ``terms`` random sinusoids (frequencies in [f_lo, f_hi] Hz), scaled into [-1, 1].

    Dividing by the sum of amplitudes bounds the signal by 1 without clipping, so it stays
    C-infinity.

    Args:
        rng: the generator of the frequencies, phases (rad) and amplitudes, drawn in that order.
        t: ``(N,)`` times (s).
        shape: the shape of independent signals per time.
        f_lo, f_hi: the frequency range (Hz).
        terms: sinusoids per signal.

    Returns:
        ``(N,) + shape`` values in [-1, 1].
    """
    size = shape + (terms,)
    freq = rng.uniform(f_lo, f_hi, size)
    phase = rng.uniform(0.0, 2.0 * np.pi, size)
    amp = rng.uniform(0.3, 1.0, size)
    wave = np.sin(2.0 * np.pi * freq * np.asarray(t)[(...,) + (None,) * len(size)] + phase)
    return np.sum(amp * wave, axis=-1) / np.sum(amp, axis=-1)


def saturate(x: np.ndarray, lo: float, hi: float, margin: float) -> np.ndarray:
    """``x`` unchanged inside ``[lo + margin, hi - margin]``, tanh-compressed into ``(lo, hi)`` beyond.

    C2 where the compression starts (tanh has zero curvature at 0); ``lo`` may be ``-inf``.

    Args:
        x: values, any shape.
        lo, hi: the open bounds of the output.
        margin: width of the compressed band inside each bound (same unit as ``x``).

    Returns:
        Float64 values of the shape of ``x``.
    """
    x = np.asarray(x, dtype=np.float64)
    top, bottom = hi - margin, lo + margin
    out = np.where(x > top, top + margin * np.tanh((x - top) / margin), x)
    return np.where(x < bottom, bottom - margin * np.tanh((bottom - x) / margin), out)
