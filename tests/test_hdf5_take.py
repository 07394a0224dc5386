"""HDF5 take files: the documented schema, round trip, lazy reading, interrupted writes."""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from synthcap.data.hdf5_take import (MATTE_SCALE, TakeFileError, TakeWriter, is_complete, open_take, partial_path,
                                     quantise, read_take, write_take)
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
from synthcap.vision.hull_support import views_with_foreground

DOC = Path(__file__).resolve().parents[1] / "docs" / "dataset.md"
SPEC = TakeSpec("s", "procedural:walk?seconds=3", seed=4, rig="human36m", width=96, height_px=80, frames=(0, 6),
                store_rgb=True, store_labels=True, faults="studio")
# The PVH take: matte channel only (detector "none") and clean mattes, to stay cheap.
PVH_SPEC = TakeSpec("p", "procedural:walk?seconds=3", seed=4, rig="human36m", width=96, height_px=80, frames=(0, 4),
                    detector="none", pvh=True)
PVH_ONLY = "only with `store_pvh`"


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    path = tmp_path_factory.mktemp("takes") / "s.h5"
    with TakeSynthesizer(SPEC) as synth:
        samples = list(synth.samples())
        write_take(path, synth)
    return path, samples


@pytest.fixture(scope="module")
def pvh_written(tmp_path_factory):
    path = tmp_path_factory.mktemp("takes") / "p.h5"
    with TakeSynthesizer(PVH_SPEC) as synth:
        samples = list(synth.samples())
        write_take(path, synth)
    return path, samples


def _doc_table(heading: str) -> list[list[str]]:
    text = DOC.read_text()
    section = text[text.index(heading):]
    rows = []
    for line in section.splitlines()[2:]:
        if line.startswith("|"):
            rows.append([c.strip().strip("`") for c in line.strip("|").split("|")])
        elif rows:
            break
    return rows[2:]  # drop header and separator


@pytest.mark.parametrize("pvh", [False, True])
def test_every_documented_dataset_exists_with_its_dtype_and_shape(written, pvh_written, pvh):
    path, _ = pvh_written if pvh else written
    rows = _doc_table("### Datasets")
    assert len(rows) >= 14
    with h5py.File(path, "r") as f:
        a = f.attrs
        c = len(json.loads(a["semantic_channels"]))
        sizes = {"T": a["num_frames"], "V": a["num_views"], "H": 80, "W": 96, "S": 13, "C": c, "P": 1 + c,
                 "X": 30, "Y": 30, "Z": 30}
        for name, dtype, shape, meaning in rows:
            if meaning.startswith(PVH_ONLY) != pvh or (pvh and name == "semantic"):
                assert pvh or name not in f, name
                continue
            assert name in f, f"documented dataset {name} missing"
            want = tuple(int(sizes.get(s, s)) for s in re.findall(r"[A-Z]|\d+", shape))
            assert f[name].shape == want, name
            assert f[name].dtype == np.dtype(dtype), name
        assert f["mattes"].compression == "gzip" and f["mattes"].chunks == (1, 1, 80, 96)


def test_every_documented_attribute_exists_with_its_type(written):
    path, _ = written
    types = {"str": str, "int": (int, np.integer), "float": (float, np.floating), "bool": (bool, np.bool_)}
    rows = _doc_table("### Root attributes")
    with h5py.File(path, "r") as f:
        for name, kind, _ in rows:
            assert name in f.attrs, f"documented attribute {name} missing"
            assert isinstance(f.attrs[name], types[kind]), name
        assert TakeSpec.from_dict(json.loads(f.attrs["spec"])) == SPEC


def test_quantise_is_clip_scale_round_half_even():
    """Byte for byte the numpy definition, at the rounding boundaries and outside [0, 1]."""
    k = np.arange(-3, 259, dtype=np.float64)
    half = ((k + 0.5) / 255).astype(np.float32)
    x = np.concatenate([half, np.nextafter(half, np.float32(0)), np.nextafter(half, np.float32(1)),
                        (k / 255).astype(np.float32), np.float32([-5.0, -0.0, 2.0, 1e9, -1e9])])
    rng = np.random.default_rng(0)
    x = np.concatenate([x, rng.uniform(-0.1, 1.1, 100_000).astype(np.float32)])
    expected = np.rint(np.clip(x, 0.0, 1.0) * np.float32(255)).astype(np.uint8)
    np.testing.assert_array_equal(quantise(x), expected)
    images = x[: 6 * 7 * 9 * 10].reshape(6, 7, 9, 10)
    np.testing.assert_array_equal(quantise(images), expected[: images.size].reshape(images.shape))


def test_round_trip_quantises_mattes_only(written):
    path, samples = written
    take = read_take(path)
    assert take.num_frames == 6 and take.info.name == "s"
    s = samples[5]
    assert np.abs(take.mattes[5] - s.mattes).max() <= 0.5 / 255 + 1e-6
    assert np.abs(take.semantic[5] - s.semantic).max() <= 0.5 / 255 + 1e-6
    assert np.array_equal(take.rgb[5], s.rgb) and np.array_equal(take.labels[5], s.labels)
    assert np.array_equal(take.joints[5], s.joints)
    assert np.allclose(take.imu_acceleration[5], s.imu_acceleration, equal_nan=True, atol=1e-5)
    assert take.info.cameras[2] == samples[0].take.cameras[2]
    assert np.allclose(take.info.imu_calibration.bone, samples[0].take.imu_calibration.bone)


def test_stored_pvh_is_occupied_at_the_hips(pvh_written, written):
    from synthcap.data.hdf5_take import read_pvh
    from synthcap.motion.joint_sets import TC21

    path, samples = pvh_written
    assert read_pvh(written[0]) is None
    volume, centres = read_pvh(path)
    assert volume.shape == (4, 1, 30, 30, 30)
    hips = np.array([s.joints[TC21.index("Hips")] for s in samples])
    voxel = np.floor((hips - centres + 1.0) / (2.0 / 30)).astype(int)
    occupancy = volume[np.arange(4), 0, voxel[:, 0], voxel[:, 1], voxel[:, 2]]
    assert (occupancy > 0.5).all() and volume[:, 0].mean() < 0.2


def test_a_take_read_back_writes_the_same_file_content(written, tmp_path):
    path, _ = written
    first = read_take(path)
    copy = write_take(tmp_path / "copy.h5", first)
    second = read_take(copy)
    for name in ("mattes", "semantic", "rgb", "labels", "joints", "imu_orientation", "imu_valid"):
        assert np.array_equal(getattr(first, name), getattr(second, name), equal_nan=True), name
    assert second.info.attrs["spec"] == SPEC.to_dict()


def test_open_take_is_lazy_and_equals_read_take(written):
    path, _ = written
    full = read_take(path)
    with open_take(path) as take:
        assert isinstance(take.mattes, object) and not isinstance(take.mattes, np.ndarray)
        s = take.sample(3)
        assert np.array_equal(s.mattes, full.mattes[3]) and np.array_equal(s.semantic, full.semantic[3])
        file = take.file
    assert not file.id.valid  # closed by the context manager


def test_stored_frames_are_the_bytes_whose_reading_the_floats_are(written):
    """``Take.sample(t, stored=True)`` of a lazily opened take gives the mattes and semantic
    channels as the file's uint8 bytes (what the PVH reads fastest), whose float32 reading is
    the plain sample's; views with foreground are the same from either; a take in memory gives
    its arrays as they are."""
    path, _ = written
    with open_take(path) as take:
        plain, stored = take.sample(2), take.sample(2, stored=True)
        assert stored.mattes.dtype == np.uint8 and stored.semantic.dtype == np.uint8
        assert np.array_equal(stored.mattes.astype(np.float32) * np.float32(MATTE_SCALE), plain.mattes)
        assert np.array_equal(stored.semantic.astype(np.float32) * np.float32(MATTE_SCALE), plain.semantic)
        assert np.array_equal(stored.rgb, plain.rgb) and np.array_equal(stored.joints, plain.joints)
        assert np.array_equal(views_with_foreground(stored.mattes), views_with_foreground(plain.mattes))
    edge = np.zeros((2, 4, 4), np.uint8)
    edge[0, 1, 1], edge[1, 2, 2] = 127, 128  # 0.498 and 0.502
    assert views_with_foreground(edge).tolist() == [False, True]
    full = read_take(path)
    assert full.sample(2, stored=True).mattes.dtype == np.float32


def test_interrupted_write_never_reads_as_valid(written, tmp_path):
    path, samples = written
    target = tmp_path / "cut.h5"
    writer = TakeWriter(target, samples[0].take, 6, {"mattes": samples[0].mattes.shape})
    writer.write_frame(0, mattes=samples[0].mattes)
    writer.file.flush()
    # What a killed process leaves: a temporary file with complete = False.
    leftover = tmp_path / "leftover.h5.123.partial"
    shutil.copy(partial_path(target), leftover)
    writer.abort()
    assert not partial_path(target).exists() and not target.exists()
    with pytest.raises(TakeFileError, match="temporary file"):
        open_take(leftover)
    renamed = tmp_path / "renamed.h5"
    shutil.copy(leftover, renamed)
    with pytest.raises(TakeFileError, match="incomplete take"):
        read_take(renamed)
    assert not is_complete(renamed) and is_complete(path)


def test_exception_inside_writer_removes_the_temporary_file(written, tmp_path):
    _, samples = written
    target = tmp_path / "x.h5"
    with pytest.raises(RuntimeError):
        with TakeWriter(target, samples[0].take, 6, {"mattes": samples[0].mattes.shape}) as w:
            w.write_frame(0, mattes=samples[0].mattes)
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_not_a_take_file_is_a_clear_error(tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    with pytest.raises(TakeFileError, match="not a synthcap take file"):
        open_take(other)
    with pytest.raises(TakeFileError, match="no such take file"):
        open_take(tmp_path / "missing.h5")


def test_damaged_spec_or_pvh_centres_are_take_file_errors(pvh_written, tmp_path):
    from synthcap.data.hdf5_take import read_pvh, take_spec_of

    path = tmp_path / "p.h5"
    shutil.copy(pvh_written[0], path)
    assert take_spec_of(path)["name"] == PVH_SPEC.name
    with h5py.File(path, "r+") as f:
        f.attrs["spec"] = "{not json"
        del f["pvh_centres"]
    with pytest.raises(TakeFileError, match=r"p\.h5.*(JSONDecodeError|KeyError)|(JSONDecodeError|KeyError).*p\.h5"):
        take_spec_of(path)
    with pytest.raises(TakeFileError, match="KeyError"):
        read_pvh(path)
    with h5py.File(path, "r+") as f:
        del f.attrs["spec"]
    assert take_spec_of(path) is None
