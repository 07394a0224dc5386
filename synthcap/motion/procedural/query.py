"""Procedural motion source strings: ``procedural:<kind>[?seconds=S&seed=N]``, parsed and checked.

The query is URL-style (``&``-separated ``key=value``; %-escapes decoded). Keys:

- ``seconds``: duration, a number in [:data:`MIN_SECONDS`, :data:`MAX_SECONDS`] (1 frame to 10
  minutes at 60 Hz; each kind may ask for more: the walk >= 3 s, the ROM about 100 s);
- ``seed``: a whole number in [0, :data:`MAX_SEED`] (a 32-bit seed, like the take seeds).

Anything else (an unknown kind or key, a key given twice, a value that is not an ASCII
number or lies outside its range) raises :class:`~synthcap.errors.ConfigError` naming the
source, the key and the allowed values, before any motion is made.
"""

from __future__ import annotations

from dataclasses import dataclass
from urllib.parse import parse_qsl

from synthcap.errors import ConfigError
from synthcap.motion.procedural.default import KINDS
from synthcap.text_input import parse_count, parse_float

PROCEDURAL_PREFIX = "procedural:"
MIN_SECONDS = 1.0 / 60.0
MAX_SECONDS = 600.0
MAX_SEED = 2**32 - 1
QUERY_KEYS = ("seconds", "seed")


@dataclass(frozen=True)
class ProceduralSource:
    """A parsed procedural source: ``kind`` (one of :data:`KINDS`), ``seconds`` and ``seed``
    (None: the kind's default duration / seed 0)."""

    kind: str
    seconds: float | None = None
    seed: int | None = None

    def kwargs(self) -> dict:
        """Keyword arguments of :func:`~synthcap.motion.procedural.default_motion` (kind excluded)."""
        return {k: v for k, v in (("seconds", self.seconds), ("seed", self.seed)) if v is not None}


def is_procedural(source: str) -> bool:
    """True if ``source`` names a procedural motion (``procedural:...``)."""
    return isinstance(source, str) and source.startswith(PROCEDURAL_PREFIX)


def parse_procedural(source: str) -> ProceduralSource:
    """Parse and check ``procedural:<kind>[?seconds=S&seed=N]`` (module docstring).

    Args:
        source: the source string.

    Returns:
        The :class:`ProceduralSource`; keys not given are None.

    Raises:
        ConfigError: naming the source, the key and the allowed values.
    """
    if not is_procedural(source):
        raise ConfigError(f"{source!r} is not a procedural source ('{PROCEDURAL_PREFIX}<kind>[?seconds=S&seed=N]')")
    kind, _, query = source[len(PROCEDURAL_PREFIX):].partition("?")
    if kind not in KINDS:
        raise ConfigError(f"procedural source {source!r}: unknown kind {kind!r}; allowed: "
                          + ", ".join(PROCEDURAL_PREFIX + k for k in KINDS))
    try:
        pairs = parse_qsl(query, keep_blank_values=True, strict_parsing=bool(query), errors="strict")
    except (ValueError, UnicodeError) as exc:
        raise ConfigError(f"procedural source {source!r}: malformed query ({exc}); expected "
                          f"'{PROCEDURAL_PREFIX}{kind}?seconds=<number>&seed=<whole number>'") from None
    values: dict[str, float | int] = {}
    for key, text in pairs:
        if key not in QUERY_KEYS:
            raise ConfigError(f"procedural source {source!r}: unknown key {key!r}; allowed keys: {', '.join(QUERY_KEYS)}")
        if key in values:
            raise ConfigError(f"procedural source {source!r}: key {key!r} is given twice")
        values[key] = _seconds(source, text) if key == "seconds" else _seed(source, text)
    return ProceduralSource(kind, values.get("seconds"), values.get("seed"))  # type: ignore[arg-type]


def _seconds(source: str, text: str) -> float:
    value = parse_float(text)
    if value is None or not MIN_SECONDS <= value <= MAX_SECONDS:
        raise ConfigError(f"procedural source {source!r}: key 'seconds' must be a number in "
                          f"[{MIN_SECONDS:.4g}, {MAX_SECONDS:g}] (seconds), got {text!r}")
    return value


def _seed(source: str, text: str) -> int:
    value = parse_count(text)
    if value is None or value > MAX_SEED:
        raise ConfigError(f"procedural source {source!r}: key 'seed' must be a whole number in [0, {MAX_SEED}], "
                          f"got {text!r}")
    return value
