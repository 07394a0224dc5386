"""Tri-CPM: multi-view triangulation of 2D joint detections with error rejection (paper 4.1).

Per joint the 2D estimate of each view (the strongest peak of its belief map, Eq. 16, here
:func:`strongest_peaks` of :class:`~synthcap.vision.detector2d.Detections2D`) is lifted to
3D by a confidence-weighted DLT. Distortion is removed first: pixels are mapped to
undistorted normalised coordinates with the camera model
(:func:`~synthcap.cameras.model.undistort_normalized`), so the DLT works on the ideal
pinhole ``x_cam = R x_world + t``.

Error rejection ("maximise the number of 2D estimates with the lowest re-projection
error"), RANSAC-like and exhaustive over view *pairs*:

1. candidate views: detected with confidence >= ``min_confidence``;
2. every pair of candidate views gives a hypothesis (two-view DLT);
3. each hypothesis is re-projected (distortion included) into every candidate view; views
   within ``threshold_fraction x image height`` pixels are its inliers (0.03: 8.1 px at
   270 rows, 32.4 px at 1080 rows);
4. the hypothesis with the most inliers wins (ties: the lowest sum of inlier errors);
5. the joint is re-triangulated from its inliers (weighted DLT), and the inliers are
   recomputed against that point; ``refine_iterations`` rounds.

A joint is valid when at least ``min_views`` inlier views support it; otherwise its
position is NaN and ``valid`` is False (fewer than two usable views never crash).
Everything is vectorised over points (frames x joints) and pairs.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Sequence

import numpy as np

from synthcap.cameras.model import Camera, CameraArray, undistort_normalized
from synthcap.errors import ConfigError, InputFormatError
from synthcap.vision.detector2d import Detections2D


@dataclass(frozen=True)
class TriangulationConfig:
    """Tri-CPM parameters.

    Attributes:
        threshold_fraction: inlier re-projection threshold as a fraction of each view's
            image height (pixels = fraction x height; 0.03 -> 8.1 px at 480x270).
        min_views: inlier views needed for a valid joint (>= 2).
        min_confidence: detections below this confidence are not used.
        refine_iterations: re-fit / re-classify rounds after the best hypothesis.
        reject_outliers: False gives plain weighted DLT over all candidate views.
    """

    threshold_fraction: float = 0.03
    min_views: int = 2
    min_confidence: float = 0.1
    refine_iterations: int = 2
    reject_outliers: bool = True

    def __post_init__(self) -> None:
        if not self.threshold_fraction > 0:
            raise ConfigError(f"TriangulationConfig.threshold_fraction must be > 0, got {self.threshold_fraction}")
        if self.min_views < 2:
            raise ConfigError(f"TriangulationConfig.min_views must be >= 2, got {self.min_views}")
        if not 0 <= self.min_confidence <= 1:
            raise ConfigError(f"TriangulationConfig.min_confidence must lie in [0, 1], got {self.min_confidence}")
        if self.refine_iterations < 0:
            raise ConfigError(f"TriangulationConfig.refine_iterations must be >= 0, got {self.refine_iterations}")


# Points triangulated per batch: bounds the (pairs x points x views) hypothesis arrays.
CHUNK = 2048
PLAIN_DLT = TriangulationConfig(reject_outliers=False, refine_iterations=0)


@dataclass(frozen=True)
class Triangulation:
    """Triangulated points; leading axes ``...`` as the input points (e.g. ``(T, J)``).

    points: ``(..., 3)`` world metres, NaN where not valid. valid: ``(...)`` bool.
    inliers: ``(V, ...)`` bool, the views used. reprojection_error: ``(V, ...)`` px of
    every view's 2D estimate against the point (NaN where the view had none).
    """

    points: np.ndarray
    valid: np.ndarray
    inliers: np.ndarray
    reprojection_error: np.ndarray

    @property
    def num_inliers(self) -> np.ndarray:
        """``(...)`` int, the number of views used for each point."""
        return self.inliers.sum(axis=0)


def strongest_peaks(detections: Detections2D) -> tuple[np.ndarray, np.ndarray]:
    """Per view and joint the argmax of the belief map (Eq. 16): the detection or a clutter
    peak of the same joint, whichever is more confident.

    Args:
        detections: one frame's 2D detections of V views and J joints (pixels of each view's image).

    Returns:
        ``(pixels, confidence)``: ``(V, J, 2)`` float64 px (u right, v down) and ``(V, J)``
        confidence in 0-1 (0 where nothing was found).
    """
    pixels = np.array(detections.pixels, dtype=np.float64)
    conf = np.where(detections.detected, detections.confidence, 0.0).astype(np.float64)
    for (v, j, u, y), c in zip(detections.clutter, detections.clutter_confidence):
        v, j = int(v), int(j)
        if c > conf[v, j]:
            pixels[v, j] = (u, y)
            conf[v, j] = c
    return pixels, conf


def normalised_rays(cams: CameraArray, pixels: np.ndarray) -> np.ndarray:
    """Undistorted normalised image coordinates of pixels.

    Args:
        cams: the V cameras (intrinsics in px, radial distortion ``k1``).
        pixels: ``(V, N, 2)`` px in each camera's image.

    Returns:
        ``(V, N, 2)`` undistorted normalised coordinates ``(x/z, y/z)`` in the camera frame.
    """
    xd = (pixels[..., 0] - cams.cx[:, None]) / cams.fx[:, None]
    yd = (pixels[..., 1] - cams.cy[:, None]) / cams.fy[:, None]
    xy_d = np.stack([xd, yd], axis=-1)
    return np.stack([undistort_normalized(xy_d[v], float(cams.k1[v])) for v in range(len(cams))])


def dlt(P: np.ndarray, xy: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted linear triangulation.

    Each row pair ``w (x P_3 - P_1), w (y P_3 - P_2)`` is normalised to unit norm so the
    weights alone set each view's influence.

    Args:
        P: ``(..., V, 3, 4)`` normalised projection matrices ``[R | t]``
            (``x_cam = R x_world + t``, metres), broadcast against the points' leading axes.
        xy: ``(..., V, 2)`` undistorted normalised image coordinates.
        weights: ``(..., V)`` non-negative view weights (0 drops a view).

    Returns:
        ``(..., 3)`` world points in metres; NaN where fewer than two views have weight or
        the point is at infinity.
    """
    P3 = P[..., 2, :]
    rows = np.stack([xy[..., 0, None] * P3 - P[..., 0, :], xy[..., 1, None] * P3 - P[..., 1, :]], axis=-2)  # (..., V, 2, 4)
    rows = rows / np.linalg.norm(rows, axis=-1, keepdims=True)
    A = (rows * weights[..., None, None]).reshape(rows.shape[:-3] + (2 * rows.shape[-3], 4))
    _, _, vt = np.linalg.svd(A)
    h = vt[..., -1, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        X = h[..., :3] / h[..., 3:]
    enough = (weights > 0).sum(axis=-1) >= 2
    return np.where((enough & np.isfinite(X).all(axis=-1))[..., None], X, np.nan)


def _reprojection_errors(cams: CameraArray, X: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """Pixel distance ``(V, N)`` between ``X (N, 3)`` projected and ``pixels (V, N, 2)``
    (inf where X is NaN or behind a camera)."""
    safe = np.where(np.isfinite(X), X, 0.0)
    proj = cams.project(safe)
    err = np.linalg.norm(proj.pixels - pixels, axis=-1)
    return np.where(proj.in_front & np.isfinite(X).all(axis=-1)[None], err, np.inf)


class Triangulator:
    """Tri-CPM over a fixed set of cameras (see the module docstring)."""

    def __init__(self, cameras: Sequence[Camera] | CameraArray, config: TriangulationConfig = TriangulationConfig()):
        self.cams = cameras if isinstance(cameras, CameraArray) else CameraArray.from_cameras(list(cameras))
        self.config = config
        self.P = np.concatenate([self.cams.R, self.cams.t[:, :, None]], axis=2)  # (V, 3, 4)
        self.threshold_px = config.threshold_fraction * self.cams.height.astype(np.float64)  # (V,)
        self.pairs = np.array(list(combinations(range(len(self.cams)), 2)), dtype=np.int64).reshape(-1, 2)

    def __call__(self, pixels: np.ndarray, confidence: np.ndarray) -> Triangulation:
        """Triangulate 2D estimates ``pixels (V, ..., 2)`` with ``confidence (V, ...)``
        (a confidence below ``min_confidence`` or a NaN pixel: no estimate in that view)."""
        pixels = np.asarray(pixels, dtype=np.float64)
        confidence = np.asarray(confidence, dtype=np.float64)
        V = len(self.cams)
        if pixels.shape[0] != V or pixels.shape[-1] != 2 or confidence.shape != pixels.shape[:-1]:
            raise InputFormatError(
                f"triangulation: expected pixels (V={V}, ..., 2) and confidence (V, ...), got {pixels.shape} and {confidence.shape}")
        lead = pixels.shape[1:-1]
        px_all, conf_all = pixels.reshape(V, -1, 2), confidence.reshape(V, -1)
        parts = [self._points(px_all[:, s : s + CHUNK], conf_all[:, s : s + CHUNK])
                 for s in range(0, max(px_all.shape[1], 1), CHUNK)]
        X, valid, inliers, err = (np.concatenate(p, axis=a) for p, a in zip(zip(*parts), (0, 0, 1, 1)))
        return Triangulation(X.reshape(lead + (3,)), valid.reshape(lead), inliers.reshape((V,) + lead),
                             err.reshape((V,) + lead))

    def _points(self, px: np.ndarray, conf: np.ndarray) -> tuple[np.ndarray, ...]:
        """Triangulate ``N`` points: ``px (V, N, 2)``, ``conf (V, N)``."""
        usable = (conf >= max(self.config.min_confidence, 1e-12)) & np.isfinite(px).all(axis=-1) & np.isfinite(conf)
        px = np.where(usable[..., None], px, 0.0)
        xy = np.moveaxis(normalised_rays(self.cams, px), 0, 1)  # (N, V, 2)
        weights = np.where(usable, conf, 0.0).T  # (N, V)
        inliers = usable.copy()
        if self.config.reject_outliers and len(self.pairs):
            inliers = self._best_pair_inliers(xy, usable, px)
        X = dlt(self.P, xy, np.where(inliers.T, weights, 0.0))
        for _ in range(self.config.refine_iterations if self.config.reject_outliers else 0):
            err = _reprojection_errors(self.cams, X, px)
            inliers = usable & (err < self.threshold_px[:, None])
            X = dlt(self.P, xy, np.where(inliers.T, weights, 0.0))
        err = _reprojection_errors(self.cams, X, px)
        if self.config.reject_outliers:
            inliers = inliers & (err < self.threshold_px[:, None])
        valid = (inliers.sum(axis=0) >= self.config.min_views) & np.isfinite(X).all(axis=-1)
        X = np.where(valid[:, None], X, np.nan)
        return X, valid, inliers & valid, np.where(usable & np.isfinite(err), err, np.nan)

    def _best_pair_inliers(self, xy: np.ndarray, usable: np.ndarray, px: np.ndarray) -> np.ndarray:
        """``(V, N)`` inliers of the best two-view hypothesis per point."""
        V, N = usable.shape
        a, b = self.pairs[:, 0], self.pairs[:, 1]
        both = usable[a] & usable[b]  # (Q, N)
        Q = len(self.pairs)
        pair_xy = np.moveaxis(xy[:, self.pairs], 1, 0)  # (Q, N, 2 views, 2)
        pair_w = np.repeat(both[..., None], 2, axis=-1).astype(np.float64)
        X = dlt(self.P[self.pairs][:, None], pair_xy, pair_w)  # (Q, N, 3)
        err = _reprojection_errors(self.cams, X.reshape(-1, 3), np.tile(px, (1, Q, 1))).reshape(V, Q, N)
        inl = usable[:, None] & (err < self.threshold_px[:, None, None])
        count = inl.sum(axis=0)  # (Q, N)
        cost = np.where(inl, err, 0.0).sum(axis=0)
        # Most inliers first; among equal counts the smallest error sum (cost < 1e6 px always).
        score = np.where(both, count * 1e6 - cost, -np.inf)
        best = np.argmax(score, axis=0)
        return inl[:, best, np.arange(N)]


def triangulate_detections(detections: Detections2D, cameras: Sequence[Camera] | CameraArray,
                           config: TriangulationConfig = TriangulationConfig()) -> Triangulation:
    """Tri-CPM of one frame: joints triangulated from the strongest peaks of 2D detections.

    Args:
        detections: one frame's detections of V views and J joints (px).
        cameras: the V calibrated cameras, in the detections' view order.
        config: the RANSAC / inlier settings.

    Returns:
        The :class:`Triangulation`: ``points`` ``(J, 3)`` world metres (NaN where not triangulated).
    """
    pixels, conf = strongest_peaks(detections)
    return Triangulator(cameras, config)(pixels, conf)


__all__ = ["PLAIN_DLT", "Triangulation", "TriangulationConfig", "Triangulator", "dlt", "normalised_rays",
           "strongest_peaks", "triangulate_detections"]
