"""Compose the MuJoCo scene that the renderer draws: plate (floor, walls or far backdrop,
lights), the humanoid, the calibrated cameras and optional static props.

Geom groups (toggled per render pass through ``MjvOption.geomgroup``):
``HUMAN_GROUP`` the humanoid's segment geoms, ``BACKDROP_GROUP`` the plate, ``PROP_GROUP``
props (static objects that can hide the person; they are part of the clean plate and
never of the matte). World frame Z up, metres.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np
from dm_control import mjcf

from synthcap.body.humanoid import Humanoid, attach_humanoid, geom_segment_labels
from synthcap.cameras.model import Camera
from synthcap.cameras.mujoco_camera import add_camera
from synthcap.errors import ConfigError
from synthcap.render.appearance import Appearance, add_fabric_materials, apply_appearance, random_appearance
from synthcap.render.plates import HUMAN_GROUP, PROP_GROUP, add_plate, read_plate

HUMAN_PREFIX = "humanoid/"
PROP_TYPES = ("box", "cylinder", "sphere", "capsule")
# Clipping planes relative to the scene extent below: 5 cm to 150 m.
EXTENT = 10.0
ZNEAR, ZFAR = 0.005, 15.0


@dataclass(frozen=True)
class Prop:
    """A static object in the scene.

    Attributes:
        name: identifier (geom ``prop_<name>``).
        type: a MuJoCo primitive of :data:`PROP_TYPES`.
        size: MuJoCo's size parameters of ``type`` (half-extents / radius, half-length; m).
        pos: ``(3,)`` centre, world Z-up frame, metres.
        rgba: colour, each in [0, 1].
        euler: orientation, MuJoCo ``euler`` angles in radians (default sequence ``xyz``).
    """

    name: str
    type: str
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    rgba: tuple[float, float, float, float] = (0.6, 0.45, 0.3, 1.0)
    euler: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class SceneConfig:
    """What goes into the scene besides the humanoid and cameras.

    plate: a shipped plate name (``"studio"``, ``"outdoor"``) or a TOML path.
    plate_seed: seed of the plate's procedural textures.
    appearance_seed: seed of the humanoid's clothing (colours, fabrics).
    props: static props.
    """

    plate: str = "studio"
    plate_seed: int = 0
    appearance_seed: int = 0
    props: tuple[Prop, ...] = ()


@dataclass
class Scene:
    """A compiled scene.

    model: the MjModel (cameras named as the :class:`Camera` objects).
    cameras: the calibrated cameras placed in it (at the resolution they were given).
    geom_labels: ``(ngeom,)`` part label per geom, 0 for every non-humanoid geom.
    humanoid: the attached humanoid (names inside the model carry HUMAN_PREFIX).
    appearance: the clothing applied to the humanoid's geoms.
    """

    model: mujoco.MjModel
    cameras: tuple[Camera, ...]
    geom_labels: np.ndarray
    humanoid: Humanoid
    appearance: Appearance

    @property
    def segment_names(self) -> tuple[str, ...]:
        """The humanoid's part names: label ``k`` is ``segment_names[k - 1]``."""
        return self.humanoid.segment_names


def _add_prop(root: mjcf.RootElement, prop: Prop) -> None:
    if prop.type not in PROP_TYPES:
        raise ConfigError(f"prop {prop.name!r}: type must be one of {PROP_TYPES}, got {prop.type!r}")
    root.worldbody.add(
        "geom", name=f"prop_{prop.name}", type=prop.type, size=list(prop.size), pos=list(prop.pos),
        euler=list(prop.euler), rgba=list(prop.rgba), group=PROP_GROUP, contype=0, conaffinity=0,
    )


def build_scene(humanoid: Humanoid, cameras: Sequence[Camera], config: SceneConfig = SceneConfig()) -> Scene:
    """Compile plate + humanoid + cameras + props into one MjModel.

    ``humanoid`` is copied, so one Humanoid can go into several scenes.

    Args:
        humanoid: the body (placed by a free joint; names carry :data:`HUMAN_PREFIX`).
        cameras: the calibrated cameras (world Z-up, metres), names unique.
        config: plate, seeds and props.

    Returns:
        The compiled scene, clothing applied.

    Raises:
        ConfigError: no cameras, repeated camera names, an unknown prop type, or an unknown
            or bad plate.
    """
    if not cameras:
        raise ConfigError("build_scene needs at least one camera")
    names = [c.name for c in cameras]
    if len(set(names)) != len(names):
        raise ConfigError(f"camera names must be unique, got {names}")
    root = mjcf.RootElement(model="synthcap_scene")
    root.compiler.angle = "radian"
    root.statistic.extent = EXTENT
    root.visual.map.znear = ZNEAR
    root.visual.map.zfar = ZFAR
    # The renderer supersamples itself; MSAA would blend segmentation ids.
    root.visual.quality.offsamples = 0
    # Coarser tessellation than MuJoCo's default (28 x 16) halves the raster time; the
    # polygon's silhouette error is under 2 % of a limb radius (< 1 mm), far below a pixel.
    root.visual.quality.numslices = 16
    root.visual.quality.numstacks = 8
    add_plate(root, read_plate(config.plate), config.plate_seed)
    add_fabric_materials(root)
    for prop in config.props:
        _add_prop(root, prop)
    for cam in cameras:
        add_camera(root, cam)
    attach_humanoid(root, _copy_humanoid(humanoid))
    model = mujoco.MjModel.from_xml_string(root.to_xml_string(), assets=root.get_assets())
    labels = geom_segment_labels(model, prefix=HUMAN_PREFIX)
    model.geom_group[labels > 0] = HUMAN_GROUP
    appearance = random_appearance(humanoid.segment_names, config.appearance_seed)
    apply_appearance(model, labels, appearance)
    return Scene(model, tuple(cameras), labels, humanoid, appearance)


def _copy_humanoid(humanoid: Humanoid) -> Humanoid:
    twin = copy.copy(humanoid)
    twin.mjcf_root = copy.deepcopy(humanoid.mjcf_root)
    return twin
