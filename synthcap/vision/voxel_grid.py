"""The PVH's voxel grid: output voxels, the fine sub-voxel grid that approximates the
paper's ~10 mm decimation, and the Gaussian weights that pool fine samples into output voxels.

Frames and units: world frame (Z up, metres). A grid is an axis-aligned box of ``size``
metres centred on a point chosen per frame (see :mod:`synthcap.vision.centring`); its
output voxels are indexed ``[i, j, k]`` along world ``x, y, z``; output voxel ``i`` on an
axis has its centre at ``-size / 2 + (i + 0.5) a`` from the grid centre, ``a = size / n``.

Fine grid (paper Sec. 3.3, Eq. 8 and the "weighted Gaussian filter"): every output voxel
is split into ``s`` sub-voxels per axis (``s = supersample``; the fine step is ``a / s``:
33 mm for the default 67 mm voxels and ``s = 2``, 22 mm for ``s = 3``; the paper's 10 mm
would be ``s = 7``, 43 times the work of ``s = 2``), and the fine grid extends ``s``
sub-voxels beyond the volume on every side, so that each output voxel sees the sub-voxels
of its full ``3 x 3 x 3`` neighbourhood. The value of output voxel ``i`` is the weighted
mean of the fine samples ``j`` of that neighbourhood, with the separable weights

    w(d) = exp(-d^2 / (2 sigma^2)),  d = offset of sample j from voxel i's centre
                                         in output-voxel units (|d| < 1.5),

normalised to sum 1 per output voxel (``pooling="gaussian"``, sigma in output voxels,
default ``1 / (2 sqrt(2 ln 2)) = 0.4247``: a full width at half maximum of one output voxel;
sigma = 0.5 over-smooths thin limbs, the humanoid IoU at s = 2 drops from 0.76 to 0.72),
or the plain mean of the voxel's own ``s^3`` sub-voxels (``pooling="box"``;
with ``s = 1`` that is the value at the voxel centre, a plain hull sampled once per voxel).
The weights factor over axes, so pooling is three small matrix products.

For culling, the fine grid is cut into cubic blocks of ``block`` sub-voxels per axis, and
the blocks are grouped into parents of ``parent`` blocks per axis (the fine grid is padded
with unused samples up to a whole number of parents).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from synthcap.errors import ConfigError
# The grid's config keys (defaults, ranges) live apart, free of numpy, for the command-line parsers.
from synthcap.vision.grid_keys import DEFAULT_RESOLUTION, DEFAULT_SIZE, RESOLUTION_RANGE, SIZE_RANGE

Pooling = Literal["gaussian", "box"]
# Each output voxel pools the sub-voxels of its 3 x 3 x 3 neighbourhood: offsets below 1.5 voxels.
KERNEL_HALF_WIDTH = 1.5
# Gaussian sigma (output voxels) whose full width at half maximum is one voxel.
FWHM_ONE_VOXEL = 1.0 / (2.0 * np.sqrt(2.0 * np.log(2.0)))


def _triple(value: float | tuple[float, ...], what: str, integer: bool) -> tuple:
    values = (value,) * 3 if np.isscalar(value) else tuple(value)
    ok = len(values) == 3 and all(
        isinstance(v, (int, np.integer)) if integer else isinstance(v, (int, float, np.number)) for v in values
    )
    if not ok or not all(np.isfinite(v) and v > 0 for v in values):
        kind = "positive integer" if integer else "positive number"
        raise ConfigError(f"VoxelGrid.{what}: expected a {kind} or three of them, got {value!r}")
    return tuple(int(v) for v in values) if integer else tuple(float(v) for v in values)


@dataclass(frozen=True)
class VoxelGrid:
    """Geometry and pooling of a PVH volume (see the module docstring).

    Attributes:
        resolution: output voxels per axis (an int for a cube, e.g. 16 / 30 / 48, or x, y, z).
        size: edge lengths of the volume in metres (a number or x, y, z).
        supersample: sub-voxels per output voxel and axis (fine step = voxel / supersample).
        pooling: ``"gaussian"`` (paper) or ``"box"``.
        sigma: Gaussian standard deviation in output voxels (``pooling="gaussian"``;
            default: FWHM of one voxel).
        block: culling block edge in sub-voxels (``None``: 2, about one output voxel for s = 2).
        parent: culling parent edge in blocks (two-level culling).
    """

    resolution: int | tuple[int, int, int] = DEFAULT_RESOLUTION
    size: float | tuple[float, float, float] = DEFAULT_SIZE
    supersample: int = 2
    pooling: Pooling = "gaussian"
    sigma: float = FWHM_ONE_VOXEL
    block: int | None = None
    parent: int = 4

    def __post_init__(self) -> None:
        object.__setattr__(self, "resolution", _triple(self.resolution, "resolution", integer=True))
        object.__setattr__(self, "size", _triple(self.size, "size", integer=False))
        if not isinstance(self.supersample, (int, np.integer)) or self.supersample < 1:
            raise ConfigError(f"VoxelGrid.supersample: expected a positive integer, got {self.supersample!r}")
        if self.pooling not in ("gaussian", "box"):
            raise ConfigError(f"VoxelGrid.pooling: expected 'gaussian' or 'box', got {self.pooling!r}")
        if self.pooling == "gaussian" and not (np.isfinite(self.sigma) and self.sigma > 0):
            raise ConfigError(f"VoxelGrid.sigma: expected a positive number of voxels, got {self.sigma!r}")
        block = 2 if self.block is None else self.block
        for name, value in (("block", block), ("parent", self.parent)):
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ConfigError(f"VoxelGrid.{name}: expected a positive integer, got {value!r}")
        object.__setattr__(self, "block", int(block))

    # ------------------------------------------------------------ output voxels
    @property
    def shape(self) -> tuple[int, int, int]:
        """``(X, Y, Z)`` output voxels per axis (the resolution)."""
        return self.resolution  # type: ignore[return-value]

    @property
    def voxel_size(self) -> np.ndarray:
        """``(3,)`` output voxel edge per axis, metres."""
        return np.asarray(self.size) / np.asarray(self.resolution)

    def voxel_offsets(self) -> np.ndarray:
        """``(X, Y, Z, 3)`` output voxel centres relative to the grid centre, metres."""
        axes = [(np.arange(n) + 0.5) * a - L / 2 for n, a, L in zip(self.resolution, self.voxel_size, self.size)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def voxel_centres(self, centre: np.ndarray) -> np.ndarray:
        """``(X, Y, Z, 3)`` world output voxel centres, metres, of a grid centred at ``centre`` ``(3,)`` world metres."""
        return self.voxel_offsets() + np.asarray(centre, dtype=np.float64)

    # ------------------------------------------------------------ fine grid
    @property
    def fine_shape(self) -> tuple[int, int, int]:
        """Used sub-voxels per axis: ``s (n + 2)`` (a margin of one voxel each side)."""
        s = self.supersample
        return tuple(s * (n + 2) for n in self.resolution)  # type: ignore[return-value]

    @property
    def block_grid(self) -> tuple[int, int, int]:
        """Blocks per axis covering the fine grid."""
        edge = self.block * self.parent
        return tuple(-(-f // edge) * self.parent for f in self.fine_shape)  # type: ignore[return-value]

    @property
    def padded_fine_shape(self) -> tuple[int, int, int]:
        """Sub-voxels per axis of the fine grid padded to whole blocks (:attr:`block_grid` x ``block``)."""
        return tuple(b * self.block for b in self.block_grid)  # type: ignore[return-value]

    def fine_axis(self, axis: int) -> np.ndarray:
        """Sub-voxel centres along ``axis`` relative to the grid centre (padded length), metres."""
        s, a = self.supersample, self.voxel_size[axis]
        j = np.arange(self.padded_fine_shape[axis])
        return -self.size[axis] / 2 + (j - s + 0.5) / s * a

    def fine_offsets_by_block(self) -> tuple[np.ndarray, np.ndarray]:
        """Fine samples grouped by block: ``(block_centres (Nb, 3), inner (b^3, 3))``, metres.

        Sample ``m`` of block ``q`` sits at ``block_centres[q] + inner[m]``; blocks are in
        C order over :attr:`block_grid`, samples in C order inside a block.
        """
        b = self.block
        step = self.voxel_size / self.supersample
        inner_axis = [(np.arange(b) - (b - 1) / 2) * step[k] for k in range(3)]
        centres_axis = [self.fine_axis(k)[::b] + (b - 1) / 2 * step[k] for k in range(3)]
        centres = np.stack(np.meshgrid(*centres_axis, indexing="ij"), axis=-1).reshape(-1, 3)
        inner = np.stack(np.meshgrid(*inner_axis, indexing="ij"), axis=-1).reshape(-1, 3)
        return centres, inner

    def block_radius(self, blocks: int = 1) -> float:
        """Radius (metres) of the sphere about the centre of a cube of ``blocks`` blocks per
        axis (1: a block, ``parent``: a parent) holding all its samples."""
        return float(0.5 * (blocks * self.block - 1) * np.linalg.norm(self.voxel_size / self.supersample))

    def parents(self) -> tuple[np.ndarray, np.ndarray]:
        """``(parent_centres (Np, 3) metres, children (Np, parent^3) block ids)``; parents
        in C order over ``block_grid / parent``."""
        P = self.parent
        grid = np.arange(int(np.prod(self.block_grid))).reshape(self.block_grid)
        gx, gy, gz = (g // P for g in self.block_grid)
        children = grid.reshape(gx, P, gy, P, gz, P).transpose(0, 2, 4, 1, 3, 5).reshape(-1, P**3)
        centres, _ = self.fine_offsets_by_block()
        return centres[children].mean(axis=1), children

    # ------------------------------------------------------------ pooling
    def pooling_matrix(self, axis: int) -> np.ndarray:
        """``(n, padded fine)`` weights: output voxel ``i`` = sum_j W[i, j] fine[j] on ``axis``."""
        n, s = self.resolution[axis], self.supersample
        j = np.arange(self.padded_fine_shape[axis])
        d = (j[None, :] - s + 0.5) / s - (np.arange(n)[:, None] + 0.5)
        if self.pooling == "gaussian":
            w = np.where(np.abs(d) < KERNEL_HALF_WIDTH, np.exp(-(d**2) / (2 * self.sigma**2)), 0.0)
        else:
            w = (np.abs(d) < 0.5).astype(np.float64)
        return w / w.sum(axis=1, keepdims=True)

    def pooling_band(self, axis: int) -> tuple[int, np.ndarray]:
        """The rows of :meth:`pooling_matrix` as one band: ``W[i, s i + offset + t] = weights[t]``
        and every other entry 0 (every output voxel's kernel lies inside the fine grid's margin,
        so all rows are the same weights shifted by ``s``); pooling is then a strided 1D
        correlation per axis.

        Args:
            axis: 0, 1 or 2 (x, y, z).

        Returns:
            ``(offset, weights)``: an int and ``(T,)`` float64 summing to 1.

        Raises:
            ConfigError: the rows are not one shifted band (cannot happen for a valid grid).
        """
        w, s = self.pooling_matrix(axis), self.supersample
        nonzero = np.flatnonzero(w[0])
        offset, weights = int(nonzero[0]), w[0, nonzero[0] : nonzero[-1] + 1]
        band = np.zeros_like(w)
        for i in range(len(w)):
            band[i, s * i + offset : s * i + offset + len(weights)] = weights
        if not np.allclose(band, w, rtol=0, atol=1e-15):
            raise ConfigError(f"VoxelGrid: the pooling weights of axis {axis} are not one band (grid {self})")
        return offset, weights

def grid_record(grid: VoxelGrid) -> dict[str, list]:
    """What a take file and a convnet checkpoint store of ``grid``: ``{"resolution": [X, Y, Z]
    voxels, "size": [x, y, z] metres}``.
    """
    return {"resolution": [int(v) for v in grid.resolution], "size": [float(v) for v in grid.size]}


def grid_of_record(record: dict[str, list]) -> VoxelGrid:
    """The (default-pooled) :class:`VoxelGrid` of ``record``, a :func:`grid_record`."""
    return VoxelGrid(tuple(int(v) for v in record["resolution"]), tuple(float(v) for v in record["size"]))


def same_grid(a: dict[str, list], b: dict[str, list]) -> bool:
    """Whether two :func:`grid_record` s ``a`` and ``b`` are the same voxels over the same volume (sizes to 1 nm)."""
    return [int(v) for v in a["resolution"]] == [int(v) for v in b["resolution"]] and all(
        abs(float(x) - float(y)) < 1e-9 for x, y in zip(a["size"], b["size"], strict=True))


def describe_grid(record: dict[str, list]) -> str:
    """``30^3 voxels over 2 m`` (or per axis: ``30x30x40 voxels over 2x2x2.5 m``) of ``record``, a :func:`grid_record`."""
    res, size = record["resolution"], record["size"]
    voxels = f"{res[0]}^3" if len(set(res)) == 1 else "x".join(map(str, res))
    metres = f"{size[0]:g} m" if len(set(size)) == 1 else "x".join(f"{v:g}" for v in size) + " m"
    return f"{voxels} voxels over {metres}"


def config_grid(resolution: int, size: float, where: str) -> VoxelGrid:
    """The cubic grid a config names (``resolution`` voxels per axis over ``size`` metres).

    Raises:
        ConfigError: naming ``where``, for a resolution that is not a whole number in
            :data:`RESOLUTION_RANGE` or a size not a number in :data:`SIZE_RANGE`.
    """
    (lo, hi), (slo, shi) = RESOLUTION_RANGE, SIZE_RANGE
    if isinstance(resolution, (bool, np.bool_)) or not isinstance(resolution, (int, np.integer)) or not lo <= resolution <= hi:
        raise ConfigError(f"{where}: pvh_resolution must be a whole number of voxels in [{lo}, {hi}], got {resolution!r}")
    if isinstance(size, (bool, np.bool_)) or not isinstance(size, (int, float, np.number)) or not slo <= size <= shi:
        raise ConfigError(f"{where}: pvh_size must be an edge in metres in [{slo}, {shi}], got {size!r}")
    return VoxelGrid(int(resolution), float(size))
