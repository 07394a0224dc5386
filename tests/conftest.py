"""Fixtures shared by several test modules."""

from __future__ import annotations

import pytest
import torch


@pytest.fixture(scope="module")
def one_torch_thread():
    """Tiny nets on a shared 2-core machine: one intra-op thread avoids OpenMP spin
    contention (50x here). Use with ``pytestmark = pytest.mark.usefixtures("one_torch_thread")``."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def hdf5_contents(path) -> dict:
    """Every object of the HDF5 file ``path`` as comparable data: per group its attributes; per
    dataset its shape, dtype, chunks, filters, attributes and decoded bytes (so two files with
    equal contents compare equal whatever their byte layout)."""
    import h5py
    import numpy as np

    out = {}

    def attrs(obj) -> dict:
        return {k: (v.tobytes(), v.dtype.str) if isinstance(v, np.ndarray) else v for k, v in obj.attrs.items()}

    def visit(name, obj) -> None:
        if isinstance(obj, h5py.Dataset):
            data = obj[()]
            out[name] = ("dataset", obj.shape, obj.dtype.str, obj.chunks, obj.compression, obj.compression_opts,
                         obj.shuffle, attrs(obj), np.ascontiguousarray(data).tobytes())
        else:
            out[name] = ("group", attrs(obj))

    with h5py.File(path, "r") as f:
        out["/"] = ("group", attrs(f))
        f.visititems(visit)
    return out


@pytest.fixture
def take_contents():
    """:func:`hdf5_contents`: a take file's every dataset and attribute, for bitwise comparisons."""
    return hdf5_contents
