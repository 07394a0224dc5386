"""Ground truth for checking the PVH: rendered primitives with their exact visual hulls, and
the voxelised true body of a posed humanoid.

- :func:`render_primitive_mattes`: mattes of one sphere / vertical cylinder rendered by
  :class:`~synthcap.render.MultiViewRenderer` (distortion applied, as for the humanoid).
- :func:`analytic_hull`: the exact visual hull of that primitive on a voxel grid: a voxel
  centre is in the hull iff the ray from every camera (that sees the centre) through it hits
  the solid, i.e. it projects inside the primitive's exact silhouette in every view.
- :func:`body_occupancy`: the posed humanoid's geoms (capsules, ellipsoids, boxes,
  spheres, cylinders from ``model.geom_*`` and ``data.geom_xpos / geom_xmat``) voxelised on
  a PVH grid: a voxel is occupied when at least half of its ``s^3`` sub-samples lie inside
  some geom (exact point-in-primitive tests, the union is the OR over geoms).
- :func:`iou`.

World frame Z up, metres.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np
from dm_control import mjcf

from synthcap.body.humanoid import build_humanoid
from synthcap.cameras.model import Camera
from synthcap.cameras.mujoco_camera import add_camera
from synthcap.motion.procedural import default_motion, default_skeleton
from synthcap.render.plates import HUMAN_GROUP
from synthcap.render.renderer import MultiViewRenderer, RenderConfig
from synthcap.render.scene import EXTENT, HUMAN_PREFIX, ZFAR, ZNEAR, build_scene
from synthcap.replay import KinematicReplay
from synthcap.vision.voxel_grid import VoxelGrid


@dataclass(frozen=True)
class Primitive:
    """A solid sphere (``half_height = 0``) or vertical cylinder: centre (m), radius, half height."""

    centre: tuple[float, float, float]
    radius: float
    half_height: float = 0.0

    @property
    def is_sphere(self) -> bool:
        """Whether the solid is a sphere (``half_height`` 0) rather than a cylinder."""
        return self.half_height == 0.0


def render_primitive_mattes(cameras: Sequence[Camera], primitive: Primitive, supersample: int = 3) -> np.ndarray:
    """Soft mattes of a primitive rendered by MuJoCo at the cameras' resolution.

    Args:
        cameras: the ``V`` cameras, all of one image size.
        primitive: the solid (world metres).
        supersample: the renderer's supersampling factor per axis.

    Returns:
        ``(V, H, W)`` float32 in [0, 1].
    """
    root = mjcf.RootElement(model="primitive")
    root.statistic.extent = EXTENT
    root.visual.map.znear = ZNEAR
    root.visual.map.zfar = ZFAR
    root.visual.quality.offsamples = 0
    root.visual.quality.numslices = 64
    root.visual.quality.numstacks = 32
    for cam in cameras:
        add_camera(root, cam)
    kind, size = ("sphere", [primitive.radius]) if primitive.is_sphere else ("cylinder", [primitive.radius, primitive.half_height])
    root.worldbody.add("geom", name="solid", type=kind, size=size, pos=list(primitive.centre), group=HUMAN_GROUP)
    model = mujoco.MjModel.from_xml_string(root.to_xml_string())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    labels = np.ones(model.ngeom, dtype=np.int64)
    config = RenderConfig(cameras[0].width, cameras[0].height, supersample=supersample)
    with MultiViewRenderer(model, cameras, labels, config) as renderer:
        return renderer.render(data, ("matte",))["matte"]


def _ray_hits(origin: np.ndarray, direction: np.ndarray, primitive: Primitive) -> np.ndarray:
    """Whether rays ``origin + t direction`` (``t > 0``; direction ``(N, 3)`` unit) hit the solid."""
    c = np.asarray(primitive.centre, dtype=np.float64)
    o = origin - c
    if primitive.is_sphere:
        b = direction @ o
        disc = b**2 - (o @ o - primitive.radius**2)
        return (disc >= 0) & (-b + np.sqrt(np.maximum(disc, 0)) > 0)
    # Infinite tube |xy| <= r gives t in [t0, t1]; the slab |z| <= h gives t in [s0, s1].
    dxy, oxy = direction[:, :2], o[:2]
    a = (dxy**2).sum(1)
    b = dxy @ oxy
    disc = b**2 - a * (oxy @ oxy - primitive.radius**2)
    flat = a < 1e-12
    root = np.sqrt(np.maximum(disc, 0))
    with np.errstate(divide="ignore", invalid="ignore"):
        t0 = np.where(flat, -np.inf, (-b - root) / a)
        t1 = np.where(flat, np.inf, (-b + root) / a)
        tube = np.where(flat, oxy @ oxy <= primitive.radius**2, disc >= 0)
        dz = direction[:, 2]
        h = primitive.half_height
        vertical = np.abs(dz) < 1e-12
        sa, sb = (-h - o[2]) / dz, (h - o[2]) / dz
    s0 = np.where(vertical, -np.inf, np.minimum(sa, sb))
    s1 = np.where(vertical, np.inf, np.maximum(sa, sb))
    slab = ~vertical | (np.abs(o[2]) <= h)
    lo = np.maximum(np.maximum(t0, s0), 0.0)
    hi = np.minimum(t1, s1)
    return tube & slab & (lo <= hi)


def analytic_hull(cameras: Sequence[Camera], primitive: Primitive, grid: VoxelGrid, centre: np.ndarray) -> np.ndarray:
    """The exact visual hull of a primitive at the output voxel centres (views that do not see
    a voxel centre abstain, as ``OutsideRule("ignore")``; at least one view must see it).

    Args:
        cameras: the views.
        primitive: the solid (world metres).
        grid: the volume's grid.
        centre: ``(3,)`` the grid centre, world metres.

    Returns:
        ``(X, Y, Z)`` bool.
    """
    points = grid.voxel_centres(centre).reshape(-1, 3)
    inside = np.ones(len(points), dtype=bool)
    seen = np.zeros(len(points), dtype=int)
    for cam in cameras:
        in_view = cam.project(points).in_image
        ray = points - cam.centre
        ray /= np.linalg.norm(ray, axis=1, keepdims=True)
        inside &= ~in_view | _ray_hits(cam.centre, ray, primitive)
        seen += in_view
    return (inside & (seen > 0)).reshape(grid.shape)


# ---------------------------------------------------------------------- true body
@dataclass(frozen=True)
class BodyPose:
    """The humanoid's geoms in one frame: MuJoCo types ``(G,)``, sizes ``(G, 3)``, bounding
    radii ``(G,)``, world positions ``(G, 3)`` and orientations ``(G, 9)`` (row-major, local to world)."""

    types: np.ndarray
    sizes: np.ndarray
    rbound: np.ndarray
    xpos: np.ndarray
    xmat: np.ndarray

    @classmethod
    def from_data(cls, model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray) -> "BodyPose":
        """The posed geoms ``geoms`` (indices into ``model``'s geoms) of ``data`` (after ``mj_forward``
        or ``mj_kinematics``), copied.
        """
        return cls(model.geom_type[geoms].copy(), model.geom_size[geoms].copy(), model.geom_rbound[geoms].copy(),
                   data.geom_xpos[geoms].copy(), data.geom_xmat[geoms].copy())


@dataclass
class HumanoidFrames:
    """Rendered frames of the default humanoid: ``mattes (T, V, H, W)`` float32, ``labels
    (T, V, H, W)`` uint8 part labels, ``roots (T, 3)`` Hips positions (m), ``feet (T, 2, 3)``
    RightFoot / LeftFoot joint positions (m), ``bodies`` the posed geoms, ``plates (V, H, W, 3)``
    the clean plates, ``cameras`` at the image size, ``segment_names`` of the labels."""

    mattes: np.ndarray
    labels: np.ndarray
    roots: np.ndarray
    feet: np.ndarray
    bodies: list[BodyPose]
    plates: np.ndarray
    cameras: tuple[Camera, ...]
    segment_names: tuple[str, ...]


def render_humanoid_frames(
    cameras: Sequence[Camera], frames: Sequence[int], kind: str = "walk", seconds: float = 10.0, seed: int = 0
) -> HumanoidFrames:
    """Render frames of a procedural motion on the default TC21 humanoid (for PVH accuracy checks).

    Args:
        cameras: the cameras, all of one image size.
        frames: the frame indices of the motion to render.
        kind: the procedural motion (``"walk"`` ...).
        seconds: the motion's length, seconds.
        seed: the motion's seed.

    Returns:
        The :class:`HumanoidFrames` of those frames.
    """
    humanoid = build_humanoid(default_skeleton())
    motion = default_motion(kind, seconds, seed)
    scene = build_scene(humanoid, cameras)
    replay = KinematicReplay(scene.model, scene.humanoid, prefix=HUMAN_PREFIX)
    data = mujoco.MjData(scene.model)
    geoms = np.flatnonzero(scene.geom_labels > 0)
    names = humanoid.skeleton.names
    sites = [
        mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_SITE, HUMAN_PREFIX + humanoid.site_names[names.index(n)])
        for n in ("Hips", "RightFoot", "LeftFoot")
    ]
    config = RenderConfig(cameras[0].width, cameras[0].height)
    mattes, labels, roots, feet, bodies = [], [], [], [], []
    with MultiViewRenderer(scene.model, scene.cameras, scene.geom_labels, config) as renderer:
        for t in frames:
            replay.set_frame(data, motion, t)
            out = renderer.render(data, ("matte", "labels"))
            mattes.append(out["matte"])
            labels.append(out["labels"])
            roots.append(data.site_xpos[sites[0]].copy())
            feet.append(data.site_xpos[sites[1:]].copy())
            bodies.append(BodyPose.from_data(scene.model, data, geoms))
        plates = renderer.clean_plates(data)
        views = renderer.cameras
    return HumanoidFrames(
        np.stack(mattes), np.stack(labels), np.stack(roots), np.stack(feet), bodies, plates, views, scene.segment_names
    )


def _inside_geom(points: np.ndarray, geom_type: int, size: np.ndarray, pos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    """Points ``(N, 3)`` (world) inside one posed MuJoCo geom."""
    local = (points - pos) @ xmat.reshape(3, 3)  # rows of xmat map local to world
    g = mujoco.mjtGeom
    if geom_type == g.mjGEOM_SPHERE:
        return (local**2).sum(1) <= size[0] ** 2
    if geom_type == g.mjGEOM_CAPSULE:
        z = np.clip(local[:, 2], -size[1], size[1])
        return local[:, 0] ** 2 + local[:, 1] ** 2 + (local[:, 2] - z) ** 2 <= size[0] ** 2
    if geom_type == g.mjGEOM_ELLIPSOID:
        return ((local / size[:3]) ** 2).sum(1) <= 1.0
    if geom_type == g.mjGEOM_BOX:
        return (np.abs(local) <= size[:3]).all(1)
    if geom_type == g.mjGEOM_CYLINDER:
        return (local[:, 0] ** 2 + local[:, 1] ** 2 <= size[0] ** 2) & (np.abs(local[:, 2]) <= size[1])
    raise ValueError(f"body_occupancy: geom type {geom_type} is not supported")


def body_occupancy(pose: BodyPose, grid: VoxelGrid, centre: np.ndarray, supersample: int = 3) -> np.ndarray:
    """Which output voxels of the grid centred at ``centre`` lie at least half inside the union
    of the posed geoms (``supersample``^3 points per voxel).

    Args:
        pose: the posed geoms.
        grid: the volume's grid.
        centre: ``(3,)`` the grid centre, world metres.
        supersample: sample points per voxel axis.

    Returns:
        ``(X, Y, Z)`` bool.

    Raises:
        ValueError: a geom type other than sphere, capsule, ellipsoid, box or cylinder.
    """
    s = supersample
    sub = ((np.arange(s) + 0.5) / s - 0.5)
    sub_offsets = np.stack(np.meshgrid(sub, sub, sub, indexing="ij"), -1).reshape(-1, 3) * grid.voxel_size
    points = (grid.voxel_centres(centre).reshape(-1, 1, 3) + sub_offsets).reshape(-1, 3)
    inside = np.zeros(len(points), dtype=bool)
    for kind, size, rbound, pos, xmat in zip(pose.types, pose.sizes, pose.rbound, pose.xpos, pose.xmat):
        near = np.abs(points - pos).max(1) <= rbound  # inside the geom's bounding sphere's cube
        inside[near] |= _inside_geom(points[near], int(kind), size, pos, xmat)
    return inside.reshape(-1, s**3).mean(1).reshape(grid.shape) >= 0.5


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean volumes ``a`` and ``b`` of one shape (1.0 when both are empty)."""
    union = np.logical_or(a, b).sum()
    return 1.0 if union == 0 else float(np.logical_and(a, b).sum() / union)
