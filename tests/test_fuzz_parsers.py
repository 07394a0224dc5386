"""Property-based tests of every parser (hypothesis): valid data round-trips, and a mutated
valid file (tests/fuzz/mutate.py: bad numbers, Unicode digits, non-UTF-8 bytes, truncation,
lines lost or repeated, HDF5 / npz structure) gives a sane value or one of the package's
own errors, never another exception or accepted garbage. Derandomized: the same examples on
every run."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import yaml  # noqa: E402
from fuzz.harness import make_input  # noqa: E402
from fuzz.seeds import write_seeds  # noqa: E402
from fuzz.targets import TARGETS, run_trial  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from synthcap import rotations  # noqa: E402
from synthcap.cameras.calibration_file import format_calibration, read_calibration  # noqa: E402
from synthcap.cameras.model import Camera  # noqa: E402
from synthcap.synth.generate_config import RANGES, config_from_dict, load_config  # noqa: E402
from synthcap.data.hdf5_take import read_take, write_take  # noqa: E402
from synthcap.errors import ConfigError  # noqa: E402
from synthcap.imu.formats import SensorFile, read_calibration_file, read_sensors, write_sensors  # noqa: E402
from synthcap.motion.bvh import parse_bvh  # noqa: E402
from synthcap.motion.joint_sets import IMU_NAMES  # noqa: E402
from synthcap.motion.procedural.query import MAX_SECONDS, MAX_SEED, ProceduralSource, parse_procedural  # noqa: E402
from synthcap.vision.openpose import BODY25, read_keypoints_file  # noqa: E402

QUICK = settings(max_examples=25, deadline=None, derandomize=True, database=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
# the issue-17 parsers; the others (TotalCapture ground truth, detections, clean plates, plate
# TOMLs) belong to other modules and are counted by scripts/fuzz.py
OURS = [name for name, t in TARGETS.items() if t.owner == "issue17"]


@pytest.fixture(scope="module")
def seeds(tmp_path_factory):
    return write_seeds(tmp_path_factory.mktemp("seeds"))


@pytest.mark.parametrize("name", OURS)
def test_mutated_files_give_a_value_or_our_error(name, seeds, tmp_path):
    target = TARGETS[name]

    @QUICK
    @given(st.integers(0, 2**31))
    def check(index):
        value, files, line = make_input(target, seeds, tmp_path / "trial", 17, index)
        outcome, detail = run_trial(target, value, files, line)
        assert outcome in ("ok", "error"), f"{name} trial {index}: {outcome}: {detail}"

    check()


# ---------------------------------------------------------------------- round trips
def _floats(lo: float, hi: float):
    # no subnormals: a library loaded earlier in the suite may set flush-to-zero (compiled with
    # -ffast-math), where hypothesis cannot make them
    return st.floats(lo, hi, allow_nan=False, allow_subnormal=False)


unit = _floats(-1, 1)
finite = _floats(-1e3, 1e3)


def _unit_quaternions(draw, n: int) -> np.ndarray:
    q = np.array([[draw(unit) for _ in range(4)] for _ in range(n)]) + [1e-3, 0, 0, 0]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


@QUICK
@given(st.data(), st.integers(1, 3), st.booleans())
def test_sensor_files_round_trip(tmp_path, data, frames, aux):
    s = len(IMU_NAMES)
    draw = data.draw
    arrays = [np.array([[[draw(finite) for _ in range(d)] for _ in range(s)] for _ in range(frames)]) for d in (4, 3, 3, 3)]
    arrays[0][0, draw(st.integers(0, s - 1))] = np.nan  # a dropped reading is data
    sensors = SensorFile(IMU_NAMES, arrays[0], arrays[1], *(arrays[2:] if aux else (None, None)))
    path = tmp_path / "x_Xsens.sensors"
    write_sensors(path, sensors)
    back = read_sensors(path)
    for a, b in zip((sensors.orientation, sensors.acceleration, sensors.gyro), (back.orientation, back.acceleration, back.gyro)):
        if a is None:
            assert b is None
        else:
            np.testing.assert_allclose(b, a, rtol=1e-8, atol=1e-12)


@QUICK
@given(st.data(), st.permutations(range(len(IMU_NAMES))), st.sampled_from(["\n", "\r\n"]))
def test_imu_calibration_files_round_trip_in_any_sensor_order(tmp_path, data, order, newline):
    q = _unit_quaternions(data.draw, len(IMU_NAMES))
    xyzw = rotations.wxyz_to_xyzw(q)
    lines = ["13"] + [f"{IMU_NAMES[i]} " + " ".join(f"{v:.9g}" for v in xyzw[i]) for i in order]
    path = tmp_path / "calib_imu_ref.txt"
    path.write_bytes(newline.join(lines).encode() + newline.encode())
    np.testing.assert_allclose(read_calibration_file(path), q, atol=1e-8)


@QUICK
@given(st.integers(1, 4), st.integers(64, 4000), st.integers(64, 4000), _floats(0.2, 5.0),
       _floats(-0.4, 0.4), _floats(-5, 5), _floats(0, 6.28))
def test_camera_calibration_round_trips_bit_exactly(tmp_path, n, width, height, focal, k1, tz, yaw):
    cams = [Camera(f"cam{i + 1}", focal * width, focal * width * 1.001, (width - 1) / 2, (height - 1) / 2, k1,
                   rotations.to_matrix(np.array([np.cos(yaw / 2 + i), 0, 0, np.sin(yaw / 2 + i)])),
                   np.array([0.5, -1.0, tz]), width, height) for i in range(n)]
    path = tmp_path / "calibration.cal"
    path.write_text(format_calibration(cams))
    for a, b in zip(cams, read_calibration(path)):
        assert (a.fx, a.fy, a.cx, a.cy, a.k1, a.width, a.height) == (b.fx, b.fy, b.cx, b.cy, b.k1, b.width, b.height)
        np.testing.assert_array_equal(a.R, b.R)
        np.testing.assert_array_equal(a.t, b.t)


AXES = ("Xrotation", "Yrotation", "Zrotation")


def _text(values) -> list[str]:
    return [repr(float(v)) for v in values]


@QUICK
@given(st.data(), st.integers(1, 4), st.integers(1, 5), st.sampled_from(["\n", "\r\n", "\r"]), st.sampled_from([" ", "\t"]))
def test_bvh_text_round_trips(data, depth, frames, newline, sep):
    """A chain of ``depth`` joints with drawn offsets and rotation orders, written as BVH."""
    orders = [data.draw(st.permutations(AXES)) for _ in range(depth)]
    offsets = np.array([[data.draw(finite) for _ in range(3)] for _ in range(depth + 1)])
    lines, columns = ["HIERARCHY"], 0
    for j in range(depth):
        channels = (["Xposition", "Yposition", "Zposition"] if j == 0 else []) + list(orders[j])
        columns += len(channels)
        lines += [f"{'ROOT' if j == 0 else 'JOINT'} j{j}", "{", f"OFFSET{sep}" + sep.join(_text(offsets[j])),
                  f"CHANNELS {len(channels)} " + " ".join(channels)]
    lines += ["End Site", "{", "OFFSET " + " ".join(_text(offsets[depth])), "}"] + ["}"] * depth
    values = np.array([[data.draw(_floats(-720, 720)) for _ in range(columns)] for _ in range(frames)])
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.0083333"] + [sep.join(_text(row)) for row in values]
    bvh = parse_bvh(newline.join(lines) + newline)
    assert [j.name for j in bvh.joints] == [f"j{j}" for j in range(depth)] + [f"j{depth - 1}_End"]
    assert [j.rotation_order for j in bvh.joints[:depth]] == ["".join(a[0] for a in o) for o in orders]
    np.testing.assert_array_equal(np.array([j.offset for j in bvh.joints]), offsets)
    np.testing.assert_array_equal(bvh.values, values)


@QUICK
@given(st.sampled_from(["walk", "rom", "random", "tpose"]), st.none() | _floats(1 / 60, MAX_SECONDS),
       st.none() | st.integers(0, MAX_SEED))
def test_procedural_sources_round_trip(kind, seconds, seed):
    source = ProceduralSource(kind, seconds, seed)
    query = "&".join(f"{k}={v!r}" for k, v in source.kwargs().items())
    assert parse_procedural(f"procedural:{kind}" + (f"?{query}" if query else "")) == source


@QUICK
@given(st.sampled_from(["seconds", "seed"]), st.sampled_from(["-1", "nan", "inf", "1e9", "1\u00b2", "\u0661", "1_0", "",
                                                               "0x10", "4294967296", "9" * 40]))
def test_procedural_query_values_outside_their_range_are_refused(key, text):
    if key == "seed" and text in ("1_0",):
        text = "1.5"
    with pytest.raises(ConfigError, match=f"key '{key}'"):
        parse_procedural(f"procedural:walk?{key}={text}")


def _config_strategy():
    ints = {k: st.integers(int(lo), int(hi)) for k, (lo, hi) in RANGES.items() if isinstance(lo, int)}
    return st.fixed_dictionaries({
        "seed": ints["seed"],
        "output": st.fixed_dictionaries({"width": ints["output.width"], "height": ints["output.height"]}),
        "takes": st.fixed_dictionaries({"per_motion": st.integers(1, 20)}),
        "vision": st.fixed_dictionaries({"semantic_sigma": _floats(0.01, 10.0), "occluders": ints["vision.occluders"]}),
        "motions": st.lists(st.fixed_dictionaries({"source": st.just("procedural:walk?seconds=3"),
                                                   "weight": _floats(0, 5)}), min_size=1, max_size=3),
    })


@QUICK
@given(_config_strategy())
def test_generator_configs_in_range_load_the_same_from_yaml(tmp_path, data):
    path = tmp_path / "gen.yaml"
    path.write_text(yaml.safe_dump(data))
    config = load_config(path)
    assert config == config_from_dict(data, str(path))
    assert (config.output.width, config.seed) == (data["output"]["width"], data["seed"])


@QUICK
@given(st.sampled_from(sorted(RANGES)), st.sampled_from(["below", "above", "inf", "nan"]))
def test_generator_config_values_outside_their_range_name_the_key(key, how):
    lo, hi = RANGES[key]
    value = {"below": lo - 1, "above": hi + 1, "inf": float("inf"), "nan": float("nan")}[how]
    if isinstance(lo, int) and how in ("below", "above"):
        value = int(value)
    table, _, name = key.rpartition(".")
    if key == "takes.frames":
        entry = {"takes": {"frames": [0, hi + 1] if how == "above" else [-1, 5]}}
    elif key == "vision.occluders":
        entry = {"vision": {"occluders": [0, value] if how != "below" else [-1, 0]}}
    elif table == "motions":
        entry = {"motions": [{"source": "procedural:walk", "weight": value}]}
    else:
        entry = {table: {name: value}} if table else {name: value}
    with pytest.raises(ConfigError) as err:
        config_from_dict(entry, "cfg.yaml")
    assert name in str(err.value) and "cfg.yaml" in str(err.value)


@QUICK
@given(st.data(), st.integers(0, 3))
def test_openpose_files_give_the_keypoints_of_the_most_confident_person(tmp_path, data, people):
    kp = [np.array([[data.draw(_floats(0, 1919)), data.draw(_floats(0, 1079)), data.draw(_floats(0.1, 1))]
                    for _ in BODY25]) for _ in range(people)]
    path = tmp_path / "c_000000000001_keypoints.json"
    path.write_text(json.dumps({"people": [{"pose_keypoints_2d": k.ravel().tolist()} for k in kp]}))
    pixels, conf = read_keypoints_file(path, ["RightArm", "LeftFoot"])
    if not people:
        assert not conf.any()
        return
    best = kp[int(np.argmax([k[:, 2].sum() for k in kp]))]
    np.testing.assert_allclose(pixels, best[[BODY25.index("RShoulder"), BODY25.index("LAnkle")], :2])
    np.testing.assert_allclose(conf, best[[BODY25.index("RShoulder"), BODY25.index("LAnkle")], 2])


@QUICK
@given(st.integers(0, 2**31))
def test_take_files_round_trip(seeds, tmp_path, seed):
    original = read_take(seeds["take"][0])
    rng = np.random.default_rng(seed)
    joints = rng.normal(0, 1, original.joints.shape)
    joints[rng.integers(joints.shape[0]), 3] = np.nan  # a joint the rig lacks
    take = type(original)(**{**{f: getattr(original, f) for f in original.__dataclass_fields__}, "joints": joints})
    path = tmp_path / f"t{seed}.h5"
    write_take(path, take)
    back = read_take(path)
    np.testing.assert_array_equal(back.joints, joints)
    np.testing.assert_array_equal(back.mattes, original.mattes)
    assert back.info.cameras == original.info.cameras
