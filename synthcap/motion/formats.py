"""The motion-format registry: how a motion source is recognised, read and named, in one place.

Each :class:`MotionFormat` declares how it recognises a source (file suffixes, a folder's
marker file, a ``prefix:`` string, a ``companion.ext:main`` pair), its reader (a public
function ``reader(*inputs, **options) -> Motion``), how a source string becomes the reader's
inputs, and the name tables of its rigs (:mod:`synthcap.motion.joint_sets`).
:func:`synthcap.motion.sources.load_motion` dispatches through :func:`recognise`; the
generator's folder scan (:func:`find_motion_files`), the replay CLI and the Gymnasium env
(:func:`check_source`) ask the same registry. The importer options of a format are the
reader's parameters after its inputs (:attr:`MotionFormat.options`); an option that does
not apply to the format a source picks raises ConfigError.

The formats shipped (:data:`BUILTIN_FORMATS`, in recognition order):

- ``procedural``: ``procedural:<kind>[?seconds=S&seed=N]`` (:mod:`synthcap.motion.procedural`);
- ``bvh``: ``clip.bvh`` (:func:`synthcap.motion.bvh.load_bvh`; the rigs ``cmu_bvh``,
  ``mixamo``, ``pymo``, ``mocapbank``, ``bandai``);
- ``asf_amc``: ``walk.amc`` with its skeleton ``<same stem>.asf`` beside it, or the only
  ``.asf`` in the folder, or named as ``skeleton.asf:walk.amc``
  (:func:`synthcap.motion.asf_amc.load_asf_amc`; rig ``cmu_asf``);
- ``dm_cmu``: ``trajectories.h5`` / ``.hdf5``, optionally ``#CLIP_ID`` (first clip when none
  is given) (:func:`synthcap.motion.dm_cmu.load_dm_cmu`; rig ``cmu_asf``);
- ``totalcapture``: a take folder holding ``gt_skel_gbl_pos.txt`` (and
  ``gt_skel_gbl_ori.txt``), or the path of either file
  (:func:`synthcap.motion.totalcapture_gt.load_totalcapture_gt`; rig ``totalcapture``).

Adding a format = one module + one registry entry: write the reader module
(``synthcap/motion/<format>.py`` with ``load_<format>(path, **options) -> Motion`` in metres,
Z up, wxyz, raising :class:`~synthcap.errors.MotionFormatError` naming the file and line),
add its rig's :class:`~synthcap.motion.joint_sets.NameTable` to ``joint_sets.py`` (or
register it with :func:`~synthcap.motion.joint_sets.register_name_table` from the module),
and add a :class:`MotionFormat` to :data:`BUILTIN_FORMATS` (or call :func:`register_format`
from anywhere, e.g. a project of your own). Nothing else lists formats: the generator's
folder scan, its error messages and ``load_motion`` all read this registry.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from synthcap.errors import ConfigError, MotionFormatError, SynthcapError
from synthcap.motion.asf_amc import load_asf_amc
from synthcap.motion.bvh import load_bvh
from synthcap.motion.dm_cmu import list_clips, load_dm_cmu
from synthcap.motion.joint_sets import NAME_TABLES, NameTable, find_name_table
from synthcap.motion.procedural import default_motion
from synthcap.motion.procedural.query import PROCEDURAL_PREFIX, parse_procedural
from synthcap.motion.skeleton import Motion
from synthcap.motion.totalcapture_gt import load_totalcapture_gt

TOTALCAPTURE_GT_FILES = ("gt_skel_gbl_pos.txt", "gt_skel_gbl_ori.txt")


@dataclass(frozen=True)
class SourceRef:
    """A motion source string taken apart (what a format's ``inputs`` reads).

    Attributes:
        text: the source as given.
        path: the file or folder it names; ``None`` for a ``prefix:`` source.
        fragment: the part after ``#`` (a clip id), else ``""``.
        companion: the file named before ``:`` in ``companion.ext:main.ext``, else ``None``.
    """

    text: str
    path: Path | None = None
    fragment: str = ""
    companion: Path | None = None


def _path_input(ref: SourceRef) -> tuple[tuple, dict]:
    return (ref.path,), {}


@dataclass(frozen=True)
class MotionFormat:
    """One motion format of the registry.

    Attributes:
        name: registry key (``"bvh"``).
        label: how messages name it (``"BVH"``).
        reader: ``reader(*inputs, **options) -> Motion`` (metres, Z up, wxyz, the source's rate).
        num_inputs: how many leading parameters of ``reader`` the source fills (the rest are
            the importer options).
        inputs: ``SourceRef -> (positional inputs, fixed keyword arguments)``; the default
            passes the path alone.
        suffixes: lower-case file suffixes it reads (``(".bvh",)``).
        folder_marker: a file name that makes a folder holding it a source of this format.
        member_files: file names that stand for the folder they are in (read as that folder).
        prefix: a source string starting with it is of this format (``"procedural:"``).
        companion_suffix: ``companion<suffix>:<main file>`` names a second file (``".asf"``).
        name_tables: the registered name tables (rigs) its files come in.
        check: validates a ``prefix:`` source without reading it (raises ConfigError).
        accepts: in words, what it reads (for messages).
    """

    name: str
    label: str
    reader: Callable[..., Motion]
    num_inputs: int = 1
    inputs: Callable[[SourceRef], tuple[tuple, dict]] = _path_input
    suffixes: tuple[str, ...] = ()
    folder_marker: str = ""
    member_files: tuple[str, ...] = ()
    prefix: str = ""
    companion_suffix: str = ""
    name_tables: tuple[str, ...] = ()
    check: Callable[[str], object] | None = None
    accepts: str = field(default="", compare=False)

    @property
    def options(self) -> tuple[str, ...]:
        """The importer options: the reader's keyword parameters after its inputs."""
        return tuple(inspect.signature(self.reader).parameters)[self.num_inputs:]

    def read(self, ref: SourceRef, options: dict) -> Motion:
        """Read ``ref`` with the importer ``options`` (at the source's own frame rate).

        Raises:
            ConfigError: an option that is not one of :attr:`options`.
            MotionFormatError: the reader's (the file and place).
        """
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            raise ConfigError(f"importer options {unknown} do not apply to {self.label} sources "
                              f"(accepted: {', '.join(self.options) or 'none'})")
        args, fixed = self.inputs(ref)
        return self.reader(*args, **{**options, **fixed})

    def name_table(self, skeleton_names: tuple[str, ...]) -> NameTable:
        """The best fitting of this format's name tables (any registered one if none fits).

        Args:
            skeleton_names: the skeleton's joint names.

        Raises:
            NameTableError: no registered table fits the skeleton.
        """
        own = [NAME_TABLES[n] for n in self.name_tables if n in NAME_TABLES]
        return find_name_table(skeleton_names, required=False, tables=own) or find_name_table(skeleton_names)


# ---------------------------------------------------------------------- the built-in formats' inputs
def _procedural_inputs(ref: SourceRef) -> tuple[tuple, dict]:
    parsed = parse_procedural(ref.text)
    return (parsed.kind,), parsed.kwargs()


def _amc_inputs(ref: SourceRef) -> tuple[tuple, dict]:
    amc, asf = ref.path, ref.companion
    if asf is None:
        same_stem = amc.with_suffix(".asf")
        candidates = [same_stem] if same_stem.exists() else sorted(amc.parent.glob("*.asf"))
        if len(candidates) != 1:
            raise MotionFormatError(
                f"cannot tell which ASF skeleton goes with this AMC file ({len(candidates)} .asf files "
                "beside it); name it as 'skeleton.asf:motion.amc'",
                amc,
            )
        asf = candidates[0]
    return (asf, amc), {}


def _dm_cmu_inputs(ref: SourceRef) -> tuple[tuple, dict]:
    return (ref.path, ref.fragment or list_clips(ref.path)[0]), {}


def _totalcapture_inputs(ref: SourceRef) -> tuple[tuple, dict]:
    folder = ref.path if ref.path.is_dir() else ref.path.parent
    files = tuple(folder / name for name in TOTALCAPTURE_GT_FILES)
    for f in files:
        if not f.exists():
            raise MotionFormatError("TotalCapture ground truth file missing", f)
    return files, {}


BVH = MotionFormat("bvh", "BVH", load_bvh, suffixes=(".bvh",),
                   name_tables=("cmu_bvh", "mixamo", "pymo", "mocapbank", "bandai"), accepts=".bvh")
ASF_AMC = MotionFormat("asf_amc", "ASF/AMC", load_asf_amc, 2, _amc_inputs, suffixes=(".amc",),
                       companion_suffix=".asf", name_tables=("cmu_asf",), accepts=".amc (+ .asf)")
DM_CMU = MotionFormat("dm_cmu", "dm_control CMU", load_dm_cmu, 2, _dm_cmu_inputs, suffixes=(".h5", ".hdf5"),
                      name_tables=("cmu_asf",), accepts=".h5 / .hdf5 (dm_control CMU trajectories)")
TOTALCAPTURE = MotionFormat("totalcapture", "TotalCapture", load_totalcapture_gt, 2, _totalcapture_inputs,
                            folder_marker=TOTALCAPTURE_GT_FILES[0], member_files=TOTALCAPTURE_GT_FILES,
                            name_tables=("totalcapture",),
                            accepts=f"a TotalCapture folder with {' and '.join(TOTALCAPTURE_GT_FILES)}")
PROCEDURAL = MotionFormat("procedural", "procedural", default_motion, 1, _procedural_inputs,
                          prefix=PROCEDURAL_PREFIX, name_tables=("totalcapture",), check=parse_procedural,
                          accepts=f"'{PROCEDURAL_PREFIX}<kind>'")
BUILTIN_FORMATS: tuple[MotionFormat, ...] = (PROCEDURAL, BVH, ASF_AMC, DM_CMU, TOTALCAPTURE)

_REGISTRY: dict[str, MotionFormat] = {f.name: f for f in BUILTIN_FORMATS}


# ---------------------------------------------------------------------- the registry
def register_format(fmt: MotionFormat) -> MotionFormat:
    """Add ``fmt`` to the registry (after the formats already there) and return it.

    Raises:
        ConfigError: its name is taken, or a suffix, folder marker, member file or prefix
            it claims belongs to a registered format already.
    """
    if fmt.name in _REGISTRY:
        raise ConfigError(f"motion format {fmt.name!r} is registered already")
    if not (fmt.suffixes or fmt.folder_marker or fmt.prefix):
        raise ConfigError(f"motion format {fmt.name!r} recognises nothing: give suffixes, a folder_marker or a prefix")
    for other in _REGISTRY.values():
        for what, mine, theirs in (("suffix", fmt.suffixes, other.suffixes),
                                   ("file", (fmt.folder_marker, *fmt.member_files), (other.folder_marker, *other.member_files)),
                                   ("prefix", (fmt.prefix,), (other.prefix,))):
            clash = sorted({s.lower() for s in mine if s} & {s.lower() for s in theirs if s})
            if clash:
                raise ConfigError(f"motion format {fmt.name!r}: {what} {clash[0]!r} is {other.name!r}'s already")
    _REGISTRY[fmt.name] = fmt
    return fmt


def unregister_format(name: str) -> MotionFormat:
    """Remove the format ``name`` from the registry and return it.

    Raises:
        ConfigError: no format of that name is registered.
    """
    if name not in _REGISTRY:
        raise ConfigError(f"no motion format {name!r} is registered (registered: {', '.join(_REGISTRY)})")
    return _REGISTRY.pop(name)


def motion_formats() -> tuple[MotionFormat, ...]:
    """The registered formats, in recognition order."""
    return tuple(_REGISTRY.values())


def motion_format(name: str) -> MotionFormat:
    """The registered format ``name``.

    Raises:
        ConfigError: no format of that name is registered.
    """
    if name not in _REGISTRY:
        raise ConfigError(f"unknown motion format {name!r}; registered: {', '.join(_REGISTRY)}")
    return _REGISTRY[name]


def motion_suffixes() -> tuple[str, ...]:
    """Every file suffix a registered format reads (lower case, with the dot, registry order)."""
    return tuple(s for f in _REGISTRY.values() for s in f.suffixes)


def folder_markers() -> tuple[str, ...]:
    """The file names that make a folder holding one a motion source."""
    return tuple(f.folder_marker for f in _REGISTRY.values() if f.folder_marker)


def describe_sources() -> str:
    """What the registry reads, in words, for messages (``".bvh, .amc (+ .asf), ... or 'procedural:<kind>'"``)."""
    parts = [f.accepts or ", ".join(f.suffixes or (f.prefix,)) for f in _REGISTRY.values() if not f.prefix]
    parts += [f.accepts or f"'{f.prefix}...'" for f in _REGISTRY.values() if f.prefix]
    return ", ".join(parts[:-1]) + f" or {parts[-1]}" if len(parts) > 1 else "".join(parts)


def is_motion_folder(path: str | Path) -> bool:
    """True if ``path`` is a folder holding a registered format's folder marker."""
    path = Path(path)
    return path.is_dir() and any((path / m).is_file() for m in folder_markers())


def is_motion_file(path: str | Path) -> bool:
    """True if ``path`` is a file whose suffix a registered format reads."""
    path = Path(path)
    return path.is_file() and path.suffix.lower() in motion_suffixes()


def is_motion_source(path: str | Path) -> bool:
    """True if ``path`` is a motion file (:func:`is_motion_file`) or folder (:func:`is_motion_folder`)."""
    return is_motion_file(path) or is_motion_folder(path)


def find_motion_files(folder: str | Path, recursive: bool = False) -> list[str]:
    """Motion sources in ``folder``, sorted: files with a registered suffix and folders holding a
    folder marker (e.g. TotalCapture take folders); ``recursive`` descends into subfolders.

    Args:
        folder: the folder to scan (not itself a candidate).
        recursive: scan every subfolder too.

    Returns:
        The sources as path strings, in sorted path order.
    """
    pattern = "**/*" if recursive else "*"
    return [str(p) for p in sorted(Path(folder).glob(pattern)) if is_motion_source(p)]


def recognise(source: str | Path) -> tuple[MotionFormat, SourceRef]:
    """The registered format that reads ``source`` and the source taken apart.

    Order: a ``prefix:`` source; a ``companion.ext:main`` pair; then the path must exist: a
    folder (the format whose folder marker it holds, else the first folder format, whose
    reader names the missing file), a member file (read as its folder), a suffix.

    Raises:
        MotionFormatError: the path does not exist or no registered format reads it.
    """
    text = str(source)
    for fmt in _REGISTRY.values():
        if fmt.prefix and text.startswith(fmt.prefix):
            return fmt, SourceRef(text)
    path_part, _, fragment = text.partition("#")
    lowered = path_part.lower()
    for fmt in _REGISTRY.values():
        tag = fmt.companion_suffix.lower() + ":" if fmt.companion_suffix else ""
        if tag and tag in lowered:
            split = lowered.index(tag) + len(fmt.companion_suffix)
            return fmt, SourceRef(text, Path(path_part[split + 1:]), fragment, Path(path_part[:split]))
    path = Path(path_part)
    if not path.exists():
        raise MotionFormatError("no such motion file or folder", path)
    return _format_of_path(path), SourceRef(text, path, fragment)


def _format_of_path(path: Path) -> MotionFormat:
    formats = list(_REGISTRY.values())
    if path.is_dir():
        folder_formats = [f for f in formats if f.folder_marker]
        marked = [f for f in folder_formats if (path / f.folder_marker).is_file()]
        if marked or folder_formats:
            return (marked or folder_formats)[0]
    for fmt in formats:
        if path.name in fmt.member_files or path.suffix.lower() in fmt.suffixes:
            return fmt
    raise MotionFormatError(
        f"unknown motion file kind {path.suffix.lower()!r}; expected {describe_sources()}", path)


def source_files(source: str | Path) -> tuple[Path, ...]:
    """The files the motion source ``source`` (a path or source string) reads, as its format resolves them (the ASF beside an AMC, the
    two ground-truth files of a TotalCapture folder, the HDF5 file of ``traj.h5#clip``): what a
    take's record of its inputs hashes. Empty for a ``prefix:`` source; files that do not exist,
    or a source that does not resolve, are left out (the motion's import reports them)."""
    try:
        fmt, ref = recognise(source)
        args, _ = fmt.inputs(ref)
    except SynthcapError:
        return ()
    return tuple(a for a in args if isinstance(a, Path) and a.is_file())


def check_source(source: str | Path) -> MotionFormat:
    """The format of ``source``, checked as far as possible without reading it.

    A ``prefix:`` source is parsed (its query checked); a file or folder must exist and be
    of a registered format.

    Raises:
        MotionFormatError: the path does not exist or no registered format reads it.
        ConfigError: a ``prefix:`` source's query is malformed.
    """
    fmt, ref = recognise(source)
    if fmt.check is not None and ref.path is None:
        fmt.check(ref.text)
    return fmt
