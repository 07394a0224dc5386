"""zlib compression that skips the work on runs of zero rows (mostly empty images).

:func:`compress_rows` returns a standard zlib stream (RFC 1950/1951: what HDF5's ``gzip``
filter and :func:`zlib.decompress` read) of an image-like byte array, made of pieces:

- runs of all-zero rows are encoded from cached pieces (``compressobj`` on ``2^k`` zero
  bytes, each ended by a full flush, so it is self-contained and byte aligned);
- the other rows are compressed by zlib (one raw-deflate ``compressobj``, a full flush
  after each run, so no run refers back into bytes zlib did not see);

then the final empty block and the Adler-32 of the whole array. Decompressing gives the
input bytes exactly; only the compressed representation differs from ``zlib.compress``.
The semantic channels (0.6 % non-zero pixels, zero in ~85 % of rows) compress several
times faster than with ``zlib.compress`` at the same level; dense data costs the same.
"""

from __future__ import annotations

import zlib
from functools import lru_cache

import numpy as np

ZLIB_HEADER = b"\x78\x01"  # deflate, 32 KiB window, "fastest" level flag (checksum-valid)
MIN_ZERO_ROWS = 32  # shorter zero runs stay inside the data run around them (a flush costs a block)
_WBITS_RAW = -15


def compress_rows(data: np.ndarray, row_bytes: int, level: int = 1) -> bytes:
    """A zlib stream of the C-order bytes of ``data``, zero rows encoded from cached pieces.

    Args:
        data: any array (its C-order bytes are compressed), e.g. an HDF5 chunk ``(n, H, W)``.
        row_bytes: bytes per row (for images the last axis times the item size);
            ``data.nbytes`` must be a multiple of it.
        level: zlib compression level of the non-zero runs (0-9).

    Returns:
        A standard zlib stream (RFC 1950) that :func:`zlib.decompress` and HDF5's ``gzip``
        filter decode to the bytes of ``data`` exactly.

    Raises:
        ValueError: ``row_bytes < 1`` or the bytes are not whole rows.
    """
    flat = np.ascontiguousarray(data).reshape(-1).view(np.uint8)
    if row_bytes < 1 or flat.size % row_bytes:
        raise ValueError(f"compress_rows: {flat.size} bytes are not rows of {row_bytes} bytes")
    pieces = [ZLIB_HEADER]
    packer = zlib.compressobj(level, zlib.DEFLATED, _WBITS_RAW)
    for start, stop, zero in _row_runs(flat.reshape(-1, row_bytes)):
        if zero:
            pieces.extend(_zero_pieces((stop - start) * row_bytes, level))
        else:
            pieces.append(packer.compress(flat[start * row_bytes : stop * row_bytes]))
            pieces.append(packer.flush(zlib.Z_FULL_FLUSH))
    pieces.append(packer.flush(zlib.Z_FINISH))  # the final (empty) block
    pieces.append(zlib.adler32(flat).to_bytes(4, "big"))
    return b"".join(pieces)


def _row_runs(rows: np.ndarray) -> list[tuple[int, int, bool]]:
    """``(start, stop, all_zero)`` runs of rows; zero runs shorter than MIN_ZERO_ROWS merge
    into their neighbours."""
    words = rows.view(np.uint64) if rows.shape[1] % 8 == 0 else rows
    nonzero = words.any(axis=1)
    edges = np.flatnonzero(nonzero[1:] != nonzero[:-1]) + 1
    bounds = [0, *edges.tolist(), len(nonzero)]
    runs: list[tuple[int, int, bool]] = []
    for start, stop in zip(bounds[:-1], bounds[1:]):
        zero = not nonzero[start] and stop - start >= MIN_ZERO_ROWS
        if runs and not zero and not runs[-1][2]:
            runs[-1] = (runs[-1][0], stop, False)
        else:
            runs.append((start, stop, zero))
    return runs


def _zero_pieces(nbytes: int, level: int) -> list[bytes]:
    """Self-contained raw-deflate pieces that decode to ``nbytes`` zero bytes."""
    return [_zero_piece(1 << k, level) for k in range(nbytes.bit_length()) if nbytes >> k & 1]


@lru_cache(maxsize=128)
def _zero_piece(nbytes: int, level: int) -> bytes:
    packer = zlib.compressobj(level, zlib.DEFLATED, _WBITS_RAW)
    return packer.compress(bytes(nbytes)) + packer.flush(zlib.Z_FULL_FLUSH)
