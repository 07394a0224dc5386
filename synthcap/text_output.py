"""Text files written atomically: the counterpart of :mod:`synthcap.text_input`.

A writer that is killed half-way must leave the old file or the new one, never half of one
that a later read takes as valid, so every text file the project writes (TotalCapture-format
exports, sweep tables and configs, take indexes, fine-tune records) goes through
:func:`write_text_atomic`: :func:`synthcap.atomic_write.write_atomic` of the text.
"""

from __future__ import annotations

from pathlib import Path

from synthcap.atomic_write import write_atomic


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
    return write_atomic(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))
