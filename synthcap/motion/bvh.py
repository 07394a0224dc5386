"""BVH (Biovision hierarchy) import into a :class:`Motion` (metres, Z up, wxyz).

What is read:

- ``HIERARCHY``: one ``ROOT`` with nested ``JOINT`` and ``End Site`` blocks in braces, ``OFFSET x y z``
  and ``CHANNELS n ...`` with any of the six channels ``{X,Y,Z}{position,rotation}`` in any
  order, on any joint. Tabs or spaces, LF, CRLF or CR line ends, joint names may hold ``:``
  (Mixamo) or spaces.
- ``MOTION``: ``Frames: N``, ``Frame Time: dt``, then exactly N lines of numbers (parsed
  with numpy in one go).
- Limits (a file beyond them is refused as malformed, naming the line): at most
  :data:`MAX_JOINTS` joints, :data:`MAX_FRAMES` frames, ``Frame Time`` from
  :data:`MIN_FRAME_TIME` to :data:`MAX_FRAME_TIME` s (10 kHz to 1 Hz), frames x channels at
  most :data:`MAX_VALUES`, offsets and channel
  values finite and at most :data:`MAX_ABS_VALUE` in magnitude (file units or degrees:
  10 km in cm; a joint angle of a million degrees is corruption, not motion). Numbers are
  ASCII (:mod:`synthcap.text_input`).

Conventions applied (each stated here because BVH files do not state them):

- A joint's rotation channels are intrinsic Euler angles in degrees, in the order written:
  ``Zrotation Xrotation Yrotation`` means ``R = Rz Rx Ry``; then
  ``p_child = p_joint + R_global(joint) @ t_child``. Joints with fewer than three rotation
  channels rotate about those axes only.
- Position channels REPLACE the joint's OFFSET (they are the joint's translation in its
  parent frame), for the root and for other joints. Checked on the data: the position
  channels of every non-root joint of the 174 Bandai-Namco clips equal that joint's OFFSET to
  1e-5 cm, and the root channels of pymo_walk_120hz.bvh hold the hip height that its root
  OFFSET also holds (adding would put the hips twice as high). ``position_channels="add"``
  selects the other reading (translation = OFFSET + channels); ``"auto"`` (default) picks
  "add" only when every non-root joint's channels stay near zero while its OFFSET does not.
- The root: its translation per frame (position channels, or its OFFSET when it has none)
  becomes ``Motion.root_positions``, so the file's root OFFSET is folded into the root
  positions; the skeleton's root offset (its rest position) is ``(0, 0, median root
  height)``, standing over the origin.
- A skeleton has fixed bone offsets, so a non-root joint's channel translation is folded
  into its offset as the per-clip median when it varies by at most
  ``translation_tolerance`` metres over the clip; otherwise :class:`MotionFormatError`.
- A root with a single child joint that has position channels (Bandai-Namco's
  ``joint_Root`` above ``Hips``) is a placeholder: it is merged into that child, exactly
  (child world transform = root transform x child transform per frame), and the child
  becomes the skeleton root. :attr:`BvhImport.merged_root` names the merged joint.
- End Sites become leaf joints named ``<parent>_End`` (``is_end_site`` true, identity
  rotation).
- Up axis (``up=None``): the direction from the feet to the head (found by the rig's name
  table, else by joint names), median over up to 64 frames, is +Y or +Z of the file.
  Y-up files are turned into the Z-up world with ``rotations.Y_UP_TO_Z_UP``: offsets and
  root positions ``v' = C v``, rotations ``q' = C q C^-1`` (forward kinematics unchanged).
- Units (``units=None``): the body height in file units is compared with a typical 1.7 m
  person and the unit of :data:`UNITS` whose height is closest to it in log scale wins.
  The height is :func:`stature_from_legs` (thigh + shank bone lengths over their share of
  body height) when a name table finds the legs, else the median over up to 64 frames of
  the vertical extent of all joints. Neighbouring units differ by a factor of >= 2.2, so any
  body of about 1.15 to 2.5 m is read right; pass ``units`` for children or props.
- ``Frame Time`` within 0.1 % of ``1 / integer`` gives that integer rate (``.0083333`` is
  120 Hz).
- CMU cgspeed BVH files start with a synthetic T-pose frame that was never captured
  (``SOURCES.md``; it made the first IMU frames of a take read 263 m/s^2). With
  ``skip_frames=None`` (default) the importer drops it when it finds it
  (:func:`synthetic_tpose_frames`: the cgspeed rig and a first frame whose every rotation
  channel is a whole number of degrees), and only then; ``skip_frames=0`` keeps every frame,
  ``skip_frames=n`` drops exactly ``n``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from synthcap import rotations
from synthcap.errors import ConfigError, MotionFormatError
from synthcap.text_input import parse_count, parse_float, parse_floats
from synthcap.motion.joint_sets import CMU_BVH, NAME_TABLES, NameTable, NameTableError, find_name_table
from synthcap.motion.skeleton import Motion, Skeleton, forward_kinematics

UNITS: dict[str, float] = {
    "m": 1.0,
    "cm": 0.01,
    "mm": 0.001,
    "inch": 0.0254,
    "cmu": 0.0254 / 0.45,  # CMU ASF / cgspeed BVH length unit: 1/0.45 inch, about 5.64 cm
}
UNIT_ALIASES: dict[str, str] = {
    "metre": "m", "metres": "m", "meter": "m", "meters": "m",
    "centimetre": "cm", "centimetres": "cm", "centimeter": "cm", "centimeters": "cm",
    "millimetre": "mm", "millimetres": "mm", "millimeter": "mm", "millimeters": "mm",
    "in": "inch", "inches": "inch",
}  # fmt: skip
TYPICAL_HEIGHT_M = 1.7
THIGH_RATIO = 0.245  # segment length / body height (Winter)
SHANK_RATIO = 0.246
CMU_TPOSE_FRAMES = 1
DETECTION_FRAMES = 64
MAX_JOINTS = 1000
MAX_FRAMES = 1_000_000
MAX_VALUES = 200_000_000  # frames x channels: 1.6 GB of float64
MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-4, 1.0
MAX_ABS_VALUE = 1e6

_CHANNEL = re.compile(r"^([xyz])(position|rotation)$", re.IGNORECASE)
_FRAMES = re.compile(r"^\s*Frames\s*:\s*(\S+)\s*$", re.IGNORECASE)
_FRAME_TIME = re.compile(r"^\s*Frame\s+Time\s*:\s*(\S+)\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class BvhJoint:
    """One ``ROOT`` / ``JOINT`` / ``End Site`` as written in the file.

    Attributes:
        name: joint name (``<parent>_End`` for an End Site).
        parent: index of the parent joint, ``-1`` for the root.
        offset: ``(3,)`` OFFSET in file units, in the parent's frame.
        channels: channel names normalised to ``Xposition`` .. ``Zrotation``, in file order.
        is_end_site: true for an End Site.
        line: 1-based line of the joint's declaration.
    """

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    is_end_site: bool
    line: int

    @property
    def rotation_order(self) -> str:
        """Axis letters of the rotation channels in file order, e.g. ``"ZXY"``."""
        return "".join(c[0] for c in self.channels if c.endswith("rotation"))


@dataclass(frozen=True)
class BvhFile:
    """The raw content of a BVH file, in file units and file axes.

    Attributes:
        source: file name used in messages.
        joints: joints in file order (parents first).
        frame_time: seconds per frame.
        values: ``(T, C)`` channel values, one row per frame, in file order.
        data_line: 1-based line number of the first frame.
    """

    source: str
    joints: tuple[BvhJoint, ...]
    frame_time: float
    values: np.ndarray
    data_line: int

    def channel_starts(self) -> np.ndarray:
        """Column of each joint's first channel in :attr:`values`."""
        counts = [len(j.channels) for j in self.joints]
        return np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)


@dataclass(frozen=True)
class BvhOptions:
    """How to interpret a BVH file.

    Attributes:
        units: a key of :data:`UNITS` (or an alias), metres per file unit as a number, or
            ``None`` to detect from the body height.
        up: ``"y"``, ``"z"`` or ``None`` to detect from the feet-to-head direction.
        name_table: a NameTable, a registered rig name, or ``None`` to pick the registered
            table that fits the joint names (used to find head and feet for detection).
        skip_frames: frames dropped from the start; ``None``: the synthetic T-pose frame of
            a CMU cgspeed file (:func:`synthetic_tpose_frames`), else none.
        translation_tolerance: metres a non-root joint's channel translation may vary over
            the clip and still be folded into a fixed offset.
        position_channels: ``"replace"``, ``"add"`` or ``"auto"`` (module docstring).
    """

    units: str | float | None = None
    up: str | None = None
    name_table: NameTable | str | None = None
    skip_frames: int | None = None
    translation_tolerance: float = 1e-3
    position_channels: str = "auto"


@dataclass(frozen=True)
class BvhImport:
    """An imported BVH file and what the importer decided about it.

    Attributes:
        motion: the motion in metres, Z up, at the file's frame rate.
        units: unit name (key of :data:`UNITS`) or ``"custom"`` for a numeric ``units``.
        scale: metres per file unit.
        up: the file's up axis, ``"y"`` or ``"z"``.
        height_m: body height estimate in metres (see the module docstring, Units).
        merged_root: name of a placeholder root merged into its child, else ``None``.
        position_channels: ``"replace"``, ``"add"`` or ``"none"`` (no non-root position channels).
        rig: the name table used to find head and feet, or ``None`` (joint-name heuristics).
        skipped_frames: leading file frames dropped (``BvhOptions.skip_frames`` resolved).
    """

    motion: Motion
    units: str
    scale: float
    up: str
    height_m: float
    merged_root: str | None
    position_channels: str
    rig: str | None
    skipped_frames: int = 0


# ----------------------------------------------------------------------------- public API


def load_bvh(
    path: str | Path,
    units: str | float | None = None,
    up: str | None = None,
    name_table: NameTable | str | None = None,
    *,
    skip_frames: int | None = None,
    translation_tolerance: float = 1e-3,
    position_channels: str = "auto",
) -> Motion:
    """Import the BVH file ``path`` as a Motion (metres, Z up, the file's frame rate).

    See the module docstring for the conventions.

    Args:
        path: the ``.bvh`` file.
        units, up, name_table, skip_frames, translation_tolerance, position_channels: see
            :class:`BvhOptions` (``None``: detected; ``skip_frames=None`` drops CMU cgspeed's
            synthetic T-pose frame, :func:`synthetic_tpose_frames`).

    Returns:
        The Motion: ``root_positions (T, 3)`` m, ``rotations (T, J, 4)`` wxyz local, Z up.

    Raises:
        MotionFormatError: the file is malformed (message: file, line, what was expected).
        ConfigError: an option has an invalid value.
    """
    options = BvhOptions(units, up, name_table, skip_frames, translation_tolerance, position_channels)
    return import_bvh(path, options).motion


def parse_bvh_text(
    text: str,
    source: str = "<bvh text>",
    units: str | float | None = None,
    up: str | None = None,
    name_table: NameTable | str | None = None,
    **kwargs,
) -> Motion:
    """Like :func:`load_bvh` for BVH content in a string.

    Args:
        text: the BVH content.
        source: names it in messages (a path, or ``"<bvh text>"``).
        units, up, name_table, kwargs: :class:`BvhOptions` fields.

    Returns:
        The Motion (metres, Z up, the content's frame rate).

    Raises:
        MotionFormatError: malformed content (``source``, line, what was expected).
        ConfigError: an option has an invalid value.
    """
    options = BvhOptions(units, up, name_table, **kwargs)
    return convert_bvh(parse_bvh(text, source), options).motion


def import_bvh(path: str | Path, options: BvhOptions = BvhOptions()) -> BvhImport:
    """Import ``path`` and report what was detected.

    Args:
        path: the ``.bvh`` file.
        options: how to interpret it (:class:`BvhOptions`).

    Returns:
        A :class:`BvhImport`: the Motion plus the units, up axis, height, merged root,
        position-channel mode, rig and the leading frames dropped.

    Raises:
        MotionFormatError: the file is unreadable or malformed.
        ConfigError: an option has an invalid value.
    """
    return convert_bvh(read_bvh(path), options)


def read_bvh(path: str | Path) -> BvhFile:
    """Parse the file ``path`` into a :class:`BvhFile` (file units, file axes)."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise MotionFormatError(f"cannot read file: {exc.strerror or exc}", path) from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return parse_bvh(text, str(path))


def parse_bvh(text: str, source: str = "<bvh text>") -> BvhFile:
    """Parse BVH content into a :class:`BvhFile` (file units, file axes, degrees).

    Args:
        text: the BVH content.
        source: names it in messages.

    Raises:
        MotionFormatError: naming ``source``, the line and what was expected.
    """
    lines = text.splitlines()
    joints, motion_idx = _parse_hierarchy(lines, source)
    n_channels = sum(len(j.channels) for j in joints)
    frame_time, values, data_line = _parse_motion(lines, motion_idx, joints, n_channels, source)
    return BvhFile(source, tuple(joints), frame_time, values, data_line)


def convert_bvh(bvh: BvhFile, options: BvhOptions = BvhOptions()) -> BvhImport:
    """Turn raw BVH content into a Motion in synthcap conventions (module docstring).

    Args:
        bvh: the parsed file.
        options: how to interpret it (:class:`BvhOptions`).

    Returns:
        A :class:`BvhImport` (Motion in metres, Z up, wxyz, and what was detected).

    Raises:
        MotionFormatError: units or up axis cannot be detected, or a non-root joint's
            translation moves by more than ``options.translation_tolerance``.
        ConfigError: an option has an invalid value.
    """
    _check_options(options, bvh)
    mode = _position_mode(bvh, options.position_channels)
    names, parents, ends = _tree(bvh)
    trans, quats = _local_transforms(bvh, mode)
    merged = None
    if _is_placeholder_root(bvh, parents):
        merged = names[0]
        names, parents, ends, trans, quats = _merge_root(names, parents, ends, trans, quats)
    skip = synthetic_tpose_frames(bvh) if options.skip_frames is None else options.skip_frames
    trans, quats = trans[skip:], quats[skip:]
    file_skeleton = Skeleton(names, parents, np.median(trans, axis=0), ends)  # file units and axes
    table = _detection_table(names, options.name_table, bvh.source)
    up, unit, scale, height = _detect(file_skeleton, trans[:, 0], quats, table, options, bvh.source)
    _check_static_translations(bvh, file_skeleton, trans, scale, options.translation_tolerance)
    change = rotations.Y_UP_TO_Z_UP if up == "y" else np.eye(3)
    root = trans[:, 0] * scale @ change.T
    offsets = file_skeleton.offsets * scale @ change.T
    offsets[0] = [0.0, 0.0, np.median(root[:, 2])]  # rest: standing over the origin
    if up == "y":
        quats = rotations.change_frame(quats, rotations.Q_Y_UP_TO_Z_UP)
    skeleton = Skeleton(names, parents, offsets, ends)
    motion = Motion(skeleton, root, quats, _frame_rate(bvh.frame_time), Path(bvh.source).stem)
    mode_name = mode if any(_has_position(j) for j in bvh.joints[1:]) else "none"
    rig = table.rig if table is not None else None
    return BvhImport(motion, unit, scale, up, height * scale, merged, mode_name, rig, skip)


def synthetic_tpose_frames(bvh: BvhFile) -> int:
    """:data:`CMU_TPOSE_FRAMES` if ``bvh`` starts with CMU cgspeed's synthetic T-pose frame, else 0.

    Hahne's cgspeed conversion prepends one frame that was never captured (``SOURCES.md``):
    a T-pose whose rotation channels are whole degrees (``-21 0 0 ... 21 ... -16 0 0 21 0 0
    11``). It is recognised as: the joint names fit the ``cmu_bvh`` name table, the file has
    at least two frames, and every rotation channel of frame 0 is a whole number of degrees
    while frame 1 has a fractional one (captured data, written with four decimals, never
    has all of its ~90 angles whole; no other rig in ``../shared/mocap`` starts like this).

    Args:
        bvh: the parsed file (file units, file axes).

    Returns:
        The number of leading frames to drop: 1 or 0.
    """
    names = tuple(j.name for j in bvh.joints if not j.is_end_site)
    if len(bvh.values) < 2 or not CMU_BVH.matches(names):
        return 0
    columns = np.concatenate([start + np.flatnonzero([c.endswith("rotation") for c in j.channels])
                              for j, start in zip(bvh.joints, bvh.channel_starts())])
    first, second = bvh.values[0, columns], bvh.values[1, columns]
    whole = bool(np.all(first == np.round(first)))
    return CMU_TPOSE_FRAMES if whole and not np.all(second == np.round(second)) else 0


def _detect(
    skeleton: Skeleton, root: np.ndarray, quats: np.ndarray, table: NameTable | None, options: BvhOptions, source: str
) -> tuple[str, str, float, float]:
    """Up axis, unit name, metres per unit and body height (file units) of a file-frame motion."""
    stature = _stature(skeleton, table)
    up = options.up.lower() if options.up else None
    if up is None or stature is None:
        head, feet = _head_and_feet(skeleton.names, table)
        # only the head and feet chains are posed unless the height needs every joint
        joints = None if stature is None or head is None else [head, *feet]
        sample = _sample_positions(skeleton, root, quats, joints)
        up = up or detect_up(sample, skeleton.names, table, source)
        stature = stature if stature is not None else pose_height(sample, 1 if up == "y" else 2)
    unit, scale = _resolve_units(options.units, stature, source)
    return up, unit, scale, stature


def pose_height(positions: np.ndarray, axis: int = 2) -> float:
    """Body height of posed joints ``(T, J, 3)``: median over frames of the extent along ``axis``.

    Same unit as ``positions``. A standing frame gives head (top) to toes; the median over a
    clip is robust to crouches and jumps.
    """
    z = np.asarray(positions)[..., axis]
    return float(np.median(z.max(axis=-1) - z.min(axis=-1)))


def stature_from_legs(skeleton: Skeleton, table: NameTable) -> float:
    """Body height from the mean thigh + shank length, in the skeleton's length unit.

    Uses the anthropometric ratios of Winter (Biomechanics and Motor Control of Human
    Movement): thigh 0.245 H and shank 0.246 H. Independent of the pose and of how far a
    rig's head and foot joints reach (Bandai's skeleton, for one, ends at the skull base).

    Args:
        skeleton: the rig's skeleton (offsets in any length unit).
        table: its name table (finds ``*UpLeg`` and ``*Foot``).

    Returns:
        The stature in the skeleton's length unit.

    Raises:
        NameTableError: the table lacks a leg joint.
    """
    legs = []
    for side in ("Left", "Right"):
        hip, ankle = (skeleton.index(table.source(side + part)) for part in ("UpLeg", "Foot"))
        legs.append(_chain_length(skeleton, ankle, hip))
    return float(np.mean(legs)) / (THIGH_RATIO + SHANK_RATIO)


def _chain_length(skeleton: Skeleton, joint: int, ancestor: int) -> float:
    length = 0.0
    while joint != ancestor:
        if joint < 0:
            raise ValueError(f"{skeleton.names[ancestor]!r} is not an ancestor of the given joint")
        length += float(np.linalg.norm(skeleton.offsets[joint]))
        joint = int(skeleton.parents[joint])
    return length


def _stature(skeleton: Skeleton, table: NameTable | None) -> float | None:
    if table is None or not all(f"{s}{p}" in table.targets for s in ("Left", "Right") for p in ("UpLeg", "Foot")):
        return None
    height = stature_from_legs(skeleton, table)
    return height if height > 0 else None


def detect_units(height: float) -> str:
    """The key of :data:`UNITS` that makes a body ``height`` (file units) closest to 1.7 m."""
    names = list(UNITS)
    if not (np.isfinite(height) and height > 0):
        raise ValueError(f"body height must be positive, got {height}")
    err = [abs(np.log(height * UNITS[n] / TYPICAL_HEIGHT_M)) for n in names]
    return names[int(np.argmin(err))]


def detect_up(positions: np.ndarray, names: tuple[str, ...], table: NameTable | None, source: str) -> str:
    """``"y"`` or ``"z"``: the file axis along which the head lies above the feet.

    Args:
        positions: ``(T, J, 3)`` posed joints in file axes (any length unit).
        names: the joint names (``J``).
        table: the rig's name table (finds head and feet), or ``None`` for name heuristics.
        source: names the file in messages.

    Raises:
        MotionFormatError: head or feet cannot be found, or the feet-to-head direction is
            along X or downwards.
    """
    head, feet = _head_and_feet(names, table)
    if head is None or not feet:
        raise MotionFormatError(
            "cannot detect the up axis: no head and foot joints found by name "
            f"(joints: {', '.join(names[:10])}, ...); pass up='y' or up='z'",
            source,
        )
    rise = np.median(positions[:, head] - positions[:, feet].mean(axis=1), axis=0)
    axis = int(np.argmax(np.abs(rise)))
    if axis == 0 or rise[axis] <= 0:
        raise MotionFormatError(
            f"cannot detect the up axis: the feet-to-head direction is {np.round(rise, 3).tolist()} "
            "(file x, y, z), not along +Y or +Z; pass up='y' or up='z'",
            source,
        )
    return "y" if axis == 1 else "z"


# ----------------------------------------------------------------------------- hierarchy


class _HierarchyParser:
    """Line-by-line reader of the HIERARCHY section."""

    def __init__(self, source: str):
        self.source = source
        self.joints: list[dict] = []
        self.names: set[str] = set()
        self.stack: list[int] = []
        self.pending: int | None = None  # joint declared, its "{" not yet seen

    def error(self, message: str, line: int) -> MotionFormatError:
        return MotionFormatError(message, self.source, line)

    def feed(self, tokens: list[str], line: int) -> None:
        key = tokens[0]
        if self.pending is not None and key != "{":
            raise self.error(f"expected '{{' to open joint {self.joints[self.pending]['name']!r}, got {key!r}", line)
        if key in ("ROOT", "JOINT"):
            self.declare(tokens, line, end_site=False)
        elif key == "End":
            if len(tokens) < 2 or tokens[1] != "Site":
                raise self.error(f"expected 'End Site', got {' '.join(tokens)!r}", line)
            self.declare(tokens[1:], line, end_site=True)
        elif key == "{":
            self.open(tokens, line)
        elif key == "}":
            self.close(tokens, line)
        elif key == "OFFSET":
            self.offset(tokens, line)
        elif key == "CHANNELS":
            self.channels(tokens, line)
        else:
            raise self.error(
                f"unexpected {key!r} in HIERARCHY; expected ROOT, JOINT, End Site, OFFSET, CHANNELS, '{{' or '}}'",
                line,
            )

    def declare(self, tokens: list[str], line: int, end_site: bool) -> None:
        rest = tokens[1:]
        opens = bool(rest) and rest[-1] == "{"
        if opens:
            rest = rest[:-1]
        if tokens[0] == "ROOT" and (self.joints or self.stack):
            raise self.error("a second ROOT: only one skeleton per BVH file is supported", line)
        if tokens[0] != "ROOT" and not self.stack:
            what = "End Site" if end_site else "JOINT"
            raise self.error(f"{what} outside any joint: expected ROOT first or a '{{' block", line)
        parent = self.stack[-1] if self.stack else -1
        if end_site:
            name = self.unique(self.joints[parent]["name"] + "_End")
        else:
            name = " ".join(rest)
            if not name:
                raise self.error(f"expected a joint name after {tokens[0]}", line)
            if name in self.names:
                raise self.error(f"joint name {name!r} appears twice; names must be unique", line)
        if len(self.joints) == MAX_JOINTS:
            raise self.error(f"more than {MAX_JOINTS} joints (ROOT, JOINT and End Site); not a body skeleton", line)
        self.joints.append(dict(name=name, parent=parent, offset=None, channels=(), end=end_site, line=line))
        self.names.add(name)
        self.pending = len(self.joints) - 1
        if opens:
            self.open(["{"], line)

    def unique(self, name: str) -> str:
        k, candidate = 1, name
        while candidate in self.names:
            k += 1
            candidate = f"{name}{k}"
        return candidate

    def open(self, tokens: list[str], line: int) -> None:
        if self.pending is None:
            raise self.error("unbalanced braces: '{' without a ROOT, JOINT or End Site before it", line)
        if len(tokens) > 1:
            raise self.error(f"unexpected {' '.join(tokens[1:])!r} after '{{'", line)
        self.stack.append(self.pending)
        self.pending = None

    def close(self, tokens: list[str], line: int) -> None:
        for tok in tokens:
            if tok != "}":
                raise self.error(f"unexpected {tok!r} after '}}'", line)
            if not self.stack:
                raise self.error("unbalanced braces: '}' closes no open joint", line)
            joint = self.joints[self.stack.pop()]
            if joint["offset"] is None:
                raise self.error(f"joint {joint['name']!r} (line {joint['line']}) has no OFFSET", line)

    def current(self, what: str, line: int) -> dict:
        if not self.stack:
            raise self.error(f"{what} outside any joint block", line)
        return self.joints[self.stack[-1]]

    def offset(self, tokens: list[str], line: int) -> None:
        joint = self.current("OFFSET", line)
        if len(tokens) != 4:
            raise self.error(f"expected 'OFFSET x y z' (3 numbers), got {len(tokens) - 1} values", line)
        values = parse_floats(tokens[1:])
        if values is None:
            raise self.error(f"OFFSET values must be numbers, got {' '.join(tokens[1:])!r}", line)
        xyz = np.array(values)
        if not (np.all(np.isfinite(xyz)) and np.abs(xyz).max() <= MAX_ABS_VALUE):
            raise self.error(
                f"OFFSET values must be finite and within +-{MAX_ABS_VALUE:g}, got {' '.join(tokens[1:])!r}", line
            )
        joint["offset"] = xyz

    def channels(self, tokens: list[str], line: int) -> None:
        joint = self.current("CHANNELS", line)
        if joint["end"]:
            raise self.error("an End Site has no CHANNELS", line)
        count = parse_count(tokens[1]) if len(tokens) >= 2 else None
        if count is None or count > 6:
            raise self.error("expected 'CHANNELS n name1 .. namen' with a whole number n from 0 to 6", line)
        names = tokens[2:]
        if len(names) != count:
            raise self.error(f"CHANNELS says {count} channels but names {len(names)} on the line", line)
        normal = []
        for name in names:
            m = _CHANNEL.match(name)
            if not m:
                raise self.error(
                    f"unknown channel {name!r}; expected Xposition, Yposition, Zposition, "
                    "Xrotation, Yrotation or Zrotation",
                    line,
                )
            normal.append(m.group(1).upper() + m.group(2).lower())
        if len(set(normal)) != len(normal):
            order = "".join(c[0] for c in normal if c.endswith("rotation"))
            raise self.error(
                f"repeated channel in {' '.join(names)!r} (rotation order {order!r}); each of the "
                "six channels may appear once, rotation orders are permutations like ZXY",
                line,
            )
        joint["channels"] = tuple(normal)


def _parse_hierarchy(lines: list[str], source: str) -> tuple[list[BvhJoint], int]:
    """Joints of the HIERARCHY section and the index of the MOTION line."""
    first = next((i for i, ln in enumerate(lines) if ln.strip()), None)
    if first is None or lines[first].split()[0] != "HIERARCHY":
        where = 1 if first is None else first + 1
        raise MotionFormatError("expected 'HIERARCHY' as the first line of a BVH file", source, where)
    parser = _HierarchyParser(source)
    if len(lines[first].split()) > 1:
        parser.feed(lines[first].split()[1:], first + 1)
    for i in range(first + 1, len(lines)):
        tokens = lines[i].split()
        if not tokens:
            continue
        if tokens[0] == "MOTION":
            _finish_hierarchy(parser, source, i + 1)
            return [_joint(j) for j in parser.joints], i
        parser.feed(tokens, i + 1)
    raise MotionFormatError("no 'MOTION' section: the file ends inside HIERARCHY", source, len(lines))


def _finish_hierarchy(parser: _HierarchyParser, source: str, line: int) -> None:
    if not parser.joints:
        raise MotionFormatError("HIERARCHY declares no ROOT joint", source, line)
    if parser.stack or parser.pending is not None:
        open_names = [parser.joints[k]["name"] for k in parser.stack]
        raise MotionFormatError(
            f"unbalanced braces: {len(open_names)} joint block(s) not closed before MOTION "
            f"({', '.join(open_names)}); expected one '}}' per '{{'",
            source,
            line,
        )


def _joint(d: dict) -> BvhJoint:
    return BvhJoint(d["name"], d["parent"], d["offset"], d["channels"], d["end"], d["line"])


# ----------------------------------------------------------------------------- motion block


def _header_value(lines: list[str], start: int, pattern: re.Pattern, what: str, source: str) -> tuple[str, int]:
    """The value of the first non-blank line at or after ``start`` and that line's index."""
    i = start
    while i < len(lines) and not lines[i].strip():
        i += 1
    if i == len(lines):
        raise MotionFormatError(f"file ends before the '{what}' line", source, i)
    m = pattern.match(lines[i])
    if not m:
        raise MotionFormatError(f"expected '{what} <value>', got {lines[i].strip()[:60]!r}", source, i + 1)
    return m.group(1), i


def _parse_motion(
    lines: list[str], motion_idx: int, joints: list[BvhJoint], n_channels: int, source: str
) -> tuple[float, np.ndarray, int]:
    if lines[motion_idx].split() != ["MOTION"]:
        raise MotionFormatError("expected 'MOTION' alone on its line", source, motion_idx + 1)
    raw_n, i_frames = _header_value(lines, motion_idx + 1, _FRAMES, "Frames:", source)
    n = parse_count(raw_n)
    if n is None or not 1 <= n <= MAX_FRAMES:
        raise MotionFormatError(
            f"expected a positive whole number of frames (at most {MAX_FRAMES}), got {raw_n!r}", source, i_frames + 1
        )
    if n * n_channels > MAX_VALUES:
        raise MotionFormatError(f"{n} frames x {n_channels} channels are more than {MAX_VALUES} values", source,
                                i_frames + 1)
    raw_dt, i_time = _header_value(lines, i_frames + 1, _FRAME_TIME, "Frame Time:", source)
    dt = parse_float(raw_dt)
    if dt is None or not MIN_FRAME_TIME <= dt <= MAX_FRAME_TIME:
        raise MotionFormatError(
            f"expected a Frame Time from {MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} seconds, got {raw_dt!r}",
            source,
            i_time + 1,
        )
    start = i_time + 1
    frame_lines = lines[start:start + n]
    _check_frame_lines(lines, start, n, i_frames, source)
    values = _frame_values(frame_lines, start, joints, n_channels, source)
    return dt, values, start + 1


def _check_frame_lines(lines: list[str], start: int, n: int, i_frames: int, source: str) -> None:
    frame_lines = lines[start:start + n]
    blank = next((k for k, ln in enumerate(frame_lines) if not ln.strip()), None)
    if len(frame_lines) < n or blank is not None:
        got = len(frame_lines) if blank is None else blank
        raise MotionFormatError(
            f"truncated motion: 'Frames: {n}' (line {i_frames + 1}) but only {got} frame line(s) follow; "
            f"expected frame {got + 1} here",
            source,
            start + got + 1,
        )
    extra = next((k for k in range(start + n, len(lines)) if lines[k].strip()), None)
    if extra is not None:
        raise MotionFormatError(
            f"more frame lines than 'Frames: {n}' (line {i_frames + 1}) declares; expected the end of the file",
            source,
            extra + 1,
        )


def _frame_values(
    frame_lines: list[str], start: int, joints: list[BvhJoint], n_channels: int, source: str
) -> np.ndarray:
    """``(N, C)`` numbers of the frame lines; errors name the first bad line and channel."""
    try:
        values = np.loadtxt(frame_lines, dtype=np.float64, comments=None, ndmin=2)
    except ValueError:
        values = None
    if values is None or values.shape[1] != n_channels:
        _diagnose(frame_lines, start, joints, n_channels, source)
        raise MotionFormatError("frame data could not be read as numbers", source, start + 1)
    bad = ~(np.abs(values) <= MAX_ABS_VALUE)  # NaN too
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise MotionFormatError(
            f"value {values[row, col]} in frame {row + 1} ({_channel_name(joints, col)}); expected a finite number "
            f"within +-{MAX_ABS_VALUE:g}",
            source,
            start + row + 1,
        )
    return values


def _diagnose(frame_lines: list[str], start: int, joints: list[BvhJoint], n_channels: int, source: str) -> None:
    """Raise for the first frame line that has the wrong count or a non-number."""
    for k, line in enumerate(frame_lines):
        tokens = line.split()
        if len(tokens) != n_channels:
            raise MotionFormatError(
                f"frame {k + 1} has {len(tokens)} values; expected {n_channels} (the sum of all CHANNELS)",
                source,
                start + k + 1,
            )
        for col, tok in enumerate(tokens):
            if parse_float(tok) is None:
                raise MotionFormatError(
                    f"value {tok!r} in frame {k + 1} ({_channel_name(joints, col)}) is not a number",
                    source,
                    start + k + 1,
                )


def _channel_name(joints: list[BvhJoint] | tuple[BvhJoint, ...], col: int) -> str:
    for joint in joints:
        if col < len(joint.channels):
            return f"column {col + 1}: {joint.name} {joint.channels[col]}"
        col -= len(joint.channels)
    return f"column {col + 1}"


# ----------------------------------------------------------------------------- conversion


def _check_options(options: BvhOptions, bvh: BvhFile) -> None:
    if options.up is not None and options.up.lower() not in ("y", "z"):
        raise ConfigError(f"up must be 'y', 'z' or None, got {options.up!r}")
    if options.position_channels not in ("auto", "replace", "add"):
        raise ConfigError(f"position_channels must be 'auto', 'replace' or 'add', got {options.position_channels!r}")
    frames = bvh.values.shape[0]
    skip = options.skip_frames
    if skip is not None and not (isinstance(skip, int) and not isinstance(skip, bool) and 0 <= skip < frames):
        raise ConfigError(
            f"skip_frames must be None or a whole number from 0 to {frames - 1} (the file has {frames} frames), "
            f"got {options.skip_frames!r}"
        )
    if not options.translation_tolerance >= 0:
        raise ConfigError(f"translation_tolerance must be >= 0 metres, got {options.translation_tolerance!r}")


def _has_position(joint: BvhJoint) -> bool:
    return any(c.endswith("position") for c in joint.channels)


def _tree(bvh: BvhFile) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """Names, parent indices and End Site flags of the file's joints."""
    names = tuple(j.name for j in bvh.joints)
    parents = np.array([j.parent for j in bvh.joints], dtype=np.int64)
    ends = np.array([j.is_end_site for j in bvh.joints], dtype=bool)
    return names, parents, ends


def _position_mode(bvh: BvhFile, requested: str) -> str:
    """``"replace"`` or ``"add"``; ``"auto"`` decides from the non-root joints' channels."""
    if requested != "auto":
        return requested
    starts = bvh.channel_starts()
    found = [
        (cols, joint.offset)
        for j, joint in enumerate(bvh.joints[1:], start=1)
        if (cols := _position_columns(joint, starts[j])) is not None and np.linalg.norm(joint.offset) > 0
    ]
    if not found:
        return "replace"
    cols = np.array([c for c, _ in found])
    medians = np.where(cols >= 0, np.median(bvh.values[:, np.maximum(cols, 0)], axis=0), 0.0)
    sizes = np.linalg.norm([o for _, o in found], axis=1)
    return "add" if np.all(np.linalg.norm(medians, axis=1) < 0.05 * sizes) else "replace"


def _position_columns(joint: BvhJoint, start: int) -> np.ndarray | None:
    """Columns of X, Y, Z position (``-1`` for a missing axis), or None without any."""
    if not _has_position(joint):
        return None
    cols = [joint.channels.index(f"{a}position") if f"{a}position" in joint.channels else -1 for a in "XYZ"]
    return np.array([start + c if c >= 0 else -1 for c in cols])


def _local_transforms(bvh: BvhFile, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame local translations ``(T, J, 3)`` (file units) and rotations ``(T, J, 4)``."""
    t = bvh.values.shape[0]
    starts = bvh.channel_starts()
    trans = np.repeat(np.array([j.offset for j in bvh.joints])[None], t, axis=0)
    quats = np.zeros((t, len(bvh.joints), 4))
    quats[..., 0] = 1.0
    for j, joint in enumerate(bvh.joints):
        cols = _position_columns(joint, starts[j])
        if cols is not None:
            have = cols >= 0
            base = trans[:, j] if mode == "add" else np.where(have, 0.0, trans[:, j])
            trans[:, j] = base + np.where(have, bvh.values[:, np.maximum(cols, 0)], 0.0)
    for order in {j.rotation_order for j in bvh.joints if j.rotation_order}:
        idx = [j for j, joint in enumerate(bvh.joints) if joint.rotation_order == order]
        cols = [[starts[j] + bvh.joints[j].channels.index(f"{a}rotation") for a in order] for j in idx]
        quats[:, idx] = euler_to_quaternion(bvh.values[:, np.array(cols)], order)
    return trans, quats


def euler_to_quaternion(degrees: np.ndarray, order: str) -> np.ndarray:
    """Wxyz quaternions ``(..., 4)`` of intrinsic Euler angles ``(..., len(order))`` in degrees.

    Args:
        degrees: ``(..., len(order))`` angles in degrees, in channel order.
        order: the BVH channel order, e.g. ``"ZXY"`` for ``R = Rz Rx Ry``; one or two axes
            are allowed (joints with fewer rotation channels).

    Returns:
        ``(..., 4)`` wxyz unit quaternions.
    """
    half = np.deg2rad(degrees) / 2.0
    q = None
    for k, axis in enumerate(order):
        e = np.zeros(half.shape[:-1] + (4,))
        e[..., 0] = np.cos(half[..., k])
        e[..., 1 + "XYZ".index(axis)] = np.sin(half[..., k])
        q = e if q is None else rotations.multiply(q, e)
    return q


def _is_placeholder_root(bvh: BvhFile, parents: np.ndarray) -> bool:
    children = np.flatnonzero(parents == 0)
    return len(children) == 1 and not bvh.joints[children[0]].is_end_site and _has_position(bvh.joints[children[0]])


def _merge_root(names, parents, ends, trans, quats):
    """Drop joint 0 and give its transform to its only child, joint 1 (exact, per frame)."""
    trans = trans.copy()
    quats = quats.copy()
    trans[:, 1] = trans[:, 0] + rotations.rotate(quats[:, 0], trans[:, 1])
    quats[:, 1] = rotations.multiply(quats[:, 0], quats[:, 1])
    new_parents = parents[1:] - 1
    new_parents[0] = -1
    return names[1:], new_parents, ends[1:], trans[:, 1:], quats[:, 1:]


def _check_static_translations(
    bvh: BvhFile, skeleton: Skeleton, trans: np.ndarray, scale: float, tolerance: float
) -> None:
    """Raise unless every non-root joint's translation stays within ``tolerance`` metres of
    its median (the offset the skeleton keeps)."""
    if skeleton.num_joints < 2:
        return
    spread = np.abs(trans[:, 1:] - skeleton.offsets[None, 1:]).max(axis=(0, 2)) * scale
    worst = int(np.argmax(spread))
    if spread[worst] > tolerance:
        name = skeleton.names[worst + 1]
        joint = next(j for j in bvh.joints if j.name == name)
        raise MotionFormatError(
            f"joint {name!r} has position channels that move it {spread[worst] * 1000:.1f} mm "
            f"from its median over the clip; a skeleton has fixed bone offsets, so at most "
            f"translation_tolerance={tolerance * 1000:.1f} mm is folded into the offset "
            "(raise translation_tolerance to fold the median anyway)",
            bvh.source,
            joint.line,
        )


def _sample_positions(
    skeleton: Skeleton, root: np.ndarray, quats: np.ndarray, joints: list[int] | None = None
) -> np.ndarray:
    """Posed joint positions ``(S, J, 3)`` on up to :data:`DETECTION_FRAMES` evenly spread frames.

    With ``joints``, only those and their ancestors are computed (the rest are NaN).
    """
    idx = np.unique(np.linspace(0, len(root) - 1, min(len(root), DETECTION_FRAMES)).astype(int))
    if joints is None:
        return forward_kinematics(skeleton, root[idx], quats[idx])[0]
    keep = set()
    for j in joints:
        while j >= 0 and j not in keep:
            keep.add(j)
            j = int(skeleton.parents[j])
    sub = sorted(keep)
    where = {j: k for k, j in enumerate(sub)}
    parents = [where.get(int(skeleton.parents[j]), -1) for j in sub]
    part = Skeleton(tuple(skeleton.names[j] for j in sub), parents, skeleton.offsets[sub])
    out = np.full((len(idx), skeleton.num_joints, 3), np.nan)
    out[:, sub] = forward_kinematics(part, root[idx], quats[idx][:, sub])[0]
    return out


def _detection_table(names: tuple[str, ...], requested: NameTable | str | None, source: str) -> NameTable | None:
    if isinstance(requested, NameTable):
        table = requested
    elif isinstance(requested, str):
        if requested not in NAME_TABLES:
            raise ConfigError(f"unknown name table {requested!r}; registered: {', '.join(NAME_TABLES)}")
        table = NAME_TABLES[requested]
    else:
        return find_name_table(names, required=False)
    if not table.matches(names):
        missing = [s for s in table.targets.values() if s not in names]
        raise NameTableError(
            f"{source}: name table {table.rig!r} does not fit this skeleton: it lacks {', '.join(missing[:8])}"
        )
    return table


def _head_and_feet(names: tuple[str, ...], table: NameTable | None) -> tuple[int | None, list[int]]:
    if table is not None:
        head = names.index(table.targets["Head"]) if "Head" in table.targets else None
        feet = [names.index(table.targets[f]) for f in ("LeftFoot", "RightFoot") if f in table.targets]
        return head, feet
    bare = [n.rsplit(":", 1)[-1].lower() for n in names]
    head = next((i for i, n in enumerate(bare) if n == "head" or n.endswith("head")), None)
    feet = [i for i, n in enumerate(bare) if ("foot" in n or "ankle" in n) and not n.endswith("_end")]
    return head, feet


def _resolve_units(units: str | float | None, height_file: float, source: str) -> tuple[str, float]:
    if units is None:
        if not height_file > 0:
            raise MotionFormatError("cannot detect units: the skeleton has no vertical extent; pass units=", source)
        name = detect_units(height_file)
        return name, UNITS[name]
    if isinstance(units, str):
        name = UNIT_ALIASES.get(units.lower(), units.lower())
        if name not in UNITS:
            raise ConfigError(f"unknown units {units!r}; expected one of {', '.join(UNITS)} or metres per unit")
        return name, UNITS[name]
    scale = float(units)
    if not (np.isfinite(scale) and scale > 0):
        raise ConfigError(f"units as a number is metres per file unit and must be positive, got {units!r}")
    return "custom", scale


def _frame_rate(frame_time: float) -> float:
    fps = 1.0 / frame_time
    nearest = round(fps)
    return float(nearest) if nearest > 0 and abs(fps - nearest) <= 1e-3 * fps else fps
