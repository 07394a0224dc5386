"""Lost samples (radio dropouts of wireless IMUs) as a validity mask.

Bursts start as a Poisson process per sensor and last an exponential time; a sensor may be
lost for the whole take. Lost samples become NaN in every output (see :func:`apply_mask`).
"""

from __future__ import annotations

import numpy as np

from synthcap.imu.config import DropoutConfig


def validity_mask(n_frames: int, n_sensors: int, fps: float, cfg: DropoutConfig, rng: np.random.Generator) -> np.ndarray:
    """Which samples arrived: Poisson bursts of exponential length per sensor, and whole sensors lost.

    Args:
        n_frames: ``K``, the number of output samples.
        n_sensors: ``S``.
        fps: output rate, Hz.
        cfg: burst rate (per minute), mean burst length (s) and the whole-take loss probability.
        rng: the draws (sensor by sensor, then the losses).

    Returns:
        ``(K, S)`` bool, True where the sample arrived.
    """
    valid = np.ones((n_frames, n_sensors), dtype=bool)
    duration = n_frames / fps
    for s in range(n_sensors):
        n_bursts = rng.poisson(cfg.burst_rate_per_min * duration / 60.0)
        starts = rng.uniform(0.0, duration, n_bursts)
        lengths = rng.exponential(cfg.burst_mean_s, n_bursts)
        for t0, length in zip(starts, lengths):
            valid[int(t0 * fps) : int(np.ceil((t0 + length) * fps)) + 1, s] = False
    lost = rng.random(n_sensors) < cfg.sensor_loss_probability
    valid[:, lost] = False
    return valid


def apply_mask(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """A float64 copy of ``values`` ``(K, S, ...)`` with NaN where ``valid`` ``(K, S)`` is False."""
    out = np.array(values, dtype=np.float64)
    out[~valid] = np.nan
    return out
