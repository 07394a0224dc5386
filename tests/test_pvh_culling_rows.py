"""The lattice engine's culling tests (one rule: some view's test sums to 0), the images'
integral rows they read, and the centring's blob step (bounding box, heaviest blob)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy import ndimage

from synthcap.cameras import load_rig
from synthcap.cameras.model import CameraArray
from synthcap.vision.centring import MatteCentring, _box
from synthcap.vision.pvh_images import PIXEL_CELL, HullImages
from synthcap.vision.pvh_lattice import LatticeEngine, _channel_boxes, _CullRows
from synthcap.vision.voxel_grid import VoxelGrid

W, H = 64, 36


@pytest.fixture(scope="module")
def cams():
    return load_rig("totalcapture", W, H)


def sparse_images(views: int, channels: int, seed: int = 0) -> np.ndarray:
    """``(V, C, H, W)`` float32: a few non-zero pixels per plane."""
    rng = np.random.default_rng(seed)
    images = np.zeros((views, channels, H, W), np.float32)
    mask = rng.random(images.shape) < 0.01
    images[mask] = rng.uniform(0.1, 1.0, int(mask.sum()))
    return images


def test_integral_rows_end_with_a_row_of_ones_and_hold_the_integral():
    images = HullImages([torch.as_tensor(sparse_images(3, 4))])
    occupied = images.occupied().permute(0, 2, 3, 1).numpy().astype(np.int64)  # (V, hc, wc, C)
    V, hc, wc, C = occupied.shape
    expected = np.zeros((V, hc + 1, wc + 1, C))
    expected[:, 1:, 1:] = occupied.cumsum(1).cumsum(2)
    rows = images.integral_rows()
    assert rows.shape == (V * (hc + 1) * (wc + 1) + 1, C) and rows.dtype == torch.float32
    assert torch.equal(rows[-1], torch.ones(C))
    assert np.array_equal(images.integral().numpy(), expected)
    assert torch.equal(images.select([2, 0]).integral_rows(), rows[:, [2, 0]])


def box_sums(rows: torch.Tensor, V: int, hc: int, wc: int, box: list[int], view: int) -> torch.Tensor:
    """The occupied pixel cells of pixel-cell ``box`` (u0, v0, u1, v1) of ``view`` per channel, from
    integral rows ``rows`` (the four corners, signs + + - -)."""
    corners = rows[:-1].view(V, hc + 1, wc + 1, -1)[view]
    u0, v0, u1, v1 = box
    return corners[v1, u1] + corners[v0, u0] - corners[v0, u1] - corners[v1, u0]


def test_bytes_are_summarised_in_the_region_asked_for_and_grow_with_it():
    """Bytes: the integral rows asked for in a region (per view a box of pixel cells) hold
    every box in it exactly, the cells outside it are not read (a byte there changes nothing)
    until a larger region is asked for; the planes of ones are whole-plane facts either way;
    float images are summarised whole (they are checked whole)."""
    rng = np.random.default_rng(7)
    values = sparse_images(3, 4, seed=5)
    values[1, 2] = 1.0  # a plane of ones
    stored = np.round(values * 255).astype(np.uint8)
    V, C = stored.shape[:2]
    hc, wc = -(-H // PIXEL_CELL), W // PIXEL_CELL
    region = np.array([[1, 0, 5, 3], [2, 1, 8, 5], [4, 4, 4, 5]])  # the last view's box is empty
    whole = HullImages([stored[:, :1], stored[:, 1:]])
    outside = stored.copy()
    outside[0, :, 4 * PIXEL_CELL :, :] = 7  # bytes below view 0's region
    partial = HullImages([outside[:, :1], outside[:, 1:]])
    rows, exact = partial.integral_rows(region), whole.integral_rows()
    for view, (u0, v0, u1, v1) in enumerate(region.tolist()):
        for _ in range(20):
            a, b = sorted(rng.integers(u0, u1 + 1, 2)) if u0 < u1 else (u0, u0)
            c, d = sorted(rng.integers(v0, v1 + 1, 2)) if v0 < v1 else (v0, v0)
            box = [int(a), int(c), int(b), int(d)]
            assert torch.equal(box_sums(rows, V, hc, wc, box, view), box_sums(exact, V, hc, wc, box, view))
    assert torch.equal(partial.ones(), whole.ones()) and bool(whole.ones()[1, 2])
    assert not bool(partial._group_cells(1, region)[0, :, 4:].any())  # not read
    assert torch.equal(partial.select([0]).integral_rows(region), rows[:, [0]])
    bigger = partial.integral_rows(np.array([[0, 0, wc, hc]] * V))  # grows: now the bytes below are read
    assert bool(box_sums(bigger, V, hc, wc, [0, 4, wc, hc], 0).all())
    assert torch.equal(partial.occupied()[1:], whole.occupied()[1:])
    floats = HullImages([values])
    assert torch.equal(floats.integral_rows(region), HullImages([values]).integral_rows())


@pytest.mark.parametrize("shape", [(2, 3, 19, 21), (2, 2, 16, 24), (1, 2, 7, 40)])
def test_bytes_cells_on_edge_shapes(shape):
    """The bytes' cells (64-bit words where the width is a multiple of 8, band maxima
    otherwise; partial bands at the bottom) are a max-pool of the bytes, whole or in a region."""
    rng = np.random.default_rng(sum(shape))
    stored = np.where(rng.random(shape) < 0.03, rng.integers(1, 256, shape), 0).astype(np.uint8)
    stored[0, -1, -1, -1] = 9  # the last byte of a partial cell
    V, C, h, w = shape
    hc, wc = -(-h // PIXEL_CELL), -(-w // PIXEL_CELL)
    pooled = torch.nn.functional.max_pool2d(torch.as_tensor(stored).float().reshape(1, V * C, h, w), PIXEL_CELL,
                                            PIXEL_CELL, ceil_mode=True).reshape(V, C, hc, wc) > 0
    assert torch.equal(HullImages([stored]).occupied(), pooled)
    region = np.array([[0, 1, wc, hc]] + [[1, 0, wc - 1, 1]] * (V - 1))
    cells = HullImages([stored])._group_cells(0, region)
    for v, (u0, v0, u1, v1) in enumerate(region.tolist()):
        assert torch.equal(cells[v, :, v0:v1, u0:u1], pooled[v, :, v0:v1, u0:u1])


def test_the_moving_grids_region_holds_every_box_it_tests(cams):
    """The region of a frame's coarse rows (the boxes of every cell of the moving grid's
    frame, fine cells inside their coarse cells' boxes) holds the fine rows' boxes: a hull on
    bytes summarised there culls as on the whole summary."""
    grid = VoxelGrid(resolution=12, size=2.0, supersample=2)
    engine = LatticeEngine(CameraArray.from_cameras(list(cams)), grid, "ignore", 3)
    centre = torch.tensor([0.1, -0.2, 1.0])
    v, u = np.mgrid[0:H, 0:W]
    discs = [np.clip(6.0 - np.hypot(*(np.array([u, v]) - np.reshape(cam.project(centre.double().numpy()).pixels, (2, 1, 1)))), 0, 1)
             for cam in cams]  # per view a disc around the centre's projection
    stored = np.round(np.stack(discs)[:, None] * sparse_images(len(cams), 3, seed=6).clip(0.5) * 255).astype(np.uint8)
    on_region = engine.frame(HullImages([stored]), centre)
    t = engine.tables(torch.device("cpu"), torch.float32)
    geometry, = engine._geometry.values()
    region = geometry.region
    fine = t.cull.data["bounds"][: t.cull.size]  # every fine row made (those the frame looked at)
    used = (fine[..., 0] < fine[..., 2]) & (fine[..., 1] < fine[..., 3])
    lo, hi = torch.as_tensor(region[:, :2]), torch.as_tensor(region[:, 2:])
    assert bool((((fine[..., :2] >= lo) & (fine[..., 2:] <= hi)).all(-1) | ~used).all())
    engine._geometry.clear()
    whole = HullImages([stored])
    whole.integral_rows()
    assert torch.equal(engine.frame(whole, centre)[0], on_region[0]) and float(on_region[0].max()) > 0


@pytest.mark.parametrize("mode,min_views", [("ignore", 3), ("ignore", 6), ("empty", 0)])
def test_culling_tests_apply_the_outside_rule(cams, mode, min_views):
    """:meth:`LatticeEngine._culled` equals the rule spelt out on the cells' boxes: culled in
    channel c where a view that sees all points (``"ignore"``; ``"empty"``: any view, one that
    sees none culling) has no occupied pixel cell of c in its box, or fewer than ``min_views``
    views see any point (``"ignore"``)."""
    grid = VoxelGrid(resolution=12, size=2.0, supersample=2)
    engine = LatticeEngine(CameraArray.from_cameras(list(cams)), grid, mode, min_views)
    images = HullImages([torch.as_tensor(sparse_images(len(cams), 3, seed=4))])
    t = engine.tables(images.device, images.dtype)
    lo, hi = torch.tensor([-12, -12, 0]), torch.tensor([12, 12, 20])
    rows = t.cull_rows(lo, hi).reshape(-1)
    culling = _CullRows(t, rows)
    culled = engine._culled(culling, images.integral_rows()).numpy()
    occupied = images.occupied().numpy()  # (V, C, hc, wc)
    bounds = t.cull.data["bounds"].index_select(0, rows).numpy()  # (M, V, 4) u0, v0, u1, v1
    not_all, any_seen = culling.not_all.numpy() > 0, culling.any_seen.numpy() > 0
    expected = np.zeros_like(culled)
    for m in range(len(rows)):
        for v in range(len(cams)):
            u0, v0, u1, v1 = bounds[m, v]
            empty = ~occupied[v, :, v0:v1, u0:u1].any(axis=(1, 2))
            tests = (not not_all[m, v]) if mode == "ignore" else True
            expected[m] |= (empty & tests) | (mode == "empty" and not any_seen[m, v])
        if mode == "ignore" and any_seen[m].sum() < min_views:
            expected[m] = True
    assert expected.any() and not expected.all()
    assert np.array_equal(culled, expected)
    assert bounds.max() <= max(-(-W // PIXEL_CELL), -(-H // PIXEL_CELL))


def test_box_is_the_bounding_box():
    rng = np.random.default_rng(2)
    for _ in range(20):
        mask = rng.random((9, 7, 5)) < rng.uniform(0.0, 0.05)
        box = _box(mask)
        if not mask.any():
            assert box is None
            continue
        where = np.nonzero(mask)
        assert box == tuple(slice(int(w.min()), int(w.max()) + 1) for w in where)


def test_centre_is_the_heaviest_blobs_centroid(cams):
    """Two blobs, the smaller heavier: its weighted centroid (blob masses as ndimage.sum's)."""
    centring = MatteCentring(cams)
    occupancy = np.zeros(centring.grid.shape, np.float32)
    occupancy[10:14, 10:14, 5:9] = 0.6  # 64 voxels, mass 38.4
    occupancy[40:43, 20:23, 3:6] = 0.99  # 27 voxels, mass 26.7
    occupancy[41, 21, 4] = 1.0
    occupancy[50:52, 30:32, 10] = 0.9
    occupancy[50:52, 30:32, 12] = 0.4  # below the threshold: not part of any blob
    blobs, count = ndimage.label(occupancy > 0.5, structure=np.ones((3, 3, 3)))
    heaviest = int(np.argmax(ndimage.sum(occupancy.astype(np.float64), blobs, index=np.arange(1, count + 1)))) + 1
    origin = np.array([0.0, 0.0, 1.25])
    centre, found, size = centring._centre(occupancy, origin)
    blob = blobs == heaviest
    w = occupancy[blob].astype(np.float64)
    expected = (w[:, None] * (centring.offsets[blob] + origin)).sum(0) / w.sum()
    assert found and size == 64 and np.allclose(centre[:2], expected[:2], rtol=0, atol=1e-12)
    assert centre[2] == centring.config.z_height


def test_channel_boxes_are_the_unions_of_their_cells_boxes():
    rng = np.random.default_rng(3)
    counts = [3, 0, 1, 5, 0]
    lo = rng.integers(0, 20, (sum(counts), 4, 2))
    bounds = np.concatenate([lo, lo + rng.integers(0, 6, lo.shape)], -1)  # (K, V, 4) u0, v0, u1, v1
    boxes = _channel_boxes(bounds, counts)
    starts = np.cumsum([0] + counts)
    for c, n in enumerate(counts):
        if not n:
            assert boxes[c] is None
            continue
        part = bounds[starts[c] : starts[c + 1]]
        assert boxes[c] == np.concatenate([part[..., :2].min(0), part[..., 2:].max(0)], -1).tolist()
    assert _channel_boxes(bounds[:0], [0, 0]) == [None, None]


@pytest.mark.parametrize("min_views", [3, 9])
def test_full_cells_are_those_every_view_sees_whole(cams, min_views):
    """The culling rows' ``full``: every view sees every point of the cell and that counts
    (``min_views`` at most the views), as the point tables' seen / counted say."""
    grid = VoxelGrid(resolution=12, size=2.0, supersample=2)
    engine = LatticeEngine(CameraArray.from_cameras(list(cams)), grid, "ignore", min_views)
    t = engine.tables(torch.device("cpu"), torch.float32)
    rows = t.cull_rows(torch.tensor([-14, -14, 0]), torch.tensor([14, 14, 20])).reshape(-1)
    cells = torch.nonzero(t.slot >= 0) + t.origin
    rows = t.slot[(cells - t.origin).unbind(1)]
    prow = t.point_rows(rows, cells)
    seen = t.points.data["seen"].index_select(1, prow)  # (V, K, n)
    counted = t.points.data["counted"].index_select(0, prow)  # (K, n)
    expected = seen.all(2).all(0) & (counted == 1).all(1)
    full = t.cull.data["full"].index_select(0, rows)
    assert torch.equal(full, expected) and (bool(full.any()) == (min_views <= len(cams))) and not bool(full.all())
