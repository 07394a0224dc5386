"""Import OpenPose 2D detections (``*_keypoints.json``) onto the evaluation joints.

OpenPose writes one JSON file per frame and camera: ``{"people": [{"pose_keypoints_2d":
[x0, y0, c0, x1, y1, c1, ...]}, ...]}`` with pixel coordinates of the input image and
confidences in [0, 1]; an undetected keypoint is ``0, 0, 0``. The layout is told by the
length: 25 keypoints (BODY_25) or 18 (COCO-18). Coordinates are used as they are, i.e. in
the pixel-centre convention of :mod:`synthcap.cameras.model` (OpenPose works on OpenCV
images; a half-pixel offset, if it has one, is far below its localisation error).

Mapping onto TotalCapture joints (``KEYPOINT_MAP``; a joint built from several keypoints
gets their mean position and their *minimum* confidence, and is missing if any is):

=============  ========================================  ==============================
TC joint       BODY_25                                   COCO-18
=============  ========================================  ==============================
Hips           MidHip (8), else mean(RHip, LHip)         mean(RHip, LHip)
Spine..Spine3  on the line Hips -> Neck, at the default    same
               skeleton's fractions (spine_fractions)
Neck           Neck (1)                                   Neck (1)
Head           mean(REar, LEar) (17, 18), else Nose (0)   mean(REar, LEar) (16, 17), else Nose
Right/LeftArm  R/LShoulder                                R/LShoulder
...ForeArm     R/LElbow                                   R/LElbow
...Hand        R/LWrist                                   R/LWrist
...UpLeg       R/LHip                                     R/LHip
...Leg         R/LKnee                                    R/LKnee
...Foot        R/LAnkle                                   R/LAnkle
=============  ========================================  ==============================

TC21's shoulder girdle joints (Right/LeftShoulder) map to the midpoint of Neck and the
shoulder keypoint. The Head joint of the TotalCapture skeleton is at the skull, so the ear
midpoint (near the head centre) is preferred over the nose (in front of the face).

Person choice per file: the person with the highest total keypoint confidence, or the one
whose confident keypoints' box centre is nearest the centre of a given box.
Bad input raises :class:`~synthcap.errors.InputFormatError` naming the file: not UTF-8 JSON,
nested beyond Python's limit, numbers beyond float range or further than
:data:`MAX_ABS_PIXEL` px from the origin, confidences outside [0, 1], more than
:data:`MAX_PEOPLE` people.
"""

from __future__ import annotations

import json
import re
from functools import cache
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from synthcap.errors import InputFormatError
from synthcap.motion.joint_sets import JOINT_SETS
from synthcap.motion.procedural import default_skeleton
from synthcap.text_input import parse_count, read_text
from synthcap.vision.detector2d import Detections2D

BODY25: tuple[str, ...] = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist", "MidHip",
    "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
    "LBigToe", "LSmallToe", "LHeel", "RBigToe", "RSmallToe", "RHeel",
)  # fmt: skip
COCO18: tuple[str, ...] = (
    "Nose", "Neck", "RShoulder", "RElbow", "RWrist", "LShoulder", "LElbow", "LWrist",
    "RHip", "RKnee", "RAnkle", "LHip", "LKnee", "LAnkle", "REye", "LEye", "REar", "LEar",
)  # fmt: skip
LAYOUTS: dict[int, tuple[str, tuple[str, ...]]] = {25: ("BODY_25", BODY25), 18: ("COCO_18", COCO18)}

# TC joint -> alternatives, each a tuple of keypoint names averaged; the first complete one wins.
KEYPOINT_MAP: dict[str, tuple[tuple[str, ...], ...]] = {
    "Hips": (("MidHip",), ("RHip", "LHip")),
    "Neck": (("Neck",),),
    "Head": (("REar", "LEar"), ("Nose",)),
    "RightShoulder": (("Neck", "RShoulder"),), "LeftShoulder": (("Neck", "LShoulder"),),
    "RightArm": (("RShoulder",),), "LeftArm": (("LShoulder",),),
    "RightForeArm": (("RElbow",),), "LeftForeArm": (("LElbow",),),
    "RightHand": (("RWrist",),), "LeftHand": (("LWrist",),),
    "RightUpLeg": (("RHip",),), "LeftUpLeg": (("LHip",),),
    "RightLeg": (("RKnee",),), "LeftLeg": (("LKnee",),),
    "RightFoot": (("RAnkle",),), "LeftFoot": (("LAnkle",),),
}  # fmt: skip
SPINE = ("Spine", "Spine1", "Spine2", "Spine3")
FRAME_NUMBER = re.compile(r"([0-9]+)(?!.*[0-9])")
MAX_ABS_PIXEL = 1e6
MAX_PEOPLE = 1000


@cache
def spine_fractions() -> dict[str, float]:
    """Fraction of the way from Hips to Neck of each spine joint: cumulative bone lengths of
    :func:`synthcap.motion.procedural.default_skeleton`."""
    sk = default_skeleton()
    chain = ("Hips",) + SPINE + ("Neck",)
    lengths = np.array([np.linalg.norm(sk.offsets[sk.names.index(n)]) for n in chain[1:]])
    cumulative = np.cumsum(lengths) / lengths.sum()
    return dict(zip(SPINE, cumulative[:-1].tolist()))


def parse_people(data: object, path: str | Path) -> tuple[str, np.ndarray]:
    """The people of a parsed OpenPose JSON document.

    Args:
        data: the parsed JSON (an object with a ``"people"`` list).
        path: the file, for error messages.

    Returns:
        ``(layout, keypoints)``: ``"BODY_25"``, ``"COCO_18"`` or ``"none"``, and ``(P, K, 3)``
        float64 (x px, y px, confidence in [0, 1]) per person and keypoint.

    Raises:
        InputFormatError: not an OpenPose object, more than :data:`MAX_PEOPLE` people, a
            keypoint list that is not 25 or 18 triples of numbers, non-finite or huge values,
            confidences outside [0, 1], or people of different layouts; naming the file.
    """
    if not isinstance(data, dict) or not isinstance(data.get("people"), list):
        raise InputFormatError('expected an OpenPose object with a "people" list', path)
    people, layout = [], None
    if len(data["people"]) > MAX_PEOPLE:
        raise InputFormatError(f"{len(data['people'])} people; at most {MAX_PEOPLE} are read", path)
    for i, person in enumerate(data["people"]):
        flat = person.get("pose_keypoints_2d") if isinstance(person, dict) else None
        if not isinstance(flat, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in flat):
            raise InputFormatError(f"people[{i}].pose_keypoints_2d must be a list of numbers", path)
        if len(flat) % 3 or len(flat) // 3 not in LAYOUTS:
            raise InputFormatError(
                f"people[{i}].pose_keypoints_2d has {len(flat)} values; expected 75 (BODY_25) or 54 (COCO-18) x, y, c triples", path)
        try:
            kp = np.asarray(flat, dtype=np.float64).reshape(-1, 3)
        except OverflowError:  # a JSON integer beyond float range
            kp = np.full((len(flat) // 3, 3), np.inf)
        if not (np.all(np.isfinite(kp)) and np.abs(kp[:, :2]).max() <= MAX_ABS_PIXEL):
            raise InputFormatError(
                f"people[{i}].pose_keypoints_2d has non-finite values or pixels beyond +-{MAX_ABS_PIXEL:g}", path)
        if (kp[:, 2] < 0).any() or (kp[:, 2] > 1.0 + 1e-6).any():
            raise InputFormatError(f"people[{i}].pose_keypoints_2d: confidences must lie in [0, 1]", path)
        if layout is not None and LAYOUTS[len(kp)][0] != layout:
            raise InputFormatError(f"people[{i}] is {LAYOUTS[len(kp)][0]} but people[0] is {layout}", path)
        layout = LAYOUTS[len(kp)][0]
        people.append(kp)
    if not people:
        return "none", np.zeros((0, 25, 3))
    return layout or "none", np.stack(people)


def choose_person(people: np.ndarray, box: Sequence[float] | None = None, min_confidence: float = 0.05) -> int | None:
    """The person to keep: nearest the centre of ``box`` if given, else the highest total confidence.

    Args:
        people: ``(P, K, 3)`` keypoints (x px, y px, confidence).
        box: ``(x0, y0, x1, y1)`` px of the wanted person; None: the most confident.
        min_confidence: keypoints at or below this are ignored.

    Returns:
        The index into ``people``, or None if nobody has a confident keypoint.
    """
    scores = []
    for kp in people:
        ok = kp[:, 2] > min_confidence
        if not ok.any():
            scores.append(np.inf)
        elif box is None:
            scores.append(-kp[ok, 2].sum())
        else:
            centre = (kp[ok, :2].min(axis=0) + kp[ok, :2].max(axis=0)) / 2
            scores.append(float(np.linalg.norm(centre - [(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])))
    if not scores or not np.isfinite(min(scores)):
        return None
    return int(np.argmin(scores))


def map_keypoints(keypoints: np.ndarray, layout: str, joint_names: Sequence[str], min_confidence: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """One person's OpenPose keypoints -> TC joints (:data:`KEYPOINT_MAP`; spine joints
    interpolated from Hips to Neck by :func:`spine_fractions`).

    Args:
        keypoints: ``(K, 3)`` (x px, y px, confidence).
        layout: ``"BODY_25"`` or ``"COCO_18"``.
        joint_names: the ``J`` TC21 joints wanted.
        min_confidence: keypoints at or below this count as missing.

    Returns:
        ``(pixels, confidence)``: ``(J, 2)`` px and ``(J,)`` (0: missing; an average of
        keypoints gets their lowest confidence).

    Raises:
        InputFormatError: a joint has no OpenPose mapping (not a TC21 joint).
    """
    names = BODY25 if layout == "BODY_25" else COCO18
    index = {n: i for i, n in enumerate(names)}
    ok = keypoints[:, 2] > min_confidence

    def lookup(alternatives: tuple[tuple[str, ...], ...]) -> tuple[np.ndarray, float]:
        for alt in alternatives:
            ids = [index[n] for n in alt if n in index]
            if len(ids) == len(alt) and ok[ids].all():
                return keypoints[ids, :2].mean(axis=0), float(keypoints[ids, 2].min())
        return np.zeros(2), 0.0

    px, conf = np.zeros((len(joint_names), 2)), np.zeros(len(joint_names))
    for j, name in enumerate(joint_names):
        if name in SPINE:
            (hip, ch), (neck, cn) = lookup(KEYPOINT_MAP["Hips"]), lookup(KEYPOINT_MAP["Neck"])
            if ch > 0 and cn > 0:
                px[j], conf[j] = hip + spine_fractions()[name] * (neck - hip), min(ch, cn)
        elif name in KEYPOINT_MAP:
            px[j], conf[j] = lookup(KEYPOINT_MAP[name])
        else:
            raise InputFormatError(f"joint {name!r} has no OpenPose mapping; use a TC21 joint set")
    return px, conf


def read_keypoints_file(path: str | Path, joint_set: str | Sequence[str] = "tc17", box: Sequence[float] | None = None,
                        min_confidence: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """One ``*_keypoints.json`` -> the chosen person (:func:`choose_person`) on the evaluation joints.

    Args:
        path: the OpenPose JSON file.
        joint_set: a set name (``"tc17"`` ...) or the TC21 joint names.
        box: ``(x0, y0, x1, y1)`` px of the person to keep; None: the most confident.
        min_confidence: keypoints at or below this count as missing.

    Returns:
        ``(pixels, confidence)``: ``(J, 2)`` px and ``(J,)``; all zero when nobody is detected.

    Raises:
        InputFormatError: the file is missing, not UTF-8, not valid JSON or not OpenPose
            output (:func:`parse_people`), naming the file (and line).
    """
    names = JOINT_SETS[joint_set] if isinstance(joint_set, str) else tuple(joint_set)
    path = Path(path)
    if not path.is_file():
        raise InputFormatError("OpenPose keypoint file not found", path)
    text = read_text(path, InputFormatError, "OpenPose JSON file")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputFormatError(f"not valid OpenPose JSON: {exc.msg} (column {exc.colno})", path, exc.lineno) from None
    except RecursionError:
        raise InputFormatError("not valid OpenPose JSON: nested too deeply", path) from None
    layout, people = parse_people(data, path)
    who = choose_person(people, box, min_confidence)
    if who is None:
        return np.zeros((len(names), 2)), np.zeros(len(names))
    return map_keypoints(people[who], layout, names, min_confidence)


def frame_number(path: Path) -> int:
    """The last number in a file name before ``_keypoints.json`` (``cam1_000000000042_keypoints.json`` -> 42).

    Args:
        path: the keypoint file.

    Returns:
        The frame number.

    Raises:
        InputFormatError: the name holds no number of at most 18 ASCII digits.
    """
    stem = path.name.removesuffix("_keypoints.json").removesuffix(".json")
    m = FRAME_NUMBER.search(stem)
    number = None if m is None else parse_count(m.group(1))
    if number is None:
        raise InputFormatError("cannot find a frame number (at most 18 ASCII digits) in the file name", path)
    return number


def read_keypoints_folder(folder: str | Path, joint_set: str | Sequence[str] = "tc17",
                          min_confidence: float = 0.05,
                          boxes: Mapping[int, Sequence[float]] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A camera's folder of per-frame OpenPose files, sorted by the frame number in the file names.

    Args:
        folder: the folder of ``*_keypoints.json``.
        joint_set: a set name or the TC21 joint names (``J``).
        min_confidence: keypoints at or below this count as missing.
        boxes: frame number -> the box ``(x0, y0, x1, y1)`` px of the person to keep in that
            frame (other frames: the most confident person).

    Returns:
        ``(frames, pixels, confidence)``: ``(T,)`` int, ``(T, J, 2)`` px, ``(T, J)``.

    Raises:
        InputFormatError: no files, a frame number in two files, or a malformed file.
    """
    folder = Path(folder)
    files = sorted(folder.glob("*_keypoints.json"), key=frame_number)
    if not files:
        raise InputFormatError("no *_keypoints.json files", folder)
    numbers = np.array([frame_number(f) for f in files])
    dup = numbers[1:][numbers[1:] == numbers[:-1]]
    if len(dup):
        raise InputFormatError(f"frame number {dup[0]} appears in more than one file", folder)
    boxes = boxes or {}
    read = [read_keypoints_file(f, joint_set, boxes.get(int(n)), min_confidence) for f, n in zip(files, numbers)]
    return numbers, np.stack([r[0] for r in read]), np.stack([r[1] for r in read])


def detections_from_keypoints(pixels: np.ndarray, confidence: np.ndarray, joint_set: str | Sequence[str] = "tc17",
                              sigma: float | np.ndarray | None = None) -> Detections2D:
    """Per-view keypoints of one frame -> :class:`Detections2D` (detected where confidence > 0).

    Args:
        pixels: ``(V, J, 2)`` (u, v) px.
        confidence: ``(V, J)`` in [0, 1] (0: missing).
        joint_set: a set name or the ``J`` joint names.
        sigma: belief width in px for :func:`~synthcap.vision.detector2d.belief_maps`
            (scalar or ``(V, J)``); None leaves it to the caller.

    Returns:
        The detections (confidence float32, no clutter, no simulation truth).
    """
    names = JOINT_SETS[joint_set] if isinstance(joint_set, str) else tuple(joint_set)
    confidence = np.asarray(confidence, dtype=np.float32)
    s = None if sigma is None else np.broadcast_to(np.asarray(sigma, np.float32), confidence.shape).copy()
    return Detections2D(tuple(names), np.asarray(pixels, dtype=np.float64), confidence, confidence > 0, s)


def read_views(folders: Sequence[str | Path], joint_set: str | Sequence[str] = "tc17",
               sigma: float | None = None) -> tuple[np.ndarray, list[Detections2D]]:
    """Read one OpenPose folder per camera and keep the frames present in every folder.

    Args:
        folders: the ``V`` folders, in camera order.
        joint_set: a set name or the ``J`` joint names.
        sigma: belief width, px, stored with the detections; None: none.

    Returns:
        ``(frames, detections)``: the common frame numbers ``(T,)`` and one
        :class:`Detections2D` (all views) per such frame.

    Raises:
        InputFormatError: a folder is empty or holds a malformed file.
    """
    per_view = [read_keypoints_folder(f, joint_set) for f in folders]
    common = per_view[0][0]
    for frames, _, _ in per_view[1:]:
        common = np.intersect1d(common, frames)
    out = []
    for t in common:
        rows = [int(np.searchsorted(frames, t)) for frames, _, _ in per_view]
        px = np.stack([pv[1][r] for pv, r in zip(per_view, rows)])
        conf = np.stack([pv[2][r] for pv, r in zip(per_view, rows)])
        out.append(detections_from_keypoints(px, conf, joint_set, sigma))
    return common, out
