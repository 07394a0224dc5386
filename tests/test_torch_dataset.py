"""PyTorch datasets over a folder of generated takes (tiny takes made by the real synthesizer)."""

from __future__ import annotations

import pickle
import shutil

import h5py
import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from synthcap.data.hdf5_take import read_take, write_take
from synthcap.data.sample import select_joints
from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer
from synthcap.data.torch_dataset import FrameDataset, WindowDataset, batch_loader, take_paths
from synthcap.errors import ConfigError, InputFormatError

FRAMES = 8
ALL = ("mattes", "semantic", "labels", "imu", "joints", "joints_world")


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """Two complete takes (one with dropouts from the harsh IMU preset), plus files to skip."""
    root = tmp_path_factory.mktemp("generated")
    specs = [
        TakeSpec(name="a_walk", motion="procedural:walk?seconds=3&seed=1", seed=0, width=48, height_px=32,
                 frames=(0, FRAMES), store_labels=True, imu_preset="harsh"),
        TakeSpec(name="b_random", motion="procedural:random?seconds=3&seed=2", seed=2, width=48, height_px=32,
                 frames=(10, 10 + FRAMES), store_labels=True),
    ]  # fmt: skip
    for spec in specs:
        with TakeSynthesizer(spec) as synth:
            write_take(root / f"{spec.name}.h5", synth)
    shutil.copy(root / "a_walk.h5", root / "c_unfinished.h5.4242.partial")
    shutil.copy(root / "a_walk.h5", root / "d_interrupted.h5")
    with h5py.File(root / "d_interrupted.h5", "r+") as f:
        f.attrs["complete"] = False
    return root


@pytest.fixture(scope="module")
def takes(folder):
    return [read_take(folder / "a_walk.h5"), read_take(folder / "b_random.h5")]


def test_folder_lists_complete_takes_only(folder):
    assert [p.name for p in take_paths(folder)] == ["a_walk.h5", "b_random.h5"]
    assert FrameDataset(folder).take_names == ["a_walk", "b_random"]


def test_folder_index_is_used(folder, tmp_path):
    from synthcap.synth.generate import write_index

    for name in ("a_walk.h5", "b_random.h5"):
        (tmp_path / name).symlink_to(folder / name)
    write_index(tmp_path)
    assert [p.name for p in take_paths(tmp_path)] == ["a_walk.h5", "b_random.h5"]
    (tmp_path / "b_random.h5").unlink()
    with pytest.raises(InputFormatError, match="b_random.h5") as err:
        take_paths(tmp_path)
    assert "index.json" in str(err.value)


def test_frame_items_match_the_stored_take(folder, takes):
    ds = FrameDataset(folder, fields=ALL)
    assert len(ds) == 2 * FRAMES
    item = ds[FRAMES + 3]
    assert int(item["take_index"]) == 1 and int(item["frame"]) == 3
    take = takes[1]
    assert item["mattes"].dtype == torch.float32 and item["mattes"].shape == take.mattes.shape[1:]
    np.testing.assert_allclose(item["mattes"].numpy(), take.mattes[3], atol=1e-6)
    assert 0.0 <= float(item["mattes"].min()) and float(item["mattes"].max()) <= 1.0 and float(item["mattes"].max()) > 0
    np.testing.assert_allclose(item["semantic"].numpy(), take.semantic[3], atol=1e-6)
    assert item["labels"].dtype == torch.uint8 and np.array_equal(item["labels"].numpy(), take.labels[3])
    target = select_joints(take.joints[3][None], "tc17", root_relative=True)[0]
    np.testing.assert_allclose(item["joints"].numpy(), target, atol=1e-6)
    assert item["joints"].shape == (17, 3) and float(item["joints"][0].abs().max()) == 0.0  # Hips is the root
    np.testing.assert_allclose(item["joints_world"].numpy(), take.joints[3], atol=1e-6)
    np.testing.assert_allclose(item["imu_acceleration"].numpy(), take.imu_acceleration[3], atol=1e-6)


def test_imu_dropouts_become_zero_with_the_mask(folder, takes):
    take = takes[0]
    invalid = np.argwhere(~take.imu_valid)
    assert len(invalid) > 0, "the harsh preset should drop some samples in this take"
    t, s = invalid[0]
    item = FrameDataset(folder, fields=("imu",))[int(t)]
    assert not bool(item["imu_valid"][s]) and bool(item["imu_valid"].any())
    for name in ("imu_orientation", "imu_acceleration", "imu_gyro", "imu_magnetometer"):
        assert torch.isfinite(item[name]).all()
        assert float(item[name][s].abs().max()) == 0.0
    np.testing.assert_array_equal(item["imu_valid"].numpy(), take.imu_valid[t])


def test_only_the_asked_fields_are_read(folder, monkeypatch):
    ds = FrameDataset(folder, fields=("imu", "joints"))
    read = []
    original = h5py.Dataset.__getitem__

    def spy(self, index):
        read.append(self.name)
        return original(self, index)

    monkeypatch.setattr(h5py.Dataset, "__getitem__", spy)
    item = ds[5]
    assert set(item) == {"imu_orientation", "imu_acceleration", "imu_gyro", "imu_magnetometer", "imu_valid",
                         "joints", "joints_valid", "take_index", "frame"}  # fmt: skip
    assert read and not any(name.strip("/") in ("mattes", "semantic", "rgb", "labels") for name in read)
    read.clear()
    ds[6]
    assert read == []  # small arrays were loaded once, on opening the take


def test_windows_stay_inside_one_take(folder, takes):
    ds = WindowDataset(folder, fields=("mattes", "joints"), f=5)
    assert len(ds) == 2 * (FRAMES - 4)
    locations = [ds.item_location(i) for i in range(len(ds))]
    assert locations[0] == (0, 4) and locations[FRAMES - 4] == (1, 4) and locations[-1] == (1, FRAMES - 1)
    item = ds[FRAMES - 4 + 2]
    assert int(item["take_index"]) == 1 and int(item["frame"]) == 6
    assert item["mattes"].shape == (5,) + takes[1].mattes.shape[1:]
    np.testing.assert_allclose(item["mattes"].numpy(), takes[1].mattes[2:7], atol=1e-6)
    expected = select_joints(takes[1].joints[2:7], "tc17", root_relative=True)
    np.testing.assert_allclose(item["joints"].numpy(), expected, atol=1e-6)


def test_dataloader_with_workers_gives_the_same_batches(folder):
    ds = FrameDataset(folder, fields=("mattes", "imu", "joints"))
    ds[0]  # open a file in the parent first: workers must not reuse its handle
    serial = list(DataLoader(ds, batch_size=5, num_workers=0))
    parallel = list(DataLoader(ds, batch_size=5, num_workers=2))
    assert len(serial) == len(parallel) == 4
    for a, b in zip(serial, parallel):
        assert a.keys() == b.keys()
        for key in a:
            assert torch.equal(a[key], b[key]), key


@pytest.mark.parametrize("window", [1, 3])
def test_batch_reads_equal_collated_items(folder, window):
    ds = WindowDataset(folder, fields=("mattes", "semantic", "imu", "joints"), f=window)
    indices = [len(ds) - 1, 0, 5, FRAMES]  # across both takes, out of order
    batch = ds[indices]
    collated = torch.utils.data.default_collate([ds[i] for i in indices])
    assert batch.keys() == collated.keys()
    for key in batch:
        assert batch[key].dtype == collated[key].dtype and torch.equal(batch[key], collated[key]), key
    assert batch["mattes"].shape[:2] == ((4, window) if window > 1 else (4, 8))


def test_batch_loader_matches_the_default_loader(folder):
    ds = WindowDataset(folder, fields=("mattes", "imu", "joints"), f=2, uint8_images=True)
    assert ds[0]["mattes"].dtype == torch.uint8
    default = list(DataLoader(ds, batch_size=4, num_workers=0))
    for workers in (0, 2):
        batches = list(batch_loader(ds, batch_size=4, num_workers=workers))
        assert len(batches) == len(default)
        for a, b in zip(default, batches):
            assert all(torch.equal(a[k], b[k]) for k in a)
    shuffled = [b["frame"] for b in batch_loader(ds, batch_size=4, shuffle=True, seed=3)]
    again = [b["frame"] for b in batch_loader(ds, batch_size=4, shuffle=True, seed=3)]
    assert all(torch.equal(x, y) for x, y in zip(shuffled, again))
    order = torch.cat([b["take_index"] * 100 + b["frame"] for b in batch_loader(ds, batch_size=4, shuffle=True, seed=3)])
    assert sorted(order.tolist()) == sorted((torch.cat([b["take_index"] * 100 + b["frame"] for b in default])).tolist())


def test_pickled_dataset_reopens_its_files(folder):
    ds = WindowDataset(folder, fields=("semantic", "joints_world"), f=3)
    first = ds[2]
    copy = pickle.loads(pickle.dumps(ds))
    assert copy._cache == {}
    again = copy[2]
    assert all(torch.equal(first[k], again[k]) for k in first)


def test_options_and_bad_input(folder, tmp_path):
    assert FrameDataset(folder, fields=("joints",), joint_set="tc16", root_relative=False)[0]["joints"].shape == (16, 3)
    assert len(FrameDataset(folder, fields=("joints",), stride=3)) == len(range(0, 2 * FRAMES, 3))
    with pytest.raises(ConfigError, match="unknown dataset fields"):
        FrameDataset(folder, fields=("matte",))
    with pytest.raises(ConfigError, match="unknown joint set"):
        FrameDataset(folder, joint_set="h36m")
    with pytest.raises(InputFormatError, match="no 'rgb'|no rgb") as err:
        FrameDataset(folder, fields=("rgb",))
    assert "a_walk" in str(err.value) and "a_walk.h5" in str(err.value)
    with pytest.raises(InputFormatError, match="no complete take files"):
        FrameDataset(tmp_path)
    with pytest.raises(InputFormatError, match="incomplete take"):
        FrameDataset(folder / "d_interrupted.h5")
    with pytest.raises(InputFormatError, match="window"):
        WindowDataset(folder, f=FRAMES + 1)
    with pytest.raises(IndexError):
        FrameDataset(folder)[2 * FRAMES]
