"""Whether the views support a joint: the visual hull's occupancy around an estimated joint.

The PVH (Eq. 7) is a product over the views, so what the mattes lack the hull lacks: a matte
hole or an out-of-frame crop removes the limb it covers. A view missing or blank (its matte 0
everywhere) empties the performer but not the whole volume: the PVH's views abstain where
they do not see a sample, so what the blank view does not see and two others do stays (on a
generated 160 x 120 walk, human36m rig, a fifth to a third of the occupancy, supports of 0.6
and more at the true joints placed on its centroid). Such a frame is therefore judged by its
mattes (:func:`views_with_foreground`, the ``views`` of :func:`hull_support`). A joint
estimated from such a volume is not supported by the images, and :func:`hull_support`
measures that:

- the estimate (``(J, 3)`` joints in the volume's frame, e.g. a convnet's root-relative
  output) is first moved by one translation, the one that puts the mean of its joints on the
  occupancy-weighted centroid of the volume (the convnet predicts joints relative to the
  root, whose place in the volume is unknown; on synthetic takes the centroid rule places
  the true root within 1 cm horizontally and 1.3 cm vertically, sd);
- a joint's **support** is the largest matte occupancy within one voxel of it (the 3 x 3 x 3
  voxels around the one it falls in; 0 outside the grid, in an empty volume and in a frame
  with a view whose matte shows no foreground). At the true
  joints of a clean 480 x 270 synthetic walk (studio faults) the hands keep at least 0.12
  and the forearms 0.31, the other joints 0.46 or more (a hand is thinner than a voxel).

:func:`vision_trust`: valid where the support is at least :data:`SUPPORT_THRESHOLD` (0.1:
no true joint of that take below it; with its right forearm and hand faded out of every
matte, the right hand below it in every frame and the left hand in 1 of 8, the centroid having
moved), confidence = the support. Vectorised over frames and joints (torch).

:func:`point_hull` is the same test at known points from the mattes themselves (the env's
flags at the true joints): a point is in the hull when at least ``min_views`` views see it
and every view that sees it shows foreground within a pixel of its projection.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from synthcap.cameras.model import Camera, CameraArray
from synthcap.validity import JointTrust
from synthcap.vision.pvh_images import BYTE_SCALE
from synthcap.vision.voxel_grid import VoxelGrid

SUPPORT_THRESHOLD = 0.1
FOREGROUND = 0.5  # a matte value counted as foreground by point_hull


_NEIGHBOURS = np.stack(np.meshgrid(*[np.arange(-1, 2)] * 3, indexing="ij"), -1).reshape(-1, 3)  # (27, 3)


def views_with_foreground(mattes: np.ndarray) -> np.ndarray:
    """``(..., V)`` bool: the views of ``mattes`` ``(..., V, H, W)`` in [0, 1] (or a take file's
    uint8 bytes, value = byte / 255) that show any foreground (a value >= :data:`FOREGROUND`).
    """
    m = np.asarray(mattes)
    top = m.reshape(m.shape[:-2] + (-1,)).max(axis=-1)
    if m.dtype == np.uint8:  # the largest byte's value, as the take's float32 reading gives it
        return top.astype(np.float32) * BYTE_SCALE >= FOREGROUND
    return top.astype(np.float32) >= FOREGROUND


def hull_support(occupancy: torch.Tensor | np.ndarray, joints: torch.Tensor | np.ndarray,
                 grid: VoxelGrid | None = None, views: np.ndarray | None = None) -> np.ndarray:
    """Support of estimated joints by their volumes: the largest occupancy in the 3 x 3 x 3
    voxels around each joint, the joints placed so that their mean sits at the volume's centroid.

    Args:
        occupancy: ``(B, X, Y, Z)`` matte-channel occupancy of each frame's PVH.
        joints: ``(B, J, 3)`` metres, in the volume's frame up to a translation (the
            convnet's root-relative joints), world axes.
        grid: the volumes' grid (default :class:`~synthcap.vision.voxel_grid.VoxelGrid`).
        views: ``(B, V)`` bool, the views whose mattes made the volume and show foreground
            (:func:`views_with_foreground`); a frame with one that does not supports nothing.
            None: not checked.

    Returns:
        ``(B, J)`` float32 in [0, 1] (0 for an empty volume).

    Raises:
        ValueError: the shapes do not match ``(B, *grid.shape)`` and ``(B, J, 3)``.
    """
    grid = grid if grid is not None else VoxelGrid()
    occ = torch.as_tensor(occupancy).detach().cpu().float()
    pts = torch.as_tensor(joints).detach().cpu().double()
    if occ.dim() != 4 or pts.dim() != 3 or len(occ) != len(pts) or tuple(occ.shape[1:]) != tuple(grid.shape):
        raise ValueError(f"hull_support: occupancy {tuple(occ.shape)} and joints {tuple(pts.shape)} must be "
                         f"(B, {grid.shape}) and (B, J, 3)")
    flat = occ.reshape(len(occ), -1).double()
    mass = flat.sum(1, keepdim=True)
    centroid = (flat @ torch.as_tensor(grid.voxel_offsets().reshape(-1, 3))) / mass.clamp_min(1e-12)  # (B, 3)
    placed = pts + (centroid - pts.mean(1))[:, None]
    size, voxel = torch.as_tensor(np.asarray(grid.size, np.float64)), torch.as_tensor(grid.voxel_size)
    index = torch.floor((placed + size / 2) / voxel).long()[:, :, None] + torch.as_tensor(_NEIGHBOURS)  # (B, J, 27, 3)
    shape = torch.as_tensor(grid.shape)
    inside = ((index >= 0) & (index < shape)).all(-1) & (mass > 0)[:, :, None]
    index = torch.minimum(index.clamp_min(0), shape - 1)
    frames = torch.arange(len(occ))[:, None, None]
    values = torch.where(inside, occ[frames, index[..., 0], index[..., 1], index[..., 2]], torch.zeros(()))
    support = values.amax(-1).clamp(0.0, 1.0).numpy().astype(np.float32)
    if views is not None:
        support[~np.asarray(views, bool).all(axis=-1)] = 0.0
    return support


def vision_trust(support: np.ndarray, threshold: float = SUPPORT_THRESHOLD) -> JointTrust:
    """The trust of joints whose :func:`hull_support` is ``support`` ``(B, J)``: valid where the
    support reaches ``threshold``, confidence the support itself.
    """
    support = np.asarray(support, np.float32)
    return JointTrust(support >= threshold, support)


def point_hull(mattes: np.ndarray, cameras: Sequence[Camera] | CameraArray, points: np.ndarray,
               min_views: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """Whether world points lie in the visual hull of the mattes.

    Args:
        mattes: ``(V, H, W)`` in [0, 1].
        cameras: the ``V`` cameras at the mattes' size.
        points: ``(J, 3)`` world positions, metres.
        min_views: the fewest views that must see a point.

    Returns:
        ``(inside, count)``: ``(J,)`` bool, in the hull (at least ``min_views`` views see the
        point and every one that does shows foreground, >= :data:`FOREGROUND`, within a pixel
        of its projection), and ``(J,)`` int, the number of views showing it as foreground.
    """
    cams = cameras if isinstance(cameras, CameraArray) else CameraArray.from_cameras(list(cameras))
    mattes = np.asarray(mattes, np.float32)
    proj = cams.project(np.asarray(points, np.float64))                                # (V, J, ...)
    v, h, w = mattes.shape
    pixel = np.rint(np.where(proj.in_image[..., None], proj.pixels, 0.0)).astype(np.int64)  # (V, J, 2)
    step = np.array([(dx, dy) for dx in (-1, 0, 1) for dy in (-1, 0, 1)])                   # the 3 x 3 pixels
    col = np.clip(pixel[..., None, 0] + step[:, 0], 0, w - 1)
    row = np.clip(pixel[..., None, 1] + step[:, 1], 0, h - 1)
    near = mattes[np.arange(v)[:, None, None], row, col].max(-1)                             # (V, J)
    foreground = (near >= FOREGROUND) & proj.in_image
    seeing = proj.in_image.sum(0)
    return (seeing >= min_views) & (foreground == proj.in_image).all(0), foreground.sum(0)


__all__ = ["FOREGROUND", "SUPPORT_THRESHOLD", "hull_support", "point_hull", "views_with_foreground", "vision_trust"]
