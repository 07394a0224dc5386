"""TotalCapture Vicon ground truth: ``gt_skel_gbl_pos.txt`` and ``gt_skel_gbl_ori.txt``.

File format (DESIGN.md): the first line holds the 21 TC21 joint names, each followed by a
TAB; then one line per frame holding, per joint, 3 (positions) or 4 (orientations)
numbers separated by single spaces, joints separated by TABs, the line ending in TAB then
LF. Positions are in inches in a Y-up world; orientations are quaternions ``x y z w``
giving each Vicon joint frame's rotation to that world. Numbers are written ``%g``
(6 significant digits).

Reading (tolerant of trailing TABs, CRLF and blank lines; strict on everything else):
positions become metres in the Z-up world (``v_zup = Y_UP_TO_Z_UP v``), orientations
``G = C R C^-1`` with ``C = Y_UP_TO_Z_UP`` (:func:`synthcap.rotations.change_frame`), so a
Vicon frame ``R`` that is aligned with the Y-up world stays aligned with the Z-up world.
TotalCapture's IMU bone calibration refers to ``R``: get it back with
``change_frame(G, conjugate(Q_Y_UP_TO_Z_UP))``.

The skeleton is built from the data: a child's offset, in its parent's (Vicon) frame, is
the per-frame vector ``G_parent^-1 (p_child - p_parent)``: its direction is the
normalised component-wise median over frames of the unit vectors, its length the median
of the lengths. Local rotations are ``G_parent^-1 G_child``; the root's is ``G_Hips``.
Forward kinematics then reproduces the file positions up to the frame-to-frame variation
of the Vicon bone vectors (see :func:`fk_residual`); on a real take to 0.0 mm.

The Vicon joint frames (measured on a real take; the convention both public readers of the
IMU calibration state, see :mod:`synthcap.imu.formats`): in the T-pose every frame is x the
performer's right, y back, z down (file: Y-up world; the spine runs along -z of its frames,
the legs along +z, the arms along +-x). In synthcap's Z-up world (after ``change_frame``)
a Vicon frame is the canonical frame (:mod:`synthcap.motion.rest_frames`: x left, y back,
z up in the T-pose) times :data:`Q_CANONICAL_TO_VICON`, so the rest frames of a Vicon
skeleton are that rotation and its identity pose lies on its back.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from synthcap import rotations
from synthcap.errors import MotionFormatError
from synthcap.motion.joint_sets import TC21, TC21_PARENTS, find_name_table
from synthcap.motion.skeleton import Motion, Skeleton

INCH_M = 0.0254
TOTALCAPTURE_FPS = 60.0
POS_FILE = "gt_skel_gbl_pos.txt"
ORI_FILE = "gt_skel_gbl_ori.txt"
# Real Vicon skeletons are rigid up to millimetres; a wrong orientation convention gives
# residuals of tens of centimetres.
MAX_MEDIAN_RESIDUAL_M = 0.03
# No capture volume is a kilometre across: a position beyond this is a corrupt file.
MAX_POSITION_M = 1000.0
# Vicon frame = canonical frame x this, in the Z-up world: diag(-1, 1, -1) (canonical -> Vicon
# local axes, Y up) followed by the change of frame C^-1 the reader's C G C^-1 implies.
Q_CANONICAL_TO_VICON = rotations.from_matrix(np.diag([-1.0, 1.0, -1.0]) @ rotations.Y_UP_TO_Z_UP.T)


def _read_table(path: Path, width: int) -> tuple[np.ndarray, list[int]]:
    """Values ``(T, 21, width)`` of one ground-truth file and the line number of each frame."""
    try:
        text = path.read_bytes().decode("utf-8", errors="replace")
    except OSError as exc:
        raise MotionFormatError(f"cannot read file: {exc.strerror}", path) from None
    lines = [(n, ln) for n, ln in enumerate(text.splitlines(), start=1) if ln.strip()]
    if not lines:
        raise MotionFormatError("empty file; expected a header of the 21 TotalCapture joint names", path)
    header_line, header = lines[0]
    names = tuple(_fields(header))
    if names != TC21:
        raise MotionFormatError(
            f"header must be the 21 joint names {' '.join(TC21)} (TAB separated), got {' '.join(names)!r}",
            path, header_line,
        )
    if len(lines) == 1:
        raise MotionFormatError("no frames after the header", path, header_line)
    frames = lines[1:]
    return _parse_frames(frames, width, path), [n for n, _ in frames]


def _frame_pattern(width: int) -> re.Pattern:
    joint = r" *\S+(?: +\S+){%d} *" % (width - 1)
    return re.compile(rf"{joint}(?:\t{joint}){{{len(TC21) - 1}}}[\t ]*")


def _parse_frames(frames: list[tuple[int, str]], width: int, path: Path) -> np.ndarray:
    """Values ``(T, 21, width)``; a fast path when all is well, else line-by-line checks."""
    pattern = _frame_pattern(width)
    if all(pattern.fullmatch(line) for _, line in frames):
        try:
            values = np.array(" ".join(line for _, line in frames).split(), dtype=np.float64)
        except ValueError:
            values = None
        if values is not None and np.all(np.isfinite(values)):
            return values.reshape(len(frames), len(TC21), width)
    return np.stack([_parse_frame(line, width, path, number) for number, line in frames])


def _fields(line: str) -> list[str]:
    """TAB-separated fields, trailing empty ones (trailing TAB, CR, spaces) dropped."""
    fields = [f.strip() for f in line.split("\t")]
    while fields and not fields[-1]:
        fields.pop()
    return fields


def _parse_frame(line: str, width: int, path: Path, number: int) -> np.ndarray:
    fields = _fields(line)
    if len(fields) != len(TC21):
        raise MotionFormatError(
            f"expected {len(TC21)} TAB-separated joints of {width} values, got {len(fields)} fields", path, number
        )
    out = np.empty((len(TC21), width))
    for j, field in enumerate(fields):
        parts = field.split()
        if len(parts) != width:
            raise MotionFormatError(
                f"joint {TC21[j]} has {len(parts)} values {field!r}, expected {width}", path, number
            )
        try:
            out[j] = [float(p) for p in parts]
        except ValueError:
            raise MotionFormatError(f"joint {TC21[j]}: values {field!r} are not numbers", path, number) from None
        if not np.all(np.isfinite(out[j])):
            raise MotionFormatError(f"joint {TC21[j]}: non-finite value in {field!r}", path, number)
    return out


def read_totalcapture_gt(pos_path: str | Path, ori_path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions ``(T, 21, 3)`` (metres, Z up) and orientations ``(T, 21, 4)`` (wxyz)
    read from ``pos_path`` (``gt_skel_gbl_pos.txt``, inches, Y up) and ``ori_path``
    (``gt_skel_gbl_ori.txt``, x y z w).

    Raises:
        MotionFormatError: naming the file and line of a malformed header or frame, a
            non-unit quaternion, a position beyond :data:`MAX_POSITION_M`, or frame counts
            that differ between the two files.
    """
    pos_path, ori_path = Path(pos_path), Path(ori_path)
    pos_in, pos_lines = _read_table(pos_path, 3)
    far = np.abs(pos_in) * INCH_M > MAX_POSITION_M
    if far.any():
        t, j, _ = np.argwhere(far)[0]
        raise MotionFormatError(f"joint {TC21[j]}: position {pos_in[t, j].tolist()} inches is beyond "
                                f"{MAX_POSITION_M:g} m (a corrupt file?)", pos_path, pos_lines[t])
    ori_xyzw, ori_lines = _read_table(ori_path, 4)
    if pos_in.shape[0] != ori_xyzw.shape[0]:
        raise MotionFormatError(
            f"{pos_in.shape[0]} frames here but {ori_xyzw.shape[0]} in {ori_path}; the two files must match",
            pos_path,
        )
    norms = np.linalg.norm(ori_xyzw, axis=-1)
    bad = np.abs(norms - 1.0) > 1e-3
    if bad.any():
        t, j = np.argwhere(bad)[0]
        raise MotionFormatError(
            f"joint {TC21[j]}: quaternion norm {norms[t, j]:.6g}, expected 1", ori_path, ori_lines[t]
        )
    positions = pos_in @ rotations.Y_UP_TO_Z_UP.T * INCH_M
    q = rotations.normalize(rotations.xyzw_to_wxyz(ori_xyzw))
    return positions, rotations.change_frame(q, rotations.Q_Y_UP_TO_Z_UP)


def skeleton_from_globals(positions: np.ndarray, orientations: np.ndarray) -> Skeleton:
    """The TC21 skeleton fitting world ``positions`` ``(T, 21, 3)`` (metres) and ``orientations``
    ``(T, 21, 4)`` (wxyz): per bone the median offset in the parent's frame."""
    parents = np.asarray(TC21_PARENTS)
    child = np.arange(1, len(TC21))
    delta = positions[:, child] - positions[:, parents[child]]
    local = rotations.rotate(rotations.conjugate(orientations[:, parents[child]]), delta)
    length = np.linalg.norm(local, axis=-1)
    unit = np.divide(local, length[..., None], out=np.zeros_like(local), where=length[..., None] > 0)
    direction = np.median(unit, axis=0)
    norm = np.linalg.norm(direction, axis=-1, keepdims=True)
    direction = np.divide(direction, norm, out=np.zeros_like(direction), where=norm > 0)
    offsets = np.zeros((len(TC21), 3))
    offsets[1:] = direction * np.median(length, axis=0)[:, None]
    offsets[0] = [0.0, 0.0, float(np.median(positions[:, 0, 2]))]
    return Skeleton(TC21, parents, offsets)


def motion_from_globals(positions: np.ndarray, orientations: np.ndarray, fps: float = TOTALCAPTURE_FPS,
                        name: str = "") -> Motion:
    """The TC21 motion of world joint ``positions`` ``(T, 21, 3)`` (metres) and joint frames
    ``orientations`` ``(T, 21, 4)`` (wxyz) on the skeleton they define
    (:func:`skeleton_from_globals`), at ``fps`` Hz, called ``name``."""
    skeleton = skeleton_from_globals(positions, orientations)
    parents = skeleton.parents[1:]
    local = np.empty_like(orientations)
    local[:, 0] = orientations[:, 0]
    local[:, 1:] = rotations.multiply(rotations.conjugate(orientations[:, parents]), orientations[:, 1:])
    return Motion(skeleton, positions[:, 0], rotations.canonical(rotations.normalize(local)), fps, name)


def load_totalcapture_gt(
    pos_path: str | Path, ori_path: str | Path, fps: float = TOTALCAPTURE_FPS, check_rigid: bool = True
) -> Motion:
    """Import a TotalCapture take's Vicon ground truth as a :class:`Motion` on the TC21 skeleton.

    Args:
        pos_path: ``gt_skel_gbl_pos.txt`` (inches, Y up).
        ori_path: ``gt_skel_gbl_ori.txt`` (quaternions x y z w).
        fps: frame rate of the files (TotalCapture's Vicon runs at 60 Hz).
        check_rigid: refuse files whose positions do not follow the orientations rigidly
            (median FK residual above :data:`MAX_MEDIAN_RESIDUAL_M`), which is what a
            different quaternion convention or files of two different takes give.
    """
    positions, orientations = read_totalcapture_gt(pos_path, ori_path)
    motion = motion_from_globals(positions, orientations, fps, str(Path(pos_path).parent))
    if check_rigid:
        residual = float(np.median(fk_residual(motion, positions)))
        if residual > MAX_MEDIAN_RESIDUAL_M:
            raise MotionFormatError(
                f"joint positions do not move rigidly with the orientations of {ori_path} (median forward-"
                f"kinematics residual {residual * 1000:.0f} mm, expected under {MAX_MEDIAN_RESIDUAL_M * 1000:.0f} mm): "
                "the orientations may use another convention (e.g. world-to-joint) or come from another take; "
                "pass check_rigid=False to load anyway",
                pos_path,
            )
    return motion


def fk_residual(motion: Motion, positions: np.ndarray) -> np.ndarray:
    """``(T, 21)`` distance (metres) between the FK of ``motion`` and ``positions`` ``(T, 21, 3)``."""
    return np.linalg.norm(motion.joint_positions() - positions, axis=-1)


def _tc21_globals(source) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(source, Motion):
        names = source.skeleton.names
        if all(n in names for n in TC21):
            idx = np.array([names.index(n) for n in TC21])
        else:
            idx = find_name_table(names).indices(names, TC21)
        pos, ori = source.global_transforms()
        return pos[:, idx], ori[:, idx]
    positions, orientations = (np.asarray(a, dtype=np.float64) for a in source)
    t = positions.shape[0]
    if positions.shape != (t, len(TC21), 3) or orientations.shape != (t, len(TC21), 4):
        raise ValueError(
            f"expected positions (T, 21, 3) and orientations (T, 21, 4), got {positions.shape} and {orientations.shape}"
        )
    return positions, orientations


def _format(values: np.ndarray) -> str:
    """``%g`` text: one line per frame, joints TAB separated, each line ending TAB LF."""
    per_joint = " ".join(["%g"] * values.shape[2])
    line = "\t".join([per_joint] * values.shape[1]) + "\t\n"
    flat = values.reshape(values.shape[0], -1)
    flat = np.where(np.abs(flat) < 1e-12, 0.0, flat)  # no "-0" or "1e-17" from round-off
    return "".join(line % tuple(row) for row in flat.tolist())


def write_totalcapture_gt(source, pos_path: str | Path, ori_path: str | Path) -> None:
    """Write Vicon-style ground truth in TotalCapture's exact text format.

    Args:
        source: a :class:`Motion` whose skeleton has the TC21 joints (by name, or through
            its registered name table), or a pair ``(positions (T, 21, 3) metres Z up,
            orientations (T, 21, 4) wxyz)`` of world joint positions and frames.
        pos_path: where to write ``gt_skel_gbl_pos.txt`` (inches, Y up).
        ori_path: where to write ``gt_skel_gbl_ori.txt`` (quaternions x y z w).
    """
    positions, orientations = _tc21_globals(source)
    pos_in = positions @ rotations.Y_UP_TO_Z_UP / INCH_M  # row-vector form of Y_UP_TO_Z_UP.T
    vicon = rotations.change_frame(orientations, rotations.conjugate(rotations.Q_Y_UP_TO_Z_UP))
    header = "\t".join(TC21) + "\t\n"
    Path(pos_path).write_bytes((header + _format(pos_in)).encode("ascii"))
    Path(ori_path).write_bytes((header + _format(rotations.wxyz_to_xyzw(vicon))).encode("ascii"))
