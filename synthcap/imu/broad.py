"""The BROAD recordings (real IMU + optical truth, ``../shared/broad``): reading a trial, the
publication's error metric, and the trial's optical motion as a sensor-site trajectory.

BROAD (Laidig et al., Data 6(7), 2021, CC BY 4.0): one myon aktos-t IMU moved by hand at
285.714 Hz, tracked by an optical system. Per trial (HDF5): ``imu_gyr`` (N, 3) rad/s,
``imu_acc`` (N, 3) m/s^2, ``imu_mag`` (N, 3) uT, all in the sensor frame; ``opt_quat`` (N, 4)
wxyz sensor -> ENU world (NaN where the optical system lost the sensor), ``opt_pos`` (N, 3) m;
``movement`` (N,) the samples errors are computed on; attribute ``sampling_rate`` Hz.

Metric (``broad_utils.py`` of the publication's code): ``q_e = q_est conj(q_opt)``, the error in
the world frame; total = ``2 acos |w|``, heading = ``2 atan |z / w|``, inclination =
``2 acos sqrt(w^2 + z^2)``, each the RMSE over the movement samples, degrees.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
from scipy.signal import butter, sosfiltfilt

from synthcap import rotations
from synthcap.errors import InputFormatError
from synthcap.hdf5_input import check_global_heaps
from synthcap.imu.ideal import SiteTrajectory

# NWU (the filters' IMU world) -> ENU (BROAD's world): a quarter turn about up
ENU_FROM_NWU = rotations.from_axis_angle(np.array([0.0, 0.0, np.pi / 2]))
FIELDS = {"imu_gyr": 3, "imu_acc": 3, "imu_mag": 3, "opt_quat": 4, "opt_pos": 3}


@dataclass(frozen=True)
class BroadTrial:
    """One BROAD trial (arrays as in the module docstring; ``quat`` wxyz sensor -> ENU)."""

    name: str
    fs: float
    gyro: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    quat: np.ndarray
    pos: np.ndarray
    movement: np.ndarray

    @property
    def num_samples(self) -> int:
        """The number ``N`` of samples."""
        return int(self.gyro.shape[0])

    def rest_slices(self, margin_s: float = 2.0) -> tuple[slice, slice]:
        """Samples before and after the movement phase, ``margin_s`` away from it."""
        idx = np.flatnonzero(self.movement)
        m = int(round(margin_s * self.fs))
        return slice(0, max(idx[0] - m, 0)), slice(min(idx[-1] + 1 + m, self.num_samples), self.num_samples)

    def sliced(self, start_s: float, stop_s: float) -> "BroadTrial":
        """The samples from ``start_s`` to ``stop_s`` (seconds from the trial's start)."""
        sl = slice(int(round(start_s * self.fs)), int(round(stop_s * self.fs)))
        return BroadTrial(self.name, self.fs, *(getattr(self, f)[sl] for f in ("gyro", "acc", "mag", "quat", "pos", "movement")))


def trial_paths(root: str | Path) -> list[Path]:
    """The trial files ``NN_<name>.hdf5`` under ``root``, in trial order."""
    paths = sorted(Path(root).glob("[0-9][0-9]_*.hdf5"))
    if not paths:
        raise InputFormatError("no BROAD trial files (NN_<name>.hdf5) here", root)
    return paths


def load_trial(path: str | Path) -> BroadTrial:
    """Read one BROAD trial file.

    Args:
        path: a trial ``NN_<name>.hdf5``.

    Returns:
        The :class:`BroadTrial` (arrays float64 as in the module docstring, ``movement`` bool,
        ``name`` the file's stem).

    Raises:
        InputFormatError: the file is not readable HDF5, or a dataset or the ``sampling_rate``
            attribute is missing, has the wrong shape or length, the IMU data hold NaN / inf,
            or ``movement`` marks no sample; the message names the file and the field.
    """
    path = Path(path)
    check_global_heaps(path)
    try:
        h = h5py.File(path, "r")
    except OSError as exc:
        raise InputFormatError(f"not a readable HDF5 file ({exc})", path) from None
    with h:
        arrays = {}
        for key, width in FIELDS.items():
            if key not in h:
                raise InputFormatError(f"dataset {key!r} missing (BROAD trials hold {', '.join(FIELDS)}, movement)", path)
            arrays[key] = np.asarray(h[key], dtype=np.float64)
            if arrays[key].ndim != 2 or arrays[key].shape[1] != width:
                raise InputFormatError(f"dataset {key!r} has shape {arrays[key].shape}, expected (N, {width})", path)
        if "movement" not in h or "sampling_rate" not in h.attrs:
            raise InputFormatError("dataset 'movement' or attribute 'sampling_rate' missing", path)
        movement = np.asarray(h["movement"]).astype(bool).reshape(-1)
        fs = float(h.attrs["sampling_rate"])
    n = arrays["imu_gyr"].shape[0]
    for key, value in {**arrays, "movement": movement}.items():
        if value.shape[0] != n:
            raise InputFormatError(f"dataset {key!r} has {value.shape[0]} samples, imu_gyr has {n}", path)
    if not movement.any():
        raise InputFormatError("'movement' marks no sample", path)
    for key in ("imu_gyr", "imu_acc", "imu_mag"):
        if not np.isfinite(arrays[key]).all():
            raise InputFormatError(f"dataset {key!r} holds NaN or inf", path)
    return BroadTrial(path.stem, fs, arrays["imu_gyr"], arrays["imu_acc"], arrays["imu_mag"], arrays["opt_quat"],
                      arrays["opt_pos"], movement)


def broad_errors(estimate: np.ndarray, truth: np.ndarray, movement: np.ndarray) -> dict[str, float]:
    """The publication's RMSE of an orientation estimate against the optical truth.

    Args:
        estimate: ``(N, 4)`` wxyz sensor -> world.
        truth: ``(N, 4)`` wxyz sensor -> the same world (NaN where lost: left out).
        movement: ``(N,)`` bool, the samples scored.

    Returns:
        ``{"total", "heading", "inclination"}`` RMSE, degrees (module docstring).
    """
    e = rotations.normalize(rotations.multiply(estimate, rotations.conjugate(truth)))
    keep = movement & np.isfinite(e).all(axis=-1)
    w, z = np.abs(e[keep, 0]), e[keep, 3]
    angles = {
        "total": 2.0 * np.arccos(np.clip(w, 0.0, 1.0)),
        "heading": 2.0 * np.arctan(np.abs(z) / np.maximum(w, 1e-12)),
        "inclination": 2.0 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0.0, 1.0)),
    }
    return {k: float(np.degrees(np.sqrt(np.mean(v**2)))) for k, v in angles.items()}


def fill_gaps(values: np.ndarray) -> np.ndarray:
    """Linear interpolation over NaN rows; leading / trailing NaN rows hold the nearest finite row.

    Args:
        values: ``(N, D)``.

    Returns:
        ``(N, D)`` float64 with every row finite.

    Raises:
        InputFormatError: no row is finite.
    """
    ok = np.isfinite(values).all(axis=-1)
    if not ok.any():
        raise InputFormatError("the optical data hold no finite sample")
    idx = np.arange(values.shape[0])
    return np.stack([np.interp(idx, idx[ok], values[ok, d]) for d in range(values.shape[1])], axis=-1)


def optical_trajectory(trial: BroadTrial, cutoff_hz: float, still: np.ndarray | None = None) -> SiteTrajectory:
    """The trial's optical motion as a one-sensor :class:`SiteTrajectory` (ENU world = the
    simulator's Z-up world), gaps filled and low-passed: the optical noise would otherwise
    dominate the derivatives that give the ideal gyro and accelerometer readings (0.1 mm of
    noise at 286 Hz is ~8 m/s^2 twice differentiated). Where the sensor lies still
    (``still``), the pose is held at its mean over each still stretch: what is left of the
    optical noise after the low-pass (about 0.2 m/s^2 RMS twice differentiated at 15 Hz on
    several trials, where the accelerometer's own noise is 0.07) is the cameras', not motion
    the sensor experiences.

    Args:
        trial: the BROAD trial.
        cutoff_hz: cut-off of the zero-phase 4th-order Butterworth low-pass, Hz (below fs / 2).
        still: ``(N,)`` bool, samples at which the sensor is known to lie still; None: none.

    Returns:
        The trajectory: ``times`` ``(N,)`` s from the trial's start, ``positions`` ``(N, 1, 3)``
        m and ``orientations`` ``(N, 1, 4)`` wxyz sensor -> ENU world.

    Raises:
        InputFormatError: the optical data hold no finite sample.
    """
    q = np.array(trial.quat)
    ok = np.isfinite(q).all(axis=-1)
    flips = np.cumsum(np.r_[False, np.sum(q[ok][1:] * q[ok][:-1], axis=-1) < 0]) % 2
    q[ok] *= np.where(flips, -1.0, 1.0)[:, None]  # sign-continuous, so components interpolate
    pos = np.array(trial.pos)
    if still is not None:
        _hold_still_stretches(q, pos, still)
    sos = butter(4, cutoff_hz / (0.5 * trial.fs), output="sos")
    quat = rotations.normalize(sosfiltfilt(sos, fill_gaps(q), axis=0))
    pos = sosfiltfilt(sos, fill_gaps(pos), axis=0)
    times = np.arange(trial.num_samples) / trial.fs
    return SiteTrajectory(times, pos[:, None], quat[:, None])


def _hold_still_stretches(quat: np.ndarray, pos: np.ndarray, still: np.ndarray) -> None:
    """In place: over each run of ``still`` samples, the sign-continuous ``(N, 4)`` quaternions
    and ``(N, 3)`` positions (NaN where lost) are replaced by their mean over the run's finite ones."""
    edges = np.flatnonzero(np.diff(np.r_[0, still.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        seen = np.isfinite(quat[a:b]).all(axis=-1) & np.isfinite(pos[a:b]).all(axis=-1)
        if seen.any():
            quat[a:b] = rotations.normalize(quat[a:b][seen].mean(axis=0))
            pos[a:b] = pos[a:b][seen].mean(axis=0)
