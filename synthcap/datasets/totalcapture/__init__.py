"""The real TotalCapture dataset as the project's one sample type.

:func:`discover` finds the files of either layout (:mod:`.layout`), :func:`read_sequence`
turns one sequence into a :class:`TotalCaptureTake` (:mod:`.reader`; videos streamed,
:mod:`.video`), :func:`import_totalcapture` caches sequences as HDF5 take files
(:mod:`.cache`); ``synthcap import-totalcapture`` is :mod:`.cli`.

Names are imported on first use, so ``synthcap`` commands that only build their parser
(:mod:`.cli`) do not load the readers, OpenCV and torch.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    "import_totalcapture": "cache", "parse_sequence": "cache",
    "SequenceSources": "layout", "TotalCaptureIndex": "layout", "discover": "layout",
    "TotalCaptureOptions": "options",
    "TotalCaptureTake": "reader", "read_sequence": "reader",
}  # fmt: skip
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
