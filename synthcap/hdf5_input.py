"""HDF5 files from outside: refuse the damage that makes libhdf5 itself hang.

libhdf5 (1.14.6 and 2.0.0 alike) decodes a global heap collection (``GCOL``, where
variable-length strings live) with a loop that advances by each object's recorded size;
a free-space object (index 0) recorded with size 0 never advances, and the first read of
any variable-length string in that collection spins forever in native code, where no
Python timeout reaches. :func:`check_global_heaps` walks every collection of a file the
way the library does, before h5py reads one, and names the file and byte offset instead.
"""

from __future__ import annotations

import mmap
import struct
from pathlib import Path

from synthcap.errors import InputFormatError

_SIGNATURE = b"GCOL\x01\x00\x00\x00"  # signature, version 1, three reserved bytes
_HEADER = 16  # signature + version + reserved + 8-byte collection size
_OBJECT_HEADER = struct.Struct("<HHIQ")  # heap index, reference count, reserved, object size
_MIN_COLLECTION = 4096  # libhdf5 never writes a smaller collection


def check_global_heaps(path: str | Path) -> None:
    """Refuse an HDF5 file whose global heap would make libhdf5 loop forever.

    Missing or empty files pass (h5py reports those itself). Costs one scan of the file for
    the collection signature.

    Args:
        path: the HDF5 file.

    Raises:
        InputFormatError: a global heap collection of ``path`` holds a free-space object of
            size 0 (the message gives the collection's and the object's byte offsets).
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            if fh.seek(0, 2) < _HEADER:
                return
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as data:
                _check_collections(data, path)
    except OSError:
        return


def _check_collections(data: mmap.mmap, path: Path) -> None:
    start = data.find(_SIGNATURE)
    while start >= 0:
        (size,) = struct.unpack_from("<Q", data, start + 8)
        if _MIN_COLLECTION <= size <= len(data) - start:
            _check_objects(data, start, size, path)
        start = data.find(_SIGNATURE, start + 1)


def _check_objects(data: mmap.mmap, start: int, size: int, path: Path) -> None:
    end, p = start + size, start + _HEADER
    while p + _OBJECT_HEADER.size <= end:
        index, _, _, obj_size = _OBJECT_HEADER.unpack_from(data, p)
        step = obj_size if index == 0 else _OBJECT_HEADER.size + -(-obj_size // 8) * 8
        if step == 0:
            raise InputFormatError(
                f"damaged HDF5 global heap at byte {start} (free-space object of size 0 at byte {p}): "
                "libhdf5 would hang reading its strings", path)
        p += step
