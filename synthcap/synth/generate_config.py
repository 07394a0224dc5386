"""The dataset generator's config: typed dataclasses, TOML loading, validation, the take plan.

A config (TOML; the documented example is ``training/generate_default.toml``) has a top-level
``seed`` and the tables ``[output]``, ``[takes]``, ``[[motions]]``, ``[body]``, ``[cameras]``,
``[imu]``, ``[vision]``. Every key is checked before any work starts: an unknown key or a bad
value raises :class:`~synthcap.errors.ConfigError` naming ``table.key`` (and the file) and
the allowed values. Numbers must lie in physical ranges (:data:`RANGES`: image size, counts,
seeds, weights, widths); every float must be finite; a procedural motion source's query is
checked too (:mod:`synthcap.motion.procedural.query`); and the plan may hold at most
:data:`MAX_TAKES` takes (``per_motion x weight`` summed over the motions), counted before
any take is planned.

The *plan* (:func:`plan_takes`) turns a config into the ordered list of :class:`TakeSpec` s:
motion entries in file order (a folder contributes its motion files in sorted order), each
``round(takes.per_motion * weight)`` times; take ``i`` gets the seed
``SeedSequence([seed, i])`` and draws its body shape, height, rig, plate, IMU preset, fault
preset and occluder count from that seed. So the same config always gives the same plan,
and take ``i`` of a shard (``i % N == shard``) is the same take whichever shard makes it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from synthcap import assets
from synthcap.assets import read_config_file
from synthcap.body.shapes import load_body_shape, random_height
from synthcap.errors import ConfigError
from synthcap.motion.formats import describe_sources, find_motion_files
from synthcap.motion.procedural import is_procedural, parse_procedural
from synthcap.synth.synthesis import MATTE_SOURCES, OCCLUSION_MODES, PLACEMENTS, RANDOM_RIG, TakeSpec
from synthcap.text_input import parse_count
from synthcap.vision.semantic import MODES, check_missing
from synthcap.vision.voxel_grid import DEFAULT_RESOLUTION, DEFAULT_SIZE, RESOLUTION_RANGE, SIZE_RANGE

NO_DETECTOR = "none"
MAX_TAKES = 100_000
# Inclusive ranges of the numeric keys (why: an 8K-class image side is the most a renderer
# here can hold for 8 views; seeds are 32-bit like numpy's; more than a few dozen props do
# not fit around a performer in a capture volume; a belief 10x the detector's is no longer a
# joint; 10^7 frames are 46 hours at 60 Hz).
RANGES: dict[str, tuple[float, float]] = {
    "seed": (0, 2**32 - 1),
    "output.width": (16, 4096),
    "output.height": (16, 4096),
    "takes.per_motion": (1, 10_000),
    "takes.frames": (0, 10_000_000),
    "motions.weight": (0.0, 100.0),
    "vision.semantic_sigma": (0.01, 10.0),
    "vision.occluders": (0, 20),
    "body.girth_sd": (0.0, 0.5),
    "body.height_sd": (0.0, 0.5),
    "body.proportion_sd": (0.0, 0.2),
    "output.pvh_resolution": RESOLUTION_RANGE,
    "output.pvh_size": SIZE_RANGE,
}
PREFIX_CHARACTERS = frozenset("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.")


# ---------------------------------------------------------------------- config types
@dataclass(frozen=True)
class MotionEntry:
    """One ``[[motions]]`` entry: exactly one of ``source`` (a motion source string: file,
    ``procedural:...``) or ``folder`` (every motion file in it; ``recursive`` descends), and
    a ``weight`` multiplying ``takes.per_motion`` (0 disables the entry)."""

    source: str | None = None
    folder: str | None = None
    recursive: bool = False
    weight: float = 1.0


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``: where and what. ``dir`` is relative to the working directory. The PVH grid
    (``store_pvh``): ``pvh_resolution`` voxels per axis of a cube of ``pvh_size`` metres."""

    dir: str = "out/dataset"
    prefix: str = "synth"
    width: int = 480
    height: int = 270
    store_rgb: bool = False
    store_labels: bool = False
    store_pvh: bool = False
    pvh_resolution: int = DEFAULT_RESOLUTION
    pvh_size: float = DEFAULT_SIZE


@dataclass(frozen=True)
class TakesConfig:
    """``[takes]``: takes per motion entry (times its weight), the motion frames kept, and the
    placement of each motion (``volume``: turned and shifted into the rig's capture volume;
    ``as_is``: where it was recorded; see :mod:`synthcap.motion.placement`)."""

    per_motion: int = 1
    frames: tuple[int, int] | None = None
    placement: str = "volume"


@dataclass(frozen=True)
class BodyConfig:
    """``[body]``: body-shape presets / TOML paths drawn uniformly; random girth log-sd;
    stature log-sd around each shape's suggested height (0: the motion's own height);
    log-sd of the performer's segment proportions (0: the clip's own skeleton; see
    :func:`synthcap.synth.synthesis.load_take_motion`)."""

    shapes: tuple[str, ...] = ("male", "female")
    girth_sd: float = 0.05
    height_sd: float = 0.0
    proportion_sd: float = 0.0


@dataclass(frozen=True)
class CamerasConfig:
    """``[cameras]``: rigs (names, TOML paths or ``"random"``) and plates, drawn uniformly."""

    rigs: tuple[str, ...] = ("totalcapture",)
    plates: tuple[str, ...] = ("studio",)


@dataclass(frozen=True)
class ImuSection:
    """``[imu]``: IMU error presets / TOML paths, drawn uniformly."""

    presets: tuple[str, ...] = ("xsens",)


@dataclass(frozen=True)
class VisionConfig:
    """``[vision]``: matte fault presets (drawn uniformly), 2D detector preset (``"none"``:
    no semantic channel), semantic mode, what a view that misses a joint does to its channel
    (``semantic_missing``: zero or abstain) and the belief width factor (``semantic_sigma``),
    matte source, the detector's occlusion test (``depth`` or ``labels``, see
    :class:`TakeSpec`) and an inclusive occluder-count range."""

    faults: tuple[str, ...] = ("clean",)
    detector: str = "openpose_like"
    semantic_mode: str = "groups"
    semantic_missing: str = "zero"
    semantic_sigma: float = 1.0
    matte_source: str = "ideal"
    occlusion: str = "depth"
    occluders: tuple[int, int] = (0, 0)


@dataclass(frozen=True)
class GenerateConfig:
    """The whole generator config (see the module doc)."""

    seed: int = 0
    output: OutputConfig = field(default_factory=OutputConfig)
    takes: TakesConfig = field(default_factory=TakesConfig)
    motions: tuple[MotionEntry, ...] = (MotionEntry(source="procedural:walk?seconds=4"),)
    body: BodyConfig = field(default_factory=BodyConfig)
    cameras: CamerasConfig = field(default_factory=CamerasConfig)
    imu: ImuSection = field(default_factory=ImuSection)
    vision: VisionConfig = field(default_factory=VisionConfig)
    source: str = "<defaults>"


_TABLES = {"output": OutputConfig, "takes": TakesConfig, "body": BodyConfig, "cameras": CamerasConfig,
           "imu": ImuSection, "vision": VisionConfig}


# ---------------------------------------------------------------------- parsing
class _Where:
    """Names the place of a value in the config for error messages."""

    def __init__(self, source: str):
        self.source = source

    def error(self, key: str, expected: str, got: Any) -> ConfigError:
        return ConfigError(f"{self.source}: key {key!r} must be {expected}, got {got!r}")

    def keys(self, data: dict, table: str) -> None:
        """Raise unless every key of ``data`` is a string (YAML allows numbers as keys)."""
        bad = [k for k in data if not isinstance(k, str)]
        if bad:
            raise ConfigError(f"{self.source}: [{table}] has the non-string key {bad[0]!r}; keys are names")


def _typed(where: _Where, key: str, default: Any, value: Any) -> Any:
    """``value`` coerced to the type of ``default`` (bool, int, float, str, tuples of those;
    a None default means an optional string)."""
    if default is None:
        default = ""
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise where.error(key, "true or false", value)
        return value
    if isinstance(default, int) and not isinstance(default, bool):
        if isinstance(value, bool) or not isinstance(value, int):
            raise where.error(key, "an integer", value)
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not _finite(value):
            raise where.error(key, "a finite number", value)
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise where.error(key, "a string", value)
        return value
    if isinstance(default, tuple):
        items = [value] if isinstance(value, str) else value
        if not isinstance(items, list) or not items:
            raise where.error(key, "a non-empty list", value)
        kind = default[0] if default else ""
        return tuple(_typed(where, key, kind, v) for v in items)
    raise AssertionError(f"unhandled default type for {key}")


def _finite(value: int | float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer beyond float range
        return False


def _table(cls: type, data: Any, where: _Where, name: str) -> Any:
    if not isinstance(data, dict):
        raise where.error(name, "a table", data)
    where.keys(data, name)
    defaults = cls()
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = set(data) - set(fields)
    if unknown:
        key = sorted(unknown)[0]
        raise ConfigError(f"{where.source}: unknown key {name + '.' + key!r}; allowed keys of [{name}]: {', '.join(fields)}")
    values = {}
    for key, value in data.items():
        default = getattr(defaults, key)
        full = f"{name}.{key}"
        if key == "frames":
            values[key] = _frames(where, full, value)
        elif key == "occluders":
            values[key] = _int_range(where, full, value)
        else:
            values[key] = _typed(where, full, default, value)
    return cls(**values)


def _frames(where: _Where, key: str, value: Any) -> tuple[int, int]:
    ok = isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    top = RANGES["takes.frames"][1]
    if not ok or not 0 <= value[0] < value[1] <= top:
        raise where.error(key, f"[start, stop] frame indices with 0 <= start < stop <= {top}", value)
    return int(value[0]), int(value[1])


def _int_range(where: _Where, key: str, value: Any) -> tuple[int, int]:
    if isinstance(value, int) and not isinstance(value, bool):
        value = [value, value]
    ok = isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    top = RANGES["vision.occluders"][1]
    if not ok or not 0 <= value[0] <= value[1] <= top:
        raise where.error(key, f"a count in [0, {top}] or an inclusive range [min, max] within it", value)
    return int(value[0]), int(value[1])


def _motions(data: Any, where: _Where) -> tuple[MotionEntry, ...]:
    if not isinstance(data, list) or not data:
        raise where.error("motions", "a non-empty array of tables ([[motions]])", data)
    out = []
    for i, entry in enumerate(data):
        name = f"motions[{i}]"
        m = _table(MotionEntry, entry, where, name)
        if (m.source is None) == (m.folder is None):
            raise ConfigError(f"{where.source}: {name} needs exactly one of the keys 'source' or 'folder'")
        lo, hi = RANGES["motions.weight"]
        if not lo <= m.weight <= hi:
            raise where.error(f"{name}.weight", f"a number in [{lo}, {hi}]", m.weight)
        if not (m.source or m.folder):
            raise where.error(f"{name}.{'source' if m.source is not None else 'folder'}", "a non-empty string", "")
        out.append(m)
    return tuple(out)


def config_from_dict(data: dict[str, Any], source: str = "<dict>") -> GenerateConfig:
    """Parse and validate a generator config table (see the module doc).

    Args:
        data: the parsed TOML / YAML top-level table.
        source: what the table came from (a file path), named in every message.

    Returns:
        The validated :class:`GenerateConfig` (missing keys at their defaults).

    Raises:
        ConfigError: naming ``source``, the key and the allowed values, for an unknown key, a
            value of the wrong type or range, or an asset that does not load (:func:`validate`).
    """
    where = _Where(source)
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a generator config is a table of keys, got {type(data).__name__}")
    where.keys(data, "top level")
    allowed = ("seed", "motions", *_TABLES)
    unknown = set(data) - set(allowed)
    if unknown:
        raise ConfigError(f"{source}: unknown key {sorted(unknown)[0]!r}; allowed top-level keys: {', '.join(allowed)}")
    values: dict[str, Any] = {"source": source}
    if "seed" in data:
        values["seed"] = _typed(where, "seed", 0, data["seed"])
    if "motions" in data:
        values["motions"] = _motions(data["motions"], where)
    for name, cls in _TABLES.items():
        if name in data:
            values[name] = _table(cls, data[name], where, name)
    config = GenerateConfig(**values)
    validate(config)
    return config


def load_config(path: str | Path | None) -> GenerateConfig:
    """Read and validate the generator config file ``path``, TOML or YAML (None: the built-in
    defaults); ConfigError naming the file for a missing or malformed file or a bad key
    (:func:`config_from_dict`)."""
    if path is None:
        config = GenerateConfig()
        validate(config)
        return config
    return config_from_dict(read_config_file(path, "generator config"), str(path))


# ---------------------------------------------------------------------- validation
def _check_choice(source: str, key: str, values: Sequence[str], allowed: Sequence[str]) -> None:
    for v in values:
        if v not in allowed:
            raise ConfigError(f"{source}: key {key!r} has {v!r}; allowed values: {', '.join(allowed)}")


def _check_assets(source: str, key: str, kind: str, values: Sequence[str], also: Sequence[str] = ()) -> None:
    """Load every asset named by ``key`` through :func:`synthcap.assets.load`, the loader the
    simulator uses, so a file that passes here is never refused in the middle of a run."""
    for v in values:
        if v in also:
            continue
        try:
            assets.load(kind, v)
        except ConfigError as exc:
            extra = f" (or {', '.join(repr(a) for a in also)})" if also else ""
            raise ConfigError(f"{source}: key {key!r} has {v!r}{extra}: {exc}") from None


def validate(config: GenerateConfig) -> None:
    """Check every value of a parsed config against what exists.

    Every asset it names (body shapes, rigs, plates, IMU presets, matte-fault presets, the
    detector) is loaded and validated by :func:`synthcap.assets.load`; modes, ranges and
    motion sources are checked too.

    Args:
        config: the parsed config (``config.source`` names the file in messages).

    Raises:
        ConfigError: naming the file, the key and the allowed values (for an asset file, the
            loader's message naming that file and its key).
    """
    s, o = config.source, config.output
    _check_range(s, "seed", config.seed)
    _check_range(s, "output.width", o.width)
    _check_range(s, "output.height", o.height)
    _check_range(s, "takes.per_motion", config.takes.per_motion)
    _check_range(s, "output.pvh_resolution", o.pvh_resolution)
    _check_range(s, "output.pvh_size", o.pvh_size)
    if not (o.prefix and len(o.prefix) <= 64 and set(o.prefix) <= PREFIX_CHARACTERS):
        raise ConfigError(f"{s}: key 'output.prefix' must be a name of 1 to 64 letters, digits, '_', '-' or '.', "
                          f"got {o.prefix!r}")
    if not o.dir:
        raise ConfigError(f"{s}: key 'output.dir' must be a folder name, got ''")
    _check_choice(s, "takes.placement", (config.takes.placement,), PLACEMENTS)
    _check_assets(s, "body.shapes", "bodies", config.body.shapes)
    for key in ("girth_sd", "height_sd", "proportion_sd"):
        _check_range(s, f"body.{key}", getattr(config.body, key))
    _check_assets(s, "cameras.rigs", "rigs", config.cameras.rigs, also=(RANDOM_RIG,))
    _check_assets(s, "cameras.plates", "plates", config.cameras.plates)
    _check_assets(s, "imu.presets", "imu", config.imu.presets)
    v = config.vision
    _check_assets(s, "vision.faults", "vision", v.faults)
    _check_assets(s, "vision.detector", "detectors", (v.detector,), also=(NO_DETECTOR,))
    _check_choice(s, "vision.semantic_mode", (v.semantic_mode,), MODES)
    check_missing(v.semantic_mode, v.semantic_missing, f"{s}: key 'vision.semantic_missing'")
    _check_range(s, "vision.semantic_sigma", v.semantic_sigma)
    _check_choice(s, "vision.matte_source", (v.matte_source,), MATTE_SOURCES)
    _check_choice(s, "vision.occlusion", (v.occlusion,), OCCLUSION_MODES)
    takes = sum(_check_motion(s, i, m) * int(round(config.takes.per_motion * m.weight))
                for i, m in enumerate(config.motions))
    if takes > MAX_TAKES:
        raise ConfigError(f"{s}: the plan has {takes} takes (takes.per_motion x motions[].weight, summed over the "
                          f"motions); at most {MAX_TAKES} are allowed: lower takes.per_motion or the weights")


def _check_range(source: str, key: str, value: float) -> None:
    lo, hi = RANGES[key]
    if not lo <= value <= hi:
        raise ConfigError(f"{source}: key {key!r} must lie in [{lo}, {hi}], got {value!r}")


def _check_motion(source: str, i: int, m: MotionEntry) -> int:
    """Check a motion entry; returns the number of motion sources it stands for."""
    key = f"motions[{i}]"
    if m.folder is not None:
        folder = Path(m.folder)
        if not folder.is_dir():
            raise ConfigError(f"{source}: key '{key}.folder': no such folder {m.folder!r}")
        count = len(folder_motions(folder, m.recursive))
        if not count:
            raise ConfigError(f"{source}: key '{key}.folder': {m.folder!r} holds no motion files ({describe_sources()})")
        return count
    if is_procedural(m.source):
        try:
            parse_procedural(m.source)
        except ConfigError as exc:
            raise ConfigError(f"{source}: key '{key}.source': {exc}") from None
    return 1


# ---------------------------------------------------------------------- the plan
def folder_motions(folder: Path, recursive: bool = False) -> list[str]:
    """Motion sources (path strings, sorted) in ``folder``, and in its subfolders when
    ``recursive``: the files and take folders a registered motion format recognises
    (:func:`synthcap.motion.formats.find_motion_files`)."""
    return find_motion_files(folder, recursive)


def motion_sources(config: GenerateConfig) -> list[tuple[str, float]]:
    """``(source, weight)`` of every motion of ``config``, folders expanded, in plan order."""
    out = []
    for m in config.motions:
        sources = [m.source] if m.source is not None else folder_motions(Path(m.folder), m.recursive)
        out.extend((s, m.weight) for s in sources)
    return out


def take_seed(seed: int, index: int) -> int:
    """The seed of take ``index`` of a config with seed ``seed``: the first 32-bit word of
    ``SeedSequence([seed, index])``."""
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def _pick(rng: np.random.Generator, options: Sequence[Any]) -> Any:
    return options[int(rng.integers(len(options)))]


def plan_takes(config: GenerateConfig) -> list[TakeSpec]:
    """Every take of ``config`` (validated, :func:`load_config`) as a :class:`TakeSpec`, in
    take-index order; names ``<prefix>_<index:06d>`` (see the module doc)."""
    specs: list[TakeSpec] = []
    o, v = config.output, config.vision
    for source, weight in motion_sources(config):
        for _ in range(int(round(config.takes.per_motion * weight))):
            i = len(specs)
            seed = take_seed(config.seed, i)
            rng = np.random.default_rng(seed)
            body = _pick(rng, config.body.shapes)
            height = None
            if config.body.height_sd > 0:
                height = round(random_height(load_body_shape(body), rng, config.body.height_sd), 4)
            specs.append(TakeSpec(
                name=f"{o.prefix}_{i:06d}", motion=source, seed=seed, body=body, height=height,
                girth_sd=config.body.girth_sd, proportion_sd=config.body.proportion_sd, rig=_pick(rng, config.cameras.rigs), width=o.width, height_px=o.height,
                plate=_pick(rng, config.cameras.plates), imu_preset=_pick(rng, config.imu.presets),
                faults=_pick(rng, v.faults), detector=v.detector, semantic_mode=v.semantic_mode,
                semantic_missing=v.semantic_missing, semantic_sigma=v.semantic_sigma,
                occluders=int(rng.integers(v.occluders[0], v.occluders[1] + 1)), frames=config.takes.frames,
                pvh=o.store_pvh, store_rgb=o.store_rgb, store_labels=o.store_labels, matte_source=v.matte_source, occlusion=v.occlusion,
                placement=config.takes.placement, pvh_resolution=o.pvh_resolution, pvh_size=o.pvh_size,
            ))  # fmt: skip
    return specs


def parse_shard(text: str) -> tuple[int, int]:
    """``text`` ``"i/N"`` -> ``(i, N)``; ConfigError unless ``N >= 1`` and ``0 <= i < N``."""
    parts = [parse_count(x) for x in text.split("/")]
    if len(parts) != 2 or None in parts:
        raise ConfigError(f"--shard must be i/N (e.g. 0/4), got {text!r}")
    i, n = parts
    if not (n >= 1 and 0 <= i < n):
        raise ConfigError(f"--shard i/N needs N >= 1 and 0 <= i < N, got {text!r}")
    return i, n


def shard_takes(specs: Sequence[TakeSpec], shard: tuple[int, int]) -> list[TakeSpec]:
    """The ``specs`` of ``shard`` ``(i, N)``: those at take index ``k`` with ``k % N == i``, in order."""
    i, n = shard
    return [s for k, s in enumerate(specs) if k % n == i]
