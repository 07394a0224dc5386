"""Files written atomically, whatever writes them (numpy, torch, text).

A writer that is killed half-way must leave the old file or the new one, never half of one
that a later read takes as valid: :func:`write_atomic` lets the writer fill a temporary file
beside the target (``.<name>.<pid>.partial<suffix>``: hidden, named after the process, so
two processes never share one) and renames it over the target in one ``os.replace``; the
temporary file is removed whatever happens. :mod:`synthcap.text_output` is its text case;
take files (HDF5, written chunk by chunk and resumable) have their own scheme in
:mod:`synthcap.data.hdf5_take`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable


def write_atomic(path: str | Path, write: Callable[[Path], object], suffix: str = "") -> Path:
    """Write ``path`` by ``write(tmp)`` into a temporary file, then a rename.

    Args:
        path: the target file; its folder is created if missing.
        write: fills the file it is given (the whole contents).
        suffix: the temporary file's ending, for writers that add one otherwise
            (``".npz"`` for ``np.savez``).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OSError: the folder cannot be created or the file written or renamed; whatever
            ``write`` raises. No temporary file is left and ``path`` is as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.partial{suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
