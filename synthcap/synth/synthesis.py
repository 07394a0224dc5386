"""The one code path that produces a synthetic take: :class:`TakeSpec` in, :class:`Sample` s out.

Both the dataset generator (:mod:`synthcap.synth.generate`) and the Gymnasium environment
use :class:`TakeSynthesizer`; there is no second implementation of a frame.

Pipeline of a take (everything seeded from ``TakeSpec.seed``):

1. the motion source is imported (:func:`synthcap.motion.sources.load_motion`, 60 Hz),
   cut to ``frames``, optionally scaled to ``height`` metres;
2. a calibration T-pose (1.5 s + 0.5 s blend) is prepended for the IMUs only: the 13 IMUs
   are simulated over the whole prefixed take and calibrated on the T-pose, then the
   prefix is dropped, so frame 0 of the take is frame 0 of the (cut) motion;
3. the humanoid (body-shape preset, optional random girths), the cameras (a named rig or
   ``"random"``), the plate and random occluders are compiled into one scene;
4. per frame: the in-process :class:`MultiViewRenderer` renders the ideal matte (plus the
   labels, depth and RGB the spec needs); the matte is the ideal one or background
   subtraction of the RGB against the clean plates (``matte_source``); the matte fault
   preset is applied; the simulated 2D detector sees the ``tc17`` joints and its belief
   maps become the semantic channels.

Per-frame randomness comes from ``default_rng([seed, stream, t])``, so ``sample(t)`` is the
same whatever order frames are asked in (random access for the environment).

Ground-truth joints are the TC21 joints of the take's skeleton, world metres (Z up); a TC21
joint the rig has no counterpart for (no name-table entry, e.g. ``Spine2`` on some rigs)
is NaN in every frame.

What made the take travels with it: the resolved assets (:mod:`synthcap.synth.take_inputs`)
as tables with their digest (:func:`input_record`, :mod:`synthcap.data.provenance`), and the
performer's motion itself (``TakeInfo.performer``), so the solve, the baselines and the
exports read the take alone and never re-run this module.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import PurePath
from typing import Any, Iterator

import mujoco
import numpy as np

from synthcap.body.humanoid import build_humanoid_for_motion
from synthcap.body.shapes import random_body_shape
from synthcap.cameras.rigs import random_rig, read_rig
from synthcap.data.provenance import inputs_digest
from synthcap.data.sample import Sample, TakeInfo
from synthcap.errors import ConfigError
from synthcap.imu.readings import ImuCalibration, ImuReadings
from synthcap.imu.simulate import simulate_take_imus
from synthcap.motion.joint_sets import TC17, TC21
from synthcap.motion.placement import fit_motion
from synthcap.motion.procedural.anthropometry import performer_motion, sample_segment_scales, standing_height
from synthcap.motion.skeleton import Motion
from synthcap.motion.sources import load_motion
from synthcap.motion.tc21 import tc21_positions
from synthcap.random_streams import frame_rng, take_rng, take_rngs
from synthcap.render.renderer import MultiViewRenderer, RenderConfig
from synthcap.render.scene import HUMAN_PREFIX, SceneConfig, build_scene
from synthcap.replay import KinematicReplay
from synthcap.synth.take_inputs import RANDOM_RIG, TakeInputs, resolve_take_inputs
from synthcap.vision.centring import CentringConfig
from synthcap.vision.detector2d import detector_joints, occlusion_probe_pixels, simulate_detections
from synthcap.vision.detector_track import simulate_track
from synthcap.vision.frame_hull import FrameHull
from synthcap.vision.matte_faults import FaultContext, apply_faults, apply_frame_faults, enabled_matte_faults
from synthcap.vision.matting import background_subtraction_matte
from synthcap.vision.occluders import OccluderConfig, random_occluders
from synthcap.vision.semantic import (
    GROUPINGS, MODES, GroupChannelCanvas, channel_names, check_missing, semantic_channels_from_detections,
)
from synthcap.vision.voxel_grid import DEFAULT_RESOLUTION, DEFAULT_SIZE, VoxelGrid, config_grid

TPOSE_SECONDS = 1.5
TPOSE_BLEND_SECONDS = 0.5
MATTE_SOURCES = ("ideal", "subtraction")
OCCLUSION_MODES = ("depth", "labels")
PLACEMENTS = ("volume", "as_is")
# 2: realistic detector track, performers, estimated calibration and skeleton;
# 3: the take records its resolved inputs (tables + digest) and its performer's motion.
SYNTHESIS_VERSION = 3
@dataclass(frozen=True)
class TakeSpec:
    """Everything that defines one synthetic take (JSON-serialisable: :meth:`to_dict`).

    Attributes:
        name: take identifier (file stem).
        motion: a motion source string for :func:`~synthcap.motion.sources.load_motion`
            (``"procedural:walk?seconds=4&seed=3"`` or a file path).
        seed: the take's seed; every random choice derives from it.
        body: body-shape preset or TOML path. height: stature in metres (None: the
            motion's own). girth_sd: log-sd of random girths (0: the preset's).
        proportion_sd: log-sd of the performer's segment proportions, one factor per segment
            class drawn from the take's ``performer`` stream (0: the clip's own skeleton);
            see :func:`load_take_motion`.
        rig: camera rig name / TOML path, or ``"random"`` (a seeded random ring).
        width, height_px: output image size in pixels.
        plate: background plate preset or TOML path.
        imu_preset: IMU error preset (``ideal``, ``xsens``, ``harsh``) or TOML path.
        faults: matte fault preset (``clean``, ``studio``, ``harsh``) or TOML path.
        detector: simulated 2D detector preset (``perfect``, ``openpose_like``, ``noisy``),
            or ``"none"`` for no semantic channel.
        semantic_mode: semantic channel mode (``label``, ``groups``, ``per_joint``, ``confidence``).
        semantic_missing: ``"zero"`` (a view that misses a joint zeroes its channel there, so
            its PVH product) or ``"abstain"`` (that view abstains: factor 1; groups, limbs,
            per_joint modes); see :mod:`synthcap.vision.semantic`.
        semantic_sigma: multiplies the detector preset's belief width (``sigma_scale``): wider
            beliefs survive the product over views despite the detector's jitter.
        occluders: number of random props placed around the performer's track.
        frames: ``(start, stop)`` motion frames to keep (None: all).
        store_rgb, store_labels: also produce RGB / part labels per view.
        matte_source: ``"ideal"`` (the rendered matte) or ``"subtraction"`` (background
            subtraction of the RGB against the clean plates).
        occlusion: how the 2D detector decides that a joint is hidden: ``"depth"`` (rendered
            part labels and depth, as :func:`~synthcap.vision.detector2d.simulate_detections`
            documents; the depth is read back only at the joints' patches, ~1 ms per frame)
            or ``"labels"`` (part labels only: a joint is seen where its patch shows its own
            or a neighbouring segment).
        placement: ``"volume"`` turns and shifts the motion rigidly so its floor path lies in
            the rig's capture volume (:mod:`synthcap.motion.placement`; a clip recorded in a
            larger studio would otherwise leave the cameras' common view), ``"as_is"`` keeps
            the recorded world position. Specs stored before this field existed read back as
            ``"as_is"`` (:meth:`from_dict`), so their takes re-derive exactly.
        pvh: also compute the probabilistic visual hull of every frame
            (:class:`~synthcap.vision.pvh.ProbabilisticVisualHull`, channels = matte then the
            semantic channels), centred by :class:`~synthcap.vision.centring.MatteCentring`
            (from the mattes, not the truth).
        pvh_resolution, pvh_size: its grid: voxels per axis of a cube of ``pvh_size`` metres
            (default 30^3 over 2 m, the paper's). Left out of :meth:`to_dict` at the defaults,
            so the specs of takes stored before the grid was a key compare equal.
    """

    name: str
    motion: str
    seed: int
    body: str = "male"
    height: float | None = None
    girth_sd: float = 0.0
    proportion_sd: float = 0.0
    rig: str = "totalcapture"
    width: int = 480
    height_px: int = 270
    plate: str = "studio"
    imu_preset: str = "xsens"
    faults: str = "clean"
    detector: str = "openpose_like"
    semantic_mode: str = "groups"
    semantic_missing: str = "zero"
    semantic_sigma: float = 1.0
    occluders: int = 0
    frames: tuple[int, int] | None = None
    store_rgb: bool = False
    store_labels: bool = False
    matte_source: str = "ideal"
    occlusion: str = "depth"
    pvh: bool = False
    placement: str = "volume"
    pvh_resolution: int = DEFAULT_RESOLUTION
    pvh_size: float = DEFAULT_SIZE

    def __post_init__(self) -> None:
        if self.frames is not None:
            object.__setattr__(self, "frames", tuple(int(f) for f in self.frames))
        if self.matte_source not in MATTE_SOURCES:
            raise ConfigError(f"TakeSpec.matte_source must be one of {MATTE_SOURCES}, got {self.matte_source!r}")
        if self.occlusion not in OCCLUSION_MODES:
            raise ConfigError(f"TakeSpec.occlusion must be one of {OCCLUSION_MODES}, got {self.occlusion!r}")
        if self.width < 1 or self.height_px < 1:
            raise ConfigError(f"TakeSpec: image size must be positive, got {self.width}x{self.height_px}")
        if self.occluders < 0:
            raise ConfigError(f"TakeSpec.occluders must be >= 0, got {self.occluders}")
        if not self.semantic_sigma > 0:
            raise ConfigError(f"TakeSpec.semantic_sigma must be > 0, got {self.semantic_sigma!r}")
        if not 0 <= self.proportion_sd <= 0.2:
            raise ConfigError(f"TakeSpec.proportion_sd must lie in [0, 0.2], got {self.proportion_sd!r}")
        if self.placement not in PLACEMENTS:
            raise ConfigError(f"TakeSpec.placement must be one of {PLACEMENTS}, got {self.placement!r}")
        config_grid(self.pvh_resolution, self.pvh_size, "TakeSpec")
        if self.frames is not None and not (len(self.frames) == 2 and 0 <= self.frames[0] < self.frames[1]):
            raise ConfigError(f"TakeSpec.frames must be (start, stop) with 0 <= start < stop, got {self.frames}")

    @property
    def grid(self) -> VoxelGrid:
        """The PVH's grid (:attr:`pvh_resolution` voxels per axis over :attr:`pvh_size` metres)."""
        return VoxelGrid(self.pvh_resolution, self.pvh_size)

    def to_dict(self) -> dict[str, Any]:
        """The spec as JSON data: every field, ``frames`` as a list (or None), and
        ``pvh_resolution`` / ``pvh_size`` left out when at their defaults."""
        d = dataclasses.asdict(self)
        d["frames"] = None if self.frames is None else list(self.frames)
        for key, default in (("pvh_resolution", DEFAULT_RESOLUTION), ("pvh_size", DEFAULT_SIZE)):
            if d[key] == default:
                del d[key]
        return d

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text with sorted keys."""
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "TakeSpec":
        """The spec of ``data`` (a :meth:`to_dict`); a missing ``placement`` reads as ``"as_is"``
        (specs stored before it existed). Raises ConfigError for an unknown key or a value the
        spec rejects."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"TakeSpec: unknown keys {sorted(unknown)}; known: {sorted(known)}")
        values = dict(data)
        values.setdefault("placement", "as_is")  # specs stored before placement existed
        if values.get("frames") is not None:
            values["frames"] = tuple(values["frames"])
        return cls(**values)

    @property
    def has_semantic(self) -> bool:
        """True when the take has semantic channels (a ``detector`` other than ``"none"``)."""
        return self.detector != "none"


MEASURED_HEIGHT_SD = 0.005  # m: a performer's stature as a stadiometer / tape gives it


def load_take_motion(spec: TakeSpec) -> Motion:
    """The take's motion: what its IMUs are simulated on and its body is posed by.

    The motion source is imported at 60 Hz and cut to ``spec.frames``; with
    ``proportion_sd`` its segments are scaled (:func:`~synthcap.motion.procedural.anthropometry.
    performer_motion`: local rotations kept, feet kept on the floor), then the whole body to
    ``spec.height`` (stature); with ``placement = "volume"`` the path is moved into the rig's
    capture area (:func:`capture_area`). A take file stores the result (``TakeInfo.performer``);
    the bone lengths a solve uses instead come from the IMU preset's skeleton estimate
    (``attrs["skeleton_estimate"]``, :func:`synthcap.solve.take_solve.estimated_skeleton`).

    Args:
        spec: the take.

    Returns:
        The performer's :class:`~synthcap.motion.skeleton.Motion`: skeleton offsets in metres,
        root positions (T, 3) world metres, local rotations (T, J, 4) wxyz, 60 Hz.

    Raises:
        MotionFormatError: the motion source does not import.
        ConfigError: ``spec.frames`` starts past the motion's end, or a bad ``height``.
    """
    motion = load_motion(spec.motion)
    if spec.frames is not None:
        start, stop = spec.frames
        if start >= motion.num_frames:
            raise ConfigError(f"take {spec.name!r}: frames {spec.frames} start past the motion's {motion.num_frames} frames")
        motion = motion.frames(start, stop)
    scales, _ = _performer_draws(spec)
    if spec.proportion_sd > 0:
        motion = performer_motion(motion, scales)
    if spec.height is not None:
        motion = _scaled_motion(motion, spec.height)
    if spec.placement == "volume":
        motion, _ = fit_motion(motion, *capture_area(spec.rig))
    return motion


def _scaled_motion(motion: Motion, height: float) -> Motion:
    """``motion`` on its skeleton scaled uniformly to stature ``height`` (m), root path alike."""
    if not height > 0:
        raise ConfigError(f"TakeSpec.height must be positive metres, got {height!r}")
    factor = height / standing_height(motion.skeleton)
    return Motion(motion.skeleton.scaled(factor), motion.root_positions * factor, motion.rotations, motion.fps, motion.name)


def _performer_draws(spec: TakeSpec):
    """The take's segment scales and the standard-normal draw of its height measurement
    (from the ``performer`` stream, in that order)."""
    rng = take_rng(spec.seed, "performer")
    scales = sample_segment_scales(rng, spec.proportion_sd)
    return scales, float(rng.normal())


def measured_stature(skeleton, draw: float) -> float:
    """The stature of ``skeleton`` as measured: true + ``MEASURED_HEIGHT_SD`` x ``draw`` (m)."""
    return standing_height(skeleton) + MEASURED_HEIGHT_SD * draw


def performer_record(spec: TakeSpec, motion: Motion) -> dict[str, Any]:
    """What the take records of its performer (``attrs["performer"]``).

    Args:
        spec: the take (its seed's ``performer`` stream gives the segment scales and the
            height-measurement draw; ``proportion_sd`` their log-sd).
        motion: the performer's motion (:func:`load_take_motion`).

    Returns:
        ``{"stature_m", "measured_stature_m", "proportion_sd", "segment_scales",
        "bone_lengths_m"}``: the true stature (m), the measured one (true + 5 mm sd; what a
        solve may use), the log-sd, the segment scales applied to the clip's skeleton (class
        -> factor) and the true bone lengths (m, one per non-root joint in the skeleton's
        joint order, rounded to 1 um).
    """
    scales, draw = _performer_draws(spec)
    return {"stature_m": standing_height(motion.skeleton), "measured_stature_m": measured_stature(motion.skeleton, draw),
            "proportion_sd": spec.proportion_sd, "segment_scales": scales.as_dict(),
            "bone_lengths_m": np.linalg.norm(motion.skeleton.offsets[1:], axis=1).round(6).tolist()}


def input_record(spec: TakeSpec, inputs: TakeInputs | None = None, cache: dict | None = None) -> dict[str, Any]:
    """What a take made from ``spec`` records of its inputs (:mod:`synthcap.data.provenance`).

    Args:
        spec: the take.
        inputs: its loaded assets (default: :func:`~synthcap.synth.take_inputs.resolve_take_inputs`).
        cache: passed to :func:`~synthcap.synth.take_inputs.resolve_take_inputs` (one pass over many specs).

    Returns:
        ``{"inputs": tables, "inputs_digest": sha256 hex, "spec": spec.to_dict(),
        "synthesis_version": SYNTHESIS_VERSION}``.

    Raises:
        ConfigError, MotionFormatError: as :func:`~synthcap.synth.take_inputs.resolve_take_inputs`.
    """
    inputs = resolve_take_inputs(spec, cache) if inputs is None else inputs
    tables = json.loads(json.dumps(inputs.tables(spec)))  # the JSON data the file stores (tuples as lists)
    return {"inputs": tables, "inputs_digest": inputs_digest(tables, spec.to_dict(), SYNTHESIS_VERSION),
            "spec": spec.to_dict(), "synthesis_version": SYNTHESIS_VERSION}


# What a take records that its IMU settings decide (besides the imu/* arrays, the spec and the
# inputs record): a take remade from a donor with other IMU settings replaces exactly these.
IMU_ATTRS = ("skeleton_estimate",)
PROVENANCE_ATTRS = ("spec", "seed", "synthesis_version", "inputs", "inputs_digest")


@dataclass(frozen=True)
class TakeImus:
    """The simulated IMUs of one take (:func:`simulate_imus`).

    Attributes:
        readings: the :class:`~synthcap.imu.readings.ImuReadings` of the whole prefixed take
            (the calibration T-pose and blend, then the motion), 60 Hz.
        prefix: frames of the T-pose prefix (frame ``prefix + t`` of ``readings`` is take frame ``t``).
    """

    readings: ImuReadings
    prefix: int

    def arrays(self) -> dict[str, np.ndarray]:
        """The take's IMU arrays, prefix dropped: ``orientation (T, S, 4)`` wxyz, ``acceleration``,
        ``gyro``, ``magnetometer (T, S, 3)``, ``valid (T, S)``."""
        r, p = self.readings, self.prefix
        return {"orientation": r.orientation[p:], "acceleration": r.acceleration[p:], "gyro": r.gyro[p:],
                "magnetometer": r.magnetometer[p:], "valid": r.valid[p:]}

    def info_fields(self) -> dict[str, Any]:
        """The :class:`~synthcap.data.sample.TakeInfo` fields the IMUs decide: ``imu_names`` and
        ``imu_calibration`` (the T-pose estimate; None when uncalibrated)."""
        calib = self.readings.calibration
        return {"imu_names": tuple(self.readings.names),
                "imu_calibration": None if calib is None else ImuCalibration(calib.ref.copy(), calib.bone.copy())}

    def attrs(self) -> dict[str, Any]:
        """The take attributes the IMUs decide (:data:`IMU_ATTRS`): ``skeleton_estimate``
        (``{"bone_scale": 21 floats}``, estimated / true bone length) when the preset estimates one."""
        scale = self.readings.bone_scale
        return {} if scale is None else {"skeleton_estimate": {"bone_scale": [float(v) for v in scale]}}


def simulate_imus(spec: TakeSpec, motion: Motion, inputs: TakeInputs) -> TakeImus:
    """The take's 13 IMUs, simulated over its calibration T-pose and ``motion`` with the seed its
    ``imu`` stream draws (:func:`~synthcap.imu.simulate.simulate_take_imus`).

    Args:
        spec: the take (its seed).
        motion: its motion (:func:`load_take_motion`).
        inputs: its loaded assets (``inputs.imu``: the IMU error model).

    Returns:
        The :class:`TakeImus`.
    """
    seed = int(take_rngs(spec.seed)["imu"].integers(2**31))
    readings, full = simulate_take_imus(motion, inputs.imu, seed, TPOSE_SECONDS, TPOSE_BLEND_SECONDS)
    return TakeImus(readings, full.num_frames - motion.num_frames)


def provenance_attrs(spec: TakeSpec, inputs: TakeInputs) -> dict[str, Any]:
    """The take attributes of what made it (:data:`PROVENANCE_ATTRS`): the spec, its seed, the
    synthesis version and the :func:`input_record`'s tables and digest."""
    record = input_record(spec, inputs)
    return {"spec": spec.to_dict(), "seed": spec.seed, "synthesis_version": SYNTHESIS_VERSION,
            "inputs": record["inputs"], "inputs_digest": record["inputs_digest"]}


def capture_area(rig: str) -> tuple[tuple[float, float], tuple[float, float]]:
    """Horizontal ``(centre, size)`` (world x, y, metres) where a performer is seen and found.

    Args:
        rig: a rig name or TOML path, or ``"random"``.

    Returns:
        ``((cx, cy), (sx, sy))``: the rig's capture volume within the box the PVH centring
        searches; for ``"random"`` rigs (rings of radius >= 3 m) that box within a 3 m square
        around the origin. A size is 0 where the two do not overlap.

    Raises:
        ConfigError: an unknown rig name or a rig file that does not load.
    """
    search = CentringConfig()
    lo = np.asarray(search.capture_centre[:2]) - np.asarray(search.capture_size[:2]) / 2
    hi = np.asarray(search.capture_centre[:2]) + np.asarray(search.capture_size[:2]) / 2
    if rig == RANDOM_RIG:
        lo, hi = np.maximum(lo, -1.5), np.minimum(hi, 1.5)
    else:
        volume = read_rig(rig)
        centre, size = np.asarray(volume.volume_centre[:2]), np.asarray(volume.volume_size[:2])
        lo, hi = np.maximum(lo, centre - size / 2), np.minimum(hi, centre + size / 2)
    return (tuple((lo + hi) / 2), tuple(np.maximum(hi - lo, 0.0)))


def build_take_scene(spec: TakeSpec, motion: Motion | None = None, inputs: TakeInputs | None = None):
    """The take's compiled scene (humanoid of ``spec.body``, cameras, plate, occluders) and
    its replay ``qpos``: what rendering the take needs, without IMUs or vision.

    Args:
        spec: the take.
        motion: its motion if already loaded (:func:`load_take_motion`).
        inputs: its loaded assets if already loaded (:func:`~synthcap.synth.take_inputs.resolve_take_inputs`).

    Returns:
        ``(scene, qpos)``: the :class:`~synthcap.render.scene.Scene` and the ``(T, nq)``
        float64 joint positions of the humanoid per frame.
    """
    motion = load_take_motion(spec) if motion is None else motion
    inputs = resolve_take_inputs(spec) if inputs is None else inputs
    rngs = take_rngs(spec.seed)
    humanoid = build_humanoid_for_motion(motion, _body_shape(spec, inputs, rngs["body"]))
    cameras = _cameras(spec, inputs, rngs["rig"])
    props = take_props(spec, motion)
    scene_seed = int(rngs["body"].integers(2**31))
    # The scene reads the plate by its name, the same file inputs.plate was read from.
    scene = build_scene(humanoid, cameras, SceneConfig(spec.plate, scene_seed, scene_seed, props))
    return scene, KinematicReplay(scene.model, scene.humanoid, prefix=HUMAN_PREFIX).qpos(motion)


def take_props(spec: TakeSpec, motion: Motion) -> tuple:
    """The ``spec.occluders`` random props (:class:`~synthcap.render.scene.Prop`) of ``spec``, drawn
    from its seed's occluder stream around the root path of ``motion`` (empty for 0)."""
    if spec.occluders == 0:
        return ()
    return random_occluders(OccluderConfig(count=spec.occluders), take_rngs(spec.seed)["occluders"], motion.root_positions)


def _cameras(spec: TakeSpec, inputs: TakeInputs, rng: np.random.Generator) -> list:
    if inputs.cameras is None:
        return random_rig(rng, image_size=(spec.width, spec.height_px))
    return list(inputs.cameras)


def _body_shape(spec: TakeSpec, inputs: TakeInputs, rng: np.random.Generator):
    shape = inputs.body
    return random_body_shape(shape, rng, spec.girth_sd) if spec.girth_sd > 0 else shape


class TakeSynthesizer:
    """Produces the frames of one :class:`TakeSpec`, with its own in-process renderer.

    Building it loads the motion, simulates the IMUs of the whole take, and compiles the
    scene; :meth:`sample` then renders one frame. Use as a context manager or :meth:`close`.

    Raises:
        MotionFormatError: the motion source does not import.
        ConfigError: a preset / rig / plate name is unknown.
    """

    def __init__(self, spec: TakeSpec):
        self.spec = spec
        self.inputs = resolve_take_inputs(spec)
        motion = load_take_motion(spec)
        self.motion = motion
        self.joints = tc21_positions(motion)
        self.imus = simulate_imus(spec, motion, self.inputs)
        self.readings, self._prefix = self.imus.readings, self.imus.prefix
        self.scene, self.qpos = build_take_scene(spec, motion, self.inputs)
        self._data = mujoco.MjData(self.scene.model)
        self.renderer = MultiViewRenderer(self.scene.model, self.scene.cameras, self.scene.geom_labels,
                                          RenderConfig(spec.width, spec.height_px))
        self._props = [list(map(float, p.pos)) for p in take_props(spec, motion)]
        self._vision = _Vision(spec, self.inputs, self.scene, self.joints, float(motion.fps), self._props)
        self._hull = FrameHull(self.scene.cameras, spec.grid) if spec.pvh else None
        self._channels = self._render_channels()
        self._plates: np.ndarray | None = None
        self.num_frames = motion.num_frames
        self.info = self._take_info()

    # ------------------------------------------------------------------ setup
    def _render_channels(self) -> tuple[str, ...]:
        channels = ["matte"]
        if self.spec.store_labels or self._vision.needs_labels:
            channels.append("labels")
        if self.spec.store_rgb or self.spec.matte_source == "subtraction":
            channels.append("rgb")
        return tuple(channels)

    def _take_info(self) -> TakeInfo:
        return TakeInfo(
            name=self.spec.name,
            source="synthetic",
            fps=float(self.motion.fps),
            cameras=tuple(self.scene.cameras),
            semantic_channels=self._vision.channel_names,
            motion_type=motion_type(self.spec.motion),
            subject=self.spec.body,
            attrs={"segment_names": list(self.scene.segment_names), "motion_name": self.motion.name,
                   "props": self._props, "performer": performer_record(self.spec, self.motion),
                   **provenance_attrs(self.spec, self.inputs), **self.imus.attrs()},
            performer=self.motion,
            **self.imus.info_fields(),
        )

    # ------------------------------------------------------------------ frames
    def clean_plates(self) -> np.ndarray:
        """``(V, H, W, 3)`` uint8 clean plates (backdrop + props, no person)."""
        if self._plates is None:
            self._plates = self.renderer.clean_plates(self._data)
        return self._plates

    def render(self, t: int) -> dict[str, np.ndarray]:
        """The renderer's raw output for frame ``t``: the channels this spec needs, with the
        full ``depth`` image when the detector's occlusion test uses depth (:meth:`sample`
        reads the depth at the joints' patches only)."""
        return self._render(t, self._channels + (("depth",) if self._vision.needs_depth else ()))

    def _render(self, t: int, channels: tuple[str, ...], depth_at=None) -> dict[str, np.ndarray]:
        if not 0 <= t < self.num_frames:
            raise IndexError(f"take {self.spec.name!r} has {self.num_frames} frames, asked for frame {t}")
        self._data.qpos[:] = self.qpos[t]
        mujoco.mj_kinematics(self.scene.model, self._data)
        return self.renderer.render(self._data, channels, depth_at)

    def sample(self, t: int, recycle: bool = False) -> Sample:
        """Render frame ``t`` and return it with its IMU readings and ground truth.

        ``recycle``: the semantic array may be one buffer reused by the next recycled
        sample (for a consumer done with each frame before the next, like the writer)."""
        frame = self._render(t, self._channels, self._vision.depth_probes(self.joints[t]))
        k = self._prefix + t
        r = self.readings
        matte = self._vision.matte(frame, t, self)
        semantic = self._vision.semantic(frame, self.joints[t], t, recycle)
        return Sample(
            take=self.info,
            index=t,
            mattes=matte,
            joints=self.joints[t].copy(),
            imu_orientation=r.orientation[k],
            imu_acceleration=r.acceleration[k],
            imu_gyro=r.gyro[k],
            imu_magnetometer=r.magnetometer[k],
            imu_valid=r.valid[k],
            semantic=semantic,
            rgb=frame.get("rgb") if self.spec.store_rgb else None,
            labels=frame.get("labels") if self.spec.store_labels else None,
        )

    def pvh(self, sample: Sample) -> tuple[np.ndarray, np.ndarray]:
        """PVH of ``sample`` (a frame of this take): ``(C, X, Y, Z)`` float32 occupancy and its
        ``(3,)`` centre (world m); raises ConfigError when the spec has ``pvh=False``."""
        if self._hull is None:
            raise ConfigError(f"take {self.spec.name!r} was not configured with pvh=True")
        return self._hull.of_sample(sample)

    @property
    def pvh_grid(self):
        """The :class:`~synthcap.vision.voxel_grid.VoxelGrid` of :meth:`pvh` (None without pvh)."""
        return None if self._hull is None else self._hull.grid

    def samples(self) -> Iterator[Sample]:
        """All frames in order."""
        for t in range(self.num_frames):
            yield self.sample(t)

    def stream_samples(self) -> Iterator[Sample]:
        """All frames in order, for a consumer that is done with each one before the next:
        the semantic array of a sample is overwritten by the next (``sample(t, recycle=True)``)."""
        for t in range(self.num_frames):
            yield self.sample(t, recycle=True)

    def imu_arrays(self) -> dict[str, np.ndarray]:
        """The take's IMU arrays (T-pose prefix dropped): orientation, acceleration, gyro, magnetometer, valid."""
        return self.imus.arrays()

    def close(self) -> None:
        """Release the renderer (safe to call twice)."""
        if getattr(self, "renderer", None) is not None:
            self.renderer.close()
            self.renderer = None

    def __enter__(self) -> "TakeSynthesizer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def motion_type(source: str) -> str:
    """A label of the motion ``source`` for per-type tables: the procedural kind
    (``"procedural:walk?seconds=4"`` -> ``"walk"``) or the file stem (without a ``#`` suffix)."""
    if source.startswith("procedural:"):
        return source[len("procedural:"):].split("?")[0]
    return PurePath(source.split("#")[0]).stem


class _Vision:
    """The matte and semantic stages of a frame (matte source, faults, 2D detector)."""

    def __init__(self, spec: TakeSpec, inputs: TakeInputs, scene, joints: np.ndarray, fps: float, props: list):
        self.spec = spec
        self.scene = scene
        self.faults = inputs.faults
        enabled = {name for name, _ in enabled_matte_faults(self.faults)}
        self.has_faults = bool(enabled)
        self.needs_plate = bool(enabled & {"moving_background", "exposure"}) or spec.matte_source == "subtraction"
        self.detector = None
        self.channel_names: tuple[str, ...] = ()
        if spec.has_semantic:
            if spec.semantic_mode not in MODES:
                raise ConfigError(f"TakeSpec.semantic_mode must be one of {MODES}, got {spec.semantic_mode!r}")
            check_missing(spec.semantic_mode, spec.semantic_missing, "TakeSpec")
            self.detector = inputs.detector
            self.channel_names = channel_names(spec.semantic_mode, detector_joints(self.detector, TC17))
        occludes = self.detector is not None and self.detector.miss_occluded > 0
        self.needs_labels = "holes" in enabled or occludes
        self._occludes = occludes
        self.needs_depth = occludes and spec.occlusion == "depth"
        self._cameras = list(scene.cameras)  # at the image size, as the detector sees them
        self._radius = self.detector.patch_radius if self.detector is not None else 0
        self._canvas = None  # GroupChannelCanvas of recycled samples, made on first use
        self._tc17 = np.array([TC21.index(n) for n in TC17])
        self._feet = np.array([TC21.index(n) for n in ("LeftFoot", "RightFoot")])
        self._track = None
        if self.detector is not None and self.detector.temporal:
            self._track = simulate_track(self.detector, joints[:, self._tc17], TC17, self._cameras,
                                         take_rng(spec.seed, "detector_track"), fps, np.asarray(props).reshape(-1, 3))

    def depth_probes(self, joints: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The pixels whose depth the detector's occlusion test reads (None: no depth needed)."""
        if not self.needs_depth:
            return None
        return occlusion_probe_pixels(joints[self._tc17], self._cameras, self._radius)

    def _context(self, frame: dict, synth: TakeSynthesizer, t: int):
        plate = synth.clean_plates() if self.needs_plate else None
        return FaultContext(labels=frame.get("labels"), plate=plate, matte=frame["matte"],
                            cameras=self.scene.cameras, feet=synth.joints[t, self._feet],
                            segment_names=tuple(self.scene.segment_names))

    def matte(self, frame: dict, t: int, synth: TakeSynthesizer) -> np.ndarray:
        """``(V, H, W)`` float32 matte in [0, 1] of frame ``t`` after the faults."""
        matte = frame["matte"]
        if self.spec.matte_source == "ideal" and not self.has_faults:
            return matte
        rng = frame_rng(self.spec.seed, "faults", t)
        context = self._context(frame, synth, t)
        if self.spec.matte_source == "subtraction":
            rgb = apply_frame_faults(frame["rgb"], self.faults, rng, context)
            matte = background_subtraction_matte(rgb, context.plate)
        return apply_faults(matte, self.faults, rng, context)

    def semantic(self, frame: dict, joints: np.ndarray, t: int, recycle: bool = False) -> np.ndarray | None:
        """``(V, C, H, W)`` float32 semantic channels of frame ``t`` from the simulated detector
        (``recycle``: drawn into this stage's one reused array where the mode allows)."""
        if self.detector is None:
            return None
        rng = frame_rng(self.spec.seed, "detector", t)
        labels = frame.get("labels") if self._occludes else None
        depth, patch_depth = frame.get("depth"), frame.get("depth_at")
        if labels is not None and depth is None and patch_depth is None:
            # Labels-only occlusion: a zero depth never passes the depth test.
            patch_depth = np.zeros((len(self._cameras), len(TC17), (2 * self._radius + 1) ** 2), np.float32)
        track = None if self._track is None else self._track.frame(t)
        det = simulate_detections(joints[self._tc17], self.scene.cameras, self.detector, rng,
                                  labels, depth, TC17, tuple(self.scene.segment_names), patch_depth, track)
        # The canvas clears only the windows and the abstaining views' planes it filled.
        if recycle and self.spec.semantic_mode in GROUPINGS:
            if self._canvas is None:
                self._canvas = GroupChannelCanvas(len(self._cameras), self.spec.width, self.spec.height_px,
                                                  self.spec.semantic_mode)
            return self._canvas.draw(det, missing=self.spec.semantic_missing)
        return semantic_channels_from_detections(det, self.spec.width, self.spec.height_px, self.spec.semantic_mode,
                                                 missing=self.spec.semantic_missing)


__all__ = ["IMU_ATTRS", "PROVENANCE_ATTRS", "RANDOM_RIG", "SYNTHESIS_VERSION", "TakeImus", "TakeSpec", "TakeSynthesizer",
           "build_take_scene", "capture_area", "input_record", "load_take_motion", "motion_type", "performer_record",
           "provenance_attrs", "simulate_imus", "take_props", "tc21_positions"]
