"""The axes a sweep can vary, and what each one changes.

An axis value changes a generate config (the takes: IMU presets, occluders, matte faults,
detector, cameras, take length, voxel grid) or a training stage config (look-back, share of
the training data), never code. Derived presets (an IMU preset with scaled drift, a detector
with another miss rate, a rig with fewer cameras) are written as TOML files under the sweep's
``presets/`` folder and named by the config, so ``synthcap generate`` of the derived config
makes the same takes by hand.

Kinds of axis:

- *test-time* (``training = False``): the test takes are generated with the value and predicted
  with the base checkpoints; with ``retrain = true`` in the spec the training and validation
  takes are generated with it too, and the stages that read the changed stream are trained again;
- *training-time* (``training = True``): the stages the value touches are trained again (the
  voxel grid also regenerates the training, validation and test takes: a checkpoint refuses
  another grid).

``streams``: the data a value changes (``vision``: mattes, semantic channels, PVH; ``imu``);
a stage is retrained when its stream's data or its own config changes
(:mod:`synthcap.sweep.stages`). An axis's *identity* is the value that leaves the base as it
is (its cells reuse the base's takes and checkpoints); the relative tables divide by the
spec's ``base`` value, the identity by default.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from synthcap.assets import find, load, read_toml
from synthcap.errors import ConfigError
from synthcap.sweep.toml_write import write_toml
from synthcap.vision.voxel_grid import RESOLUTION_RANGE

FPS = 60.0  # generated takes are 60 Hz (DESIGN.md)
VISION, IMU = "vision", "imu"
# the stage kinds whose config a look-back changes (pvh_net has none)
TEMPORAL_STAGES = ("lstm_vision", "lstm_imu", "fusion", "finetune")
ALL_STAGES = ("pvh_net", "lstm_vision", "lstm_imu", "fusion", "finetune")


@dataclass(frozen=True)
class Axis:
    """One kind of axis.

    Attributes:
        name: the spec's ``axes[].name``.
        label: the first column of its tables (the paper's: ``Num Cams``, ``% Train Data``, ``Voxels``).
        streams: the data streams a value changes (empty: none).
        training: a training-time axis (its cells always retrain what it touches).
        regenerates_training: its data change applies to the training and validation takes too.
        stages: the stage kinds whose stage config a value changes.
        check: the value validated and normalised (``ConfigError`` naming ``where``).
        data: ``(generate table, value, presets folder) -> generate table`` (None: no data change).
        stage: ``(stage table, value) -> stage table`` (None: no stage change).
        identity: ``base generate table, base stage tables -> the value that changes nothing`` (None: none).
        show: a value as a table row / plot tick.
    """

    name: str
    label: str
    doc: str
    streams: frozenset[str]
    check: Callable[[Any, str], Any]
    training: bool = False
    regenerates_training: bool = False
    stages: tuple[str, ...] = ()
    data: Callable[[dict, Any, Path], dict] | None = None
    stage: Callable[[dict, Any], dict] | None = None
    identity: Callable[[dict, list[dict]], Any] | None = None
    show: Callable[[Any], str] = lambda v: f"{v:g}" if isinstance(v, float) else str(v)  # noqa: E731
    numeric: bool = True

    def __reduce__(self):
        # pickled by name (its functions are closures): a job in another process looks it up again
        return (axis, (self.name,))


# ---------------------------------------------------------------------- value checks
def _number(lo: float, hi: float, integer: bool = False, open_low: bool = False) -> Callable[[Any, str], Any]:
    def check(value: Any, where: str) -> Any:
        ok = isinstance(value, int) if integer else isinstance(value, (int, float))
        if isinstance(value, bool) or not ok or not math.isfinite(value) or not (lo < value if open_low else lo <= value) \
                or value > hi:
            kind = "an integer" if integer else "a number"
            raise ConfigError(f"{where}: {kind} in {'(' if open_low else '['}{lo:g}, {hi:g}] expected, got {value!r}")
        return int(value) if integer else float(value)

    return check


def _name(value: Any, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise ConfigError(f"{where}: a preset name or a .toml path expected, got {value!r}")
    return value


def _cameras(value: Any, where: str) -> int | tuple[int, ...]:
    """A camera count (the rig's cameras evenly spaced) or a list of 1-based camera numbers."""
    if isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= 256:
        return value
    if isinstance(value, list) and value and all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in value) \
            and len(set(value)) == len(value):
        return tuple(sorted(value))
    raise ConfigError(f"{where}: a camera count (1-256) or a list of distinct 1-based camera numbers expected, got {value!r}")


# ---------------------------------------------------------------------- derived presets
def _preset_path(name: str, kind: str) -> Path:
    """The raw TOML file of a preset (the table an axis edits into a derived preset), found as
    every asset is (:func:`synthcap.assets.find`: a shipped name or a path)."""
    return find(kind, name)


def value_slug(value: Any) -> str:
    """The axis ``value`` as a file-name part: ``2.0`` -> ``2``, ``(1, 3)`` -> ``1-3``, a preset path -> its stem."""
    if isinstance(value, tuple):
        text = "-".join(map(str, value))
    elif isinstance(value, float):
        text = f"{value:g}"
    else:
        text = Path(value).stem if isinstance(value, str) and value.endswith(".toml") else str(value)
    return "".join(c if c.isalnum() or c in "-." else "_" for c in text)


def _derived(presets: Path, kind: str, base: str, tag: str, value: Any, edit: Callable[[dict], None],
             what: str) -> str:
    """The preset ``base`` (name or path) with ``edit`` applied, written to
    ``presets/<kind>/<base>_<tag><value>.toml`` and loaded back through :func:`synthcap.assets.load`
    (an axis value the preset's own checks refuse fails here, naming the derived file);
    ``base`` itself when ``edit`` changes nothing."""
    table = read_toml(_preset_path(base, kind), what)
    derived = copy.deepcopy(table)
    edit(derived)
    if derived == table:
        return base
    name = f"{Path(base).stem}_{tag}{value_slug(value)}"
    if "name" in derived:
        derived["name"] = name
    path = write_toml(presets / kind / f"{name}.toml", derived,
                      f"{what} derived by synthcap sweep: {base} with {tag} = {value}")
    load(kind, path)
    return str(path.resolve())


def _imu_axis(tag: str, edit: Callable[[dict, Any], None]) -> Callable[[dict, Any, Path], dict]:
    """A data change deriving every IMU preset of ``[imu] presets`` with ``edit(preset, value)``."""
    def apply(table: dict, value: Any, presets: Path) -> dict:
        imu = table.setdefault("imu", {})
        imu["presets"] = [_derived(presets, "imu", p, tag, value, lambda t: edit(t, value), "IMU preset")
                          for p in imu.get("presets", ["xsens"])]
        return table

    return apply


def _scale_drift(preset: dict, factor: float) -> None:
    for sensor in ("accelerometer", "gyroscope"):
        part = preset.setdefault(sensor, {})
        for key in ("bias_instability", "rate_random_walk"):
            if factor != 1.0:
                part[key] = float(part.get(key, 0.0)) * factor


# The reference disturbance for presets without dipoles: the harsh preset's two objects.
def _reference_dipoles(preset: dict) -> list[dict]:
    return preset.get("dipoles") or read_toml(find("imu", "harsh"), "IMU preset")["dipoles"]


def _scale_dipoles(preset: dict, factor: float) -> None:
    if factor == (1.0 if preset.get("dipoles") else 0.0):
        return
    dipoles = [{**d, "moment_Am2": [float(m) * factor for m in d["moment_Am2"]]} for d in _reference_dipoles(preset)]
    preset.pop("dipoles", None)
    if factor != 0.0:
        preset["dipoles"] = dipoles


def _set_key(section: str, key: str) -> Callable[[dict, Any], None]:
    def edit(preset: dict, value: Any) -> None:
        if preset.get(section, {}).get(key) != value:
            preset.setdefault(section, {})[key] = value

    return edit


def _imu_preset_value(section: str, key: str, default: float) -> Callable[[dict, list[dict]], Any]:
    def identity(test: dict, stages: list[dict]) -> Any:
        values = {float(read_toml(_preset_path(p, "imu"), "IMU preset").get(section, {}).get(key, default))
                  for p in test.get("imu", {}).get("presets", ["xsens"])}
        return values.pop() if len(values) == 1 else None

    return identity


def _drift_identity(test: dict, stages: list[dict]) -> float:
    return 1.0


def _dipole_identity(test: dict, stages: list[dict]) -> float | None:
    has = {bool(read_toml(_preset_path(p, "imu"), "IMU preset").get("dipoles"))
           for p in test.get("imu", {}).get("presets", ["xsens"])}
    return (1.0 if has.pop() else 0.0) if len(has) == 1 else None


# ---------------------------------------------------------------------- vision and takes
def _vision_key(key: str, wrap: Callable[[Any], Any]) -> Callable[[dict, Any, Path], dict]:
    def apply(table: dict, value: Any, presets: Path) -> dict:
        table.setdefault("vision", {})[key] = wrap(value)
        return table

    return apply


def _vision_identity(key: str, unwrap: Callable[[Any], Any]) -> Callable[[dict, list[dict]], Any]:
    def identity(test: dict, stages: list[dict]) -> Any:
        from synthcap.synth.generate_config import VisionConfig  # deferred: mujoco, cv2 are heavy

        value = test.get("vision", {}).get(key, getattr(VisionConfig(), key))
        return unwrap(value)

    return identity


def _fixed_count(value: Any) -> int | None:
    if isinstance(value, int):
        return value
    lo, hi = value
    return lo if lo == hi else None


def _single(value: Any) -> Any:
    values = [value] if isinstance(value, str) else list(value)
    return values[0] if len(values) == 1 else None


def _detector_miss(table: dict, value: float, presets: Path) -> dict:
    from synthcap.vision.detector2d import detector_preset  # deferred: mujoco, cv2 are heavy

    vision = table.setdefault("vision", {})
    base = vision.get("detector", "openpose_like")
    config = detector_preset(base)
    if config.miss_visible == value:
        return table
    derived = dataclasses.asdict(dataclasses.replace(config, name=f"{Path(base).stem}_miss{value_slug(value)}",
                                                     miss_visible=value))
    path = write_toml(presets / "detector" / f"{derived['name']}.toml", derived,
                      f"detector preset derived by synthcap sweep: {base} with miss_visible = {value}")
    vision["detector"] = str(path.resolve())
    return table


def _detector_miss_identity(test: dict, stages: list[dict]) -> float:
    from synthcap.vision.detector2d import detector_preset  # deferred: mujoco, cv2 are heavy

    return detector_preset(test.get("vision", {}).get("detector", "openpose_like")).miss_visible


def camera_subset(count_or_numbers: int | tuple[int, ...], available: int) -> tuple[int, ...]:
    """0-based camera indices of a ``cameras`` axis value.

    Args:
        count_or_numbers: a count spread evenly over the ring (``4`` of 8: 0, 2, 4, 6 = cameras
            1, 3, 5, 7, TotalCapture's odd cameras), or 1-based camera numbers.
        available: the rig's number of cameras.

    Returns:
        The 0-based indices.

    Raises:
        ConfigError: more cameras, or a higher number, than the rig has.
    """
    if isinstance(count_or_numbers, int):
        if count_or_numbers > available:
            raise ConfigError(f"cameras: {count_or_numbers} cameras asked, the rig has {available}")
        return tuple(int(math.floor(k * available / count_or_numbers)) for k in range(count_or_numbers))
    if max(count_or_numbers) > available:
        raise ConfigError(f"cameras: camera {max(count_or_numbers)} asked, the rig has {available}")
    return tuple(n - 1 for n in count_or_numbers)


def _rig_cameras(name: str) -> list[dict]:
    return read_toml(_preset_path(name, "rigs"), "rig file")["cameras"]


def _cameras_data(table: dict, value: Any, presets: Path) -> dict:
    from synthcap.synth.synthesis import RANDOM_RIG  # deferred: mujoco is heavy

    cams = table.setdefault("cameras", {})
    rigs = []
    for rig in cams.get("rigs", ["totalcapture"]):
        if rig == RANDOM_RIG:
            raise ConfigError("cameras axis: a 'random' rig has no fixed cameras to choose from")
        keep = camera_subset(value, len(_rig_cameras(rig)))
        rigs.append(_derived(presets, "rigs", rig, "cams", tuple(k + 1 for k in keep),
                             lambda t, keep=keep: t.__setitem__("cameras", [t["cameras"][k] for k in keep]), "rig file"))
    cams["rigs"] = rigs
    return table


def _cameras_identity(test: dict, stages: list[dict]) -> int | None:
    counts = {len(_rig_cameras(r)) for r in test.get("cameras", {}).get("rigs", ["totalcapture"]) if r != "random"}
    return counts.pop() if len(counts) == 1 else None


def _take_length(table: dict, value: float, presets: Path) -> dict:
    takes = table.setdefault("takes", {})
    start = takes.get("frames", [0, 0])[0]
    takes["frames"] = [start, start + max(1, int(round(value * FPS)))]
    return table


def _take_length_identity(test: dict, stages: list[dict]) -> float | None:
    frames = test.get("takes", {}).get("frames")
    return None if frames is None else (frames[1] - frames[0]) / FPS


def _voxels(table: dict, value: int, presets: Path) -> dict:
    table.setdefault("output", {})["pvh_resolution"] = value
    return table


def _voxels_identity(test: dict, stages: list[dict]) -> int:
    from synthcap.synth.generate_config import OutputConfig  # deferred: mujoco, cv2 are heavy

    return test.get("output", {}).get("pvh_resolution", OutputConfig().pvh_resolution)


# ---------------------------------------------------------------------- stage axes
def _stage_key(table_name: str, key: str) -> Callable[[dict, Any], dict]:
    def apply(stage: dict, value: Any) -> dict:
        part = stage
        for name in table_name.split("."):
            part = part.setdefault(name, {})
        part[key] = value
        return stage

    return apply


def _lookback_identity(test: dict, stages: list[dict]) -> int | None:
    from synthcap.models.config import model_preset  # deferred: torch is heavy (the models package)

    values = {s.get("model", {}).get("temporal", {}).get("lookback", model_preset(s.get("size", "small"), "temporal").lookback)
              for s in stages if s.get("stage") in TEMPORAL_STAGES}
    return values.pop() if len(values) == 1 else None


def _show_voxels(value: int) -> str:
    return f"{value} × {value} × {value}"


def _show_percent(value: float) -> str:
    return f"{100 * value:g}"


def _show_cameras(value: int | tuple[int, ...]) -> str:
    return str(value) if isinstance(value, int) else f"{len(value)} ({','.join(map(str, value))})"


AXES: dict[str, Axis] = {a.name: a for a in (
    Axis("imu_drift", "IMU drift (x preset)", "scale of the gyroscope and accelerometer bias instability and rate "
         "random walk of every IMU preset", frozenset({IMU}), _number(0.0, 1000.0),
         data=_imu_axis("drift", _scale_drift), identity=_drift_identity),
    Axis("magnetic", "Magnetic disturbance (x)", "scale of the ferromagnetic dipoles' moments (presets without dipoles: "
         "the harsh preset's two objects, so 1 = harsh's disturbance)", frozenset({IMU}), _number(0.0, 1000.0),
         data=_imu_axis("magnetic", _scale_dipoles), identity=_dipole_identity),
    Axis("imu_dropout", "IMU dropouts (bursts/min)", "radio dropout bursts per minute and sensor ([dropouts] "
         "burst_rate_per_min)", frozenset({IMU}), _number(0.0, 600.0),
         data=_imu_axis("dropout", _set_key("dropouts", "burst_rate_per_min")),
         identity=_imu_preset_value("dropouts", "burst_rate_per_min", 0.0)),
    Axis("time_offset", "IMU-video offset (s)", "IMU clock offset against the video ([timing] offset_s, seconds; "
         "positive: the IMU samples late)", frozenset({IMU}), _number(-10.0, 10.0),
         data=_imu_axis("offset", _set_key("timing", "offset_s")), identity=_imu_preset_value("timing", "offset_s", 0.0)),
    Axis("occluders", "Occluders", "random props per take ([vision] occluders)", frozenset({VISION}),
         _number(0, 20, integer=True), data=_vision_key("occluders", lambda v: [v, v]),
         identity=_vision_identity("occluders", _fixed_count)),
    Axis("matte_faults", "Matte faults", "matte fault preset (clean, studio, harsh or a .toml)", frozenset({VISION}), _name,
         data=_vision_key("faults", lambda v: [v]), identity=_vision_identity("faults", _single), numeric=False),
    Axis("detector", "Detector", "2D detector preset (perfect, openpose_like, noisy or a .toml)", frozenset({VISION}), _name,
         data=_vision_key("detector", lambda v: v), identity=_vision_identity("detector", lambda v: v), numeric=False),
    Axis("detector_miss", "Detector miss rate", "probability that the detector misses a visible joint (miss_visible of "
         "the base detector preset)", frozenset({VISION}), _number(0.0, 1.0), data=_detector_miss,
         identity=_detector_miss_identity),
    Axis("cameras", "Num Cams", "cameras of the rig: a count (spread evenly over the ring) or 1-based camera numbers "
         "(Table 7)", frozenset({VISION}), _cameras, data=_cameras_data, identity=_cameras_identity, show=_show_cameras),
    Axis("take_length", "Take length (s)", "seconds of each test take after its calibration T-pose ([takes] frames; a "
         "motion shorter than that ends sooner)", frozenset({VISION, IMU}), _number(0.0, 600.0, open_low=True),
         data=_take_length, identity=_take_length_identity),
    Axis("voxels", "Voxels", "PVH voxels per axis over the same volume (Table 9); regenerates every take and retrains "
         "the vision stages", frozenset({VISION}), _number(*RESOLUTION_RANGE, integer=True), training=True,
         regenerates_training=True, data=_voxels, identity=_voxels_identity, show=_show_voxels),
    Axis("data_fraction", "% Train Data", "share of the training items every stage trains on (Table 8; nested subsets "
         "for one seed)", frozenset(), _number(0.0, 1.0, open_low=True), training=True, stages=ALL_STAGES,
         stage=_stage_key("data", "fraction"), identity=lambda test, stages: 1.0, show=_show_percent),
    Axis("lookback", "Look-back (frames)", "frames of the LSTMs' look-back window (Fig. 13)", frozenset(),
         _number(1, 1000, integer=True), training=True, stages=TEMPORAL_STAGES,
         stage=_stage_key("model.temporal", "lookback"), identity=_lookback_identity),
)}  # fmt: skip


def axis(name: str, where: str = "sweep spec") -> Axis:
    """The axis kind ``name`` (ConfigError naming ``where`` and the allowed ones)."""
    if name not in AXES:
        raise ConfigError(f"{where}: unknown axis {name!r}; axes: {', '.join(AXES)}")
    return AXES[name]


__all__ = ["ALL_STAGES", "AXES", "Axis", "IMU", "TEMPORAL_STAGES", "VISION", "axis", "camera_subset", "value_slug"]
