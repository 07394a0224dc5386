"""Loading and validating IMU configurations from TOML presets (``sim_assets/imu``).

A preset file's tables mirror :class:`synthcap.imu.config.ImuConfig`; missing keys take the
dataclass defaults, unknown keys and wrong types or ranges raise
:class:`synthcap.errors.ConfigError` naming the file and the dotted key.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from synthcap import assets
from synthcap.imu.config import ImuConfig
from synthcap.typed_config import from_table


def preset_names() -> list[str]:
    """Names of the presets shipped in ``sim_assets/imu``."""
    return assets.shipped("imu")


def load_preset(name_or_path: str | Path) -> ImuConfig:
    """An IMU error preset, through :func:`synthcap.assets.load`.

    Args:
        name_or_path: a shipped preset's name (``"ideal"``, ``"xsens"``, ``"harsh"``,
            ``"realistic"``) or a path to a preset TOML file.

    Returns:
        The validated config (``name`` defaults to the file stem).

    Raises:
        ConfigError: naming the file and the dotted key, for an unknown name or an invalid file.
    """
    return assets.load("imu", name_or_path)


def preset_from_table(data: dict[str, Any], path: Path) -> ImuConfig:
    """The ``"imu"`` parser of :mod:`synthcap.assets`: :func:`config_from_dict` with ``name``
    already defaulted to the file stem by :func:`synthcap.assets.load`.

    Args:
        data: the file's parsed top-level table.
        path: the file, named in messages and giving the default ``name``.

    Returns:
        The validated config.

    Raises:
        ConfigError: naming the file and the dotted key, for an unknown key or a bad value.
    """
    return config_from_dict(data, where=str(path))


def config_from_dict(data: dict[str, Any], where: str = "config") -> ImuConfig:
    """An :class:`ImuConfig` from nested tables (as TOML gives them), every key validated.

    Args:
        data: tables mirroring :class:`ImuConfig`; missing keys take the defaults.
        where: the place named in messages (a file name).

    Returns:
        The config.

    Raises:
        ConfigError: naming ``where`` and the dotted key, for an unknown key or a bad value.
    """
    return from_table(ImuConfig, data, where)
