"""What a synthetic take records of what made it: its input tables and their digest.

A take made by the synthesizer stores, besides its :class:`~synthcap.synth.synthesis.TakeSpec`
(names of presets and files), the *resolved contents* of every asset it was made with (the
IMU preset, the rig, the body shape, the plate, the matte faults, the 2D detector, the
vision settings, the motion file's hash): one JSON table per asset (``attrs["inputs"]``, a
root attribute ``inputs`` of the take file), and one digest of them all
(``attrs["inputs_digest"]``, root attribute ``inputs_digest``): the sha256 of the canonical
JSON of the tables, the spec and the synthesis version (:func:`inputs_digest`).

A generator that finds a take whose stored digest differs from the digest of what it would
make now redoes the take, and :func:`changed_inputs` names what differs (``imu:
accelerometer.bias_ramp``). The tables are plain data (numbers, strings, lists, tables), so
any reader of the file sees them.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from pathlib import PurePath
from typing import Any

import numpy as np

NOT_RECORDED = "not recorded (made by an older synthcap)"


def plain(value: Any) -> Any:
    """``value`` as JSON data: dataclasses as tables, numpy arrays and tuples as lists, numpy
    scalars as Python numbers, paths as strings (keys as strings)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, PurePath):
        return str(value)
    return value


def canonical_json(value: Any) -> str:
    """The one JSON text of ``value`` (:func:`plain` data): keys sorted, no spaces, floats
    as Python's shortest round-trip repr, non-finite floats as the strings ``"nan"``,
    ``"inf"``, ``"-inf"`` (so the text is strict JSON)."""
    return json.dumps(_finite(plain(value)), sort_keys=True, separators=(",", ":"), allow_nan=False)


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    return value


def inputs_digest(tables: dict[str, Any], spec: dict[str, Any], synthesis_version: int) -> str:
    """sha256 (hex) of the canonical JSON of a take's input ``tables``, its ``spec``
    (``TakeSpec.to_dict()``) and the ``synthesis_version`` that made it."""
    text = canonical_json({"inputs": tables, "spec": spec, "synthesis_version": int(synthesis_version)})
    return hashlib.sha256(text.encode()).hexdigest()


def changed_inputs(old: dict[str, Any] | None, new: dict[str, Any], limit: int = 3) -> list[str]:
    """What differs between the ``old`` and ``new`` input records.

    Args:
        old: the stored record (``{"inputs": tables, "spec": ..., "synthesis_version": ...}``),
            or None when the take recorded none.
        new: the record of what would be made now, same layout.
        limit: most dotted keys named per changed table; the rest are counted (``(+2 more)``).

    Returns:
        One line per changed part: ``"synthesis_version"``, ``"spec: key, ..."`` and one
        ``"table: key.path, ..."`` per changed input table (``"imu: accelerometer.bias_ramp"``);
        ``[NOT_RECORDED]`` when ``old`` is None; empty when nothing differs.
    """
    if old is None:
        return [NOT_RECORDED]
    out = []
    for section in ("synthesis_version", "spec"):
        if plain(old.get(section)) != plain(new.get(section)):
            keys = _diff(plain(old.get(section)), plain(new.get(section)), "")
            out.append(section if section == "synthesis_version" else f"spec: {_keys(keys, limit)}")
    old_t, new_t = old.get("inputs") or {}, new.get("inputs") or {}
    for name in sorted(set(old_t) | set(new_t)):
        keys = _diff(plain(old_t.get(name)), plain(new_t.get(name)), "")
        if keys:
            out.append(f"{name}: {_keys(keys, limit)}")
    return out


def _keys(keys: list[str], limit: int) -> str:
    more = f" (+{len(keys) - limit} more)" if len(keys) > limit else ""
    return ", ".join(k or "(whole table)" for k in keys[:limit]) + more


def _diff(a: Any, b: Any, at: str) -> list[str]:
    """Dotted paths where the plain values ``a`` and ``b`` differ (lists compare whole)."""
    if isinstance(a, dict) and isinstance(b, dict):
        keys: list[str] = []
        for k in sorted(set(a) | set(b)):
            keys += _diff(a.get(k), b.get(k), f"{at}.{k}" if at else k)
        return keys
    return [] if _finite(a) == _finite(b) else [at]


__all__ = ["NOT_RECORDED", "canonical_json", "changed_inputs", "inputs_digest", "plain"]
