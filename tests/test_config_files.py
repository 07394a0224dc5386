"""Job configs as TOML or YAML: the same keys give the same validated config; errors name file and line."""

from __future__ import annotations

import dataclasses

from pathlib import Path

import pytest
import yaml

from synthcap.assets import read_config_file, read_toml
from synthcap.synth.generate_config import load_config
from synthcap.errors import ConfigError
from synthcap.models.config import load_stage_config

REPO = Path(__file__).resolve().parents[1]


def _as_yaml(toml_path: Path, out: Path) -> Path:
    out.write_text(yaml.safe_dump(read_toml(toml_path), sort_keys=False))
    return out


def test_generator_config_from_yaml_equals_the_toml_one(tmp_path):
    toml_path = REPO / "training" / "generate_default.toml"
    from_yaml = load_config(_as_yaml(toml_path, tmp_path / "default.yaml"))
    assert from_yaml.source.endswith("default.yaml")
    assert dataclasses.replace(from_yaml, source="") == dataclasses.replace(load_config(toml_path), source="")


def test_stage_config_from_yaml_equals_the_toml_one(tmp_path):
    toml_path = REPO / "training" / "small" / "lstm_imu.toml"
    assert load_stage_config(str(_as_yaml(toml_path, tmp_path / "s.yml"))) == load_stage_config(str(toml_path))


def test_yaml_errors_name_the_file_and_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("seed: 0\noutput:\n  width: 480\n   height: [270\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml:4: cannot read generator config"):
        load_config(bad)
    listed = tmp_path / "list.yaml"
    listed.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping of keys at the top level"):
        read_config_file(listed)
    with pytest.raises(ConfigError, match="not found"):
        read_config_file(tmp_path / "missing.yaml")


def test_yaml_values_are_validated_like_toml_ones(tmp_path):
    bad = tmp_path / "g.yaml"
    bad.write_text("output:\n  width: wide\n")
    with pytest.raises(ConfigError, match="width"):
        load_config(bad)
