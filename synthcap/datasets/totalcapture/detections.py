"""2D joint detections of a TotalCapture sequence, for the semantic image channel.

Two sources (``TotalCaptureOptions.detections``):

- a folder with one sub-folder per camera of OpenPose ``*_keypoints.json`` files (the
  usual ``<video>_000000000042_keypoints.json``; the number is the 0-based video frame).
  A camera's folder is ``cam<k>`` or any name whose last number is ``k`` (``TC_S1_walking2_cam3``);
  keypoints map onto TC17 by :mod:`synthcap.vision.openpose`;
- an ``.npz`` with ``pixels (V, F, J, 2)`` float (u, v) in native video pixels
  (pixel-centre convention), ``confidence (V, F, J)`` in [0, 1] (0 = not detected), and
  optionally ``joints (J,)`` TC21 joint names (default: TC17 order), ``frames (F,)`` the
  0-based video frame of each row (integers, default ``0 .. F-1``) and ``cameras (V,)`` the
  1-based camera number of each view (integers, default ``1 .. V``). Pixels beyond
  +-``MAX_ABS_PIXEL`` (1e6, as the OpenPose reader) and anything else malformed, a damaged
  archive included (:mod:`synthcap.npz_input`), raise InputFormatError naming the file.

A frame absent from a camera's detections counts as nothing detected in that view. The
belief width of a joint is its physical size (``detector2d.JOINT_SIZE_M``) in pixels at
the depth of the capture-volume centre in that camera, the simulator's rule at a fixed
depth (the true depth would need ground truth).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from synthcap.cameras.model import Camera
from synthcap.errors import InputFormatError
from synthcap.motion.joint_sets import TC17, TC21
from synthcap.vision.centring import CentringConfig
from synthcap.vision.detector2d import JOINT_SIZE_M, Detections2D
from synthcap.npz_input import NpzArrays
from synthcap.vision.openpose import MAX_ABS_PIXEL, detections_from_keypoints, read_keypoints_folder

LAST_NUMBER = re.compile(r"(\d+)(?!.*\d)")


@dataclass(frozen=True)
class DetectionTable:
    """2D detections of the selected views of one sequence.

    Attributes:
        frames: ``(F,)`` int64 0-based video frames, increasing.
        pixels: ``(V, F, J, 2)`` float64 ``(u, v)`` in native video pixels (pixel-centre
            convention).
        confidence: ``(V, F, J)`` float64 in [0, 1] (0 = not detected).
        joint_names: ``J`` TC21 joint names.
        source: the folder or file they came from.
    """

    frames: np.ndarray
    pixels: np.ndarray
    confidence: np.ndarray
    joint_names: tuple[str, ...]
    source: Path

    def at(self, video_frame: int, cameras: Sequence[Camera], native: Sequence[tuple[int, int]]) -> Detections2D:
        """The detections of one video frame, scaled to each camera's image size, with belief
        widths (module notes); a frame the table lacks has nothing detected.

        Args:
            video_frame: 0-based video frame.
            cameras: the ``V`` views' cameras at the take's image size.
            native: per view, the native video ``(width, height)`` (px) the pixels are in.

        Returns:
            The detections in the cameras' pixels.
        """
        row = int(np.searchsorted(self.frames, video_frame))
        V, J = self.pixels.shape[0], self.pixels.shape[2]
        if row < len(self.frames) and self.frames[row] == video_frame:
            px, conf = self.pixels[:, row].copy(), self.confidence[:, row].copy()
        else:
            px, conf = np.zeros((V, J, 2)), np.zeros((V, J))
        for v, (cam, (w, h)) in enumerate(zip(cameras, native)):
            px[v] = (px[v] + 0.5) * np.array([cam.width / w, cam.height / h]) - 0.5
        det = detections_from_keypoints(px, conf, self.joint_names)
        return Detections2D(det.joint_names, det.pixels, det.confidence, det.detected, belief_widths(self.joint_names, cameras))


def belief_widths(joint_names: Sequence[str], cameras: Sequence[Camera]) -> np.ndarray:
    """Belief-map widths: each joint's physical size at the depth of the capture-volume centre.

    Args:
        joint_names: ``J`` joint names (keys of ``detector2d.JOINT_SIZE_M``).
        cameras: ``V`` cameras (world Z-up, metres; pixels at their image size).

    Returns:
        ``(V, J)`` float32 widths (px); the depth is floored at 0.5 m.
    """
    centre = np.asarray(CentringConfig().capture_centre, dtype=np.float64)
    sizes = np.array([JOINT_SIZE_M[n] for n in joint_names])
    out = []
    for cam in cameras:
        depth = float((cam.R @ centre + cam.t)[2])
        out.append(sizes * cam.fy / max(depth, 0.5))
    return np.asarray(out, dtype=np.float32)


def _camera_folders(folder: Path) -> dict[int, Path]:
    out: dict[int, Path] = {}
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
        m = LAST_NUMBER.search(sub.name)
        if m is None:
            continue
        k = int(m.group(1))
        if k in out:
            raise InputFormatError(f"two folders for camera {k}: {out[k].name} and {sub.name}", folder)
        out[k] = sub
    return out


def _from_openpose(folder: Path, cameras: Sequence[int]) -> DetectionTable:
    folders = _camera_folders(folder)
    absent = [k for k in cameras if k not in folders]
    if absent:
        raise InputFormatError(
            f"no OpenPose folder for camera(s) {', '.join(map(str, absent))} (expected sub-folders cam<k> holding "
            "*_keypoints.json)", folder)
    per_view = [read_keypoints_folder(folders[k], "tc17") for k in cameras]
    frames = np.unique(np.concatenate([f for f, _, _ in per_view]))
    V, F, J = len(cameras), len(frames), len(TC17)
    pixels, conf = np.zeros((V, F, J, 2)), np.zeros((V, F, J))
    for v, (f, px, c) in enumerate(per_view):
        rows = np.searchsorted(frames, f)
        pixels[v, rows], conf[v, rows] = px, c
    return DetectionTable(frames, pixels, conf, TC17, folder)


def _npz_array(data: NpzArrays, key: str, path: Path, ndim: int, kinds: str) -> np.ndarray:
    """Array ``key`` with ``ndim`` dimensions and a dtype kind of ``kinds`` (numpy's letters)."""
    value = data[key]
    if value.ndim != ndim or value.dtype.kind not in kinds:
        raise InputFormatError(f"detections npz: {key} has shape {value.shape} and dtype {value.dtype}, expected "
                               f"{ndim} dimensions of {_KIND_NAMES[kinds]}", path)
    return value


_KIND_NAMES = {"fiu": "numbers", "iu": "whole numbers", "US": "strings"}


def _from_npz(path: Path, cameras: Sequence[int]) -> DetectionTable:
    with NpzArrays(path, "detections npz") as data:
        pixels = _npz_array(data, "pixels", path, 4, "fiu").astype(np.float64)
        conf = _npz_array(data, "confidence", path, 3, "fiu").astype(np.float64)
        V, F, J = conf.shape
        names = tuple(str(n) for n in _npz_array(data, "joints", path, 1, "US")) if "joints" in data else TC17
        frames = _npz_array(data, "frames", path, 1, "iu").astype(np.int64) if "frames" in data else np.arange(F)
        numbers = [int(c) for c in _npz_array(data, "cameras", path, 1, "iu")] if "cameras" in data else list(range(1, V + 1))
    if pixels.shape != (V, F, J, 2):
        raise InputFormatError(f"detections npz: pixels {pixels.shape} and confidence {conf.shape} disagree", path)
    unknown = [n for n in names if n not in TC21]
    if len(names) != J or unknown:
        raise InputFormatError(f"detections npz: joints must be {J} TC21 names, got {list(names)}", path)
    if frames.shape != (F,) or np.any(np.diff(frames) <= 0) or (F and frames[0] < 0):
        raise InputFormatError(f"detections npz: frames must be {F} increasing frame numbers from 0 on", path)
    if len(numbers) != V:
        raise InputFormatError(f"detections npz: cameras lists {len(numbers)} numbers for {V} views", path)
    if not (np.isfinite(pixels).all() and (pixels.size == 0 or np.abs(pixels).max() <= MAX_ABS_PIXEL)):
        raise InputFormatError(f"detections npz: pixels must be finite and within +-{MAX_ABS_PIXEL:g} px", path)
    if not ((conf >= 0) & (conf <= 1)).all():
        raise InputFormatError("detections npz: confidences must lie in [0, 1]", path)
    absent = [k for k in cameras if k not in numbers]
    if absent:
        raise InputFormatError(f"detections npz has no view for camera(s) {', '.join(map(str, absent))}", path)
    rows = [numbers.index(k) for k in cameras]
    return DetectionTable(frames, pixels[rows], conf[rows], names, path)


def load_detections(source: str | Path, cameras: Sequence[int]) -> DetectionTable:
    """The detections of some cameras from an OpenPose folder or an ``.npz`` (module doc).

    Args:
        source: the folder (one sub-folder per camera) or the ``.npz``.
        cameras: 1-based camera numbers, in the order of the views wanted.

    Returns:
        The table, views in the order of ``cameras``.

    Raises:
        InputFormatError: no such source, a camera it has no detections for, or a malformed
            file (the message names it).
    """
    source = Path(source)
    if source.is_dir():
        return _from_openpose(source, cameras)
    if source.is_file():
        return _from_npz(source, cameras)
    raise InputFormatError("no such detections folder or npz file", source)
