"""A simulated 2D pose detector (an OpenPose stand-in) and belief maps.

Per view and joint the detector reports a pixel, a confidence and whether it detected the
joint (:class:`Detections2D`), for the joints it has keypoints for (a preset's ``absent``
joints, e.g. OpenPose's missing spine, are left out of its output). The simulation starts
from the true joints projected into each camera (:meth:`Camera.project`, distortion
included) and corrupts them like a real detector. Per frame (parameters:
:class:`~synthcap.vision.detector_config.DetectorConfig`, presets in
``sim_assets/detectors/``):

- **occlusion**: a joint is *occluded* in a view when most pixels of a small patch around
  its projection show something else: a pixel "sees" the joint when its rendered part label
  is the joint's segment or a neighbouring one (joints sit on segment boundaries), or when
  its rendered depth is not more than ``depth_tolerance`` m in front of the joint (the body
  surface lies a limb radius in front of the joint centre). A prop or another limb in front
  fails both. Whether a joint is occluded is decided from the render, never at random;
  occluded joints are then missed with probability ``miss_occluded`` (1: always), visible
  ones with the small ``miss_visible`` (detector failures). An occluded joint that is still
  reported is a guess from the body around it: extra white error ``occluded_error``.
- **localisation jitter**: Gaussian, per joint sd ``jitter * JOINT_SIZE_M[joint]`` metres
  at the joint, converted to pixels by ``f / depth`` (far joints jitter less in pixels):
  the heat map's quantisation and the per-image part of the network's error.
- **left/right swaps**: per view, frame and limb pair (arms, legs) with ``swap_probability``
  the left and right limb's detections trade places (with their confidences: a swapped
  limb is reported as confidently as a right one).
- **false detections on clutter**: Poisson(``false_detections``) spurious peaks per view at
  random background pixels (label 0 when labels are given), each for a random joint, with
  a low confidence in ``false_confidence``.
- **confidence**: ``N(confidence, confidence_sd)`` clipped to [0.05, 1], with Pearson
  correlation ``-confidence_error_correlation`` to the size of the detection's random error
  (drift, jitter, occlusion guess; 0: the score says nothing about the error; the
  systematic offsets, swaps and lures are errors the detector is sure of); missed joints 0.

Errors that persist over frames (systematic keypoint offsets, drift, persistent swaps,
missed bursts, lures on props and clutter) come from a per-take
:class:`~synthcap.vision.detector_track.DetectorTrack` (that module explains each); a
frame's share of it is passed as ``track``.

Belief maps (:func:`belief_maps`) are Gaussians of amplitude ``confidence`` at each peak,
width per joint ``sigma = JOINT_SIZE_M[joint] * sigma_scale * f / depth`` px (so the width
follows distance and image size), evaluated only in a ``TRUNCATE``-sigma window around each
peak. Pixels use the pixel-centre convention of :mod:`synthcap.cameras.model`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Iterator, Sequence

import mujoco
import numpy as np

from synthcap.body.segments import SEGMENTS, TC21_SEGMENT
from synthcap.cameras.model import Camera, CameraArray
from synthcap.errors import ConfigError, InputFormatError
from synthcap.motion.joint_sets import JOINT_SETS, TC17, TC21, TC21_PARENTS, find_name_table
from synthcap.vision.detector_config import DETECTOR_PRESETS, DetectorConfig, detector_preset
from synthcap.vision.detector_track import DetectorTrack, TrackFrame, limb_pairs, simulate_track

TRUNCATE = 3.0  # belief Gaussians are cut at this many sigmas
# Physical size (m) of a joint's belief blob: about the radius of the body part around it.
JOINT_SIZE_M: dict[str, float] = {
    "Hips": 0.07, "Spine": 0.07, "Spine1": 0.07, "Spine2": 0.07, "Spine3": 0.07, "Neck": 0.045, "Head": 0.06,
    "RightShoulder": 0.05, "LeftShoulder": 0.05, "RightArm": 0.045, "LeftArm": 0.045,
    "RightForeArm": 0.04, "LeftForeArm": 0.04, "RightHand": 0.035, "LeftHand": 0.035,
    "RightUpLeg": 0.06, "LeftUpLeg": 0.06, "RightLeg": 0.045, "LeftLeg": 0.045,
    "RightFoot": 0.04, "LeftFoot": 0.04,
}  # fmt: skip


@dataclass
class Detections2D:
    """2D joint detections of one frame in ``V`` views.

    joint_names: the ``J`` joints (e.g. TC17). pixels: ``(V, J, 2)`` (u, v), pixel-centre
    convention. confidence: ``(V, J)`` float32 in [0, 1], 0 where not detected. detected:
    ``(V, J)`` bool. sigma: ``(V, J)`` belief width in px (None: the caller gives one).
    clutter: ``(K, 4)`` spurious peaks ``(view, joint, u, v)``; clutter_confidence ``(K,)``.
    occluded / swapped / lured: simulation truth (``(V, J)``, ``(V, pairs)``, ``(V, J)``: the
    keypoint sits on a prop or clutter point), None for real input.
    """

    joint_names: tuple[str, ...]
    pixels: np.ndarray
    confidence: np.ndarray
    detected: np.ndarray
    sigma: np.ndarray | None = None
    clutter: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 4)))
    clutter_confidence: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, np.float32))
    occluded: np.ndarray | None = None
    swapped: np.ndarray | None = None
    lured: np.ndarray | None = None

    @property
    def visible(self) -> np.ndarray:
        """``(V, J)`` bool: the detector reports the joint (alias of ``detected``)."""
        return self.detected

    @property
    def num_views(self) -> int:
        """The number ``V`` of views."""
        return self.pixels.shape[0]

    def scaled(self, sx: float, sy: float) -> "Detections2D":
        """The detections in an image resized by ``(sx, sy)``, the way :meth:`Camera.scaled` maps
        pixels (edge coordinates scale: ``u' = (u + 0.5) sx - 0.5``); sigma scales by the mean factor.

        Args:
            sx: new width / old width.
            sy: new height / old height.

        Returns:
            A new :class:`Detections2D` (pixels and clutter moved, sigma float32 scaled).
        """
        factor = np.array([sx, sy])
        pixels = (self.pixels + 0.5) * factor - 0.5
        clutter = self.clutter.copy()
        clutter[:, 2:] = (clutter[:, 2:] + 0.5) * factor - 0.5
        sigma = None if self.sigma is None else (self.sigma * np.float32((sx + sy) / 2)).astype(np.float32)
        return dataclasses.replace(self, pixels=pixels, clutter=clutter, sigma=sigma)

    def select(self, joint_names: Sequence[str]) -> "Detections2D":
        """The detections of ``joint_names`` only (a subset of this one's, in the given
        order); clutter peaks of the other joints are dropped. ``swapped`` (per limb pair) is kept."""
        missing = [n for n in joint_names if n not in self.joint_names]
        if missing:
            raise ConfigError(f"Detections2D.select: joints {missing} are not among {self.joint_names}")
        idx = np.array([self.joint_names.index(n) for n in joint_names], np.int64)
        remap = np.full(len(self.joint_names), -1, np.int64)
        remap[idx] = np.arange(len(idx))
        keep = remap[self.clutter[:, 1].astype(np.int64)] >= 0 if len(self.clutter) else np.zeros(0, bool)
        clutter = self.clutter[keep].copy()
        clutter[:, 1] = remap[clutter[:, 1].astype(np.int64)]
        pick = lambda a: None if a is None else a[:, idx]  # noqa: E731
        return dataclasses.replace(self, joint_names=tuple(joint_names), pixels=self.pixels[:, idx],
                                   confidence=self.confidence[:, idx], detected=self.detected[:, idx],
                                   sigma=pick(self.sigma), clutter=clutter, clutter_confidence=self.clutter_confidence[keep],
                                   occluded=pick(self.occluded), lured=pick(self.lured))


def detector_joints(config: DetectorConfig, joint_names: Sequence[str] = TC17) -> tuple[str, ...]:
    """The joints of ``joint_names`` (default TC17) the detector of ``config`` reports: its
    preset's ``absent`` ones left out, order kept.
    """
    return tuple(n for n in joint_names if n not in config.absent)


# ----------------------------------------------------------------------- joints and segments
def joint_positions(model: mujoco.MjModel, data: mujoco.MjData, site_names: Sequence[str], skeleton_names: Sequence[str],
                    joint_set: str = "tc17", prefix: str = "") -> np.ndarray:
    """The world positions of the evaluation joints of a posed humanoid, from its joint sites
    through the skeleton's name table.

    Args:
        model: the MuJoCo model.
        data: its data after ``mj_forward`` (``site_xpos`` current).
        site_names: the joint site of each skeleton joint (``Humanoid.site_names``, skeleton order).
        skeleton_names: the rig's joint names (its name table is looked up from them).
        joint_set: ``"tc21"`` / ``"tc17"`` / ``"tc16"``.
        prefix: the sites' name prefix in the model (an attached humanoid's).

    Returns:
        ``(J, 3)`` metres, world frame (Z-up).

    Raises:
        ConfigError: the model lacks one of the sites.
        NameTableError: the rig has no name table.
    """
    idx = find_name_table(tuple(skeleton_names)).indices(tuple(skeleton_names), joint_set)
    ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, prefix + site_names[i]) for i in idx])
    if (ids < 0).any():
        raise ConfigError(f"joint_positions: model lacks sites {[site_names[i] for i, k in zip(idx, ids) if k < 0]}")
    return data.site_xpos[ids].copy()


def _segment_neighbours() -> dict[str, set[str]]:
    nb: dict[str, set[str]] = {s: {s} for s in SEGMENTS}
    for j, p in enumerate(TC21_PARENTS):
        if p >= 0:
            a, b = TC21_SEGMENT[TC21[j]], TC21_SEGMENT[TC21[p]]
            nb[a].add(b)
            nb[b].add(a)
    return nb


SEGMENT_NEIGHBOURS = _segment_neighbours()


def joint_label_sets(joint_names: Sequence[str], segment_names: Sequence[str] = SEGMENTS) -> np.ndarray:
    """Which part labels may cover a joint when it is seen: its segment and the neighbouring ones.

    Args:
        joint_names: ``J`` TC21 joint names.
        segment_names: the ``L`` part labels 1..L of the label image, in order.

    Returns:
        ``(J, L + 1)`` bool (column 0: background, never True).

    Raises:
        ConfigError: a name is not a TC21 joint.
    """
    table = np.zeros((len(joint_names), len(segment_names) + 1), bool)
    for j, name in enumerate(joint_names):
        if name not in TC21_SEGMENT:
            raise ConfigError(f"joint {name!r} is not a TC21 joint; detector joints must come from {sorted(JOINT_SETS)}")
        for seg in SEGMENT_NEIGHBOURS[TC21_SEGMENT[name]]:
            if seg in segment_names:
                table[j, segment_names.index(seg) + 1] = True
    return table


def occlusion_patches(pixels: np.ndarray, width: int, height: int,
                      radius: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pixels the occlusion test looks at: the ``(2 radius + 1)^2`` patch around the
    rounded projection of every joint, clipped to the image.

    Args:
        pixels: ``(V, J, 2)`` (u, v) px, pixel-centre convention.
        width: image width, px.
        height: image height, px.
        radius: the patch's half width, px.

    Returns:
        Index arrays ``(view (V, 1, 1), row (V, J, P), col (V, J, P))`` into ``(V, H, W)`` images,
        P = (2 radius + 1)^2.
    """
    off = np.arange(-radius, radius + 1)
    dv, du = np.meshgrid(off, off, indexing="ij")
    u = np.clip(np.rint(pixels[..., 0])[..., None].astype(int) + du.ravel(), 0, width - 1)  # (V, J, P)
    v = np.clip(np.rint(pixels[..., 1])[..., None].astype(int) + dv.ravel(), 0, height - 1)
    return np.arange(pixels.shape[0])[:, None, None], v, u


def occlusion(pixels: np.ndarray, depth: np.ndarray, labels: np.ndarray, depth_image: np.ndarray | None,
              label_sets: np.ndarray, tolerance: float, radius: int = 1,
              patch_depth: np.ndarray | None = None) -> np.ndarray:
    """Which joints are occluded (module docstring): fewer than half the patch's pixels show
    one of the joint's labels or a surface no nearer than the joint (less ``tolerance``).

    Args:
        pixels: ``(V, J, 2)`` (u, v) px of the joints.
        depth: ``(V, J)`` the joints' camera depth, metres (inf: behind the camera).
        labels: ``(V, H, W)`` rendered part labels (0: background).
        depth_image: ``(V, H, W)`` rendered camera depth, metres (unused with ``patch_depth``).
        label_sets: ``(J, L + 1)`` bool (:func:`joint_label_sets`).
        tolerance: metres a surface may lie in front of the joint and still count as its own.
        radius: the patch's half width, px.
        patch_depth: ``(V, J, P)`` the rendered depth at the pixels of :func:`occlusion_patches`
            only (what the renderer's ``depth_at`` reads back), instead of ``depth_image``.

    Returns:
        ``(V, J)`` bool, True where occluded.
    """
    V, H, W = labels.shape
    view, v, u = occlusion_patches(pixels, W, H, radius)
    lab = labels[view, v, u]
    joint = np.arange(pixels.shape[1])[None, :, None]
    seen_depth = depth_image[view, v, u] if patch_depth is None else patch_depth
    sees = label_sets[joint, lab] | (seen_depth >= depth[..., None] - tolerance)
    return sees.mean(axis=-1) < 0.5


def occlusion_probe_pixels(joints: np.ndarray, cameras: Sequence[Camera],
                           radius: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`occlusion_patches` of 3D joints in the cameras (at the image size): the output
    pixels whose depth :func:`simulate_detections` needs, known before rendering.

    Args:
        joints: ``(J, 3)`` world positions, metres.
        cameras: ``V`` cameras, all of one image size.
        radius: the patch's half width, px.

    Returns:
        ``(view, row, col)`` index arrays, each broadcast to ``(V, J, P)``.

    Raises:
        ConfigError: the cameras differ in image size.
    """
    cams = CameraArray.from_cameras(list(cameras))
    _check_same_size(cams)
    pixels = cams.project(np.asarray(joints, dtype=np.float64)).pixels
    view, v, u = occlusion_patches(pixels, int(cams.width[0]), int(cams.height[0]), radius)
    return np.broadcast_to(view, v.shape), v, u


def _check_same_size(cams: CameraArray) -> None:
    if len(set(zip(cams.height.tolist(), cams.width.tolist()))) != 1:
        raise ConfigError("occlusion probes need cameras of one image size")


# ----------------------------------------------------------------------- the detector
def simulate_detections(
    joints: np.ndarray,
    cameras: Sequence[Camera],
    config: DetectorConfig,
    rng: np.random.Generator,
    labels: np.ndarray | None = None,
    depth: np.ndarray | None = None,
    joint_names: Sequence[str] = TC17,
    segment_names: Sequence[str] = SEGMENTS,
    patch_depth: np.ndarray | None = None,
    track: TrackFrame | None = None,
) -> Detections2D:
    """Detect 3D joints in every camera (at the rendered image size), as a CNN 2D pose
    detector would (module docstring).

    Args:
        joints: ``(J, 3)`` world positions, metres (Z-up), one per ``joint_names``.
        cameras: the ``V`` cameras at the rendered image size.
        config: the detector preset.
        rng: the frame's draws.
        labels: ``(V, H, W)`` rendered part labels, for occlusion; without them (and a depth)
            no joint counts as occluded and ``miss_occluded`` has no effect.
        depth: ``(V, H, W)`` rendered camera depth, metres.
        joint_names: the ``J`` joints (TC21 names).
        segment_names: the part labels 1..L of ``labels``.
        patch_depth: ``(V, J, P)`` instead of ``depth``, the rendered depth at the pixels of
            :func:`occlusion_probe_pixels` only (same result, no full depth image needed).
        track: this frame's share of the take's :class:`DetectorTrack` (``track.frame(t)``);
            a preset with persistent errors and no track draws a one-frame track from ``rng``
            (a frame with the right marginal statistics, nothing carried over).

    Returns:
        The :class:`Detections2D` of the joints the detector has (:func:`detector_joints`):
        pixels (u, v) px, confidence float32, sigma px, and the simulation truth.

    Raises:
        InputFormatError: ``joints``, ``labels``, ``depth`` or ``patch_depth`` have the wrong
            shape, or the images are not at the cameras' size.
    """
    joint_names = tuple(joint_names)
    joints = np.asarray(joints, dtype=np.float64)
    if joints.shape != (len(joint_names), 3):
        raise InputFormatError(f"joints must have shape ({len(joint_names)}, 3) for {len(joint_names)} joint names, got {joints.shape}")
    cams = CameraArray.from_cameras(list(cameras))
    for name, image in (("labels", labels), ("depth", depth)):
        if image is not None:
            _check_views(image, cams, name)
    if track is None and config.temporal:
        track = simulate_track(config, joints[None], joint_names, cameras, rng).frame(0)
    track = track if track is not None else TrackFrame()
    proj = cams.project(joints)
    V, J = proj.depth.shape
    z = np.where(proj.in_front, proj.depth, np.inf)
    size_px = _joint_sizes_px(joint_names, cams, z)
    if patch_depth is not None and patch_depth.shape != (V, J, (2 * config.patch_radius + 1) ** 2):
        raise InputFormatError(f"patch_depth must have shape (V, J, P) = {(V, J, (2 * config.patch_radius + 1) ** 2)}, "
                               f"got {patch_depth.shape}: the depth at occlusion_probe_pixels(joints, cameras, "
                               f"{config.patch_radius})")
    if labels is not None and (depth is not None or patch_depth is not None):
        occluded = occlusion(proj.pixels, z, labels, depth, joint_label_sets(joint_names, segment_names),
                             config.depth_tolerance, config.patch_radius, patch_depth) & proj.in_image
    else:
        occluded = np.zeros((V, J), bool)
    keypoints = proj if track.offsets is None else cams.project(joints + track.offsets)
    miss_p = np.where(occluded, config.miss_occluded, config.miss_visible)
    draw = rng.random((V, J))
    if track.occlusion_draw is not None:
        draw = np.where(occluded, track.occlusion_draw, draw)
    detected = keypoints.in_image & (draw >= miss_p)
    if track.lost is not None:
        detected &= ~track.lost
    white = rng.normal(size=(V, J, 2))
    pixels = keypoints.pixels + white * (config.jitter * size_px)[..., None]
    conf = rng.normal(config.confidence, config.confidence_sd, (V, J)) if config.confidence_sd > 0 \
        else np.full((V, J), config.confidence)
    pairs = limb_pairs(joint_names)
    swapped = rng.random((V, len(pairs))) < config.swap_probability
    if track.swapped is not None:
        swapped = swapped | track.swapped
    clutter, clutter_conf = _clutter(config, rng, V, J, cams, labels)
    error = _persistent_error(config, track, occluded, rng)  # (V, J, 2) sizes, beyond the white jitter
    if error is not None:
        pixels = pixels + error * size_px[..., None]
    if config.confidence_error_correlation != 0 and config.confidence_sd > 0:
        conf = _error_correlated(conf, white * config.jitter + (0 if error is None else error), occluded, config)
    if config.confidence_sd > 0:
        conf = np.clip(conf, 0.05, 1.0)
    for k, (r, l) in enumerate(pairs):
        views = np.flatnonzero(swapped[:, k])[:, None]
        for arr in (pixels, conf, detected):
            arr[views, r], arr[views, l] = arr[views, l].copy(), arr[views, r].copy()
    lured = _apply_lures(track.lures, cams, labels, pixels, conf, detected)
    conf = np.where(detected, conf, 0.0).astype(np.float32)
    sigma = (config.sigma_scale * size_px).astype(np.float32)
    det = Detections2D(joint_names, pixels, conf, detected, sigma, clutter, clutter_conf, occluded, swapped, lured)
    present = detector_joints(config, joint_names)
    return det if len(present) == J else det.select(present)


def _persistent_error(config: DetectorConfig, track: TrackFrame, occluded: np.ndarray,
                      rng: np.random.Generator) -> np.ndarray | None:
    """``(V, J, 2)`` sizes: the track's drift plus the guess error of occluded joints (None: neither)."""
    error = None if track.drift is None else np.asarray(track.drift, np.float64)
    if config.occluded_error > 0:
        guess = rng.normal(size=occluded.shape + (2,)) * (config.occluded_error * occluded)[..., None]
        error = guess if error is None else error + guess
    return error


def _error_correlated(conf: np.ndarray, error: np.ndarray, occluded: np.ndarray, config: DetectorConfig) -> np.ndarray:
    """Confidences ``N(confidence, confidence_sd)`` (``conf (V, J)``, unclipped) remixed so that
    their correlation with the random error's size ``|error| (V, J)`` (sizes) is
    ``-confidence_error_correlation``: the error size is standardised with its Rayleigh mean
    and sd (per-axis variance: jitter^2 + drift sd^2 + occluded_error^2 where occluded)."""
    rho = config.confidence_error_correlation
    var = config.jitter**2 + config.drift.sd**2 + np.where(occluded, config.occluded_error**2, 0.0)
    sd = np.sqrt(var)
    size = np.linalg.norm(error, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        z_error = np.where(sd > 0, (size - sd * np.sqrt(np.pi / 2)) / (sd * np.sqrt(2 - np.pi / 2)), 0.0)
    z_noise = (conf - config.confidence) / config.confidence_sd
    return config.confidence + config.confidence_sd * (np.sqrt(1 - rho * rho) * z_noise - rho * z_error)


def _apply_lures(lures: tuple, cams: CameraArray, labels: np.ndarray | None, pixels: np.ndarray, conf: np.ndarray,
                 detected: np.ndarray) -> np.ndarray | None:
    """Put the keypoint of every active lure on its scene point where that point is in front
    of the camera, in the image and (with labels) not covered by the performer; in place.
    Returns the ``(V, J)`` lured mask (None without lures)."""
    if not lures:
        return None
    lured = np.zeros(detected.shape, bool)
    views = np.array([v for v, _, _, _ in lures], np.int64)
    proj = cams.project(np.array([p for _, _, p, _ in lures], np.float64))  # (V, E)
    for e, (v, j, _, confidence) in enumerate(lures):
        px = proj.pixels[views[e], e]
        if not proj.in_image[views[e], e]:
            continue
        if labels is not None and labels[v, int(np.rint(px[1])), int(np.rint(px[0]))] != 0:
            continue
        pixels[v, j], conf[v, j], detected[v, j], lured[v, j] = px, confidence, True, True
    return lured


def _check_views(image: np.ndarray, cams: CameraArray, what: str) -> None:
    """``image (V, H, W)`` must have one view per camera at the cameras' image size."""
    V = len(cams)
    if image.ndim != 3 or image.shape[0] != V:
        raise InputFormatError(f"{what} must have shape (V={V}, H, W), got {image.shape}")
    sizes = set(zip(cams.height.tolist(), cams.width.tolist()))
    if sizes != {image.shape[1:]}:
        raise InputFormatError(
            f"{what} images are {image.shape[2]}x{image.shape[1]} but the cameras are "
            f"{sorted(f'{w}x{h}' for h, w in sizes)}: give the cameras at the image size (Camera.scaled)")


def _joint_sizes_px(joint_names: Sequence[str], cams: CameraArray, z: np.ndarray) -> np.ndarray:
    """``(V, J)`` JOINT_SIZE_M in pixels at depth ``z``; a joint behind the camera gets the
    median of its view's other joints (1 % of the image height if none), so clutter peaks
    drawn for it still have a width."""
    size = np.array([JOINT_SIZE_M[n] for n in joint_names])[None] * cams.fy[:, None] / z
    for v in np.flatnonzero(~np.isfinite(z).all(axis=1) | (size <= 0).any(axis=1)):
        ok = np.isfinite(z[v]) & (size[v] > 0)
        size[v, ~ok] = np.median(size[v, ok]) if ok.any() else 0.01 * cams.height[v]
    return size


def _clutter(config: DetectorConfig, rng: np.random.Generator, V: int, J: int, cams: CameraArray,
             labels: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    rows = []
    for v in range(V):
        n = rng.poisson(config.false_detections) if config.false_detections > 0 else 0
        if n == 0:
            continue
        if labels is not None:
            bg = np.flatnonzero(labels[v].ravel() == 0)
            flat = bg[rng.integers(len(bg), size=n)] if len(bg) else rng.integers(labels[v].size, size=n)
            y, x = np.divmod(flat, labels.shape[2])
        else:
            x, y = rng.integers(cams.width[v], size=n), rng.integers(cams.height[v], size=n)
        rows.append(np.stack([np.full(n, v), rng.integers(J, size=n), x, y], axis=1).astype(np.float64))
    clutter = np.concatenate(rows) if rows else np.zeros((0, 4))
    conf = rng.uniform(*config.false_confidence, size=len(clutter)).astype(np.float32)
    return clutter, conf


# ----------------------------------------------------------------------- belief maps
def _sigmas(detections: Detections2D, sigma: float | np.ndarray | None) -> np.ndarray:
    shape = detections.confidence.shape
    if sigma is None:
        if detections.sigma is None:
            raise ConfigError("belief_maps: these detections carry no sigma; pass sigma (px)")
        return np.broadcast_to(detections.sigma, shape)
    s = np.broadcast_to(np.asarray(sigma, dtype=np.float32), shape)
    if not (s > 0).all():
        raise ConfigError(f"belief_maps: sigma must be > 0 px, got min {s.min()}")
    return s


def peaks(detections: Detections2D, sigma: float | np.ndarray | None = None) -> Iterator[tuple[int, int, float, float, float, float]]:
    """Every peak of the belief maps: detections, then clutter (its width is the joint's sigma
    in that view).

    Args:
        detections: one frame's detections.
        sigma: px, scalar or ``(V, J)``; None: the detections' own.

    Yields:
        ``(view, joint, u, v, sigma_px, amplitude)``, u / v px, amplitude the confidence.

    Raises:
        ConfigError: no ``sigma`` given and none carried, or a sigma <= 0.
    """
    for row in zip(*(a.tolist() for a in _peak_arrays(detections, sigma))):
        yield row


def _peak_arrays(detections: Detections2D, sigma: float | np.ndarray | None) -> tuple[np.ndarray, ...]:
    """:func:`peaks` as arrays: view, joint (int64), u, v, sigma (float64), amplitude (float32)."""
    s = _sigmas(detections, sigma)
    vj = np.argwhere(detections.detected & (detections.confidence > 0))
    clutter = detections.clutter
    view = np.concatenate([vj[:, 0], clutter[:, 0].astype(np.int64)])
    joint = np.concatenate([vj[:, 1], clutter[:, 1].astype(np.int64)])
    u = np.concatenate([detections.pixels[vj[:, 0], vj[:, 1], 0], clutter[:, 2]]).astype(np.float64)
    v = np.concatenate([detections.pixels[vj[:, 0], vj[:, 1], 1], clutter[:, 3]]).astype(np.float64)
    amp = np.concatenate([detections.confidence[vj[:, 0], vj[:, 1]], detections.clutter_confidence]).astype(np.float32)
    return view, joint, u, v, s[view, joint].astype(np.float64), amp


def gaussian_window(u: float, v: float, sigma: float, width: int, height: int) -> tuple[slice, slice, np.ndarray] | None:
    """The Gaussian ``exp(-d^2 / 2 sigma^2)`` at ``(u, v)`` on the pixels within ``TRUNCATE`` sigma.

    Args:
        u: centre column, px (pixel-centre convention).
        v: centre row, px.
        sigma: width, px.
        width: image width, px.
        height: image height, px.

    Returns:
        ``(rows, cols, patch)``: the window's slices and its float32 values, or None when the
        window misses the image.
    """
    windows = list(_windows(np.array([u], float), np.array([v], float), np.array([sigma], float), width, height))
    return windows[0][1:] if windows else None


def gaussian_windows(detections: Detections2D, width: int, height: int, sigma: float | np.ndarray | None = None,
                     ) -> Iterator[tuple[int, int, slice, slice, np.ndarray, np.float32]]:
    """:func:`gaussian_window` of every peak of :func:`peaks`, in the same order (peaks whose
    window misses the image are left out), the Gaussians' factors evaluated for all peaks at once.

    Args:
        detections: one frame's detections.
        width: image width, px.
        height: image height, px.
        sigma: px, scalar or ``(V, J)``; None: the detections' own.

    Yields:
        ``(view, joint, rows, cols, patch, amplitude)``.

    Raises:
        ConfigError: no ``sigma`` given and none carried, or a sigma <= 0.
    """
    view, joint, u, v, sd, amp = _peak_arrays(detections, sigma)
    for i, rows, cols, patch in _windows(u, v, sd, width, height):
        yield int(view[i]), int(joint[i]), rows, cols, patch, amp[i]


def _windows(u: np.ndarray, v: np.ndarray, sigma: np.ndarray, width: int,
             height: int) -> Iterator[tuple[int, slice, slice, np.ndarray]]:
    """``(index, rows, cols, patch)`` of the Gaussians at ``(u, v) (N,)`` px of width ``sigma
    (N,)`` px that touch the image; float32 factors ``exp(k (x - u)^2)``, one ``exp`` per axis
    for all N (a patch is the outer product of its row and column factors)."""
    r = TRUNCATE * sigma
    c0, c1 = np.maximum(np.ceil(u - r), 0).astype(np.int64), np.minimum(np.floor(u + r) + 1, width).astype(np.int64)
    r0, r1 = np.maximum(np.ceil(v - r), 0).astype(np.int64), np.minimum(np.floor(v + r) + 1, height).astype(np.int64)
    keep = np.flatnonzero((c0 < c1) & (r0 < r1))
    if len(keep) == 0:
        return
    k = (-0.5 / (sigma * sigma)).astype(np.float32)[keep, None]
    gx = _gaussian_factors(c0[keep], c1[keep], u[keep], k)
    gy = _gaussian_factors(r0[keep], r1[keep], v[keep], k)
    for n, i in enumerate(keep.tolist()):
        patch = np.outer(gy[n, : r1[i] - r0[i]], gx[n, : c1[i] - c0[i]])
        yield i, slice(int(r0[i]), int(r1[i])), slice(int(c0[i]), int(c1[i])), patch


def _gaussian_factors(lo: np.ndarray, hi: np.ndarray, centre: np.ndarray, k: np.ndarray) -> np.ndarray:
    """``(N, max(hi - lo))`` float32 ``exp(k (x - centre)^2)`` at pixels ``x = lo, lo + 1, ...``
    (entries of a row past ``hi - lo`` are padding)."""
    x = (lo[:, None] + np.arange(int((hi - lo).max()))[None]).astype(np.float32)
    return np.exp(k * (x - centre.astype(np.float32)[:, None]) ** 2)


def belief_maps(detections: Detections2D, width: int, height: int, sigma: float | np.ndarray | None = None) -> np.ndarray:
    """Belief maps: per peak a Gaussian of amplitude = confidence (the maximum where peaks overlap).

    Args:
        detections: one frame's detections (``V`` views, ``J`` joints).
        width: map width, px.
        height: map height, px.
        sigma: px, scalar or ``(V, J)``; None: the detections' own.

    Returns:
        ``(V, J, H, W)`` float32 in [0, 1].

    Raises:
        ConfigError: no ``sigma`` given and none carried, or a sigma <= 0.
    """
    V, J = detections.confidence.shape
    maps = np.zeros((V, J, height, width), np.float32)
    for v, j, rows, cols, patch, amp in gaussian_windows(detections, width, height, sigma):
        target = maps[v, j, rows, cols]
        np.maximum(target, np.multiply(patch, amp, out=patch), out=target)
    return maps
