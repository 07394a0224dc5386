"""PyTorch datasets over a folder of generated takes: random access by frame or by window.

:class:`FrameDataset` gives one frame of one take per item; :class:`WindowDataset` the
``f`` frames ending at frame ``t`` of one take (the LSTMs' look-back; windows never cross
takes, so a take of ``T`` frames gives ``T - f + 1`` windows). Items are dicts of torch
tensors, and only the fields asked for are read (an IMU-only model never decodes an image):

==================  ==============================  =========================================
field               tensor (per frame)              meaning
==================  ==============================  =========================================
``mattes``          ``(V, H, W)`` float32           soft foreground occupancy in [0, 1]
                                                    (uint8 x 255 with ``uint8_images``)
``semantic``        ``(V, C, H, W)`` float32        semantic channels in [0, 1] (ditto)
``rgb``             ``(V, H, W, 3)`` uint8          RGB renders as stored
``labels``          ``(V, H, W)`` uint8             part labels (0 background)
``imu``             ``imu_orientation (S, 4)``,     as :class:`synthcap.data.sample.Sample`,
                    ``imu_acceleration``,           float32, NaN (dropouts) replaced by 0;
                    ``imu_gyro``,                   ``imu_valid (S,)`` bool says which
                    ``imu_magnetometer (S, 3)``,    sensors are real
                    ``imu_valid (S,)`` bool
``joints``          ``(J, 3)`` float32              target: ``joint_set`` joints (``tc17``),
                                                    root-relative (Hips subtracted) by default,
                                                    metres; NaN -> 0 and ``joints_valid (J,)``
``joints_world``    ``(21, 3)`` float32             TC21 world joints, metres, Z up; NaN -> 0
                                                    and ``joints_world_valid (21,)``
==================  ==============================  =========================================

Every item also has ``take_index`` (int64, index into :attr:`TakeDataset.take_names`) and
``frame`` (int64, the frame index in its take; for a window, the last frame ``t``). A window
item has a leading ``f`` axis on every per-frame field.

Batches: ``dataset[[i, j, ...]]`` reads a whole batch straight into preallocated tensors
(decompressing each chunk into place); :func:`batch_loader` makes a DataLoader that asks for
batches that way, which avoids the default collate's copy of every image (the dominant cost
for full-size multi-view images, see ``scripts/bench_dataset.py``). A plain
``DataLoader(dataset, batch_size=...)`` works as well.

Workers: HDF5 handles do not survive ``fork``, so files are opened lazily, on first use, in
the process that uses them (the handle cache is keyed by process id and dropped when
pickled); this works with ``DataLoader(num_workers=N)`` under fork and spawn. The small
per-frame arrays (IMU, joints) of a take are read into memory when its file is opened; images
are read per item from their chunks.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Sequence

import h5py
import numpy as np
import torch
from torch.utils.data import BatchSampler, DataLoader, Dataset, RandomSampler, SequentialSampler, get_worker_info

from synthcap.data.hdf5_take import open_take, take_paths
from synthcap.data.sample import Take, select_joints
from synthcap.errors import ConfigError, InputFormatError
from synthcap.motion.joint_sets import JOINT_SETS

IMAGE_FIELDS = ("mattes", "semantic", "rgb", "labels")
FIELDS = IMAGE_FIELDS + ("imu", "joints", "joints_world")
DEFAULT_FIELDS = ("mattes", "semantic", "imu", "joints")
IMU_ARRAYS = ("imu_orientation", "imu_acceleration", "imu_gyro", "imu_magnetometer")
# Images stored as uint8 hold value * 255 (mattes, semantic); rgb and labels stay uint8.
UNIT_SCALED = ("mattes", "semantic")


def _open(path: Path) -> Take:
    return open_take(path)


def _check_fields(fields: Iterable[str]) -> tuple[str, ...]:
    fields = tuple(dict.fromkeys(fields))
    unknown = [f for f in fields if f not in FIELDS]
    if unknown:
        raise ConfigError(f"unknown dataset fields {unknown}; choose from {', '.join(FIELDS)}")
    if not fields:
        raise ConfigError(f"no dataset fields asked for; choose from {', '.join(FIELDS)}")
    return fields


def _zero_nan(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """float32 copy with NaN -> 0, and the mask (last axis reduced) of entries that were finite."""
    finite = np.isfinite(values)
    return np.where(finite, values, 0.0).astype(np.float32), finite.all(axis=-1)


def _read_into(source, frames: slice, dest: np.ndarray) -> None:
    """Frames ``frames`` of ``source`` (an h5py dataset: decompressed straight into ``dest``)."""
    if isinstance(source, h5py.Dataset):
        source.read_direct(dest, source_sel=np.s_[frames])
    else:
        dest[...] = np.asarray(source[frames])


def _allocate(shape: tuple[int, ...], dtype: np.dtype, shared: bool) -> torch.Tensor:
    """An empty tensor, in shared memory if ``shared`` (a batch a worker hands over without a copy)."""
    out = torch.empty(0, dtype=torch.from_numpy(np.empty(0, dtype)).dtype)
    if not shared:
        return out.new_empty(shape)
    storage = out._typed_storage()._new_shared(int(np.prod(shape)), device=out.device)
    return out.new(storage).view(shape)


class _OpenTake:
    """One take opened in this process: its image datasets (read per item) and, in memory, its
    small per-frame arrays already in output form (float32, NaN -> 0, validity masks)."""

    def __init__(self, path: Path, fields: tuple[str, ...], joint_set: str, root_relative: bool, uint8_images: bool):
        self.take = _open(path)
        self.path = path
        self.uint8_images = uint8_images
        self.images = {f: self._stored(f) for f in fields if f in IMAGE_FIELDS}
        self.arrays: dict[str, np.ndarray] = {}
        self._scratch: dict[tuple, np.ndarray] = {}
        if "imu" in fields:
            for name in IMU_ARRAYS:
                self.arrays[name], _ = _zero_nan(np.asarray(getattr(self.take, name)[:]))
            self.arrays["imu_valid"] = np.asarray(self.take.imu_valid[:], dtype=bool)
        world = np.asarray(self.take.joints[:], dtype=np.float64)
        if "joints" in fields:
            self.arrays["joints"], self.arrays["joints_valid"] = _zero_nan(select_joints(world, joint_set, root_relative))
        if "joints_world" in fields:
            self.arrays["joints_world"], self.arrays["joints_world_valid"] = _zero_nan(world)

    def _stored(self, field: str):
        """The on-disk (uint8) dataset of an image field when the take has an open HDF5 file, else
        the take's array; InputFormatError when the take lacks the field."""
        if getattr(self.take, field) is None:
            raise InputFormatError(
                f"take {self.take.info.name!r} has no {field!r} stored; drop it from the dataset's fields", self.path
            )
        file = getattr(self.take, "file", None)
        if file is not None and field in file:
            return file[field]
        return getattr(self.take, field)

    def layout(self) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
        """Output key -> (per-frame shape, dtype)."""
        out = {}
        for field, source in self.images.items():
            scaled = field in UNIT_SCALED and source.dtype == np.uint8 and not self.uint8_images
            out[field] = (tuple(source.shape[1:]), np.dtype(np.float32) if scaled else np.dtype(source.dtype))
        for key, values in self.arrays.items():
            out[key] = (values.shape[1:], values.dtype)
        return out

    def fill(self, key: str, frames: slice, dest: np.ndarray) -> None:
        """Write ``key`` of ``frames`` into ``dest`` (shape ``(len(frames), ...)``)."""
        if key not in self.images:
            dest[...] = self.arrays[key][frames]
            return
        source = self.images[key]
        if dest.dtype == source.dtype:
            _read_into(source, frames, dest)
            return
        scratch = self._scratch.get((key, dest.shape))
        if scratch is None:
            scratch = self._scratch[(key, dest.shape)] = np.empty(dest.shape, source.dtype)
        _read_into(source, frames, scratch)
        np.multiply(scratch, np.float32(1.0 / 255.0), out=dest)

    def close(self) -> None:
        self.images, self._scratch = {}, {}
        close = getattr(self.take, "close", None)
        if close is not None:
            close()


class TakeDataset(Dataset):
    """Windows of ``window`` consecutive frames over the takes of ``source``.

    ``dataset[i]`` is one item; ``dataset[[i, j, ...]]`` a whole batch (every tensor with a
    leading batch axis), read straight into the batch's tensors: no per-item tensors and no
    collate copy. :func:`batch_loader` builds a DataLoader that asks for batches this way.

    Args:
        source: a generated folder, one take file, or a list of take files (see :func:`take_paths`).
        fields: which of :data:`FIELDS` to read (default :data:`DEFAULT_FIELDS`).
        window: frames per item (1: single frames without the leading axis).
        joint_set: ``tc17`` (the paper), ``tc16`` or ``tc21`` for the ``joints`` target.
        root_relative: subtract the Hips from the ``joints`` target (metres).
        stride: keep every ``stride``-th item position (frame subsampling); 1 keeps all.
        uint8_images: give ``mattes`` and ``semantic`` as the stored uint8 (value x 255) and
            leave the scaling to the consumer (e.g. on the GPU): a quarter of the bytes to
            convert, collate and pass between worker processes.
    """

    def __init__(
        self,
        source: str | Path | Sequence[str | Path],
        fields: Sequence[str] = DEFAULT_FIELDS,
        window: int = 1,
        joint_set: str = "tc17",
        root_relative: bool = True,
        stride: int = 1,
        uint8_images: bool = False,
    ):
        if window < 1 or stride < 1:
            raise ConfigError(f"window and stride must be >= 1, got window={window}, stride={stride}")
        self.fields = _check_fields(fields)
        self.window = int(window)
        self.joint_set = joint_set
        self.root_relative = root_relative
        self.uint8_images = uint8_images
        if joint_set not in JOINT_SETS:
            raise ConfigError(f"unknown joint set {joint_set!r}; choose from {', '.join(JOINT_SETS)}")
        self.paths = take_paths(source)
        self.take_names, frames = self._scan()
        self._index = self._items(frames, stride)
        self._cache: dict[int, _OpenTake] = {}
        self._pid = os.getpid()

    def _scan(self) -> tuple[list[str], np.ndarray]:
        """Take names and frame counts, each file opened and closed again in this process."""
        names, frames = [], []
        for path in self.paths:
            take = _open(path)
            try:
                names.append(take.info.name)
                frames.append(take.num_frames)
                missing = [f for f in IMAGE_FIELDS if f in self.fields and getattr(take, f) is None]
            finally:
                getattr(take, "close", lambda: None)()
            if missing:
                raise InputFormatError(
                    f"take {names[-1]!r} has no {', '.join(missing)} stored; drop {missing} from fields "
                    "or regenerate with them stored",
                    path,
                )
        return names, np.asarray(frames, dtype=np.int64)

    def _items(self, frames: np.ndarray, stride: int) -> np.ndarray:
        """``(N, 2)`` rows ``(take index, last frame t)`` of every window."""
        rows = [
            np.stack([np.full(max(n - self.window + 1, 0), k), np.arange(self.window - 1, n)], axis=1)
            for k, n in enumerate(frames)
        ]
        index = np.concatenate(rows)[::stride] if rows else np.zeros((0, 2), np.int64)
        if len(index) == 0:
            raise InputFormatError(f"no take has {self.window} frames for a window", self.paths[0])
        return index.astype(np.int64)

    def __len__(self) -> int:
        return len(self._index)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_cache"] = {}  # h5py handles are not picklable nor shareable across processes
        return state

    def _take(self, k: int) -> _OpenTake:
        if os.getpid() != self._pid:  # forked: the parent's handles must not be used here
            self._cache, self._pid = {}, os.getpid()
        opened = self._cache.get(k)
        if opened is None:
            opened = self._cache[k] = _OpenTake(
                self.paths[k], self.fields, self.joint_set, self.root_relative, self.uint8_images
            )
        return opened

    def item_location(self, i: int) -> tuple[int, int]:
        """Where item ``i`` lies.

        Args:
            i: item index (negative counts from the end).

        Returns:
            ``(take index, last frame t)``: index into :attr:`take_names` and 0-based frame.

        Raises:
            IndexError: ``i`` is out of range.
        """
        if not -len(self) <= i < len(self):
            raise IndexError(f"item {i} out of range for a dataset of {len(self)} items")
        k, t = self._index[i]
        return int(k), int(t)

    def __getitem__(self, index) -> dict[str, torch.Tensor]:
        if isinstance(index, (int, np.integer)) or (torch.is_tensor(index) and index.ndim == 0):
            return {key: value[0] for key, value in self._batch([int(index)], shared=False).items()}
        return self._batch([int(i) for i in index], shared=get_worker_info() is not None)

    def _batch(self, indices: list[int], shared: bool) -> dict[str, torch.Tensor]:
        locations = [self.item_location(i) for i in indices]
        takes = {k: self._take(k) for k, _ in locations}
        layout = self._layout(takes)
        f, b = self.window, len(indices)
        out = {key: _allocate((b, f) + shape, dtype, shared) for key, (shape, dtype) in layout.items()}
        views = {key: value.numpy() for key, value in out.items()}
        for j, (k, t) in enumerate(locations):
            frames = slice(t - f + 1, t + 1)
            for key, dest in views.items():
                takes[k].fill(key, frames, dest[j])
        if f == 1:
            out = {key: value[:, 0] for key, value in out.items()}
        out["take_index"] = torch.tensor([k for k, _ in locations], dtype=torch.int64)
        out["frame"] = torch.tensor([t for _, t in locations], dtype=torch.int64)
        return out

    def _layout(self, takes: dict[int, _OpenTake]) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
        layouts = {k: opened.layout() for k, opened in takes.items()}
        first, layout = next(iter(layouts.items()))
        for k, other in layouts.items():
            if other != layout:
                raise InputFormatError(
                    f"takes {self.take_names[first]!r} and {self.take_names[k]!r} have different array shapes "
                    f"({layout} vs {other}) and cannot share a batch",
                    self.paths[k],
                )
        return layout

    def close(self) -> None:
        """Close the files this process opened (they reopen on next use)."""
        for opened in self._cache.values():
            opened.close()
        self._cache = {}


def batch_loader(
    dataset: TakeDataset,
    batch_size: int = 32,
    shuffle: bool = False,
    num_workers: int = 0,
    drop_last: bool = False,
    seed: int | None = None,
    **options,
) -> DataLoader:
    """A DataLoader yielding batches of ``dataset`` read whole (``dataset[list of indices]``).

    Equivalent to ``DataLoader(dataset, batch_size, shuffle)`` with the default collate, but
    each batch is read straight into its tensors (in shared memory inside workers).

    Args:
        dataset: the takes.
        batch_size: items per batch.
        shuffle: random order (each epoch anew).
        num_workers: DataLoader worker processes (0: read in this process).
        drop_last: drop a last batch smaller than ``batch_size``.
        seed: fixes the shuffle order; None draws it from torch's global generator.
        **options: passed to the DataLoader (``pin_memory``, ``persistent_workers``, ...).

    Returns:
        The DataLoader; each batch is a dict of tensors with a leading batch axis (see the
        module doc for the fields).
    """
    generator = None if seed is None else torch.Generator().manual_seed(int(seed))
    order = RandomSampler(dataset, generator=generator) if shuffle else SequentialSampler(dataset)
    sampler = BatchSampler(order, batch_size, drop_last)
    return DataLoader(dataset, sampler=sampler, batch_size=None, num_workers=num_workers, **options)


class FrameDataset(TakeDataset):
    """Single frames of a generated folder (see :class:`TakeDataset`; ``window=1``)."""

    def __init__(self, source, fields: Sequence[str] = DEFAULT_FIELDS, **options):
        super().__init__(source, fields, window=1, **options)


class WindowDataset(TakeDataset):
    """Windows of ``f`` frames ending at each frame ``t >= f - 1`` of a take (see :class:`TakeDataset`)."""

    def __init__(self, source, fields: Sequence[str] = DEFAULT_FIELDS, f: int = 5, **options):
        super().__init__(source, fields, window=f, **options)
