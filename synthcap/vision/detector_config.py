"""The simulated 2D detector's parameters: typed dataclasses and the TOML presets in
``sim_assets/detectors/<name>.toml`` (``perfect``, ``openpose_like``, ``noisy``, ``realistic``).

A preset file's keys mirror :class:`DetectorConfig` (top-level keys: the per-frame
mechanisms; one table per temporal mechanism: ``[offsets]``, ``[drift]``, ``[swaps]``,
``[bursts]``, ``[lures]``); missing keys take the defaults (mechanism off), unknown keys,
wrong types and values out of range raise :class:`~synthcap.errors.ConfigError` naming the
file and the dotted key. What each mechanism does and why a real detector has it:
:mod:`synthcap.vision.detector2d` (per frame) and :mod:`synthcap.vision.detector_track`
(over frames). Units: lengths marked "sizes" are multiples of the joint's
``JOINT_SIZE_M`` (about the radius of the body part around it), turned into pixels by
``f / depth``; offsets are millimetres; times are seconds or frames as named.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from synthcap import assets
from synthcap.errors import ConfigError
from synthcap.motion.joint_sets import TC21
from synthcap.typed_config import bounded, from_table

Vec3 = tuple[float, float, float]
ZERO3: Vec3 = (0.0, 0.0, 0.0)
# The keypoint kind of every TC21 joint (offsets are given per kind, mirrored left/right).
JOINT_KIND: dict[str, str] = {
    "Hips": "pelvis", "Spine": "spine", "Spine1": "spine", "Spine2": "spine", "Spine3": "spine",
    "Neck": "neck", "Head": "head",
    **{f"{s}{part}": kind for s in ("Right", "Left") for part, kind in (
        ("Shoulder", "clavicle"), ("Arm", "shoulder"), ("ForeArm", "elbow"), ("Hand", "wrist"),
        ("UpLeg", "hip"), ("Leg", "knee"), ("Foot", "ankle"))},
}  # fmt: skip
ALONG_BONE_ONLY = ("elbow", "wrist")  # their twist is unknown from joint centres (detector_track)


def _check_bounds(obj: object, prefix: str) -> None:
    """The ``bounded`` ranges of a dataclass built directly (scripts, tests): the checks a
    TOML file gets from :func:`~synthcap.typed_config.from_table`."""
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        lo, hi = f.metadata.get("min"), f.metadata.get("max")
        for v in value if isinstance(value, tuple) else (value,):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                continue
            if not ((lo is None or v > lo or (v == lo and not f.metadata.get("exclusive"))) and (hi is None or v <= hi)):
                raise ConfigError(f"{prefix}{f.name} must lie in [{lo}, {hi}], got {value!r}")


@dataclass(frozen=True)
class KeypointOffsets:
    """Systematic offsets of the detector's keypoints from the mocap joint centres, mm, per
    keypoint kind as ``(out, forward, up)`` in the joint's body frame
    (:func:`synthcap.vision.detector_track.body_frames`: out = away from the body's midline,
    mirrored for the two sides; forward = the way the trunk faces; up = towards the
    proximal joint). ``elbow`` and ``wrist`` take the ``up`` value only (along the bone).
    ``performer_sd``: mm, per take and component, the spread between performers (body shape
    and clothing move the visible landmark the labels were placed on)."""

    pelvis: Vec3 = ZERO3
    spine: Vec3 = ZERO3
    neck: Vec3 = ZERO3
    head: Vec3 = ZERO3
    clavicle: Vec3 = ZERO3
    shoulder: Vec3 = ZERO3
    elbow: Vec3 = ZERO3
    wrist: Vec3 = ZERO3
    hip: Vec3 = ZERO3
    knee: Vec3 = ZERO3
    ankle: Vec3 = ZERO3
    performer_sd: float = bounded(0.0, 0.0, 100.0)

    def __post_init__(self) -> None:
        _check_bounds(self, "offsets.")
        for kind in self.kinds():
            vec = getattr(self, kind)
            if not all(abs(x) <= 200.0 for x in vec):
                raise ConfigError(f"offsets.{kind} must be within 200 mm per component, got {list(vec)}")
            if kind in ALONG_BONE_ONLY and (vec[0] or vec[1]):
                raise ConfigError(f"offsets.{kind}: only the along-bone (third) component is used for {kind}s "
                                  f"(their twist is not known from joint centres); give [0, 0, up], got {list(vec)}")

    @staticmethod
    def kinds() -> tuple[str, ...]:
        """The joint kinds with an offset field (``"pelvis"`` ... ``"ankle"``), in field order."""
        return tuple(f.name for f in dataclasses.fields(KeypointOffsets) if f.name != "performer_sd")

    @property
    def active(self) -> bool:
        """True if any offset is non-zero or ``performer_sd`` > 0 (the offsets change detections)."""
        return self.performer_sd > 0 or any(any(getattr(self, k)) for k in self.kinds())


@dataclass(frozen=True)
class DriftConfig:
    """Temporally correlated localisation error: an Ornstein-Uhlenbeck process per view,
    joint and image axis with stationary sd ``sd`` (sizes) and correlation time
    ``correlation_time`` (s)."""

    sd: float = bounded(0.0, 0.0, 10.0)
    correlation_time: float = bounded(0.3, 0.0, 60.0, exclusive=True)

    def __post_init__(self) -> None:
        _check_bounds(self, "drift.")


@dataclass(frozen=True)
class SwapConfig:
    """Persistent left/right swaps: a two-state Markov chain per view and limb pair (arms,
    legs). ``onset``: per-frame probability that a swap starts when the view sees the
    performer from the front; ``back_factor``: its multiplier when the view sees the back
    (blended by the cosine of the facing angle); ``mean_frames``: mean length of a swap."""

    onset: float = bounded(0.0, 0.0, 1.0)
    back_factor: float = bounded(1.0, 0.0, 100.0)
    mean_frames: float = bounded(1.0, 1.0, 1e6)

    def __post_init__(self) -> None:
        _check_bounds(self, "swaps.")


@dataclass(frozen=True)
class BurstConfig:
    """Missed bursts. Random: two-state Markov chains in which a whole view loses the person
    (``view_onset`` per frame, mean ``view_mean_frames``) or one joint is lost
    (``joint_onset``, ``joint_mean_frames``). Under occlusion: the draw that decides whether
    an occluded joint is missed (with ``miss_occluded``) is a uniform made from an OU
    process of correlation time ``occlusion_correlation_time`` (s), so a joint hidden for a
    while is missed, or found, for a while rather than flickering frame by frame."""

    view_onset: float = bounded(0.0, 0.0, 1.0)
    view_mean_frames: float = bounded(1.0, 1.0, 1e6)
    joint_onset: float = bounded(0.0, 0.0, 1.0)
    joint_mean_frames: float = bounded(1.0, 1.0, 1e6)
    occlusion_correlation_time: float = bounded(0.0, 0.0, 60.0)

    def __post_init__(self) -> None:
        _check_bounds(self, "bursts.")


@dataclass(frozen=True)
class LureConfig:
    """False detections of a limb on a prop or on clutter: per view and joint of ``joints``
    (TC21 names) a two-state Markov chain (``onset`` per frame, ``mean_frames``); during an
    event the joint's keypoint sits on a fixed scene point: the nearest prop (within
    ``prop_reach`` m of the joint when the event starts), else a clutter point
    ``distance`` m (uniform range) from the joint at the start, at the joint's height;
    its confidence is drawn once per event from ``confidence``."""

    onset: float = bounded(0.0, 0.0, 1.0)
    mean_frames: float = bounded(1.0, 1.0, 1e6)
    joints: tuple[str, ...] = ("RightHand", "LeftHand", "RightFoot", "LeftFoot")
    distance: tuple[float, float] = bounded((0.2, 0.6), 0.0, 10.0)
    prop_reach: float = bounded(1.5, 0.0, 20.0)
    confidence: tuple[float, float] = bounded((0.5, 0.9), 0.0, 1.0)

    def __post_init__(self) -> None:
        _check_bounds(self, "lures.")
        unknown = sorted(set(self.joints) - set(TC21))
        if unknown:
            raise ConfigError(f"lures.joints: unknown joints {unknown}; choose TC21 names")
        for key in ("distance", "confidence"):
            lo, hi = getattr(self, key)
            if lo > hi:
                raise ConfigError(f"lures.{key} must be [lo, hi] with lo <= hi, got {[lo, hi]}")


@dataclass(frozen=True)
class DetectorConfig:
    """Corruption parameters of the simulated detector.

    Per frame (:func:`synthcap.vision.detector2d.simulate_detections`): ``sigma_scale``
    (belief width, sizes), ``jitter`` (white localisation error, sizes), ``swap_probability``
    (independent per-frame swaps), ``miss_occluded`` / ``miss_visible`` (miss probability of
    occluded / visible joints), ``depth_tolerance`` (m) and ``patch_radius`` (px) of the
    occlusion test, ``occluded_error`` (extra white error of occluded joints that are still
    reported, sizes), ``false_detections`` (Poisson mean of clutter peaks per view) with
    ``false_confidence``, ``confidence`` / ``confidence_sd`` and ``confidence_error_correlation``
    (Pearson correlation of a detection's confidence with minus its random error),
    ``absent`` (TC21 joints the detector has no keypoint for). Over frames
    (:mod:`synthcap.vision.detector_track`): ``offsets``, ``drift``, ``swaps``, ``bursts``, ``lures``.
    """

    name: str = "perfect"
    sigma_scale: float = bounded(1.0, 0.0, 100.0)
    jitter: float = bounded(0.0, 0.0, 100.0)
    swap_probability: float = bounded(0.0, 0.0, 1.0)
    miss_occluded: float = bounded(0.0, 0.0, 1.0)
    miss_visible: float = bounded(0.0, 0.0, 1.0)
    depth_tolerance: float = bounded(0.15, 0.0, 10.0)
    patch_radius: int = bounded(1, 0, 20)
    occluded_error: float = bounded(0.0, 0.0, 100.0)
    false_detections: float = bounded(0.0, 0.0, 1000.0)
    false_confidence: tuple[float, float] = bounded((0.05, 0.3), 0.0, 1.0)
    confidence: float = bounded(1.0, 0.0, 1.0)
    confidence_sd: float = bounded(0.0, 0.0, 10.0)
    confidence_error_correlation: float = bounded(0.0, -1.0, 1.0)
    absent: tuple[str, ...] = ()
    offsets: KeypointOffsets = KeypointOffsets()
    drift: DriftConfig = DriftConfig()
    swaps: SwapConfig = SwapConfig()
    bursts: BurstConfig = BurstConfig()
    lures: LureConfig = LureConfig()

    def __post_init__(self) -> None:
        _check_bounds(self, "DetectorConfig.")
        lo, hi = self.false_confidence
        if lo > hi:
            raise ConfigError(f"DetectorConfig.false_confidence must be [lo, hi] in [0, 1], got {self.false_confidence}")
        unknown = sorted(set(self.absent) - set(TC21))
        if unknown:
            raise ConfigError(f"DetectorConfig.absent: unknown joints {unknown}; choose TC21 names")

    @property
    def temporal(self) -> bool:
        """Whether any mechanism carries state over frames (then a :class:`DetectorTrack` is needed)."""
        return bool(self.offsets.active or self.drift.sd > 0 or self.swaps.onset > 0 or self.bursts.view_onset > 0
                    or self.bursts.joint_onset > 0 or self.bursts.occlusion_correlation_time > 0 or self.lures.onset > 0)


def detector_preset_names() -> list[str]:
    """Names of the presets shipped in ``sim_assets/detectors``."""
    return assets.shipped("detectors")


def config_from_dict(data: dict, where: str = "detector config") -> DetectorConfig:
    """A :class:`DetectorConfig` from nested tables (as TOML gives them), every key validated.

    Args:
        data: tables mirroring :class:`DetectorConfig`; missing keys take the defaults (off).
        where: the place named in messages (a file name).

    Returns:
        The config.

    Raises:
        ConfigError: naming ``where`` and the dotted key, for an unknown key or a bad value.
    """
    return from_table(DetectorConfig, data, where)


def preset_from_table(data: dict[str, Any], path: Path) -> DetectorConfig:
    """The ``"detectors"`` parser of :mod:`synthcap.assets`: :func:`config_from_dict` with
    ``name`` already defaulted to the file stem by :func:`synthcap.assets.load`.

    Args:
        data: the file's parsed top-level table.
        path: the file, named in messages and giving the default ``name``.

    Returns:
        The validated config.

    Raises:
        ConfigError: naming the file and the dotted key, for an unknown key or a bad value.
    """
    return config_from_dict(data, str(path))


def load_detector_config(name_or_path: str | Path) -> DetectorConfig:
    """A shipped preset (``"perfect"``, ``"openpose_like"``, ``"noisy"``, ``"realistic"``) or a
    detector TOML file by path, through :func:`synthcap.assets.load` (``name``: the file stem).

    Args:
        name_or_path: a shipped preset's name (:func:`detector_preset_names`) or a path to a
            detector TOML file.

    Returns:
        The validated config.

    Raises:
        ConfigError: naming the file and the dotted key, for an unknown name or an invalid file.
    """
    return assets.load("detectors", name_or_path)


class _Presets(Mapping):
    """The shipped presets by name, each file read on first use."""

    def __init__(self) -> None:
        self._cache: dict[str, DetectorConfig] = {}

    def __getitem__(self, name: str) -> DetectorConfig:
        if name not in self._cache:
            if name not in detector_preset_names():
                raise KeyError(name)
            self._cache[name] = load_detector_config(name)
        return self._cache[name]

    def __iter__(self) -> Iterator[str]:
        return iter(detector_preset_names())

    def __len__(self) -> int:
        return len(detector_preset_names())


DETECTOR_PRESETS: Mapping[str, DetectorConfig] = _Presets()


def detector_preset(name: str | Path) -> DetectorConfig:
    """:func:`load_detector_config` of ``name`` (a shipped preset's name or a file path); a
    shipped preset is read once and cached (:data:`DETECTOR_PRESETS`). ConfigError as there."""
    if isinstance(name, str) and name in DETECTOR_PRESETS:
        return DETECTOR_PRESETS[name]
    return load_detector_config(name)


__all__ = ["BurstConfig", "DETECTOR_PRESETS", "DetectorConfig", "DriftConfig", "JOINT_KIND", "KeypointOffsets",
           "LureConfig", "SwapConfig", "config_from_dict", "detector_preset", "detector_preset_names",
           "load_detector_config"]
