"""Uniform cubic B-splines through a motion's frames, for positions and for rotations.

The frames are the *control points*: the curve is C2 and, at the frames, its velocity and
acceleration are exactly the central first and second differences of the frames, so the
simulated readings agree with a finite-difference derivation and mocap jitter is not
amplified (an interpolating spline triples the second derivative at the Nyquist rate).
Values at the frames are the frames smoothed by [1 4 1] / 6 (error about a dt^2 / 6).
Rotations use the cumulative B-spline on SO(3) (Kim, Kim & Shin 1995), whose body angular
rate is analytic. Both are vectorised over the trailing (sensor) axes. Times outside the
frames are clamped.
"""

from __future__ import annotations

import numpy as np

from synthcap import rotations


def _segments(t0: float, dt: float, n: int, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment index i (between frames i and i+1) and fraction u of each time."""
    x = np.clip((np.asarray(times) - t0) / dt, 0.0, n - 1 - 1e-9)
    i = np.floor(x).astype(np.int64)
    return i, x - i


def _pad_quadratic(c: np.ndarray) -> np.ndarray:
    """One control point before and two after, extrapolating the end parabolas."""
    before = 3 * c[0] - 3 * c[1] + c[2]
    after1 = 3 * c[-1] - 3 * c[-2] + c[-3]
    after2 = 3 * after1 - 3 * c[-1] + c[-2]
    return np.concatenate([before[None], c, after1[None], after2[None]])


class PositionBSpline:
    """Cubic B-spline of values at uniform times ``t0 + k dt``, sampled (or its first and second
    derivatives) at any times by calling it with ``(times, order)``.

    Args:
        t0: the time of frame 0, seconds.
        dt: the frame period, seconds.
        values: ``(T, ...)`` the values at the frames (e.g. positions, metres).
    """

    def __init__(self, t0: float, dt: float, values: np.ndarray):
        self.t0, self.dt, self.n = t0, dt, values.shape[0]
        self.ctrl = _pad_quadratic(np.asarray(values, dtype=np.float64))  # ctrl[k + 1] = frame k

    def __call__(self, times: np.ndarray, order: int = 0) -> np.ndarray:
        i, u = _segments(self.t0, self.dt, self.n, times)
        if order == 0:
            w = [(1 - u) ** 3, 3 * u**3 - 6 * u**2 + 4, -3 * u**3 + 3 * u**2 + 3 * u + 1, u**3]
            scale = 1.0 / 6.0
        elif order == 1:
            w = [-3 * (1 - u) ** 2, 9 * u**2 - 12 * u, -9 * u**2 + 6 * u + 3, 3 * u**2]
            scale = 1.0 / (6.0 * self.dt)
        elif order == 2:
            w = [6 * (1 - u), 18 * u - 12, -18 * u + 6, 6 * u]
            scale = 1.0 / (6.0 * self.dt**2)
        else:
            raise ValueError(f"derivative order must be 0, 1 or 2, got {order}")
        shape = (-1,) + (1,) * (self.ctrl.ndim - 1)
        return scale * sum(wj.reshape(shape) * self.ctrl[i + j] for j, wj in enumerate(w))


class RotationBSpline:
    """Cumulative cubic B-spline of wxyz rotations at uniform times ``t0 + k dt``; calling it
    with ``times`` gives orientations and body angular rates.

    Args:
        t0: the time of frame 0, seconds.
        dt: the frame period, seconds.
        quats: ``(T, ...)``-leading wxyz rotations, e.g. ``(T, S, 4)`` sensor -> world.
    """

    def __init__(self, t0: float, dt: float, quats: np.ndarray):
        q = np.asarray(quats, dtype=np.float64)
        self.t0, self.dt, self.n = t0, dt, q.shape[0]
        omega = rotations.to_axis_angle(rotations.multiply(rotations.conjugate(q[:-1]), q[1:]))
        first = rotations.multiply(q[:1], rotations.from_axis_angle(-omega[:1]))
        self.ctrl = np.concatenate([first, q])  # ctrl[k + 1] = frame k
        # omega[j] rotates ctrl[j] into ctrl[j + 1]; extend by constant rate past the end
        self.omega = np.concatenate([omega[:1], omega, omega[-1:], omega[-1:]])

    def __call__(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Orientations ``(N, ..., 4)`` and body angular rates ``(N, ..., 3)`` rad/s."""
        i, u = _segments(self.t0, self.dt, self.n, times)
        shape = (-1,) + (1,) * (self.omega.ndim - 1)
        u = u.reshape(shape)
        b = [(5 + 3 * u - 3 * u**2 + u**3) / 6, (1 + 3 * u + 3 * u**2 - 2 * u**3) / 6, u**3 / 6]
        db = [(3 - 6 * u + 3 * u**2) / (6 * self.dt), (3 + 6 * u - 6 * u**2) / (6 * self.dt), 3 * u**2 / (6 * self.dt)]
        q = self.ctrl[i]
        rate = np.zeros(self.omega[i].shape)
        for j in range(3):
            om = self.omega[i + j]
            a = rotations.from_axis_angle(b[j] * om)
            q = rotations.multiply(q, a)
            rate = rotations.rotate(rotations.conjugate(a), rate) + db[j] * om
        return rotations.normalize(q), rate


def smoothstep(x: np.ndarray) -> np.ndarray:
    """A C1 ramp of ``x`` (any shape): 0 below 0, 1 above 1, ``3x^2 - 2x^3`` between."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)
