"""Training datasets over generated takes (:mod:`synthcap.data.torch_dataset`).

:class:`PVHDataset`: the stored PVH volumes of the takes (``synthcap generate`` with
``store_pvh = true``; ``(C, X, Y, Z)`` per frame, float16 on disk, float32 here) with the
frame's root-relative joints, optionally as windows of ``f`` frames and with IMU fields.
:class:`StreamWindows`: look-back windows over per-take feature arrays in memory (a
stream's per-frame joint estimates or IMU features) for the LSTM and fusion stages.
Both index items as :class:`~synthcap.data.torch_dataset.TakeDataset` does (a window ends
at frame t >= f - 1 of a take and never crosses takes) and read a list of indices as a
batch (``dataset[[i, j, ...]]``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from synthcap.data.hdf5_take import stored_grid
from synthcap.data.torch_dataset import TakeDataset
from synthcap.errors import InputFormatError
from synthcap.vision.voxel_grid import describe_grid, same_grid

CHANNELS = {"all": slice(None), "matte": slice(0, 1), "semantic": slice(1, None)}


class PVHDataset(Dataset):
    """Stored PVH volumes + targets. Item keys: ``pvh`` ((f,) C, X, Y, Z), ``joints`` (J, 3)
    of the last frame, ``joints_valid`` (J,), ``take_index``, ``frame``, and with ``imu`` the
    IMU fields of :class:`TakeDataset` over the window."""

    def __init__(self, source, window: int = 1, joint_set: str = "tc17", channels: str = "all", imu: bool = False):
        fields = ("joints", "imu") if imu else ("joints",)
        self.base = TakeDataset(source, fields=fields, window=window, joint_set=joint_set)
        self.window, self.imu = window, imu
        self.channels = CHANNELS[channels]
        self._files: dict[int, h5py.File] = {}
        self._pid = os.getpid()
        self.grid: dict | None = None  # the takes' PVH grid record (grid_record; all the same)
        first = None
        for path in self.base.paths:
            with h5py.File(path, "r") as f:
                if "pvh" not in f:
                    raise InputFormatError("take has no stored PVH; generate with [output] store_pvh = true", path)
                shape = f["pvh"].shape[1:]
                grid = stored_grid(f)
            if self.grid is None:
                self.grid, first = grid, path
            elif not same_grid(grid, self.grid):
                raise InputFormatError(f"takes of mixed PVH grids: this one has {describe_grid(grid)}, {first} has "
                                       f"{describe_grid(self.grid)} (one convnet takes one grid)", path)
        self.volume_shape = (len(range(shape[0])[self.channels]),) + tuple(shape[1:])
        if self.volume_shape[0] == 0:
            raise InputFormatError(f"take has no {channels!r} PVH channels (shape {shape})", self.base.paths[-1])

    def __len__(self) -> int:
        return len(self.base)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_files"] = {}
        return state

    def _file(self, k: int) -> h5py.File:
        if os.getpid() != self._pid:
            self._files, self._pid = {}, os.getpid()
        if k not in self._files:
            self._files[k] = h5py.File(self.base.paths[k], "r")
        return self._files[k]

    def __getitem__(self, index) -> dict[str, torch.Tensor]:
        single = isinstance(index, (int, np.integer))
        indices = [int(index)] if single else [int(i) for i in index]
        batch = self.base[indices]
        f = self.window
        out = np.empty((len(indices), f) + self.volume_shape, np.float32)
        for j, (k, t) in enumerate(zip(batch["take_index"].tolist(), batch["frame"].tolist())):
            out[j] = self._file(k)["pvh"][t - f + 1 : t + 1, self.channels]
        batch["pvh"] = torch.from_numpy(out[:, 0] if f == 1 else out)
        if f > 1:  # the target is the window's last frame
            batch["joints"], batch["joints_valid"] = batch["joints"][:, -1], batch["joints_valid"][:, -1]
        return {key: value[0] for key, value in batch.items()} if single else batch

    def close(self) -> None:
        """Close the PVH take files and the base dataset's."""
        for f in self._files.values():
            f.close()
        self._files = {}
        self.base.close()


def take_arrays(source, fields: Sequence[str], joint_set: str = "tc17") -> tuple[list[str], dict[str, list[np.ndarray]]]:
    """Every frame of every take of a source, as per-take arrays.

    Args:
        source: take files (:func:`~synthcap.data.hdf5_take.take_paths`).
        fields: the :class:`TakeDataset` fields to read (e.g. ``imu_orientation``).
        joint_set: the target joints.

    Returns:
        ``(take names, arrays)``: per output key of :class:`TakeDataset` (e.g. ``joints``
        ``(T_k, J, 3)`` root-relative metres, ``imu_orientation`` ``(T_k, 13, 4)`` wxyz), one array per take.
    """
    data = TakeDataset(source, fields=fields, window=1, joint_set=joint_set)
    batch = data[list(range(len(data)))]
    data.close()
    takes = batch["take_index"].numpy()
    split = {key: [value.numpy()[takes == k] for k in range(len(data.take_names))]
             for key, value in batch.items() if key not in ("take_index", "frame")}
    return list(data.take_names), split


def solved_imu_joints(solved_dir: str | Path, take_names: Sequence[str], frames: Sequence[int]) -> list[np.ndarray]:
    """The IMU solve's per-frame joints of each take.

    Args:
        solved_dir: the folder of ``<name>.npz`` files (key ``joints``), as ``synthcap solve-imu`` writes.
        take_names: the takes, in order.
        frames: each take's frame count T.

    Returns:
        One ``(T, J, 3)`` float32 array per take, root-relative metres, NaN -> 0.

    Raises:
        InputFormatError: (naming the file) an unreadable file or a wrong shape.
    """
    out = []
    for name, n in zip(take_names, frames):
        path = Path(solved_dir) / f"{name}.npz"
        try:
            with np.load(path) as z:
                joints = np.asarray(z["joints"], np.float32)
        except (OSError, KeyError, ValueError) as exc:
            raise InputFormatError(f"cannot read solved IMU joints (expected npz with 'joints' (T, J, 3)): {exc!r}", path) from None
        if joints.ndim != 3 or joints.shape[0] != n or joints.shape[2] != 3:
            raise InputFormatError(f"solved joints: expected ({n}, J, 3), got {joints.shape}", path)
        out.append(np.nan_to_num(joints))
    return out


class StreamWindows(Dataset):
    """Windows of ``window`` frames over per-take ``features`` (name -> list of ``(T_k, D)``)
    with the last frame's ``joints`` / ``joints_valid`` targets. ``window == 1`` drops the
    window axis."""

    def __init__(self, features: dict[str, list[np.ndarray]], joints: list[np.ndarray], valid: list[np.ndarray], window: int):
        lengths = [len(j) for j in joints]
        for name, arrays in features.items():
            if [len(a) for a in arrays] != lengths:
                raise InputFormatError(f"stream {name!r}: per-take frame counts {[len(a) for a in arrays]} != {lengths}")
        self.window = window
        self.features = {n: torch.from_numpy(np.concatenate([a.reshape(len(a), -1) for a in arrays]).astype(np.float32))
                         for n, arrays in features.items()}
        self.joints = torch.from_numpy(np.concatenate(joints).astype(np.float32))
        self.valid = torch.from_numpy(np.concatenate(valid))
        starts = np.cumsum([0] + lengths[:-1])
        self.ends = torch.from_numpy(np.concatenate([s + np.arange(window - 1, n) for s, n in zip(starts, lengths)]))
        if len(self.ends) == 0:
            raise InputFormatError(f"no take has {window} frames for a window")

    def __len__(self) -> int:
        return len(self.ends)

    def feature_dim(self, name: str) -> int:
        """The per-frame size D of the stream ``name``."""
        return int(self.features[name].shape[1])

    def __getitem__(self, index) -> dict[str, torch.Tensor]:
        single = isinstance(index, (int, np.integer))
        ends = self.ends[torch.as_tensor([int(index)] if single else [int(i) for i in index])]
        rows = ends[:, None] - torch.arange(self.window - 1, -1, -1)[None]
        batch = {n: (v[ends] if self.window == 1 else v[rows]) for n, v in self.features.items()}
        batch["joints"], batch["joints_valid"] = self.joints[ends], self.valid[ends]
        return {k: v[0] for k, v in batch.items()} if single else batch
