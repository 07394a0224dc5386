"""The magnetic field in the capture volume: the Earth field plus ferromagnetic dipoles.

All fields are in the world frame (Z up) and in a.u., the Earth field's magnitude being 1.0.
A dipole of moment m (A m^2) at position c gives, at a point p with r = p - c,
B = mu0 / (4 pi) * (3 r_hat (m . r_hat) - m) / |r|^3, so heading errors grow near an object
(as 1/|r|^3) and vanish away from it, as on real capture stages.
"""

from __future__ import annotations

import numpy as np

from synthcap.imu.bspline import smoothstep
from synthcap.imu.config import CarriedMagnet, Dipole, EarthFieldConfig, FieldGradientConfig

MU0_OVER_4PI_UT = 0.1  # mu0 / (4 pi) = 1e-7 T m / A = 0.1 uT m / A
MIN_DISTANCE_M = 0.05  # a sensor never sits inside the object: clamp r to avoid the singularity


def magnetic_north(config: EarthFieldConfig) -> np.ndarray:
    """``(3,)`` unit horizontal vector of magnetic north in the world frame, at ``config``'s
    ``north_heading_deg`` about Z from +X.
    """
    psi = np.radians(config.north_heading_deg)
    return np.array([np.cos(psi), np.sin(psi), 0.0])


def earth_field(config: EarthFieldConfig) -> np.ndarray:
    """``(3,)`` Earth field vector of ``config`` in the world frame, a.u. (unit magnitude,
    dipping below the horizon by its ``inclination_deg``).
    """
    inc = np.radians(config.inclination_deg)
    return np.cos(inc) * magnetic_north(config) - np.sin(inc) * np.array([0.0, 0.0, 1.0])


def dipole_field(points: np.ndarray, dipoles: tuple[Dipole, ...], earth: EarthFieldConfig) -> np.ndarray:
    """The field of ferromagnetic dipoles (module docstring), distances clamped at
    :data:`MIN_DISTANCE_M`.

    Args:
        points: ``(..., 3)`` world positions, metres.
        dipoles: the objects (position m, moment A m^2, world frame).
        earth: the Earth field (its ``magnitude_uT`` sets the a.u.).

    Returns:
        ``(..., 3)`` world frame, a.u.
    """
    out = np.zeros(np.shape(points))
    for d in dipoles:
        r = np.asarray(points) - np.asarray(d.position_m)
        dist = np.maximum(np.linalg.norm(r, axis=-1, keepdims=True), MIN_DISTANCE_M)
        r_hat = r / dist
        m = np.asarray(d.moment_Am2)
        b_ut = MU0_OVER_4PI_UT * (3.0 * r_hat * np.sum(r_hat * m, axis=-1, keepdims=True) - m) / dist**3
        out += b_ut / earth.magnitude_uT
    return out


def gradient_field(points: np.ndarray, gradient: FieldGradientConfig, earth: EarthFieldConfig) -> np.ndarray:
    """The departure of a non-uniform room field from the Earth field.

    Args:
        points: ``(..., 3)`` world positions, metres.
        gradient: ``d B_i / d x_j`` in uT/m (world frame) about ``origin_m``.
        earth: the Earth field (its ``magnitude_uT`` sets the a.u.).

    Returns:
        ``(..., 3)`` world frame, a.u.
    """
    g = np.asarray(gradient.gradient_uT_per_m).reshape(3, 3) / earth.magnitude_uT
    return (np.asarray(points) - np.asarray(gradient.origin_m)) @ g.T


def field_at(points: np.ndarray, dipoles: tuple[Dipole, ...], earth: EarthFieldConfig,
             gradient: FieldGradientConfig | None = None) -> np.ndarray:
    """The total field (Earth, room gradient, dipoles).

    Args:
        points: ``(..., 3)`` world positions, metres.
        dipoles: ferromagnetic objects.
        earth: the Earth field.
        gradient: a non-uniform room field; None: uniform.

    Returns:
        ``(..., 3)`` world frame, a.u.
    """
    out = earth_field(earth) + dipole_field(points, dipoles, earth)
    return out if gradient is None else out + gradient_field(points, gradient, earth)


def carried_field(times: np.ndarray, n_sensors: int, magnets: tuple[CarriedMagnet, ...]) -> np.ndarray:
    """The field of magnets carried with the sensors (a phone, a watch): constant in the sensor
    frame, brought in and taken away with a smoothstep over ``ramp_s``, so the field never
    jumps faster than a hand moves a magnet, or the measured history of a magnet's ``path_s``
    / ``path_au`` keyframes (:class:`CarriedMagnet`).

    Args:
        times: ``(N,)`` sample times, seconds.
        n_sensors: ``S``.
        magnets: the magnets (start / end / ramp s, field a.u. sensor frame, sensor indices;
            none listed: every sensor).

    Returns:
        ``(N, S, 3)`` a.u., sensor frame.
    """
    out = np.zeros((times.shape[0], n_sensors, 3))
    for m in magnets:
        sensors = list(m.sensors) if m.sensors else list(range(n_sensors))
        out[:, sensors] += _magnet_history(times, m)[:, None]
    return out


def _magnet_history(times: np.ndarray, magnet: CarriedMagnet) -> np.ndarray:
    """``(N, 3)`` a.u., sensor frame: one carried magnet's field at ``times`` (s), from its
    keyframes when it has a path, else its plateau between smoothstep ramps."""
    if magnet.path_s:
        keys = np.asarray(magnet.path_au, np.float64).reshape(-1, 3)
        return np.stack([np.interp(times, magnet.path_s, keys[:, d], left=0.0, right=0.0) for d in range(3)], axis=-1)
    ramp = max(magnet.ramp_s, 1e-9)
    on = smoothstep((times - magnet.start_s) / ramp + 0.5) * smoothstep((magnet.end_s - times) / ramp + 0.5)
    return on[:, None] * np.asarray(magnet.field_au)
