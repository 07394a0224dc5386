"""The PVH of one frame as every stage computes it (generator, TotalCapture import, inference).

One place decides the grid, the centring and the channel order, so a volume stored by the
generator, one imported from real video and one computed live by ``synthcap infer`` are
the same function of the same images: the volume is centred by
:class:`~synthcap.vision.centring.MatteCentring` on the mattes (not the ground truth), on
:class:`~synthcap.vision.voxel_grid.VoxelGrid` (default 30^3 over 2 m), channels = the
matte then the semantic channels.

The images come as float values in [0, 1] or as the take files' bytes (uint8, value = byte /
255, :mod:`synthcap.data.hdf5_take`): bytes need no value check and are converted to float32
only where the hulls sample them (:class:`~synthcap.vision.pvh_images.HullImages`), with the
same volumes and centres as their float32 reading, bit for bit.
"""

from __future__ import annotations

import numpy as np
import torch

from synthcap.errors import InputFormatError
from synthcap.vision.centring import MatteCentring
from synthcap.vision.pvh import ProbabilisticVisualHull
from synthcap.vision.pvh_images import FloatScratch, HullImages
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
        self._scratch = FloatScratch()  # where bytes are converted, frame after frame

    def __call__(self, mattes: np.ndarray, semantic: np.ndarray | None) -> tuple[torch.Tensor, np.ndarray]:
        """``(V, H, W)`` mattes and ``(V, C, H, W)`` semantic (or None) in [0, 1], or both as uint8
        bytes (value = byte / 255) -> occupancy ``(1 + C, X, Y, Z)`` float32 (on the device) and
        the centre used ``(3,)`` world metres (the hull snaps its centre to the fine lattice:
        this is the centre it actually used). The images are read in place (no copy when they
        are float32 or bytes on the device) and their pixel cells summarised once for the
        centring's hull and this one.

        Raises:
            InputFormatError: the mattes are not ``(V, H, W)`` or the semantic channels not
                ``(V, C, H, W)`` at the cameras' views and size, one is bytes and the other
                not, or (float values) a pixel is negative, infinite or NaN.
        """
        images = self.images(mattes, semantic)
        centre = self.centring(images.select([0])).centres[0]
        result = self.hull(images, centre)
        return result.occupancy[0], np.asarray(result.centres[0].cpu(), np.float64)

    def images(self, mattes: np.ndarray, semantic: np.ndarray | None) -> HullImages:
        """The frame's :class:`~synthcap.vision.pvh_images.HullImages` as this hull reads them
        (checked and summarised; bytes converted where sampled in this hull's
        :class:`~synthcap.vision.pvh_images.FloatScratch`), arguments and errors as :meth:`__call__`."""
        return HullImages(self._groups(mattes, semantic), scratch=self._scratch)

    def _groups(self, mattes: np.ndarray, semantic: np.ndarray | None) -> list[torch.Tensor]:
        """The channel groups on the device: the mattes, then the semantic channels, as float32
        values or, both given as uint8, as bytes; shapes and dtypes checked."""
        arrays = [np.asarray(mattes)] + ([] if semantic is None else [np.asarray(semantic)])
        V, (W, H) = self.hull.num_views, (self.hull.width, self.hull.height)
        for name, a, shape in zip(("mattes", "semantic"), arrays, ((V, H, W), (V, None, H, W))):
            if a.ndim != len(shape) or any(n is not None and n != m for n, m in zip(shape, a.shape)):
                want = "(V, H, W)" if name == "mattes" else "(V, C, H, W)"
                raise InputFormatError(f"FrameHull: {name} must be {want} with V={V}, H={H}, W={W} (the cameras'), got "
                                       f"shape {a.shape} ({a.dtype})")
        quantised = [a.dtype == np.uint8 for a in arrays]
        if any(quantised) and not all(quantised):
            raise InputFormatError(f"FrameHull: mattes {arrays[0].dtype} and semantic {arrays[1].dtype}: give both as "
                                   f"uint8 bytes (255 x value, as take files store them) or both as float values in [0, 1]")
        kind = None if all(quantised) else np.float32
        return [torch.as_tensor(np.asarray(a, kind), device=self.device) for a in arrays]

    def of_sample(self, sample) -> tuple[np.ndarray, np.ndarray]:
        """The volume and its centre for ``sample``, a :class:`~synthcap.data.sample.Sample` (what
        take writers store): ``(1 + C, X, Y, Z)`` numpy float32 occupancy and the ``(3,)`` centre,
        world metres.
        """
        volume, centre = self(sample.mattes, sample.semantic)
        return volume.cpu().numpy(), centre
