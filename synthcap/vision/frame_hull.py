"""The PVH of one frame as every stage computes it (generator, TotalCapture import, inference).

One place decides the grid, the centring and the channel order, so a volume stored by the
generator, one imported from real video and one computed live by ``synthcap infer`` are
the same function of the same images: the volume is centred by
:class:`~synthcap.vision.centring.MatteCentring` on the mattes (not the ground truth), on
:class:`~synthcap.vision.voxel_grid.VoxelGrid` (default 30^3 over 2 m), channels = the
matte then the semantic channels.
"""

from __future__ import annotations

import numpy as np
import torch

from synthcap.vision.centring import MatteCentring
from synthcap.vision.pvh import ProbabilisticVisualHull
from synthcap.vision.pvh_images import HullImages
from synthcap.vision.voxel_grid import VoxelGrid


class FrameHull:
    """Per-frame PVH for one camera set, centred by :class:`MatteCentring`, computed on
    ``device`` (the images are moved there).

    Args:
        cameras: the ``V`` views, at the images' size.
        grid: the volume's grid; None: the default :class:`VoxelGrid`.
        device: the torch device.
    """

    def __init__(self, cameras, grid: VoxelGrid | None = None, device: torch.device | str = "cpu"):
        self.grid = grid if grid is not None else VoxelGrid()
        self.device = torch.device(device)
        self.centring = MatteCentring(cameras)
        self.hull = ProbabilisticVisualHull(cameras, self.grid)

    def __call__(self, mattes: np.ndarray, semantic: np.ndarray | None) -> tuple[torch.Tensor, np.ndarray]:
        """``(V, H, W)`` mattes and ``(V, C, H, W)`` semantic (or None) in [0, 1] -> occupancy
        ``(1 + C, X, Y, Z)`` float32 (on the device) and the centre used ``(3,)`` world metres
        (the hull snaps its centre to the fine lattice: this is the centre it actually used).
        The images are read in place (no copy when they are float32 on the device) and their
        pixel cells summarised once for the centring's hull and this one."""
        groups = [torch.as_tensor(np.asarray(mattes, np.float32), device=self.device)]
        if semantic is not None:
            groups.append(torch.as_tensor(np.asarray(semantic, np.float32), device=self.device))
        images = HullImages(groups)
        centre = self.centring(images.select([0])).centres[0]
        result = self.hull(images, centre)
        return result.occupancy[0], np.asarray(result.centres[0].cpu(), np.float64)

    def of_sample(self, sample) -> tuple[np.ndarray, np.ndarray]:
        """The volume and its centre for ``sample``, a :class:`~synthcap.data.sample.Sample` (what
        take writers store): ``(1 + C, X, Y, Z)`` numpy float32 occupancy and the ``(3,)`` centre,
        world metres.
        """
        volume, centre = self(sample.mattes, sample.semantic)
        return volume.cpu().numpy(), centre
