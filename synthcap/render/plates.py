"""Procedural background plates: the static set (floor, walls or far backdrop, lights) that a
camera sees behind the person.

A plate is described by a TOML file of generator parameters in ``sim_assets/plates/``
(``studio``: TotalCapture-like room; ``outdoor``: grass, paving, tree line, sky). The
textures are made here with seeded numpy noise and handed to MuJoCo as in-memory PNGs,
so the repository stores parameters only. World frame Z up, metres.

Every plate geom goes into :data:`BACKDROP_GROUP`, so the renderer can leave the set out
of the segmentation pass (it never occludes the person) and render it only once per
camera for the clean plate.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from synthcap import assets
from synthcap.errors import ConfigError
from synthcap.typed_config import bounded, from_table, one_of

# MuJoCo geom groups used by the scene (MjvOption.geomgroup toggles them per pass).
HUMAN_GROUP = 1
BACKDROP_GROUP = 2
PROP_GROUP = 3
TEXTURE_KINDS = ("noise", "tiles", "curtain")
MAX_NUMBER = 1e4  # metres, pixels, counts: nothing in a plate comes near it
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class TextureSpec:
    """A procedural texture: ``kind`` in TEXTURE_KINDS, colours as linear RGB in [0, 1],
    ``size`` texels a side, white noise of sd ``noise``, features every ``period`` texels."""

    name: str
    kind: str = one_of(TEXTURE_KINDS)
    size: int = bounded(lo=0, hi=MAX_NUMBER, exclusive=True)
    base: Vec3 = bounded(lo=-MAX_NUMBER, hi=MAX_NUMBER)
    accent: Vec3 = bounded(lo=-MAX_NUMBER, hi=MAX_NUMBER)
    noise: float = bounded(lo=-MAX_NUMBER, hi=MAX_NUMBER)
    period: int = bounded(lo=0, hi=MAX_NUMBER, exclusive=True)
    line_width: int = bounded(2, 0, MAX_NUMBER, exclusive=True)


@dataclass(frozen=True)
class PlaneSpec:
    """A ``[[geoms]]`` entry: a textured rectangle of half-extents ``size`` (m), centre ``pos``
    (world, m), normal ``zaxis`` and texture repeats ``texrepeat``."""

    name: str
    size: tuple[float, float] = bounded(lo=-MAX_NUMBER, hi=MAX_NUMBER)
    pos: Vec3 = bounded(lo=-MAX_NUMBER, hi=MAX_NUMBER)
    texture: str
    zaxis: Vec3 = bounded((0.0, 0.0, 1.0), -MAX_NUMBER, MAX_NUMBER)
    texrepeat: tuple[float, float] = bounded((1.0, 1.0), -MAX_NUMBER, MAX_NUMBER)


@dataclass(frozen=True)
class TreelineSpec:
    """``count`` boxes on a circle of ``radius`` (m), heights uniform in ``height`` (m), ``depth`` (m) deep."""

    texture: str
    count: int = bounded(lo=0, hi=MAX_NUMBER, exclusive=True)
    radius: float = bounded(lo=0.0, hi=MAX_NUMBER, exclusive=True)
    height: tuple[float, float] = bounded(lo=-MAX_NUMBER, hi=MAX_NUMBER)
    depth: float = bounded(lo=0.0, hi=MAX_NUMBER, exclusive=True)


@dataclass(frozen=True)
class LightSpec:
    """A ``[[lights]]`` entry: position and direction (world, m) and diffuse RGB."""

    pos: Vec3 = bounded(lo=-MAX_NUMBER, hi=MAX_NUMBER)
    dir: Vec3 = bounded(lo=-MAX_NUMBER, hi=MAX_NUMBER)
    diffuse: Vec3 = bounded(lo=-MAX_NUMBER, hi=MAX_NUMBER)
    directional: bool = False
    castshadow: bool = False


@dataclass(frozen=True)
class PlateSpec:
    """One plate, as read from its TOML file (see sim_assets/plates/*.toml)."""

    name: str
    textures: tuple[TextureSpec, ...] = ()
    geoms: tuple[PlaneSpec, ...] = ()
    lights: tuple[LightSpec, ...] = ()
    headlight_ambient: float = bounded(0.3, -MAX_NUMBER, MAX_NUMBER)
    headlight_diffuse: float = bounded(0.3, -MAX_NUMBER, MAX_NUMBER)
    treeline: TreelineSpec | None = None
    sky_top: Vec3 | None = bounded(None, -MAX_NUMBER, MAX_NUMBER)
    sky_bottom: Vec3 | None = bounded(None, -MAX_NUMBER, MAX_NUMBER)


def available_plates() -> list[str]:
    """Names of the plates shipped in sim_assets/plates."""
    return assets.shipped("plates")


def read_plate(name_or_path: str | Path) -> PlateSpec:
    """A shipped plate (``"studio"``, ``"outdoor"``) or a plate TOML file by path, through :func:`synthcap.assets.load`.

    Args:
        name_or_path: a shipped plate's name (:func:`available_plates`) or a path to a plate TOML file.

    Returns:
        The validated plate.

    Raises:
        ConfigError: naming the file and the key, for an unknown name or an invalid file.
    """
    return assets.load("plates", name_or_path)


def plate_from_table(data: dict[str, Any], path: Path) -> PlateSpec:
    """The :class:`PlateSpec` of a parsed plate TOML file (the ``"plates"`` parser of :mod:`synthcap.assets`).

    Args:
        data: the file's top-level table (``name`` defaults to the file stem).
        path: the file, named in messages.

    Returns:
        The plate.

    Raises:
        ConfigError: naming the file and the key, for a missing, unknown or out-of-range key,
            or a geom or tree line naming a texture the file does not define.
    """
    plate = from_table(PlateSpec, data, str(path))
    names = sorted(t.name for t in plate.textures)
    users = [(f"geoms[{i}]", g.texture) for i, g in enumerate(plate.geoms)]
    users += [("treeline", plate.treeline.texture)] if plate.treeline is not None else []
    for where, texture in users:
        if texture not in names:
            raise ConfigError(f"{path}: {where}.texture {texture!r} is not one of the textures {names}")
    return plate


def _value_noise(rng: np.random.Generator, size: int, period: int) -> np.ndarray:
    """Tileable multi-octave value noise in [0, 1], ``(size, size)``; coarsest cell ``period`` texels."""
    total = np.zeros((size, size), np.float32)
    weight = 0.0
    cells, amp = max(size // period, 1), 1.0
    while cells <= size:
        grid = rng.random((cells, cells), dtype=np.float32)
        # Wrap one cell so the cubic upsampling tiles seamlessly.
        wrapped = np.pad(grid, 2, mode="wrap")
        scale = size / cells
        up = cv2.resize(wrapped, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
        off = int(round(2 * scale))
        total += amp * up[off : off + size, off : off + size]
        weight += amp
        cells, amp = cells * 2, amp * 0.5
    return np.clip(total / weight, 0.0, 1.0)


def texture_image(spec: TextureSpec, rng: np.random.Generator) -> np.ndarray:
    """The texture ``spec`` as ``(size, size, 3)`` uint8 RGB (``base``/``accent`` colours in [0, 1]
    scaled to 0-255), its noise drawn from ``rng`` (same seed, same image)."""
    n = spec.size
    base, accent = np.asarray(spec.base, np.float32), np.asarray(spec.accent, np.float32)
    if spec.kind == "noise":
        mix = _value_noise(rng, n, spec.period)[..., None]
    elif spec.kind == "tiles":
        coord = np.arange(n)
        line = (coord % spec.period) < spec.line_width
        mix = (line[:, None] | line[None, :]).astype(np.float32)[..., None]
        mix = mix + 0.25 * (_value_noise(rng, n, spec.period)[..., None] - 0.5)
    else:  # curtain: vertical folds
        phase = 2 * np.pi * np.arange(n) / spec.period
        folds = 0.5 + 0.5 * np.sin(phase + 0.6 * np.sin(phase / 3.0))
        mix = np.broadcast_to(folds[None, :, None], (n, n, 1)).astype(np.float32)
    rgb = base + (accent - base) * np.clip(mix, 0.0, 1.0)
    rgb = rgb + spec.noise * rng.standard_normal((n, n, 1), dtype=np.float32)
    return (np.clip(rgb, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def png_bytes(rgb: np.ndarray) -> bytes:
    """PNG file contents of ``rgb``, an ``(H, W, 3)`` uint8 RGB image (RuntimeError if OpenCV cannot encode it)."""
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(rgb[..., ::-1]))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buf.tobytes()


def add_plate(mjcf_root: Any, spec: PlateSpec, seed: int = 0) -> None:
    """Add the plate's textures, materials, geoms and lights to a dm_control mjcf model.

    ``seed`` drives the procedural textures and the tree-line heights.

    Args:
        mjcf_root: the ``dm_control.mjcf`` root element, changed in place: ``plate_*`` assets
            and world-body geoms (render group ``BACKDROP_GROUP``, no collisions) and lights, its
            headlight, and a gradient skybox if the plate sets both sky colours.
        spec: the plate (world Z up, metres).
        seed: the seed of the generator of the textures and tree heights.
    """
    from dm_control import mjcf

    rng = np.random.default_rng(seed)
    for tex in spec.textures:
        png = mjcf.Asset(contents=png_bytes(texture_image(tex, rng)), extension=".png")
        mjcf_root.asset.add("texture", name=f"plate_{tex.name}", type="2d", file=png)
        mjcf_root.asset.add("texture", name=f"plate_{tex.name}_cube", type="cube", file=png)
    for p in spec.geoms:
        mat = mjcf_root.asset.add(
            "material", name=f"plate_{p.name}", texture=f"plate_{p.texture}", texrepeat=list(p.texrepeat),
            specular=0.05, shininess=0.1,
        )
        mjcf_root.worldbody.add(
            "geom", name=f"plate_{p.name}", type="plane", size=[*p.size, 1.0], pos=list(p.pos),
            xyaxes=_plane_axes(p.zaxis), material=mat, group=BACKDROP_GROUP, contype=0, conaffinity=0,
        )
    if spec.treeline is not None:
        _add_treeline(mjcf_root, spec.treeline, rng)
    for i, li in enumerate(spec.lights):
        mjcf_root.worldbody.add(
            "light", name=f"plate_light{i}", pos=list(li.pos), dir=list(li.dir), diffuse=list(li.diffuse),
            directional=li.directional, castshadow=li.castshadow,
        )
    headlight = mjcf_root.visual.headlight
    headlight.ambient = [spec.headlight_ambient] * 3
    headlight.diffuse = [spec.headlight_diffuse] * 3
    if spec.sky_top is not None and spec.sky_bottom is not None:
        mjcf_root.asset.add(
            "texture", name="plate_sky", type="skybox", builtin="gradient", rgb1=list(spec.sky_top),
            rgb2=list(spec.sky_bottom), width=256, height=256,
        )


def _plane_axes(normal: tuple[float, float, float]) -> list[float]:
    """``xyaxes`` of a plane with this normal: x horizontal, y = normal x x (up on walls)."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    x = np.cross([0.0, 0.0, 1.0], n)
    x = np.array([1.0, 0.0, 0.0]) if np.linalg.norm(x) < 1e-9 else x / np.linalg.norm(x)
    return [*x, *np.cross(n, x)]


def _add_treeline(mjcf_root: Any, tl: TreelineSpec, rng: np.random.Generator) -> None:
    mat = mjcf_root.asset.add("material", name="plate_treeline", texture=f"plate_{tl.texture}_cube", texuniform=True)
    azimuth = np.arange(tl.count) * 2 * np.pi / tl.count
    heights = rng.uniform(tl.height[0], tl.height[1], tl.count)
    half_width = tl.radius * np.tan(np.pi / tl.count) * 1.05
    for i, (a, h) in enumerate(zip(azimuth, heights)):
        mjcf_root.worldbody.add(
            "geom", name=f"plate_tree{i}", type="box", size=[tl.depth / 2, half_width, h / 2],
            pos=[tl.radius * np.cos(a), tl.radius * np.sin(a), h / 2], euler=[0, 0, float(a)],
            material=mat, group=BACKDROP_GROUP, contype=0, conaffinity=0,
        )
