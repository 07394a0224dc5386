"""PVH core: both torch engines equal the slow reference (the lattice engine at its snapped
centres), culling is exact, the outside rule, grid and pooling geometry, input errors. Cameras: the TotalCapture-like rig (k1
distortion) at small resolutions; images: seeded discs (sparse, so culling culls) and noise."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from synthcap.cameras import load_rig
from synthcap.errors import ConfigError, InputFormatError
from synthcap.vision.pvh import OutsideRule, ProbabilisticVisualHull, pvh
from synthcap.vision.pvh_images import HullImages
from synthcap.vision.pvh_reference import bilinear, reference_pvh
from synthcap.vision.voxel_grid import VoxelGrid

W, H = 64, 36


@pytest.fixture(scope="module")
def cams():
    return load_rig("totalcapture", W, H)


def disc_images(cams, centre, radius, channels=2, seed=0) -> np.ndarray:
    """``(V, C, H, W)``: per view a soft disc around the projection of ``centre`` (noise inside)."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:H, 0:W]
    out = np.zeros((len(cams), channels, H, W))
    for i, cam in enumerate(cams):
        pu, pv = cam.project(np.asarray(centre, dtype=np.float64)).pixels
        d = np.hypot(u - pu, v - pv)
        disc = np.clip(radius - d, 0, 1)
        out[i] = disc * rng.uniform(0.5, 1.0, (channels, H, W))
    return out


def test_bilinear_reference_samples_pixel_centres_and_clamps():
    img = np.arange(12, dtype=np.float64).reshape(3, 4)
    assert bilinear(img, 1.0, 2.0) == img[2, 1]
    assert bilinear(img, 1.5, 0.5) == pytest.approx(img[0:2, 1:3].mean())
    assert bilinear(img, -0.4, -0.3) == img[0, 0] and bilinear(img, 3.4, 2.4) == img[2, 3]


@pytest.mark.parametrize("engine", ["lattice", "direct"])
@pytest.mark.parametrize("rule", [OutsideRule("ignore", 3), OutsideRule("empty")])
def test_fast_equals_reference(cams, rule, engine):
    grid = VoxelGrid(resolution=3, size=(1.2, 1.0, 1.4), supersample=2, block=2, parent=2)
    centres = np.array([[0.3, -0.2, 1.0], [-0.5, 0.4, 0.9]])
    images = np.stack([disc_images(cams, c, 9.0, seed=i) for i, c in enumerate(centres)])
    hull = ProbabilisticVisualHull(cams, grid, rule, engine=engine)
    fast = hull(torch.from_numpy(images), torch.from_numpy(centres))
    assert fast.occupancy.dtype == torch.float64 and fast.occupancy.shape == (2, 2, 3, 3, 3)
    if engine == "direct":  # block culling did skip blocks (the lattice's cells are too coarse for 3^3)
        assert fast.evaluated_fraction < 1.0
    for b in range(2):
        ref = reference_pvh(images[b], cams, fast.centres[b].numpy(), grid, rule)
        assert ref.max() > 0.05
        np.testing.assert_allclose(fast.occupancy[b].numpy(), ref, atol=1e-5, rtol=0)
    f32 = hull(torch.from_numpy(images).float(), torch.from_numpy(centres)).occupancy
    assert f32.dtype == torch.float32
    np.testing.assert_allclose(f32.numpy(), fast.occupancy.numpy(), atol=2e-4)


def test_fast_equals_reference_volume_outside_some_views(cams):
    """A grid reaching out of several views: the outside rule decides, as in the reference."""
    grid = VoxelGrid(resolution=2, size=5.0, supersample=2, pooling="box")
    rng = np.random.default_rng(3)
    images = rng.uniform(0.6, 1.0, (len(cams), 1, H, W))
    centre = np.array([2.5, 1.5, 1.0])
    for rule in (OutsideRule("ignore", 2), OutsideRule("ignore", 7), OutsideRule("empty")):
        for engine in ("lattice", "direct"):
            fast = pvh(images, cams, centre, grid, rule, engine=engine)
            ref = reference_pvh(images, cams, fast.centres[0].numpy(), grid, rule)
            np.testing.assert_allclose(fast.occupancy[0].numpy(), ref, atol=1e-5)


def test_lattice_snaps_centres_and_equals_direct(cams):
    """The lattice engine moves a centre by at most half a fine step so that every fine sample
    is a lattice point, and equals the dense direct engine at the snapped centres, in
    float64 and float32, over calls that reuse and extend its cached tables."""
    grid = VoxelGrid(resolution=12, size=2.0, supersample=2)
    step = grid.voxel_size / grid.supersample
    hull = ProbabilisticVisualHull(cams, grid)
    dense = ProbabilisticVisualHull(cams, grid, cull=False, engine="direct")
    for seed, shift in enumerate(([0.0, 0.0, 0.0], [0.37, -0.52, 0.11])):
        centres = np.array([[0.01, 0.02, 1.0], [0.4, -0.3, 1.1]]) + shift
        images = np.stack([disc_images(cams, c + [0.1, 0.0, 0.0], 5.0, seed=seed + i) for i, c in enumerate(centres)])
        fast = hull(images, centres)
        snapped = fast.centres.numpy()
        assert (np.abs(snapped - centres) <= step / 2 + 1e-12).all()
        first_fine = snapped - grid.size[0] / 2 + (0.5 - grid.supersample) * step
        np.testing.assert_allclose(first_fine / step, np.round(first_fine / step), atol=1e-9)
        assert fast.evaluated_fraction < 0.75  # cells culled (8 x 8-pixel culling cells are coarse at 64 x 36)
        reference = dense(images, snapped).occupancy
        assert float(reference.max()) > 0.1
        torch.testing.assert_close(fast.occupancy, reference, atol=1e-6, rtol=0)
        f32 = hull(torch.from_numpy(images).float(), fast.centres.float()).occupancy
        torch.testing.assert_close(f32, reference.float(), atol=2e-4, rtol=0)
    empty = hull(np.zeros_like(images), centres)
    assert empty.occupancy.shape == (2, 2, 12, 12, 12) and not bool(empty.occupancy.any())


def test_culling_is_exact_on_sparse_images(cams):
    grid = VoxelGrid(resolution=12, size=2.0, supersample=2)
    centres = np.array([[0.0, 0.0, 1.0], [0.4, -0.3, 1.1]])
    images = np.stack([disc_images(cams, c + [0.1, 0.0, 0.0], 5.0, seed=7 + i) for i, c in enumerate(centres)])
    for rule in (OutsideRule(), OutsideRule("empty")):
        culled = ProbabilisticVisualHull(cams, grid, rule, engine="direct")(images, centres)
        dense = ProbabilisticVisualHull(cams, grid, rule, cull=False, engine="direct")(images, centres)
        assert culled.evaluated_fraction < 0.5 and dense.evaluated_fraction == 1.0
        assert float(dense.occupancy.max()) > 0.1
        assert torch.equal(culled.occupancy, dense.occupancy)


def test_outside_rule_and_view_counts(cams):
    """All-ones images: with "ignore" a voxel is 1 iff at least min_views views see it; with
    "empty" iff every view sees it (never an implicit 0). Box pooling at s = 1 samples the voxel centre."""
    grid = VoxelGrid(resolution=8, size=(12.0, 9.0, 3.0), supersample=1, pooling="box")
    images = np.ones((len(cams), 1, H, W))
    centre = np.array([0.0, 0.0, 1.0])
    hull = ProbabilisticVisualHull(cams, grid, OutsideRule("ignore", 5))
    result = hull(images, centre)
    counts = hull.view_counts(result.centres[0])[0].numpy()
    assert counts.min() < 5 and counts.max() == len(cams)
    ignore = result.occupancy[0, 0].numpy()
    np.testing.assert_allclose(ignore, (counts >= 5).astype(float), atol=1e-12)
    empty = pvh(images, cams, result.centres[0], grid, OutsideRule("empty")).occupancy[0, 0].numpy()
    np.testing.assert_allclose(empty, (counts == len(cams)).astype(float), atol=1e-12)


def test_pooling_weights():
    grid = VoxelGrid(resolution=(4, 5, 6), size=(1.0, 2.0, 3.0), supersample=3)
    for axis in range(3):
        w = grid.pooling_matrix(axis)
        assert w.shape == (grid.resolution[axis], grid.padded_fine_shape[axis])
        np.testing.assert_allclose(w.sum(1), 1.0)
        fine = grid.fine_axis(axis)
        centres = grid.voxel_offsets()[..., axis].reshape(-1)
        # Weighted mean position of the pooled sub-voxels is the voxel centre (symmetric kernel).
        np.testing.assert_allclose(w @ fine, np.unique(centres.round(9)), atol=1e-9)
        # Support: the sub-voxels of the 3 neighbouring voxels, 3 s of them.
        assert ((w > 0).sum(1) <= 3 * 3).all()
    box = VoxelGrid(resolution=5, supersample=1, pooling="box").pooling_matrix(0)
    np.testing.assert_array_equal(box[:, 1:6], np.eye(5))


def test_fine_blocks_cover_the_padded_fine_grid():
    grid = VoxelGrid(resolution=(5, 6, 7), size=1.0, supersample=2, block=3, parent=2)
    centres, inner = grid.fine_offsets_by_block()
    points = (centres[:, None] + inner).reshape(-1, 3)
    axes = [grid.fine_axis(k) for k in range(3)]
    expected = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    assert len(points) == len(expected)
    np.testing.assert_allclose(np.unique(points.round(9), axis=0), np.unique(expected.round(9), axis=0))
    assert np.linalg.norm(inner, axis=1).max() == pytest.approx(grid.block_radius())
    parent_centres, children = grid.parents()
    assert sorted(children.reshape(-1).tolist()) == list(range(len(centres)))
    assert np.linalg.norm(centres[children] - parent_centres[:, None], axis=-1).max() <= grid.block_radius(2) + 1e-12


def test_bad_inputs_raise_package_errors(cams):
    hull = ProbabilisticVisualHull(cams, VoxelGrid(resolution=4))
    good = np.zeros((len(cams), 1, H, W), np.float32)
    with pytest.raises(InputFormatError, match="expected \\(V, C, H, W\\)"):
        hull(good[:3], [0, 0, 1])
    with pytest.raises(InputFormatError, match="every channel group float32, every one float64 or every one uint8"):
        hull(good.astype(np.int16), [0, 0, 1])
    with pytest.raises(InputFormatError, match="every one uint8"):  # bytes (value = byte / 255) and floats mixed
        HullImages([good[:, 0], good.astype(np.uint8)])
    bad = good.copy()
    bad[0, 0, 0, 0] = -0.5
    with pytest.raises(InputFormatError, match="non-negative"):
        hull(bad, [0, 0, 1])
    bad[0, 0, 0, 0] = np.nan
    with pytest.raises(InputFormatError, match="non-negative"):
        hull(bad, [0, 0, 1])
    with pytest.raises(InputFormatError, match="centres"):
        hull(good, [0, 0])
    with pytest.raises(InputFormatError, match="finite"):
        hull(good, [0, np.inf, 1])
    with pytest.raises(ConfigError, match="mode"):
        OutsideRule("zero")
    with pytest.raises(ConfigError, match="resolution"):
        VoxelGrid(resolution=0)
    with pytest.raises(ConfigError, match="size"):
        VoxelGrid(size=(2.0, -1.0, 2.0))
    with pytest.raises(ConfigError, match="engine"):
        ProbabilisticVisualHull(cams, engine="fast")
    with pytest.raises(ConfigError, match="image size"):
        ProbabilisticVisualHull([cams[0], cams[1].scaled(32, 18)])


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu(cams):
    grid = VoxelGrid(resolution=10, supersample=2)
    centre = np.array([0.1, 0.0, 1.0])
    images = torch.from_numpy(disc_images(cams, centre, 6.0)).float()
    hull = ProbabilisticVisualHull(cams, grid)
    cpu = hull(images, centre).occupancy
    gpu = hull(images.cuda(), centre).occupancy
    assert gpu.device.type == "cuda"
    torch.testing.assert_close(gpu.cpu(), cpu, atol=1e-5, rtol=0)


def test_channel_groups_abstaining_views_and_empty_channels_equal_one_dense_call(cams):
    """The frame path: a matte group and a semantic group read in place equal the same
    channels as one (V, C, H, W) array and the dense direct engine; a view whose plane is 1
    everywhere (an abstaining semantic view) is skipped in the product but counts as seen;
    a channel that is 0 in every pixel comes out 0 while the others do not."""
    grid = VoxelGrid(resolution=10, size=2.0, supersample=2)
    centre = np.array([0.1, 0.0, 1.0])
    matte = disc_images(cams, centre, 6.0, channels=1, seed=1)[:, 0].astype(np.float32)
    semantic = disc_images(cams, centre + [0.05, 0.0, 0.2], 4.0, channels=3, seed=2).astype(np.float32)
    semantic[[1, 4], 1] = 1.0  # two views abstain in channel 2
    semantic[:, 2] = 0.0  # an empty channel
    dense = np.concatenate([matte[:, None], semantic], 1)
    hull = ProbabilisticVisualHull(cams, grid)
    grouped = hull(HullImages([matte, semantic]), centre)
    one = hull(dense, centre)
    torch.testing.assert_close(grouped.occupancy, one.occupancy, atol=0, rtol=0)
    assert torch.equal(grouped.centres, one.centres)
    reference = ProbabilisticVisualHull(cams, grid, cull=False, engine="direct")(dense.astype(np.float64), grouped.centres)
    torch.testing.assert_close(grouped.occupancy.double(), reference.occupancy, atol=1e-6, rtol=0)
    occupancy = grouped.occupancy[0]
    assert float(occupancy[3].abs().max()) == 0.0 and all(float(occupancy[c].max()) > 0.05 for c in (0, 1, 2))
    assert HullImages([matte, semantic]).ones()[:, 2].tolist() == [v in (1, 4) for v in range(len(cams))]


def test_image_check_names_the_channel_and_accepts_negative_zero(cams):
    good = np.zeros((len(cams), 2, H, W), np.float32)
    good[:, :, 10:20, 20:30] = 0.5
    for value in (-0.25, np.nan, np.inf):
        bad = good.copy()
        bad[3, 1, 12, 25] = value
        with pytest.raises(InputFormatError, match="non-negative .* in channel 2"):
            HullImages([good[:, 0], bad])
    signed = good.copy()
    signed[signed == 0] = -0.0  # ">= 0" holds for -0.0: accepted, and its cells are empty
    a, b = HullImages([signed]), HullImages([good])
    assert torch.equal(a.occupied(), b.occupied()) and not bool(a.occupied()[:, :, 0, 0].any())
    hull = ProbabilisticVisualHull(cams, VoxelGrid(resolution=6))
    assert torch.equal(hull(a, [0, 0, 1]).occupancy, hull(b, [0, 0, 1]).occupancy)


def test_hulls_of_one_camera_set_share_their_tables(cams):
    grid = VoxelGrid(resolution=8, size=2.0)
    first, second = ProbabilisticVisualHull(cams, grid), ProbabilisticVisualHull(load_rig("totalcapture", W, H), grid)
    assert first._lattice is second._lattice
    assert ProbabilisticVisualHull(cams, grid, OutsideRule("ignore", 3))._lattice is not first._lattice
    images = disc_images(cams, [0.0, 0.1, 1.0], 5.0)
    assert torch.equal(first(images, [0.0, 0.1, 1.0]).occupancy, second(images, [0.0, 0.1, 1.0]).occupancy)


def test_pooling_band_is_the_pooling_matrix():
    for grid in (VoxelGrid(), VoxelGrid(resolution=(4, 5, 6), supersample=3), VoxelGrid(supersample=1, pooling="box"),
                 VoxelGrid(resolution=7, supersample=2, pooling="box")):
        for axis in range(3):
            w, s = grid.pooling_matrix(axis), grid.supersample
            offset, band = grid.pooling_band(axis)
            rebuilt = np.zeros_like(w)
            for i in range(len(w)):
                rebuilt[i, s * i + offset : s * i + offset + len(band)] = band
            np.testing.assert_allclose(rebuilt, w, atol=1e-15)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_frame_hull_on_cuda_matches_cpu(cams):
    from synthcap.vision.frame_hull import FrameHull

    centre = np.array([0.1, 0.0, 1.0])
    matte = disc_images(cams, centre, 6.0, channels=1)[:, 0].astype(np.float32)
    semantic = disc_images(cams, centre, 4.0, channels=2, seed=3).astype(np.float32)
    cpu, centre_cpu = FrameHull(cams)(matte, semantic)
    gpu, centre_gpu = FrameHull(cams, device="cuda")(matte, semantic)
    assert gpu.device.type == "cuda"
    np.testing.assert_allclose(centre_gpu, centre_cpu, atol=1e-6)
    torch.testing.assert_close(gpu.cpu(), cpu, atol=1e-5, rtol=0)
    # A take file's bytes on the device: the volume of their float32 reading there.
    from synthcap.data.hdf5_take import MATTE_SCALE, quantise

    matte8, semantic8 = quantise(matte), quantise(semantic)
    floats = [b.astype(np.float32) * np.float32(MATTE_SCALE) for b in (matte8, semantic8)]
    on_bytes, centre_bytes = FrameHull(cams, device="cuda")(matte8, semantic8)
    on_floats, centre_floats = FrameHull(cams, device="cuda")(*floats)
    np.testing.assert_array_equal(centre_bytes, centre_floats)
    torch.testing.assert_close(on_bytes, on_floats, atol=1e-6, rtol=0)


def test_shared_tables_grown_in_inference_mode_serve_code_outside_it(cams):
    """`synthcap infer` streams under torch.inference_mode and the process' hulls share their
    tables; a later hull outside it (training, the generator) grows the same tables in place."""
    grid = VoxelGrid(resolution=10, size=2.0, supersample=2)
    images = disc_images(cams, np.array([0.0, 0.0, 1.0]), 6.0, channels=1, seed=3)
    hull = ProbabilisticVisualHull(cams, grid)
    with torch.inference_mode():
        first = hull(images, np.array([0.0, 0.0, 1.0])).occupancy
    moved = np.array([0.6, -0.4, 1.1])  # other cells: the tables grow
    after = ProbabilisticVisualHull(cams, grid)(disc_images(cams, moved, 6.0, channels=1, seed=3), moved).occupancy
    assert float(first.max()) > 0.05 and float(after.max()) > 0.05
