"""Text files written atomically: the counterpart of :mod:`synthcap.text_input`.

A writer that is killed half-way must leave the old file or the new one, never half of one
that a later read takes as valid, so every text file the project writes (TotalCapture-format
exports, sweep tables and configs, take indexes, fine-tune records) goes through
:func:`write_text_atomic`: a temporary file beside the target, then one ``os.replace``.
"""

from __future__ import annotations

import os
from pathlib import Path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` through a temporary file and a rename.

    Args:
        path: the target file; its folder is created if missing.
        text: the whole contents.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OSError: the folder cannot be created or the file written (no temporary file is left).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
