"""Fast PVH engine on a fixed world lattice: per-camera projection tables, cached per rig,
and culling per channel.

The grid centre of every frame is **snapped** to the fine lattice (world points
``i * step`` for integer ``i``, ``step = voxel / supersample`` per axis: 33 mm for the
default 67 mm voxels and ``s = 2``), so every frame's fine samples are lattice points. The
snap moves the centre by at most half a fine step (a quarter voxel, 17 mm by default), far
below the ~2.5 cm error of the matte centring; :attr:`PVHResult.centres` holds the snapped
centres (the grids actually used).

The lattice is cut into world-aligned cells of ``cell^3`` points (3^3 by default: 10 cm at
``s = 2``), grouped into coarse cells of about ``COARSE_EDGE`` (40 cm: 4^3 cells at ``s = 2``;
at least 2^3 cells) for two-level culling; a coarse cell's culling data is combined from
its cells'. For a
cell (computed lazily the first time a frame's grid reaches it and cached, so memory
follows the region the performer visited), each view stores the pixel box holding the
bilinear taps of the cell's points it sees, and whether it sees all / any of them; for
cells that ever survive culling it also stores, per view and point, the projected pixel
coordinates (distortion included, in the images' dtype, as ``grid_sample`` takes them) and
whether the view sees the point, and per point whether enough views see it.

Per frame, exactly as the direct engine (the same Eq. 4-8, the same outside rule), for
each channel on its own:

1. coarse cells, then the cells of the coarse cells some channel keeps (a coarse row keeps
   its cells' rows), are culled **per channel** (a small grid at a position seen before, the
   centring's, in one level: all its cells that some image could keep, rows cached): a cell is culled in channel c when some view that sees all its points
   (``"ignore"``; ``"empty"``: any view, unseen points being 0 there) has only zero pixels of
   channel c in the box (tested in O(1) on the integral image of 8 x 8-pixel cells of
   :class:`~synthcap.vision.pvh_images.HullImages`), or when fewer than ``min_views`` views
   see any of its points (``"ignore"``); culled points are exactly 0 in that channel (the
   box has one pixel of slack against rounding in ``grid_sample``). Channels have their own
   support (the matte's body, each semantic group's limbs), so a cell is sampled only in
   the channels that may be non-zero there;
2. for each channel, the surviving points' cached pixel coordinates are gathered and the
   channel sampled bilinearly there in every view (one ``grid_sample`` call per channel,
   border clamping), then multiplied over views in view order; a view that does not see a
   point gives 1 (``"ignore"``) or 0 (``"empty"``);
3. the values are scattered into the box of the fine grid the surviving cells of the
   channel's group (:class:`~synthcap.vision.pvh_images.HullImages`: the matte, the semantic
   channels) occupy and pooled by the grid's separable weights as strided 1D correlations
   (:meth:`~synthcap.vision.voxel_grid.VoxelGrid.pooling_band`), only over the output voxels
   whose kernel reaches the box.

Images must be non-negative (probabilities), as for the direct engine.
"""

from __future__ import annotations

import functools
import hashlib
import math
from collections import OrderedDict

import numpy as np
import torch
import torch.nn.functional as F

from synthcap.cameras.model import CameraArray
from synthcap.vision.pvh_images import PIXEL_CELL, HullImages
from synthcap.vision.voxel_grid import VoxelGrid

# Two-level culling: coarse cells of about COARSE_EDGE metres (a whole number of cells per
# edge, at least 2) are tested first, then their cells.
COARSE_EDGE = 0.4
# A grid position seen before whose frame has at most this many cells (the centring's fixed
# capture volume: 28 x 15 x 10) is culled in one level, all its cells at once, rows cached:
# the same surviving cells (a cell alive in a channel lies in a coarse cell alive there) for
# fewer steps.
ONE_LEVEL_CELLS = 6000


def snap_centres(grid: VoxelGrid, centres: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Snap grid centres so that every grid's fine samples fall on one world lattice (the
    integer multiples of the fine sample step ``voxel_size / supersample`` per axis).

    Args:
        grid: the volume's grid.
        centres: ``(B, 3)`` world metres.

    Returns:
        ``(snapped, first)``: ``(B, 3)`` metres in ``centres``' dtype, and ``(B, 3)`` int64 lattice
        index of each grid's first fine sample (fine sample ``j`` is lattice point ``first + j``).
    """
    step = np.asarray(grid.voxel_size / grid.supersample, dtype=np.float64)
    half = np.asarray(grid.size, dtype=np.float64) / 2
    m = np.round((centres.detach().double().cpu().numpy() - half) / step + 0.5)  # a few numbers: on the host
    snapped = torch.as_tensor((m - 0.5) * step + half, dtype=centres.dtype, device=centres.device)
    return snapped, torch.as_tensor(m.astype(np.int64) - grid.supersample, device=centres.device)


class _Growing:
    """Rows appended to a set of tensors with capacity doubling; the rows of each tensor
    run along its ``axis`` (0, or 1 for view-major tables that are gathered per view)."""

    def __init__(self, shapes: dict[str, tuple[tuple[int, ...], torch.dtype, int]], device: torch.device):
        self.axis = {k: axis for k, (_, _, axis) in shapes.items()}
        self.data = {k: torch.empty((*s[:axis], 16, *s[axis:]), dtype=d, device=device) for k, (s, d, axis) in shapes.items()}
        self.size = 0

    @property
    def capacity(self) -> int:
        k = next(iter(self.data))
        return self.data[k].shape[self.axis[k]]

    def append(self, rows: dict[str, torch.Tensor]) -> torch.Tensor:
        k = next(iter(rows))
        n = rows[k].shape[self.axis[k]]
        while self.size + n > self.capacity:
            self.data = {k: torch.cat([v, torch.empty_like(v)], dim=self.axis[k]) for k, v in self.data.items()}
        for k, v in rows.items():
            self.data[k].narrow(self.axis[k], self.size, n).copy_(v)
        ids = torch.arange(self.size, self.size + n, device=v.device)
        self.size += n
        return ids


class LatticeTables:
    """Gather and culling tables of one camera set on one lattice (see the module docstring),
    for images of one dtype (that of the stored pixel coordinates) on one device; cells are
    computed on demand and cached. Geometry is computed in float64.

    Args:
        cams: the ``V`` cameras, all of one image size.
        step: ``(3,)`` the lattice step per axis, metres (voxel size / supersample).
        cell: lattice points per cell edge.
        dtype: the dtype of the stored grid_sample coordinates (the images').
        device: the torch device of the tables.
        min_views: views that must see a point for it to count (``"ignore"``; 0: no test).
        mode: the outside rule's mode (``"ignore"`` or ``"empty"``), which decides the culling
            tests (:meth:`_append`).
        fine: the tables of the cells these cells are made of (a coarse level): its culling
            rows are then combined from theirs (the same boxes, no projection of their points
            again); None: a fine level.
    """

    def __init__(self, cams: CameraArray, step: np.ndarray, cell: int, dtype: torch.dtype, device: torch.device,
                 min_views: int = 0, mode: str = "ignore", fine: "LatticeTables | None" = None):
        self.cams, self.cell, self.device, self.min_views, self.fine = cams, int(cell), device, min_views, fine
        self.mode = mode
        self.step = torch.as_tensor(step, dtype=torch.float64, device=device)
        self.V = len(cams)
        self.W, self.H = int(cams.width[0]), int(cams.height[0])
        self.hc, self.wc = -(-self.H // PIXEL_CELL), -(-self.W // PIXEL_CELL)  # pixel cells per axis
        n = self.cell**3
        self.local = _cube(self.cell, device)
        V = self.V
        # Per cell and view: the four rows of HullImages.integral_rows its culling test sums
        # (signs + + - -: the box's corners, or a count of 0 / 1 where the rule decides, see
        # _append; view-major, so that the views' counts of a set of cells are rows reduced
        # elementwise), its box and whether the view fails to see all / sees any of its points;
        # per cell: whether fewer than min_views views see any point, and whether every view
        # sees every point and that counts ("full": its samples need no outside rule).
        # A coarse level also keeps its fine cells' rows ("children", C order).
        shapes = {"tests": ((V, 4), torch.int64, 1), "bounds": ((V, 4), torch.int64, 0), "not_all": ((V,), torch.float32, 0),
                  "any_seen": ((V,), torch.float32, 0), "too_few": ((), torch.bool, 0), "full": ((), torch.bool, 0)}
        if fine is not None:
            shapes["children"] = (((self.cell // fine.cell) ** 3,), torch.int64, 0)
        self.cull = _Growing(shapes, device)
        self.points = _Growing({"coords": ((V, n, 2), dtype, 1), "seen": ((V, n), torch.bool, 1),
                                "counted": ((n,), dtype, 0)}, device)
        self.origin = torch.zeros(3, dtype=torch.int64, device=device)
        self.slot = torch.full((0, 0, 0), -1, dtype=torch.int64, device=device)  # cell -> cull row
        self.point_row = torch.empty(0, dtype=torch.int64, device=device)  # cull row -> points row

    # -------------------------------------------------------------- tables
    def _pixels(self, cells: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Pixels ``(V, N, n, 2)`` (float64, distortion included) and seen ``(V, N, n)`` of the
        points of lattice cells ``(N, 3)``."""
        lattice = cells[:, None] * self.cell + self.local  # (N, n, 3)
        proj = self.cams.project((lattice.double() * self.step).reshape(-1, 3))
        return proj.pixels.reshape(self.V, *lattice.shape[:2], 2), proj.in_image.reshape(self.V, *lattice.shape[:2])

    def _add_cells(self, cells: torch.Tensor) -> torch.Tensor:
        """Culling rows for new ``cells (N, 3)``; returns their row ids."""
        if self.fine is not None:
            return self._add_coarse(cells)
        pix, seen = self._pixels(cells)
        # The top-left bilinear tap (u0, v0) of every point, clamped as in the direct engine
        # (taps u0, u0 + 1 lie in the image).
        u0 = torch.floor(pix[..., 0].clamp(0, self.W - 1)).clamp(max=self.W - 2).long()
        v0 = torch.floor(pix[..., 1].clamp(0, self.H - 1)).clamp(max=self.H - 2).long()
        # One pixel of slack each side: grid_sample on float32 coordinates may round a point
        # on a pixel boundary into the neighbouring tap (with a weight of ~1e-7).
        big = torch.iinfo(torch.int64).max
        lo_u = torch.where(seen, u0 - 1, big).amin(-1)
        lo_v = torch.where(seen, v0 - 1, big).amin(-1)
        hi_u = torch.where(seen, u0 + 2, -1).amax(-1)
        hi_v = torch.where(seen, v0 + 2, -1).amax(-1)
        # The box of pixel cells (u0 <= u < u1, v0 <= v < v1; u0 > u1 where nothing is seen).
        u0, u1 = (lo_u // PIXEL_CELL).clamp(0, self.wc), (hi_u // PIXEL_CELL + 1).clamp(0, self.wc)
        v0, v1 = (lo_v // PIXEL_CELL).clamp(0, self.hc), (hi_v // PIXEL_CELL + 1).clamp(0, self.hc)
        bounds = torch.stack([u0, v0, u1, v1], -1).transpose(0, 1)  # (N, V, 4)
        return self._append(bounds, ~seen.all(-1).T, seen.any(-1).T)

    def _add_coarse(self, cells: torch.Tensor) -> torch.Tensor:
        """Culling rows of coarse ``cells (N, 3)`` from those of their fine cells: the union of
        their boxes, all / any seen over them."""
        factor = self.cell // self.fine.cell
        children = (cells[:, None] * factor + _cube(factor, self.device)).reshape(-1, 3)
        rows = self.fine.rows_at(children)
        data = self.fine.cull.data
        bounds = data["bounds"].index_select(0, rows).reshape(len(cells), -1, self.V, 4)
        bounds = torch.cat([bounds[..., :2].amin(1), bounds[..., 2:].amax(1)], -1)
        not_all = data["not_all"].index_select(0, rows).reshape(len(cells), -1, self.V).amax(1) > 0
        any_seen = data["any_seen"].index_select(0, rows).reshape(len(cells), -1, self.V).amax(1) > 0
        return self._append(bounds, not_all, any_seen, {"children": rows.reshape(len(cells), -1)})

    def _append(self, bounds: torch.Tensor, not_all: torch.Tensor, any_seen: torch.Tensor,
                extra: dict[str, torch.Tensor] | None = None) -> torch.Tensor:
        """Rows for cells with pixel-cell boxes ``bounds (N, V, 4)`` (u0, v0, u1, v1) and
        ``not_all`` / ``any_seen (N, V)`` bool (and the ``extra`` columns of a coarse level);
        returns their row ids.

        The culling test of a cell in a channel is then one rule: some view's test sums to 0
        (:meth:`LatticeEngine._culled`). A view's test sums the corners of its box in the
        views' integral images (:meth:`HullImages.integral_rows`, signs + + - -: the box's
        occupied pixel cells), except where the outside rule decides: ``"ignore"``, a view
        that does not see every point never culls (the row of ones: 1) and a cell that fewer
        than ``min_views`` views see is culled (every test at the always-0 corner row 0);
        ``"empty"``, a view that sees none of its points culls it (row 0: 0)."""
        u0, v0, u1, v1 = bounds.unbind(-1)
        view = torch.arange(self.V, device=self.device) * ((self.hc + 1) * (self.wc + 1))
        at = lambda v, u: view + v * (self.wc + 1) + u  # noqa: E731
        tests = torch.stack([at(v1, u1), at(v0, u0), at(v0, u1), at(v1, u0)], -1)  # (N, V, 4)
        too_few = any_seen.sum(1) < self.min_views
        if self.mode == "ignore":
            ones = torch.tensor([self.V * (self.hc + 1) * (self.wc + 1), 0, 0, 0], device=self.device)
            tests = torch.where(not_all[..., None], ones, tests)
            tests = torch.where(too_few[:, None, None], 0, tests)
        else:
            tests = torch.where(any_seen[..., None], tests, 0)
        full = ~not_all.any(1) if self.V >= self.min_views else torch.zeros_like(too_few)
        return self.cull.append({"tests": tests.transpose(0, 1), "bounds": bounds, "not_all": not_all.float(),
                                 "any_seen": any_seen.float(), "too_few": too_few, "full": full, **(extra or {})})

    def _add_points(self, rows: torch.Tensor, cells: torch.Tensor) -> None:
        pixels, seen = self._pixels(cells)
        # grid_sample coordinates (align_corners=False: -1 is the image's left edge); its
        # border padding clamps them like the direct engine.
        dtype = self.points.data["coords"].dtype
        scale = torch.tensor([2.0 / self.W, 2.0 / self.H], dtype=pixels.dtype, device=self.device)
        coords = torch.where(seen[..., None], (pixels + 0.5) * scale - 1.0, 0.0).to(dtype)
        counted = (seen.sum(0) >= self.min_views).to(dtype)
        self.point_row[rows] = self.points.append({"coords": coords, "seen": seen, "counted": counted})

    def cull_rows(self, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
        """The culling-table rows of the lattice cells from ``lo`` to ``hi`` (``(3,)`` int64 cell
        indices, inclusive), computed if new: ``(X, Y, Z)`` int64.
        """
        self._cover(lo, hi)
        a, b = lo - self.origin, hi - self.origin + 1
        rows = self.slot[a[0] : b[0], a[1] : b[1], a[2] : b[2]]
        missing = rows < 0
        if bool(missing.any()):
            where = torch.nonzero(missing)
            new = self._add_cells(where + lo)
            rows[missing] = new
            self.point_row = torch.cat([self.point_row, torch.full_like(new, -1)])
        return rows

    def rows_at(self, cells: torch.Tensor) -> torch.Tensor:
        """The culling-table rows ``(M,)`` int64 of lattice cells ``cells`` ``(M, 3)`` int64, computed if new."""
        self._cover(cells.amin(0), cells.amax(0))
        i = (cells - self.origin).unbind(1)
        rows = self.slot[i]
        missing = rows < 0
        if bool(missing.any()):
            new = torch.unique(cells[missing], dim=0)
            self.slot[(new - self.origin).unbind(1)] = ids = self._add_cells(new)
            self.point_row = torch.cat([self.point_row, torch.full_like(ids, -1)])
            rows = self.slot[i]
        return rows

    def point_rows(self, rows: torch.Tensor, cells: torch.Tensor) -> torch.Tensor:
        """The point-table rows ``(K,)`` int64 of culling ``rows`` ``(K,)`` at lattice cells ``cells``
        ``(K, 3)``, computed if new.
        """
        prow = self.point_row.index_select(0, rows)
        missing = prow < 0
        if bool(missing.any()):
            new, first = _unique_first(rows[missing])
            self._add_points(new, cells[missing][first])
            prow = self.point_row.index_select(0, rows)
        return prow

    def _cover(self, lo: torch.Tensor, hi: torch.Tensor) -> None:
        """Grow the cell -> row map to hold cells ``lo..hi``."""
        end = self.origin + torch.tensor(self.slot.shape, device=self.device)
        if self.slot.numel() and bool((lo >= self.origin).all() and (hi < end).all()):
            return
        margin = 8
        new_lo = torch.minimum(lo - margin, self.origin) if self.slot.numel() else lo - margin
        new_end = torch.maximum(hi + 1 + margin, end) if self.slot.numel() else hi + 1 + margin
        slot = torch.full(tuple((new_end - new_lo).tolist()), -1, dtype=torch.int64, device=self.device)
        if self.slot.numel():
            a = self.origin - new_lo
            b = a + torch.tensor(self.slot.shape, device=self.device)
            slot[a[0] : b[0], a[1] : b[1], a[2] : b[2]] = self.slot
        self.origin, self.slot = new_lo, slot


class LatticeEngine:
    """The per-frame computation of the module docstring for one hull (grid, cameras,
    outside rule); tables per device are built lazily. :meth:`shared` gives every hull of the
    same cameras, grid and rule in a process one engine, so its tables are built once (the
    generator's takes of one rig, the takes ``synthcap infer`` streams).

    Args:
        cams: the ``V`` cameras, all of one image size.
        grid: the volume's grid.
        mode: the outside rule's mode (``"ignore"`` counts ``min_views``).
        min_views: the outside rule's ``min_views``.
        cell: lattice points per fine cell edge.
    """

    _SHARED: "OrderedDict[tuple, LatticeEngine]" = OrderedDict()
    SHARED_ENGINES = 4  # the engines :meth:`shared` keeps (least recently used dropped)

    @classmethod
    def shared(cls, cams: CameraArray, grid: VoxelGrid, mode: str, min_views: int) -> "LatticeEngine":
        """The process' engine for these cameras, grid and outside rule (made if new; the
        :data:`SHARED_ENGINES` most recently used are kept). The tables are a function of exactly
        these, so sharing them changes no number.

        Args:
            cams: the cameras (keyed by their intrinsics, extrinsics and image size).
            grid: the volume's grid.
            mode: the outside rule's mode.
            min_views: the outside rule's ``min_views``.

        Returns:
            The :class:`LatticeEngine`.
        """
        arrays = [cams.R, cams.t, cams.fx, cams.fy, cams.cx, cams.cy, cams.k1, cams.width, cams.height]
        key = (hashlib.sha256(b"".join(np.ascontiguousarray(a, np.float64).tobytes() for a in arrays)).hexdigest(),
               repr(grid), mode, int(min_views))
        if key in cls._SHARED:
            cls._SHARED.move_to_end(key)
        else:
            cls._SHARED[key] = cls(cams, grid, mode, min_views)
            while len(cls._SHARED) > cls.SHARED_ENGINES:
                cls._SHARED.popitem(last=False)
        return cls._SHARED[key]

    def __init__(self, cams: CameraArray, grid: VoxelGrid, mode: str, min_views: int, cell: int = 3):
        self.cams, self.grid, self.mode, self.min_views, self.cell = cams, grid, mode, min_views, cell
        self.step = grid.voxel_size / grid.supersample
        self.coarse = max(2, int(round(COARSE_EDGE / (cell * float(self.step.max())))))  # cells per coarse edge
        self.bands = [grid.pooling_band(k) for k in range(3)]
        self._fine_shape = grid.fine_shape
        self._tables: dict[tuple[torch.device, torch.dtype, int], LatticeTables] = {}
        self._geometry: dict[tuple, _Geometry] = {}  # (device, dtype, first) -> what the frame reads whatever its images
        self._whole: dict[tuple, tuple] = {}  # (device, dtype, first) -> all the frame's cells and their rows

    def tables(self, device: torch.device, dtype: torch.dtype, factor: int = 1) -> LatticeTables:
        """The tables of cells of ``cell * factor`` lattice points on ``device`` in ``dtype``, built
        once (``factor`` = ``coarse``: the coarse culling level, whose point tables stay unused).
        """
        key = (device, dtype, factor)
        if key not in self._tables:
            counted = self.min_views if self.mode == "ignore" else 0
            fine = self.tables(device, dtype) if factor > 1 else None
            self._tables[key] = LatticeTables(self.cams, self.step, self.cell * factor, dtype, device, counted, self.mode, fine)
        return self._tables[key]

    def memory_bytes(self) -> int:
        """Bytes held by the cached tables (all devices)."""
        buffers = [b for t in self._tables.values() for g in (t.cull, t.points) for b in g.data.values()]
        return sum(b.numel() * b.element_size() for b in buffers)

    def __call__(self, frames: list[HullImages], centres: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, float]:
        """The images of each frame, ``centres (B, 3)`` -> occupancy ``(B, C, X, Y, Z)``,
        snapped centres ``(B, 3)``, share of the frames' (cell, channel) pairs evaluated."""
        parts = [self.frame(images, centres[b]) for b, images in enumerate(frames)]
        if len(parts) == 1:  # one frame (the streaming case): no copy
            occupancy, snapped, evaluated = parts[0]
            return occupancy[None], snapped[None], evaluated
        occupancy, snapped, evaluated = zip(*parts)
        return torch.stack(occupancy), torch.stack(snapped), sum(evaluated) / len(parts)

    # The tables are kept across calls: made and grown outside inference mode (a tensor made
    # inside it may never be updated in place outside, e.g. by training after `synthcap infer`).
    @torch.inference_mode(False)
    @torch.no_grad()
    def frame(self, images: HullImages, centre: torch.Tensor, plan: list | None = None) -> tuple[torch.Tensor, torch.Tensor, float]:
        """The hull of one frame.

        Args:
            images: the frame's images (``V`` views, ``C`` channels) in [0, 1].
            centre: ``(3,)`` the grid centre, world metres (snapped to the lattice).
            plan: a list to which every sampling is appended as ``(channel, first view,
                grid_sample coordinates (views, P, 2))`` (``scripts/bench_pvh.py`` times the bare
                gather of the same samples); None: not recorded.

        Returns:
            ``(occupancy, snapped, evaluated)``: ``(C, X, Y, Z)`` in the images' dtype, the snapped
            centre ``(3,)`` metres, and the share of its (cell, channel) pairs evaluated.
        """
        snapped, first = snap_centres(self.grid, centre[None])
        first = tuple(first[0].tolist())
        C, device, dtype = images.num_channels, images.device, images.dtype
        empty = lambda: torch.zeros((C, *self.grid.shape), dtype=dtype, device=device)  # noqa: E731
        t = self.tables(device, dtype)
        # The frame's cells lo..hi per axis (python ints: a few values, many small ops otherwise).
        lo = [f // self.cell for f in first]
        hi = [(f + n - 1) // self.cell for f, n in zip(first, self._fine_shape)]
        total = C * math.prod(b - a + 1 for a, b in zip(lo, hi))
        cells, culling, sorted_full, integral = self._candidates(t, dtype, first, lo, hi, images)
        if len(cells) == 0:
            return empty(), snapped[0], 0.0
        alive = ~self._culled(culling, integral)  # (M, C)
        keep = torch.nonzero(alive.any(1)).flatten()
        if len(keep) == 0:
            return empty(), snapped[0], 0.0
        # Cells every view sees whole first: their samples need no outside rule.
        if sorted_full is not None:  # the candidates come so, the first sorted_full of them whole
            n_full = int(torch.searchsorted(keep, sorted_full))
        else:
            full = t.cull.data["full"].index_select(0, culling.rows.index_select(0, keep))
            keep = keep.index_select(0, torch.argsort(~full, stable=True))
            n_full = int(full.sum())
        cells, rows, alive = (x.index_select(0, keep) for x in (cells, culling.rows, alive))
        prow = t.point_rows(rows, cells)
        data = t.points.data  # after point_rows, which may grow the tables
        corners = cells * self.cell - torch.tensor(first, device=device)  # (K, 3) fine index of each cell's first point
        occupancy = empty()
        ones = images.ones().T.tolist()  # per channel and view
        # Per channel: its cells (in order: those seen whole first) and how many are seen whole.
        counts, splits = alive.sum(0).tolist(), alive[:n_full].sum(0).tolist()
        starts = np.cumsum([0] + counts).tolist()
        # The cells of each channel in turn (one channel: all of them, in order); their point rows
        # and grid_sample coordinates gathered once for all channels.
        grouped = torch.nonzero(alive.T)[:, 1] if C > 1 else None
        take = (lambda x: x) if grouped is None else (lambda x: x.index_select(0, grouped))  # noqa: E731
        prow = take(prow)
        coords = data["coords"].index_select(1, prow)  # (V, sum(counts), n, 2)
        # Bytes are converted in the pixel boxes of each channel's cells only (their union per view).
        boxes = _channel_boxes(t.cull.data["bounds"].index_select(0, take(rows)).numpy(), counts) \
            if images.quantised else [None] * C
        for channels in images.group_channels():  # one box per channel group (channels of one producer)
            some = torch.nonzero(alive[:, channels.start : channels.stop].any(1)).flatten() if C > 1 else None
            if some is not None and len(some) == 0:
                continue
            box = _Box(self.grid, self.bands, corners if some is None else corners.index_select(0, some), self.cell,
                       len(channels), dtype, device)
            if box.empty:
                continue
            a, b = starts[channels.start], starts[channels.stop]
            # (sum of the group's counts, n): the points of the group's channels' cells in the box.
            members = corners if grouped is None else corners.index_select(0, grouped[a:b])
            flat = (box.flat(members - box.lo)[:, None] + box.flat(t.local)).view(-1)
            n = t.local.shape[0]
            for k, c in enumerate(channels):
                if counts[c]:
                    cells_c = slice(starts[c], starts[c + 1])
                    values = self._channel(images, c, boxes[c], data, coords[:, cells_c], prow[cells_c], splits[c], ones[c], plan)
                    box.scatter(k, flat[(starts[c] - a) * n : (starts[c + 1] - a) * n], values)
            box.pool_into(occupancy[channels.start : channels.stop])
        return occupancy, snapped[0], sum(counts) / total

    def _channel(self, images: HullImages, channel: int, boxes: list[list[int]] | None, data: dict[str, torch.Tensor],
                 coords: torch.Tensor, prow: torch.Tensor, split: int, ones: list[bool], plan: list | None = None) -> torch.Tensor:
        """Eq. 4-7 in channel ``channel`` of ``images`` (sampled in the pixel-cell ``boxes``, per
        view ``[u0, v0, u1, v1]``, of the cells, :meth:`HullImages.sampled`; None: float images) at the points of point-table
        rows ``prow (K,)``, whose grid_sample coordinates are ``coords (V, K, n, 2)`` (a view of
        the frame's gathered ones): ``(K n,)`` values; every view sees every point of the first ``split`` cells
        (no outside rule to apply there). ``ones``: per view, its plane is 1 everywhere; with
        ``"ignore"`` such a view's factor is 1 (up to the rounding of ``grid_sample``'s
        weights, ~1e-7) wherever it sees the point or not, so it is not sampled. One
        ``grid_sample`` per run of views sampled."""
        V, K, n = coords.shape[:3]
        # The cells with the outside rule (None: none) and their first value.
        rest, start = (prow[split:] if split < K else None), split * n
        skip = ones if self.mode == "ignore" else [False] * len(ones)
        product = None
        for a, b in _runs(skip):
            # A view: each view's samples are contiguous.
            grid = (coords if b - a == V else coords[a:b]).view(b - a, 1, K * n, 2)
            plane = images.sampled(channel, slice(a, b), None if boxes is None else boxes[a:b])
            values = F.grid_sample(plane, grid, "bilinear", "border", align_corners=False).reshape(b - a, -1)
            if plan is not None:
                plan.append((channel, a, grid.reshape(b - a, -1, 2)))
            if rest is not None:  # a view that does not see a point abstains (factor 1, "ignore") or empties it (0)
                seen = data["seen"][a:b].index_select(1, rest).reshape(b - a, -1)
                values[:, start:] = torch.where(seen, values[:, start:], 1.0 if self.mode == "ignore" else 0.0)
            part = values.prod(0)
            product = part if product is None else product * part
        if product is None:
            product = torch.ones(len(prow) * n, dtype=images.dtype, device=images.device)
        if self.mode == "ignore" and rest is not None:  # too few views see the point: 0
            product[start:] *= data["counted"].index_select(0, rest).reshape(-1)
        return product

    def _candidates(self, t: LatticeTables, dtype: torch.dtype, first: tuple[int, ...], lo: list[int], hi: list[int],
                    images: HullImages) -> tuple[torch.Tensor, "_CullRows | None", int | None, torch.Tensor]:
        """Cells ``(M, 3)`` of the frame's cells ``lo..hi`` that lie in coarse cells some
        channel keeps, their culling data, how many of them, first, every view sees whole
        (None: not sorted so), and the images' :meth:`~HullImages.integral_rows`. The frame's
        coarse rows do not depend on the
        images: cached per grid position (a grid that does not move, like the centring's,
        reuses them every frame), with the region of pixel cells their boxes span (the
        integral rows are asked for there: bytes are summarised there only); at a position seen
        before with at most
        :data:`ONE_LEVEL_CELLS` cells, all the frame's cells are candidates (one level), those
        every view sees whole first (the integral rows asked for whole)."""
        key = (t.device, dtype, first)
        if key in self._whole:
            return (*self._whole[key], images.integral_rows())
        shape = [b - a + 1 for a, b in zip(lo, hi)]
        if key in self._geometry and int(np.prod(shape)) <= ONE_LEVEL_CELLS:
            lo_t, hi_t = torch.tensor(lo, device=t.device), torch.tensor(hi, device=t.device)
            cells = lo_t + _box_offsets(tuple(shape), t.device)
            rows = t.cull_rows(lo_t, hi_t).reshape(-1)
            keep = torch.nonzero(~self._never_kept(_CullRows(t, rows))).flatten()
            full = t.cull.data["full"].index_select(0, rows[keep])
            keep = keep.index_select(0, torch.argsort(~full, stable=True))
            if len(self._whole) >= 8:
                self._whole.clear()
            self._whole[key] = cells[keep], (_CullRows(t, rows[keep]) if len(keep) else None), int(full.sum())
            return (*self._whole[key], images.integral_rows())
        coarse = self.tables(t.device, dtype, self.coarse)
        # Coarse cells: every frame looks at the same number per axis (enough for any alignment).
        count = tuple((f - 1) // coarse.cell + 2 for f in self._fine_shape)
        parents = [f // coarse.cell for f in first]
        if key not in self._geometry:
            if len(self._geometry) >= 8:
                self._geometry.clear()
            self._geometry[key] = _Geometry(coarse, self.coarse, parents, count, lo, hi)
        geometry = self._geometry[key]
        integral = images.integral_rows(geometry.region)
        at = torch.nonzero(~self._culled(geometry.coarse, integral).all(1)).flatten()
        inside = torch.nonzero(geometry.inside.index_select(0, at).view(-1)).flatten()
        cells = geometry.cells.index_select(0, at).view(-1, 3).index_select(0, inside)
        rows = geometry.rows.index_select(0, at).view(-1).index_select(0, inside)
        return cells, (_CullRows(t, rows) if len(cells) else None), None, integral

    def _never_kept(self, culling: "_CullRows") -> torch.Tensor:
        """``(M,)`` True where the cells are culled whatever the images: fewer than ``min_views``
        views see any of their points (``"ignore"``), or some view sees none (``"empty"``)."""
        if self.mode == "ignore":
            return culling.too_few
        return (culling.any_seen == 0).any(1)

    def _culled(self, culling: "_CullRows", integral: torch.Tensor) -> torch.Tensor:
        """``(M, C)`` True where the cells are provably 0 in the channel (module docstring,
        step 1): some view's test (:meth:`LatticeTables._append`) sums to 0 in the channel;
        ``integral``: :meth:`HullImages.integral_rows` ``(R, C)``."""
        tests = culling.tests  # (V * M, 4) rows of the integral, view-major
        C = integral.shape[-1]
        if C == 1:
            sums = integral.reshape(-1).index_select(0, tests.reshape(-1)).reshape(tests.shape)
            count = torch.mv(sums, self._signs(1, integral)[0])
        else:
            count = F.embedding_bag(tests, integral, mode="sum", per_sample_weights=self._signs(len(tests), integral))
        M = len(culling.rows)
        return (count.reshape(-1, M * C).amin(0) == 0).reshape(M, C)  # over the views: rows, elementwise

    def _signs(self, bags: int, like: torch.Tensor) -> torch.Tensor:
        """``(bags, 4)`` contiguous corner signs (+1, +1, -1, -1) of ``like``'s dtype and device."""
        have = getattr(self, "_sign_buffer", None)
        if have is None or have.shape[0] < bags or have.dtype != like.dtype or have.device != like.device:
            pattern = torch.tensor([1.0, 1.0, -1.0, -1.0], dtype=like.dtype, device=like.device)
            self._sign_buffer = pattern.repeat(max(bags, 2 * (0 if have is None else have.shape[0])), 1)
        return self._sign_buffer[:bags]


class _Geometry:
    """What a frame at one grid position reads of the tables whatever its images: the culling
    rows of its coarse cells (``coarse``, :class:`_CullRows`), the region of pixel cells their
    boxes span (``region``, :func:`_region`) and, per coarse cell, its fine cells ``cells (Mc, F,
    3)``, their rows ``rows (Mc, F)`` and whether they lie in the frame's cells ``inside (Mc, F)``
    (``F = factor^3``, C order).

    Args:
        coarse: the coarse level's tables (factor fine cells per edge).
        factor: fine cells per coarse cell edge.
        parents: the first coarse cell (3 ints); count: coarse cells per axis.
        lo, hi: the frame's fine cells per axis (inclusive).
    """

    def __init__(self, coarse: LatticeTables, factor: int, parents: list[int], count: tuple[int, ...],
                 lo: list[int], hi: list[int]):
        device = coarse.device
        first = torch.tensor(parents, device=device)
        rows = coarse.cull_rows(first, first + torch.tensor(count, device=device) - 1).reshape(-1)
        self.coarse = _CullRows(coarse, rows)
        self.region = _region(coarse.cull.data["bounds"].index_select(0, rows))
        kept = first + _box_offsets(count, device)  # (Mc, 3) in the rows' order
        self.cells = kept[:, None] * factor + _cube(factor, device)  # (Mc, F, 3)
        self.rows = coarse.cull.data["children"].index_select(0, rows)  # (Mc, F)
        self.inside = ((self.cells >= torch.tensor(lo, device=device)) & (self.cells <= torch.tensor(hi, device=device))).all(2)


class _CullRows:
    """The culling data of table ``rows (M,)`` (see :class:`LatticeTables`): ``tests
    (V * M, 4)`` (view-major); ``not_all``, ``any_seen`` ``(M, V)`` and ``too_few (M,)`` gathered when first
    read (the culling reads only the tests)."""

    def __init__(self, t: LatticeTables, rows: torch.Tensor):
        self._data = t.cull.data
        self.rows = rows
        self.tests = self._data["tests"].index_select(1, rows).reshape(-1, 4)

    def __getattr__(self, name: str) -> torch.Tensor:
        if name not in ("not_all", "any_seen", "too_few"):
            raise AttributeError(name)
        value = self._data[name].index_select(0, self.rows)
        setattr(self, name, value)
        return value


class _Box:
    """The part of a frame's fine grid that a channel group's surviving cells (first points
    at fine indices ``corners (K, 3)``, ``cell^3`` points each) and the kernels of the output
    voxels they reach cover: ``(C, Lx, Ly, Lz)`` zeros from fine index :attr:`lo`;
    :meth:`pool_into` pools it into the output voxels it reaches."""

    def __init__(self, grid: VoxelGrid, bands, corners: torch.Tensor, cell: int, C: int, dtype, device):
        s, n, fine = grid.supersample, grid.shape, grid.fine_shape
        low, high = torch.aminmax(corners, dim=0)
        cells_lo, cells_hi = low.tolist(), [h + cell for h in high.tolist()]  # fine index ranges
        self.grid, self.bands, self.out = grid, bands, []  # per axis: output voxels i0..i1 reached
        lo, hi = [], []
        for k, ((offset, weights), a, b) in enumerate(zip(bands, cells_lo, cells_hi)):
            a, b = max(a, 0), min(b, fine[k])  # points outside the fine grid have no weight
            i0, i1 = max(0, -(-(a - offset - len(weights) + 1) // s)), min(n[k] - 1, (b - 1 - offset) // s)
            self.out.append((i0, i1))
            lo.append(min(cells_lo[k], s * i0 + offset))
            hi.append(max(cells_hi[k], s * i1 + offset + len(weights)))
        self.empty = any(i0 > i1 for i0, i1 in self.out)
        self._lo = lo
        self.lo = torch.tensor(lo, device=device)
        self.shape = tuple(b - a for a, b in zip(lo, hi))
        self.values = torch.zeros((C, *self.shape), dtype=dtype, device=device)
        self._planes = self.values.view(C, -1)  # each channel's values, flat
        self._strides = torch.tensor([self.shape[1] * self.shape[2], self.shape[2], 1], device=device)

    def flat(self, index: torch.Tensor) -> torch.Tensor:
        """Flat offsets in one channel of the box of fine indices ``(..., 3)`` relative to :attr:`lo`."""
        return (index * self._strides).sum(-1)

    def scatter(self, channel: int, flat: torch.Tensor, values: torch.Tensor) -> None:
        """Write ``values (N,)`` at the distinct flat offsets ``flat (N,)`` of channel ``channel``
        (``scatter_``: ~40 % less CPU time than ``index_copy_`` for the same writes)."""
        self._planes[channel].scatter_(0, flat, values)

    def pool_into(self, out: torch.Tensor) -> None:
        """Pool the box axis by axis (Eq. 8) into the voxels it reaches of ``out (C, X, Y, Z)``."""
        s, vol = self.grid.supersample, self.values
        for axis, ((offset, weights), (i0, i1)) in enumerate(zip(self.bands, self.out)):
            start, count = s * i0 + offset - self._lo[axis], i1 - i0 + 1
            if len(weights) == 1 and weights[0] == 1.0:  # one tap of weight 1 (no supersampling): the values
                vol = vol.narrow(axis + 1, start, s * (count - 1) + 1)
                vol = vol if s == 1 else vol[(slice(None),) * (axis + 1) + (slice(None, None, s),)]
                continue
            # The taps of every output voxel: (..., count, ..., T) windows of stride s (views).
            windows = vol.narrow(axis + 1, start, s * (count - 1) + len(weights)).unfold(axis + 1, len(weights), s)
            taps = windows.unbind(-1)
            acc = taps[0] * float(weights[0])
            for w, tap in zip(weights[1:], taps[1:]):
                acc.add_(tap, alpha=float(w))
            vol = acc
        (x0, x1), (y0, y1), (z0, z1) = self.out
        out[:, x0 : x1 + 1, y0 : y1 + 1, z0 : z1 + 1] = vol


def _region(bounds: torch.Tensor) -> np.ndarray:
    """Per view the box of pixel cells ``(V, 4)`` int64 (u0, v0, u1, v1) holding the pixel-cell
    boxes ``bounds (M, V, 4)`` of a set of cells (culling rows; the empty boxes of views that
    see none of a cell's points, ``u0 > u1``, add nothing): every box their tests read."""
    b = bounds.numpy() if bounds.device.type == "cpu" else bounds.cpu().numpy()
    return np.concatenate([b[..., :2].min(0), b[..., 2:].max(0)], -1)


def _channel_boxes(bounds: np.ndarray, counts: list[int]) -> list[list[list[int]] | None]:
    """Per channel, per view the pixel-cell box ``[u0, v0, u1, v1]`` holding the boxes of the
    channel's cells (None for a channel without cells), from ``bounds (sum(counts), V, 4)``: the
    culling rows' boxes (:class:`LatticeTables`: the taps of the points the view sees) of the
    cells of each channel in turn, ``counts[c]`` of channel ``c``."""
    starts = np.cumsum([0] + counts[:-1])[np.asarray(counts) > 0]
    if not len(starts):
        return [None] * len(counts)
    union = np.concatenate([np.minimum.reduceat(bounds[..., :2], starts, axis=0),
                            np.maximum.reduceat(bounds[..., 2:], starts, axis=0)], -1).tolist()
    boxes = iter(union)
    return [next(boxes) if n else None for n in counts]


def _runs(skip: list[bool]) -> list[tuple[int, int]]:
    """``(start, stop)`` of the runs of False in ``skip``."""
    runs, start = [], None
    for i, s in enumerate([*skip, True]):
        if not s and start is None:
            start = i
        elif s and start is not None:
            runs.append((start, i))
            start = None
    return runs


def _unique_first(values: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Unique ``values (N,)`` and the position of one occurrence of each."""
    unique, inverse = torch.unique(values, return_inverse=True)
    position = torch.empty_like(unique).scatter_(0, inverse, torch.arange(len(values), device=values.device))
    return unique, position


def _cube(edge: int, device: torch.device) -> torch.Tensor:
    """``(edge^3, 3)`` integer offsets of a cube, C order (cached: not to be written to)."""
    return _box_offsets((edge,) * 3, device)


@functools.lru_cache(maxsize=64)
def _box_offsets(shape: tuple[int, ...], device: torch.device) -> torch.Tensor:
    """``(prod(shape), 3)`` int64 offsets of the points of a box of ``shape``, C order (row ``i``:
    the unravelled index ``i``); cached: not to be written to."""
    axes = [torch.arange(n, device=device) for n in shape]
    return torch.stack(torch.meshgrid(*axes, indexing="ij"), -1).reshape(-1, len(shape))
