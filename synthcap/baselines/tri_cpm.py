"""Tri-CPM on take files: re-simulated 2D detections, triangulated (paper 4.1), and the
root-relative joint stream the Tri-CPM-LSTM baseline reads.

Take files do not store detections, so they are *re-simulated* from each take's
ground-truth joints: :func:`~synthcap.vision.detector2d.simulate_detections` with the
detector the take was made with (default: the resolved detector table the take records,
``attrs["inputs"]["detector"]`` (:mod:`synthcap.data.provenance`), so a later change of a
shipped preset does not change the baseline of an existing take; a preset named in
:class:`TriCpmConfig` instead; ``openpose_like`` for a take without detector or a real take)
and, per frame, the Generator ``frame_rng(seed, "detector", t)`` of
:mod:`synthcap.random_streams` that the synthesizer drew from (seed: the take's, unless
given); a preset with errors that persist over frames also gets the take's
:class:`~synthcap.vision.detector_track.DetectorTrack`, drawn as the synthesizer draws it
(``take_rng(seed, "detector_track")``, the take's props from ``attrs["props"]``). When the take stores part labels, occlusion is decided from them
(the synthesizer's ``occlusion = "labels"`` mode, whose detections this reproduces exactly
for tc17); without labels no joint counts as occluded, so only the detector's random
misses, jitter, swaps and clutter apply.

Joints the detector has no keypoint for (the preset's ``absent`` ones: a real OpenPose has
no spine) are not triangulated. With ``fill_absent`` (the default) an absent spine joint is
put where the real OpenPose import puts it (:mod:`synthcap.vision.openpose`): on the line
from the triangulated Hips to the triangulated Neck at the default skeleton's fraction
(:func:`~synthcap.vision.openpose.spine_fractions`), so every joint of the set is estimated
and errs by what that rule misses; other absent joints, or all of them without
``fill_absent``, are NaN (left out of the MPJPE and counted in its coverage).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterator

import numpy as np

from synthcap.random_streams import frame_rng, take_rng
from synthcap.baselines.triangulation import TriangulationConfig, Triangulator, strongest_peaks
from synthcap.data.sample import Take, joint_indices
from synthcap.errors import ConfigError, InputFormatError
from synthcap.motion.joint_sets import JOINT_SETS
from synthcap.vision.detector2d import Detections2D, detector_joints, simulate_detections
from synthcap.vision.detector_config import DetectorConfig, config_from_dict, detector_preset
from synthcap.vision.detector_track import simulate_track
from synthcap.vision.openpose import spine_fractions

DEFAULT_DETECTOR = "openpose_like"
ROOT = "Hips"
HIP_PAIR = ("RightUpLeg", "LeftUpLeg")


@dataclass(frozen=True)
class TriCpmConfig:
    """joint_set: triangulated joints. detector: preset of the re-simulated detections
    (None: the take's own). seed: detector seed (None: the take's). triangulation: the
    error-rejecting DLT's parameters. fill_absent: absent spine joints on the Hips-Neck line
    (module docstring)."""

    joint_set: str = "tc17"
    detector: str | None = None
    seed: int | None = None
    triangulation: TriangulationConfig = TriangulationConfig()
    fill_absent: bool = True


def _detector_setup(take: Take, config: TriCpmConfig):
    spec = take.info.attrs.get("spec", {}) or {}
    seed = config.seed if config.seed is not None else take.info.attrs.get("seed", spec.get("seed"))
    if seed is None:
        raise InputFormatError(f"take {take.info.name!r} records no seed: give the detector seed explicitly")
    return take_detector(take, config), int(seed), tuple(take.info.attrs.get("segment_names", ()))


def take_detector(take: Take, config: TriCpmConfig) -> DetectorConfig:
    """The detector of the re-simulated detections.

    Args:
        take: the take.
        config: ``config.detector`` names a preset that replaces the take's own.

    Returns:
        ``config.detector``'s preset; else the detector table the synthetic take recorded
        (``attrs["inputs"]["detector"]``: the preset as the synthesizer used it); else (a
        take made without a detector, or a real take) the ``openpose_like`` preset.

    Raises:
        InputFormatError: a synthetic take made with a detector that records no detector
            table (made by an older synthcap), or whose table does not load.
    """
    if config.detector:
        return detector_preset(config.detector)
    attrs = take.info.attrs if isinstance(take.info.attrs, dict) else {}
    spec = attrs.get("spec") or {}
    if take.info.source != "synthetic" or spec.get("detector", "none") == "none":
        return detector_preset(DEFAULT_DETECTOR)
    table = (attrs.get("inputs") or {}).get("detector")
    if table is None:
        raise InputFormatError(f"take {take.info.name!r} records no detector table (made by an older synthcap): "
                               "generate it again, or name the detector preset (TriCpmConfig.detector)")
    try:
        return config_from_dict(table, f"take {take.info.name!r}: attrs['inputs']['detector']")
    except ConfigError as exc:
        raise InputFormatError(f"take {take.info.name!r}: its recorded detector table does not load: {exc}") from None


def take_detections(take: Take, config: TriCpmConfig) -> Iterator[Detections2D]:
    """The re-simulated 2D detections of every frame of ``take`` (see the module docstring).

    Args:
        take: the take (its cameras, ground-truth joints, seed, recorded detector, labels if stored).
        config: the joint set, detector override and seed override.

    Yields:
        One :class:`~synthcap.vision.detector2d.Detections2D` per frame, in order: pixels of
        the joints of ``config.joint_set`` that the detector has, per view; joints missing
        from the ground truth are never detected.

    Raises:
        InputFormatError: as :func:`take_detector`, or the take records no seed and none is given.
    """
    detector, seed, segments = _detector_setup(take, config)
    names = JOINT_SETS[config.joint_set]
    gt = np.asarray(take.joints)[:, joint_indices(config.joint_set)]
    present = np.isfinite(gt).all(-1)
    gt = np.where(present[..., None], gt, 0.0)
    kwargs = {"segment_names": segments} if segments else {}
    track = _take_track(take, detector, seed, gt, names)
    kept = [names.index(n) for n in detector_joints(detector, names)]
    for t in range(take.num_frames):
        labels = None if take.labels is None else np.asarray(take.labels[t])
        # Labels-only occlusion, as the synthesizer does it: a zero depth never passes the depth test.
        depth = None if labels is None else np.zeros(labels.shape, np.float32)
        det = simulate_detections(gt[t], take.info.cameras, detector, frame_rng(seed, "detector", t), labels, depth,
                                  names, track=None if track is None else track.frame(t), **kwargs)
        det.detected &= present[t, kept][None]
        det.confidence[~det.detected] = 0
        yield det


def _take_track(take: Take, detector, seed: int, gt: np.ndarray, names: tuple[str, ...]):
    """The take's detector track (None for a preset without persistent errors)."""
    if not detector.temporal:
        return None
    props = np.asarray(take.info.attrs.get("props") or np.zeros((0, 3)), np.float64).reshape(-1, 3)
    return simulate_track(detector, gt, names, take.info.cameras, take_rng(seed, "detector_track"),
                          float(take.info.fps), props)


def tri_cpm_predictions(take: Take, config: TriCpmConfig) -> np.ndarray:
    """Tri-CPM: the triangulated strongest peaks of :func:`take_detections`.

    Args:
        take: the take.
        config: the joint set, detector, seed, triangulation and ``fill_absent``.

    Returns:
        ``(T, J, 3)`` world joints, metres (NaN where not triangulated); joints the detector
        lacks filled or NaN as ``config.fill_absent`` says.

    Raises:
        InputFormatError: as :func:`take_detections`.
    """
    names = JOINT_SETS[config.joint_set]
    detector, _, _ = _detector_setup(take, config)
    kept = [names.index(n) for n in detector_joints(detector, names)]
    out = np.full((take.num_frames, len(names), 3), np.nan)
    peaks = [strongest_peaks(det) for det in take_detections(take, config)]
    if not peaks:
        return out
    pixels, conf = np.stack([p for p, _ in peaks], 1), np.stack([c for _, c in peaks], 1)
    out[:, kept] = Triangulator(take.info.cameras, config.triangulation)(pixels, conf).points
    return fill_absent_spine(out, names, kept) if config.fill_absent else out


def fill_absent_spine(points: np.ndarray, names: tuple[str, ...], kept: list[int]) -> np.ndarray:
    """Put the spine joints the detector lacks on the line from Hips to Neck.

    Args:
        points: ``(T, J, 3)`` triangulated joints (world m, NaN = missing) of the set ``names``.
        names: the joint set's names, in the order of ``points``' axis 1.
        kept: indices (into ``names``) of the joints the detector gives.

    Returns:
        A copy of ``points`` with every spine joint not in ``kept`` at its
        :func:`~synthcap.vision.openpose.spine_fractions` fraction from Hips to Neck (NaN where
        either end is); ``points`` itself when there is nothing to fill or no Hips / Neck.
    """
    fractions = spine_fractions()
    fill = [j for j, n in enumerate(names) if j not in kept and n in fractions]
    if not fill or "Hips" not in names or "Neck" not in names:
        return points
    hips, neck = points[:, names.index("Hips")], points[:, names.index("Neck")]
    out = points.copy()
    for j in fill:
        out[:, j] = hips + fractions[names[j]] * (neck - hips)
    return out


def stream_root(points: np.ndarray, joint_set: str) -> np.ndarray:
    """The ``(T, 3)`` root (world m) of Tri-CPM joints ``points`` ``(T, J, 3)`` of the set
    ``joint_set``: the triangulated Hips, else the mid-point of the two hip joints, else the
    last frame's root (causal; zeros before the first root). InputFormatError when the set
    has no Hips."""
    names = JOINT_SETS[joint_set]
    if ROOT not in names:
        raise InputFormatError(f"joint set {joint_set!r} has no {ROOT!r} root joint")
    root = points[:, names.index(ROOT)].copy()
    if all(n in names for n in HIP_PAIR):
        mid = 0.5 * (points[:, names.index(HIP_PAIR[0])] + points[:, names.index(HIP_PAIR[1])])
        missing = ~np.isfinite(root).all(-1)
        root[missing] = mid[missing]
    return _hold_last_valid(root)


def _hold_last_valid(x: np.ndarray) -> np.ndarray:
    """Points ``(T, K, 3)`` or ``(T, 3)``: a non-finite point takes the last finite value at
    its place (0 before any)."""
    single = x.ndim == 2
    x = x[:, None] if single else x
    ok = np.isfinite(x).all(-1)
    last = np.maximum.accumulate(np.where(ok, np.arange(len(x))[:, None], -1), axis=0)
    held = x[np.maximum(last, 0), np.arange(x.shape[1])[None]]
    held = np.where((last >= 0)[..., None], held, 0.0)
    return held[:, 0] if single else held


def tri_cpm_stream(points: np.ndarray, joint_set: str = "tc17") -> tuple[np.ndarray, np.ndarray]:
    """The Tri-CPM-LSTM input of Tri-CPM joints.

    Args:
        points: ``(T, J, 3)`` Tri-CPM joints of ``joint_set`` (world m, NaN = missing).
        joint_set: the set the joints are in (``tc17``, ``tc16``, ...).

    Returns:
        ``(features (T, J, 3), root (T, 3))``, metres: the joints made root-relative by
        :func:`stream_root`, a missing joint holding its last root-relative position (0
        before its first). Causal, so a stream frame by frame gives the same values.

    Raises:
        InputFormatError: ``points`` is not ``(T, J, 3)`` for the set, or the set has no Hips.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 3 or points.shape[1:] != (len(JOINT_SETS[joint_set]), 3):
        raise InputFormatError(f"Tri-CPM joints: expected (T, {len(JOINT_SETS[joint_set])}, 3), got {points.shape}")
    root = stream_root(points, joint_set)
    return _hold_last_valid(points - root[:, None]), root


__all__ = ["TriCpmConfig", "fill_absent_spine", "stream_root", "take_detections", "take_detector", "tri_cpm_predictions",
           "tri_cpm_stream"]
