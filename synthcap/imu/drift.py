"""Direct, controllable orientation drift applied to the true orientation (no filter).

q_out = Rz(h(t)) * T(t) * q_true (world frame), with heading error
h(t) = sign * rate * t + random walk (sign random per sensor) and T(t) a tilt rotation
about the world's horizontal axes whose two components are Gauss-Markov processes of std
``tilt_noise_deg`` and correlation time ``tilt_correlation_time_s``.
"""

from __future__ import annotations

import numpy as np

from synthcap import rotations
from synthcap.imu.config import DriftConfig
from synthcap.imu.noise import gauss_markov


def drifted_orientation(true: np.ndarray, fps: float, cfg: DriftConfig, rng: np.random.Generator) -> np.ndarray:
    """Drifted orientations (module docstring): a heading drift and walk about world Z and a
    Gauss-Markov tilt, applied on the world side of the true orientation.

    Args:
        true: ``(K, S, 4)`` wxyz true sensor -> world.
        fps: sample rate, Hz.
        cfg: the drift rates (deg/min, deg/sqrt(min)) and the tilt's sd (deg) and correlation time (s).
        rng: the draws (one sign per sensor, ``K x S`` walk steps, then the tilt).

    Returns:
        ``(K, S, 4)`` wxyz drifted sensor -> world.
    """
    k, s = true.shape[:2]
    t = np.arange(k)[:, None] / fps
    sign = rng.choice([-1.0, 1.0], size=s)
    heading = np.radians(cfg.heading_drift_deg_per_min) / 60.0 * t * sign
    step = np.radians(cfg.heading_walk_deg_per_sqrt_min) / np.sqrt(60.0 * fps)
    heading = heading + np.cumsum(rng.standard_normal((k, s)) * step, axis=0)
    rotvec = np.zeros((k, s, 3))
    rotvec[..., 2] = heading
    if cfg.tilt_noise_deg > 0:
        rotvec[..., :2] = gauss_markov(k, (s, 2), np.radians(cfg.tilt_noise_deg), cfg.tilt_correlation_time_s, fps, rng)
    return rotations.multiply(rotations.from_axis_angle(rotvec), true)
