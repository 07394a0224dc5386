"""The paper's foreground matte (Sec. 3.2): soft occupancy from the thresholded L2 distance
between a frame and a clean plate in HSV, and the clean plate of a real video.

Colour space. Hue is an angle and is meaningless for grey or dark pixels, so the distance
is taken in the HSV *cone*: a pixel ``(H, S, V)`` (H in degrees, S and V in [0, 1]) maps to

    f = (S V cos H, S V sin H, w V)

(``w = value_weight``). Chroma ``S V`` shrinks to 0 for dark pixels, so their noisy hue
does not count, hue wraps around correctly, and the L2 distance of two pixels is at most
``sqrt(4 + w^2)``. A smaller ``w`` down-weights brightness changes, which makes the matte
less sensitive to shadows and exposure but blind to clothing that differs from the
background only in brightness.

Soft threshold. With ``d`` the distance, the occupancy is the logistic
``p = 1 / (1 + exp(-(d - threshold) / softness))`` (``softness -> 0`` gives a hard
threshold). Optional clean-up: a grey-level opening (removes isolated specks up to
``open_radius`` px) then closing (fills pinholes up to ``close_radius`` px), and an
optional Gaussian pre-smoothing of both images (``presmooth`` px, against sensor noise
and compression artefacts of real video).

Inputs are RGB images ``(H, W, 3)``, uint8 (0..255) or float in [0, 1], of any size, or
stacks ``(..., H, W, 3)`` (one matte per image). Output float32 ``(..., H, W)`` in [0, 1].
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import cv2
import numpy as np

from synthcap.errors import ConfigError, InputFormatError

# Frames kept by median_clean_plate before it thins its sample (every other one is dropped).
DEFAULT_PLATE_SAMPLES = 32


@dataclass(frozen=True)
class SubtractionConfig:
    """Parameters of :func:`background_subtraction_matte` (distances in HSV-cone units).

    The defaults suit rendered frames, whose background equals the plate exactly; measured
    on the studio plate with the default clothing, IoU against the ideal matte is 0.90-0.95
    per view (tests/test_matting.py). Real video has sensor noise and compression: raise
    ``threshold`` (about 0.08-0.15) and use ``presmooth`` (about 1 px).
    """

    threshold: float = 0.04
    softness: float = 0.01
    value_weight: float = 1.0
    open_radius: int = 1
    close_radius: int = 1
    presmooth: float = 0.0

    def __post_init__(self) -> None:
        for name in ("threshold", "softness", "value_weight", "presmooth"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value) or value < 0:
                raise ConfigError(f"SubtractionConfig.{name} must be a finite number >= 0, got {value!r}")
        for name in ("open_radius", "close_radius"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 0:
                raise ConfigError(f"SubtractionConfig.{name} must be an integer >= 0, got {value!r}")


def as_float_rgb(image: np.ndarray, what: str = "image") -> np.ndarray:
    """An RGB image as float32 in [0, 1].

    Args:
        image: ``(..., H, W, 3)`` uint8 (0-255) or float in [0, 1] (clipped).
        what: the image's name in error messages.

    Returns:
        ``(..., H, W, 3)`` float32.

    Raises:
        InputFormatError: not RGB, neither uint8 nor float, or non-finite values.
    """
    image = np.asarray(image)
    if image.ndim < 3 or image.shape[-1] != 3:
        raise InputFormatError(f"{what} must be RGB with shape (..., H, W, 3), got {image.shape}")
    if image.dtype == np.uint8:
        return image.astype(np.float32) * np.float32(1.0 / 255.0)
    if not np.issubdtype(image.dtype, np.floating):
        raise InputFormatError(f"{what} must be uint8 or float in [0, 1], got dtype {image.dtype}")
    out = image.astype(np.float32)
    if not np.all(np.isfinite(out)):
        raise InputFormatError(f"{what} has non-finite values")
    return np.clip(out, 0.0, 1.0)


def hsv_cone(rgb: np.ndarray, value_weight: float = 1.0) -> np.ndarray:
    """HSV-cone features (module docstring): chroma cos / sin of the hue, and the weighted value.

    Args:
        rgb: ``(H, W, 3)`` float RGB in [0, 1].
        value_weight: the value channel's weight against the chroma's.

    Returns:
        ``(H, W, 3)`` float32.
    """
    hsv = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.float32), cv2.COLOR_RGB2HSV)
    hue = np.deg2rad(hsv[..., 0])
    chroma = hsv[..., 1] * hsv[..., 2]
    return np.stack([chroma * np.cos(hue), chroma * np.sin(hue), value_weight * hsv[..., 2]], axis=-1)


def _disk(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def morphological_cleanup(matte: np.ndarray, open_radius: int, close_radius: int) -> np.ndarray:
    """Grey-level opening then closing of ``matte`` ``(H, W)`` float32, with disks of
    ``open_radius`` and ``close_radius`` px (0: that step skipped).
    """
    if open_radius > 0:
        matte = cv2.morphologyEx(matte, cv2.MORPH_OPEN, _disk(open_radius))
    if close_radius > 0:
        matte = cv2.morphologyEx(matte, cv2.MORPH_CLOSE, _disk(close_radius))
    return matte


def _single_matte(frame: np.ndarray, plate: np.ndarray, c: SubtractionConfig) -> np.ndarray:
    if c.presmooth > 0:
        frame = cv2.GaussianBlur(frame, (0, 0), c.presmooth)
        plate = cv2.GaussianBlur(plate, (0, 0), c.presmooth)
    diff = hsv_cone(frame, c.value_weight) - hsv_cone(plate, c.value_weight)
    d = np.sqrt(np.einsum("hwc,hwc->hw", diff, diff))
    if c.softness > 0:
        z = np.clip((d - np.float32(c.threshold)) / np.float32(c.softness), -60.0, 60.0)
        matte = (1.0 / (1.0 + np.exp(-z))).astype(np.float32)
    else:
        matte = (d > c.threshold).astype(np.float32)
    return morphological_cleanup(matte, c.open_radius, c.close_radius)


def background_subtraction_matte(
    frame_rgb: np.ndarray,
    clean_plate_rgb: np.ndarray,
    threshold: float | None = None,
    softness: float | None = None,
    config: SubtractionConfig = SubtractionConfig(),
) -> np.ndarray:
    """Soft foreground matte of frames against a clean plate (module docstring).

    Args:
        frame_rgb: ``(..., H, W, 3)`` uint8 or float in [0, 1].
        clean_plate_rgb: ``(H, W, 3)`` or the frames' shape, uint8 or float in [0, 1].
        threshold: overrides ``config.threshold`` (HSV-cone distance).
        softness: overrides ``config.softness`` (0: a hard threshold).
        config: the subtraction's settings.

    Returns:
        ``(..., H, W)`` float32 in [0, 1].

    Raises:
        InputFormatError: the images are not RGB, not uint8 / float, non-finite, or the
            plate's shape does not fit the frames.
    """
    if threshold is not None or softness is not None:
        config = SubtractionConfig(
            threshold if threshold is not None else config.threshold,
            softness if softness is not None else config.softness,
            config.value_weight, config.open_radius, config.close_radius, config.presmooth,
        )
    frame = as_float_rgb(frame_rgb, "frame")
    plate = as_float_rgb(clean_plate_rgb, "clean plate")
    if plate.shape != frame.shape and plate.shape != frame.shape[-3:]:
        raise InputFormatError(f"clean plate has shape {plate.shape}; expected {frame.shape[-3:]} or {frame.shape}")
    lead = frame.shape[:-3]
    frames = frame.reshape((-1,) + frame.shape[-3:])
    plates = np.broadcast_to(plate, frame.shape).reshape(frames.shape)
    out = np.stack([_single_matte(f, p, config) for f, p in zip(frames, plates)])
    return out.reshape(lead + frame.shape[-3:-1])


def median_clean_plate(frames: Iterable[np.ndarray], stride: int = 1, max_samples: int = DEFAULT_PLATE_SAMPLES) -> np.ndarray:
    """Per-pixel median of the frames of a video (a clean plate when the person moves).

    Streams: every ``stride``-th frame is kept, at most ``max_samples`` at a time; when the
    sample is full every other kept frame is dropped and the stride doubles, so the frames
    used stay spread evenly over the whole video without knowing its length (memory:
    ``max_samples`` frames). Deterministic.

    Args:
        frames: ``(H, W, 3)`` frames, any dtype, one shape.
        stride: keep every ``stride``-th frame to begin with (>= 1).
        max_samples: the most frames held (>= 1).

    Returns:
        ``(H, W, 3)`` in the frames' dtype.

    Raises:
        ConfigError: ``stride`` or ``max_samples`` below 1.
        InputFormatError: no frames, a frame not ``(H, W, 3)``, or frames of different shapes.
    """
    if stride < 1 or max_samples < 1:
        raise ConfigError(f"median_clean_plate: stride and max_samples must be >= 1, got {stride}, {max_samples}")
    kept: list[np.ndarray] = []
    shape = None
    for i, frame in enumerate(frames):
        if i % stride:
            continue
        frame = np.asarray(frame)
        if shape is None:
            shape = frame.shape
            if frame.ndim != 3 or frame.shape[-1] != 3:
                raise InputFormatError(f"median_clean_plate: frames must be (H, W, 3), got {frame.shape}")
        elif frame.shape != shape:
            raise InputFormatError(f"median_clean_plate: frame {i} has shape {frame.shape}, expected {shape}")
        kept.append(frame)
        if len(kept) > max_samples:
            kept = kept[::2]
            stride *= 2
    if not kept:
        raise InputFormatError("median_clean_plate: no frames")
    return np.median(np.stack(kept), axis=0).astype(kept[0].dtype)
