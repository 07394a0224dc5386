"""The fuzz targets: one per parser, each a call of the project's public reader on a (mutated)
file and a check of what it returned.

A target's ``parse(path, files)`` reads the mutated file ``path`` (``files``: the target's seed
files as copied into the trial folder, for companions such as the ASF beside an AMC).
``check(result)`` returns why the result is garbage (a non-finite or physically absurd value
the reader should have refused), or None. Outcomes of a trial (:func:`run_trial`):

- ``ok``: a value that passes the check, ``error``: one of the package's own errors,
- ``garbage``: a value that fails the check (accepted garbage),
- ``crash``: any other exception (a traceback instead of the promised one-line error),
- ``misplaced``: one of the package's errors naming another line than the damaged one (the
  ``gap`` targets, whose mutation knows where the rows were lost).
"""

from __future__ import annotations

import dataclasses
import importlib
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

MAX_COORDINATE_M = 1e4  # beyond this a position in metres is garbage (10 km)


@dataclass(frozen=True)
class Target:
    """One parser: ``seeds`` (keys of :func:`fuzz.seeds.write_seeds`, the first one's files are
    mutated, the others are companions), ``kind`` (how to mutate: text, hdf5, npz, source)."""

    name: str
    seeds: tuple[str, ...]
    kind: str
    parse: Callable[[Any, dict[str, list]], Any]
    check: Callable[[Any], str | None]
    owner: str = "issue17"  # who fixes its findings (another helper's module: "other")


# ---------------------------------------------------------------------- checks
def _finite_within(values: Any, bound: float) -> bool:
    a = np.asarray(values, dtype=np.float64)
    return bool(np.all(np.isfinite(a)) and (a.size == 0 or np.abs(a).max() <= bound))


def motion_problem(m: Any) -> str | None:
    """Why a Motion is garbage (metres, Z up, unit quaternions), or None."""
    if m.num_frames < 1:
        return "no frames"
    if not (np.isfinite(m.fps) and 1.0 <= m.fps <= 10_000.0):
        return f"fps {m.fps}"
    if not _finite_within(m.root_positions, MAX_COORDINATE_M):
        return "root positions non-finite or beyond 10 km"
    if not _finite_within(m.skeleton.offsets, 100.0):
        return "bone offsets non-finite or beyond 100 m"
    norm = np.linalg.norm(m.rotations, axis=-1)
    if not (np.all(np.isfinite(norm)) and np.abs(norm - 1.0).max() < 1e-6):
        return "rotations not unit quaternions"
    return None


def _sensor_problem(data: Any) -> str | None:
    """Structure only: NaN / inf readings are data here (the reader decides which to trust)."""
    k, s = data.orientation.shape[:2]
    if data.orientation.shape != (k, s, 4) or data.acceleration.shape != (k, s, 3) or s != len(data.names):
        return "inconsistent shapes"
    return None


def _unit_problem(q: Any) -> str | None:
    norm = np.linalg.norm(np.asarray(q, dtype=np.float64), axis=-1)
    if not (np.all(np.isfinite(norm)) and np.abs(norm - 1.0).max() < 1e-6):
        return f"quaternions not unit (norms {np.round(norm, 4).tolist()[:4]}...)"
    return None


def camera_problem(cam: Any) -> str | None:
    """Why a Camera is physically absurd, or None."""
    side = max(cam.width, cam.height)
    if not (1 <= cam.width <= 16384 and 1 <= cam.height <= 16384):
        return f"image {cam.width}x{cam.height}"
    if not all(0.01 * side <= f <= 100 * side for f in (cam.fx, cam.fy)):
        return f"focal length fx={cam.fx} fy={cam.fy} for a {side} px image"
    if not (abs(cam.k1) <= 10 and _finite_within(cam.t, 1000.0) and _finite_within(cam.R, 1.0 + 1e-6)):
        return f"k1={cam.k1}, t={cam.t}"
    return None


def _cameras_problem(cameras: Any) -> str | None:
    return next((p for p in map(camera_problem, cameras) if p), None)


def _plan_problem(specs: list) -> str | None:
    for s in specs:
        if not (16 <= s.width <= 4096 and 16 <= s.height_px <= 4096):
            return f"image {s.width}x{s.height_px}"
        if not (np.isfinite(s.semantic_sigma) and 0 < s.semantic_sigma <= 10):
            return f"semantic_sigma {s.semantic_sigma}"
        if not 0 <= s.occluders <= 20:
            return f"{s.occluders} occluders"
        if not 0 <= s.seed < 2**32:
            return f"seed {s.seed}"
    return None


def _numbers_problem(obj: Any, bound: float = 1e4) -> str | None:
    """Every number in a (nested) dataclass finite and within ``bound``."""
    values = []

    def walk(v: Any) -> None:
        if dataclasses.is_dataclass(v):
            for f in dataclasses.fields(v):
                walk(getattr(v, f.name))
        elif isinstance(v, (tuple, list)):
            for x in v:
                walk(x)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            values.append(float(v))

    walk(obj)
    return None if _finite_within(values, bound) else "a number non-finite or beyond 1e4"


def _body_problem(shape: Any) -> str | None:
    from synthcap.body.shapes import size_fields

    if not (0.3 <= shape.reference_height <= 3.0 and 0.3 <= shape.suggested_height <= 3.0):
        return "heights"
    sizes = [getattr(shape, f) for f in size_fields()]
    return None if all(0 < s <= 0.5 * shape.reference_height for s in sizes) else "a size beyond half the body height"


def _take_problem(take: Any) -> str | None:
    t, v = take.num_frames, take.info.num_views
    if not (np.isfinite(take.info.fps) and take.info.fps > 0):
        return f"fps {take.info.fps}"
    if take.mattes.shape[:2] != (t, v) or len(take.info.cameras) != v:
        return "mattes do not fit the cameras"
    return _cameras_problem(take.info.cameras)


def _detections_problem(table: Any) -> str | None:
    if not (_finite_within(table.pixels, 1e6) and np.all((table.confidence >= 0) & (table.confidence <= 1))):
        return "pixels or confidences out of range"
    return None if np.all(np.diff(table.frames) > 0) else "frames not increasing"


def _keypoints_problem(result: Any) -> str | None:
    px, conf = result
    ok = _finite_within(px, 1e6) and np.all((conf >= 0) & (conf <= 1))
    return None if ok else "pixels or confidences out of range"


def _plates_problem(images: Any) -> str | None:
    return None if all(im.dtype == np.uint8 and im.ndim == 3 and im.shape[2] == 3 for im in images) else "not RGB"


# ---------------------------------------------------------------------- parsers
def _asf(path: Path, files: dict) -> Any:
    from synthcap.motion.asf_amc import load_asf_amc

    return load_asf_amc(path, files["amc"][0])


def _amc(path: Path, files: dict) -> Any:
    from synthcap.motion.asf_amc import load_asf_amc

    return load_asf_amc(files["asf"][0], path)


def _dm_cmu(path: Path, files: dict) -> Any:
    from synthcap.motion.dm_cmu import list_clips, load_dm_cmu

    return load_dm_cmu(path, list_clips(path)[0])


def _procedural(source: str, files: dict) -> Any:
    from synthcap.motion.sources import load_motion

    return load_motion(source, fps=None)


def _totalcapture_gt(path: Path, files: dict) -> Any:
    from synthcap.motion.totalcapture_gt import load_totalcapture_gt

    pos, ori = files["totalcapture_gt"]
    return load_totalcapture_gt(pos, ori)


def _generate(path: Path, files: dict) -> Any:
    from synthcap.synth.generate_config import load_config, plan_takes

    return plan_takes(load_config(path))


def _detections(path: Path, files: dict) -> Any:
    from synthcap.datasets.totalcapture.detections import load_detections

    return load_detections(path, list(range(1, 9)))


def _clean_plates(path: Path, files: dict) -> Any:
    from synthcap.datasets.totalcapture import reader

    return reader._load_plates(str(path), [1, 3, 8], [(16, 9)] * 3)


def _reader(module: str, function: str) -> Callable[[Any, dict], Any]:
    """A parse function calling ``module.function(path)`` (imported at its first call)."""

    def parse(path: Path, files: dict) -> Any:
        return getattr(importlib.import_module(module), function)(path)

    return parse


TARGETS: dict[str, Target] = {t.name: t for t in (
    Target("bvh", ("bvh",), "text", _reader("synthcap.motion.bvh", "load_bvh"), motion_problem),
    Target("asf", ("asf", "amc"), "text", _asf, motion_problem),
    Target("amc", ("amc", "asf"), "text", _amc, motion_problem),
    Target("dm_cmu", ("dm_cmu",), "hdf5", _dm_cmu, motion_problem),
    Target("procedural", ("procedural",), "source", _procedural, motion_problem),
    Target("sensors", ("sensors",), "text", _reader("synthcap.imu.formats", "read_sensors"), _sensor_problem),
    Target("aux_sensors", ("aux_sensors",), "text", _reader("synthcap.imu.formats", "read_sensors"), _sensor_problem),
    Target("aux_gap", ("aux_long",), "gap", _reader("synthcap.imu.formats", "read_sensors"), _sensor_problem),
    Target("imu_calibration", ("imu_calibration",), "text", _reader("synthcap.imu.formats", "read_calibration_file"), _unit_problem),
    Target("camera_calibration", ("camera_calibration",), "text", _reader("synthcap.cameras.calibration_file", "read_calibration"), _cameras_problem),
    Target("totalcapture_gt", ("totalcapture_gt",), "text", _totalcapture_gt, motion_problem, owner="other"),
    Target("generate_toml", ("generate_toml",), "text", _generate, _plan_problem),
    Target("generate_yaml", ("generate_yaml",), "text", _generate, _plan_problem),
    Target("openpose", ("openpose",), "text", _reader("synthcap.vision.openpose", "read_keypoints_file"), _keypoints_problem),
    Target("detections", ("detections",), "npz", _detections, _detections_problem, owner="other"),
    Target("clean_plates", ("clean_plates",), "npz", _clean_plates, _plates_problem, owner="other"),
    Target("plate", ("plate",), "text", _reader("synthcap.render.plates", "read_plate"), _numbers_problem),
    Target("rig", ("rig",), "text", _reader("synthcap.cameras.rigs", "read_rig"), lambda rig: _cameras_problem(rig.cameras)),
    Target("body", ("body",), "text", _reader("synthcap.body.shapes", "load_body_shape"), _body_problem),
    Target("take", ("take",), "hdf5", _reader("synthcap.data.hdf5_take", "read_take"), _take_problem),
)}  # fmt: skip


def crash_key(exc: BaseException) -> str:
    """``Type at file:line``: the innermost frame inside synthcap (else the innermost one)."""
    frames = traceback.extract_tb(exc.__traceback__)
    ours = [f for f in frames if "/synthcap/" in f.filename.replace("\\", "/")]
    frame = (ours or frames or [None])[-1]
    if frame is None:
        return type(exc).__name__
    name = frame.filename.replace("\\", "/")
    name = name.split("/synthcap/", 1)[-1] if ours else Path(name).name
    return f"{type(exc).__name__} at {name}:{frame.lineno}"


def run_trial(target: Target, value: Any, files: dict, line: int | None = None) -> tuple[str, str]:
    """Parse one (mutated) input: ``(outcome, detail)`` (module docstring); ``line``: the
    line the error must name (a ``gap`` target's)."""
    from synthcap.errors import SynthcapError

    try:
        result = target.parse(value, files)
    except SynthcapError as exc:
        if line is not None and getattr(exc, "line", None) != line:
            return "misplaced", f"{type(exc).__name__} at line {getattr(exc, 'line', None)}, the rows lost at line {line}"
        return "error", type(exc).__name__
    except Exception as exc:  # noqa: BLE001 - what the harness counts
        return "crash", crash_key(exc)
    if line is not None:
        return "garbage", f"rows lost at line {line}, and the file accepted"
    try:
        problem = target.check(result)
    except Exception as exc:  # noqa: BLE001 - a result the check cannot even inspect
        problem = f"uncheckable result ({type(exc).__name__}: {exc})"
    return ("garbage", problem) if problem else ("ok", "")
