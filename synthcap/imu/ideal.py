"""Ideal (error-free) IMU readings from the kinematics of the sensor sites.

The site poses at the motion's frames are the control points of uniform cubic B-splines of
positions and of rotations (:mod:`synthcap.imu.bspline`), differentiated analytically and
sampled at the simulator's internal rate. Readings, all in the *sensor frame*:

- specific force f = R^T (a - g), g = (0, 0, -9.81) m/s^2: a sensor at rest reads +9.81
  along world up, a sensor in free fall reads zero;
- angular rate (rad/s) of the sensor frame relative to the world, in the sensor frame;
- magnetic field (a.u., Earth field = 1) from :mod:`synthcap.imu.magnetic`.

``R`` is the sensor-to-world rotation (``orientation``, wxyz).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from synthcap import rotations
from synthcap.errors import MotionFormatError
from synthcap.imu.bspline import PositionBSpline, RotationBSpline
from synthcap.imu.config import Dipole, EarthFieldConfig, FieldGradientConfig
from synthcap.imu.magnetic import field_at
from synthcap.imu.placement import SensorPlacement
from synthcap.motion.skeleton import Motion

GRAVITY = np.array([0.0, 0.0, -9.81])  # m/s^2, world frame (Z up)


@dataclass(frozen=True)
class SiteTrajectory:
    """Sensor-site poses at the motion's frames.

    Attributes:
        times: ``(T,)`` seconds (frame k at k / fps).
        positions: ``(T, S, 3)`` world positions, metres.
        orientations: ``(T, S, 4)`` wxyz sensor-to-world rotations.
    """

    times: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray


@dataclass(frozen=True)
class IdealSamples:
    """Ideal readings at arbitrary sample times (all in the sensor frame).

    Attributes:
        times: ``(N,)`` seconds.
        positions: ``(N, S, 3)`` world site positions, metres.
        orientations: ``(N, S, 4)`` wxyz sensor-to-world.
        specific_force: ``(N, S, 3)`` m/s^2, gravity included.
        angular_rate: ``(N, S, 3)`` rad/s.
        magnetic: ``(N, S, 3)`` a.u.
    """

    times: np.ndarray
    positions: np.ndarray
    orientations: np.ndarray
    specific_force: np.ndarray
    angular_rate: np.ndarray
    magnetic: np.ndarray


def segment_poses(motion: Motion, placement: SensorPlacement) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The world poses of the segments carrying the sensors, at the motion's frames (numpy FK).

    Args:
        motion: the performer's motion, ``T`` frames at ``motion.fps`` Hz.
        placement: which joint's segment carries each of the ``S`` sensors.

    Returns:
        ``(times, positions, orientations)``: ``(T,)`` s (frame k at k / fps), ``(T, S, 3)``
        metres and ``(T, S, 4)`` wxyz segment -> world.
    """
    pos, ori = motion.global_transforms()
    times = np.arange(motion.num_frames) / motion.fps
    return times, pos[:, placement.segments], ori[:, placement.segments]


def site_trajectory(
    times: np.ndarray, seg_positions: np.ndarray, seg_orientations: np.ndarray, mount: np.ndarray, offsets: np.ndarray
) -> SiteTrajectory:
    """World poses of the sites: segment pose composed with the mounting.

    Args:
        times: ``(T,)`` seconds.
        seg_positions: ``(T, S, 3)`` segment origins, metres, world frame.
        seg_orientations: ``(T, S, 4)`` wxyz segment -> world.
        mount: wxyz sensor -> segment, ``(S, 4)`` fixed or ``(T, S, 4)`` per frame (soft tissue, slips).
        offsets: site positions, metres, segment frame, ``(S, 3)`` or ``(T, S, 3)``.

    Returns:
        The :class:`SiteTrajectory` (world Z-up).
    """
    return SiteTrajectory(
        times,
        seg_positions + rotations.rotate(seg_orientations, offsets),
        rotations.multiply(seg_orientations, mount),
    )


class SiteSplines:
    """Uniform cubic B-splines (:mod:`synthcap.imu.bspline`) of a :class:`SiteTrajectory`,
    built once and sampled at any times (clamped to the trajectory).

    Args:
        traj: the site poses at uniform times.

    Raises:
        MotionFormatError: the trajectory has fewer than 4 frames.
    """

    def __init__(self, traj: SiteTrajectory):
        if traj.times.shape[0] < 4:
            raise MotionFormatError(f"the IMU simulator needs a motion of at least 4 frames, got {traj.times.shape[0]}")
        dt = float(traj.times[1] - traj.times[0])
        self.positions = PositionBSpline(float(traj.times[0]), dt, traj.positions)
        self.rotations = RotationBSpline(float(traj.times[0]), dt, traj.orientations)

    def orientations(self, times: np.ndarray) -> np.ndarray:
        """``(N, S, 4)`` wxyz sensor -> world at ``times`` ``(N,)`` seconds."""
        return self.rotations(times)[0]

    def field(self, times: np.ndarray, earth: EarthFieldConfig, dipoles: tuple[Dipole, ...] = (),
              gradient: FieldGradientConfig | None = None) -> np.ndarray:
        """The magnetic field the sensors read.

        Args:
            times: ``(N,)`` sample times, seconds.
            earth: the Earth field (a.u.: its magnitude is 1).
            dipoles: ferromagnetic objects in the volume.
            gradient: a non-uniform room field; None: uniform.

        Returns:
            ``(N, S, 3)`` a.u., sensor frame.
        """
        world = field_at(self.positions(times), dipoles, earth, gradient)
        return rotations.rotate(rotations.conjugate(self.orientations(times)), world)

    def sample(self, times: np.ndarray, earth: EarthFieldConfig, dipoles: tuple[Dipole, ...] = ()) -> IdealSamples:
        """Ideal readings (exact specific force, angular rate and field, no sensor errors).

        Args:
            times: ``(N,)`` sample times, seconds (clamped to the trajectory).
            earth: the Earth field.
            dipoles: ferromagnetic objects in the volume (no room gradient here).

        Returns:
            The :class:`IdealSamples` at ``times``.
        """
        positions = self.positions(times)
        acc_world = self.positions(times, 2)
        quats, rate_body = self.rotations(times)
        to_sensor = rotations.conjugate(quats)
        return IdealSamples(
            times=times,
            positions=positions,
            orientations=quats,
            specific_force=rotations.rotate(to_sensor, acc_world - GRAVITY),
            angular_rate=rate_body,
            magnetic=rotations.rotate(to_sensor, field_at(positions, dipoles, earth)),
        )
