"""Text data files read strictly: decoding with the place of a bad byte, ASCII numbers.

Python's ``int`` and ``float`` accept more than a data file may hold: any Unicode decimal
digit (``float("١٢")`` is 12.0), underscores (``float("1_0")`` is 10.0) and surrounding
whitespace, while ``str.isdigit`` is true for superscripts that ``int`` refuses
(``"²".isdigit()``). The file formats synthcap reads (BVH, ASF/AMC, TotalCapture text
files, OpenPose file names) are ASCII, so their readers use these functions and report
anything else as malformed. ``nan`` and ``inf`` (any case) are numbers here; whether a
format allows them is the reader's decision.
"""

from __future__ import annotations

import re
from pathlib import Path

from synthcap.errors import InputFormatError

_INT = re.compile(r"[+-]?[0-9]+")
_NUMBER = r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[nN][aA][nN]|[iI][nN][fF](?:[iI][nN][iI][tT][yY])?)"
_FLOAT = re.compile(_NUMBER)
_FLOATS = re.compile(rf"(?:{_NUMBER} )*{_NUMBER}")
MAX_INT_DIGITS = 18  # fits int64: longer "whole numbers" are refused instead of growing without bound


def read_text(path: str | Path, error: type[InputFormatError], what: str = "file", encoding: str = "utf-8-sig") -> str:
    """The text of a data file, decoded strictly.

    Args:
        path: the file.
        error: the :class:`~synthcap.errors.InputFormatError` subclass to raise
            (``MotionFormatError`` for a BVH, ...).
        what: what the file is, for the message (``"BVH file"``).
        encoding: the codec; the default ``utf-8-sig`` drops a byte-order mark.

    Returns:
        The decoded text.

    Raises:
        error: the file is missing or unreadable, or holds a byte that is not ``encoding``
            (the message names the line and column of that byte).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"cannot read {what}: {exc.strerror or exc}", path) from None
    try:
        return data.decode(encoding)
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise error(
            f"byte 0x{data[exc.start]:02x} at column {column} is not {encoding.removesuffix('-sig').upper()} text; "
            f"expected a plain-text {what}",
            path,
            line,
        ) from None


def parse_int(token: str) -> int | None:
    """The whole number written in ``token``: an optional sign and at most :data:`MAX_INT_DIGITS`
    ASCII digits.

    Args:
        token: one whitespace-free token.

    Returns:
        The number, or None if ``token`` is anything else.
    """
    if len(token) > MAX_INT_DIGITS + 1 or not _INT.fullmatch(token):
        return None
    return int(token)


def parse_count(token: str) -> int | None:
    """A count: ASCII digits only (no sign, at most :data:`MAX_INT_DIGITS`).

    Args:
        token: one whitespace-free token.

    Returns:
        The count (``>= 0``), or None if ``token`` is anything else.
    """
    value = parse_int(token)
    return value if value is not None and token[0] not in "+-" else None


def parse_float(token: str) -> float | None:
    """The number written in ``token``: ASCII decimal or exponent form, ``nan``, ``inf``,
    ``infinity`` (any case).

    Args:
        token: one whitespace-free token.

    Returns:
        The number, or None if ``token`` is anything else.
    """
    if not _FLOAT.fullmatch(token):
        return None
    return float(token)


def parse_floats(tokens: list[str]) -> list[float] | None:
    """Every token as a number (:func:`parse_float`).

    Args:
        tokens: whitespace-free tokens.

    Returns:
        The numbers in order, or None if any token is not one.
    """
    out = []
    for token in tokens:
        value = parse_float(token)
        if value is None:
            return None
        out.append(value)
    return out


def all_numbers(tokens: list[str]) -> bool:
    """Whether every token is a number in the sense of :func:`parse_float` (one regex pass: fast
    on the hundreds of thousands of tokens of a motion file).

    Args:
        tokens: whitespace-free tokens.

    Returns:
        True if all are numbers (also for no tokens).
    """
    return not tokens or _FLOATS.fullmatch(" ".join(tokens)) is not None
