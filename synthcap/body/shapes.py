"""Body-shape descriptions: how wide each body segment of the humanoid is.

A :class:`BodyShape` holds girths only. The height of the body comes from the skeleton:
the humanoid builder multiplies every size by the layout pose's height / ``reference_height``,
so a shape keeps its proportions on any rig. To make a body of a given height, scale the
skeleton (:func:`scale_to_height`, :func:`fit_skeleton`).

All sizes are metres, for a person ``reference_height`` metres tall. "width" is half the
left-right extent, "depth" half the front-back extent, "height" half the extent along the
segment's long axis; ``*_radius`` are capsule radii; ``hand_length`` is a full length.
Presets live in ``sim_assets/bodies/<name>.toml``. Limits: heights from :data:`MIN_HEIGHT_M`
to :data:`MAX_HEIGHT_M`; every size positive and at most :data:`MAX_SIZE_RATIO` of
``reference_height`` (half a body height for a half-width: no real segment comes close).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from synthcap import assets
from synthcap.errors import ConfigError
from synthcap.motion.procedural.anthropometry import standing_height
from synthcap.motion.skeleton import Skeleton
from synthcap.typed_config import from_table

PRESETS: tuple[str, ...] = ("male", "female", "child", "heavy")  # the shipped shapes documented in the README
MIN_HEIGHT_M, MAX_HEIGHT_M = 0.3, 3.0
MAX_SIZE_RATIO = 0.5


@dataclass(frozen=True)
class BodyShape:
    """Girths of the humanoid's segments (metres at ``reference_height``; see module doc)."""

    name: str
    reference_height: float
    suggested_height: float
    pelvis_width: float
    pelvis_depth: float
    pelvis_height: float
    waist_width: float
    waist_depth: float
    chest_width: float
    chest_depth: float
    shoulder_radius: float
    neck_radius: float
    head_width: float
    head_depth: float
    head_height: float
    upper_arm_radius: float
    forearm_radius: float
    hand_length: float
    hand_width: float
    hand_thickness: float
    finger_radius: float
    thigh_radius: float
    shin_radius: float
    foot_width: float
    foot_height: float

    def __post_init__(self) -> None:
        for f in ("reference_height", "suggested_height"):
            value = getattr(self, f)
            if not MIN_HEIGHT_M <= value <= MAX_HEIGHT_M:
                raise ConfigError(f"body shape {self.name!r}: {f} must lie in [{MIN_HEIGHT_M}, {MAX_HEIGHT_M}] metres, "
                                  f"got {value!r}")
        top = MAX_SIZE_RATIO * self.reference_height
        for f in size_fields():
            value = getattr(self, f)
            if not 0 < value <= top:
                raise ConfigError(f"body shape {self.name!r}: {f} must lie in (0, {top:g}] metres "
                                  f"({MAX_SIZE_RATIO} x reference_height), got {value!r}")

    def scale_for(self, height: float) -> float:
        """Factor turning this shape's sizes into metres on a body ``height`` metres tall."""
        if not height > 0:
            raise ConfigError(f"body height must be positive to size body shape {self.name!r}, got {height!r}")
        return height / self.reference_height


def size_fields() -> tuple[str, ...]:
    """Names of the girth fields (every float field except the two heights)."""
    skip = {"name", "reference_height", "suggested_height"}
    return tuple(f.name for f in dataclasses.fields(BodyShape) if f.name not in skip)


def load_body_shape(name_or_path: str | Path) -> BodyShape:
    """A shipped body shape or a user TOML file, through :func:`synthcap.assets.load`.

    Args:
        name_or_path: a shipped name (``"male"``, ``"female"``, ``"child"``, ``"heavy"``, or any
            other file in ``sim_assets/bodies``) or a path to a TOML file with every size field
            of :class:`BodyShape` (metres; ``name`` defaults to the file stem).

    Returns:
        The validated shape.

    Raises:
        ConfigError: naming the file and the key, for an unknown name or an invalid file.
    """
    return assets.load("bodies", name_or_path)


def shape_from_table(data: dict[str, Any], path: Path) -> BodyShape:
    """The :class:`BodyShape` of a parsed body TOML file (the ``"bodies"`` parser of :mod:`synthcap.assets`).

    Args:
        data: the file's top-level table: every field of :class:`BodyShape` (``name`` optional).
        path: the file, named in messages and giving the default ``name``.

    Returns:
        The validated shape.

    Raises:
        ConfigError: naming the file and the key, for a missing, unknown or out-of-range key.
    """
    return from_table(BodyShape, data, str(path))


def random_body_shape(base: BodyShape, rng: np.random.Generator, girth_sd: float = 0.08) -> BodyShape:
    """``base`` with seeded random girths: one overall factor and one per field, log-normal.

    The overall factor has log-sd ``girth_sd``, the per-field ones ``girth_sd / 2``;
    factors are clipped to [0.6, 1.6] so a body never degenerates. Heights are unchanged
    (vary height with :func:`random_height` and :func:`scale_to_height`).

    Args:
        base: the shape whose size fields (:func:`size_fields`, metres) are scaled.
        rng: the generator (the overall draw first, then one per field).
        girth_sd: log-space standard deviation of the overall factor.

    Returns:
        A new shape named ``<base.name>~random``.

    Raises:
        ConfigError: a scaled girth exceeds the :class:`BodyShape` bound (``MAX_SIZE_RATIO`` x
            ``reference_height``).
    """
    fields = size_fields()
    overall = rng.normal(0.0, girth_sd)
    each = rng.normal(0.0, girth_sd / 2.0, size=len(fields))
    factors = np.clip(np.exp(overall + each), 0.6, 1.6)
    changes = {f: getattr(base, f) * float(k) for f, k in zip(fields, factors)}
    return dataclasses.replace(base, name=f"{base.name}~random", **changes)


def random_height(base: BodyShape, rng: np.random.Generator, height_sd: float = 0.04) -> float:
    """A random standing height (metres): the suggested height of ``base`` times a log-normal factor of
    log-sd ``height_sd`` drawn from ``rng`` (one normal draw)."""
    return float(base.suggested_height * np.exp(rng.normal(0.0, height_sd)))


def scale_to_height(skeleton: Skeleton, height: float) -> Skeleton:
    """``skeleton`` uniformly scaled so that its stature is ``height`` metres
    (:func:`~synthcap.motion.procedural.anthropometry.standing_height`: standing in the
    canonical T-pose, so rigs whose rest pose is no pose, like the Bandai-Namco BVH's, scale
    right too)."""
    if not height > 0:
        raise ConfigError(f"target height must be positive metres, got {height!r}")
    h = standing_height(skeleton)
    if not h > 0:
        raise ConfigError("skeleton has zero standing height; cannot scale it to a height")
    return skeleton.scaled(height / h)


def fit_skeleton(skeleton: Skeleton, shape: BodyShape) -> Skeleton:
    """``skeleton`` scaled (:func:`scale_to_height`) to ``shape``'s suggested height (e.g. child-sized
    for ``"child"``); ConfigError if the skeleton has zero standing height."""
    return scale_to_height(skeleton, shape.suggested_height)
