"""Seeded fault models of foreground mattes: what goes wrong with background subtraction.

Two kinds of fault function, each small and independent:

- *matte faults* ``(matte, context, rng) -> matte`` act on soft mattes ``(V, H, W)`` in
  [0, 1] (the renderer's ideal matte or a subtraction matte): clothing-coloured holes,
  foot shadows, moving background, exposure change, out-of-frame crops, blur, salt and
  pepper noise. :func:`apply_faults` runs the enabled ones in that order.
- *frame faults* ``(rgb, context, rng) -> rgb`` act on the rendered RGB before
  :func:`~synthcap.vision.matting.background_subtraction_matte`, where the fault is
  physical: a darkened floor under the feet, an exposure change between plate and frame,
  a moving background. :func:`apply_frame_faults` runs them.

The moving-background and exposure matte faults are *derived* from the frame faults: they
add the subtraction matte of the altered plate against the plate (what a background
subtractor would see of the change), so both paths share one model of each effect.

A fault whose strength is 0 is skipped (the ``clean`` preset changes nothing). Configs are
typed dataclasses, loaded from ``sim_assets/vision/<name>.toml`` by
:func:`load_fault_config` (unknown or invalid keys raise ConfigError naming
``section.key``). Randomness comes only from the ``rng`` argument (numpy Generator).
Units: pixels for image sizes, metres and world Z-up for the shadow geometry.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import cv2
import numpy as np

from synthcap import assets
from synthcap.body.segments import SEGMENTS
from synthcap.cameras.model import Camera, CameraArray
from synthcap.errors import ConfigError
from synthcap.typed_config import bounded, from_table
from synthcap.vision.matting import background_subtraction_matte

SHADOW_OUTLINE_POINTS = 32


@dataclass(frozen=True)
class HolesConfig:
    """Clothing that matches the background: ``blobs`` (mean count per view, Poisson) elliptic
    holes of radius ``radius`` px (uniform range) centred on foreground pixels, removing
    ``depth`` of the occupancy at their centre; and the segments in ``segments`` (names of
    synthcap.body.segments.SEGMENTS) faded by ``segment_fade`` (0 keeps, 1 removes)."""

    blobs: float = bounded(0.0, 0.0)
    radius: tuple[float, float] = bounded((3.0, 8.0), 0.0)
    depth: float = bounded(0.8, 0.0, 1.0)
    segments: tuple[str, ...] = ()
    segment_fade: float = bounded(0.0, 0.0, 1.0)


@dataclass(frozen=True)
class ShadowConfig:
    """A shadow on the floor (z = 0) attached to each foot: an ellipse of ``length`` x
    ``width`` (m) starting under the foot and pointing along the ground ``direction`` (world
    x, y). Matte fault: occupancy ``strength`` inside it; frame fault: the background there
    is darkened by the factor ``darkness``. Edges soft over ``softness`` px."""

    strength: float = bounded(0.0, 0.0, 1.0)
    darkness: float = bounded(0.0, 0.0, 1.0)
    length: float = bounded(0.6, 0.0)
    width: float = bounded(0.3, 0.0)
    direction: tuple[float, float] = (1.0, 0.4)
    softness: float = bounded(2.0, 0.0)


@dataclass(frozen=True)
class SaltConfig:
    """Impulse noise: a ``salt`` fraction of pixels set to 1, a ``pepper`` fraction to 0."""

    salt: float = bounded(0.0, 0.0, 1.0)
    pepper: float = bounded(0.0, 0.0, 1.0)


@dataclass(frozen=True)
class BlurConfig:
    """Gaussian blur of the matte, ``sigma`` px."""

    sigma: float = bounded(0.0, 0.0)


@dataclass(frozen=True)
class ExposureConfig:
    """Frame brightness versus the plate: ``rgb' = gain_f rgb + offset`` with
    ``gain_f = gain exp(N(0, gain_jitter))`` drawn per frame (auto exposure drift)."""

    gain: float = bounded(1.0, 0.0)
    gain_jitter: float = bounded(0.0, 0.0)
    offset: float = 0.0

    @property
    def active(self) -> bool:
        """Whether the exposure differs from the plate's at all."""
        return self.gain != 1.0 or self.gain_jitter > 0 or self.offset != 0.0


@dataclass(frozen=True)
class MovingBackgroundConfig:
    """Outdoor background motion: the background texture shifted by ``N(0, shift_sd)`` px per
    frame and axis (swaying trees, passing clouds), independently per view."""

    shift_sd: float = bounded(0.0, 0.0)


@dataclass(frozen=True)
class CropConfig:
    """Body out of frame: per view with ``probability``, one random side of the image is cut
    so that a fraction in ``(0.1, max_fraction)`` of the person's box lies outside the frame.

    The cut band gets matte 0, so a PVH reads it as *seen empty* (the carving of
    ``OutsideRule(mode="empty")``), the pessimistic case: the image keeps its size because
    every view of a PVH must share one, so the band cannot be made truly outside."""

    probability: float = bounded(0.0, 0.0, 1.0)
    max_fraction: float = bounded(0.35, 0.0, 1.0)


@dataclass(frozen=True)
class MatteFaultConfig:
    """All matte and frame faults; see the sub-configs. ``name``: the preset's name."""

    name: str = "clean"
    holes: HolesConfig = field(default_factory=HolesConfig)
    shadow: ShadowConfig = field(default_factory=ShadowConfig)
    salt: SaltConfig = field(default_factory=SaltConfig)
    blur: BlurConfig = field(default_factory=BlurConfig)
    exposure: ExposureConfig = field(default_factory=ExposureConfig)
    moving_background: MovingBackgroundConfig = field(default_factory=MovingBackgroundConfig)
    crop: CropConfig = field(default_factory=CropConfig)


@dataclass
class FaultContext:
    """What a fault may need besides the matte; all per view, images ``(V, H, W, ...)``.

    labels: rendered part labels (uint8, 0 background), for segment holes.
    plate: clean plates ``(V, H, W, 3)``, for moving background and exposure.
    matte: the ideal matte, for frame faults (a shadow never darkens the person).
    cameras: the views' cameras at the image size; feet: ``(F, 3)`` world foot positions
        (m); both for shadows.
    segment_names: label k is ``segment_names[k - 1]``.
    """

    labels: np.ndarray | None = None
    plate: np.ndarray | None = None
    matte: np.ndarray | None = None
    cameras: Sequence[Camera] | None = None
    feet: np.ndarray | None = None
    segment_names: tuple[str, ...] = SEGMENTS


def _need(context: FaultContext, name: str, fault: str) -> Any:
    value = getattr(context, name)
    if value is None:
        raise ConfigError(f"matte fault {fault!r} needs context.{name}")
    return value


# ----------------------------------------------------------------------- geometry helpers
def _ellipse_blob(shape: tuple[int, int], centre: np.ndarray, radii: np.ndarray, angle: float) -> tuple[slice, slice, np.ndarray]:
    """A smooth bump ``(1 - r^2)^2`` (1 at the centre, 0 at the ellipse) in a window."""
    H, W = shape
    extent = int(np.ceil(radii.max())) + 1
    r0, r1 = max(int(centre[1]) - extent, 0), min(int(centre[1]) + extent + 1, H)
    c0, c1 = max(int(centre[0]) - extent, 0), min(int(centre[0]) + extent + 1, W)
    yy, xx = np.mgrid[r0:r1, c0:c1].astype(np.float32)
    dx, dy = xx - centre[0], yy - centre[1]
    ca, sa = np.cos(angle), np.sin(angle)
    r2 = ((ca * dx + sa * dy) / radii[0]) ** 2 + ((-sa * dx + ca * dy) / radii[1]) ** 2
    return slice(r0, r1), slice(c0, c1), np.clip(1.0 - r2, 0.0, 1.0) ** 2


def shadow_mask(cameras: Sequence[Camera], feet: np.ndarray, config: ShadowConfig, shape: tuple[int, int]) -> np.ndarray:
    """The feet's floor shadows (see :class:`ShadowConfig`) in every view, edges soft over
    ``config.softness`` px.

    Args:
        cameras: the ``V`` cameras, at the image size.
        feet: ``(F, 3)`` world foot positions, metres (the shadows lie on z = 0).
        config: the shadow's size (m), direction (world x, y) and softness (px).
        shape: the image size ``(H, W)``, px.

    Returns:
        ``(V, H, W)`` float32 in [0, 1].

    Raises:
        ConfigError: a camera is not at the image size.
    """
    bad = [c.name for c in cameras if (c.height, c.width) != tuple(shape)]
    if bad:
        raise ConfigError(f"shadow: cameras {bad} are not at the image size {shape[1]}x{shape[0]} (use Camera.scaled)")
    feet = np.asarray(feet, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(config.direction, dtype=np.float64)
    d = d / max(np.linalg.norm(d), 1e-9)
    side = np.array([-d[1], d[0]])
    phi = np.linspace(0.0, 2 * np.pi, SHADOW_OUTLINE_POINTS, endpoint=False)
    a, b = config.length / 2, config.width / 2
    local = (a * (1 + np.cos(phi)))[:, None] * d + (b * np.sin(phi))[:, None] * side  # starts at the foot
    outline = np.concatenate([feet[:, None, :2] + local[None], np.zeros((len(feet), len(phi), 1))], axis=-1)
    proj = CameraArray.from_cameras(list(cameras)).project(outline)
    H, W = shape
    out = np.zeros((len(cameras), H, W), np.float32)
    for v in range(len(cameras)):
        for f in range(len(feet)):
            if proj.in_front[v, f].all():
                poly = np.round(proj.pixels[v, f] * 16).astype(np.int32)  # 4 fractional bits
                cv2.fillPoly(out[v], [poly], 1.0, lineType=cv2.LINE_AA, shift=4)
        if config.softness > 0:
            out[v] = cv2.GaussianBlur(out[v], (0, 0), config.softness)
    return np.clip(out, 0.0, 1.0)


def shift_image(image: np.ndarray, dx: float, dy: float) -> np.ndarray:
    """``image`` ``(H, W, ...)`` moved by ``dx`` columns and ``dy`` rows, px (bilinear, edges
    replicated), same shape and dtype.
    """
    M = np.float32([[1, 0, dx], [0, 1, dy]])
    H, W = image.shape[:2]
    return cv2.warpAffine(image, M, (W, H), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)


def exposed(rgb: np.ndarray, gain: float, offset: float) -> np.ndarray:
    """``gain`` times ``rgb`` plus ``offset``, clipped, in ``rgb``'s dtype: ``rgb`` uint8 (0-255)
    or float in [0, 1], ``offset`` in [0, 1] units either way.
    """
    if rgb.dtype == np.uint8:
        return np.clip(rgb.astype(np.float32) * gain + 255.0 * offset, 0, 255).round().astype(np.uint8)
    return np.clip(rgb * gain + offset, 0.0, 1.0).astype(rgb.dtype)


def _frame_gain(c: ExposureConfig, rng: np.random.Generator) -> float:
    return float(c.gain * np.exp(rng.normal(0.0, c.gain_jitter))) if c.gain_jitter > 0 else c.gain


def _shifts(c: MovingBackgroundConfig, views: int, rng: np.random.Generator) -> np.ndarray:
    return rng.normal(0.0, c.shift_sd, size=(views, 2))


# ----------------------------------------------------------------------- matte faults
def holes_fault(matte: np.ndarray, context: FaultContext, rng: np.random.Generator, c: HolesConfig) -> np.ndarray:
    """Random elliptic holes inside the body and faded segments (see :class:`HolesConfig`).

    Args:
        matte: ``(V, H, W)`` float32 in [0, 1].
        context: ``labels`` (and ``segment_names``) when segments fade.
        rng: the draws.
        c: blobs per view, radii (px), depth, faded segments.

    Returns:
        ``(V, H, W)`` float32, a copy.

    Raises:
        ConfigError: segments fade without ``context.labels``, or a segment name is unknown.
    """
    out = matte.copy()
    if c.segments and c.segment_fade > 0:
        labels = _need(context, "labels", "holes")
        unknown = set(c.segments) - set(context.segment_names)
        if unknown:
            raise ConfigError(f"holes.segments: unknown segments {sorted(unknown)}; choose from {context.segment_names}")
        ids = [context.segment_names.index(s) + 1 for s in c.segments]
        out[np.isin(labels, ids)] *= np.float32(1.0 - c.segment_fade)
    for v in range(out.shape[0]):
        inside = np.argwhere(matte[v] > 0.5)
        for _ in range(rng.poisson(c.blobs) if len(inside) else 0):
            y, x = inside[rng.integers(len(inside))]
            radii = rng.uniform(c.radius[0], c.radius[1], size=2)
            rows, cols, bump = _ellipse_blob(out.shape[1:], np.array([x, y], float), radii, rng.uniform(0, np.pi))
            out[v, rows, cols] *= 1.0 - np.float32(c.depth) * bump
    return out


def shadow_fault(matte: np.ndarray, context: FaultContext, rng: np.random.Generator, c: ShadowConfig) -> np.ndarray:
    """Foot shadows counted as foreground with occupancy ``c.strength`` (:func:`shadow_mask`).

    Args:
        matte: ``(V, H, W)`` float32 in [0, 1].
        context: needs ``cameras`` and ``feet``.
        rng: unused (the shadow is deterministic).
        c: the shadow.

    Returns:
        ``(V, H, W)`` float32.

    Raises:
        ConfigError: ``context.cameras`` or ``context.feet`` missing, or a camera not at the image size.
    """
    mask = shadow_mask(_need(context, "cameras", "shadow"), _need(context, "feet", "shadow"), c, matte.shape[1:])
    return np.maximum(matte, np.float32(c.strength) * mask)


def moving_background_fault(matte: np.ndarray, context: FaultContext, rng: np.random.Generator, c: MovingBackgroundConfig) -> np.ndarray:
    """Adds the subtraction matte of the shifted plate against the plate (textured edges light up).

    Args:
        matte: ``(V, H, W)`` float32 in [0, 1].
        context: needs ``plate`` ``(V, H, W, 3)``.
        rng: the per-view shifts.
        c: the shift's sd, px.

    Returns:
        ``(V, H, W)`` float32.

    Raises:
        ConfigError: ``context.plate`` missing.
    """
    plate = _need(context, "plate", "moving_background")
    moved = np.stack([shift_image(p, dx, dy) for p, (dx, dy) in zip(plate, _shifts(c, len(plate), rng))])
    return np.maximum(matte, background_subtraction_matte(moved, plate))


def exposure_fault(matte: np.ndarray, context: FaultContext, rng: np.random.Generator, c: ExposureConfig) -> np.ndarray:
    """Adds the subtraction matte of the re-exposed plate against the plate.

    Args:
        matte: ``(V, H, W)`` float32 in [0, 1].
        context: needs ``plate`` ``(V, H, W, 3)``.
        rng: the frame's gain draw.
        c: gain, its log-normal jitter, offset.

    Returns:
        ``(V, H, W)`` float32.

    Raises:
        ConfigError: ``context.plate`` missing.
    """
    plate = _need(context, "plate", "exposure")
    return np.maximum(matte, background_subtraction_matte(exposed(plate, _frame_gain(c, rng), c.offset), plate))


def crop_fault(matte: np.ndarray, context: FaultContext, rng: np.random.Generator, c: CropConfig) -> np.ndarray:
    """Cuts one side of the person off in randomly chosen views (see :class:`CropConfig`).

    Args:
        matte: ``(V, H, W)`` float32 in [0, 1].
        context: unused.
        rng: per view, the choice, the side and the fraction.
        c: probability per view and the largest fraction cut.

    Returns:
        ``(V, H, W)`` float32, a copy.
    """
    out = matte.copy()
    for v in range(out.shape[0]):
        if rng.random() >= c.probability:
            continue
        ys, xs = np.nonzero(matte[v] > 0.5)
        side, frac = int(rng.integers(4)), rng.uniform(0.1, max(c.max_fraction, 0.1))
        if len(ys) == 0:
            continue
        if side < 2:  # left / right
            lo, hi = xs.min(), xs.max() + 1
            cut = int(round(lo + frac * (hi - lo))) if side == 0 else int(round(hi - frac * (hi - lo)))
            if side == 0:
                out[v, :, :cut] = 0.0
            else:
                out[v, :, cut:] = 0.0
        else:  # top / bottom
            lo, hi = ys.min(), ys.max() + 1
            if side == 2:
                out[v, : int(round(lo + frac * (hi - lo)))] = 0.0
            else:
                out[v, int(round(hi - frac * (hi - lo))) :] = 0.0
    return out


def blur_fault(matte: np.ndarray, context: FaultContext, rng: np.random.Generator, c: BlurConfig) -> np.ndarray:
    """Gaussian blur of every view of ``matte`` ``(V, H, W)`` by the ``sigma`` px of ``c``
    (``context`` and ``rng`` unused); float32.
    """
    return np.stack([cv2.GaussianBlur(m, (0, 0), c.sigma) for m in matte])


def salt_fault(matte: np.ndarray, context: FaultContext, rng: np.random.Generator, c: SaltConfig) -> np.ndarray:
    """Sets a ``salt`` fraction of pixels to 1 and a ``pepper`` fraction to 0 (disjoint).

    Args:
        matte: ``(V, H, W)`` float32 in [0, 1].
        context: unused.
        rng: one float32 uniform per pixel.
        c: the two fractions.

    Returns:
        ``(V, H, W)`` float32, a copy.
    """
    out = matte.copy()
    u = rng.random(matte.shape, dtype=np.float32)  # float32 draws: half the time of float64
    out[u < c.salt] = 1.0
    out[(u >= c.salt) & (u < c.salt + c.pepper)] = 0.0
    return out


MatteFault = Callable[[np.ndarray, FaultContext, np.random.Generator], np.ndarray]


def enabled_matte_faults(config: MatteFaultConfig) -> list[tuple[str, MatteFault]]:
    """The matte faults ``config`` switches on, in application order."""
    c = config
    table: list[tuple[str, bool, Callable, Any]] = [
        ("moving_background", c.moving_background.shift_sd > 0, moving_background_fault, c.moving_background),
        ("exposure", c.exposure.active, exposure_fault, c.exposure),
        ("shadow", c.shadow.strength > 0, shadow_fault, c.shadow),
        ("holes", c.holes.blobs > 0 or (bool(c.holes.segments) and c.holes.segment_fade > 0), holes_fault, c.holes),
        ("crop", c.crop.probability > 0, crop_fault, c.crop),
        ("blur", c.blur.sigma > 0, blur_fault, c.blur),
        ("salt", c.salt.salt > 0 or c.salt.pepper > 0, salt_fault, c.salt),
    ]
    return [(name, _bind(fn, sub)) for name, on, fn, sub in table if on]


def _bind(fn: Callable, sub: Any) -> MatteFault:
    return lambda matte, context, rng: fn(matte, context, rng, sub)


def apply_faults(matte: np.ndarray, config: MatteFaultConfig, rng: np.random.Generator, context: FaultContext = FaultContext()) -> np.ndarray:
    """Run the enabled matte faults (:func:`enabled_matte_faults`, in that order).

    Args:
        matte: ``(V, H, W)`` or ``(H, W)`` in [0, 1].
        config: the faults.
        rng: the draws, shared by the faults in order.
        context: what the faults need besides the matte (:class:`FaultContext`).

    Returns:
        float32 in [0, 1], ``matte``'s shape.

    Raises:
        ConfigError: a fault's context is missing.
    """
    single = matte.ndim == 2
    out = np.asarray(matte, dtype=np.float32)[None] if single else np.asarray(matte, dtype=np.float32)
    for _, fault in enabled_matte_faults(config):
        out = fault(out, context, rng)
    out = np.clip(out, 0.0, 1.0).astype(np.float32)
    return out[0] if single else out


# ----------------------------------------------------------------------- frame faults
def apply_frame_faults(rgb: np.ndarray, config: MatteFaultConfig, rng: np.random.Generator, context: FaultContext) -> np.ndarray:
    """Physical faults on the rendered RGB before background subtraction: shadow darkening of
    the background (needs context cameras, feet, matte), moving background (needs context
    plate and matte: the person stays, the background moves), exposure change (the whole
    frame; the plate stays as it was taken).

    Args:
        rgb: ``(V, H, W, 3)`` uint8.
        config: the faults.
        rng: the draws (shifts, then the gain).
        context: ``cameras``, ``feet``, ``matte`` ``(V, H, W)`` in [0, 1], ``plate`` ``(V, H, W, 3)`` uint8.

    Returns:
        ``(V, H, W, 3)`` uint8.

    Raises:
        ConfigError: a fault's context is missing.
    """
    out = rgb.copy()
    c = config
    if c.shadow.darkness > 0:
        mask = shadow_mask(_need(context, "cameras", "shadow"), _need(context, "feet", "shadow"), c.shadow, rgb.shape[1:3])
        keep = 1.0 - np.float32(c.shadow.darkness) * mask * (1.0 - _need(context, "matte", "shadow"))
        out = np.clip(out * keep[..., None], 0, 255).round().astype(np.uint8)
    if c.moving_background.shift_sd > 0:
        plate, matte = _need(context, "plate", "moving_background"), _need(context, "matte", "moving_background")
        moved = np.stack([shift_image(p, dx, dy) for p, (dx, dy) in zip(plate, _shifts(c.moving_background, len(plate), rng))])
        bg = (1.0 - matte)[..., None]
        out = np.clip(out + bg * (moved.astype(np.float32) - plate), 0, 255).round().astype(np.uint8)
    if c.exposure.active:
        out = exposed(out, _frame_gain(c.exposure, rng), c.exposure.offset)
    return out


# ----------------------------------------------------------------------- config files
def _check_holes(holes: HolesConfig, source: str) -> None:
    if not 0 < holes.radius[0] <= holes.radius[1]:
        raise ConfigError(f"{source}: holes.radius must be [min, max] with 0 < min <= max, got {list(holes.radius)}")
    unknown_segments = set(holes.segments) - set(SEGMENTS)
    if unknown_segments:
        raise ConfigError(f"{source}: holes.segments: unknown {sorted(unknown_segments)}; choose from {SEGMENTS}")


def fault_config_from_dict(data: dict[str, Any], source: str = "<dict>") -> MatteFaultConfig:
    """Build a :class:`MatteFaultConfig` from a parsed TOML table (``name`` plus one table per section).

    Args:
        data: the table (``name`` defaults to ``"clean"``; :func:`synthcap.assets.load` gives the file stem).
        source: where it came from, for error messages.

    Returns:
        The validated config.

    Raises:
        ConfigError: an unknown key or section, a value out of its bounds, bad hole radii or
            an unknown segment; the message names ``source``.
    """
    config = from_table(MatteFaultConfig, data, source)
    _check_holes(config.holes, source)
    return config


def available_fault_presets() -> tuple[str, ...]:
    """Names of the shipped presets in ``sim_assets/vision`` (``clean``, ``studio``, ``harsh``, ...)."""
    return tuple(assets.shipped("vision"))


def preset_from_table(data: dict[str, Any], path: Path) -> MatteFaultConfig:
    """The ``"vision"`` parser of :mod:`synthcap.assets`: :func:`fault_config_from_dict` of the
    file's parsed table ``data`` (its ``name`` defaulted to the file stem by the loader), with ``path`` named in messages;
    ConfigError as there."""
    return fault_config_from_dict(data, str(path))


def load_fault_config(name_or_path: str | Path) -> MatteFaultConfig:
    """A matte fault preset, through :func:`synthcap.assets.load`.

    Args:
        name_or_path: a shipped preset name (``clean``, ``studio``, ``harsh``: ``sim_assets/vision``)
            or the path of a ``.toml`` file.

    Returns:
        The validated :class:`MatteFaultConfig`.

    Raises:
        ConfigError: an unknown preset name, a missing or malformed file, or an invalid table.
    """
    return assets.load("vision", name_or_path)
