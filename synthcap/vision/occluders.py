"""Occluders: static props (boxes, poles, a table, a person-sized capsule figure) placed in
the capture volume so that they hide the performer in some views.

Props are :class:`synthcap.render.scene.Prop` objects for ``SceneConfig.props``. What the
mattes make of them:

- the renderer's *ideal* matte counts only the humanoid, so a prop's pixels are background
  and the person behind it is cut away (the prop occludes the matte);
- a prop that stood there when the clean plate was taken is *in the plate*, so background
  subtraction does not see it either: background in both mattes;
- a prop added *after* the plate was taken (a chair moved in, a second person walking by)
  is foreground for background subtraction but not in the ideal matte. Simulate it by
  subtracting against the plates of the scene without it: :func:`clean_plates_without`.

World frame Z up, metres; props stand on the floor (z = 0).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np

from synthcap.body.humanoid import Humanoid
from synthcap.cameras.model import Camera
from synthcap.errors import ConfigError
from synthcap.render.renderer import MultiViewRenderer, RenderConfig
from synthcap.render.scene import Prop, SceneConfig, build_scene

OCCLUDER_KINDS = ("box", "pole", "table", "person")


@dataclass(frozen=True)
class OccluderConfig:
    """Random placement of ``count`` props of ``kinds`` on the floor area ``centre +- half_size``
    (x, y, m), none within ``clearance`` m of the performer's ground track."""

    count: int = 3
    kinds: tuple[str, ...] = OCCLUDER_KINDS
    centre: tuple[float, float] = (0.0, 0.0)
    half_size: tuple[float, float] = (3.0, 1.8)
    clearance: float = 0.7
    max_tries: int = 200

    def __post_init__(self) -> None:
        bad = set(self.kinds) - set(OCCLUDER_KINDS)
        if bad or not self.kinds:
            raise ConfigError(f"OccluderConfig.kinds: unknown {sorted(bad)}; choose from {OCCLUDER_KINDS}")
        if self.count < 0 or self.clearance < 0:
            raise ConfigError("OccluderConfig.count and clearance must be >= 0")


def _random_colour(rng: np.random.Generator) -> tuple[float, float, float, float]:
    return (*(float(c) for c in rng.uniform(0.15, 0.85, 3)), 1.0)


def box_prop(name: str, xy: Sequence[float], size: Sequence[float], yaw: float = 0.0, rgba=(0.55, 0.4, 0.3, 1.0)) -> tuple[Prop, ...]:
    """A box standing on the floor.

    Args:
        name: the prop's name (unique in the scene).
        xy: ``(2,)`` world x, y of its centre, metres.
        size: ``(3,)`` half-extents x, y, z, metres (it stands ``2 size[2]`` tall).
        yaw: rotation about world Z, radians.
        rgba: colour, each in [0, 1].

    Returns:
        One :class:`Prop`.
    """
    return (Prop(name, "box", tuple(map(float, size)), (float(xy[0]), float(xy[1]), float(size[2])), tuple(rgba), (0.0, 0.0, yaw)),)


def pole_prop(name: str, xy: Sequence[float], radius: float = 0.06, height: float = 2.2, rgba=(0.7, 0.7, 0.72, 1.0)) -> tuple[Prop, ...]:
    """A vertical cylinder (pole, pillar) standing on the floor.

    Args:
        name: the prop's name.
        xy: ``(2,)`` world x, y of its axis, metres.
        radius: metres.
        height: metres.
        rgba: colour, each in [0, 1].

    Returns:
        One :class:`Prop`.
    """
    return (Prop(name, "cylinder", (radius, height / 2), (float(xy[0]), float(xy[1]), height / 2), tuple(rgba)),)


def table_props(name: str, xy: Sequence[float], yaw: float = 0.0, top=(0.6, 0.4), height: float = 0.75, rgba=(0.45, 0.3, 0.2, 1.0)) -> tuple[Prop, ...]:
    """A table: a 4 cm top on four legs.

    Args:
        name: the name stem (``<name>_top``, ``<name>_leg0`` ...).
        xy: ``(2,)`` world x, y of its centre, metres.
        yaw: rotation about world Z, radians.
        top: the top's half-extents x, y, metres.
        height: the top's upper surface above the floor, metres.
        rgba: colour, each in [0, 1].

    Returns:
        Five :class:`Prop` (top and legs).
    """
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    parts = [Prop(f"{name}_top", "box", (top[0], top[1], 0.02), (float(xy[0]), float(xy[1]), height - 0.02), tuple(rgba), (0.0, 0.0, yaw))]
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        leg = np.asarray(xy, float) + rot @ np.array([sx * (top[0] - 0.05), sy * (top[1] - 0.05)])
        parts.append(Prop(f"{name}_leg{i}", "cylinder", (0.025, (height - 0.04) / 2), (float(leg[0]), float(leg[1]), (height - 0.04) / 2), tuple(rgba)))
    return tuple(parts)


def person_props(name: str, xy: Sequence[float], yaw: float = 0.0, height: float = 1.75, rgba=(0.3, 0.35, 0.5, 1.0)) -> tuple[Prop, ...]:
    """A standing person-sized figure of capsules (legs, torso, arms) and a sphere head.

    Args:
        name: the name stem (``<name>_torso`` ...).
        xy: ``(2,)`` world x, y where it stands, metres.
        yaw: rotation about world Z, radians (0: its left along world +y).
        height: metres (the figure is scaled from 1.75 m).
        rgba: colour, each in [0, 1].

    Returns:
        Six :class:`Prop`.
    """
    k = height / 1.75
    c, s = np.cos(yaw), np.sin(yaw)
    # (kind, lateral offset, z centre, radius, half length), body frame; lateral = +y before yaw
    parts = [("leg_l", 0.1, 0.45, 0.08, 0.37), ("leg_r", -0.1, 0.45, 0.08, 0.37), ("torso", 0.0, 1.17, 0.16, 0.2),
             ("arm_l", 0.25, 1.12, 0.05, 0.28), ("arm_r", -0.25, 1.12, 0.05, 0.28)]  # fmt: skip
    out = []
    for part, lateral, z, r, half in parts:
        px, py = xy[0] - s * lateral * k, xy[1] + c * lateral * k
        out.append(Prop(f"{name}_{part}", "capsule", (r * k, half * k), (float(px), float(py), z * k), tuple(rgba)))
    out.append(Prop(f"{name}_head", "sphere", (0.11 * k,), (float(xy[0]), float(xy[1]), 1.63 * k), tuple(rgba)))
    return tuple(out)


def _random_prop(kind: str, name: str, xy: np.ndarray, rng: np.random.Generator) -> tuple[Prop, ...]:
    rgba, yaw = _random_colour(rng), float(rng.uniform(0, np.pi))
    if kind == "box":
        return box_prop(name, xy, rng.uniform([0.2, 0.2, 0.3], [0.5, 0.5, 0.8]), yaw, rgba)
    if kind == "pole":
        return pole_prop(name, xy, float(rng.uniform(0.04, 0.15)), float(rng.uniform(1.8, 2.8)), rgba)
    if kind == "table":
        return table_props(name, xy, yaw, tuple(rng.uniform([0.4, 0.3], [0.8, 0.5])), float(rng.uniform(0.7, 0.8)), rgba)
    return person_props(name, xy, yaw, float(rng.uniform(1.6, 1.9)), rgba)


def random_occluders(config: OccluderConfig, rng: np.random.Generator, track: np.ndarray | None = None) -> tuple[Prop, ...]:
    """``config.count`` random props on the floor area of ``config``.

    Args:
        config: kinds, area (world x, y, m), clearance (m) and tries.
        rng: the draws.
        track: ``(N, 2 or 3)`` performer positions (e.g. the root per frame, world m) that
            every prop keeps ``clearance`` + 0.5 m from; None: anywhere.

    Returns:
        The props (a table or a person is several).

    Raises:
        ConfigError: no free place found for a prop in ``config.max_tries`` tries.
    """
    track_xy = np.zeros((0, 2)) if track is None else np.asarray(track, float).reshape(-1, np.shape(track)[-1])[:, :2]
    lo = np.asarray(config.centre) - config.half_size
    hi = np.asarray(config.centre) + config.half_size
    props: list[Prop] = []
    for i in range(config.count):
        kind = config.kinds[int(rng.integers(len(config.kinds)))]
        for _ in range(config.max_tries):
            xy = rng.uniform(lo, hi)
            if len(track_xy) == 0 or np.min(np.linalg.norm(track_xy - xy, axis=1)) > config.clearance + 0.5:
                props.extend(_random_prop(kind, f"occ{i}_{kind}", xy, rng))
                break
        else:
            raise ConfigError(f"random_occluders: no free place for prop {i} in {config.max_tries} tries; lower clearance or count")
    return tuple(props)


def occluder_between(camera: Camera, target: Sequence[float], kind: str = "box", fraction: float = 0.5, name: str = "occluder") -> tuple[Prop, ...]:
    """A prop on the floor on the line from a camera to a target, sized to hide a person-height
    target, facing the camera.

    Args:
        camera: the camera to hide the target from.
        target: ``(3,)`` world position, metres (only x, y are used).
        kind: one of :data:`OCCLUDER_KINDS`.
        fraction: where along the horizontal camera -> target distance, 0 to 1.
        name: the prop's name (stem).

    Returns:
        The prop(s).

    Raises:
        ConfigError: an unknown ``kind``.
    """
    if kind not in OCCLUDER_KINDS:
        raise ConfigError(f"occluder_between: kind must be one of {OCCLUDER_KINDS}, got {kind!r}")
    centre, target = camera.centre, np.asarray(target, float)
    xy = centre[:2] + fraction * (target[:2] - centre[:2])
    heading = target[:2] - centre[:2]
    yaw = float(np.arctan2(heading[1], heading[0])) + np.pi / 2  # face the camera
    if kind == "box":
        return box_prop(name, xy, (0.35, 0.1, 1.0), yaw)
    if kind == "pole":
        return pole_prop(name, xy, 0.2, 2.4)
    if kind == "table":
        return table_props(name, xy, yaw)
    return person_props(name, xy, yaw)


def clean_plates_without(
    humanoid: Humanoid,
    cameras: Sequence[Camera],
    scene_config: SceneConfig,
    late_props: Sequence[Prop],
    render_config: RenderConfig = RenderConfig(),
) -> np.ndarray:
    """The clean plates taken before ``late_props`` were brought in (they then show in the
    subtraction matte): the scene rendered without them.

    Args:
        humanoid: the performer (hidden in clean plates).
        cameras: the ``V`` cameras.
        scene_config: the scene, ``late_props`` among its props.
        late_props: the props added after the plate was taken.
        render_config: the renderer's settings (image size).

    Returns:
        ``(V, H, W, 3)`` uint8.

    Raises:
        ConfigError: a late prop is not in ``scene_config``.
    """
    late = {p.name for p in late_props}
    missing = late - {p.name for p in scene_config.props}
    if missing:
        raise ConfigError(f"clean_plates_without: props {sorted(missing)} are not in the scene config")
    before = dataclasses.replace(scene_config, props=tuple(p for p in scene_config.props if p.name not in late))
    scene = build_scene(humanoid, cameras, before)
    data = mujoco.MjData(scene.model)
    mujoco.mj_kinematics(scene.model, data)
    with MultiViewRenderer(scene.model, scene.cameras, scene.geom_labels, render_config) as renderer:
        return renderer.clean_plates(data)
