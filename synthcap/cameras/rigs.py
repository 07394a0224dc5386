"""Camera rigs: TOML data files in ``sim_assets/rigs/`` and seeded random rigs.

A rig file (human-editable) holds the native image size, the capture volume and one
``[[cameras]]`` table per camera with ``position``, ``look_at``, optional ``up`` (default
world +Z), ``fx, fy, cx, cy`` (pixels at the native size, pixel-centre convention) and
``k1``. Positions are world metres, Z up. :func:`load_rig` builds the cameras' ``R, t``
and rescales intrinsics to the requested rendering resolution.

A rig file is checked against the limits of a calibration file
(:mod:`synthcap.cameras.calibration_file`: image side, focal length over image side, ``k1``,
camera count) and positions within :data:`MAX_POSITION_M` of the origin; ConfigError names
the file, the camera and the key.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from synthcap import assets
from synthcap.cameras.calibration_file import MAX_CAMERAS, MAX_FOCAL_RATIO, MAX_IMAGE_SIDE, MAX_K1, MIN_FOCAL_RATIO
from synthcap.cameras.model import Camera
from synthcap.errors import ConfigError
from synthcap.typed_config import bounded, from_table

MAX_POSITION_M = 1000.0
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class Rig:
    """A loaded rig: cameras at the native resolution and the capture volume (metres)."""

    name: str
    cameras: tuple[Camera, ...]
    volume_centre: tuple[float, float, float]
    volume_size: tuple[float, float, float]


@dataclass(frozen=True)
class RigCamera:
    """One ``[[cameras]]`` table of a rig file: ``position`` and ``look_at`` (world metres,
    Z up), ``up`` (default world +Z), intrinsics ``fx, fy, cx, cy`` in pixels at the rig's
    native size (pixel-centre convention; their bounds depend on the size: :func:`rig_from_table`)
    and the radial distortion ``k1`` on normalised coordinates."""

    position: Vec3 = bounded(lo=-MAX_POSITION_M, hi=MAX_POSITION_M)
    look_at: Vec3 = bounded(lo=-MAX_POSITION_M, hi=MAX_POSITION_M)
    fx: float
    fy: float
    cx: float
    cy: float
    name: str | None = None
    up: Vec3 = bounded((0.0, 0.0, 1.0), -MAX_POSITION_M, MAX_POSITION_M)
    k1: float = bounded(0.0, -MAX_K1, MAX_K1)


@dataclass(frozen=True)
class RigVolume:
    """``[volume]``: the capture volume's centre and full extent along x, y, z (metres)."""

    centre: Vec3 = bounded(lo=-MAX_POSITION_M, hi=MAX_POSITION_M)
    size: Vec3 = bounded(lo=0.0, hi=MAX_POSITION_M, exclusive=True)


@dataclass(frozen=True)
class RigFile:
    """A rig file as written: the native image size (pixels), the volume and the cameras."""

    width: int = bounded(lo=1, hi=MAX_IMAGE_SIDE)
    height: int = bounded(lo=1, hi=MAX_IMAGE_SIDE)
    volume: RigVolume
    cameras: tuple[RigCamera, ...]
    name: str | None = None


def available_rigs() -> list[str]:
    """Names of the rigs shipped in ``sim_assets/rigs``."""
    return assets.shipped("rigs")


def _camera(entry: RigCamera, width: int, height: int, index: int, path: Path) -> Camera:
    where = f"{path}: cameras[{index}]"
    side = max(width, height)
    limits = {"fx": (MIN_FOCAL_RATIO * side, MAX_FOCAL_RATIO * side), "fy": (MIN_FOCAL_RATIO * side, MAX_FOCAL_RATIO * side),
              "cx": (-0.5, width - 0.5), "cy": (-0.5, height - 0.5)}  # fmt: skip
    for key, (lo, hi) in limits.items():
        value = getattr(entry, key)
        if not lo <= value <= hi:
            raise ConfigError(f"{where}.{key} must lie in [{lo:g}, {hi:g}] pixels at {width}x{height}, got {value!r}")
    try:
        return Camera.look_at(
            entry.name or f"cam{index + 1}", entry.position, entry.look_at, up=entry.up, fx=entry.fx, fy=entry.fy,
            cx=entry.cx, cy=entry.cy, k1=entry.k1, width=width, height=height,
        )
    except ValueError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def rig_from_table(data: dict[str, Any], path: Path) -> Rig:
    """The :class:`Rig` of a parsed rig TOML file (the ``"rigs"`` parser of :mod:`synthcap.assets`).

    Args:
        data: the file's top-level table (see :class:`RigFile` and the module doc).
        path: the file, named in messages and giving the default rig name.

    Returns:
        The rig, cameras at the native size.

    Raises:
        ConfigError: naming the file, the camera and the key, for a missing, unknown or
            out-of-range key, a camera count outside 1 to ``MAX_CAMERAS`` or a camera whose
            position coincides with its target or whose view is parallel to its ``up``.
    """
    rig = from_table(RigFile, data, str(path))
    if not 1 <= len(rig.cameras) <= MAX_CAMERAS:
        raise ConfigError(f"{path}: cameras must hold 1 to {MAX_CAMERAS} [[cameras]] tables, got {len(rig.cameras)}")
    cameras = tuple(_camera(c, rig.width, rig.height, i, path) for i, c in enumerate(rig.cameras))
    return Rig(rig.name, cameras, rig.volume.centre, rig.volume.size)


def read_rig(name_or_path: str | Path) -> Rig:
    """A rig at its native size, through :func:`synthcap.assets.load`.

    Args:
        name_or_path: a shipped rig's name (``"totalcapture"``, ``"human36m"``, ``"outdoor"``)
            or a path to a rig TOML file.

    Returns:
        The rig.

    Raises:
        ConfigError: naming the file and the key, for an unknown name or an invalid file.
    """
    return assets.load("rigs", name_or_path)


def _resolution(native: Camera, width: int | None, height: int | None) -> tuple[int, int]:
    """Requested size; a missing side keeps the native aspect ratio."""
    if width is None and height is None:
        return native.width, native.height
    if height is None:
        height = round(width * native.height / native.width)
    elif width is None:
        width = round(height * native.width / native.height)
    if width < 1 or height < 1:
        raise ConfigError(f"rendering resolution must be positive, got {width}x{height}")
    return int(width), int(height)


def load_rig(name_or_path: str | Path, width: int | None = None, height: int | None = None) -> list[Camera]:
    """Cameras of a rig, with intrinsics rescaled to ``width x height`` (default: native).

    Example: ``load_rig("totalcapture", 480, 270)`` gives the 8 studio cameras at 480x270.

    Args:
        name_or_path: a built-in rig name or a rig TOML file (:func:`read_rig`).
        width, height: image size (px); a missing side keeps the first camera's aspect
            ratio, both missing the native size.

    Returns:
        The rig's cameras, every one rescaled to the same size (focal lengths and principal
        points in px scale with it; extrinsics unchanged).

    Raises:
        ConfigError: an unknown rig name or an invalid file (naming the file and key), or a
            size below 1 px.
    """
    rig = read_rig(name_or_path)
    size = _resolution(rig.cameras[0], width, height)
    return [cam.scaled(*size) for cam in rig.cameras]


FOCAL_REFERENCE_WIDTH = 1920  # px: random_rig's focal is given at this image width


def _range(value: float | tuple[float, float]) -> tuple[float, float]:
    return (value, value) if np.isscalar(value) else (float(value[0]), float(value[1]))


def random_rig(
    rng: np.random.Generator | int,
    count: int | tuple[int, int] = (4, 8),
    radius: float | tuple[float, float] = (3.0, 5.0),
    height: float | tuple[float, float] = (1.5, 2.8),
    focal_jitter: float = 0.1,
    *,
    image_size: tuple[int, int] = (1920, 1080),
    focal: float = 1285.0,
    target: Sequence[float] = (0.0, 0.0, 1.0),
    target_jitter: float = 0.2,
    principal_jitter: float = 0.01,
    k1: float | tuple[float, float] = (-0.1, 0.1),
    azimuth_jitter: float = 0.3,
) -> list[Camera]:
    """A random ring of cameras around ``target`` for domain randomisation.

    Args:
        rng: numpy Generator or seed; the same seed gives the same rig.
        count: number of cameras, or an inclusive ``(min, max)`` range.
        radius: horizontal distance from the target (metres), value or range.
        height: camera height above the floor (metres), value or range.
        focal_jitter: fx is ``focal * (1 + u)``, ``u`` uniform in ``+-focal_jitter``,
            scaled to ``image_size``; fy = fx within +-0.3 %.
        image_size: ``(width, height)`` in pixels.
        focal: focal length in pixels of a 1920-pixel-wide image (TotalCapture's studio
            cameras: about 1290), scaled by ``width / 1920``: the field of view does not
            depend on the rendering size.
        target: point all cameras look at (world, metres); each camera aims at it
            plus a uniform offset of at most ``target_jitter`` metres per axis.
        principal_jitter: principal point offset from the image centre, fraction of size.
        k1: radial distortion, value or range.
        azimuth_jitter: azimuths are evenly spaced, each moved by up to this fraction
            of the spacing.
    """
    rng = np.random.default_rng(rng)
    lo, hi = (count, count) if np.isscalar(count) else count
    n = int(rng.integers(lo, hi + 1))
    width, height_px = image_size
    spacing = 2 * np.pi / n
    azimuth = rng.uniform() * 2 * np.pi + spacing * (np.arange(n) + rng.uniform(-azimuth_jitter, azimuth_jitter, n))
    dist = rng.uniform(*_range(radius), n)
    z = rng.uniform(*_range(height), n)
    fx = focal * (width / FOCAL_REFERENCE_WIDTH) * (1 + rng.uniform(-focal_jitter, focal_jitter, n))
    fy = fx * (1 + rng.uniform(-0.003, 0.003, n))
    cx = (width / 2 - 0.5) + width * rng.uniform(-principal_jitter, principal_jitter, n)
    cy = (height_px / 2 - 0.5) + height_px * rng.uniform(-principal_jitter, principal_jitter, n)
    dist_k1 = rng.uniform(*_range(k1), n)
    aim = np.asarray(target, dtype=np.float64) + rng.uniform(-target_jitter, target_jitter, (n, 3))
    centre = np.asarray(target, dtype=np.float64)
    positions = np.stack([centre[0] + dist * np.cos(azimuth), centre[1] + dist * np.sin(azimuth), z], axis=1)
    return [
        Camera.look_at(
            f"cam{i + 1}", positions[i], aim[i], fx=fx[i], fy=fy[i], cx=cx[i], cy=cy[i],
            k1=dist_k1[i], width=width, height=height_px,
        )
        for i in range(n)
    ]
