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


@pytest.fixture
def take_contents():
    """:func:`synthcap.data.hdf5_take.file_contents`: a take file's every dataset and attribute,
    for bitwise comparisons of two files."""
    from synthcap.data.hdf5_take import file_contents

    return file_contents
