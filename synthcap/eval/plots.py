"""Evaluation figures: per-frame error curves (paper Fig. 10) and skeleton overlays (Fig. 11).

Overlays project world joints (metres) with :meth:`synthcap.cameras.Camera.project`
(distortion included, so they land on the rendered / recorded image) and draw the bones
of the joint set with OpenCV. Colours are RGB tuples; images are ``(H, W, 3)`` uint8 RGB
(a matte ``(H, W)`` in [0, 1] is shown as grey).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import cv2
import numpy as np

from synthcap.cameras.model import Camera
from synthcap.errors import InputFormatError
from synthcap.motion.joint_sets import JOINT_SETS, TC21, TC21_PARENTS

GT_COLOUR = (0, 200, 0)
METHOD_COLOURS = ((230, 40, 40), (40, 90, 230), (240, 160, 0), (200, 0, 200), (0, 190, 200), (120, 70, 20))
JOINT_RADIUS = 3
BONE_THICKNESS = 2


def method_colour(k: int) -> tuple[int, int, int]:
    """RGB colour (0-255) of the ``k``-th estimate, cycling METHOD_COLOURS (ground truth has GT_COLOUR)."""
    return METHOD_COLOURS[k % len(METHOD_COLOURS)]


def joint_set_bones(joint_set: str = "tc17") -> list[tuple[int, int]]:
    """The bones of a joint set drawn as a skeleton.

    Args:
        joint_set: a :data:`~synthcap.motion.joint_sets.JOINT_SETS` name.

    Returns:
        ``(child, parent)`` index pairs into the set: each joint's nearest TC21 ancestor that
        belongs to the set (the root has none).
    """
    names = JOINT_SETS[joint_set]
    bones = []
    for c, name in enumerate(names):
        p = TC21_PARENTS[TC21.index(name)]
        while p >= 0 and TC21[p] not in names:
            p = TC21_PARENTS[p]
        if p >= 0:
            bones.append((c, names.index(TC21[p])))
    return bones


def _as_rgb(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim == 2:
        grey = np.clip(image.astype(np.float32) * (255.0 if image.dtype != np.uint8 else 1.0), 0, 255).astype(np.uint8)
        return np.repeat(grey[..., None], 3, axis=-1)
    if image.ndim == 3 and image.shape[-1] == 3 and image.dtype == np.uint8:
        return image.copy()
    raise InputFormatError(f"overlay image must be (H, W, 3) uint8 RGB or an (H, W) matte, got {image.shape} {image.dtype}")


def draw_skeleton(image: np.ndarray, pixels: np.ndarray, bones: Sequence[tuple[int, int]], colour: tuple[int, int, int],
                  drawn: np.ndarray | None = None, thickness: int = BONE_THICKNESS, radius: int | None = None) -> np.ndarray:
    """Draw joints ``pixels (J, 2)`` and their bones on ``image`` (RGB uint8, in place);
    joints with non-finite pixels or ``drawn`` False are skipped.

    Args:
        image: ``(H, W, 3)`` uint8 RGB, drawn on in place.
        pixels: ``(J, 2)`` joint positions in pixels (u right, v down).
        bones: ``(child, parent)`` joint index pairs (:func:`joint_set_bones`).
        colour: RGB.
        drawn: ``(J,)`` bool, joints to draw (None: every finite one).
        thickness: bone line width in pixels.
        radius: joint dot radius in pixels (None: :data:`JOINT_RADIUS`, one more for bones
            thicker than :data:`BONE_THICKNESS`).

    Returns:
        ``image``.
    """
    ok = np.isfinite(pixels).all(-1) if drawn is None else drawn & np.isfinite(pixels).all(-1)
    pts = np.round(np.where(ok[:, None], pixels, 0)).astype(np.int64)
    radius = JOINT_RADIUS + (thickness > BONE_THICKNESS) if radius is None else radius
    for c, p in bones:
        if ok[c] and ok[p]:
            cv2.line(image, tuple(map(int, pts[c])), tuple(map(int, pts[p])), colour, thickness, cv2.LINE_AA)
    for j in np.flatnonzero(ok):
        cv2.circle(image, tuple(map(int, pts[j])), radius, colour, -1, cv2.LINE_AA)
    return image


def project_skeleton(camera: Camera, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixels ``(J, 2)`` of world ``joints`` ``(J, 3)`` (Z-up, metres) seen by ``camera``, and which
    are drawable ``(J,)`` (bool): finite and in front of the camera (distortion included,
    :meth:`Camera.project`; a non-finite joint is projected from the origin, so use the mask)."""
    joints = np.asarray(joints, dtype=np.float64)
    finite = np.isfinite(joints).all(-1)
    proj = camera.project(np.where(finite[:, None], joints, 0.0))
    return proj.pixels, finite & proj.in_front


def overlay_skeletons(image: np.ndarray, camera: Camera, skeletons: Mapping[str, np.ndarray], joint_set: str = "tc17",
                      colours: Mapping[str, tuple[int, int, int]] | None = None, legend: bool = True,
                      crop_margin: float | None = None, out_height: int = 360) -> np.ndarray:
    """An RGB copy of ``image`` with each named skeleton ``(J, 3)`` (world m) drawn in its
    colour, in the given order (draw the ground truth first: later skeletons are drawn
    thinner, on top). Default colours: ``"GT"`` in GT_COLOUR, the others METHOD_COLOURS in order.

    Args:
        image: ``(H, W, 3)`` uint8 RGB or an ``(H, W)`` matte in [0, 1], of ``camera``'s size.
        camera: the view's calibrated camera (``x_cam = R x_world + t``).
        skeletons: name -> ``(J, 3)`` joints of ``joint_set``, world metres (NaN joints skipped).
        joint_set: the skeletons' joints.
        colours: name -> RGB 0-255 (default as above).
        legend: write the names in the top-left corner.
        crop_margin: crop to the box around every projected joint, enlarged by this
            fraction of its height on each side, and scale the crop to ``out_height`` rows
            (skeletons are drawn after scaling, so lines stay sharp). None: the full image.
        out_height: rows of the scaled crop, px.

    Returns:
        ``(H', W', 3)`` uint8 RGB.

    Raises:
        InputFormatError: an image not of the camera's size or kind, or a skeleton not ``(J, 3)``.
    """
    out = _as_rgb(image)
    if out.shape[:2] != (camera.height, camera.width):
        raise InputFormatError(f"overlay: image is {out.shape[1]}x{out.shape[0]} but camera {camera.name!r} is "
                               f"{camera.width}x{camera.height} (use Camera.scaled)")
    colours = _colours(skeletons, colours)
    projected = {name: _project(camera, joints, joint_set, name) for name, joints in skeletons.items()}
    if crop_margin is not None:
        out, projected = _crop(out, projected, crop_margin, out_height)
    bones = joint_set_bones(joint_set)
    for k, (name, (pixels, ok)) in enumerate(projected.items()):
        draw_skeleton(out, pixels, bones, colours[name], ok, BONE_THICKNESS + 1 if k == 0 else BONE_THICKNESS - 1)
    if legend:
        for i, name in enumerate(skeletons):
            cv2.putText(out, name, (4, 12 + 12 * i), cv2.FONT_HERSHEY_SIMPLEX, 0.35, colours[name], 1, cv2.LINE_AA)
    return out


def _colours(skeletons: Mapping[str, np.ndarray], given: Mapping[str, tuple[int, int, int]] | None) -> dict:
    colours = dict(given or {})
    k = 0
    for name in skeletons:
        if name not in colours:
            colours[name] = GT_COLOUR if name == "GT" else method_colour(k)
            k += name != "GT"
    return colours


def _project(camera: Camera, joints: np.ndarray, joint_set: str, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Pixels ``(J, 2)`` and drawable mask ``(J,)`` of one skeleton."""
    joints = np.asarray(joints, dtype=np.float64)
    if joints.shape != (len(JOINT_SETS[joint_set]), 3):
        raise InputFormatError(f"overlay: skeleton {name!r} has shape {joints.shape}, expected ({len(JOINT_SETS[joint_set])}, 3)")
    return project_skeleton(camera, joints)


def _crop(image: np.ndarray, projected: dict, margin: float, out_height: int) -> tuple[np.ndarray, dict]:
    """Crop ``image`` around the drawable joints and scale it to ``out_height`` rows;
    pixels follow (edge coordinates scale: ``u' = (u + 0.5 - x0) s - 0.5``)."""
    pts = np.concatenate([p[ok] for p, ok in projected.values()] or [np.zeros((0, 2))])
    H, W = image.shape[:2]
    if len(pts) == 0:
        return image, projected
    lo, hi = pts.min(0), pts.max(0)
    pad = margin * max(hi[1] - lo[1], 1.0)
    x0, y0 = int(np.clip(np.floor(lo[0] - pad), 0, W - 1)), int(np.clip(np.floor(lo[1] - pad), 0, H - 1))
    x1, y1 = int(np.clip(np.ceil(hi[0] + pad), x0 + 1, W)), int(np.clip(np.ceil(hi[1] + pad), y0 + 1, H))
    scale = out_height / (y1 - y0)
    size = (max(int(round((x1 - x0) * scale)), 1), out_height)
    crop = cv2.resize(np.ascontiguousarray(image[y0:y1, x0:x1]), size, interpolation=cv2.INTER_LINEAR)
    moved = {n: ((p + 0.5 - [x0, y0]) * [size[0] / (x1 - x0), scale] - 0.5, ok) for n, (p, ok) in projected.items()}
    return crop, moved


def save_rgb_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an ``(H, W, 3)`` uint8 RGB ``image`` as the PNG ``path`` (its folder is made);
    returns ``path``; OSError when OpenCV cannot write it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
    return path


def plot_per_frame_errors(errors: Mapping[str, np.ndarray], path: str | Path, title: str = "", fps: float | None = None) -> Path:
    """Fig. 10: per-frame MPJPE (mm) of several methods over a take, one line each, PNG.

    Args:
        errors: method -> ``(T,)`` MPJPE per frame, mm (NaN frames are gaps).
        path: the PNG written (its folder is made).
        title: the figure title.
        fps: frame rate in Hz; given, the x axis is in seconds, else in frames.

    Returns:
        ``path``.

    Raises:
        InputFormatError: no methods.
    """
    import matplotlib  # deferred: matplotlib is heavy

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not errors:
        raise InputFormatError("plot_per_frame_errors: no methods to plot")
    fig, ax = plt.subplots(figsize=(10, 3.6), dpi=100)
    try:
        for k, (name, e) in enumerate(errors.items()):
            style = ("-", "--", ":")[k // len(METHOD_COLOURS) % 3]  # the colours repeat
            e = np.asarray(e, dtype=np.float64)
            x = np.arange(len(e)) / fps if fps else np.arange(len(e))
            mean = np.nanmean(e) if np.isfinite(e).any() else np.nan
            ax.plot(x, e, style, color=np.array(method_colour(k)) / 255, lw=1.2, label=f"{name} ({mean:.1f} mm)")
        ax.set_xlabel("time (s)" if fps else "frame")
        ax.set_ylabel("MPJPE (mm)")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, borderaxespad=0)
        if title:
            ax.set_title(title, fontsize=10)
        fig.tight_layout()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path)
    finally:
        plt.close(fig)
    return path


__all__ = ["GT_COLOUR", "METHOD_COLOURS", "draw_skeleton", "joint_set_bones", "method_colour", "overlay_skeletons",
           "plot_per_frame_errors", "save_rgb_png"]
