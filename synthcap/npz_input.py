"""``.npz`` files read with one error for every way they can be damaged.

``numpy.load`` raises many types for a file that is not an intact ``.npz``: ``OSError`` or
``ValueError`` (not a zip, pickled data refused), ``zipfile.BadZipFile`` (a truncated or
corrupted archive; not an ``OSError``), ``zlib.error`` / ``EOFError`` (a damaged member, only
when that array is read), ``NotImplementedError`` (an unknown compression method),
``MemoryError`` (a header claiming a huge shape), ``SyntaxError`` / ``tokenize.TokenError``
(an array header that is not a Python literal). :class:`NpzArrays` turns each into the
given :class:`~synthcap.errors.InputFormatError` type naming the file (and the array), so
the readers of predictions, pose priors, solved-IMU files, detections and clean plates need
no try of their own.
"""

from __future__ import annotations

import tokenize
import zipfile
import zlib
from pathlib import Path

import numpy as np

from synthcap.errors import InputFormatError

DAMAGE = (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, NotImplementedError, MemoryError,
          OverflowError, UnicodeDecodeError, SyntaxError, tokenize.TokenError)


class NpzArrays:
    """The arrays of an ``.npz`` file (pickles refused), read lazily; every failure raises
    ``error`` naming the file.

    Args:
        path: the file.
        what: what the file is, for the messages (``"predictions file"``).
        error: the :class:`~synthcap.errors.InputFormatError` subclass to raise.

    Raises:
        error: a missing file, a file that is not an ``.npz``, a damaged archive.
    """

    def __init__(self, path: str | Path, what: str = "npz file", error: type[InputFormatError] = InputFormatError):
        self.path, self.what, self.error = Path(path), what, error
        if not self.path.is_file():
            raise error(f"no such {what}", self.path)
        try:
            data = np.load(self.path, allow_pickle=False)
        except DAMAGE as exc:
            raise error(f"not a readable {what} (an .npz; {type(exc).__name__}: {exc})", self.path) from None
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise error(f"not a readable {what}: a single .npy array, expected an .npz archive", self.path)
        self._data = data

    @property
    def files(self) -> list[str]:
        """The array names."""
        return list(self._data.files)

    def __contains__(self, key: str) -> bool:
        return key in self._data.files

    def __getitem__(self, key: str) -> np.ndarray:
        """The array ``key``, read now.

        Raises:
            error: the file has no array ``key``, or its member is damaged.
        """
        if key not in self._data.files:
            shown = ", ".join(sorted(self._data.files)[:8]) or "none"
            raise self.error(f"{self.what} lacks the array {key!r} (has {shown})", self.path)
        try:
            return np.asarray(self._data[key])
        except DAMAGE as exc:
            raise self.error(f"array {key!r} of the {self.what} is damaged ({type(exc).__name__}: {exc})",
                             self.path) from None

    def get(self, key: str, default: np.ndarray | None = None) -> np.ndarray | None:
        """The array ``key`` if the file has it, else ``default``.

        Raises:
            error: the member is damaged.
        """
        return self[key] if key in self else default

    def close(self) -> None:
        """Close the file (also done on leaving a ``with`` block)."""
        self._data.close()

    def __enter__(self) -> "NpzArrays":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_npz(path: str | Path, what: str = "npz file", error: type[InputFormatError] = InputFormatError,
             keys: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
    """Arrays of an ``.npz`` file as a dict, read now (pickles refused).

    Args:
        path: the file.
        what: what the file is, for the messages (``"predictions file"``).
        error: the :class:`~synthcap.errors.InputFormatError` subclass to raise.
        keys: the arrays to read, each required; None reads every array.

    Returns:
        ``{name: array}`` in file order (or in the order of ``keys``).

    Raises:
        error: a missing file, a file that is not an ``.npz``, a damaged archive or member, or a
            key of ``keys`` it lacks.
    """
    with NpzArrays(path, what, error) as data:
        return {k: data[k] for k in (data.files if keys is None else keys)}


__all__ = ["NpzArrays", "read_npz"]
