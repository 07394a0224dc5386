"""Multi-channel probabilistic visual hull (paper Sec. 3.3, Eq. 4-8) in torch.

For every fine sample ``x`` of the grid (:class:`~synthcap.vision.voxel_grid.VoxelGrid`)
and every image channel ``c``:

    p(x, c) = prod over views v of I_v,c(pi_v(x))                         (Eq. 4-7)

where ``pi_v`` is camera v's projection *including* its k1 distortion
(:meth:`synthcap.cameras.CameraArray.project`) and ``I_v,c`` is sampled bilinearly between
pixel centres (pixel-centre convention; coordinates clamped to ``[0, W-1] x [0, H-1]``, so
a sample in the outer half pixel takes the edge pixel's value). The fine samples are then
pooled into output voxels by the grid's Gaussian weights (Eq. 8 and the text after it).

**Views that do not see a sample** (it projects outside ``[-0.5, W-0.5) x [-0.5, H-0.5)``
or lies behind the camera) follow :class:`OutsideRule`, never an implicit zero:

- ``mode="ignore"`` (default): the view abstains (factor 1), so the hull is bounded by the
  views that do see the sample; a sample seen by fewer than ``min_views`` views is empty
  (0), since too few views cannot carve it.
- ``mode="empty"``: the view votes empty (factor 0): only samples seen by every view can
  be occupied (the classical hull of a volume inside all fields of view).

**Culling** (exact, ``cull=True``): the fine grid is cut into blocks, grouped into parents;
parents, then the blocks of the surviving parents, are skipped (all their samples are 0 in
every channel) when some view provably gives 0 to all their samples: the samples lie in a
ball whose image is bounded by a disc (pinhole bound, widened by the distortion's
magnification), and the disc's pixels (plus the bilinear neighbours) are all inside the
image and 0 in every channel, tested in O(1) per block and view on window sums of
8 x 8-pixel cell sums. In ``"ignore"`` mode a block that fewer than ``min_views`` views can
see is skipped too. Skipped samples are exactly ones the dense computation sets to 0, so
culling changes speed only (images must be non-negative, as probabilities are).

**Engines**: ``engine="lattice"`` (the default, :mod:`synthcap.vision.pvh_lattice`) snaps
each grid centre to the fine lattice (by at most half a fine step, a quarter voxel) and
gathers from per-camera tables cached per rig (and shared by the hulls of one camera set in
a process), with its own exact cell culling, channel by channel; its result equals this
module's ``engine="direct"`` computation at the snapped centres (:attr:`PVHResult.centres`;
float tolerance). ``"direct"`` projects every fine sample per frame, at the given centres,
with the block culling above (``cull``).

Tensors: images ``(V, C, H, W)`` or ``(B, V, C, H, W)`` (float32/64; numpy is converted), or
one frame's :class:`~synthcap.vision.pvh_images.HullImages` (channel groups read in place,
checked and summarised once for every hull that reads them); the device and dtype follow the
images. Output occupancy ``(B, C, X, Y, Z)`` indexed along world x, y, z (see
:class:`~synthcap.vision.voxel_grid.VoxelGrid`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, Sequence

import numpy as np
import torch
import torch.nn.functional as F

from synthcap.cameras.model import MIN_DEPTH, Camera, CameraArray
from synthcap.errors import ConfigError, InputFormatError
from synthcap.vision.pvh_images import HullImages
from synthcap.vision.pvh_lattice import LatticeEngine
from synthcap.vision.voxel_grid import VoxelGrid

OutsideMode = Literal["ignore", "empty"]
Engine = Literal["lattice", "direct"]
# Culling sums pixels in cells of CULL_CELL x CULL_CELL pixels, then over windows of up to
# MAX_CULL_WINDOW cells per axis; blocks whose image disc is wider are always evaluated.
CULL_CELL = 8
MAX_CULL_WINDOW = 16


@dataclass(frozen=True)
class OutsideRule:
    """The factor of a view for a sample it does not see; see the module docstring.

    mode: ``"ignore"`` (factor 1, and at least ``min_views`` views must see the sample)
        or ``"empty"`` (factor 0; ``min_views`` is not used).
    min_views: views that must see a sample for it to be occupied (``"ignore"`` only).
    """

    mode: OutsideMode = "ignore"
    min_views: int = 2

    def __post_init__(self) -> None:
        if self.mode not in ("ignore", "empty"):
            raise ConfigError(f"OutsideRule.mode: expected 'ignore' or 'empty', got {self.mode!r}")
        if not isinstance(self.min_views, (int, np.integer)) or self.min_views < 1:
            raise ConfigError(f"OutsideRule.min_views: expected a positive integer, got {self.min_views!r}")


@dataclass
class PVHResult:
    """occupancy: ``(B, C, X, Y, Z)`` in [0, 1] for [0, 1] images; centres: ``(B, 3)`` world
    metres (the grid centre actually used for each frame: snapped to the fine lattice by the
    default engine); evaluated_fraction: share of fine blocks (lattice cells) evaluated (the
    rest were culled as provably empty; the lattice engine counts (cell, channel) pairs)."""

    occupancy: torch.Tensor
    centres: torch.Tensor
    grid: VoxelGrid
    evaluated_fraction: float


class _Constants:
    """Grid and camera constants on one device / dtype."""

    def __init__(self, grid: VoxelGrid, cams: CameraArray, device: torch.device, dtype: torch.dtype):
        as_t = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float64), dtype=dtype, device=device)  # noqa: E731
        block_centres, inner = grid.fine_offsets_by_block()
        self.block_centres = as_t(block_centres)
        parent_centres, children = grid.parents()
        self.parent_centres = as_t(parent_centres)
        self.children = torch.as_tensor(children, device=device)
        gx, gy, gz = grid.block_grid
        self.block_coords = torch.as_tensor(
            np.stack(np.meshgrid(np.arange(gx), np.arange(gy), np.arange(gz), indexing="ij"), -1).reshape(-1, 3),
            device=device,
        )
        self.inner = as_t(inner)
        self.pool = [as_t(grid.pooling_matrix(k)) for k in range(3)]
        self.R = as_t(cams.R)
        self.t = as_t(cams.t)
        self.focal = as_t(np.maximum(cams.fx, cams.fy))[:, None]
        self.k1 = as_t(cams.k1)[:, None]
        self.voxel_offsets = as_t(grid.voxel_offsets().reshape(-1, 3))


class ProbabilisticVisualHull:
    """PVH of one camera set on one grid; call it on images and grid centres.

    Args:
        cameras: the views, in the order of the images' view axis; their ``width, height``
            must equal the images'.
        grid: volume geometry and pooling.
        outside: rule for samples a view does not see.
        cull: skip provably empty blocks (exact; see the module docstring).
        chunk: frames the direct engine processes together (small batches are faster on
            CPU; raise it on GPU); the lattice engine takes one frame at a time.
        engine: ``"lattice"`` (default): centres snapped to the fine lattice, cached gather
            tables and cell culling per channel (:mod:`synthcap.vision.pvh_lattice`; always
            culls, exact);
            ``"direct"``: grids at the given centres, projection per frame, ``cull`` as set.
    """

    def __init__(
        self,
        cameras: Sequence[Camera] | CameraArray,
        grid: VoxelGrid = VoxelGrid(),
        outside: OutsideRule = OutsideRule(),
        cull: bool = True,
        chunk: int = 2,
        engine: Engine = "lattice",
    ):
        if engine not in ("lattice", "direct"):
            raise ConfigError(f"ProbabilisticVisualHull.engine: expected 'lattice' or 'direct', got {engine!r}")
        if not isinstance(chunk, (int, np.integer)) or chunk < 1:
            raise ConfigError(f"ProbabilisticVisualHull.chunk: expected a positive integer, got {chunk!r}")
        self.chunk = int(chunk)
        self.cameras = cameras if isinstance(cameras, CameraArray) else CameraArray.from_cameras(list(cameras))
        if len(set(zip(self.cameras.width.tolist(), self.cameras.height.tolist()))) != 1:
            raise ConfigError("PVH cameras must share one image size (resize the images and cameras alike)")
        self.width, self.height = int(self.cameras.width[0]), int(self.cameras.height[0])
        self.grid, self.outside, self.cull = grid, outside, cull
        self.radius = grid.block_radius()
        self.parent_radius = grid.block_radius(grid.parent)
        self._constants: dict[tuple[torch.device, torch.dtype], _Constants] = {}
        self.engine = engine if min(self.width, self.height) >= 2 else "direct"  # bilinear needs 2 x 2 pixels
        self._lattice = LatticeEngine.shared(self.cameras, grid, outside.mode, outside.min_views) if self.engine == "lattice" else None

    @property
    def num_views(self) -> int:
        """The number ``V`` of cameras."""
        return len(self.cameras)

    def _const(self, like: torch.Tensor) -> _Constants:
        key = (like.device, like.dtype)
        if key not in self._constants:
            self._constants[key] = _Constants(self.grid, self.cameras, like.device, like.dtype)
        return self._constants[key]

    # ------------------------------------------------------------------ inputs
    def _frames(self, images: HullImages | torch.Tensor | np.ndarray) -> list[HullImages]:
        """The frames of ``images`` (one :class:`HullImages`, ``(V, C, H, W)`` or ``(B, V, C, H, W)``),
        checked (shape here, values in :class:`HullImages`)."""
        V, H, W = self.num_views, self.height, self.width
        if isinstance(images, HullImages):
            frames = [images]
        else:
            images = torch.as_tensor(images)
            if images.dim() == 4:
                images = images[None]
            if images.dim() != 5:
                raise InputFormatError(f"PVH images: expected (V, C, H, W) or (B, V, C, H, W) with V={V}, H={H}, W={W}, "
                                       f"got shape {tuple(images.shape)}")
            frames = [HullImages([frame]) for frame in images] if images.shape[1] == V and images.shape[3:] == (H, W) else []
        if not frames or frames[0].num_views != V or frames[0].size != (W, H):
            got = tuple(images.shape) if not isinstance(images, HullImages) else (images.num_views, images.num_channels,
                                                                                  *images.size[::-1])
            raise InputFormatError(f"PVH images: expected (V, C, H, W) or (B, V, C, H, W) with V={V}, H={H}, W={W}, "
                                   f"got shape {got}")
        return frames

    @staticmethod
    def _centres(centres: torch.Tensor | np.ndarray, frames: list[HullImages]) -> torch.Tensor:
        like = frames[0]
        c = torch.as_tensor(centres, dtype=like.dtype, device=like.device)
        if c.dim() == 1:
            c = c[None]
        if c.dim() != 2 or c.shape[1] != 3 or c.shape[0] not in (1, len(frames)):
            raise InputFormatError(f"PVH centres: expected (3,) or (B, 3) with B={len(frames)}, got {tuple(c.shape)}")
        if not bool(torch.isfinite(c).all()):
            raise InputFormatError(f"PVH centres: expected finite world coordinates (m), got {c.tolist()}")
        return c.expand(len(frames), 3).contiguous()

    # ------------------------------------------------------------------ forward
    def __call__(self, images: HullImages | torch.Tensor | np.ndarray, centres: torch.Tensor | np.ndarray) -> PVHResult:
        """PVH of ``images`` (:class:`~synthcap.vision.pvh_images.HullImages` of one frame,
        ``(V, C, H, W)`` or ``(B, V, C, H, W)``) for grids centred at ``centres`` ((3,) or
        (B, 3), world m)."""
        frames = self._frames(images)
        centres = self._centres(centres, frames)
        if self._lattice is not None:
            occupancy, snapped, evaluated = self._lattice(frames, centres)
            return PVHResult(occupancy, snapped, self.grid, evaluated)
        images = torch.stack([f.dense() for f in frames])
        k = self._const(images)
        volumes, evaluated = [], 0
        # Small batches keep every intermediate tensor small; large ones cost page faults on CPU.
        for start in range(0, images.shape[0], self.chunk):
            part, at = images[start : start + self.chunk], centres[start : start + self.chunk]
            nb = k.block_centres.shape[0]
            ids = self._active_blocks(part, at, k) if self.cull else torch.arange(nb, device=part.device).expand(len(part), nb)
            volumes.append(self._volume(part, at, ids, k))
            evaluated += int((ids < nb).sum())
        occupancy = torch.cat(volumes)
        return PVHResult(occupancy, centres, self.grid, evaluated / (images.shape[0] * k.block_centres.shape[0]))

    def _sample(self, images: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """Eq. 4-7 at world ``points (B, P, 3)``: ``(B, C, P)``, with the outside rule."""
        B, V, C, H, W = images.shape
        P = points.shape[1]
        proj = self.cameras.project(points.reshape(-1, 3))
        pix = proj.pixels.reshape(V, B, P, 2).transpose(0, 1)
        scale = torch.tensor([2.0 / W, 2.0 / H], dtype=images.dtype, device=images.device)
        coords = (pix + 0.5) * scale - 1.0  # align_corners=False: -1 is the image's left edge
        values = F.grid_sample(
            images.reshape(B * V, C, H, W), coords.reshape(B * V, 1, P, 2),
            mode="bilinear", padding_mode="border", align_corners=False,
        ).reshape(B, V, C, P)
        seen = proj.in_image.reshape(V, B, P).transpose(0, 1)[:, :, None]
        if self.outside.mode == "empty":
            return torch.where(seen, values, 0.0).prod(dim=1)
        product = torch.where(seen, values, 1.0).prod(dim=1)
        return product * (seen.sum(dim=1) >= self.outside.min_views)

    def _volume(self, images: torch.Tensor, centres: torch.Tensor, ids: torch.Tensor, k: _Constants) -> torch.Tensor:
        """Output volumes ``(B, C, X, Y, Z)`` from the fine samples of blocks ``ids (B, K)``
        (index ``Nb`` = padding); all other fine samples are 0. Only the box of blocks that
        holds the evaluated ones is assembled and pooled (the rest contributes 0)."""
        B, C = images.shape[0], images.shape[2]
        nb, m, b = k.block_centres.shape[0], k.inner.shape[0], self.grid.block
        real = ids < nb
        if not bool(real.any()):
            return images.new_zeros(B, C, *self.grid.shape)
        used = ids.clamp(max=nb - 1)
        points = centres[:, None, None] + k.block_centres[used][:, :, None] + k.inner
        values = self._sample(images, points.reshape(B, -1, 3)).reshape(B, C, -1, m)
        coords = k.block_coords[used]  # (B, K, 3)
        lo = coords[real].amin(0)
        extent = coords[real].amax(0) - lo + 1
        local = ((coords - lo) * torch.stack([extent[1] * extent[2], extent[2], torch.ones_like(extent[2])])).sum(-1)
        slots = int(extent.prod())
        blocks = values.new_zeros(B, slots + 1, C, m)
        blocks[torch.arange(B, device=ids.device)[:, None], torch.where(real, local, slots)] = values.permute(0, 2, 1, 3)
        hx, hy, hz = extent.tolist()
        fine = blocks[:, :slots].reshape(B, hx, hy, hz, C, b, b, b).permute(0, 4, 1, 5, 2, 6, 3, 7)
        fine = fine.reshape(B, C, hx * b, hy * b, hz * b)
        (x0, y0, z0), (x1, y1, z1) = (lo * b).tolist(), ((lo + extent) * b).tolist()
        wx, wy, wz = k.pool
        out = torch.matmul(fine, wz[:, z0:z1].T)  # separable pooling, (B, C, fx, fy, Z)
        out = torch.einsum("jy,bcxyz->bcxjz", wy[:, y0:y1], out)
        return torch.einsum("ix,bcxjz->bcijz", wx[:, x0:x1], out)

    # ------------------------------------------------------------------ culling
    def _active_blocks(self, images: torch.Tensor, centres: torch.Tensor, k: _Constants) -> torch.Tensor:
        """``(B, K)`` indices of the blocks to evaluate, padded with ``Nb``: parents first,
        then the blocks of the parents that may be occupied."""
        nb, n_parents = k.block_centres.shape[0], k.parent_centres.shape[0]
        sums = self._cell_sums(images)
        parents = self._may_be_occupied(images.shape, sums, centres[:, None] + k.parent_centres, self.parent_radius, k)
        parent_ids = _compact(parents, n_parents)
        blocks = k.children[parent_ids.clamp(max=n_parents - 1)].flatten(1)  # (B, K1 * P^3)
        real = (parent_ids < n_parents).repeat_interleave(k.children.shape[1], dim=1)
        active = self._may_be_occupied(images.shape, sums, centres[:, None] + k.block_centres[blocks], self.radius, k)
        width = blocks.shape[1]
        keep = _compact(active & real, width)  # positions into ``blocks``, padded with ``width``
        return torch.where(keep < width, torch.gather(blocks, 1, keep.clamp(max=width - 1)), nb)

    def _may_be_occupied(
        self, shape: torch.Size, sums: torch.Tensor, points: torch.Tensor, radius: float, k: _Constants
    ) -> torch.Tensor:
        """``(B, N)``: False where every sample within ``radius`` of ``points (B, N, 3)`` is
        provably 0 in every channel (see the module docstring), True otherwise."""
        B, V, C, H, W = shape
        N = points.shape[1]
        lo, hi, valid = self._discs(points.reshape(-1, 3), radius, k)  # (V, B*N, 2) pixel ranges of bilinear taps
        size = torch.tensor([W, H], device=points.device)
        outside_all = valid & ((hi < 0) | (lo > size - 1)).any(-1)
        if self.outside.mode == "empty":
            lo, hi = torch.maximum(lo, torch.zeros_like(lo)), torch.minimum(hi, size - 1)
            testable = valid & ~outside_all
        else:
            testable = valid & (lo >= 0).all(-1) & (hi <= size - 1).all(-1)
        cells = (hi // CULL_CELL - lo // CULL_CELL + 1).amax(-1)  # (V, B*N) cells per axis
        windows = torch.where(testable, cells, 0).amax(1).clamp(1, MAX_CULL_WINDOW)  # per view
        testable &= cells <= windows[:, None]
        zero = self._window_sums(sums, shape, lo, windows.tolist()) == 0  # (B, V, N)
        zero &= testable.reshape(V, B, N).transpose(0, 1)
        if self.outside.mode == "empty":
            zero |= outside_all.reshape(V, B, N).transpose(0, 1)
            return ~zero.any(dim=1)
        may_see = (~outside_all).reshape(V, B, N).sum(0)
        return ~zero.any(dim=1) & (may_see >= self.outside.min_views)

    def _discs(self, points: torch.Tensor, rho: float, k: _Constants) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Pixel index ranges ``lo, hi (V, N, 2)`` (integer, (u, v)) holding every bilinear tap
        of every point within ``rho`` metres of ``points (N, 3)``; ``valid (V, N)`` where the
        bound holds (the ball in front of the camera, inside the monotonic distortion range)."""
        x_cam = torch.einsum("vij,nj->vni", k.R, points) + k.t[:, None]
        z = x_cam[..., 2]
        front = z - rho > MIN_DEPTH
        safe_z = torch.where(front, z, torch.ones_like(z))
        r = torch.sqrt(x_cam[..., 0] ** 2 + x_cam[..., 1] ** 2) / safe_z
        delta = rho * (1.0 + r) / torch.where(front, z - rho, torch.ones_like(z))
        reach2 = (r + delta) ** 2
        # |d x_d / d x| <= max(1 + k1 r^2, 1 + 3 k1 r^2): <= 1 for k1 < 0 while 3 |k1| r^2 < 1.
        magnification = torch.where(k.k1 > 0, 1.0 + 3.0 * k.k1 * reach2, torch.ones_like(reach2))
        monotonic = (k.k1 >= 0) | (3.0 * k.k1.abs() * reach2 < 1.0)
        pix = self.cameras.project(points).pixels
        radius_px = (k.focal * magnification * delta)[..., None]
        lo = torch.floor(pix - radius_px).long()
        hi = torch.floor(pix + radius_px).long() + 1
        return lo, hi, front & monotonic

    @staticmethod
    def _cell_sums(images: torch.Tensor) -> torch.Tensor:
        """Sums over all channels and the pixels of cells of ``CULL_CELL`` pixels: ``(B * V, 1, hl, wl)``."""
        B, V, C, H, W = images.shape
        sums = F.avg_pool2d(images.reshape(B * V, C, H, W), CULL_CELL, CULL_CELL, ceil_mode=True, divisor_override=1)
        return sums.sum(dim=1, keepdim=True)

    @staticmethod
    def _window_sums(sums: torch.Tensor, shape: torch.Size, lo: torch.Tensor, windows: list[int]) -> torch.Tensor:
        """Per frame, view and point, the sum over the ``w x w`` cells (``w = windows[view]``)
        starting at the cell of ``lo (V, B*N, 2)``: ``(B, V, N)``. Sums of non-negative values
        are 0 exactly when every pixel of every channel is 0."""
        B, V = shape[:2]
        hl, wl = sums.shape[-2:]
        per_view = sums.reshape(B, V, hl, wl)
        boxed = []
        for v, w in enumerate(windows):
            padded = F.pad(per_view[:, v, None], (0, w - 1, 0, w - 1))  # no pixels beyond the image
            box = F.avg_pool2d(F.avg_pool2d(padded, (1, w), 1, divisor_override=1), (w, 1), 1, divisor_override=1)
            boxed.append(box.reshape(B, hl * wl))
        start = lo.clamp(min=0) // CULL_CELL
        index = start[..., 1].clamp(max=hl - 1) * wl + start[..., 0].clamp(max=wl - 1)
        index = index.reshape(V, B, -1).transpose(0, 1)
        return torch.gather(torch.stack(boxed, dim=1), 2, index)

    # ------------------------------------------------------------------ diagnostics
    def view_counts(self, centres: torch.Tensor | np.ndarray) -> torch.Tensor:
        """How many views see each output voxel's centre (a diagnostic).

        Args:
            centres: grid centres, ``(3,)`` or ``(B, 3)`` world metres (used as given, not snapped).

        Returns:
            ``(B, X, Y, Z)`` int64 tensor, 0 to V.
        """
        c = torch.as_tensor(centres, dtype=torch.float64)
        c = c[None] if c.dim() == 1 else c
        k = self._const(c)
        points = (c[:, None] + k.voxel_offsets).reshape(-1, 3)
        seen = self.cameras.project(points).in_image.sum(0)
        return seen.reshape(c.shape[0], *self.grid.shape)


def _compact(mask: torch.Tensor, pad: int) -> torch.Tensor:
    """``(B, K)`` column indices of the True entries of ``mask (B, N)``, in order, padded with
    ``pad``; ``K`` is the largest count over rows (at least 1)."""
    count = max(1, int(mask.sum(1).max()))
    order = torch.argsort((~mask).to(torch.uint8), dim=1, stable=True)[:, :count]
    return torch.where(torch.gather(mask, 1, order), order, pad)


def pvh(
    images: torch.Tensor | np.ndarray,
    cameras: Sequence[Camera] | CameraArray,
    centres: torch.Tensor | np.ndarray,
    grid: VoxelGrid = VoxelGrid(),
    outside: OutsideRule = OutsideRule(),
    cull: bool = True,
    engine: Engine = "lattice",
) -> PVHResult:
    """One-off :class:`ProbabilisticVisualHull` call (build the class to reuse constants and tables).

    Args:
        images: ``(V, C, H, W)`` or ``(B, V, C, H, W)`` in [0, 1] (mattes, semantic channels).
        cameras: the ``V`` views at the images' size.
        centres: grid centres, ``(3,)`` or ``(B, 3)`` world metres.
        grid: volume geometry and pooling.
        outside: rule for samples a view does not see.
        cull: skip provably empty blocks (direct engine).
        engine: ``"lattice"`` or ``"direct"``.

    Returns:
        The :class:`PVHResult` (occupancy ``(B, C, X, Y, Z)`` in [0, 1]; the centres used).

    Raises:
        ConfigError: an unknown engine or cameras of different image sizes.
    """
    return ProbabilisticVisualHull(cameras, grid, outside, cull, engine=engine)(images, centres)
