"""Write synthetic takes in TotalCapture's on-disk layout, so the real-data reader reads them.

Per take (one TotalCapture *sequence*), with ``<S>`` the subject (``S1``), ``<s>`` its lower
case and ``<seq>`` the sequence name:

- ``calibration.cal``: the take's cameras (:func:`synthcap.cameras.format_calibration`) in
  TotalCapture's world, the Vicon one: Y up, metres (x_cam = R x_yup + t, so R_file =
  R C with C = ``rotations.Y_UP_TO_Z_UP``; :func:`calibration_text`).
- ``TC_<S>_<seq>_cam<k>.mp4`` (k = 1..V, view order): the RGB renders, mp4v, at the take's
  rate and rendered size; the same names under ``mattes/``: the stored soft matte as grey
  video (0..255).
- ``gt_skel_gbl_pos.txt`` / ``gt_skel_gbl_ori.txt``: TC21 world joints and global joint
  orientations (inches, Y up, quaternions x y z w; :func:`write_totalcapture_gt`) in the real
  files' Vicon joint frames: x the performer's right, y back, z down in the T-pose
  (:data:`~synthcap.motion.totalcapture_gt.Q_CANONICAL_TO_VICON`), whatever the frames of the
  take's own rig: V_j = F_j G_j^-1 Q with F_j the rig's joint frame and G_j its rest frame
  (:mod:`synthcap.motion.rest_frames`).
- ``<s>_<seq>_Xsens.sensors`` (orientation + acceleration), ``<seq>_Xsens_AuxFields.sensors``
  (+ gyro, magnetometer) and ``<s>_<seq>_calib_imu_ref.txt`` / ``_calib_imu_bone.txt`` (the
  take's T-pose IMU calibration, its sensor-to-bone offsets turned to those Vicon frames,
  R_ib' = Q^-1 G R_ib; :mod:`synthcap.imu.formats`). The simulated sensors share one IMU
  world, as the real Xsens suit's. IMU dropouts stay NaN (``nan``).

Layouts (``layout=``):

``distributed`` (as the dataset is downloaded)::

    out/calibration.cal
    out/S1/video/walking1/TC_S1_walking1_cam1.mp4 ...
    out/S1/mattes/walking1/TC_S1_walking1_cam1.mp4 ...
    out/S1/vicon/walking1/gt_skel_gbl_pos.txt, gt_skel_gbl_ori.txt
    out/S1/imu/s1_walking1_Xsens.sensors, s1_walking1_calib_imu_ref.txt, s1_walking1_calib_imu_bone.txt
    out/S1/gyro_mag/walking1_Xsens_AuxFields.sensors

``per_sequence`` (the common rearrangement: everything of a sequence in one folder)::

    out/calibration.cal
    out/s1/walking1/calibration.cal, TC_S1_walking1_cam*.mp4, mattes/TC_S1_walking1_cam*.mp4,
                    gt_skel_gbl_*.txt, s1_walking1_Xsens.sensors, walking1_Xsens_AuxFields.sensors,
                    s1_walking1_calib_imu_{ref,bone}.txt

TotalCapture has one camera calibration per dataset, so every take of one export must have
the same cameras (else export them to separate roots). Sequence names: the take's
``motion_type`` mapped to TotalCapture's words (:data:`SEQUENCE_WORDS`: walk -> walking,
random -> freestyle, rom -> rom, acting -> acting; other types keep their own lower-case
letters and digits, trailing digits dropped, ``synthetic`` when none are left), numbered
1, 2, ... per word in the order the takes are given (a folder: its takes sorted by name),
e.g. ``walking1``, ``walking2``. ``out/synthcap_export.json``
records which take became which sequence (several subjects can be exported into one root,
one call each, if they share the cameras).
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import cv2
import numpy as np

from synthcap import rotations
from synthcap.cameras import format_calibration
from synthcap.data.hdf5_take import open_take, take_paths
from synthcap.data.sample import Take
from synthcap.datasets.totalcapture.layout import LAYOUTS
from synthcap.errors import ConfigError, InputFormatError, SynthcapError
from synthcap.imu.formats import SensorFile, write_calibration, write_sensors
from synthcap.imu.readings import ImuCalibration
from synthcap.motion.joint_sets import IMU_NAMES, IMU_SEGMENTS, TC21, gather_tc21
from synthcap.motion.rest_frames import rest_frames
from synthcap.motion.tc21 import tc21_orientations, tc21_positions
from synthcap.motion.totalcapture_gt import (
    ORI_FILE, POS_FILE, Q_CANONICAL_TO_VICON, motion_from_globals, write_totalcapture_gt,
)

SEQUENCE_WORDS = {"walk": "walking", "walking": "walking", "random": "freestyle", "freestyle": "freestyle",
                  "rom": "rom", "acting": "acting"}  # fmt: skip
MANIFEST = "synthcap_export.json"
CALIBRATION = "calibration.cal"
FOURCC = "mp4v"
# Recomputed ground truth must reproduce the stored joints to float32 round-off.
ORIENTATION_CHECK_M = 1e-5


@dataclass(frozen=True)
class SequenceFiles:
    """Where one sequence's files go (absolute paths); built by :func:`sequence_files`."""

    calibration: tuple[Path, ...]
    videos: tuple[Path, ...]
    mattes: tuple[Path, ...]
    gt_pos: Path
    gt_ori: Path
    sensors: Path
    aux: Path
    imu_ref: Path
    imu_bone: Path

    def all(self) -> list[Path]:
        """Every path of the sequence: calibrations, videos, mattes, ground truth, IMU files."""
        return [*self.calibration, *self.videos, *self.mattes, self.gt_pos, self.gt_ori, self.sensors,
                self.aux, self.imu_ref, self.imu_bone]  # fmt: skip


@dataclass(frozen=True)
class ExportedSequence:
    """One exported take: its source, the TotalCapture subject / sequence and the files."""

    take: str
    source: Path
    subject: str
    sequence: str
    frames: int
    files: SequenceFiles = field(repr=False)


def subject_number(subject: str) -> int:
    """The number of ``subject``: ``"S1"`` / ``"s1"`` -> 1; ConfigError for anything else."""
    match = re.fullmatch(r"[sS](\d+)", subject)
    if not match:
        raise ConfigError(f"subject must look like 'S1' (S and a number), got {subject!r}")
    return int(match.group(1))


def calibration_text(cameras) -> str:
    """``calibration.cal`` text of Z-up ``cameras``, expressed in TotalCapture's Y-up world."""
    return format_calibration([c.in_world(rotations.Y_UP_TO_Z_UP.T) for c in cameras])


def sequence_word(motion_type: str) -> str:
    """TotalCapture's word for ``motion_type`` (:data:`SEQUENCE_WORDS`; another type: its lower-case
    letters and digits, trailing digits dropped, ``"synthetic"`` when none are left)."""
    word = SEQUENCE_WORDS.get(motion_type.lower())
    if word is None:
        word = re.sub(r"[^a-z0-9]", "", motion_type.lower()).rstrip("0123456789") or "synthetic"
    return word


def sequence_names(motion_types: Sequence[str]) -> list[str]:
    """``<word><n>`` per entry of ``motion_types`` (:func:`sequence_word`), ``n`` counting from 1
    per word in the given order."""
    counts: dict[str, int] = {}
    names = []
    for motion_type in motion_types:
        word = sequence_word(motion_type)
        counts[word] = counts.get(word, 0) + 1
        names.append(f"{word}{counts[word]}")
    return names


def sequence_files(out_root: Path, subject: str, sequence: str, views: int, layout: str) -> SequenceFiles:
    """Where one sequence's files go (see the module notes).

    Args:
        out_root: the export root (the TotalCapture dataset folder).
        subject: ``"S<n>"`` (or ``"s<n>"``).
        sequence: the sequence name (``"walking1"``).
        views: number of cameras ``V`` (one video and one matte video each, ``cam1..camV``).
        layout: ``"distributed"`` or ``"per_sequence"``.

    Returns:
        The :class:`SequenceFiles` (paths under ``out_root``; nothing is created).

    Raises:
        ConfigError: a malformed ``subject`` or an unknown ``layout``.
    """
    n = subject_number(subject)
    upper, lower = f"S{n}", f"s{n}"
    video_names = [f"TC_{upper}_{sequence}_cam{k}.mp4" for k in range(1, views + 1)]
    if layout == "distributed":
        base = out_root / upper
        video_dir, matte_dir = base / "video" / sequence, base / "mattes" / sequence
        vicon_dir, imu_dir, aux_dir = base / "vicon" / sequence, base / "imu", base / "gyro_mag"
        calibration: tuple[Path, ...] = (out_root / CALIBRATION,)
    elif layout == "per_sequence":
        video_dir = vicon_dir = imu_dir = aux_dir = out_root / lower / sequence
        matte_dir = video_dir / "mattes"
        calibration = (out_root / CALIBRATION, video_dir / CALIBRATION)
    else:
        raise ConfigError(f"unknown layout {layout!r}; choose from {', '.join(LAYOUTS)}")
    return SequenceFiles(
        calibration=calibration,
        videos=tuple(video_dir / v for v in video_names),
        mattes=tuple(matte_dir / v for v in video_names),
        gt_pos=vicon_dir / POS_FILE,
        gt_ori=vicon_dir / ORI_FILE,
        sensors=imu_dir / f"{lower}_{sequence}_Xsens.sensors",
        aux=aux_dir / f"{sequence}_Xsens_AuxFields.sensors",
        imu_ref=imu_dir / f"{lower}_{sequence}_calib_imu_ref.txt",
        imu_bone=imu_dir / f"{lower}_{sequence}_calib_imu_bone.txt",
    )


def _no_orientations(take: Take, path: Path) -> InputFormatError:
    return InputFormatError(
        f"take {take.info.name!r} stores no joint_orientations (T, 21, 4), which gt_skel_gbl_ori.txt needs, "
        "and no performer motion to compute them from (a synthetic take made by an older synthcap: generate it again)",
        path,
    )


def _rig_frames(take: Take, path: Path) -> tuple[np.ndarray, np.ndarray]:
    """``(T, 21, 4)`` wxyz TC21 world joint frames (Z up) of the take's own rig and ``(21, 4)``
    their rest frames G (:mod:`synthcap.motion.rest_frames`).

    Taken from the take's ``joint_orientations`` when it stores them (the rig they define);
    otherwise computed from the performer's motion a synthetic take stores
    (``TakeInfo.performer``), accepted only if that motion's TC21 positions equal the stored joints.
    """
    stored = getattr(take, "joint_orientations", None)
    joints = np.asarray(take.joints[:], dtype=np.float64)
    if stored is not None:
        frames = np.asarray(stored[:], dtype=np.float64)
        motion = motion_from_globals(joints, frames, take.info.fps)
        return frames, rest_frames(motion.skeleton, motion).frames
    motion = take.info.performer
    if motion is None:
        raise _no_orientations(take, path)
    positions = tc21_positions(motion)
    error = np.inf if positions.shape != joints.shape else float(np.nanmax(np.abs(positions - joints)))
    if not error <= ORIENTATION_CHECK_M:
        raise InputFormatError(
            f"take {take.info.name!r} stores no joint_orientations and its performer's motion does not reproduce its "
            f"joints (max difference {error:.3g} m, shapes {positions.shape} vs {joints.shape}): cannot write "
            "gt_skel_gbl_ori.txt",
            path,
        )
    names = tuple(motion.skeleton.names)
    rest = gather_tc21(rest_frames(motion.skeleton, motion).frames[None], names)[0]
    return tc21_orientations(motion), rest


def vicon_frames(frames: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """The real files' Vicon frames V = F G^-1 Q (module notes) of rig joint frames.

    Args:
        frames: ``(..., 21, 4)`` wxyz TC21 world joint frames F (Z up) of the take's rig.
        rest: ``(21, 4)`` wxyz rest frames G of those joints (:mod:`synthcap.motion.rest_frames`).

    Returns:
        ``(..., 21, 4)`` wxyz Vicon joint frames, still in synthcap's Z-up world.
    """
    return rotations.multiply(rotations.multiply(frames, rotations.conjugate(rest)), Q_CANONICAL_TO_VICON)


def vicon_calibration(calibration: ImuCalibration, rest: np.ndarray) -> ImuCalibration:
    """``calibration`` with each sensor's offset to its Vicon bone frame, R_ib' = Q^-1 G R_ib.

    Args:
        calibration: the take's ``ref`` (R_iw) and ``bone`` (R_ib) ``(13, 4)`` wxyz, ``IMU_NAMES``
            order, relative to the rig's own bone frames.
        rest: ``(21, 4)`` wxyz TC21 rest frames G of the rig; each sensor takes its segment's.

    Returns:
        The calibration with ``ref`` unchanged and ``bone`` relative to the Vicon frames, float64.
    """
    segments = [TC21.index(IMU_SEGMENTS[n]) for n in IMU_NAMES]
    to_vicon = rotations.multiply(rotations.conjugate(Q_CANONICAL_TO_VICON), rest[segments])
    return ImuCalibration(np.asarray(calibration.ref, np.float64), rotations.multiply(to_vicon, calibration.bone))


def check_take(take: Take, path: Path) -> None:
    """Raise InputFormatError naming the take and its file ``path`` unless ``take`` has all
    TotalCapture needs: joint orientations or a stored performer motion, RGB renders, an IMU
    calibration, and all 21 joints finite in every frame."""
    if getattr(take, "joint_orientations", None) is None and take.info.performer is None:
        raise _no_orientations(take, path)
    if take.rgb is None:
        raise InputFormatError(
            f"take {take.info.name!r} has no RGB renders stored, which the TotalCapture videos need; "
            "regenerate it with store_rgb = true",
            path,
        )
    if take.info.imu_calibration is None:
        raise InputFormatError(f"take {take.info.name!r} has no IMU calibration for the calib_imu files", path)
    missing = [TC21[j] for j in np.flatnonzero(~np.isfinite(np.asarray(take.joints[:])).all(axis=(0, 2)))]
    if missing:
        raise InputFormatError(
            f"take {take.info.name!r}: joints {', '.join(missing)} are missing (NaN) but TotalCapture's "
            "ground truth needs all 21",
            path,
        )


def _open_writers(paths: Sequence[Path], fps: float, size: tuple[int, int]) -> list[cv2.VideoWriter]:
    writers = []
    for p in paths:
        p.parent.mkdir(parents=True, exist_ok=True)
        writer = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*FOURCC), fps, size)
        if not writer.isOpened():
            for w in writers:
                w.release()
            raise SynthcapError(f"{p}: OpenCV cannot open an {FOURCC} video writer ({size[0]}x{size[1]} at {fps:g} fps)")
        writers.append(writer)
    return writers


def _matte_u8(matte: np.ndarray) -> np.ndarray:
    if matte.dtype == np.uint8:
        return matte
    return np.rint(np.clip(matte, 0.0, 1.0) * 255.0).astype(np.uint8)


def write_videos(take: Take, files: SequenceFiles) -> None:
    """The RGB and matte videos of ``take`` into ``files`` (``videos``, ``mattes``), one view per
    file (mp4v at the take's fps and RGB size), streamed frame by frame; SynthcapError when
    OpenCV cannot open a video writer."""
    fps = float(take.info.fps)
    size = (int(take.rgb.shape[3]), int(take.rgb.shape[2]))
    rgb_writers = _open_writers(files.videos, fps, size)
    matte_writers = _open_writers(files.mattes, fps, size)
    try:
        for t in range(take.num_frames):
            rgb, matte = np.asarray(take.rgb[t]), _matte_u8(np.asarray(take.mattes[t]))
            for v in range(take.info.num_views):
                rgb_writers[v].write(np.ascontiguousarray(rgb[v, ..., ::-1]))
                matte_writers[v].write(cv2.cvtColor(matte[v], cv2.COLOR_GRAY2BGR))
    finally:
        for w in rgb_writers + matte_writers:
            w.release()


def write_imu(take: Take, files: SequenceFiles, calibration: ImuCalibration) -> None:
    """The two ``.sensors`` files of ``take`` and the IMU calibration pair into ``files``
    (``calibration``: already turned to the Vicon frames, :func:`vicon_calibration`)."""
    names = tuple(take.info.imu_names)
    arrays = [np.asarray(getattr(take, f"imu_{k}")[:]) for k in ("orientation", "acceleration", "gyro", "magnetometer")]
    for p in (files.sensors, files.aux, files.imu_ref):
        p.parent.mkdir(parents=True, exist_ok=True)
    write_sensors(files.sensors, SensorFile(names, arrays[0], arrays[1]))
    write_sensors(files.aux, SensorFile(names, *arrays))
    write_calibration(files.imu_ref, files.imu_bone, calibration, names)


def export_take(take: Take, path: Path, files: SequenceFiles) -> None:
    """Write ``take`` (read from ``path``, which errors name) to ``files``, the calibration included.

    Check it first with :func:`check_take`.

    Raises:
        InputFormatError: the take has no joint orientations and its stored performer does not
            reproduce its joints.
        SynthcapError: OpenCV cannot open a video writer.
    """
    frames, rest = _rig_frames(take, path)
    files.gt_pos.parent.mkdir(parents=True, exist_ok=True)
    write_totalcapture_gt((np.asarray(take.joints[:], dtype=np.float64), vicon_frames(frames, rest)), files.gt_pos,
                          files.gt_ori)
    write_imu(take, files, vicon_calibration(take.info.imu_calibration, rest))
    text = calibration_text(take.info.cameras)
    for p in files.calibration:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    write_videos(take, files)


def _take_sources(take_paths_or_folder) -> list[Path]:
    return take_paths(take_paths_or_folder)


def _read_info(path: Path):
    take = open_take(path)
    try:
        check_take(take, path)
        return take.info, calibration_text(take.info.cameras)
    finally:
        take.close()


def export_totalcapture(
    take_paths_or_folder,
    out_root: str | Path,
    subject: str = "S1",
    layout: str = "distributed",
    progress: Callable[[ExportedSequence], None] | None = None,
    overwrite: bool = False,
) -> list[ExportedSequence]:
    """Export takes as TotalCapture subject ``subject``.

    Every take needs RGB stored (``store_rgb``), joint orientations (or a stored performer
    motion) and an IMU calibration; all takes must share the cameras. Checks run on every
    take before any file is written. ``out_root/synthcap_export.json`` records the sequences.

    Args:
        take_paths_or_folder: one ``.h5`` file, a list of them, or a generated folder
            (:func:`~synthcap.data.hdf5_take.take_paths`).
        out_root: the export root.
        subject: ``"S<n>"``.
        layout: ``"distributed"`` or ``"per_sequence"`` (module notes).
        progress: called with each :class:`ExportedSequence` once it is written.
        overwrite: replace files of an earlier export (else they are refused).

    Returns:
        One :class:`ExportedSequence` per take, in order.

    Raises:
        ConfigError: an unknown ``layout`` or a malformed ``subject``.
        InputFormatError: a take lacks what TotalCapture needs (:func:`check_take`), takes have
            different cameras, or (without ``overwrite``) a target file exists (a
            ``calibration.cal`` only if it holds other cameras); ``TakeFileError`` (a subclass)
            for a take file that does not open.
        SynthcapError: OpenCV cannot open a video writer.
    """
    if layout not in LAYOUTS:
        raise ConfigError(f"unknown layout {layout!r}; choose from {', '.join(LAYOUTS)}")
    subject_number(subject)
    out_root = Path(out_root)
    paths = _take_sources(take_paths_or_folder)
    infos = [_read_info(p) for p in paths]
    for p, (info, cal) in zip(paths, infos):
        if cal != infos[0][1]:
            raise InputFormatError(
                f"take {info.name!r} has other cameras than {infos[0][0].name!r} ({paths[0]}); TotalCapture has one "
                "calibration.cal per dataset: export takes of different rigs to separate folders",
                p,
            )
    sequences = sequence_names([info.motion_type for info, _ in infos])
    plans = [sequence_files(out_root, subject, seq, info.num_views, layout) for (info, _), seq in zip(infos, sequences)]
    _check_targets(plans, infos[0][1], overwrite)
    exported = []
    for p, (info, _), seq, files in zip(paths, infos, sequences, plans):
        take = open_take(p)
        try:
            export_take(take, p, files)
            frames = take.num_frames
        finally:
            take.close()
        exported.append(ExportedSequence(info.name, p, subject, seq, frames, files))
        if progress is not None:
            progress(exported[-1])
    _write_manifest(out_root, layout, exported)
    return exported


def _check_targets(plans: Sequence[SequenceFiles], calibration: str, overwrite: bool) -> None:
    """Refuse (unless ``overwrite``) to replace files of an earlier export; a calibration.cal
    already there must hold the same cameras (several subjects can share one root)."""
    if overwrite:
        return
    for files in plans:
        for p in files.all():
            if not p.exists():
                continue
            if p.name == CALIBRATION:
                if p.read_text() != calibration:
                    raise InputFormatError("holds other cameras than these takes; export to another folder", p)
                continue
            raise InputFormatError("already exists (an earlier export?); pass overwrite=True (--overwrite) to replace it", p)


def _write_manifest(out_root: Path, layout: str, exported: Sequence[ExportedSequence]) -> None:
    """Add the sequences to ``synthcap_export.json`` (replacing entries of the same subject and sequence)."""
    path = out_root / MANIFEST
    new = {(e.subject, e.sequence) for e in exported}
    entries = []
    if path.is_file():
        try:
            entries = json.loads(path.read_text())["sequences"]
        except (ValueError, KeyError, TypeError):
            entries = []  # our own bookkeeping file: rebuilt from this export if unreadable
    entries = [e for e in entries if (e.get("subject"), e.get("sequence")) not in new]
    entries += [
        {"subject": e.subject, "sequence": e.sequence, "layout": layout, "take": e.take, "source": str(e.source),
         "frames": e.frames}
        for e in exported
    ]  # fmt: skip
    out_root.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"sequences": entries}, indent=2) + "\n")


def run_export(args: argparse.Namespace) -> int:
    def report(e: ExportedSequence) -> None:
        print(f"exported    {e.take} -> {e.subject} {e.sequence} ({e.frames} frames)")

    exported = export_totalcapture(args.source, args.out, args.subject, args.layout, progress=report, overwrite=args.overwrite)
    print(f"wrote       {len(exported)} sequence(s) under {args.out} ({args.layout} layout)")
    return 0
