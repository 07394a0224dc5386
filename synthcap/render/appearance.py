"""Clothing-like appearance of the humanoid: a colour and a fabric texture per body segment.

Segments are grouped into garments (skin, top, sleeves, trousers, shoes) by their name
(``synthcap.body.segments.SEGMENTS``); each garment gets a seeded random colour and one of
a few procedural fabric textures (plain, heather noise, stripes, plaid). The fabrics are
near-white textures added to the scene once (:func:`add_fabric_materials`); a garment's
colour tints its fabric through the geom colour, so a new appearance is applied to a
compiled model without recompiling (:func:`apply_appearance`). Colours are RGB in [0, 1].
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass
from typing import Any, Sequence

import mujoco
import numpy as np
from dm_control import mjcf

from synthcap.errors import ConfigError
from synthcap.render.plates import TextureSpec, png_bytes, texture_image

GARMENTS = ("skin", "top", "sleeves", "trousers", "shoes")
# Fabric textures, near white so the garment colour (geom rgba) sets the hue.
FABRICS: tuple[TextureSpec, ...] = (
    TextureSpec("plain", "noise", 64, (0.93, 0.93, 0.93), (1.0, 1.0, 1.0), 0.01, 16),
    TextureSpec("heather", "noise", 128, (0.70, 0.70, 0.70), (1.0, 1.0, 1.0), 0.06, 4),
    TextureSpec("stripes", "curtain", 128, (0.55, 0.55, 0.55), (1.0, 1.0, 1.0), 0.02, 16),
    TextureSpec("plaid", "tiles", 128, (1.0, 1.0, 1.0), (0.55, 0.55, 0.55), 0.02, 32, 6),
)
SKIN_TONES = np.array(
    [[0.96, 0.80, 0.69], [0.89, 0.67, 0.53], [0.78, 0.57, 0.42], [0.55, 0.38, 0.26], [0.36, 0.24, 0.16]]
)
TROUSER_COLOURS = np.array(
    [[0.17, 0.24, 0.40], [0.10, 0.10, 0.11], [0.62, 0.55, 0.40], [0.40, 0.40, 0.42], [0.25, 0.30, 0.20]]
)
SHOE_COLOURS = np.array([[0.08, 0.08, 0.08], [0.92, 0.92, 0.90], [0.35, 0.22, 0.12], [0.60, 0.10, 0.10]])


def garment_of(segment: str, long_sleeves: bool) -> str:
    """The garment covering a segment.

    Args:
        segment: an entry of :data:`synthcap.body.segments.SEGMENTS`.
        long_sleeves: forearms are covered by the sleeves (else skin).

    Returns:
        One of :data:`GARMENTS`.
    """
    if segment in ("head", "neck") or segment.endswith("hand"):
        return "skin"
    if segment.endswith("foot"):
        return "shoes"
    if segment == "pelvis" or segment.endswith(("thigh", "shin")):
        return "trousers"
    if segment.endswith("forearm"):
        return "sleeves" if long_sleeves else "skin"
    return "top"


@dataclass(frozen=True)
class Appearance:
    """Per segment colour and fabric: ``rgb (S, 3)`` in [0, 1], ``fabric (S,)`` index into FABRICS.

    Row ``k - 1`` belongs to part label ``k`` (``segment_names[k - 1]``).
    """

    segment_names: tuple[str, ...]
    rgb: np.ndarray
    fabric: np.ndarray


def _random_top_colour(rng: np.random.Generator) -> list[float]:
    hue, sat, val = rng.uniform(), rng.uniform(0.25, 0.85), rng.uniform(0.35, 0.95)
    return list(colorsys.hsv_to_rgb(hue, sat, val))


def random_appearance(segment_names: Sequence[str], seed: int | np.random.Generator) -> Appearance:
    """A seeded random outfit: same seed and segments give the same appearance.

    Args:
        segment_names: the humanoid's segments, row ``k - 1`` for part label ``k``.
        seed: an int seed or a Generator (drawn from).

    Returns:
        The appearance: ``rgb (S, 3)`` float64 in [0, 1], ``fabric (S,)`` int64 into
        :data:`FABRICS`.
    """
    rng = np.random.default_rng(seed)
    long_sleeves = bool(rng.uniform() < 0.5)
    colour = {
        "skin": SKIN_TONES[rng.integers(len(SKIN_TONES))],
        "top": np.asarray(_random_top_colour(rng)),
        "trousers": TROUSER_COLOURS[rng.integers(len(TROUSER_COLOURS))],
        "shoes": SHOE_COLOURS[rng.integers(len(SHOE_COLOURS))],
    }
    colour["sleeves"] = colour["top"]
    fabric = {"skin": 0, "shoes": 0, "top": int(rng.integers(len(FABRICS))), "trousers": int(rng.integers(2))}
    fabric["sleeves"] = fabric["top"]
    garments = [garment_of(s, long_sleeves) for s in segment_names]
    return Appearance(
        segment_names=tuple(segment_names),
        rgb=np.array([colour[g] for g in garments], dtype=np.float64),
        fabric=np.array([fabric[g] for g in garments], dtype=np.int64),
    )


def add_fabric_materials(mjcf_root: Any) -> None:
    """Add the :data:`FABRICS` textures and materials (named ``fabric_<name>``) to an mjcf model.

    Args:
        mjcf_root: the ``dm_control.mjcf.RootElement`` of the scene (modified; call once).
    """
    rng = np.random.default_rng(0)  # fabrics are fixed; the outfit randomises colour and choice
    for spec in FABRICS:
        png = mjcf.Asset(contents=png_bytes(texture_image(spec, rng)), extension=".png")
        mjcf_root.asset.add("texture", name=f"fabric_{spec.name}", type="cube", file=png)
        mjcf_root.asset.add(
            "material", name=f"fabric_{spec.name}", texture=f"fabric_{spec.name}", texuniform=True,
            specular=0.1, shininess=0.2,
        )


def apply_appearance(model: mujoco.MjModel, geom_labels: np.ndarray, appearance: Appearance) -> None:
    """Set the colour and fabric material of every humanoid geom of a compiled model, in place.

    Args:
        model: the compiled scene, built with :func:`add_fabric_materials`.
        geom_labels: ``(ngeom,)`` part labels (:func:`~synthcap.body.humanoid.geom_segment_labels`);
            geoms with label 0 are left alone.
        appearance: the outfit, one row per segment.

    Raises:
        ConfigError: the model has no fabric materials, or a geom label has no row in
            ``appearance``.
    """
    mat_ids = np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, f"fabric_{f.name}") for f in FABRICS]
    )
    if (mat_ids < 0).any():
        raise ConfigError("model has no fabric materials; build it with add_fabric_materials")
    human = np.flatnonzero(geom_labels > 0)
    seg = geom_labels[human] - 1
    if seg.max(initial=-1) >= len(appearance.segment_names):
        raise ConfigError(
            f"geom label {seg.max() + 1} has no entry in the appearance's {len(appearance.segment_names)} segments"
        )
    model.geom_rgba[human, :3] = appearance.rgb[seg]
    model.geom_rgba[human, 3] = 1.0
    model.geom_matid[human] = mat_ids[appearance.fabric[seg]]
