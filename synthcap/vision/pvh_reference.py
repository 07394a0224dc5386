"""Slow, obvious PVH for tests: python loops over fine samples, views and output voxels.

It restates the definition in :mod:`synthcap.vision.pvh` without sharing its code (only the
camera projection): fine sample positions from their index, per-sample bilinear sampling
with clamped pixel coordinates, the outside rule, and explicit 3D Gaussian weights
normalised per output voxel. Use tiny grids (a few voxels per axis).
"""

from __future__ import annotations

import itertools
import math
from typing import Sequence

import numpy as np

from synthcap.cameras.model import Camera
from synthcap.vision.pvh import OutsideRule
from synthcap.vision.voxel_grid import KERNEL_HALF_WIDTH, VoxelGrid


def bilinear(image: np.ndarray, u: float, v: float) -> float:
    """The bilinear value of ``image`` ``(H, W)`` at pixel-centre column ``u`` and row ``v`` (px),
    clamped to the edge pixels.
    """
    H, W = image.shape
    u = min(max(u, 0.0), W - 1.0)
    v = min(max(v, 0.0), H - 1.0)
    u0, v0 = min(int(math.floor(u)), W - 2) if W > 1 else 0, min(int(math.floor(v)), H - 2) if H > 1 else 0
    fu, fv = u - u0, v - v0
    u1, v1 = min(u0 + 1, W - 1), min(v0 + 1, H - 1)
    top = (1 - fu) * image[v0, u0] + fu * image[v0, u1]
    bottom = (1 - fu) * image[v1, u0] + fu * image[v1, u1]
    return float((1 - fv) * top + fv * bottom)


def _sample_value(images: np.ndarray, cameras: Sequence[Camera], point: np.ndarray, rule: OutsideRule) -> np.ndarray:
    """``(C,)`` product over views at one world point."""
    C = images.shape[1]
    product = np.ones(C)
    seen = 0
    for v, cam in enumerate(cameras):
        proj = cam.project(point)
        if not bool(proj.in_image):
            if rule.mode == "empty":
                product[:] = 0.0
            continue
        seen += 1
        u, w = float(proj.pixels[0]), float(proj.pixels[1])
        for c in range(C):
            product[c] *= bilinear(images[v, c], u, w)
    if rule.mode == "ignore" and seen < rule.min_views:
        product[:] = 0.0
    return product


def reference_pvh(
    images: np.ndarray, cameras: Sequence[Camera], centre: np.ndarray, grid: VoxelGrid, outside: OutsideRule
) -> np.ndarray:
    """The PVH of one frame by the definition, point by point in Python loops (the slow
    reference the engines are tested against).

    Args:
        images: ``(V, C, H, W)`` in [0, 1].
        cameras: the ``V`` views at the images' size.
        centre: ``(3,)`` the grid centre, world metres (not snapped).
        grid: the volume's grid.
        outside: the rule for samples a view does not see.

    Returns:
        ``(C, X, Y, Z)`` float64.
    """
    images = np.asarray(images, dtype=np.float64)
    centre = np.asarray(centre, dtype=np.float64)
    C = images.shape[1]
    n = np.array(grid.resolution)
    size = np.array(grid.size)
    a = size / n
    s = grid.supersample
    fine_n = s * (n + 2)  # one output voxel of margin on each side
    fine = np.zeros((C, *fine_n))
    for j in itertools.product(*(range(f) for f in fine_n)):
        # Sub-voxel j covers output voxel floor(j / s) - 1; its centre:
        point = centre - size / 2 + (np.array(j) - s + 0.5) / s * a
        fine[(slice(None), *j)] = _sample_value(images, cameras, point, outside)
    out = np.zeros((C, *n))
    for i in itertools.product(*(range(k) for k in n)):
        total, weight_sum = np.zeros(C), 0.0
        for j in itertools.product(*(range(f) for f in fine_n)):
            d = (np.array(j) - s + 0.5) / s - (np.array(i) + 0.5)  # in output voxels
            if grid.pooling == "gaussian":
                if np.any(np.abs(d) >= KERNEL_HALF_WIDTH):
                    continue
                w = math.exp(-float(d @ d) / (2 * grid.sigma**2))
            else:
                if np.any(np.abs(d) >= 0.5):
                    continue
                w = 1.0
            total += w * fine[(slice(None), *j)]
            weight_sum += w
        out[(slice(None), *i)] = total / weight_sum
    return out
