"""TotalCapture IMU files (DESIGN.md), read and written with the dataset's own numbers.

- ``<seq>_Xsens.sensors``: first line ``13<TAB>n_frames``; per frame a line holding the
  1-based frame number, then 13 lines ``Name<TAB>qw<TAB>qx<TAB>qy<TAB>qz<TAB>ax<TAB>ay<TAB>az``
  (orientation sensor -> IMU world, wxyz; acceleration in the sensor frame with gravity).
- ``<seq>_Xsens_AuxFields.sensors``: the same with 13 values: quaternion wxyz, acc xyz,
  gyro xyz, mag xyz (sensor frame). The sequence part's capitalisation varies
  (``Acting1_...`` / ``acting1_...``): :func:`find_sensor_file` tries both.
- ``<seq>_calib_imu_ref.txt`` / ``_calib_imu_bone.txt``: first line ``13``, then
  ``Name qx qy qz qw`` per sensor (xyzw order). Bone orientation in the Vicon frame:
  R = R(q_ref) R(q_sensor) R(q_bone)^T, with q_sensor the ``.sensors`` quaternion (w x y z).
  q_ref maps the Xsens IMU world (one for all sensors on a real take) to the Vicon world,
  q_bone is the sensor's orientation in its Vicon bone frame (x right, y back, z down in the
  T-pose, :mod:`synthcap.motion.totalcapture_gt`). This is the formula of two independent
  public readers of these files:

  - Xinyu-Yi/PNP, ``process.py`` (``process_totalcapture``): ``q = (line[4], line[1],
    line[2], line[3])`` (file xyzw -> wxyz), ``RSB = R(q_bone)^T``, ``RIM = R(q_ref)^T`` and
    the bone in the Vicon world ``RIM^T R_IS RSB`` (before its own change to SMPL's frames);
  - gait-tech/gaittoolbox, ``+mocapdb/@XsensBody/loadCalib.m`` (``rval = [rval(4) rval(1:3)]``:
    xyzw -> wxyz) with ``+experiment/runTCD01Experiment.m``: ``quatmultiply(calibIR.ori,
    quatmultiply(dataS.ori, quatconj(calibIB.ori)))`` = q_ref q_sensor q_bone^* (Hamilton
    products, scalar first). ``tests/test_totalcapture_real.py`` checks ours against both on
    the same numbers.

Frames. ``.sensors`` values stay as the dataset has them: orientation sensor -> IMU world
(Xsens' Z-up, magnetic-north frame), vectors in the sensor frame; these need no conversion.
The calibration files map into the Y-up Vicon world; inside synthcap the world is Z-up, so
the reader turns ``q_ref`` and ``q_bone`` into ``C q`` (C = ``rotations.Q_Y_UP_TO_Z_UP``)
and the writer back: with bone frames carried into the Z-up world as the BVH importer does
(q' = C q C^-1), C R(q_ref) R_m R(q_bone)^T C^-1 = R(C q_ref) R_m R(C q_bone)^T.
Sensors are looked up by name, not position. Malformed files raise :class:`SensorFormatError` /
:class:`CalibrationFormatError` with the file and line: bytes that are not UTF-8, numbers
that are not ASCII (:mod:`synthcap.text_input`), wrong counts, truncation, more than
:data:`MAX_FRAMES` frames. ``.sensors`` values are returned as written, NaN and inf included
(a dropped reading; which readings to trust is the reader's decision,
:mod:`synthcap.datasets.totalcapture.reader`). A calibration quaternion must be finite with a
norm within :data:`CALIBRATION_NORM_TOLERANCE` of 1 (it is then normalised): a zero or
non-unit quaternion is no rotation.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synthcap import rotations
from synthcap.errors import CalibrationFormatError, SensorFormatError
from synthcap.imu.readings import ImuCalibration, ImuReadings
from synthcap.motion.joint_sets import IMU_NAMES
from synthcap.text_input import parse_count, parse_floats, read_text
from synthcap.text_output import write_text_atomic

BASIC_VALUES = 7
AUX_VALUES = 13
MAX_FRAMES = 1_000_000  # 4.6 hours at 60 Hz
CALIBRATION_NORM_TOLERANCE = 0.01  # |norm - 1|: allows values rounded to 3 decimals


@dataclass(frozen=True)
class SensorFile:
    """The numbers of a ``.sensors`` file, sensors in ``names`` order.

    ``orientation (K, S, 4)`` wxyz; ``acceleration (K, S, 3)``; ``gyro`` and
    ``magnetometer`` ``(K, S, 3)`` for AuxFields files, else None."""

    names: tuple[str, ...]
    orientation: np.ndarray
    acceleration: np.ndarray
    gyro: np.ndarray | None = None
    magnetometer: np.ndarray | None = None


def _fmt(values: np.ndarray) -> str:
    return "\t".join(f"{v:.9g}" for v in values)


def write_sensors(path: str | Path, data: SensorFile) -> None:
    """Write ``data`` as ``*_Xsens.sensors`` (no gyro: 7 values a sensor) or
    ``*_Xsens_AuxFields.sensors`` (13 values), ``%.9g``, frames numbered from 1.

    Args:
        path: the file written.
        data: orientation wxyz sensor -> IMU world, acceleration m/s^2 (and gyro rad/s,
            magnetometer a.u.), sensor frame, ``(K, S, ...)``.
    """
    parts = [data.orientation, data.acceleration]
    if data.gyro is not None:
        parts += [data.gyro, data.magnetometer]
    values = np.concatenate(parts, axis=-1)
    lines = [f"{len(data.names)}\t{values.shape[0]}"]
    for k in range(values.shape[0]):
        lines.append(str(k + 1))
        lines.extend(f"{name}\t{_fmt(values[k, s])}" for s, name in enumerate(data.names))
    write_text_atomic(path, "\n".join(lines) + "\n")


def _sensor_lines(path: Path) -> tuple[list[str], list[int]]:
    """Non-blank lines (CRLF, trailing TABs / spaces stripped) and their 1-based line numbers."""
    text = read_text(path, SensorFormatError, "IMU file")
    kept = [(n, line.rstrip("\t \r")) for n, line in enumerate(text.splitlines(), start=1) if line.strip()]
    return [line for _, line in kept], [n for n, _ in kept]


def read_sensors(path: str | Path, names: tuple[str, ...] = IMU_NAMES) -> SensorFile:
    """Read a ``.sensors`` file; the value count (7 or 13) is taken from its first sensor line.

    Tolerates CRLF, trailing TABs / spaces and blank lines; any other deviation raises.

    Args:
        path: a ``*_Xsens.sensors`` or ``*_Xsens_AuxFields.sensors`` file.
        names: the expected sensors, the order of the returned arrays (lines are matched by name).

    Returns:
        The :class:`SensorFile`: ``orientation`` ``(K, S, 4)`` wxyz sensor -> IMU world,
        ``acceleration`` ``(K, S, 3)`` m/s^2 sensor frame (with gravity), ``gyro`` /
        ``magnetometer`` ``(K, S, 3)`` for AuxFields files (else None); float64, as written
        (NaN / inf kept).

    Raises:
        SensorFormatError: with the file's own line number where the deviation shows (lost
            rows: the line after the gap): bad header, sensor count, value count, unknown or
            repeated sensor, non-numbers, missing or extra frames, more than :data:`MAX_FRAMES`.
    """
    path = Path(path)
    lines, numbers = _sensor_lines(path)
    if not lines:
        raise SensorFormatError("empty file, expected a header '13<TAB>n_frames'", path, 1)
    head = [parse_count(h) for h in lines[0].split()]
    if len(head) != 2 or None in head or head[1] > MAX_FRAMES:
        raise SensorFormatError(
            f"header must be 'n_sensors<TAB>n_frames' (whole numbers, at most {MAX_FRAMES} frames), got {lines[0]!r}",
            path, numbers[0])
    n_sensors, n_frames = head
    if n_sensors != len(names):
        raise SensorFormatError(f"header says {n_sensors} sensors, expected {len(names)}", path, numbers[0])
    n_values = len(lines[2].split("\t")) - 1 if n_frames and len(lines) > 2 else BASIC_VALUES
    if n_values not in (BASIC_VALUES, AUX_VALUES):
        raise SensorFormatError(f"expected {BASIC_VALUES} or {AUX_VALUES} values per sensor, got {n_values}", path, numbers[2])
    values = np.empty((n_frames, n_sensors, n_values))
    index = {name: i for i, name in enumerate(names)}
    order = list(names)  # the sensor order of the file (its first frame's), to place lost rows
    cursor = 1
    for k in range(n_frames):
        if cursor >= len(lines):
            raise SensorFormatError(f"header promises {n_frames} frames, the file ends after {k}", path, numbers[-1])
        _frame_number(lines[cursor], k + 1, path, numbers[cursor])
        rows: list[tuple[str, int]] = []  # (sensor, line) of this frame so far
        seen: set[str] = set()
        for _ in range(n_sensors):
            cursor += 1
            if cursor >= len(lines) or _is_count(lines[cursor]):
                end = numbers[-1] if cursor >= len(lines) else numbers[cursor]
                lost = [n for n in order if n not in seen]
                raise SensorFormatError(f"frame {k + 1} lacks the sensor line(s) of {', '.join(lost)}", path,
                                        _gap_line(rows, order, end))
            name, row = _sensor_row(lines[cursor], index, seen, n_values, k + 1, path, numbers[cursor])
            values[k, index[name]] = row
            rows.append((name, numbers[cursor]))
            seen.add(name)
        if k == 0:
            order = [n for n, _ in rows]
        cursor += 1
    if cursor < len(lines):
        raise SensorFormatError(f"data after the {n_frames} frames the header promises", path, numbers[cursor])
    aux = n_values == AUX_VALUES
    return SensorFile(
        names=tuple(names),
        orientation=values[..., :4],
        acceleration=values[..., 4:7],
        gyro=values[..., 7:10] if aux else None,
        magnetometer=values[..., 10:13] if aux else None,
    )


def _frame_number(line: str, expected: int, path: Path, where: int) -> None:
    """SensorFormatError unless ``line`` is frame number ``expected`` (naming lost frames)."""
    text = line.strip()
    if text == str(expected):
        return
    got = parse_count(text)
    if got is not None and got > expected:
        lost = f"frame {expected}" if got == expected + 1 else f"frames {expected} to {got - 1}"
        raise SensorFormatError(f"expected frame number {expected}, got {got}: {lost} missing", path, where)
    raise SensorFormatError(f"expected frame number {expected}, got {text!r} (frames missing or out of order)", path, where)


def _is_count(line: str) -> bool:
    """Whether ``line`` is a lone whole number (a frame number)."""
    return parse_count(line.strip()) is not None


def _gap_line(rows: list[tuple[str, int]], order: list[str], end: int) -> int:
    """Where a frame's lost sensor lines were: before its first line out of the file's sensor
    ``order`` when the lines it has keep that order, else (or after its last line) ``end``."""
    names = [n for n, _ in rows]
    kept = [n for n in order if n in names]
    if names != kept:
        return end
    for (name, line), expected in zip(rows, order):
        if name != expected:
            return line
    return end


def _sensor_row(line: str, index: dict[str, int], seen: set[str], n_values: int, frame: int, path: Path,
                where: int) -> tuple[str, list[float]]:
    """One sensor line of frame ``frame`` (``seen``: its sensors so far): its name and values."""
    fields = line.split("\t")
    name = fields[0].strip()
    if name not in index:
        raise SensorFormatError(f"unknown sensor name {name!r}; expected one of {', '.join(index)}", path, where)
    if name in seen:
        raise SensorFormatError(f"sensor {name!r} appears twice in frame {frame}", path, where)
    if len(fields) - 1 != n_values:
        raise SensorFormatError(f"sensor {name!r}: expected {n_values} values, got {len(fields) - 1}", path, where)
    row = parse_floats([f.strip() for f in fields[1:]])
    if row is None:
        raise SensorFormatError(f"sensor {name!r}: values must be numbers, got {fields[1:]}", path, where)
    return name, row


def find_sensor_file(folder: str | Path, subject: str, sequence: str, aux: bool) -> Path:
    """Find a take's IMU file, trying both capitalisations (``s1_acting1_Xsens.sensors``,
    ``S1_Acting1_...``, or the sequence without the subject).

    Args:
        folder: where to look.
        subject: e.g. ``"s1"``.
        sequence: e.g. ``"acting1"``.
        aux: the ``_Xsens_AuxFields.sensors`` file instead of ``_Xsens.sensors``.

    Returns:
        The existing path.

    Raises:
        SensorFormatError: none of the names exists (the message lists those tried).
    """
    folder = Path(folder)
    suffix = "_Xsens_AuxFields.sensors" if aux else "_Xsens.sensors"
    tried = []
    for subj in (subject.lower(), subject.upper(), subject):
        for seq in (sequence.lower(), sequence.capitalize(), sequence):
            for stem in (f"{subj}_{seq}", seq):
                p = folder / f"{stem}{suffix}"
                tried.append(p.name)
                if p.exists():
                    return p
    raise SensorFormatError(f"no IMU file for {subject} {sequence} in {folder} (tried {', '.join(dict.fromkeys(tried))})")


def write_calibration(ref_path: str | Path, bone_path: str | Path, calib: ImuCalibration, names: tuple[str, ...] = IMU_NAMES) -> None:
    """Write ``*_calib_imu_ref.txt`` and ``*_calib_imu_bone.txt`` (xyzw, Y-up Vicon world):
    ``C^-1 q`` of synthcap's Z-up ``calib.ref`` (R_iw) and ``calib.bone`` (R_ib), whose bone
    frames must be the Vicon ones for the files to mean what the dataset's do.

    Args:
        ref_path: the reference file written.
        bone_path: the bone file written.
        calib: ``(S, 4)`` wxyz ``ref`` and ``bone``, Z-up world.
        names: the sensor of each row.
    """
    to_file = rotations.conjugate(rotations.Q_Y_UP_TO_Z_UP)
    for path, quats in ((ref_path, calib.ref), (bone_path, calib.bone)):
        xyzw = rotations.wxyz_to_xyzw(rotations.multiply(to_file, quats))
        lines = [str(len(names))] + [f"{n} " + " ".join(f"{v:.9g}" for v in q) for n, q in zip(names, xyzw)]
        write_text_atomic(path, "\n".join(lines) + "\n")


def read_calibration_file(path: str | Path, names: tuple[str, ...] = IMU_NAMES) -> np.ndarray:
    """One calibration file as on disk (Y-up Vicon world, not converted).

    Args:
        path: a ``*_calib_imu_ref.txt`` or ``*_calib_imu_bone.txt``.
        names: the sensors expected, the order of the rows returned.

    Returns:
        ``(S, 4)`` unit wxyz (the file's xyzw reordered and normalised).

    Raises:
        CalibrationFormatError: with the line: bad count line, unknown or repeated sensor,
            not 4 numbers, a quaternion not finite or off unit norm by more than
            :data:`CALIBRATION_NORM_TOLERANCE`, sensors missing.
    """
    path = Path(path)
    lines = read_text(path, CalibrationFormatError, "IMU calibration file").splitlines()
    if not lines or lines[0].strip() != str(len(names)):
        raise CalibrationFormatError(f"first line must be '{len(names)}'", path, 1)
    out = np.full((len(names), 4), np.nan)
    for i, line in enumerate(lines[1:], start=2):
        fields = line.split()
        if not fields:
            continue
        if fields[0] not in names:
            raise CalibrationFormatError(f"unknown sensor name {fields[0]!r}; expected one of {', '.join(names)}", path, i)
        if not np.isnan(out[names.index(fields[0]), 0]):
            raise CalibrationFormatError(f"sensor {fields[0]!r} appears twice", path, i)
        if len(fields) != 5:
            raise CalibrationFormatError(f"expected 'Name qx qy qz qw', got {len(fields) - 1} values", path, i)
        out[names.index(fields[0])] = _calibration_quaternion(fields, path, i)
    missing = [n for n, q in zip(names, out) if np.isnan(q[0])]
    if missing:
        raise CalibrationFormatError(f"sensors missing: {', '.join(missing)}", path, len(lines))
    return out


def _calibration_quaternion(fields: list[str], path: Path, line: int) -> np.ndarray:
    """``Name qx qy qz qw`` -> the unit wxyz quaternion (normalised; refused if far from unit)."""
    values = parse_floats(fields[1:])
    if values is None:
        raise CalibrationFormatError(f"values must be numbers, got {fields[1:]}", path, line)
    q = np.array(values)
    norm = float(np.linalg.norm(q)) if np.isfinite(q).all() else float("nan")
    if not abs(norm - 1.0) <= CALIBRATION_NORM_TOLERANCE:
        raise CalibrationFormatError(
            f"sensor {fields[0]!r}: quaternion {' '.join(fields[1:])} has norm {norm:.6g}; expected a finite unit "
            f"quaternion (norm within {CALIBRATION_NORM_TOLERANCE} of 1)", path, line)
    return rotations.xyzw_to_wxyz(q / norm)


def read_calibration(ref_path: str | Path, bone_path: str | Path, names: tuple[str, ...] = IMU_NAMES) -> ImuCalibration:
    """Read the ref / bone calibration pair into synthcap's Z-up world (module docstring):
    ``ref = C q_ref``, ``bone = C q_bone`` (wxyz), so that Eq. 10 (``bone_orientations``) gives
    the Vicon bone frames as the ground-truth reader carries them, C R(q_ref) R_m R(q_bone)^T C^-1.

    Args:
        ref_path: the ``*_calib_imu_ref.txt`` file.
        bone_path: the ``*_calib_imu_bone.txt`` file.
        names: the sensors, the row order of the result.

    Returns:
        The :class:`ImuCalibration`, ``(S, 4)`` wxyz each.

    Raises:
        CalibrationFormatError: either file is malformed (:func:`read_calibration_file`).
    """
    c = rotations.Q_Y_UP_TO_Z_UP
    ref, bone = read_calibration_file(ref_path, names), read_calibration_file(bone_path, names)
    return ImuCalibration(rotations.multiply(c, ref), rotations.multiply(c, bone))


def write_take(readings: ImuReadings, folder: str | Path, stem: str) -> dict[str, Path]:
    """Write a simulated take as TotalCapture files ``<stem>_Xsens.sensors``,
    ``<stem>_Xsens_AuxFields.sensors`` and (if calibrated) the two calibration files.

    Args:
        readings: the simulated readings (wxyz, m/s^2, rad/s, a.u.; calibration Z-up).
        folder: the output folder (created).
        stem: the file-name stem, e.g. ``"s1_synthetic1"``.

    Returns:
        The paths written, keys ``"sensors"``, ``"aux"`` and, if calibrated, ``"ref"``, ``"bone"``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"sensors": folder / f"{stem}_Xsens.sensors", "aux": folder / f"{stem}_Xsens_AuxFields.sensors"}
    write_sensors(paths["sensors"], SensorFile(readings.names, readings.orientation, readings.acceleration))
    write_sensors(paths["aux"], SensorFile(readings.names, readings.orientation, readings.acceleration, readings.gyro, readings.magnetometer))
    if readings.calibration is not None:
        paths["ref"], paths["bone"] = folder / f"{stem}_calib_imu_ref.txt", folder / f"{stem}_calib_imu_bone.txt"
        write_calibration(paths["ref"], paths["bone"], readings.calibration, readings.names)
    return paths
