"""Atomic binary writes (numpy, torch): a failed write leaves the old file and no temporary file."""

import numpy as np
import pytest
import torch

from synthcap.atomic_write import write_atomic
from synthcap.training.trainer import _save


def test_npz_writer_gets_a_temporary_file_it_does_not_rename(tmp_path):
    """``np.savez`` appends ``.npz`` to a name without it: the suffix keeps the temporary
    name what the rename expects."""
    target = tmp_path / "sub" / "p.npz"
    seen = []

    def write(tmp):
        seen.append(tmp.name)
        np.savez(tmp, a=np.arange(3))

    assert write_atomic(target, write, ".npz") == target
    assert seen[0].startswith(".p.npz.") and seen[0].endswith(".partial.npz")
    with np.load(target) as z:
        assert z["a"].tolist() == [0, 1, 2]
    assert [p.name for p in target.parent.iterdir()] == ["p.npz"]


def test_a_writer_failing_half_way_keeps_the_old_file(tmp_path):
    target = tmp_path / "p.npz"
    np.savez(target, a=np.zeros(2))

    def half(tmp):
        tmp.write_bytes(b"PK\x03\x04 half a zip")
        raise KeyboardInterrupt  # killed mid-write

    with pytest.raises(KeyboardInterrupt):
        write_atomic(target, half, ".npz")
    with np.load(target) as z:
        assert z["a"].tolist() == [0.0, 0.0]
    assert [p.name for p in tmp_path.iterdir()] == ["p.npz"]


def test_checkpoint_save_goes_through_it(tmp_path):
    """A checkpoint whose state cannot be pickled leaves the previous one whole."""
    path = tmp_path / "last.pt"
    _save({"step": 1}, path)
    with pytest.raises(Exception):
        _save({"step": 2, "bad": lambda: None}, path)
    assert torch.load(path)["step"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["last.pt"]
