"""Multi-view offscreen rendering with MuJoCo: soft mattes, part labels, RGB, depth.

One GL context and one ``MjrContext`` live as long as the :class:`MultiViewRenderer`. All
views of one pass are drawn into one framebuffer, side by side in a grid of tiles, and
read back with a single ``mjr_readPixels``; each tile is ``s x s`` supersampled
(``supersample = s``). Per frame:

1. **segmentation pass** (humanoid + props; the plate never occludes the person, so it is
   skipped): MuJoCo's id colours, mapped through a geom -> part-label table. The *matte*
   is the fraction of the ``s x s`` samples of a pixel that hit the humanoid (a soft
   occupancy: edge pixels lie strictly between 0 and 1); the *labels* are the samples at
   sub-pixel ``(s // 2, s // 2)`` (the pixel centre for odd ``s``; for even ``s``
   ``1 / (2 s)`` pixel right of and below it), so every labelled pixel has matte > 0.
2. **RGB pass** (humanoid only, lit, textured), only if RGB is asked for: the person's
   colour averaged over the samples the segmentation marked as humanoid, composited over
   the **clean plate** (``rgb = sum(colour * hit) / s^2 + (1 - matte) plate``). The plate
   (backdrop + props, without the person) is rendered once per camera and cached, so the
   RGB equals the clean plate exactly where the matte is 0 (no cast shadows of the person).
3. depth (optional): metres along the optical axis (camera ``z``), from the segmentation
   pass' depth buffer where the person or a prop is, else the cached plate depth. A
   caller that needs the depth at a few pixels only (the 2D detector's occlusion test)
   passes them as ``depth_at``: the depth buffer is then read back around those pixels
   only (a full readout and conversion cost ~10 ms per 8-view frame at 480x270, s = 2),
   with values identical to the full depth channel's.

Renders are pinhole; with ``distort=True`` each output is warped to the camera's k1
distortion (:func:`synthcap.cameras.distortion.distort_image`; linear for matte and RGB,
nearest for labels and depth). Images are row 0 at the top, pixel-centre convention as
:mod:`synthcap.cameras.model`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

import cv2
import mujoco
import numpy as np

from synthcap.cameras.distortion import distort_image
from synthcap.cameras.model import Camera
from synthcap.errors import ConfigError, SynthcapError
from synthcap.render.plates import BACKDROP_GROUP, HUMAN_GROUP, PROP_GROUP

CHANNELS = ("matte", "labels", "rgb", "depth")
DEFAULT_CHANNELS = ("matte", "labels")
DEFAULT_WIDTH, DEFAULT_HEIGHT = 480, 270
DEFAULT_SUPERSAMPLE = 2
MAX_TILE_COLUMNS = 4
MAX_SUPERSAMPLE = 15
CAMERA_TOLERANCE_M = 1e-4  # model camera position vs calibrated optical centre
# Distorted matte values this close to 0 or 1 are remap rounding, not coverage.
MATTE_SNAP = 1e-4
DEPTH_BLOCK = 32  # depth_at reads the framebuffer in blocks of this many pixels square
_RND = mujoco.mjtRndFlag


@dataclass(frozen=True)
class RenderConfig:
    """Output size (pixels), supersampling factor per axis, and whether to apply k1."""

    width: int = DEFAULT_WIDTH
    height: int = DEFAULT_HEIGHT
    supersample: int = DEFAULT_SUPERSAMPLE
    distort: bool = True

    def __post_init__(self) -> None:
        for name in ("width", "height", "supersample"):
            value = getattr(self, name)
            if not isinstance(value, (int, np.integer)) or value < 1:
                raise ConfigError(f"RenderConfig.{name} must be a positive integer, got {value!r}")
        if self.supersample > MAX_SUPERSAMPLE:
            raise ConfigError(f"RenderConfig.supersample must be <= {MAX_SUPERSAMPLE} (s^2 samples count in uint8)")


def check_channels(channels: Sequence[str]) -> None:
    """Check channel names.

    Args:
        channels: names to render.

    Raises:
        ConfigError: an entry is not one of :data:`CHANNELS`.
    """
    unknown = set(channels) - set(CHANNELS)
    if unknown:
        raise ConfigError(f"unknown channels {sorted(unknown)}; choose from {CHANNELS}")


def _contexts(model: mujoco.MjModel) -> tuple["mujoco.GLContext", mujoco.MjrContext]:
    """A current offscreen GL context and MuJoCo's render context on it, or a SynthcapError
    saying how to get them."""
    context = None
    try:
        context = mujoco.GLContext(model.vis.global_.offwidth, model.vis.global_.offheight)
        context.make_current()
        return context, mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50)
    except Exception as exc:  # noqa: BLE001 -- GLFW/EGL/OSMesa raise assorted types
        if context is not None:
            context.free()
        raise SynthcapError(
            f"could not create an OpenGL context ({type(exc).__name__}: {exc}); MUJOCO_GL="
            f"{os.environ.get('MUJOCO_GL', '(unset)')}. Headless machines need MUJOCO_GL=egl "
            "(or osmesa) set before mujoco is first imported."
        ) from exc


def _option(groups: Sequence[int]) -> mujoco.MjvOption:
    """Visualisation options showing only the geoms of ``groups`` (no sites, joints, ...)."""
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[list(groups)] = 1
    for name in ("sitegroup", "jointgroup", "tendongroup", "actuatorgroup", "flexgroup", "skingroup"):
        getattr(opt, name)[:] = 0
    return opt


class MultiViewRenderer:
    """Renders all cameras of a scene per frame; keeps its GL context between frames.

    Args:
        model: compiled scene (see :func:`synthcap.render.scene.build_scene`) with one
            MuJoCo camera per entry of ``cameras``, named like it.
        cameras: calibrated cameras (any resolution; rescaled to the output size).
        geom_labels: ``(ngeom,)`` part label per geom (0 = not the humanoid).
        config: output size, supersampling, distortion.

    Use as a context manager or call :meth:`close`. Not thread-safe; one per process.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        cameras: Sequence[Camera],
        geom_labels: np.ndarray,
        config: RenderConfig = RenderConfig(),
    ):
        self.model = model
        self.config = config
        for c in cameras:
            if abs(c.width * config.height - c.height * config.width) > max(c.width, c.height) // 100:
                raise ConfigError(
                    f"camera {c.name!r} is {c.width}x{c.height}, which has another aspect ratio than the "
                    f"output {config.width}x{config.height}; MuJoCo would stretch the image"
                )
        self.cameras = tuple(c.scaled(config.width, config.height) for c in cameras)
        self.camera_ids = np.array([self._camera_id(c) for c in self.cameras])
        geom_labels = np.asarray(geom_labels)
        if geom_labels.shape != (model.ngeom,):
            raise ConfigError(f"geom_labels must have shape ({model.ngeom},), got {geom_labels.shape}")
        if geom_labels.min() < 0 or geom_labels.max() > 255:
            raise ConfigError("geom labels must lie in 0..255 (uint8 label images)")
        self.geom_labels = geom_labels.astype(np.uint8)
        s, W, H = config.supersample, config.width, config.height
        V = len(self.cameras)
        self._cols = min(V, MAX_TILE_COLUMNS)
        self._rows = math.ceil(V / self._cols)
        self._tile_w, self._tile_h = s * W, s * H
        fb_w, fb_h = self._cols * self._tile_w, self._rows * self._tile_h
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, fb_w)
        model.vis.global_.offheight = max(model.vis.global_.offheight, fb_h)
        self._gl, self._con = _contexts(model)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scene = mujoco.MjvScene(model, maxgeom=max(1000, 2 * model.ngeom))
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        # GL rows start at the bottom: tile row 0 (views 0..cols-1) goes to the top.
        self._rects = [
            mujoco.MjrRect(
                (v % self._cols) * self._tile_w, (self._rows - 1 - v // self._cols) * self._tile_h,
                self._tile_w, self._tile_h,
            )
            for v in range(V)
        ]
        self._full = mujoco.MjrRect(0, 0, fb_w, fb_h)
        self._seg_opt = _option([HUMAN_GROUP, PROP_GROUP])
        self._rgb_opt = _option([HUMAN_GROUP])
        self._plate_opt = _option([0, BACKDROP_GROUP, PROP_GROUP])
        self._rgb_buf = np.empty((fb_h, fb_w, 3), np.uint8)
        self._depth_buf = np.empty((fb_h, fb_w), np.float32)
        self._plate_tiles: np.ndarray | None = None  # (rows H, cols W, 3) uint8, pinhole, GL row order
        self._plate_depth_tiles: np.ndarray | None = None
        self._clean_plates: np.ndarray | None = None
        self._source_pixels: np.ndarray | None = None  # (V, H, W) int64, see _depth_sources

    # ----------------------------------------------------------------- lifecycle
    def close(self) -> None:
        """Free the GL resources (idempotent)."""
        if getattr(self, "_con", None) is not None:
            self._gl.make_current()
            self._con.free()
            self._con = None
        if getattr(self, "_gl", None) is not None:
            self._gl.free()
            self._gl = None

    def __enter__(self) -> "MultiViewRenderer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001 -- GL may already be torn down at interpreter exit
            pass

    # ----------------------------------------------------------------- helpers
    def _camera_id(self, cam: Camera) -> int:
        """The model's camera named like ``cam``, checked to be the same calibrated camera."""
        m = self.model
        cid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, cam.name)
        if cid < 0:
            raise ConfigError(f"camera {cam.name!r} is not in the model (add it with synthcap.cameras.add_camera)")
        problem = ""
        if np.abs(m.cam_pos[cid] - cam.centre).max() > CAMERA_TOLERANCE_M:
            problem = f"position {m.cam_pos[cid].tolist()} != calibrated centre {cam.centre.tolist()}"
        elif m.cam_sensorsize[cid, 0] > 0:
            fx_model = m.cam_intrinsic[cid, 0] / m.cam_sensorsize[cid, 0] * self.config.width
            if abs(fx_model - cam.fx) > 1e-4 * cam.fx:
                problem = f"fx {fx_model:.3f} px != calibrated {cam.fx:.3f} px at {self.config.width} px width"
        if problem:
            raise ConfigError(f"camera {cam.name!r} in the model is not the calibrated camera given: {problem}")
        return cid

    @property
    def num_views(self) -> int:
        """Number of cameras ``V``."""
        return len(self.cameras)

    def _draw(self, data: mujoco.MjData, opt: mujoco.MjvOption, segment: bool, depth: bool) -> None:
        """Draw every view into its tile and read the framebuffer into the buffers."""
        if self._con is None:
            raise RuntimeError("render called after close()")
        self._gl.make_current()
        scn = self._scene
        # Camera and light poses are derived by mj_camlight, which mj_kinematics skips.
        mujoco.mj_camlight(self.model, data)
        self._cam.fixedcamid = int(self.camera_ids[0])
        mujoco.mjv_updateScene(self.model, data, opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
        scn.flags[_RND.mjRND_SEGMENT] = segment
        scn.flags[_RND.mjRND_IDCOLOR] = segment
        scn.flags[_RND.mjRND_SKYBOX] = opt is self._plate_opt
        scn.flags[_RND.mjRND_SHADOW] = opt is self._plate_opt
        scn.flags[_RND.mjRND_REFLECTION] = False
        for cid, rect in zip(self.camera_ids, self._rects):
            self._cam.fixedcamid = int(cid)
            mujoco.mjv_updateCamera(self.model, data, self._cam, scn)
            mujoco.mjr_render(rect, scn, self._con)
        mujoco.mjr_readPixels(self._rgb_buf, self._depth_buf if depth else None, self._full, self._con)

    def _segment_lut(self) -> np.ndarray:
        """Map from the scene's id colour (segid + 1) to part label, for the last update."""
        scn = self._scene
        lut = np.zeros(max(256, scn.ngeom + 1), np.uint8)
        geom_type = int(mujoco.mjtObj.mjOBJ_GEOM)
        for g in scn.geoms[: scn.ngeom]:
            if g.segid >= 0 and g.objtype == geom_type and g.objid >= 0:
                lut[g.segid + 1] = self.geom_labels[g.objid]
        return lut

    def _label_samples(self) -> np.ndarray:
        """Part label of every sample of the last segmentation pass (GL row order)."""
        lut = self._segment_lut()
        if len(lut) == 256:  # ids fit the red channel
            return cv2.LUT(cv2.extractChannel(self._rgb_buf, 0), lut)
        img = self._rgb_buf.astype(np.int32)
        return lut[img[..., 0] | (img[..., 1] << 8) | (img[..., 2] << 16)]

    def _metric_depth(self, zbuf: np.ndarray) -> np.ndarray:
        """Reversed-Z depth buffer values -> camera ``z`` in metres (inf where nothing was drawn)."""
        extent = self.model.stat.extent
        znear = np.float32(self.model.vis.map.znear * extent)
        zfar = np.float32(self.model.vis.map.zfar * extent)
        c = -(zfar + znear) / (zfar - znear)
        d = -(np.float32(2) * zfar * znear) / (zfar - znear)
        c, d = np.float32(-0.5) * c - np.float32(0.5), np.float32(-0.5) * d
        with np.errstate(divide="ignore"):
            z = d / (zbuf + c)  # float32: 1e-7 relative, ample for occlusion tests and depth output
        z[zbuf <= 0] = np.inf
        return z

    def _untile(self, tiles: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Output-size grid of views in GL row order (bottom row first) -> ``out (V, H, W, ...)``
        in image order (row 0 at the top); one copy, with a cast to ``out``'s dtype."""
        H, W, V = self.config.height, self.config.width, self.num_views
        grid = tiles[::-1].reshape(self._rows, H, self._cols, W, *tiles.shape[2:]).swapaxes(1, 2)
        grid = grid.reshape(self._rows * self._cols, H, W, *tiles.shape[2:])
        np.copyto(out, grid[:V], casting="unsafe")
        return out

    def _distort(self, images: np.ndarray, interpolation: str) -> np.ndarray:
        if not self.config.distort:
            return images
        for v, cam in enumerate(self.cameras):
            if cam.k1 != 0.0:
                images[v] = distort_image(images[v], cam, interpolation)  # type: ignore[arg-type]
        return images

    @staticmethod
    def _snap(matte: np.ndarray) -> np.ndarray:
        """Undo cv2.remap's weight rounding (~1e-6) so background stays 0 and interior 1."""
        matte[matte < MATTE_SNAP] = 0.0
        matte[matte > 1.0 - MATTE_SNAP] = 1.0
        return matte

    def _centre_samples(self, samples: np.ndarray) -> np.ndarray:
        """The sample at image-order sub-pixel ``(s // 2, s // 2)`` of every pixel (GL row order)."""
        s = self.config.supersample
        return samples[s - 1 - s // 2 :: s, s // 2 :: s]

    def _box_mean(self, samples: np.ndarray) -> np.ndarray:
        """Mean of every ``s x s`` block (uint8, rounded; exact for multiples of s^2)."""
        h, w = samples.shape[0] // self.config.supersample, samples.shape[1] // self.config.supersample
        return cv2.resize(samples, (w, h), interpolation=cv2.INTER_AREA)

    def _depth_sources(self) -> np.ndarray:
        """Per output pixel, the flat index ``py * W + px`` of the pinhole pixel the
        ``nearest`` distortion takes it from (-1: outside the pinhole image, value 0).
        Found by distorting an image of indices, so it is the remap's own choice."""
        if self._source_pixels is None:
            H, W, V = self.config.height, self.config.width, self.num_views
            index = np.arange(1, H * W + 1, dtype=np.float64).reshape(H, W)  # 0 = the remap's border
            sources = self._distort(np.broadcast_to(index, (V, H, W)).copy(), "nearest")
            self._source_pixels = sources.astype(np.int64) - 1
        return self._source_pixels

    def _read_depth_at(self, view: np.ndarray, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        """Depth (m) of the last segmentation pass at output pixels ``(view, row, col)``
        (index arrays of one shape), equal to the full ``depth`` channel there."""
        s, H, W = self.config.supersample, self.config.height, self.config.width
        view, row, col = np.broadcast_arrays(np.asarray(view), np.asarray(row), np.asarray(col))
        for name, index, size in (("view", view, self.num_views), ("row", row, H), ("col", col, W)):
            if index.size and (index.dtype.kind not in "iu" or index.min() < 0 or index.max() >= size):
                raise ConfigError(f"depth_at: {name} indices must be integers in [0, {size}), got "
                                  f"{index.dtype} in [{index.min()}, {index.max()}]")
        src = self._depth_sources()[view, row, col]
        inside = src >= 0
        py, px = np.divmod(np.where(inside, src, 0), W)
        # Position in the centre-sample grid (GL row order) of _untile's inverse, then in
        # the framebuffer (_centre_samples' inverse).
        grid_r = self._rows * H - 1 - (view // self._cols) * H - py
        grid_c = (view % self._cols) * W + px
        fb_r, fb_c = s * grid_r + (s - 1 - s // 2), s * grid_c + s // 2
        zbuf = self._read_depth_blocks(fb_r.ravel(), fb_c.ravel()).reshape(src.shape)
        z = np.minimum(self._metric_depth(zbuf), self._plate_depth_tiles[grid_r, grid_c])
        return np.where(inside, z, np.float32(0.0)).astype(np.float32)

    def _read_depth_blocks(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Depth-buffer values at framebuffer ``(rows, cols)`` (GL order), reading only the
        ``DEPTH_BLOCK``-square blocks that contain them."""
        out = np.empty(len(rows), np.float32)
        block = np.stack([rows // DEPTH_BLOCK, cols // DEPTH_BLOCK], axis=1)
        keys, which = np.unique(block, axis=0, return_inverse=True)
        which = which.ravel()
        order = np.argsort(which, kind="stable")
        bounds = np.searchsorted(which[order], np.arange(len(keys) + 1))
        fb_h, fb_w = self._depth_buf.shape
        for k, (br, bc) in enumerate(keys.tolist()):
            r0, c0 = br * DEPTH_BLOCK, bc * DEPTH_BLOCK
            h, w = min(DEPTH_BLOCK, fb_h - r0), min(DEPTH_BLOCK, fb_w - c0)
            buf = np.empty((h, w), np.float32)
            mujoco.mjr_readPixels(None, buf, mujoco.MjrRect(c0, r0, w, h), self._con)
            idx = order[bounds[k] : bounds[k + 1]]
            out[idx] = buf[rows[idx] - r0, cols[idx] - c0]
        return out

    # ----------------------------------------------------------------- clean plate
    def _render_plate(self, data: mujoco.MjData) -> None:
        self._draw(data, self._plate_opt, segment=False, depth=True)
        self._plate_tiles = self._box_mean(self._rgb_buf)
        self._plate_depth_tiles = self._metric_depth(self._centre_samples(self._depth_buf))

    def clean_plates(self, data: mujoco.MjData) -> np.ndarray:
        """The views of the scene without the person (cached after the first call; the backdrop and
        props are static).

        Args:
            data: the model's state; it only places the cameras.

        Returns:
            ``(V, H, W, 3)`` uint8 RGB, distorted like the renders when ``config.distort``.
        """
        if self._plate_tiles is None:
            self._render_plate(data)
        if self._clean_plates is None:
            V, H, W = self.num_views, self.config.height, self.config.width
            plates = self._untile(self._plate_tiles, np.empty((V, H, W, 3), np.uint8))
            self._clean_plates = self._distort(plates, "linear")
        return self._clean_plates.copy()

    # ----------------------------------------------------------------- frame
    def render(self, data: mujoco.MjData, channels: Sequence[str] = DEFAULT_CHANNELS,
               depth_at: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """Render every view for the kinematic state in ``data`` (after mj_kinematics or mj_forward).

        Args:
            data: the model's state.
            channels: any of :data:`CHANNELS`.
            depth_at: integer index arrays ``(view, row, col)`` (broadcast to one shape) of output
                pixels; adds ``depth_at``, float32 of that shape, equal to ``depth[view, row, col]``
                but read back at those pixels only.

        Returns:
            A dict with the requested ``channels``: ``matte (V, H, W)`` float32 in [0, 1];
            ``labels (V, H, W)`` uint8 (0 background, k = ``segment_names[k - 1]``);
            ``rgb (V, H, W, 3)`` uint8; ``depth (V, H, W)`` float32 camera-frame ``z`` in metres
            (inf where nothing is drawn); and always ``foreground_pixels (V,)`` int64 (pixels with
            matte > 0) and ``visible (V,)`` bool (the view sees some part of the person). Images
            are row 0 at the top, distorted when ``config.distort``.

        Raises:
            ConfigError: an unknown channel, or ``depth_at`` indices outside the views or images.
            RuntimeError: the renderer was closed.
        """
        check_channels(channels)
        need_depth = "depth" in channels or depth_at is not None
        if "rgb" in channels and self._plate_tiles is None or need_depth and self._plate_depth_tiles is None:
            self._render_plate(data)
        s, H, W, V = self.config.supersample, self.config.height, self.config.width, self.num_views
        self._draw(data, self._seg_opt, segment=True, depth="depth" in channels)
        out: dict[str, np.ndarray] = {}
        if depth_at is not None:  # before the RGB pass overwrites the depth buffer
            out["depth_at"] = self._read_depth_at(*depth_at)
        labels_ss = self._label_samples()
        # Humanoid samples get the value Q = q s^2, so the block mean is exactly q * hits.
        q = 255 // (s * s)
        hit = cv2.threshold(labels_ss, 0, q * s * s, cv2.THRESH_BINARY)[1]
        hits_q = self._box_mean(hit)
        matte = self._untile(hits_q, np.empty((V, H, W), np.float32))
        matte /= np.float32(q * s * s)  # exactly k / s^2 (a multiply by the reciprocal is not)
        out["matte"] = self._snap(self._distort(matte, "linear"))
        if "labels" in channels:
            labels = self._untile(self._centre_samples(labels_ss), np.empty((V, H, W), np.uint8))
            out["labels"] = self._distort(labels, "nearest")
        if "depth" in channels:
            z = np.minimum(self._metric_depth(self._centre_samples(self._depth_buf)), self._plate_depth_tiles)
            out["depth"] = self._distort(self._untile(z, np.empty((V, H, W), np.float32)), "nearest")
        if "rgb" in channels:
            out["rgb"] = self._distort(self._composite(data, hit, hits_q, q * s * s), "linear")
        fg = (out["matte"] > 0).sum(axis=(1, 2))
        if "matte" not in channels:
            del out["matte"]
        out["foreground_pixels"] = fg
        out["visible"] = fg > 0
        return out

    def _composite(self, data: mujoco.MjData, hit: np.ndarray, hits_q: np.ndarray, full: int) -> np.ndarray:
        """Person colour averaged over its samples plus ``(1 - matte)`` clean plate, ``(V, H, W, 3)``.

        ``hit``: per sample, nonzero on the humanoid; ``hits_q``: per pixel ``full * matte``.
        """
        H, W, V = self.config.height, self.config.width, self.num_views
        self._draw(data, self._rgb_opt, segment=False, depth=False)
        person = self._box_mean(cv2.bitwise_and(self._rgb_buf, self._rgb_buf, mask=hit))
        empty = np.uint8(full) - hits_q
        background = cv2.multiply(self._plate_tiles, cv2.merge([empty, empty, empty]), scale=1.0 / full)
        return self._untile(cv2.add(person, background), np.empty((V, H, W, 3), np.uint8))
