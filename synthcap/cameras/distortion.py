"""Apply (and undo) a camera's k1 radial distortion on rendered images.

MuJoCo renders pinhole images. :func:`distort_image` warps such an image so that a point
rendered at its pinhole pixel ``K x`` moves to the pixel where :meth:`Camera.project`
(with distortion) puts it, i.e. rendered frames agree with the calibration the way real
TotalCapture frames do. Each output pixel is pulled from the pinhole image at the
undistorted position of its ray (``cv2.remap``; pixel-centre convention as in
:mod:`synthcap.cameras.model`). Maps are computed once per camera and cached, since the
renderer calls this every frame. Pixels whose source lies outside the pinhole image are
0 (with barrel distortion, k1 < 0, the corners of the distorted image are such pixels).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Literal

import cv2
import numpy as np

from synthcap.cameras.model import Camera, distort_normalized, undistort_normalized

Interpolation = Literal["linear", "nearest"]
# Maps kept per (direction, intrinsics, size); a rig has a handful of cameras.
MAP_CACHE_SIZE = 64


@lru_cache(maxsize=MAP_CACHE_SIZE)
def _maps(direction: str, fx: float, fy: float, cx: float, cy: float, k1: float, width: int, height: int):
    """Source pixel coordinates ``(map_u, map_v)`` (float32, ``(H, W)``) for every output pixel."""
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    xy = np.stack([(u - cx) / fx, (v - cy) / fy], axis=-1)
    src = undistort_normalized(xy, k1) if direction == "distort" else distort_normalized(xy, k1)
    map_u = (src[..., 0] * fx + cx).astype(np.float32)
    map_v = (src[..., 1] * fy + cy).astype(np.float32)
    map_u.flags.writeable = False
    map_v.flags.writeable = False
    return map_u, map_v


@lru_cache(maxsize=MAP_CACHE_SIZE)
def _nearest_index(direction: str, *key) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integer source indices (row, column) and a validity mask for nearest sampling."""
    map_u, map_v = _maps(direction, *key)
    width, height = key[-2], key[-1]
    col = np.floor(map_u + 0.5).astype(np.intp)
    row = np.floor(map_v + 0.5).astype(np.intp)
    valid = (col >= 0) & (col < width) & (row >= 0) & (row < height)
    return np.where(valid, row, 0), np.where(valid, col, 0), valid


def _remap(image: np.ndarray, camera: Camera, direction: str, interpolation: Interpolation) -> np.ndarray:
    if image.shape[:2] != (camera.height, camera.width):
        raise ValueError(
            f"image of shape {image.shape} does not match camera {camera.name!r} "
            f"({camera.width}x{camera.height}); scale the camera with Camera.scaled first"
        )
    if camera.k1 == 0.0:
        return image.copy()
    key = (camera.fx, camera.fy, camera.cx, camera.cy, camera.k1, camera.width, camera.height)
    if interpolation not in ("linear", "nearest"):
        raise ValueError(f"interpolation must be 'linear' or 'nearest', got {interpolation!r}")
    opencv_dtype = image.dtype in (np.uint8, np.uint16, np.int16, np.float32, np.float64)
    if interpolation == "nearest" and not opencv_dtype:
        row, col, valid = _nearest_index(direction, *key)
        out = image[row, col]
        out[~valid] = 0
        return out
    if not opencv_dtype:
        raise ValueError(f"linear interpolation needs uint8/uint16/int16/float images, got {image.dtype}")
    # cv2.remap is ~6x faster than fancy indexing, also for nearest sampling (labels, depth).
    flag = cv2.INTER_LINEAR if interpolation == "linear" else cv2.INTER_NEAREST
    map_u, map_v = _maps(direction, *key)
    channels = 1 if image.ndim == 2 else image.shape[2]
    chunks = [image] if channels <= 4 else [image[..., i : i + 4] for i in range(0, channels, 4)]
    warped = [
        cv2.remap(np.ascontiguousarray(c), map_u, map_v, flag, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        for c in chunks
    ]
    warped = [w[..., None] if w.ndim == 2 and image.ndim == 3 else w for w in warped]
    return warped[0] if len(warped) == 1 else np.concatenate(warped, axis=-1)


def distort_image(image: np.ndarray, camera: Camera, interpolation: Interpolation = "linear") -> np.ndarray:
    """Warp a pinhole render to the distorted image of ``camera``.

    Args:
        image: ``(H, W)`` or ``(H, W, C)`` pinhole image at the camera's resolution (any number
            of channels).
        camera: the camera, at ``W x H`` (scale it with :meth:`Camera.scaled` first).
        interpolation: ``"linear"`` for RGB and soft mattes (uint8, uint16, int16, float32,
            float64), ``"nearest"`` for label images (any dtype).

    Returns:
        A new array of the shape and dtype of ``image``; pixels whose source lies outside the
        pinhole image are 0; a copy when ``k1 == 0``.

    Raises:
        ValueError: the image size does not match the camera, an unknown ``interpolation``, or
            linear interpolation of a dtype OpenCV cannot remap.
    """
    return _remap(image, camera, "distort", interpolation)


def undistort_image(image: np.ndarray, camera: Camera, interpolation: Interpolation = "linear") -> np.ndarray:
    """Inverse of :func:`distort_image`: a distorted image back to the pinhole image.

    Args:
        image: ``(H, W)`` or ``(H, W, C)`` distorted image at the camera's resolution.
        camera: the camera, at ``W x H``.
        interpolation: as for :func:`distort_image`.

    Returns:
        A new array of the shape and dtype of ``image``.

    Raises:
        ValueError: as for :func:`distort_image`.
    """
    return _remap(image, camera, "undistort", interpolation)
