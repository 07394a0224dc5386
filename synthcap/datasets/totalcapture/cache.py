"""Import TotalCapture sequences into a cache of HDF5 take files (the synthetic takes' schema).

One file per sequence, ``<cache>/<take>.h5`` (``s1_walking2.h5``), written atomically by
:func:`synthcap.data.hdf5_take.write_take` (decoded mattes, semantic channels and, with
``options.pvh``, the PVH of every frame), so evaluation and training read the cache and
never decode video again. The file's ``attrs["options"]`` holds the options that shaped it
(:meth:`TotalCaptureOptions.for_take`, including the take's own offsets and the reader
version): a rerun reuses a complete file whose options match and rewrites any other.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Sequence

import h5py
from tqdm import tqdm

from synthcap.cameras import read_calibration
from synthcap.data.hdf5_take import TAKE_SUFFIX, is_complete, write_take
from synthcap.datasets.totalcapture.layout import TotalCaptureIndex, discover, normal_subject
from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.datasets.totalcapture.reader import SOURCE, TotalCaptureTake, missing_files, select_cameras
from synthcap.errors import ConfigError, InputFormatError

SequenceKey = tuple[str, str]


def parse_sequence(item: str | Sequence[str]) -> SequenceKey:
    """A sequence named in any accepted form, as ``(subject, sequence)``.

    Args:
        item: ``("S1", "walking2")``, ``"s1_walking2"`` or ``"S1/walking2"``.

    Returns:
        ``("S1", "walking2")``: subject canonical, sequence lower case.

    Raises:
        ConfigError: ``item`` has no subject and sequence, or the subject is not ``S<n>``.
    """
    if isinstance(item, str):
        parts = item.replace("/", "_").split("_", 1)
        if len(parts) != 2:
            raise ConfigError(f"sequence {item!r}: expected 's1_walking2', 'S1/walking2' or a (subject, sequence) pair")
    else:
        parts = list(item)
        if len(parts) != 2:
            raise ConfigError(f"sequence {item!r}: expected a (subject, sequence) pair")
    try:
        return normal_subject(parts[0]), parts[1].strip().lower()
    except InputFormatError as exc:
        raise ConfigError(f"sequence {item!r}: {exc}") from None


def cache_path(cache_dir: str | Path, key: SequenceKey) -> Path:
    """The take file of a sequence in the cache.

    Args:
        cache_dir: the cache folder.
        key: ``(subject, sequence)``, e.g. ``("S1", "walking2")``.

    Returns:
        ``<cache_dir>/s1_walking2.h5``.
    """
    return Path(cache_dir) / f"{key[0].lower()}_{key[1]}{TAKE_SUFFIX}"


def stored_options(path: str | Path) -> dict | None:
    """The options a complete TotalCapture take file was written with.

    Args:
        path: a take file (need not exist).

    Returns:
        Its :meth:`TotalCaptureOptions.for_take` dict; None when the file is missing,
        incomplete or not a TotalCapture take.
    """
    if not is_complete(path):
        return None
    with h5py.File(path, "r") as f:
        if f.attrs.get("source") != SOURCE:
            return None
        return json.loads(f.attrs["attrs"]).get("options")


def _readable(index: TotalCaptureIndex, key: SequenceKey, options: TotalCaptureOptions) -> list[str]:
    """What ``key`` lacks for ``options`` (empty when it can be read)."""
    src = index.sources[key]
    if src.calibration is None:
        return src.missing()
    numbers, _ = select_cameras(read_calibration(src.calibration), options.cameras, 0, src.calibration)
    return missing_files(src, numbers, options) + list(src.duplicates)


def _chosen(index: TotalCaptureIndex, sequences, options: TotalCaptureOptions) -> list[SequenceKey]:
    if sequences is not None:
        return [parse_sequence(s) for s in sequences]
    keys = []
    for key in index.sequences:
        missing = _readable(index, key, options)
        if missing:
            warnings.warn(f"skipping {key[0]} {key[1]}: {'; '.join(missing)}", stacklevel=3)
        else:
            keys.append(key)
    if not keys:
        raise InputFormatError("no complete TotalCapture sequence found under this root"
                               + (f" ({len(index.sequences)} incomplete)" if index.sequences else ""), index.root)
    return keys


def import_totalcapture(root: str | Path, cache_dir: str | Path, sequences: Sequence[str | Sequence[str]] | None = None,
                        options: TotalCaptureOptions = TotalCaptureOptions(), progress: bool = True,
                        overwrite: bool = False) -> list[Path]:
    """Cache TotalCapture sequences under ``cache_dir`` as HDF5 take files.

    Args:
        root: the dataset root, either layout (:mod:`.layout`).
        cache_dir: where the take files go (created).
        sequences: which to import, as ``("S1", "walking2")`` pairs or ``"s1_walking2"``
            strings, in the order the paths are returned; None: every sequence under the
            root that has the files ``options`` need (the others are skipped with a warning
            naming what they lack).
        options: what to make of them; stored in each file and compared on a rerun.
        progress: tqdm bars (one per take, in frames).
        overwrite: rewrite even files whose stored options match.

    Returns:
        The take files, one per sequence.

    Raises:
        InputFormatError: the root is not a folder or has no complete sequence, or a
            requested sequence is absent, lacks files, or has a malformed file.
        ConfigError: a sequence name is malformed.
    """
    index = discover(root)
    keys = _chosen(index, sequences, options)
    for key in keys:
        index.get(*key)  # fail early, before any long import, on a sequence that is not there
    paths = []
    for key in keys:
        path = cache_path(cache_dir, key)
        want = json.loads(json.dumps(options.for_take(f"{key[0].lower()}_{key[1]}")))
        if not overwrite and stored_options(path) == want:
            paths.append(path)
            continue
        take = TotalCaptureTake(index.get(*key), options)
        paths.append(_write(path, take, progress))
    return paths


def _write(path: Path, take: TotalCaptureTake, progress: bool) -> Path:
    if not progress:
        return write_take(path, take)
    with tqdm(total=take.num_frames, desc=take.info.name, unit="frame") as bar:
        return write_take(path, take, progress=bar.update)
