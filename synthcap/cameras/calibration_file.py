"""Read and write camera calibration in TotalCapture's ``calibration.cal`` format.

Layout (DESIGN.md): a header line ``n_cameras distortion_order``, then per camera 7 lines::

    min_row max_row min_col max_col      (0 1079 0 1919 for 1920x1080)
    fx fy cx cy                          (pixels)
    k1 [k2 ...]                          (distortion_order coefficients)
    R row 1
    R row 2
    R row 3
    t                                    (metres; x_cam = R x_world + t)

The reader tolerates CRLF line ends, trailing whitespace and blank lines. It names cameras
``cam1 .. camN`` (TotalCapture's video names). Physical limits, beyond which a file is
refused (naming the line and camera): at most :data:`MAX_CAMERAS` cameras and
:data:`MAX_DISTORTION_ORDER` coefficients, images of at most :data:`MAX_IMAGE_SIDE` pixels a
side, focal lengths from :data:`MIN_FOCAL_RATIO` to :data:`MAX_FOCAL_RATIO` times the larger
image side (fields of view of about 0.6 to 180 degrees), ``|k1|`` at most :data:`MAX_K1`,
``|t|`` at most :data:`MAX_TRANSLATION_M` metres, numbers in ASCII. The writer prints floats with ``repr``
(shortest round-trip form), so a written file reads back bit-exactly.
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterator, Sequence

import numpy as np

from synthcap.cameras.model import Camera, rotation_problem
from synthcap.errors import CalibrationFormatError
from synthcap.text_input import parse_floats, read_text
from synthcap.text_output import write_text_atomic

LINES_PER_CAMERA = 7
MAX_CAMERAS = 256
MAX_DISTORTION_ORDER = 8
MAX_IMAGE_SIDE = 16384
MIN_FOCAL_RATIO, MAX_FOCAL_RATIO = 0.01, 100.0
MAX_K1 = 10.0
MAX_TRANSLATION_M = 1000.0


class _Lines:
    """Non-blank lines of a file as ``(line_number, tokens)``, with error helpers."""

    def __init__(self, text: str, path: Path):
        self.path = path
        self._items: Iterator[tuple[int, list[str]]] = (
            (n, line.split()) for n, line in enumerate(text.splitlines(), start=1) if line.strip()
        )
        self.last_line = 0

    def error(self, message: str, line: int | None = None) -> CalibrationFormatError:
        return CalibrationFormatError(message, self.path, line)

    def next(self, what: str, count: int, camera: int | None) -> tuple[int, list[float]]:
        """The next line, which must hold ``count`` finite numbers describing ``what``."""
        where = "" if camera is None else f"camera index {camera}: "
        item = next(self._items, None)
        if item is None:
            raise self.error(
                f"{where}file ends after line {self.last_line}; expected a line with {what}", self.last_line
            )
        line, tokens = item
        self.last_line = line
        if len(tokens) != count:
            raise self.error(f"{where}expected {count} numbers ({what}), got {len(tokens)}: {' '.join(tokens)!r}", line)
        values = parse_floats(tokens)
        if values is None:
            raise self.error(f"{where}non-numeric value in {what}: {' '.join(tokens)!r}", line)
        if not all(np.isfinite(values)):
            raise self.error(f"{where}non-finite value in {what}: {' '.join(tokens)!r}", line)
        return line, values

    def remaining(self) -> int | None:
        """Line number of the first non-blank line left, if any."""
        item = next(self._items, None)
        return None if item is None else item[0]


def _as_int(lines: _Lines, value: float, what: str, line: int, camera: int | None = None) -> int:
    if value != int(value):
        where = "" if camera is None else f"camera index {camera}: "
        raise lines.error(f"{where}{what} must be an integer, got {value}", line)
    return int(value)


def _read_camera(lines: _Lines, index: int, order: int) -> Camera:
    line, bounds = lines.next("min_row max_row min_col max_col", 4, index)
    min_row, max_row, min_col, max_col = (_as_int(lines, b, "image bound", line, index) for b in bounds)
    if min_row != 0 or min_col != 0:
        raise lines.error(f"camera index {index}: min_row and min_col must be 0 (crops are not supported), got {min_row}, {min_col}", line)
    width, height = max_col + 1, max_row + 1
    if not (1 <= width <= MAX_IMAGE_SIDE and 1 <= height <= MAX_IMAGE_SIDE):
        raise lines.error(f"camera index {index}: image of {width}x{height} pixels (max_row {max_row}, max_col "
                          f"{max_col}); expected 1 to {MAX_IMAGE_SIDE} pixels a side", line)
    line, (fx, fy, cx, cy) = lines.next("fx fy cx cy", 4, index)
    side = max(width, height)
    if not all(MIN_FOCAL_RATIO * side <= f <= MAX_FOCAL_RATIO * side for f in (fx, fy)):
        raise lines.error(f"camera index {index}: focal lengths fx={fx}, fy={fy} px; expected {MIN_FOCAL_RATIO:g} to "
                          f"{MAX_FOCAL_RATIO:g} times the image side ({MIN_FOCAL_RATIO * side:g} to "
                          f"{MAX_FOCAL_RATIO * side:g} px)", line)
    if not (-0.5 <= cx <= width - 0.5 and -0.5 <= cy <= height - 0.5):
        raise lines.error(
            f"camera index {index}: principal point ({cx}, {cy}) lies outside the {width}x{height} image "
            f"given by the bounds line (rows 0..{max_row}, columns 0..{max_col})",
            line,
        )
    line, coeffs = lines.next(f"{order} distortion coefficient(s)", order, index)
    if any(c != 0.0 for c in coeffs[1:]):
        raise lines.error(f"camera index {index}: only k1 is supported, higher coefficients must be 0: {coeffs}", line)
    if abs(coeffs[0]) > MAX_K1:
        raise lines.error(f"camera index {index}: k1 = {coeffs[0]}; expected |k1| <= {MAX_K1:g}", line)
    rows = [lines.next(f"rotation row {r + 1}", 3, index) for r in range(3)]
    R = np.array([values for _, values in rows])
    problem = rotation_problem(R)
    if problem:
        raise lines.error(f"camera index {index}: {problem}", rows[0][0])
    line, t = lines.next("translation t (metres)", 3, index)
    if np.linalg.norm(t) > MAX_TRANSLATION_M:
        raise lines.error(f"camera index {index}: translation {t} m; expected |t| <= {MAX_TRANSLATION_M:g} m", line)
    return Camera(f"cam{index + 1}", fx, fy, cx, cy, coeffs[0], R, np.array(t), width, height)


def read_calibration(path: str | Path) -> list[Camera]:
    """Cameras ``cam1 .. camN`` of a TotalCapture ``calibration.cal`` file.

    Args:
        path: the file.

    Returns:
        The cameras in file order: intrinsics in pixels at the image size of each camera's
        bounds line, ``x_cam = R x_world + t`` with ``t`` in metres, in the file's world frame
        (TotalCapture's is Y-up: see :meth:`Camera.in_world`).

    Raises:
        CalibrationFormatError: naming the file, line and camera index, for an unreadable or
            truncated file, non-numeric or non-finite values, an improper rotation (det != +1
            or not orthonormal), a principal point outside the image, higher distortion
            coefficients that are not 0, values beyond the physical limits of the module doc,
            or a header count that disagrees with the file.
    """
    path = Path(path)
    lines = _Lines(read_text(path, CalibrationFormatError, "calibration file"), path)
    line, (n_cameras, order) = lines.next("header: n_cameras distortion_order", 2, None)
    n_cameras = _as_int(lines, n_cameras, "n_cameras", line)
    order = _as_int(lines, order, "distortion_order", line)
    if not (1 <= n_cameras <= MAX_CAMERAS and 1 <= order <= MAX_DISTORTION_ORDER):
        raise lines.error(f"header needs n_cameras in [1, {MAX_CAMERAS}] and distortion_order in "
                          f"[1, {MAX_DISTORTION_ORDER}], got {n_cameras} {order}", line)
    cameras = [_read_camera(lines, i, order) for i in range(n_cameras)]
    extra = lines.remaining()
    if extra is not None:
        raise lines.error(
            f"header says {n_cameras} cameras ({LINES_PER_CAMERA} lines each) but the file goes on", extra
        )
    return cameras


def format_calibration(cameras: Sequence[Camera]) -> str:
    """The text of a ``calibration.cal`` file for ``cameras`` (distortion order 1, floats in
    shortest round-trip form).

    Args:
        cameras: one or more cameras (names are not stored).

    Returns:
        The file's text, ending in a newline.

    Raises:
        ValueError: ``cameras`` is empty.
    """
    if not cameras:
        raise ValueError("cannot write a calibration file without cameras")

    def nums(values) -> str:
        return " ".join(repr(float(v)) for v in values)

    out = [f"{len(cameras)} 1"]
    for cam in cameras:
        out.append(f"0 {cam.height - 1} 0 {cam.width - 1}")
        out.append(nums([cam.fx, cam.fy, cam.cx, cam.cy]))
        out.append(nums([cam.k1]))
        out.extend(nums(row) for row in cam.R)
        out.append(nums(cam.t))
    return "\n".join(out) + "\n"


def write_calibration(path: str | Path, cameras: Sequence[Camera]) -> None:
    """Write ``cameras`` to ``path`` in TotalCapture's format (:func:`format_calibration`).

    Args:
        path: the file to write (replaced if it exists).
        cameras: one or more cameras (names are not stored).

    Raises:
        ValueError: ``cameras`` is empty.
        OSError: the file cannot be written.
    """
    write_text_atomic(path, format_calibration(cameras))
