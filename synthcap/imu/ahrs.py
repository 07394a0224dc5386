"""Orientation filter (AHRS) run on the raw sensors, vectorised over sensors.

A complementary filter with decoupled tilt and heading corrections, written for body-worn
and hand-held MEMS IMUs and checked on real recordings (``scripts/imu_vs_broad.py``):

- the gyro's strapdown rotation increments propagate the orientation, minus the estimated
  gyro bias;
- tilt: the specific force, turned into the world frame by the current estimate, is
  low-pass filtered there (``acc_lowpass_s``). In the world frame the linear acceleration of
  a body that does not fly away integrates to a bounded velocity, so its mean over a window
  T is at most dv / T while gravity stays: the low-passed vector points up even while a limb
  swings, which an instantaneous accelerometer gate cannot promise (it either rejects every
  fast motion or lets each swing tilt the estimate). The tilt of that vector is corrected at
  the rate ``acc_gain`` (1/s), and the low-passed vector is turned with each correction so
  the two stay consistent;
- heading: the horizontal part of the world-frame magnetometer is turned towards magnetic
  north at the rate ``mag_gain``, only while the field's norm and dip are within
  ``mag_gate`` / ``dip_gate_deg`` of the Earth field's (a magnet nearby changes both), so
  heading follows the gyro through a disturbance and drifts with its bias;
- gyro bias: an integral term (``bias_gain``) on both corrections, and at rest (gyro below
  ``rest_gyro``, specific force within ``rest_acc`` of g for ``rest_seconds``) a low-pass of
  the gyro itself (``rest_bias_tau_s``), as a device does when it is put down.

Start: a take that begins at rest starts from the TRIAD orientation of its mean
accelerometer / magnetometer and the mean gyro (bias) over those samples. A take whose first
frame moves starts converged too: the filter first runs over the first ``warmup_s`` seconds
backwards in time (reversed increments, with start-up gains that decay to the normal ones)
and its state at frame 0 starts the forward run, as a device that was switched on before
the take would be.

Chosen over the ``ahrs`` PyPI package (0.4.0, Madgwick MARG, a Python loop per sensor,
10x slower here); compared with ``vqf`` and ``imufusion`` on real data in
``scripts/imu_vs_broad.py`` (README, "IMU realism against real data").

Frames: the filter's *IMU world* is north-west-up (NWU): x = magnetic north (horizontal),
z = up. Output ``q`` (wxyz) rotates sensor-frame vectors into the IMU world. The rotation
from the IMU world to the synthcap world is :func:`imu_world_to_world`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.signal import lfilter

from synthcap import rotations
from synthcap.imu.config import AhrsConfig, EarthFieldConfig

G = 9.81
STARTUP_GAIN = 10.0  # gain multiple at the start of the backward warm-up, decaying to 1
MIN_REST_S = 0.5  # a resting start shorter than this (s) is warmed up instead
REST_SMOOTH_S = 0.2  # the rest test of a take's start looks at moving means this long (s)


def imu_world_to_world(earth: EarthFieldConfig) -> np.ndarray:
    """The rotation R_iw from the NWU IMU world to the synthcap world (about Z by north's heading).

    Args:
        earth: the take's Earth field (``north_heading_deg``: magnetic north's heading in the
            world, degrees about Z from +X).

    Returns:
        ``(4,)`` wxyz quaternion, IMU world -> world.
    """
    return rotations.from_axis_angle(np.array([0.0, 0.0, np.radians(earth.north_heading_deg)]))


def initial_orientation(acc: np.ndarray, mag: np.ndarray) -> np.ndarray:
    """TRIAD orientation from one accelerometer / magnetometer sample per sensor.

    Args:
        acc: ``(S, 3)`` specific force, sensor frame (any scale: only its direction, up, is used).
        mag: ``(S, 3)`` magnetic field, sensor frame (any unit).

    Returns:
        ``(S, 4)`` wxyz sensor -> NWU IMU world.
    """
    up = acc / np.linalg.norm(acc, axis=-1, keepdims=True)
    west = np.cross(up, mag)
    west /= np.linalg.norm(west, axis=-1, keepdims=True)
    north = np.cross(west, up)
    # rows of R (sensor -> world) are the world axes expressed in the sensor frame
    return rotations.from_matrix(np.stack([north, west, up], axis=-2))


@dataclass
class FilterState:
    """The filter's state, component-first for the time loop.

    Attributes:
        q: ``(4, S)`` wxyz sensor -> NWU world.
        bias: ``(3, S)`` gyro bias estimate, rad/s, sensor frame.
        acc_lp: ``(3, S)`` low-passed world-frame specific force, m/s^2.
        rest: ``(S,)`` seconds the sensor has been at rest.
    """

    q: np.ndarray
    bias: np.ndarray
    acc_lp: np.ndarray
    rest: np.ndarray

    @classmethod
    def at_rest(cls, acc: np.ndarray, gyro: np.ndarray, mag: np.ndarray) -> "FilterState":
        """The state from samples of sensors at rest: TRIAD of the means, the mean gyro as bias.

        Args:
            acc: ``(W, S, 3)`` specific force, m/s^2, sensor frame.
            gyro: ``(W, S, 3)`` angular rate, rad/s, sensor frame (bias 0 when ``W`` is 1).
            mag: ``(W, S, 3)`` magnetic field, sensor frame.

        Returns:
            The :class:`FilterState`, the low-passed force at (0, 0, g).
        """
        q0 = initial_orientation(acc.mean(axis=0), mag.mean(axis=0))
        bias = gyro.mean(axis=0) if acc.shape[0] > 1 else np.zeros(acc.shape[1:])
        s = acc.shape[1]
        lp = np.zeros((3, s))
        lp[2] = G
        return cls(q0.T.copy(), bias.T.copy(), lp, np.zeros(s))


@dataclass(frozen=True)
class FieldReference:
    """What the filter expects of the magnetic field: norm (a.u. or uT, as the magnetometer
    reads) and dip below the horizon, degrees."""

    norm: float = 1.0
    dip_deg: float = 66.0


def run_ahrs(
    increments: np.ndarray,
    acc: np.ndarray,
    gyro: np.ndarray,
    mag: np.ndarray,
    fps: float,
    inclination_deg: float,
    cfg: AhrsConfig,
    static_samples: int | None = None,
    field_norm: float = 1.0,
) -> np.ndarray:
    """Filter orientation ``(K, S, 4)`` (sensor -> NWU IMU world) at the output rate.

    Args:
        increments: ``(K, S, 4)`` sensor-frame rotation increments from sample k-1 to k
            (k = 0: identity).
        acc: ``(K, S, 3)`` specific force, m/s^2, sensor frame.
        gyro: ``(K, S, 3)`` angular rate, rad/s, sensor frame (bias at rest, rest detection).
        mag: ``(K, S, 3)`` magnetic field, sensor frame, in units whose Earth field norm is
            ``field_norm`` (a.u.: 1).
        fps: sample rate, Hz.
        inclination_deg: expected dip of the Earth field (for the magnetometer gate).
        cfg: gains and gates.
        static_samples: the take starts with this many samples of the sensors at rest: the
            filter starts from them (see the module docstring); None: as many as the rest
            test of ``cfg`` finds; under ``MIN_REST_S`` of them: it starts converged by a
            backward warm-up over the first ``cfg.warmup_s``.
        field_norm: the Earth field's norm in ``mag``'s units.

    Returns:
        ``(K, S, 4)`` wxyz sensor -> NWU IMU world. The filter runs on the device, before
        radio dropouts (:mod:`dropouts`) remove samples.
    """
    ref = FieldReference(field_norm, inclination_deg)
    if static_samples is None:
        static_samples = resting_prefix(acc, gyro, cfg, fps)
    if static_samples >= max(MIN_REST_S * fps, 2):
        state = FilterState.at_rest(acc[:static_samples], gyro[:static_samples], mag[:static_samples])
    else:
        state = _warmed_up_state(increments, acc, gyro, mag, fps, ref, cfg)
    out, _ = _filter(state, increments, acc, gyro, mag, fps, ref, cfg, np.ones(acc.shape[0]))
    return out


def resting_prefix(acc: np.ndarray, gyro: np.ndarray, cfg: AhrsConfig, fps: float) -> int:
    """The number of leading samples at which every sensor is at rest (``cfg.rest_acc`` /
    ``cfg.rest_gyro`` on ``REST_SMOOTH_S`` moving means, so sample noise and a jittery reference
    do not end the rest; the gyro is taken about its mean over them, its bias not known yet).

    Args:
        acc: ``(K, S, 3)`` specific force, m/s^2, sensor frame.
        gyro: ``(K, S, 3)`` angular rate, rad/s, sensor frame.
        cfg: the rest thresholds.
        fps: sample rate, Hz.

    Returns:
        The count, 0 to ``K``.
    """
    width = max(1, int(round(REST_SMOOTH_S * fps)))
    acc_s = uniform_filter1d(acc, width, axis=0, mode="nearest")
    gyro_s = uniform_filter1d(gyro, width, axis=0, mode="nearest")
    still = np.abs(np.linalg.norm(acc_s, axis=-1) - G) < cfg.rest_acc
    n = int(np.argmin(np.append(still.all(axis=1), False)))
    while n > 1 and np.any(np.linalg.norm(gyro_s[:n] - gyro[:n].mean(axis=0), axis=-1) > cfg.rest_gyro):
        n //= 2
    return n


def _warmed_up_state(increments, acc, gyro, mag, fps: float, ref: FieldReference, cfg: AhrsConfig) -> FilterState:
    """Converged state at sample 0: the filter run backwards over the first ``warmup_s``."""
    w = int(np.clip(round(cfg.warmup_s * fps), 2, acc.shape[0]))
    back_inc = np.concatenate([increments[:1], rotations.conjugate(increments[w - 1 : 0 : -1])])
    back_acc, back_mag = acc[w - 1 :: -1], mag[w - 1 :: -1]
    back_gyro = -gyro[w - 1 :: -1]
    t = np.arange(w) / fps
    boost = 1.0 + (STARTUP_GAIN - 1.0) * np.clip(1.0 - 2.0 * t / max(t[-1], 1e-9), 0.0, None)
    start = FilterState.at_rest(back_acc[:1], back_gyro[:1], back_mag[:1])
    _, state = _filter(start, back_inc, back_acc, back_gyro, back_mag, fps, ref, cfg, boost)
    # backwards in time the gyro bias enters with the opposite sign
    return FilterState(state.q, -state.bias, state.acc_lp, state.rest)


def _filter(
    state: FilterState,
    increments: np.ndarray,
    acc: np.ndarray,
    gyro: np.ndarray,
    mag: np.ndarray,
    fps: float,
    ref: FieldReference,
    cfg: AhrsConfig,
    gain_scale: np.ndarray,
) -> tuple[np.ndarray, FilterState]:
    """Run the filter from ``state`` over all samples; ``gain_scale (K,)`` multiplies the
    correction gains per sample. Returns the orientations ``(K, S, 4)`` and the final state."""
    k, s = acc.shape[:2]
    dt = 1.0 / fps
    half = 0.5 * dt
    alpha = min(dt / cfg.acc_lowpass_s, 1.0)
    dip, dip_gate = np.radians(ref.dip_deg), np.radians(cfg.dip_gate_deg)
    gate_alpha = min(dt / cfg.mag_gate_lowpass_s, 1.0)
    norm_gate = cfg.mag_gate * ref.norm
    # the norm and rest tests need no state: evaluate them for all samples at once
    m_norm = lfilter([gate_alpha], [1.0, gate_alpha - 1.0], np.linalg.norm(mag, axis=-1), axis=0,
                     zi=np.full((1, s), (1.0 - gate_alpha) * ref.norm))[0]
    norm_ok = np.abs(m_norm - ref.norm) < norm_gate
    still = (np.abs(np.linalg.norm(acc, axis=-1) - G) < cfg.rest_acc)
    rest_alpha = dt / cfg.rest_bias_tau_s
    dip_lp = np.full(s, dip)
    undisturbed = np.full(s, cfg.mag_accept_s + dt)
    inc = np.moveaxis(increments, -1, 0)  # (4, K, S): per-step work on (S,) component arrays
    a_s, m_s, g_s = (np.moveaxis(v, -1, 0) for v in (acc, mag, gyro))
    w, x, y, z = state.q.copy()
    bias, lp, rest = state.bias.copy(), state.acc_lp.copy(), state.rest.copy()
    out = np.empty((4, k, s))
    for i in range(k):
        w, x, y, z = _qmul(w, x, y, z, *inc[:, i])
        r = _matrix(w, x, y, z)
        ax, ay, az = _apply(r, a_s[:, i])
        lp[0] += alpha * (ax - lp[0])
        lp[1] += alpha * (ay - lp[1])
        lp[2] += alpha * (az - lp[2])
        norm_lp = np.sqrt(lp[0] * lp[0] + lp[1] * lp[1] + lp[2] * lp[2]) + 1e-12
        ka, km = cfg.acc_gain * gain_scale[i], cfg.mag_gain * gain_scale[i]
        cx, cy = ka * lp[1] / norm_lp, -ka * lp[0] / norm_lp  # (lp x e_z) / |lp|: tilt axis * sin(tilt)
        mx, my, mz = _apply(r, m_s[:, i])
        horiz = np.sqrt(mx * mx + my * my) + 1e-12
        dip_lp += gate_alpha * (np.arctan2(-mz, horiz) - dip_lp)
        undisturbed = np.where(norm_ok[i] & (np.abs(dip_lp - dip) < dip_gate), undisturbed + dt, 0.0)
        cz = km * np.where(undisturbed > cfg.mag_accept_s, -np.arctan2(my, mx), 0.0)
        # world-frame rotation exp(dt (corrections - R bias)) on the left (small-angle form);
        # the bias term equals the body-frame exp(-bias dt) on the right
        bx, by, bz = _apply(r, bias)
        w, x, y, z = _qmul(1.0, half * (cx - bx), half * (cy - by), half * (cz - bz), w, x, y, z)
        n = np.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / n, x / n, y / n, z / n
        # turn the low-passed vector with the correction (small angle: lp += dt c x lp)
        lp[0], lp[1], lp[2] = (lp[0] + dt * (cy * lp[2] - cz * lp[1]), lp[1] + dt * (cz * lp[0] - cx * lp[2]),
                               lp[2] + dt * (cx * lp[1] - cy * lp[0]))
        # integral term: the correction, in the sensor frame (R^T c)
        bias[0] -= cfg.bias_gain * dt * (r[0] * cx + r[3] * cy + r[6] * cz)
        bias[1] -= cfg.bias_gain * dt * (r[1] * cx + r[4] * cy + r[7] * cz)
        bias[2] -= cfg.bias_gain * dt * (r[2] * cx + r[5] * cy + r[8] * cz)
        dgx, dgy, dgz = g_s[0, i] - bias[0], g_s[1, i] - bias[1], g_s[2, i] - bias[2]
        at_rest = still[i] & (dgx * dgx + dgy * dgy + dgz * dgz < cfg.rest_gyro * cfg.rest_gyro)
        rest = np.where(at_rest, rest + dt, 0.0)
        settled = rest_alpha * (rest > cfg.rest_seconds)
        bias[0] += settled * dgx
        bias[1] += settled * dgy
        bias[2] += settled * dgz
        out[0, i], out[1, i], out[2, i], out[3, i] = w, x, y, z
    return np.moveaxis(out, 0, -1), FilterState(np.stack([w, x, y, z]), bias, lp, rest)


def _qmul(aw, ax, ay, az, bw, bx, by, bz):
    """Hamilton product on quaternion components."""
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def _matrix(w, x, y, z):
    """Row-major rotation matrix entries (9 arrays) of a unit quaternion."""
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    )  # fmt: skip


def _apply(r, v):
    """``R v`` for matrix entries ``r`` and vector components ``v`` (3, S)."""
    return (
        r[0] * v[0] + r[1] * v[1] + r[2] * v[2],
        r[3] * v[0] + r[4] * v[1] + r[5] * v[2],
        r[6] * v[0] + r[7] * v[1] + r[8] * v[2],
    )
