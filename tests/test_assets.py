"""One loader for every asset (synthcap.assets): the generator's config check and the code
that uses an asset accept exactly the same files, shipped or the user's own."""

from __future__ import annotations

from pathlib import Path

import pytest

from synthcap import assets
from synthcap.body.shapes import BodyShape, load_body_shape
from synthcap.cameras.rigs import Rig, read_rig
from synthcap.errors import ConfigError
from synthcap.imu.config import ImuConfig
from synthcap.imu.presets import load_preset
from synthcap.render.plates import PlateSpec, read_plate
from synthcap.synth.generate_config import config_from_dict
from synthcap.vision.detector_config import DetectorConfig, load_detector_config
from synthcap.vision.matte_faults import MatteFaultConfig, load_fault_config

REPO = Path(__file__).resolve().parents[1]
SMALL = {"motions": [{"source": "procedural:walk?seconds=2"}]}
# kind -> (the generate-config key that names it, the loader the simulator calls, its type)
USES = {
    "bodies": (("body", "shapes"), load_body_shape, BodyShape),
    "rigs": (("cameras", "rigs"), read_rig, Rig),
    "plates": (("cameras", "plates"), read_plate, PlateSpec),
    "imu": (("imu", "presets"), load_preset, ImuConfig),
    "vision": (("vision", "faults"), load_fault_config, MatteFaultConfig),
    "detectors": (("vision", "detector"), load_detector_config, DetectorConfig),
}
# One edit per kind that breaks a shipped file: (shipped name, old text, new text, words of the error).
BREAKS = {
    "bodies": [("male", "thigh_radius = 0.080\n", "", "thigh_radius"),
               ("male", "shin_radius = 0.055", "shin_radius = -0.05", "shin_radius"),
               ("male", "shin_radius = 0.055", "shin_radius = 0.055\nshin_girth = 0.3", "shin_girth"),
               ("male", "reference_height = 1.78", 'reference_height = "tall"', "reference_height must be a number")],
    "rigs": [("totalcapture", "fx = 1294.038", "fx = -1294.038", "cameras[0].fx"),
             ("totalcapture", "size = [8.0, 4.0, 2.0]", "size = [8.0, 4.0]", "volume.size")],
    "plates": [("studio", 'kind = "tiles"', 'kind = "marble"', "textures[0].kind must be one of"),
               ("studio", 'texture = "floor"', 'texture = "carpet"', "carpet")],
    "imu": [("xsens", "[gyroscope]", "[gyroscope]\nbias_rampp = 1.0", "gyroscope.bias_rampp")],
    "vision": [("harsh", "[blur]\nsigma = 1.5", "[blur]\nsigma = -3.0", "blur.sigma")],
    "detectors": [("openpose_like", "jitter = 0.5", "jitter = -1.0", "jitter must be >= 0")],
}  # fmt: skip


def _config(kind: str, value: str) -> dict:
    (table, key), _, _ = USES[kind]
    return {**SMALL, table: {key: value if key == "detector" else [value]}}


def _broken(tmp_path: Path, kind: str, case: tuple[str, str, str, str]) -> Path:
    name, old, new, _ = case
    text = (assets.asset_dir(kind) / f"{name}.toml").read_text()
    assert old in text, f"the test's edit no longer applies to {kind}/{name}.toml"
    path = tmp_path / f"mine_{kind}.toml"
    path.write_text(text.replace(old, new, 1))
    return path


def _accepts(check, *args) -> bool:
    try:
        check(*args)
    except ConfigError:
        return False
    return True


@pytest.mark.parametrize("kind, case", [(k, c) for k, cases in BREAKS.items() for c in cases])
def test_the_generate_check_refuses_what_the_loader_refuses(tmp_path, kind, case):
    """Issue 16: a body TOML passed the generate check (which looked only for the file) and
    was then rejected by load_body_shape in the middle of the run. Now both go through
    assets.load: a file the loader refuses is refused at the check, naming file, key and value."""
    path = _broken(tmp_path, kind, case)
    _, load, _ = USES[kind]
    assert not _accepts(load, path)
    with pytest.raises(ConfigError) as err:
        config_from_dict(_config(kind, str(path)), "gen.toml")
    message = str(err.value)
    assert "gen.toml" in message and ".".join(USES[kind][0]) in message
    assert str(path) in message and case[3] in message


@pytest.mark.parametrize("kind", sorted(USES))
def test_a_good_user_file_passes_both_and_loads_the_same(tmp_path, kind):
    name = assets.shipped(kind)[0]
    path = tmp_path / f"copy_of_{name}.toml"
    path.write_text((assets.asset_dir(kind) / f"{name}.toml").read_text())
    config_from_dict(_config(kind, str(path)), "gen.toml")
    _, load, cls = USES[kind]
    mine, shipped = load(path), load(name)
    assert isinstance(mine, cls) and isinstance(assets.load(kind, path), cls)
    assert mine == assets.load(kind, path)
    assert {f: v for f, v in vars(mine).items() if f != "name"} == {f: v for f, v in vars(shipped).items() if f != "name"}


def test_every_shipped_asset_loads_and_the_check_knows_every_name():
    assert set(assets.KINDS) == set(USES)
    for kind, ((table, key), load, cls) in USES.items():
        names = assets.shipped(kind)
        assert names == sorted(p.stem for p in (REPO / "sim_assets" / kind).glob("*.toml"))
        for name in names:
            assert isinstance(assets.load(kind, name), cls) and load(name) == assets.load(kind, name)
            config_from_dict(_config(kind, name), "gen.toml")


@pytest.mark.parametrize("kind", sorted(USES))
def test_unknown_names_and_missing_files_name_the_kind_and_the_shipped_ones(tmp_path, kind):
    what = assets.KINDS[kind].what
    with pytest.raises(ConfigError, match=f"unknown {what} 'nowhere'; shipped: {', '.join(assets.shipped(kind))}"):
        assets.load(kind, "nowhere")
    with pytest.raises(ConfigError, match=f"absent.toml: {what} file not found"):
        assets.load(kind, tmp_path / "absent.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("x = = 1")
    with pytest.raises(ConfigError, match=f"broken.toml: cannot read {what} file"):
        assets.load(kind, broken)
    with pytest.raises(ConfigError, match="unknown asset kind 'meshes'"):
        assets.load("meshes", "x")


def test_the_assets_are_found_beside_the_package():
    """In a checkout / editable install the repository's sim_assets; in a wheel the package data
    (tests/test_wheel.py installs one)."""
    import synthcap

    root = assets.SIM_ASSETS
    assert root.is_dir()
    assert root in (Path(synthcap.__file__).parent / "sim_assets", REPO / "sim_assets")
