"""Writing TOML: the derived configs a sweep makes (generate configs, IMU / detector presets,
camera rigs) are files a person can rerun by hand (``synthcap generate DIR/data/<job>/config.toml``).

Python reads TOML (:mod:`tomllib`) but writes none, and the configs here are plain tables of
strings, numbers, booleans, arrays and nested tables, so a small writer does: scalars and
arrays of scalars as ``key = value``, tables as ``[a.b]`` headers, arrays of tables as
``[[a]]``. Floats are written with :func:`repr` (round trip exact; ``inf`` / ``nan`` are
TOML words), strings as JSON strings (valid TOML basic strings).
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

from synthcap.errors import ConfigError
from synthcap.text_output import write_text_atomic

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(key: str) -> str:
    if not isinstance(key, str):
        raise ConfigError(f"TOML keys are strings, got {key!r}")
    return key if _BARE_KEY.match(key) else json.dumps(key)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + "}"
    raise ConfigError(f"cannot write {type(value).__name__} {value!r} as TOML")


def _is_table_array(value: Any) -> bool:
    return isinstance(value, (list, tuple)) and bool(value) and all(isinstance(v, dict) for v in value)


def _emit(table: dict[str, Any], path: list[str], lines: list[str]) -> None:
    nested = {k: v for k, v in table.items() if isinstance(v, dict) or _is_table_array(v)}
    for key, value in table.items():
        if key not in nested:
            lines.append(f"{_key(key)} = {_value(value)}")
    for key, value in nested.items():
        name = ".".join(_key(p) for p in path + [key])
        for item in value if isinstance(value, (list, tuple)) else [value]:
            lines.append("")
            lines.append(f"[[{name}]]" if isinstance(value, (list, tuple)) else f"[{name}]")
            _emit(item, path + [key], lines)


def dumps(table: dict[str, Any], header: str = "") -> str:
    """``table`` as TOML text (``header``: comment lines written first)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    _emit(table, [], lines)
    return "\n".join(lines).lstrip("\n") + "\n"


def write_toml(path: str | Path, table: dict[str, Any], header: str = "") -> Path:
    """Write ``table`` to ``path`` as TOML (``header``: comment lines first), atomically; returns the path."""
    return write_text_atomic(path, dumps(table, header))
