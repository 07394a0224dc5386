"""Find TotalCapture's files under a root, in either accepted layout, and say what is missing.

Files are recognised by their names (case-insensitive), wherever they lie under the root:

==========================================  ===============================================
``TC_S1_walking2_cam3.mp4``                 RGB video of camera 3; a matte video when a
                                            folder on its path is named ``mattes`` / ``matte``
                                            or the name ends ``_matte.mp4``
``gt_skel_gbl_pos.txt`` / ``_ori.txt``      Vicon ground truth of the sequence named by its
                                            folder (``walking2``), subject from a folder
                                            above it (``S1`` / ``s1``)
``s1_walking2_Xsens.sensors``               IMU orientation + acceleration
``walking2_Xsens_AuxFields.sensors``        + gyro + magnetometer (any capitalisation, with
                                            or without the subject prefix)
``s1_walking2_calib_imu_ref.txt`` / bone    the IMU calibration pair
``calibration.cal``                         the cameras: the one nearest the sequence (its
                                            own folder, the subject's, then the root's)
==========================================  ===============================================

A subject's files without the subject in their name (Vicon, AuxFields) take it from the
nearest folder above them named ``S<n>``. Layouts (:attr:`SequenceSources.layout`):
``per_sequence`` when the videos, Vicon files and IMU files of a sequence share one folder
(``s1/walking2/``), else ``distributed`` (``S1/video/walking2/``, ``S1/mattes/walking2/``,
``S1/vicon/walking2/``, ``S1/imu/``, ``S1/gyro_mag/``, ``calibration.cal`` at the root).
Nothing else is needed to read a root (no manifest): the exporter's ``synthcap_export.json``
is ignored.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

from synthcap.errors import InputFormatError

SUBJECT_DIR = re.compile(r"s(\d+)", re.IGNORECASE)
SEQUENCE = r"[a-z]+\d+"
VIDEO = re.compile(rf"TC_S(\d+)_({SEQUENCE})_cam(\d+)(_mattes?)?\.mp4", re.IGNORECASE)
SENSORS = re.compile(rf"(?:s(\d+)_)?({SEQUENCE})_Xsens(_AuxFields)?\.sensors", re.IGNORECASE)
IMU_CALIB = re.compile(rf"(?:s(\d+)_)?({SEQUENCE})_calib_imu_(ref|bone)\.txt", re.IGNORECASE)
GT_FILES = {"gt_skel_gbl_pos.txt": "gt_pos", "gt_skel_gbl_ori.txt": "gt_ori"}
CALIBRATION = "calibration.cal"
# The two folder layouts a root is read in and the exporter writes (:attr:`SequenceSources.layout`).
LAYOUTS = ("distributed", "per_sequence")
MATTE_DIRS = ("mattes", "matte")
SINGLE_KINDS = ("gt_pos", "gt_ori", "sensors", "aux", "imu_ref", "imu_bone")
KIND_WORDS = {
    "calibration": "calibration.cal", "gt_pos": "Vicon gt_skel_gbl_pos.txt", "gt_ori": "Vicon gt_skel_gbl_ori.txt",
    "sensors": "IMU <s>_<seq>_Xsens.sensors", "aux": "IMU <seq>_Xsens_AuxFields.sensors",
    "imu_ref": "IMU <s>_<seq>_calib_imu_ref.txt", "imu_bone": "IMU <s>_<seq>_calib_imu_bone.txt",
}  # fmt: skip


@dataclass(frozen=True)
class SequenceSources:
    """The files found for one sequence (None / absent keys where a file was not found).

    ``videos`` / ``mattes``: camera number (1-based) -> path. ``duplicates``: roles for
    which more than one file was found (an error when read: which one is meant?).
    """

    root: Path
    subject: str
    sequence: str
    calibration: Path | None = None
    videos: dict[int, Path] = field(default_factory=dict)
    mattes: dict[int, Path] = field(default_factory=dict)
    gt_pos: Path | None = None
    gt_ori: Path | None = None
    sensors: Path | None = None
    aux: Path | None = None
    imu_ref: Path | None = None
    imu_bone: Path | None = None
    duplicates: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        """The take name: ``"s1_walking2"``."""
        return f"{self.subject.lower()}_{self.sequence}"

    @property
    def layout(self) -> str:
        """``"per_sequence"`` when the videos, Vicon and IMU files share one folder, else ``"distributed"``."""
        folders = {p.parent for p in (*self.videos.values(), self.gt_pos, self.sensors) if p is not None}
        return "per_sequence" if len(folders) == 1 else "distributed"

    @property
    def imu_only(self) -> bool:
        """True when the sequence has no video and no matte video at all (Vicon and IMU files
        only): it is read without cameras, for the rows the IMUs give."""
        return not self.videos and not self.mattes

    def missing(self, cameras: int | Sequence[int] | None = None, videos: bool = True, mattes: bool = True,
                imu_calibration: bool = True) -> list[str]:
        """Readable descriptions of what the sequence lacks.

        Either IMU data file will do (the AuxFields one has more). An IMU-only sequence
        (:attr:`imu_only`) needs no calibration.cal and no video.

        Args:
            cameras: the 1-based camera numbers wanted, or how many the calibration has (1..n);
                None: as many as video files were found.
            videos: whether the RGB videos count.
            mattes: whether the matte videos count.
            imu_calibration: whether the IMU calibration files (ref, bone) count.

        Returns:
            One line per absent file (or duplicated role), ``"s1_walking2: ..."``; empty when
            nothing is missing.
        """
        if self.imu_only:
            videos = mattes = False
        out = [f"{self.name}: {KIND_WORDS['calibration']}"] if self.calibration is None and (videos or mattes) else []
        wanted = [k for k in SINGLE_KINDS if imu_calibration or k not in ("imu_ref", "imu_bone")]
        if self.sensors is not None or self.aux is not None:
            wanted = [k for k in wanted if k not in ("sensors", "aux")]
        out += [f"{self.name}: {KIND_WORDS[k]}" for k in wanted if getattr(self, k) is None]
        if cameras is None:
            cameras = max([*self.videos, *self.mattes, 0])
        expected = set(range(1, cameras + 1)) if isinstance(cameras, int) else set(cameras)
        kinds = ([("video", self.videos)] if videos else []) + ([("matte video", self.mattes)] if mattes else [])
        for word, found in kinds:
            absent = sorted(expected - set(found))
            if absent:
                out.append(f"{self.name}: {word} of camera(s) {', '.join(map(str, absent))} "
                           f"(TC_{self.subject}_{self.sequence}_cam<k>.mp4)")
        out += [f"{self.name}: {d}" for d in self.duplicates]
        return out


@dataclass(frozen=True)
class TotalCaptureIndex:
    """What :func:`discover` found under ``root``.

    ``layout``: ``"distributed"``, ``"per_sequence"``, ``"mixed"`` (both occur) or ``"empty"``.
    ``sequences``: ``(subject, sequence)`` pairs such as ``("S1", "walking2")``, sorted.
    ``missing``: readable lines naming what each sequence lacks (mattes and IMU calibration
    files count, cameras and videos only for a sequence that has any video; see
    :meth:`SequenceSources.missing` for a narrower question).
    """

    root: Path
    sources: dict[tuple[str, str], SequenceSources]

    @property
    def sequences(self) -> list[tuple[str, str]]:
        """``(subject, sequence)`` pairs such as ``("S1", "walking2")``, by subject number then name."""
        return sorted(self.sources, key=lambda k: (int(k[0][1:]), k[1]))

    @property
    def layout(self) -> str:
        """``"distributed"``, ``"per_sequence"``, ``"mixed"`` (both occur) or ``"empty"``."""
        layouts = {s.layout for s in self.sources.values()}
        return "empty" if not layouts else layouts.pop() if len(layouts) == 1 else "mixed"

    @property
    def missing(self) -> list[str]:
        """What each sequence lacks, one readable line each (see :meth:`SequenceSources.missing`)."""
        out = []
        for key in self.sequences:
            src = self.sources[key]
            out += src.missing(_camera_count(src.calibration))
        return out

    def get(self, subject: str, sequence: str) -> SequenceSources:
        """The files of one sequence.

        Args:
            subject: ``"S1"`` / ``"s1"``.
            sequence: ``"walking2"`` (any case).

        Returns:
            Its sources.

        Raises:
            InputFormatError: the subject is malformed, or the root has no files of that
                sequence (the message lists the ones it has).
        """
        key = (normal_subject(subject), sequence.lower())
        if key not in self.sources:
            known = ", ".join(f"{s}/{q}" for s, q in self.sequences) or "none"
            raise InputFormatError(f"no files of {key[0]} {key[1]} under this root (sequences found: {known})", self.root)
        return self.sources[key]


def normal_subject(subject: str) -> str:
    """The subject's canonical name: ``"s1"`` / ``"S1"`` / ``" s01 "`` -> ``"S1"``.

    Args:
        subject: ``S<n>`` in any case.

    Returns:
        ``"S<n>"``.

    Raises:
        InputFormatError: ``subject`` is not ``S<n>``.
    """
    m = SUBJECT_DIR.fullmatch(subject.strip())
    if m is None:
        raise InputFormatError(f"subject must look like 'S1', got {subject!r}")
    return f"S{int(m.group(1))}"


def _camera_count(path: Path | None) -> int | None:
    """The camera count of a calibration.cal header (None when unreadable)."""
    if path is None:
        return None
    try:
        with open(path) as f:
            for line in f:
                if line.strip():
                    return int(line.split()[0])
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    return None


def _subject_above(rel: Path) -> str | None:
    for part in reversed(rel.parts[:-1]):
        if SUBJECT_DIR.fullmatch(part):
            return normal_subject(part)
    return None


def _classify(rel: Path) -> tuple[str, str, str, int | None] | None:
    """``(kind, subject, sequence, camera)`` of a file path relative to the root, or None."""
    name = rel.name
    if m := VIDEO.fullmatch(name):
        is_matte = bool(m.group(4)) or any(p.lower() in MATTE_DIRS for p in rel.parts[:-1])
        return ("mattes" if is_matte else "videos"), f"S{int(m.group(1))}", m.group(2).lower(), int(m.group(3))
    kind = GT_FILES.get(name.lower())
    if kind is not None:
        subject = _subject_above(rel)
        sequence = rel.parent.name.lower()
        if subject is None or not re.fullmatch(SEQUENCE, sequence):
            return None
        return kind, subject, sequence, None
    m = SENSORS.fullmatch(name) or IMU_CALIB.fullmatch(name)
    if m is None:
        return None
    subject = f"S{int(m.group(1))}" if m.group(1) else _subject_above(rel)
    if subject is None:
        return None
    if m.re is SENSORS:
        kind = "aux" if m.group(3) else "sensors"
    else:
        kind = f"imu_{m.group(3).lower()}"
    return kind, subject, m.group(2).lower(), None


def _walk(root: Path):
    """Every file under ``root``; symlinked folders are followed (rearrangements often use
    them), each real folder and file once (no loops, no duplicates); hidden folders are skipped."""
    seen: set[str] = set()
    for folder, dirs, files in os.walk(root, followlinks=True):
        real = os.path.realpath(folder)
        if real in seen:
            dirs[:] = []
            continue
        seen.add(real)
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        for f in sorted(files):
            target = os.path.realpath(os.path.join(folder, f))
            if target not in seen:  # a file linked from two places is one file
                seen.add(target)
                yield Path(folder) / f


def _calibration_for(root: Path, calibrations: set[Path], sequence_dirs: list[Path], subject: str) -> Path | None:
    """The nearest calibration.cal: a sequence folder's, the subject folder's, the root's."""
    for folder in sequence_dirs:
        if folder / CALIBRATION in calibrations:
            return folder / CALIBRATION
    for path in sorted(calibrations):
        rel = path.relative_to(root)
        if len(rel.parts) == 2 and SUBJECT_DIR.fullmatch(rel.parts[0]) and normal_subject(rel.parts[0]) == subject:
            return path
    return root / CALIBRATION if root / CALIBRATION in calibrations else None


def discover(root: str | Path) -> TotalCaptureIndex:
    """Index the TotalCapture files under ``root`` (either layout; see the module notes).

    An empty index is not an error here (its ``layout`` is ``"empty"``); readers raise when
    asked for a sequence it lacks.

    Args:
        root: the dataset root.

    Returns:
        The index: per ``(subject, sequence)``, the files found.

    Raises:
        InputFormatError: ``root`` is not a folder.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputFormatError("no such folder (expected the TotalCapture dataset root)", root)
    found: dict[tuple[str, str], dict[str, list]] = {}
    calibrations: set[Path] = set()
    for path in _walk(root):
        rel = path.relative_to(root)
        if rel.name.lower() == CALIBRATION:
            calibrations.add(path)
            continue
        hit = _classify(rel)
        if hit is None:
            continue
        kind, subject, sequence, camera = hit
        slot = found.setdefault((subject, sequence), {})
        slot.setdefault(kind, []).append((camera, path))
    return TotalCaptureIndex(root, {key: _sources(root, key, kinds, calibrations) for key, kinds in found.items()})


def _sources(root: Path, key: tuple[str, str], kinds: dict[str, list], calibrations: set[Path]) -> SequenceSources:
    subject, sequence = key
    duplicates: list[str] = []
    single: dict[str, Path | None] = {}
    for kind in SINGLE_KINDS:
        paths = [p for _, p in kinds.get(kind, [])]
        if len(paths) > 1:
            duplicates.append(f"{len(paths)} files for {KIND_WORDS[kind]}: {', '.join(map(str, paths))}")
        single[kind] = paths[0] if paths else None
    cams: dict[str, dict[int, Path]] = {}
    for kind in ("videos", "mattes"):
        by_cam: dict[int, list[Path]] = {}
        for cam, p in kinds.get(kind, []):
            by_cam.setdefault(cam, []).append(p)
        for cam, paths in by_cam.items():
            if len(paths) > 1:
                duplicates.append(f"{len(paths)} {kind[:-1]} files for camera {cam}: {', '.join(map(str, paths))}")
        cams[kind] = {cam: paths[0] for cam, paths in sorted(by_cam.items())}
    folders = [p.parent for p in (*cams["videos"].values(), single["gt_pos"]) if p is not None]
    calibration = _calibration_for(root, calibrations, list(dict.fromkeys(folders)), subject)
    return SequenceSources(root, subject, sequence, calibration, cams["videos"], cams["mattes"],
                           duplicates=tuple(duplicates), **single)  # fmt: skip
