"""From the internal sample rate to the output rate, as an IMU's internal processing does.

Accelerometer, gyroscope and magnetometer outputs are the mean of the internal samples in a
window of one output period centred on the output time (the boxcar anti-aliasing filter of
strapdown integration: a real IMU outputs the velocity / angle increment over the period
divided by its length). Orientation filters get the rotation increment between output
samples as the strapdown integration (SDI) of a real IMU gives it: its internal rate is
1 kHz or more with coning compensation, so the increment of the *true* motion is taken
exactly (from the interpolated orientations) and the gyro's errors (measured minus true
rate at the internal samples: noise, bias, scale, misalignment) are integrated on top.

Internal sample j (0..n-1) of output sample k is at ``t_k - P/2 + (j + 0.5) P / n`` with P
the output period, so ``n`` (the oversampling) must be even for the increment from t_(k-1)
to t_k to be made of whole internal samples.
"""

from __future__ import annotations

import numpy as np

from synthcap import rotations


def internal_times(output_times: np.ndarray, oversampling: int, output_fps: float) -> np.ndarray:
    """``(K * n,)`` internal sample times, seconds, for ``output_times`` ``(K,)`` seconds at
    ``output_fps`` Hz with ``oversampling`` n internal samples per output period, centred on each.
    """
    period = 1.0 / output_fps
    sub = (np.arange(oversampling) + 0.5) * period / oversampling - 0.5 * period
    return (output_times[:, None] + sub[None, :]).reshape(-1)


def average_windows(samples: np.ndarray, oversampling: int) -> np.ndarray:
    """Mean over each output window of ``oversampling`` n internal samples: ``samples``
    ``(K * n, ...)`` -> ``(K, ...)``.
    """
    return samples.reshape((-1, oversampling) + samples.shape[1:]).mean(axis=1)


def rotation_increments(
    true_orientations: np.ndarray, rate_errors: np.ndarray, oversampling: int, internal_rate_hz: float
) -> np.ndarray:
    """Sensor-frame rotation from output sample k-1 to k, ``(K, S, 4)`` wxyz (k = 0: identity).

    Args:
        true_orientations: ``(K, S, 4)`` exact sensor -> world at the output times.
        rate_errors: ``(K * n, S, 3)`` gyro error (measured - true, rad/s) at the internal
            samples; increment k integrates samples k n - n/2 ... k n + n/2 - 1.
        oversampling: n, internal samples per output sample (even).
        internal_rate_hz: the internal sample rate, Hz.

    Returns:
        ``(K, S, 4)`` wxyz: the true increment followed by the integrated gyro error.

    Raises:
        ValueError: ``oversampling`` is odd.
    """
    n = oversampling
    if n % 2:
        raise ValueError(f"oversampling must be even for strapdown increments, got {n}")
    k = true_orientations.shape[0]
    true_inc = rotations.multiply(rotations.conjugate(true_orientations[:-1]), true_orientations[1:])
    err = rate_errors[n // 2 : n // 2 + (k - 1) * n].reshape((k - 1, n) + rate_errors.shape[1:]).sum(axis=1)
    inc = rotations.multiply(true_inc, rotations.from_axis_angle(err / internal_rate_hz))
    ident = np.zeros((1,) + inc.shape[1:])
    ident[..., 0] = 1.0
    return np.concatenate([ident, inc], axis=0)
