"""Typed configuration: frozen dataclasses built from TOML tables, validated at the edge.

:func:`from_table` checks every key of a table against the dataclass's fields and type
hints (bool, int, float, str, ``X | None``, ``tuple[...]``, nested dataclasses) and the
optional field metadata ``choices`` / ``min`` (with ``exclusive``) / ``max`` (bounds apply to
each element of a tuple); :func:`bounded` declares such a field. Any problem
raises :class:`~synthcap.errors.ConfigError` naming the place and the dotted key, e.g.
``xsens.toml: gyro.noise_density must be >= 0, got -1``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from typing import Any, TypeVar

from synthcap.errors import ConfigError

T = TypeVar("T")


def from_table(cls: type[T], table: Any, where: str, base: T | None = None, prefix: str = "") -> T:
    """Build dataclass ``cls`` from ``table`` (over ``base``'s values, else the defaults).

    Args:
        cls: a dataclass type.
        table: the parsed TOML table.
        where: the place for messages (a file name, ``"path.toml: [optim]"``).
        base: values for the keys the table leaves out (default: the dataclass defaults).
        prefix: dotted key prefix of this table inside the file (for nested tables).

    Returns:
        The dataclass instance; a key the table leaves out takes ``base``'s value or the default.

    Raises:
        ConfigError: naming ``where`` and the dotted key, for a table that is not a table, an
            unknown or (without ``base``) missing key, a value of the wrong type or out of range,
            or one the dataclass's ``__post_init__`` refuses.
    """
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: [{prefix.rstrip('.') or 'top level'}] must be a table, got {type(table).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(
            f"{where}: unknown key(s) {', '.join(prefix + k for k in unknown)}; allowed: {', '.join(fields)}"
        )
    values = {}
    for name, value in table.items():
        key = prefix + name
        values[name] = _coerce(hints[name], value, where, key)
        _check_range(fields[name].metadata, values[name], where, key)
    if base is None:
        missing = [n for n, f in fields.items() if n not in table and _required(f)]
        if missing:
            raise ConfigError(f"{where}: missing key(s) {', '.join(prefix + n for n in missing)}")
    try:
        return dataclasses.replace(base, **values) if base is not None else cls(**values)
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: [{prefix.rstrip('.') or cls.__name__}] {exc}") from None


def bounded(
    default: Any = dataclasses.MISSING, lo: float | None = None, hi: float | None = None, exclusive: bool = False
) -> Any:
    """A dataclass field whose value(s) must lie in ``[lo, hi]`` (``(lo, hi]`` if exclusive).

    Args:
        default: the field's default; left out, the key is required.
        lo: the lowest value allowed (None: no lower bound); applies to each element of a tuple.
        hi: the highest value allowed (None: no upper bound).
        exclusive: ``lo`` itself is not allowed.

    Returns:
        A :func:`dataclasses.field` carrying the bounds as metadata, checked by :func:`from_table`.
    """
    meta: dict[str, Any] = {k: v for k, v in (("min", lo), ("max", hi)) if v is not None}
    if exclusive:
        meta["exclusive"] = True
    return dataclasses.field(default=default, metadata=meta)


def one_of(choices: tuple[str, ...], default: Any = dataclasses.MISSING) -> Any:
    """A string field whose value must be one of ``choices`` (left without ``default``: required)."""
    return dataclasses.field(default=default, metadata={"choices": choices})


def to_table(obj: Any) -> dict[str, Any]:
    """The dataclass instance ``obj`` as plain dicts and lists (nested dataclasses as dicts, tuples
    as lists), for TOML/JSON, checkpoints and logs; TypeError (from :func:`dataclasses.asdict`)
    if ``obj`` is not a dataclass instance."""

    def plain(v: Any) -> Any:
        if isinstance(v, (tuple, list)):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {k: plain(x) for k, x in v.items()}
        return v

    return plain(dataclasses.asdict(obj))


def _required(f: dataclasses.Field) -> bool:
    return f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING


def _coerce(hint: Any, value: Any, where: str, key: str) -> Any:
    if dataclasses.is_dataclass(hint):
        return from_table(hint, value, where, prefix=key + ".")
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Union or origin is types.UnionType:
        if value is None and type(None) in args:
            return None
        return _coerce(next(a for a in args if a is not type(None)), value, where, key)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: {key} must be an array, got {value!r}")
        kinds = (args[0],) * len(value) if len(args) == 2 and args[1] is Ellipsis else args
        if len(kinds) != len(value):
            raise ConfigError(f"{where}: {key} must have {len(kinds)} values, got {len(value)}")
        return tuple(_coerce(k, v, where, f"{key}[{i}]") for i, (k, v) in enumerate(zip(kinds, value)))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: {key} must be true or false, got {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: {key} must be an integer, got {value!r}")
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: {key} must be a number, got {value!r}")
        if math.isnan(value):
            raise ConfigError(f"{where}: {key} must not be NaN")
        return float(value)
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: {key} must be a string, got {value!r}")
        return value
    raise ConfigError(f"{where}: {key} has a type ({hint}) that config files cannot give")


def _check_range(meta: Any, value: Any, where: str, key: str) -> None:
    if isinstance(value, tuple) and ("min" in meta or "max" in meta):  # bounds hold per element
        for i, v in enumerate(value):
            _check_range(meta, v, where, f"{key}[{i}]")
        return
    if "choices" in meta and value not in meta["choices"]:
        raise ConfigError(f"{where}: {key} must be one of {', '.join(meta['choices'])}, got {value!r}")
    lo = meta.get("min")
    if lo is not None and (value < lo or (meta.get("exclusive") and value == lo)):
        bound = ">" if meta.get("exclusive") else ">="
        raise ConfigError(f"{where}: {key} must be {bound} {lo}, got {value}")
    hi = meta.get("max")
    if hi is not None and value > hi:
        raise ConfigError(f"{where}: {key} must be <= {hi}, got {value}")
