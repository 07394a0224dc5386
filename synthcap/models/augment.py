"""Training augmentation (Sec. 3.1): a random rotation about the vertical axis, theta in
[0, 2 pi), applied to the PVH volume (about the grid's vertical centre line, bilinear
resampling of each z layer, which equals trilinear for a vertical axis; zero outside) and
to the root-relative joints alike.

Volumes are ``(B, C, X, Y, Z)`` along world x, y, z with equal voxel size on every axis
(:class:`~synthcap.vision.voxel_grid.VoxelGrid`); joints ``(B, J, 3)`` metres, Z up.
A point p of the volume moves to R p, so the volume is resampled at R^T q.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from synthcap.errors import InputFormatError


def vertical_rotations(angles: torch.Tensor) -> torch.Tensor:
    """Rotation matrices about world z (counter-clockwise seen from above).

    Args:
        angles: ``(B,)`` angles in rad.

    Returns:
        ``(B, 3, 3)`` rotations, same dtype and device as ``angles``.
    """
    c, s = torch.cos(angles), torch.sin(angles)
    zero, one = torch.zeros_like(c), torch.ones_like(c)
    return torch.stack([c, -s, zero, s, c, zero, zero, zero, one], dim=-1).view(-1, 3, 3)


def rotate_volume(volume: torch.Tensor, rotations: torch.Tensor) -> torch.Tensor:
    """``(B, C, X, Y, Z)`` volume turned by vertical ``rotations (B, 3, 3)`` about its centre line.

    A vertical rotation keeps every z layer in place, so trilinear resampling is bilinear
    resampling of each layer (half the taps): the layers are stacked as 2D channels.

    Args:
        volume: ``(B, C, X, Y, Z)`` voxels along world x, y, z (equal voxel size on x and y).
        rotations: ``(B, 3, 3)`` rotations about world z (:func:`vertical_rotations`).

    Returns:
        ``(B, C, X, Y, Z)`` the volume resampled at ``R^T q`` (zero outside the grid).

    Raises:
        InputFormatError: wrong shapes, or a rotation that is not about the z axis.
    """
    if volume.dim() != 5 or rotations.shape != (volume.shape[0], 3, 3):
        raise InputFormatError(f"rotate_volume: expected (B, C, X, Y, Z) and (B, 3, 3), got "
                               f"{tuple(volume.shape)}, {tuple(rotations.shape)}")
    b, c, x, y, z = volume.shape
    planar = rotations[:, :2, :2].to(volume.dtype)
    if not torch.allclose(rotations[:, 2].to(volume.dtype), torch.tensor([0.0, 0.0, 1.0], dtype=volume.dtype,
                                                                         device=rotations.device).expand(b, 3)):
        raise InputFormatError("rotate_volume: only rotations about the vertical (z) axis are supported")
    layers = volume.permute(0, 1, 4, 2, 3).reshape(b, c * z, x, y)  # 2D image (H, W) = (X, Y)
    # grid_sample's coordinates are ordered (W, H) = (y, x), each normalised by its half size.
    half = torch.tensor([y, x], dtype=volume.dtype, device=volume.device)
    swap = torch.tensor([[0.0, 1.0], [1.0, 0.0]], dtype=volume.dtype, device=volume.device)
    inverse = swap @ planar.transpose(1, 2) @ swap  # R^T in grid order
    theta = torch.cat([inverse * half[None, None, :] / half[None, :, None], inverse.new_zeros(b, 2, 1)], dim=2)
    grid = F.affine_grid(theta, [b, c * z, x, y], align_corners=False)
    out = F.grid_sample(layers, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
    return out.reshape(b, c, z, x, y).permute(0, 1, 3, 4, 2).contiguous()


def rotate_joints(joints: torch.Tensor, rotations: torch.Tensor) -> torch.Tensor:
    """Root-relative joints turned by per-sample rotations.

    Args:
        joints: ``(B, J, 3)`` root-relative joints, metres, world axes.
        rotations: ``(B, 3, 3)`` rotations (applied as ``R p``).

    Returns:
        ``(B, J, 3)`` rotated joints, dtype of ``joints``.
    """
    return joints @ rotations.to(joints.dtype).transpose(1, 2)


def random_vertical_rotation(
    volume: torch.Tensor, joints: torch.Tensor, generator: torch.Generator | None = None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Volume and joints both turned by one uniform angle in [0, 2 pi) rad per sample.

    Args:
        volume: ``(B, C, X, Y, Z)`` PVH volumes along world x, y, z.
        joints: ``(B, J, 3)`` root-relative target joints, metres.
        generator: the CPU generator the B angles are drawn from (None: torch's global one).

    Returns:
        ``(volume, joints)`` rotated alike, shapes as given.
    """
    angles = torch.rand(volume.shape[0], generator=generator, dtype=torch.float64) * (2 * math.pi)
    rotations = vertical_rotations(angles).to(volume.device)
    return rotate_volume(volume, rotations), rotate_joints(joints, rotations.to(joints.device))
