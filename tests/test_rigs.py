"""Camera rigs from sim_assets/rigs/*.toml and seeded random rigs."""

from __future__ import annotations

import numpy as np
import pytest

from synthcap.cameras import CameraArray, available_rigs, load_rig, random_rig, read_rig
from synthcap.errors import ConfigError

EXPECTED = {  # name: (cameras, width, height, fx range, height range (m))
    "totalcapture": (8, 1920, 1080, (1270, 1300), (2.0, 2.5)),
    "human36m": (4, 1000, 1000, (1135, 1155), (1.5, 2.0)),
    "outdoor": (6, 1920, 1080, (1400, 1600), (1.5, 3.0)),
}


def _person_points(centre) -> np.ndarray:
    """Feet, hips and head of a person standing at the volume centre."""
    x, y, _ = centre
    return np.array([[x, y, 0.0], [x, y, 1.0], [x, y, 1.9]])


def test_shipped_rigs_are_listed():
    assert set(EXPECTED) <= set(available_rigs())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_rig_counts_intrinsics_and_placement(name):
    count, width, height, fx_range, z_range = EXPECTED[name]
    rig = read_rig(name)
    cams = list(rig.cameras)
    assert len(cams) == count and len({c.name for c in cams}) == count
    for cam in cams:
        assert (cam.width, cam.height) == (width, height)
        assert fx_range[0] <= cam.fx <= fx_range[1] and abs(cam.fy / cam.fx - 1) < 0.01
        assert z_range[0] <= cam.centre[2] <= z_range[1]
        assert abs(cam.k1) <= 0.25
    # Every camera sees the volume centre and a whole person standing there.
    proj = CameraArray.from_cameras(cams).project(_person_points(rig.volume_centre))
    assert proj.in_image.all()
    # Cameras stand outside the capture volume, around it.
    half = np.array(rig.volume_size[:2]) / 2
    centres = np.array([c.centre[:2] for c in cams]) - np.array(rig.volume_centre[:2])
    assert np.all(np.any(np.abs(centres) > half, axis=1))


def test_totalcapture_is_a_ring_and_outdoor_an_arc():
    def azimuths(name):
        return np.sort(np.degrees([np.arctan2(c.centre[1], c.centre[0]) for c in load_rig(name)]))

    tc = azimuths("totalcapture")
    gaps = np.diff(np.concatenate([tc, tc[:1] + 360]))
    assert gaps.max() < 70  # all the way round (an ellipse spaces azimuths unevenly)
    out = azimuths("outdoor")
    assert 110 <= out[-1] - out[0] <= 130  # a 120 degree arc


def test_rendering_resolution_rescales_intrinsics():
    native = load_rig("totalcapture")
    small = load_rig("totalcapture", 480, 270)
    assert all((c.width, c.height) == (480, 270) for c in small)
    assert small == [c.scaled(480, 270) for c in native]
    assert [c.width for c in load_rig("totalcapture", width=960)] == [960] * 8
    assert [c.height for c in load_rig("totalcapture", width=960)] == [540] * 8


def test_random_rig_is_deterministic_and_looks_at_the_volume():
    a = random_rig(np.random.default_rng(5))
    b = random_rig(np.random.default_rng(5))
    assert a == b and random_rig(5) == a
    assert random_rig(6) != a
    for seed in range(20):
        cams = random_rig(seed, count=(4, 8), radius=(3, 5), height=(1.5, 2.8), focal_jitter=0.1)
        assert 4 <= len(cams) <= 8
        for cam in cams:
            dist = np.linalg.norm(cam.centre[:2])
            assert 3 <= dist <= 5 and 1.5 <= cam.centre[2] <= 2.8
            assert 1285 * 0.9 <= cam.fx <= 1285 * 1.1
        proj = CameraArray.from_cameras(cams).project(np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.9]]))
        assert proj.in_image.all(), seed


def _rig_text(**overrides) -> str:
    camera = {"name": '"c1"', "position": "[5.0, 0.0, 2.0]", "look_at": "[0.0, 0.0, 1.0]", "fx": "1000.0",
              "fy": "1000.0", "cx": "319.5", "cy": "239.5", "k1": "0.0"}
    camera.update(overrides)
    body = "\n".join(f"{k} = {v}" for k, v in camera.items() if v is not None)
    return f"width = 640\nheight = 480\n[volume]\ncentre = [0, 0, 1]\nsize = [4, 4, 2]\n[[cameras]]\n{body}\n"


@pytest.mark.parametrize(
    "overrides, words",
    [
        ({"fx": "-3.0"}, "cameras[0].fx must lie in [6.4, 64000] pixels"),
        ({"fx": "1e308"}, "cameras[0].fx must lie in [6.4, 64000] pixels"),
        ({"k1": "1e6"}, "cameras[0].k1 must be <= 10.0"),
        ({"position": "[1e9, 0.0, 2.0]"}, "cameras[0].position[0] must be <= 1000.0"),
        ({"position": "[1.0, 2.0]"}, "cameras[0].position must have 3 values"),
        ({"look_at": None}, "missing key(s) cameras[0].look_at"),
        ({"look_at": "[5.0, 0.0, 2.0]"}, "coincides"),
        ({"position": "[0.0, 0.0, 3.0]"}, "parallel"),
        ({"fy": '"big"'}, "cameras[0].fy"),
    ],
)
def test_bad_rig_files_name_file_and_key(tmp_path, overrides, words):
    path = tmp_path / "my_rig.toml"
    path.write_text(_rig_text(**overrides))
    with pytest.raises(ConfigError) as info:
        load_rig(path)
    assert "my_rig.toml" in str(info.value) and words in str(info.value)


def test_unknown_rig_and_broken_toml(tmp_path):
    with pytest.raises(ConfigError, match="unknown rig 'nope'.*totalcapture"):
        load_rig("nope")
    path = tmp_path / "broken.toml"
    path.write_text("width = = 3")
    with pytest.raises(ConfigError, match="broken.toml"):
        load_rig(path)
    good = tmp_path / "good.toml"
    good.write_text(_rig_text())
    assert load_rig(good)[0].name == "c1"


@pytest.mark.parametrize("size", [(160, 90), (480, 270), (1920, 1080)])
def test_random_rig_keeps_its_field_of_view_at_any_image_size(size):
    """Issue 16's bug: the focal length (pixels at 1920 px) was used unscaled at 160x90 (1161-1385
    px: the body left 5 of 8 views). Now a standing body (the target +-0.9 m in height) is in
    every view at every size, and the focal scales like the TotalCapture rig's."""
    tc = load_rig("totalcapture", *size)[0]
    for seed in range(10):
        cams = random_rig(seed, image_size=size)
        fx = np.array([c.fx for c in cams])
        assert np.all(np.abs(fx / tc.fx - 1) < 0.2), (seed, fx, tc.fx)
        body = np.array([[0.0, 0.0, 0.1], [0.0, 0.0, 1.9]])
        for cam in cams:
            seen = cam.project(body)
            assert np.all(seen.in_image), (seed, cam.name, seen.pixels)
