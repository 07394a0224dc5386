"""Acclaim ASF/AMC importer (the CMU motion-capture database's native format).

The ASF file defines the skeleton, the AMC file the per-frame degrees of freedom
(Acclaim Skeleton File Definition V1.10; CMU ASF/AMC notes).

Reading of the format, as implemented here:

- ``:units``: ``length L`` means a file length ``x`` is ``x / L`` inches (CMU writes
  ``length 0.45``, so one unit is 1/0.45 inch = 0.056444 m); ``angle deg|rad``; ``mass``
  is ignored. Without ``:units``: inches and degrees. ``length_unit_m`` overrides the
  length conversion. An AMC ``:DEGREES`` / ``:RADIANS`` line overrides the ASF angle unit.
- ``:root``: ``order`` lists the AMC values of the root (``TX TY TZ RX RY RZ`` in any
  order); its rotation tokens are applied about the fixed axes in the order written, so
  ``RX RY RZ`` gives ``R = Rz Ry Rx``. ``position`` / ``orientation`` are a preset added
  to the motion: world translation ``position + t``, rotation ``R_amc R_preset`` (the
  preset, in the ``axis`` order, acts first, in the root's own axes).
- ``:bonedata``: ``direction`` (unit, ASF world frame), ``length``, ``axis ax ay az ORDER``
  (the bone's axis frame ``C`` in the world frame, angles about x, y, z applied about fixed
  axes in ``ORDER``), ``dof`` (the order of the bone's AMC values and of its rotations),
  ``limits`` (kept, not enforced).
- Bone local rotation ``L = C M C^-1`` with ``M`` the dof rotations about the axes of
  ``C``, applied in dof order (``dof rx ry rz`` gives ``M = Rz Ry Rx``).

Conversion to synthcap: metres, Z up (the ASF world is Y up: ``v_zup = Y_UP_TO_Z_UP v``,
rotations conjugated by the same change of frame). Every bone becomes a joint at the
START of the bone, so its offset is the parent bone's ``direction * length``; the root's
children start at the root. Each leaf bone gets an end site ``<bone>_end`` at its tip.
Joint frames are aligned with the world in the rest pose (identity rotations = the ASF
base pose). Translation or length dofs (``tx ty tz l``) on bones other than the root are
parsed, but a motion that moves them is refused: :class:`Motion` has fixed offsets.

Limits (beyond them a file is refused as malformed, naming the line): UTF-8 text, ASCII
numbers (:mod:`synthcap.text_input`), every number finite (limits may be ``inf``) and at
most :data:`MAX_ABS_VALUE` in magnitude, at most :data:`MAX_BONES` bones and
:data:`MAX_FRAMES` AMC frames, a ``length`` unit from 1e-6 to 1e6, bone directions non-zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from synthcap import rotations
from synthcap.errors import MotionFormatError
from synthcap.motion.joint_sets import CMU_NAME_TABLE  # noqa: F401  (its public home was here)
from synthcap.motion.skeleton import Motion, Skeleton
from synthcap.text_input import all_numbers, parse_count, parse_float, parse_floats, read_text

INCH_M = 0.0254
CMU_FPS = 120.0
ROTATION_DOFS = ("rx", "ry", "rz")
TRANSLATION_DOFS = ("tx", "ty", "tz", "l")
END_SITE_SUFFIX = "_end"
MAX_ABS_VALUE = 1e6  # file units or angle units: a million is corruption, not a body
MAX_BONES = 1000
MAX_FRAMES = 1_000_000


@dataclass(frozen=True)
class AsfBone:
    """One ``:bonedata`` entry, in the ASF world frame (Y up) but in metres and radians.

    Attributes:
        name: bone name.
        parent: parent bone name (``"root"`` for the root's children).
        direction: ``(3,)`` unit direction of the bone in the rest pose.
        length: metres.
        axis: ``(4,)`` wxyz quaternion of the axis frame ``C`` in the ASF world frame.
        dofs: the bone's dof tokens in file order (``"rx"``, ``"ty"``, ``"l"``, ...).
        limits: ``(len(dofs), 2)`` lower/upper limit per dof (radians or metres; inf if open).
    """

    name: str
    parent: str
    direction: np.ndarray
    length: float
    axis: np.ndarray
    dofs: tuple[str, ...]
    limits: np.ndarray


@dataclass(frozen=True)
class AsfSkeleton:
    """A parsed ASF file: the synthcap :class:`Skeleton` plus what the AMC reader needs.

    Attributes:
        skeleton: the synthcap skeleton (metres, Z up), joints named after the bones.
        bones: bone name -> :class:`AsfBone`, in skeleton order (root excluded).
        root_order: the root's AMC value tokens, lower case (``("tx", ..., "rz")``).
        root_position: ``(3,)`` preset root position, metres, ASF world frame.
        root_orientation: ``(4,)`` wxyz preset root rotation, ASF world frame.
        angle_scale: radians per file angle unit (``pi/180`` for ``deg``).
        length_scale: metres per file length unit.
        path: the ASF file.
    """

    skeleton: Skeleton
    bones: dict[str, AsfBone]
    root_order: tuple[str, ...]
    root_position: np.ndarray
    root_orientation: np.ndarray
    angle_scale: float
    length_scale: float
    path: Path


@dataclass
class _Line:
    number: int
    tokens: list[str]


def _tokenise(path: Path) -> list[_Line]:
    """Non-empty lines of ``path`` as tokens; ``#`` comments, commas and parentheses removed."""
    text = read_text(path, MotionFormatError, "ASF file")
    table = str.maketrans({",": " ", "(": " ", ")": " "})
    out = []
    for number, raw in enumerate(text.splitlines(), start=1):
        tokens = raw.split("#", 1)[0].translate(table).split()
        if tokens:
            out.append(_Line(number, tokens))
    return out


def _floats(line: _Line, path: Path, start: int, count: int, what: str) -> np.ndarray:
    values = line.tokens[start:]
    if len(values) != count:
        raise MotionFormatError(f"{what}: expected {count} numbers, got {len(values)}", path, line.number)
    numbers = parse_floats(values)
    if numbers is None:
        raise MotionFormatError(f"{what}: expected numbers, got {' '.join(values)!r}", path, line.number)
    arr = np.array(numbers)
    if not np.all(np.abs(arr) <= MAX_ABS_VALUE):
        raise MotionFormatError(
            f"{what}: values must be finite and within +-{MAX_ABS_VALUE:g}, got {' '.join(values)!r}", path, line.number
        )
    return arr


def fixed_axes_rotation(angles: np.ndarray, axes: str) -> np.ndarray:
    """Wxyz quaternions of rotations about fixed axes applied in the order of ``axes``.

    Args:
        angles: ``(..., len(axes))`` radians, the i-th about axis ``axes[i]``.
        axes: 1 to 3 letters of ``xyz`` (e.g. ``"xyz"`` gives ``R = Rz Ry Rx``).
    """
    angles = np.asarray(angles, dtype=np.float64)
    lead = angles.shape[:-1]
    if not axes:
        return np.broadcast_to(np.array([1.0, 0.0, 0.0, 0.0]), lead + (4,)).copy()
    flat = angles.reshape(-1, len(axes))
    q = Rotation.from_euler(axes.lower(), flat).as_quat(scalar_first=True)
    return q.reshape(lead + (4,))


def _axis_order(token: str, line: _Line, path: Path) -> str:
    order = token.lower()
    if sorted(order) != ["x", "y", "z"]:
        raise MotionFormatError(f"axis order must be a permutation of XYZ, got {token!r}", path, line.number)
    return order


def _axis_frame(line: _Line, path: Path, angle_scale: float) -> np.ndarray:
    """``axis ax ay az ORDER`` (bones) -> wxyz quaternion of C."""
    if len(line.tokens) != 5:
        raise MotionFormatError("axis: expected 'axis ax ay az ORDER'", path, line.number)
    order = _axis_order(line.tokens[4], line, path)
    xyz = _floats(_Line(line.number, line.tokens[:4]), path, 1, 3, "axis") * angle_scale
    return fixed_axes_rotation(xyz[["xyz".index(a) for a in order]], order)


def _split_sections(lines: list[_Line], path: Path) -> dict[str, list[_Line]]:
    sections: dict[str, list[_Line]] = {}
    current: list[_Line] | None = None
    for line in lines:
        head = line.tokens[0]
        if head.startswith(":"):
            key = head[1:].lower()
            if key in sections:
                raise MotionFormatError(f"section {head} appears twice", path, line.number)
            current = sections[key] = [line]
        elif current is None:
            raise MotionFormatError(f"expected a ':keyword' line, got {head!r}", path, line.number)
        else:
            current.append(line)
    for key in ("root", "bonedata", "hierarchy"):
        if key not in sections:
            raise MotionFormatError(f"ASF file lacks the :{key} section", path)
    return sections


def _units(section: list[_Line] | None, path: Path) -> tuple[float, float]:
    """(angle radians per unit, length metres per unit) from ``:units``."""
    angle, length = np.pi / 180.0, INCH_M
    for line in (section or [])[1:]:
        key = line.tokens[0].lower()
        if key == "angle":
            unit = line.tokens[1].lower() if len(line.tokens) > 1 else ""
            if unit not in ("deg", "rad"):
                raise MotionFormatError(f"angle unit must be 'deg' or 'rad', got {unit!r}", path, line.number)
            angle = np.pi / 180.0 if unit == "deg" else 1.0
        elif key == "length":
            value = float(_floats(line, path, 1, 1, "length unit")[0])
            if not 1e-6 <= value <= 1e6:
                raise MotionFormatError(f"length unit must lie in [1e-6, 1e6], got {value}", path, line.number)
            length = INCH_M / value
        elif key != "mass":
            raise MotionFormatError(f"unknown :units entry {key!r} (expected mass, length, angle)", path, line.number)
    return angle, length


def _root(section: list[_Line], path: Path, angle: float, length: float):
    order: tuple[str, ...] | None = None
    axis, position, orientation = "xyz", np.zeros(3), np.zeros(3)
    for line in section[1:]:
        key = line.tokens[0].lower()
        if key == "order":
            order = tuple(t.lower() for t in line.tokens[1:])
            bad = [t for t in order if t not in ("tx", "ty", "tz", "rx", "ry", "rz")]
            if bad or len(set(order)) != len(order):
                raise MotionFormatError(
                    f"root order must list distinct TX TY TZ RX RY RZ tokens, got {' '.join(line.tokens[1:])!r}",
                    path, line.number,
                )
        elif key == "axis":
            if len(line.tokens) != 2:
                raise MotionFormatError("root axis: expected one token like XYZ", path, line.number)
            axis = _axis_order(line.tokens[1], line, path)
        elif key == "position":
            position = _floats(line, path, 1, 3, "root position") * length
        elif key == "orientation":
            orientation = _floats(line, path, 1, 3, "root orientation") * angle
        else:
            raise MotionFormatError(
                f"unknown :root entry {key!r} (expected order, axis, position, orientation)", path, line.number
            )
    if order is None:
        raise MotionFormatError("the :root section lacks its 'order' line", path, section[0].number)
    preset = fixed_axes_rotation(orientation[["xyz".index(a) for a in axis]], axis)
    return order, position, preset


@dataclass
class _RawBone:
    name: str
    line: int
    direction: np.ndarray | None = None
    length: float | None = None
    axis: np.ndarray | None = None
    dofs: tuple[str, ...] = ()
    limits: list[tuple[float, float]] | None = None


def _limit_pair(line: _Line, path: Path, start: int) -> tuple[float, float]:
    values = line.tokens[start:]
    if len(values) != 2:
        raise MotionFormatError(f"limits: expected a pair (lower upper), got {' '.join(values)!r}", path, line.number)
    pair = parse_floats(values)
    if pair is None or any(np.isnan(pair)) or pair[0] > pair[1]:
        raise MotionFormatError(
            f"limits: expected numbers (lower <= upper, +-inf for open), got {' '.join(values)!r}", path, line.number
        )
    return pair[0], pair[1]


def _bone_blocks(section: list[_Line], path: Path, angle: float, length: float) -> list[_RawBone]:
    bones: list[_RawBone] = []
    bone: _RawBone | None = None
    in_limits = False
    for line in section[1:]:
        key = line.tokens[0].lower()
        if key == "begin":
            if bone is not None:
                raise MotionFormatError("'begin' inside a bone (missing 'end')", path, line.number)
            bone, in_limits = _RawBone("", line.number), False
            continue
        if bone is None:
            raise MotionFormatError(f"expected 'begin' of a bone, got {line.tokens[0]!r}", path, line.number)
        if key == "end":
            bones.append(_finish_bone(bone, path))
            bone = None
            continue
        if in_limits and _is_number(line.tokens[0]):
            bone.limits.append(_limit_pair(line, path, 0))  # type: ignore[union-attr]
            continue
        in_limits = False
        if key == "name":
            bone.name = line.tokens[1] if len(line.tokens) == 2 else ""
            if not bone.name:
                raise MotionFormatError("name: expected one bone name", path, line.number)
        elif key == "direction":
            d = _floats(line, path, 1, 3, "direction")
            norm = np.linalg.norm(d)
            if not norm > 0:
                raise MotionFormatError("direction: expected a non-zero vector", path, line.number)
            bone.direction = d / norm
        elif key == "length":
            value = float(_floats(line, path, 1, 1, "length")[0])
            if value < 0:
                raise MotionFormatError(f"length: expected a length >= 0, got {value}", path, line.number)
            bone.length = value * length
        elif key == "axis":
            bone.axis = _axis_frame(line, path, angle)
        elif key == "dof":
            dofs = tuple(t.lower() for t in line.tokens[1:])
            bad = [t for t in dofs if t not in ROTATION_DOFS + TRANSLATION_DOFS]
            if bad or len(set(dofs)) != len(dofs):
                raise MotionFormatError(
                    f"dof must list distinct tokens of rx ry rz tx ty tz l, got {' '.join(line.tokens[1:])!r}",
                    path, line.number,
                )
            bone.dofs = dofs
        elif key == "limits":
            bone.limits = [_limit_pair(line, path, 1)]
            in_limits = True
        elif key not in ("id", "bodymass", "cofmass"):
            raise MotionFormatError(f"unknown bone entry {key!r}", path, line.number)
    if bone is not None:
        raise MotionFormatError(f"bone {bone.name!r} has no 'end'", path, bone.line)
    return bones


def _is_number(token: str) -> bool:
    return parse_float(token) is not None


def _finish_bone(bone: _RawBone, path: Path) -> _RawBone:
    if not bone.name:
        raise MotionFormatError("bone lacks its 'name' line", path, bone.line)
    for attr in ("direction", "length", "axis"):
        if getattr(bone, attr) is None:
            raise MotionFormatError(f"bone {bone.name or '?'} lacks its '{attr}' line", path, bone.line)
    if bone.limits is not None and len(bone.limits) != len(bone.dofs):
        raise MotionFormatError(
            f"bone {bone.name}: {len(bone.limits)} limit pairs for {len(bone.dofs)} dofs", path, bone.line
        )
    return bone


def _hierarchy(section: list[_Line], path: Path, known: set[str]) -> dict[str, list[str]]:
    children: dict[str, list[str]] = {}
    body = [ln for ln in section[1:] if ln.tokens[0].lower() not in ("begin", "end")]
    seen: set[str] = set()
    for line in body:
        parent, kids = line.tokens[0], line.tokens[1:]
        for name in [parent, *kids]:
            if name not in known:
                raise MotionFormatError(f"hierarchy names {name!r}, which is not a bone", path, line.number)
        for kid in kids:
            if kid in seen or kid == "root":
                raise MotionFormatError(f"bone {kid!r} has two parents in the hierarchy", path, line.number)
            seen.add(kid)
        children.setdefault(parent, []).extend(kids)
    return children


def _order_bones(children: dict[str, list[str]], bones: dict[str, _RawBone], path: Path) -> list[tuple[str, str]]:
    """(bone, parent) pairs depth first from the root; every bone must be reached."""
    out: list[tuple[str, str]] = []
    stack = [(kid, "root") for kid in reversed(children.get("root", []))]
    while stack:
        name, parent = stack.pop()
        out.append((name, parent))
        stack.extend((kid, name) for kid in reversed(children.get(name, [])))
    missing = sorted(set(bones) - {name for name, _ in out})
    if missing:
        raise MotionFormatError(f"bones not reached from the root in :hierarchy: {', '.join(missing)}", path)
    return out


def load_asf(path: str | Path, length_unit_m: float | None = None) -> AsfSkeleton:
    """Parse an ASF skeleton file.

    Args:
        path: the ``.asf`` file.
        length_unit_m: metres per file length unit, overriding ``:units length``.

    Returns:
        An :class:`AsfSkeleton`; its ``skeleton`` is in metres, Z up.

    Raises:
        MotionFormatError: naming the file and line of what is malformed.
    """
    path = Path(path)
    sections = _split_sections(_tokenise(path), path)
    angle, length = _units(sections.get("units"), path)
    if length_unit_m is not None:
        length = float(length_unit_m)
    order, position, preset = _root(sections["root"], path, angle, length)
    raw = {}
    for bone in _bone_blocks(sections["bonedata"], path, angle, length):
        if len(raw) == MAX_BONES:
            raise MotionFormatError(f"more than {MAX_BONES} bones; not a body skeleton", path, bone.line)
        if bone.name in raw or bone.name == "root":
            raise MotionFormatError(
                f"bone name {bone.name!r} defined twice (or the reserved name root)", path, bone.line
            )
        raw[bone.name] = bone
    ordered = _order_bones(_hierarchy(sections["hierarchy"], path, set(raw) | {"root"}), raw, path)
    bones = {name: _make_bone(raw[name], parent, angle, length) for name, parent in ordered}
    return AsfSkeleton(_build_skeleton(bones, position), bones, order, position, preset, angle, length, path)


def _make_bone(raw: _RawBone, parent: str, angle: float, length: float) -> AsfBone:
    """Limits in radians (rotation dofs) or metres (translation dofs); open when not given."""
    pairs = raw.limits or [(-np.inf, np.inf)] * len(raw.dofs)
    scale = np.array([angle if d in ROTATION_DOFS else length for d in raw.dofs])
    limits = np.array(pairs, dtype=np.float64).reshape(-1, 2) * scale[:, None]
    return AsfBone(raw.name, parent, raw.direction, raw.length, raw.axis, raw.dofs, limits)


def _build_skeleton(bones: dict[str, AsfBone], root_position: np.ndarray) -> Skeleton:
    names, parents, offsets, ends = ["root"], [-1], [root_position], [False]
    has_children = {b.parent for b in bones.values()}
    for bone in bones.values():
        parent_bone = bones.get(bone.parent)
        offsets.append(np.zeros(3) if parent_bone is None else parent_bone.direction * parent_bone.length)
        parents.append(names.index(bone.parent))
        names.append(bone.name)
        ends.append(False)
        if bone.name not in has_children:
            names.append(bone.name + END_SITE_SUFFIX)
            parents.append(len(names) - 2)
            offsets.append(bone.direction * bone.length)
            ends.append(True)
    offsets_zup = np.asarray(offsets) @ rotations.Y_UP_TO_Z_UP.T
    return Skeleton(tuple(names), np.array(parents), offsets_zup, np.array(ends))


@dataclass
class _AmcFrames:
    numbers: list[int]
    values: dict[str, list[list[str]]]  # per bone, per frame: the value tokens
    lines: dict[str, list[int]]  # per bone, per frame: the line number
    angle_scale: float | None

    def arrays(self, path: Path) -> dict[str, np.ndarray]:
        """Per bone ``(T, n_dofs)`` floats; a bad token is reported at its line."""
        out = {}
        for name, rows in self.values.items():
            flat = [tok for row in rows for tok in row]
            if all_numbers(flat):
                arr = np.array(flat, dtype=np.float64).reshape(len(rows), -1)
            else:
                arr = np.full((len(rows), 1), np.nan)
            bad = ~np.all(np.abs(arr) <= MAX_ABS_VALUE, axis=1)
            if bad.any():
                for k in np.flatnonzero(bad):
                    what = f"bone {name!r} in frame {self.numbers[k]}"
                    _floats(_Line(self.lines[name][k], ["", *rows[k]]), path, 1, len(rows[k]), what)
            out[name] = arr
        return out


def _read_amc(path: Path, dof_counts: dict[str, int]) -> _AmcFrames:
    text = read_text(path, MotionFormatError, "AMC file")
    frames = _AmcFrames([], {name: [] for name in dof_counts}, {name: [] for name in dof_counts}, None)
    current: set[str] | None = None
    frame_line = 0
    for number, raw in enumerate(text.splitlines(), start=1):
        tokens = raw.split("#", 1)[0].split()
        if not tokens:
            continue
        head = tokens[0]
        if head.startswith(":"):
            key = head.upper()
            if key in (":DEGREES", ":RADIANS"):
                frames.angle_scale = np.pi / 180.0 if key == ":DEGREES" else 1.0
            elif key != ":FULLY-SPECIFIED":
                raise MotionFormatError(
                    f"unknown AMC keyword {head!r} (expected :FULLY-SPECIFIED, :DEGREES or :RADIANS)", path, number
                )
            continue
        if len(tokens) == 1 and head.isdigit():
            _check_frame_complete(current, dof_counts, frames, path, frame_line)
            value = parse_count(head)
            if value is None:
                raise MotionFormatError(f"frame number {head!r} is not a whole number in ASCII digits", path, number)
            if len(frames.numbers) == MAX_FRAMES:
                raise MotionFormatError(f"more than {MAX_FRAMES} frames", path, number)
            if frames.numbers and value != frames.numbers[-1] + 1:
                raise MotionFormatError(
                    f"frame number {value} does not follow frame {frames.numbers[-1]}", path, number
                )
            frames.numbers.append(value)
            current, frame_line = set(), number
            continue
        if current is None:
            raise MotionFormatError(f"bone line {head!r} before the first frame number", path, number)
        if head not in dof_counts:
            raise MotionFormatError(
                f"unknown bone {head!r} (bones with dofs: {', '.join(dof_counts)})", path, number
            )
        if head in current:
            raise MotionFormatError(f"bone {head!r} appears twice in frame {frames.numbers[-1]}", path, number)
        if len(tokens) - 1 != dof_counts[head]:
            what = f"bone {head!r} in frame {frames.numbers[-1]}"
            _floats(_Line(number, tokens), path, 1, dof_counts[head], what)  # raises: wrong count
        frames.values[head].append(tokens[1:])
        frames.lines[head].append(number)
        current.add(head)
    _check_frame_complete(current, dof_counts, frames, path, frame_line)
    if not frames.numbers:
        raise MotionFormatError("AMC file holds no frames", path)
    return frames


def _check_frame_complete(
    current: set[str] | None, dof_counts: dict[str, int], frames: _AmcFrames, path: Path, line: int
) -> None:
    if current is None:
        return
    missing = [name for name in dof_counts if name not in current]
    if missing:
        raise MotionFormatError(
            f"frame {frames.numbers[-1]} lacks bones {', '.join(missing)} (every bone with dofs must be given)",
            path, line,
        )


def _rotation_part(values: np.ndarray, dofs: tuple[str, ...], angle: float) -> np.ndarray:
    """Fixed-axes rotation of the ``r*`` dofs (in dof order) of ``values (T, len(dofs))``."""
    idx = [i for i, d in enumerate(dofs) if d in ROTATION_DOFS]
    axes = "".join(dofs[i][1] for i in idx)
    return fixed_axes_rotation(values[:, idx] * angle, axes)


def load_asf_amc(
    asf_path: str | Path, amc_path: str | Path, fps: float = CMU_FPS, length_unit_m: float | None = None
) -> Motion:
    """Import an ASF skeleton and an AMC motion as a synthcap :class:`Motion`.

    Args:
        asf_path: the skeleton file.
        amc_path: the motion file.
        fps: the AMC frame rate (AMC files do not store it; CMU captures are 120 Hz).
        length_unit_m: metres per file length unit, overriding the ASF ``:units``.

    Returns:
        A Motion in metres, Z up, one frame per AMC frame.

    Raises:
        MotionFormatError: naming the file and line of what is malformed.
    """
    asf = load_asf(asf_path, length_unit_m)
    amc_path = Path(amc_path)
    dof_counts = {"root": len(asf.root_order)}
    dof_counts.update({b.name: len(b.dofs) for b in asf.bones.values() if b.dofs})
    frames = _read_amc(amc_path, dof_counts)
    angle = asf.angle_scale if frames.angle_scale is None else frames.angle_scale
    values = frames.arrays(amc_path)
    skel = asf.skeleton
    t = len(frames.numbers)
    local = np.zeros((t, skel.num_joints, 4))
    local[..., 0] = 1.0
    root_pos, local[:, 0] = _root_motion(asf, values["root"], angle)
    for name, bone in asf.bones.items():
        if not bone.dofs:
            continue
        _refuse_moving_translations(bone, values[name], amc_path)
        m = _rotation_part(values[name], bone.dofs, angle)
        c = np.broadcast_to(bone.axis, m.shape)
        local[:, skel.index(name)] = rotations.multiply(rotations.multiply(c, m), rotations.conjugate(c))
    local = rotations.change_frame(local, rotations.Q_Y_UP_TO_Z_UP)
    local /= np.linalg.norm(local, axis=-1, keepdims=True)
    return Motion(skel, root_pos @ rotations.Y_UP_TO_Z_UP.T, local, fps, amc_path.name)


def _root_motion(asf: AsfSkeleton, values: np.ndarray, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """Root world positions (T, 3) and rotations (T, 4), ASF world frame."""
    order = asf.root_order
    pos = np.tile(asf.root_position, (values.shape[0], 1))
    for k, axis in enumerate("xyz"):
        if f"t{axis}" in order:
            pos[:, k] += values[:, order.index(f"t{axis}")] * asf.length_scale
    rot = _rotation_part(values, order, angle)
    return pos, rotations.multiply(rot, np.broadcast_to(asf.root_orientation, rot.shape))


def _refuse_moving_translations(bone: AsfBone, values: np.ndarray, path: Path) -> None:
    idx = [i for i, d in enumerate(bone.dofs) if d in TRANSLATION_DOFS]
    if idx and np.any(values[:, idx] != 0.0):
        raise MotionFormatError(
            f"bone {bone.name!r} has non-zero translation/length dofs "
            f"({' '.join(bone.dofs[i] for i in idx)}); synthcap motions have fixed bone offsets, "
            "so only the root may translate",
            path,
        )
