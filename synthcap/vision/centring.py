"""Where to centre the PVH volume each frame, from the images (not the ground truth).

A coarse matte-only hull over the whole capture volume (default 8 x 4 x 2.5 m from the
floor up, 10 cm voxels, each sampled once at its centre, :class:`OutsideRule` ``"ignore"``
with at least half of the views, minimum 2, seeing a voxel) is thresholded; the largest
26-connected blob (by occupancy mass; the coarse grid sits on its voxel lattice, see the
PVH's snapping) is the performer (smaller blobs are ghosts of the
carving or clutter). Its occupancy-weighted centroid gives the horizontal centre.

The vertical centre is, by default, **fixed** (``z = 1.0`` m): a 2 m cube then spans the
floor to 2 m, so a standing, crouching or lying performer fits and the floor is always the
bottom voxel layer, which keeps the height cue the network can learn from. ``z="centroid"``
uses the blob's weighted centroid instead, ``z="extent"`` the middle of its vertical extent.

Ground-truth centring (:func:`centres_from_roots`) is available as an explicit option for
ablations. World frame Z up, metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
import torch
from scipy import ndimage

from synthcap.cameras.model import Camera, CameraArray
from synthcap.errors import ConfigError
from synthcap.vision.pvh import OutsideRule, ProbabilisticVisualHull
from synthcap.vision.pvh_images import HullImages
from synthcap.vision.voxel_grid import VoxelGrid

VerticalRule = Literal["fixed", "centroid", "extent"]


@dataclass(frozen=True)
class CentringConfig:
    """Coarse-hull centring.

    capture_centre, capture_size: the searched capture volume (world m).
    voxel: coarse voxel edge (m). threshold: occupancy counted as foreground.
    min_views: views that must see a coarse voxel (``None``: half the views, at least 2).
    z: vertical rule (module docstring); z_height: the fixed height (m).
    """

    capture_centre: tuple[float, float, float] = (0.0, 0.0, 1.25)
    capture_size: tuple[float, float, float] = (8.0, 4.0, 2.5)
    voxel: float = 0.1
    threshold: float = 0.5
    min_views: int | None = None
    z: VerticalRule = "fixed"
    z_height: float = 1.0

    def __post_init__(self) -> None:
        if self.z not in ("fixed", "centroid", "extent"):
            raise ConfigError(f"CentringConfig.z: expected 'fixed', 'centroid' or 'extent', got {self.z!r}")
        if not 0.0 < self.threshold < 1.0:
            raise ConfigError(f"CentringConfig.threshold: expected a value in (0, 1), got {self.threshold!r}")
        if not self.voxel > 0:
            raise ConfigError(f"CentringConfig.voxel: expected a positive size in metres, got {self.voxel!r}")


@dataclass
class Centring:
    """centres ``(B, 3)`` world m; found ``(B,)`` whether a blob was found (else the capture
    volume's centre, at the vertical rule's height); blob_voxels ``(B,)`` its size."""

    centres: np.ndarray
    found: np.ndarray
    blob_voxels: np.ndarray


class MatteCentring:
    """Centres of PVH volumes from mattes of ``cameras`` (the largest blob of a coarse hull of
    the capture volume); reuse one per camera set.

    Args:
        cameras: the ``V`` views, all of one image size.
        config: the capture volume (world metres), coarse voxel size, threshold and vertical rule.

    Raises:
        ConfigError: the cameras differ in image size.
    """

    def __init__(self, cameras: Sequence[Camera] | CameraArray, config: CentringConfig = CentringConfig()):
        self.config = config
        cams = cameras if isinstance(cameras, CameraArray) else CameraArray.from_cameras(list(cameras))
        size = np.asarray(config.capture_size, dtype=np.float64)
        resolution = tuple(int(v) for v in np.maximum(np.round(size / config.voxel), 1))
        self.grid = VoxelGrid(resolution, tuple(size), supersample=1, pooling="box", block=4)
        min_views = config.min_views or max(2, -(-len(cams) // 2))
        self.hull = ProbabilisticVisualHull(cams, self.grid, OutsideRule("ignore", min_views))
        self.offsets = self.grid.voxel_offsets()

    def __call__(self, mattes: np.ndarray | torch.Tensor | HullImages) -> Centring:
        """Centres for mattes ``(V, H, W)`` or ``(B, V, H, W)`` in [0, 1], or the one-channel
        :class:`~synthcap.vision.pvh_images.HullImages` of one frame's mattes."""
        if isinstance(mattes, HullImages):
            images = mattes
        else:
            m = torch.as_tensor(mattes)
            images = (m[None] if m.dim() == 3 else m)[:, :, None].float()
        hull = self.hull(images, torch.tensor(self.config.capture_centre, dtype=torch.float64))
        origin = hull.centres[0].cpu().numpy().astype(np.float64)  # the grid centre used (snapped to its lattice)
        results = [self._centre(o, origin) for o in hull.occupancy[:, 0].cpu().numpy()]
        centres, found, sizes = (np.array(r) for r in zip(*results))
        return Centring(centres, found, sizes)

    def _centre(self, occupancy: np.ndarray, origin: np.ndarray) -> tuple[np.ndarray, bool, int]:
        """The centre ``(3,)`` world metres, whether a blob was found and its voxel count, from
        one frame's coarse ``occupancy (X, Y, Z)`` (float32 or float64) of the grid centred at ``origin``."""
        cfg = self.config
        foreground = occupancy > cfg.threshold
        box = _box(foreground)
        if box is None:
            return np.array([*cfg.capture_centre[:2], cfg.z_height if cfg.z == "fixed" else cfg.capture_centre[2]]), False, 0
        # Label within the box of the foreground (the same blobs, in the same raster order).
        blobs, count = ndimage.label(foreground[box], structure=np.ones((3, 3, 3)))
        occupancy = occupancy[box].astype(np.float64)
        mass = np.bincount(blobs.ravel(), weights=occupancy.ravel())[1:]  # per blob: ndimage.sum's own bincount
        blob = blobs == int(np.argmax(mass)) + 1
        w = occupancy[blob]
        points = self.offsets[box][blob] + origin
        centroid = (w[:, None] * points).sum(0) / w.sum()
        if cfg.z == "fixed":
            centroid[2] = cfg.z_height
        elif cfg.z == "extent":
            centroid[2] = 0.5 * (points[:, 2].min() + points[:, 2].max())
        return centroid, True, int(blob.sum())


def _box(mask: np.ndarray) -> tuple[slice, ...] | None:
    """The bounding box of the True voxels of ``mask (X, Y, Z)`` as slices; None if there are none.
    (One pass over the mask for x and y, then one over the columns of that box for z.)"""
    columns = mask.any(axis=2)
    xs, ys = np.flatnonzero(columns.any(axis=1)), np.flatnonzero(columns.any(axis=0))
    if not len(xs):
        return None
    x, y = slice(int(xs[0]), int(xs[-1]) + 1), slice(int(ys[0]), int(ys[-1]) + 1)
    zs = np.flatnonzero(mask[x, y].any(axis=(0, 1)))
    return x, y, slice(int(zs[0]), int(zs[-1]) + 1)


def centres_from_roots(roots: np.ndarray, z: float | None = 1.0) -> np.ndarray:
    """Ground-truth centring (an explicit option): the volume centres at the root joints.

    Args:
        roots: ``(B, 3)`` (or ``(3,)``) root positions, metres, world frame.
        z: the centre height, metres; None keeps the root's height.

    Returns:
        ``(B, 3)`` float64 centres, metres, world frame.
    """
    centres = np.array(roots, dtype=np.float64).reshape(-1, 3)
    if z is not None:
        centres[:, 2] = z
    return centres
