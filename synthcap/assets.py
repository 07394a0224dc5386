"""Assets: the shipped data files and the user's own, found, read and validated in one place.

``sim_assets/`` (beside the package in the repository; ``synthcap/sim_assets/`` in a built
wheel, as package data) holds data, not code, one folder per *kind* of asset (:data:`KINDS`):
camera rigs, body shapes, IMU error presets, 2D-detector presets, background plates and
matte-fault presets. Every asset is a TOML file, named by its stem when shipped
(``"totalcapture"``) or given by a path (``"my_rig.toml"``).

:func:`load` is the one way to read an asset: it finds the file (:func:`find`), parses it
(:func:`read_toml`, ``tomllib`` or ``tomli`` on Python 3.10) and validates it into the
asset's typed dataclass with the kind's parser (built on :mod:`synthcap.typed_config`), so the
generator's config check and the code that uses an asset accept exactly the same files. Any
problem raises :class:`~synthcap.errors.ConfigError` naming the file and the key. User-written
job configs (generator, training stages) may also be YAML: :func:`read_config_file`.
"""

from __future__ import annotations

import importlib
import importlib.resources
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from synthcap.errors import ConfigError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]


@dataclass(frozen=True)
class AssetKind:
    """One kind of asset: what it is called in messages and the function that validates it.

    ``parser`` is ``"module:function"``; the function takes the parsed TOML table (its ``name``
    defaulted to the file stem) and the file's path and returns the typed asset (it is imported on first use: the asset modules
    import this one).
    """

    what: str
    parser: str


KINDS: dict[str, AssetKind] = {
    "rigs": AssetKind("rig", "synthcap.cameras.rigs:rig_from_table"),
    "bodies": AssetKind("body shape", "synthcap.body.shapes:shape_from_table"),
    "imu": AssetKind("IMU preset", "synthcap.imu.presets:preset_from_table"),
    "detectors": AssetKind("detector preset", "synthcap.vision.detector_config:preset_from_table"),
    "plates": AssetKind("plate", "synthcap.render.plates:plate_from_table"),
    "vision": AssetKind("matte fault preset", "synthcap.vision.matte_faults:preset_from_table"),
}


def _assets_root() -> Path:
    """``synthcap/sim_assets`` of an installed wheel, else the repository's ``sim_assets``
    (a source checkout or an editable install, where the package is the repository's)."""
    packaged = importlib.resources.files("synthcap") / "sim_assets"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[1] / "sim_assets"


SIM_ASSETS = _assets_root()


def _kind(kind: str) -> AssetKind:
    if kind not in KINDS:
        raise ConfigError(f"unknown asset kind {kind!r}; kinds: {', '.join(KINDS)}")
    return KINDS[kind]


def asset_dir(kind: str) -> Path:
    """The folder of the shipped assets of ``kind`` (one of :data:`KINDS`, e.g. ``"rigs"``).

    Raises:
        ConfigError: for an unknown kind, or when the installation has no assets folder.
    """
    _kind(kind)
    folder = SIM_ASSETS / kind
    if not folder.is_dir():
        raise ConfigError(f"{folder}: the shipped {kind} assets are missing (a broken installation: reinstall synthcap)")
    return folder


def shipped(kind: str) -> list[str]:
    """The names (file stems, sorted) of the shipped assets of ``kind``."""
    return sorted(p.stem for p in asset_dir(kind).glob("*.toml"))


def find(kind: str, name_or_path: str | Path) -> Path:
    """The file of an asset: a shipped name (``"xsens"``) or a path to a TOML file.

    A string without the ``.toml`` suffix is a shipped name if one of that name exists,
    else a path to an existing file; anything ending in ``.toml`` is a path.

    Args:
        kind: one of :data:`KINDS`.
        name_or_path: the shipped name or the path (relative to the working directory).

    Returns:
        The asset file's path.

    Raises:
        ConfigError: naming the kind and the shipped names, for an unknown name or a path that
            is not a file.
    """
    what = _kind(kind).what
    if not isinstance(name_or_path, (str, Path)) or not str(name_or_path):
        raise ConfigError(f"{what}: expected a shipped name or a .toml path, got {name_or_path!r}")
    path = Path(name_or_path)
    if path.suffix != ".toml":
        if isinstance(name_or_path, str) and name_or_path in shipped(kind):
            return asset_dir(kind) / f"{name_or_path}.toml"
        if not path.is_file():
            raise ConfigError(f"unknown {what} {str(name_or_path)!r}; shipped: {', '.join(shipped(kind))}; "
                              "or a path to a .toml file")
    elif not path.is_file():
        raise ConfigError(f"{path}: {what} file not found")
    return path


def load(kind: str, name_or_path: str | Path) -> Any:
    """Find, read and validate an asset (see the module doc).

    Args:
        kind: one of :data:`KINDS` (``"rigs"``, ``"bodies"``, ``"imu"``, ``"detectors"``,
            ``"plates"``, ``"vision"``).
        name_or_path: a shipped name or a path to a user TOML file (see :func:`find`).

    Returns:
        The typed asset: a :class:`~synthcap.cameras.rigs.Rig`, :class:`~synthcap.body.shapes.BodyShape`,
        :class:`~synthcap.imu.config.ImuConfig`, :class:`~synthcap.vision.detector_config.DetectorConfig`,
        :class:`~synthcap.render.plates.PlateSpec` or :class:`~synthcap.vision.matte_faults.MatteFaultConfig`.

    Raises:
        ConfigError: naming the file and the key, for a missing, unreadable or invalid asset.
    """
    spec = _kind(kind)
    path = find(kind, name_or_path)
    module, function = spec.parser.split(":")
    parse = getattr(importlib.import_module(module), function)
    table = read_toml(path, f"{spec.what} file")
    return parse({"name": path.stem, **table}, path)  # every asset is named; the file stem unless it says


def read_toml(path: str | Path, what: str = "file") -> dict[str, Any]:
    """Parse a TOML file (``tomllib``; ``tomli`` on Python 3.10).

    Args:
        path: the file.
        what: what the file is, for messages (``"rig file"``).

    Returns:
        The top-level table.

    Raises:
        ConfigError: naming the file and ``what`` it is, when it is missing or malformed.
    """
    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: {what} not found") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read {what}: {exc}") from None


YAML_SUFFIXES = (".yaml", ".yml")


def read_config_file(path: str | Path, what: str = "config") -> dict[str, Any]:
    """A job config as a table: TOML, or YAML for ``.yaml`` / ``.yml`` files (the same keys and values).

    Args:
        path: the config file.
        what: what the file is, for messages.

    Returns:
        The top-level table (``{}`` for an empty YAML file).

    Raises:
        ConfigError: naming the file (and for YAML the line) when it is missing or malformed, or
            when YAML's top level is not a mapping.
    """
    path = Path(path)
    if path.suffix.lower() not in YAML_SUFFIXES:
        return read_toml(path, what)

    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: {what} not found") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f":{mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}{where}: cannot read {what}: {exc.problem or exc}") from None
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ConfigError(f"{path}: cannot read {what}: {exc}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: {what} must be a mapping of keys at the top level, got {type(data).__name__}")
    return data
