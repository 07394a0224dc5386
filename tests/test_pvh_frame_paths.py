"""The per-frame PVH's fast paths on rendered takes (8 views 480 x 270, matte + 5 semantic
groups; the two vision settings of ``scripts/bench_pvh.py``): the cell summary of
:class:`~synthcap.vision.pvh_images.HullImages` by either path (the unsigned cell maxima in one
pass on the CPU, torch's signed maxima and minima elsewhere) equals a max-pool of the pixels; the centring's fixed grid culled in one
level equals the two-level culling and the direct engine; FrameHull equals the direct engine
at its snapped centres; a take file's bytes give the volumes and centres of their float32
reading, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from synthcap.data.hdf5_take import MATTE_SCALE, quantise
from synthcap.errors import InputFormatError
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
from synthcap.vision import pvh_images
from synthcap.vision.frame_hull import FrameHull
from synthcap.vision.pvh import ProbabilisticVisualHull
from synthcap.vision.pvh_images import PIXEL_CELL, HullImages

# bench_pvh's settings: the benchmark's (wide beliefs, abstaining views, matte faults) and
# bench_infer's (sparse semantic channels).
SETTINGS = {
    "benchmark": {"faults": "studio", "semantic_missing": "abstain", "semantic_sigma": 3.0, "occluders": 1,
                  "motion": "../shared/mocap/bandai1/dataset-1_walk_normal_001.bvh"},
    "infer": {"faults": "clean", "semantic_missing": "zero", "semantic_sigma": 1.0, "occluders": 0,
              "motion": "procedural:walk?seconds=4&seed=1"},
}


@pytest.fixture(scope="module", params=list(SETTINGS))
def take(request):
    """``(cameras, [(mattes (V, H, W), semantic (V, 5, H, W)) float32] of 3 frames, setting)``."""
    keys = dict(SETTINGS[request.param])
    spec = TakeSpec(request.param, keys.pop("motion"), seed=5, rig="totalcapture", width=480, height_px=270,
                    frames=(20, 23), detector="openpose_like", semantic_mode="groups", occlusion="labels", pvh=False, **keys)
    frames = []
    with TakeSynthesizer(spec) as synth:
        cameras = synth.scene.cameras
        for sample in synth.stream_samples():
            frames.append((np.asarray(sample.mattes, np.float32), np.asarray(sample.semantic, np.float32)))
    return cameras, frames, request.param


def pooled(images: np.ndarray) -> tuple[torch.Tensor, torch.Tensor]:
    """The plain summary: cells ``(V, C, hc, wc)`` holding a pixel > 0, and planes ``(V, C)`` of ones."""
    t = torch.as_tensor(images)
    V, C, H, W = t.shape
    cells = F.max_pool2d(t.reshape(1, V * C, H, W), PIXEL_CELL, PIXEL_CELL, ceil_mode=True).reshape(V, C, -1, -(-W // PIXEL_CELL))
    return cells > 0, (t.amin(dim=(2, 3)) == 1) & (t.amax(dim=(2, 3)) == 1)


def both_paths(images: np.ndarray) -> list[tuple[torch.Tensor, torch.Tensor] | None]:
    """The summary of ``images (V, C, H, W)`` (float32 or float64) by the CPU's one-pass path and
    the signed path of other devices (run here on the CPU): None where it finds a bad pixel."""
    t = torch.as_tensor(images)
    kind, inf_bits, one_bits = pvh_images._BITS[t.dtype]
    bits = t.view(kind)
    out = []
    for path in (pvh_images._unsigned_bands, pvh_images._signed_bands):
        checked = path(bits, inf_bits)
        if checked is None:
            out.append(None)
            continue
        bands, top = checked
        out.append((pvh_images._band_reduce(bands, torch.amax, 3) > 0, pvh_images._planes_of_ones(bits, top == one_bits, one_bits)))
    return out


def test_cell_summary_paths_equal_a_max_pool_on_rendered_frames(take):
    cameras, frames, setting = take
    for mattes, semantic in frames:
        for group in (mattes[:, None], semantic):
            want = pooled(group)
            for got in both_paths(group):
                assert torch.equal(got[0], want[0]) and torch.equal(got[1], want[1])
        images = HullImages([mattes, semantic])
        assert torch.equal(images.occupied(), pooled(np.concatenate([mattes[:, None], semantic], 1))[0])
    if setting == "benchmark":  # abstaining views: planes of ones found
        assert bool(HullImages([mattes, semantic]).ones().any())


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("shape", [(2, 3, 5, 7), (3, 2, 8, 16), (2, 2, 19, 21), (1, 4, 270, 480)])
def test_cell_summary_paths_on_edge_shapes_and_bad_values(shape, dtype):
    """Partial bands and cells at the bottom and right edges, images lower than one band, planes
    of ones; a negative, infinite or NaN pixel makes both paths give up (the exact check then
    raises or accepts -0.0), in float32 and float64 (whose negative patterns exceed int64)."""
    rng = np.random.default_rng(sum(shape))
    images = np.where(rng.random(shape) < 0.01, rng.random(shape), 0.0).astype(dtype)
    images[0, -1, -1, -1] = 0.5  # the last pixel of a partial cell
    images[-1, 0] = 1.0  # a plane of ones
    want = pooled(images)
    for got in both_paths(images):
        assert torch.equal(got[0], want[0]) and torch.equal(got[1], want[1])
    for value in (-1e-9, -0.0, -2.0, np.inf, np.nan):
        bad = images.copy()
        bad[0, 0, shape[2] // 2, shape[3] // 2] = value
        assert both_paths(bad) == [None, None]
    bad[0, 0, shape[2] // 2, shape[3] // 2] = -0.0
    assert torch.equal(HullImages([bad]).occupied(), pooled(bad)[0])  # -0.0 accepted as 0 by the exact check
    bad[-1, -1, -1, 0] = -1e-9
    with pytest.raises(InputFormatError, match="channel"):
        HullImages([bad])


def test_centring_grid_in_one_level_equals_two_levels_and_the_direct_engine(take):
    """The centring's grid never moves: from its second frame on all its cells are culled at
    once (cells no image can keep left out); the same volume as the first, two-level call."""
    cameras, frames, _ = take
    hull = FrameHull(cameras).centring.hull
    engine = hull._lattice
    centre = torch.tensor([0.0, 0.0, 1.25], dtype=torch.float64)
    direct = ProbabilisticVisualHull(cameras, hull.grid, hull.outside, engine="direct")
    for mattes, _ in frames:
        images = HullImages([mattes])
        engine._whole.clear()
        engine._geometry.clear()
        two = hull(images, centre)
        one = hull(images, centre)
        assert engine._whole, "the second call culls in one level"
        assert torch.equal(one.occupancy, two.occupancy) and float(one.occupancy.max()) > 0.05
        reference = direct(mattes[:, None], one.centres).occupancy
        # float32 grid_sample coordinates (~1e-5 px) at the binary mattes' edges: up to ~3e-5 here.
        torch.testing.assert_close(one.occupancy, reference, atol=1e-4, rtol=0)


def test_frame_hull_equals_the_direct_engine_on_rendered_frames(take):
    cameras, frames, _ = take
    frame_hull = FrameHull(cameras)
    direct = ProbabilisticVisualHull(cameras, frame_hull.grid, engine="direct")
    for mattes, semantic in frames:
        volume, centre = frame_hull(mattes, semantic)
        reference = direct(np.concatenate([mattes[:, None], semantic], 1), centre).occupancy[0]
        torch.testing.assert_close(volume, reference, atol=1e-5, rtol=0)
        assert float(volume[0].max()) > 0.01 and float(volume[1:].max()) > 0.0  # not empty (studio faults thin the benchmark setting's matte hull)


def test_the_byte_scale_is_the_take_files():
    assert pvh_images.BYTE_SCALE == np.float32(MATTE_SCALE) and pvh_images.BYTE_SCALE.dtype == np.float32


def as_read(images: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A take file's bytes of ``images`` (its quantisation) and their float32 reading."""
    stored = quantise(images)
    return stored, stored.astype(np.float32) * np.float32(MATTE_SCALE)


def test_bytes_give_the_volumes_and_centres_of_their_float_reading(take):
    """FrameHull of the take file's uint8 bytes (sampled where the hull samples, the rest never
    converted) equals FrameHull of their float32 reading, bit for bit, centres too; one hull
    fed the frames in turn and again in reverse (its float scratch keeps earlier frames'
    pixels where this one's were not asked for)."""
    cameras, frames, _ = take
    read = [(as_read(m), as_read(s)) for m, s in frames]
    on_bytes, on_floats = FrameHull(cameras), FrameHull(cameras)
    for (m, mf), (s, sf) in read + read[::-1]:
        volume, centre = on_bytes(m, s)
        reference, reference_centre = on_floats(mf, sf)
        assert torch.equal(volume, reference) and np.array_equal(centre, reference_centre)
        assert float(volume[0].max()) > 0.01
    # Two frames' images sampled in turn through the hull's one scratch plane.
    a, b = on_bytes.images(read[0][0][0], read[0][1][0]), on_bytes.images(read[1][0][0], read[1][1][0])
    centre = torch.tensor(on_floats(read[0][0][1], read[0][1][1])[1])
    first = on_bytes.hull(a, centre).occupancy
    on_bytes.hull(b, centre)
    assert torch.equal(on_bytes.hull(a, centre).occupancy, first)
    assert torch.equal(first, on_floats.hull(HullImages([read[0][0][1], read[0][1][1]]), centre).occupancy)
    # Mattes alone, and the direct engine on bytes (converted whole).
    (m, mf), (s, sf) = read[0]
    assert torch.equal(on_bytes(m, None)[0], on_floats(mf, None)[0])
    direct = ProbabilisticVisualHull(cameras, on_bytes.grid, engine="direct")
    centre = on_floats(mf, sf)[1]
    assert torch.equal(direct(np.concatenate([m[:, None], s], 1), centre).occupancy,
                       direct(np.concatenate([mf[:, None], sf], 1), centre).occupancy)


def test_bytes_summary_equals_a_max_pool_of_their_values(take):
    """The bytes' cell summary (no value check: every byte is a value in [0, 1]) is that of
    their values; a view of 255 everywhere (one that abstains) is a plane of ones."""
    _, frames, _ = take
    stored, values = as_read(np.concatenate([frames[0][0][:, None], frames[0][1]], 1))
    stored[2, 3], values[2, 3] = 255, 1.0
    images = HullImages([stored[:, :1], stored[:, 1:]])
    cells, ones = pooled(values)
    assert torch.equal(images.occupied(), cells) and torch.equal(images.ones(), ones) and bool(ones[2, 3])
    assert images.dtype == torch.float32 and images.quantised


@pytest.mark.parametrize("quantised", [True, False])
def test_a_plane_of_ones_but_one_pixel_off_the_sparse_look_is_not_ones(quantised):
    """The sparse look (every SAMPLE_STEP-th row and column) passes a plane of ones whose one
    lower pixel lies between its samples: the plane is then read whole, as bytes (numpy, on
    the host) and as float values (torch)."""
    planes = np.ones((3, 2, 64, 96), np.float32)
    planes[1, 0, 5, 7] = 0.5  # off the sampled rows and columns
    planes[2, 1, 0, 0] = 0.0  # on them
    images = HullImages([quantise(planes) if quantised else planes])
    assert pvh_images.SAMPLE_STEP > 7
    assert images.ones().tolist() == [[True, True], [False, True], [True, False]]


def test_frame_hull_refuses_bytes_of_another_shape_or_mixed_with_floats(take):
    cameras, frames, _ = take
    hull = FrameHull(cameras)
    (m, mf), (s, sf) = as_read(frames[0][0]), as_read(frames[0][1])
    with pytest.raises(InputFormatError, match="both as uint8 bytes"):
        hull(m, sf)
    with pytest.raises(InputFormatError, match="both as uint8 bytes"):
        hull(mf, s)
    rgb = np.repeat(m[..., None], 3, axis=-1)  # an RGB image is no matte
    with pytest.raises(InputFormatError, match=r"mattes must be \(V, H, W\) with V=8, H=270, W=480"):
        hull(rgb, s)
    with pytest.raises(InputFormatError, match=r"semantic must be \(V, C, H, W\)"):
        hull(m, s[:, 0])
    with pytest.raises(InputFormatError, match="mattes must be"):
        hull(m[:4], None)
