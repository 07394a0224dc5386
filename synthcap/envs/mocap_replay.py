"""``synthcap/MocapReplay-v0``: pose estimation as a Gymnasium environment.

Each episode is one synthetic take (:class:`~synthcap.synth.synthesis.TakeSynthesizer`, the
same code path as the dataset generator): a humanoid replays a motion in front of a camera
rig, wearing 13 simulated IMUs. Every step shows one frame; the action is the agent's
estimate of that frame's pose, scored against the ground truth. An estimator is evaluated
by running it as a policy.

Episode: :meth:`MocapReplayEnv.reset` draws, with ``self.np_random``, a motion, body,
rig, IMU preset, matte fault preset and take seed from the constructor's choice sets
(``options`` can fix any of them); a procedural motion source without ``seed=`` gets a
drawn seed too, so repeated episodes see different procedural motions. Observation ``t``
shows frame ``t``; ``step(action)`` scores the action against frame ``t`` and returns frame
``t + 1``. After the last frame is scored the episode is ``terminated`` (the returned
observation repeats the last frame); ``truncated`` comes from the registration's
``TimeLimit`` (``max_episode_steps``).

Observation (``spaces.Dict``; V views, C semantic channels, S = 13 IMUs):

- ``mattes`` ``(V, H, W)`` float32 in [0, 1]: soft foreground occupancy (float, like
  :class:`~synthcap.data.sample.Sample` and the PVH input, so no rescaling is needed);
- ``semantic`` ``(V, C, H, W)`` float32 in [0, 1] (absent when ``semantic_mode=None``);
- ``imu_orientation`` ``(S, 4)`` wxyz sensor -> IMU world; ``imu_acceleration`` ``(S, 3)``
  m/s^2 (specific force, sensor frame); ``imu_gyro`` ``(S, 3)`` rad/s; optional
  ``imu_magnetometer`` ``(S, 3)`` a.u.: float32, clipped to the bounds of the space (the
  largest sensor range of the IMU presets, :data:`UNSATURATED_BOUNDS` for presets without
  one). A dropped reading (NaN in the sample) is 0 in the observation: read it through
  ``imu_valid`` ``(S,)`` (MultiBinary, int8: 1 valid, 0 dropped);
- optional ``rgb`` ``(V, H, W, 3)`` uint8;
- optional ``pvh`` ``(1 + C, X, Y, Z)`` float32 in [0, 1]: the probabilistic visual hull
  of the matte followed by the semantic channels, as the take's synthesizer computes it
  (``TakeSpec.pvh``: :mod:`synthcap.vision.pvh` on the grid of ``pvh_resolution`` voxels per
  axis over ``pvh_size`` metres, default 30^3 over 2 m as in the paper, centred
  per frame from the mattes, never the ground truth); ``pvh_centre`` ``(3,)`` float32
  world metres is that centre. It costs about 0.1-0.15 s per step (2-core CPU).

Action: ``(17, 3)`` float32, the ``tc17`` joints (``joint_sets.TC17`` order) relative to
the Hips, world axes, metres, in ``[-2, 2]``. Any real floating dtype (float16/32/64) of that
shape is taken; anything else (another shape, an integer, bool, complex, string or object
array, NaN / inf, a value outside ``[-2, 2]``) raises :class:`~synthcap.errors.InputFormatError`
saying which. Reward: ``-MPJPE`` in metres (mean Euclidean joint error of the action
against the true root-relative ``tc17`` joints).

Reset options (a dict, or None): ``motion`` (a motion source; a procedural one is checked
by :func:`~synthcap.motion.procedural.parse_procedural`), ``body``, ``rig``, ``imu_preset``,
``faults`` (names or .toml paths; each is loaded, so a bad one fails at reset) and
``take_seed`` (a whole number in [0, 2^32 - 1]); a bad option raises
:class:`~synthcap.errors.ConfigError` naming it. Constructor arguments are checked the same
way (image sides from 16 to 4096 px, flags true or false). Errors are picklable and keep
their message, so an ``AsyncVectorEnv`` re-raises them in the parent as they are. ``info`` (reset and step): ``frame`` (index of the observed frame),
``joints_world`` ``(21, 3)`` TC21 world metres (NaN for joints the motion's rig lacks),
``joints_world_tc17``, ``joints_tc17`` (root-relative), ``root`` ``(3,)``, ``cameras``
(tuple of :class:`~synthcap.cameras.model.Camera` at the observation's resolution),
``imu_calibration`` (``{"ref": (S, 4), "bone": (S, 4)}`` wxyz R_iw and R_ib, see
:class:`~synthcap.imu.readings.ImuCalibration`) and ``take`` (the
:class:`~synthcap.synth.synthesis.TakeSpec` as a dict: the episode can be regenerated);
step adds ``scored_frame`` and ``mpjpe`` (metres). Where the observation does not support
a pose (:mod:`synthcap.validity`), for the observed frame: ``imu_joints_valid`` ``(17,)``
bool, the ``tc17`` joints all of whose driving sensors (:mod:`synthcap.solve.validity`)
have a usable sample (valid, finite, calibrated): the flags of a Solved IMU estimate;
``vision_joints_valid`` ``(17,)`` bool, the true joints inside the mattes' visual hull
(:func:`~synthcap.vision.hull_support.point_hull`: seen by at least 2 views, on foreground
in every view that sees them; a matte hole or crop over a limb, or a blank view, clears
them); ``views_valid`` ``(V,)`` bool, the views whose matte shows any foreground.

``render_mode="rgb_array"``: view ``render_view`` of the last scored frame (frame 0 before
the first step) with the ground-truth skeleton (green) and the last action placed at the
true root (red) drawn over it. In this mode every step renders RGB (all views: the
renderer draws them together).

Vector envs: ``gymnasium.make_vec(ENV_ID, num_envs=n, vectorization_mode="async",
vector_kwargs={"context": "spawn"})``. Use ``"spawn"`` (or ``"forkserver"``) whenever the
parent process has rendered before: a forked worker inherits the parent's EGL state and
hangs; ``make_vec`` also hands spawned workers the registered spec.
"""

from __future__ import annotations

import os

# Offscreen rendering in any process that builds the env, vector-env workers included;
# must precede the first ``import mujoco``.
os.environ.setdefault("MUJOCO_GL", "egl")

from dataclasses import dataclass  # noqa: E402
from typing import Any, Sequence  # noqa: E402

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402
from gymnasium import spaces  # noqa: E402
from gymnasium.error import ResetNeeded  # noqa: E402

from synthcap.body.shapes import load_body_shape  # noqa: E402
from synthcap.cameras.rigs import read_rig  # noqa: E402
from synthcap.data.sample import ROOT_JOINT, Sample, joint_indices  # noqa: E402
from synthcap.errors import ConfigError, InputFormatError, MotionFormatError  # noqa: E402
from synthcap.eval.metrics import joint_distances  # noqa: E402
from synthcap.eval.plots import draw_skeleton, joint_set_bones, project_skeleton  # noqa: E402
from synthcap.imu.presets import load_preset  # noqa: E402
from synthcap.motion.formats import check_source  # noqa: E402
from synthcap.motion.joint_sets import IMU_NAMES, TC17, TC21  # noqa: E402
from synthcap.motion.procedural.query import MAX_SEED, is_procedural, parse_procedural  # noqa: E402
from synthcap.solve.solved_imu import calibrated_sensors, usable_samples  # noqa: E402
from synthcap.solve.validity import sensors_trust  # noqa: E402
from synthcap.synth.synthesis import RANDOM_RIG, TakeSpec, TakeSynthesizer  # noqa: E402
from synthcap.vision.detector2d import detector_preset  # noqa: E402
from synthcap.vision.hull_support import point_hull, views_with_foreground  # noqa: E402
from synthcap.vision.matte_faults import load_fault_config  # noqa: E402
from synthcap.vision.semantic import channel_names  # noqa: E402
from synthcap.vision.voxel_grid import DEFAULT_RESOLUTION, DEFAULT_SIZE, config_grid  # noqa: E402

DEFAULT_MOTIONS = ("procedural:walk?seconds=10", "procedural:random?seconds=10", "procedural:rom?seconds=100")
DEFAULT_BODIES = ("male", "female")
ACTION_BOUND = 2.0  # metres from the Hips
MIN_SIDE, MAX_SIDE = 16, 4096  # image side, pixels
# Box bounds (m/s^2, rad/s, a.u.) for presets without a sensor range (e.g. ``ideal``):
# well beyond human motion; readings are clipped to them like a saturating sensor.
UNSATURATED_BOUNDS = {"accelerometer": 1000.0, "gyroscope": 100.0, "magnetometer": 10.0}
RESET_OPTIONS = ("motion", "body", "rig", "imu_preset", "faults", "take_seed")
GT_COLOUR = (0, 220, 0)
ESTIMATE_COLOUR = (230, 30, 30)
_ROOT = TC21.index(ROOT_JOINT)
_TC17 = joint_indices("tc17")
_TC17_BONES = joint_set_bones("tc17")


@dataclass(frozen=True)
class _ImuBounds:
    """Box bounds of the IMU readings over a set of presets."""

    acceleration: float
    gyro: float
    magnetometer: float

    @classmethod
    def of_presets(cls, names: Sequence[str]) -> "_ImuBounds":
        configs = [load_preset(n) for n in names]

        def bound(sensor: str) -> float:
            ranges = [getattr(c, sensor).saturation for c in configs]
            return float(max(r if np.isfinite(r) else UNSATURATED_BOUNDS[sensor] for r in ranges))

        return cls(bound("accelerometer"), bound("gyroscope"), bound("magnetometer"))


def _choices(name: str, values: Sequence[str] | str) -> tuple[str, ...]:
    try:
        values = (values,) if isinstance(values, str) else tuple(values)
    except TypeError:
        values = ()
    if not values or not all(isinstance(v, str) and v for v in values):
        raise ConfigError(f"MocapReplayEnv.{name}: expected a non-empty sequence of non-empty strings, got {values!r}")
    return values


def _check_motion(where: str, source: object) -> str:
    """``source`` if it is a non-empty string that a registered motion format reads
    (:func:`~synthcap.motion.formats.check_source`: a file or folder that exists, a
    procedural source with a valid query)."""
    if not (isinstance(source, str) and source):
        raise ConfigError(f"{where}: a motion source must be a non-empty string, got {source!r}")
    try:
        check_source(source)
    except (ConfigError, MotionFormatError) as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return source


def _flag(name: str, value: object) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ConfigError(f"MocapReplayEnv.{name}: expected True or False, got {value!r}")
    return bool(value)


def _take_seed(value: object) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not 0 <= value <= MAX_SEED:
        raise ConfigError(f"MocapReplayEnv.reset: option take_seed must be a whole number in [0, {MAX_SEED}], "
                          f"got {value!r}")
    return int(value)


def _rig_views(rig: str) -> int:
    if rig == RANDOM_RIG:
        raise ConfigError(f"MocapReplayEnv: rig {RANDOM_RIG!r} has a random number of views; the observation "
                          "space needs a fixed one (name rigs or rig files)")
    return len(read_rig(rig).cameras)


def _with_seed(source: str, rng: np.random.Generator) -> str:
    """``source`` with a drawn ``seed=`` if it is a procedural source without one."""
    if not is_procedural(source) or parse_procedural(source).seed is not None:
        return source
    query = source.partition("?")[2]
    return f"{source}{'&' if query else '?'}seed={int(rng.integers(2**31))}"


def _require_pvh() -> None:
    try:  # deferred: the PVH stage (torch's grid sampling) loads only with include_pvh
        import synthcap.vision.centring  # noqa: F401
        import synthcap.vision.pvh  # noqa: F401
    except ImportError as exc:
        raise ConfigError(f"MocapReplayEnv.include_pvh: the PVH stage cannot be imported ({exc})") from None


def _reading(values: np.ndarray, bound: float) -> np.ndarray:
    """float32 copy with dropouts (NaN) as 0 and values clipped to the space's bound."""
    return np.clip(np.nan_to_num(values, nan=0.0), -bound, bound).astype(np.float32)


class MocapReplayEnv(gymnasium.Env):
    """Pose estimation from multi-view mattes, semantic channels and IMUs (module docstring).

    Args:
        motions: motion sources to draw from (:func:`synthcap.motion.sources.load_motion`).
        bodies: body-shape presets or TOML paths. rigs: camera rigs (names or TOML paths),
            all with the same number of views (the observation's V).
        imu_presets: IMU error presets. faults: matte fault presets.
        width, height: image size in pixels (default 160 x 90: small for speed; the
            datasets use 480 x 270 and more).
        semantic_mode: semantic channel mode (:data:`synthcap.vision.semantic.MODES`), or
            None for no semantic channel (no simulated detector).
        detector: simulated 2D detector preset for the semantic channel.
        include_rgb, include_pvh, include_magnetometer: add the optional observation keys.
        pvh_resolution, pvh_size: the PVH's grid (``include_pvh``): voxels per axis, in
            [8, 128], of a cube of this edge in metres, in [0.5, 10] (the generate config's
            ``[output]`` keys of the same names).
        render_mode: None or ``"rgb_array"``. render_view: the view :meth:`render` shows.

    Raises:
        ConfigError: an empty choice set, an unknown preset / rig, rigs with different view
            counts, a bad size, mode or flag.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 60}

    def __init__(
        self,
        motions: Sequence[str] = DEFAULT_MOTIONS,
        bodies: Sequence[str] = DEFAULT_BODIES,
        rigs: Sequence[str] = ("totalcapture",),
        imu_presets: Sequence[str] = ("xsens",),
        faults: Sequence[str] = ("clean",),
        width: int = 160,
        height: int = 90,
        semantic_mode: str | None = "groups",
        detector: str = "openpose_like",
        include_rgb: bool = False,
        include_pvh: bool = False,
        include_magnetometer: bool = False,
        pvh_resolution: int = DEFAULT_RESOLUTION,
        pvh_size: float = DEFAULT_SIZE,
        render_mode: str | None = None,
        render_view: int = 0,
    ):
        self.motions = tuple(_check_motion("MocapReplayEnv.motions", m) for m in _choices("motions", motions))
        self.bodies = _choices("bodies", bodies)
        self.rigs = _choices("rigs", rigs)
        self.imu_presets = _choices("imu_presets", imu_presets)
        self.faults = _choices("faults", faults)
        self._check_presets()
        views = {rig: _rig_views(rig) for rig in self.rigs}
        if len(set(views.values())) != 1:
            raise ConfigError(f"MocapReplayEnv.rigs: all rigs must have the same number of views, got {views}")
        self.num_views = next(iter(views.values()))
        sides_ok = all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) and MIN_SIDE <= v <= MAX_SIDE
                       for v in (width, height))
        if not sides_ok:
            raise ConfigError(f"MocapReplayEnv: width and height must be whole numbers of pixels in [{MIN_SIDE}, "
                              f"{MAX_SIDE}], got {width!r} x {height!r}")
        self.width, self.height = int(width), int(height)
        if semantic_mode is not None and not isinstance(semantic_mode, str):
            raise ConfigError(f"MocapReplayEnv.semantic_mode: expected a mode name or None, got {semantic_mode!r}")
        if not isinstance(detector, str):
            raise ConfigError(f"MocapReplayEnv.detector: expected a detector preset name, got {detector!r}")
        self.semantic_mode, self.detector = semantic_mode, detector
        self.semantic_channels = self._semantic_channels()
        if self.semantic_channels:
            detector_preset(detector)  # an unknown preset fails here, not at the first reset
        self.include_rgb, self.include_magnetometer = _flag("include_rgb", include_rgb), _flag(
            "include_magnetometer", include_magnetometer)
        self.include_pvh = _flag("include_pvh", include_pvh)
        if self.include_pvh:
            _require_pvh()
        self.pvh_grid = config_grid(pvh_resolution, pvh_size, "MocapReplayEnv")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ConfigError(f"MocapReplayEnv.render_mode: expected None or 'rgb_array', got {render_mode!r}")
        if isinstance(render_view, (bool, np.bool_)) or not (
                isinstance(render_view, (int, np.integer)) and 0 <= render_view < self.num_views):
            raise ConfigError(f"MocapReplayEnv.render_view: expected a view index in [0, {self.num_views}), got {render_view!r}")
        self.render_mode, self.render_view = render_mode, int(render_view)
        self._imu_bounds = _ImuBounds.of_presets(self.imu_presets)
        self.observation_space = self._observation_space()
        self.action_space = spaces.Box(-ACTION_BOUND, ACTION_BOUND, (len(TC17), 3), np.float32)
        self._synth: TakeSynthesizer | None = None
        self._sample: Sample | None = None
        self._obs: dict[str, np.ndarray] | None = None
        self._scored: tuple[Sample, np.ndarray] | None = None
        self._ended = False

    # ------------------------------------------------------------------ construction
    def _check_presets(self) -> None:
        """Load every preset once so that an unknown name fails here, not at some reset."""
        for body in self.bodies:
            _check_preset("body", body)
        for fault in self.faults:
            _check_preset("faults", fault)

    def _semantic_channels(self) -> tuple[str, ...]:
        if self.semantic_mode is None:
            return ()
        return tuple(channel_names(self.semantic_mode, TC17))

    def _observation_space(self) -> spaces.Dict:
        V, H, W, S, b = self.num_views, self.height, self.width, len(IMU_NAMES), self._imu_bounds
        box = lambda bound, shape: spaces.Box(-bound, bound, shape, np.float32)  # noqa: E731
        keys: dict[str, spaces.Space] = {"mattes": spaces.Box(0.0, 1.0, (V, H, W), np.float32)}
        if self.semantic_channels:
            keys["semantic"] = spaces.Box(0.0, 1.0, (V, len(self.semantic_channels), H, W), np.float32)
        keys["imu_orientation"] = box(1.0, (S, 4))
        keys["imu_acceleration"] = box(b.acceleration, (S, 3))
        keys["imu_gyro"] = box(b.gyro, (S, 3))
        if self.include_magnetometer:
            keys["imu_magnetometer"] = box(b.magnetometer, (S, 3))
        keys["imu_valid"] = spaces.MultiBinary(S)
        if self.include_rgb:
            keys["rgb"] = spaces.Box(0, 255, (V, H, W, 3), np.uint8)
        if self.include_pvh:
            from synthcap.vision.centring import CentringConfig  # deferred: the PVH stage loads only with include_pvh

            c, half = np.array(CentringConfig().capture_centre), np.array(CentringConfig().capture_size) / 2
            keys["pvh"] = spaces.Box(0.0, 1.0, (1 + len(self.semantic_channels), *self.pvh_grid.resolution), np.float32)
            keys["pvh_centre"] = spaces.Box((c - half).astype(np.float32), (c + half).astype(np.float32), (3,), np.float32)
        return spaces.Dict(keys)

    # ------------------------------------------------------------------ episodes
    def _spec(self, options: dict[str, Any]) -> TakeSpec:
        """The episode's take: every choice is drawn (in a fixed order), then options override."""
        _check_options(options)
        rng = self.np_random
        drawn = {
            "motion": self.motions[rng.integers(len(self.motions))],
            "body": self.bodies[rng.integers(len(self.bodies))],
            "rig": self.rigs[rng.integers(len(self.rigs))],
            "imu_preset": self.imu_presets[rng.integers(len(self.imu_presets))],
            "faults": self.faults[rng.integers(len(self.faults))],
            "take_seed": int(rng.integers(2**31)),
        }
        motion_seed_rng = np.random.default_rng(drawn["take_seed"])
        chosen = {**drawn, **options}
        if "rig" in options and _rig_views(chosen["rig"]) != self.num_views:
            raise ConfigError(f"MocapReplayEnv.reset: rig {chosen['rig']!r} has {_rig_views(chosen['rig'])} views, "
                              f"the observation space {self.num_views}")
        return TakeSpec(
            name=f"env_{chosen['take_seed']:010d}",
            motion=_with_seed(str(chosen["motion"]), motion_seed_rng),
            seed=int(chosen["take_seed"]),
            body=str(chosen["body"]),
            rig=str(chosen["rig"]),
            width=self.width,
            height_px=self.height,
            imu_preset=str(chosen["imu_preset"]),
            faults=str(chosen["faults"]),
            detector=self.detector if self.semantic_channels else "none",
            semantic_mode=self.semantic_mode or "groups",
            store_rgb=self.include_rgb or self.render_mode == "rgb_array",
            pvh=self.include_pvh,
            pvh_resolution=self.pvh_grid.resolution[0],
            pvh_size=self.pvh_grid.size[0],
        )

    def _start_take(self, spec: TakeSpec) -> None:
        """Build the take's synthesizer (closing the previous one) unless it is already this take."""
        if self._synth is not None and self._synth.spec == spec:
            return  # frames are a pure function of (spec, t): the same take can be replayed
        self._close_take()
        self._synth = TakeSynthesizer(spec)
        info = self._synth.info
        if info.num_views != self.num_views or tuple(info.semantic_channels) != self.semantic_channels:
            raise ConfigError(f"take {spec.name!r}: {info.num_views} views and semantic channels "
                              f"{info.semantic_channels}, the observation space expects {self.num_views} and "
                              f"{self.semantic_channels}")
        if self.include_pvh and self._synth.pvh_grid.resolution != self.observation_space["pvh"].shape[1:]:
            raise ConfigError(f"take {spec.name!r}: PVH grid {self._synth.pvh_grid.resolution}, the observation "
                              f"space expects {self.observation_space['pvh'].shape[1:]}")

    def _close_take(self) -> None:
        if self._synth is not None:
            self._synth.close()
        self._synth = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode: draw (or take from ``options``) a take and show its frame 0.

        Args:
            seed: seeds ``self.np_random`` (Gymnasium); None keeps the current stream.
            options: reset options (module docstring: ``motion``, ``body``, ``rig``,
                ``imu_preset``, ``faults``, ``take_seed``), or None.

        Returns:
            ``(observation, info)`` of frame 0 (module docstring).

        Raises:
            ConfigError: a bad option (naming it).
        """
        if options is not None and not isinstance(options, dict):
            raise ConfigError(f"MocapReplayEnv.reset: options must be a dict (keys {', '.join(RESET_OPTIONS)}) or None, "
                              f"got {type(options).__name__} {options!r:.80}")
        super().reset(seed=seed)
        self._start_take(self._spec(dict(options or {})))
        self._sample = self._synth.sample(0)
        self._obs = self._observation(self._sample)
        self._scored, self._ended = None, False
        return _copy(self._obs), self._info(self._sample)

    def step(self, action: np.ndarray):
        """Score ``action`` against the observed frame and show the next one.

        Args:
            action: ``(17, 3)`` float, the tc17 joints minus the Hips, world axes, metres.

        Returns:
            ``(observation, reward, terminated, truncated, info)``: reward ``-MPJPE`` (metres);
            ``terminated`` after the last frame is scored; ``info`` adds ``scored_frame`` and
            ``mpjpe``.

        Raises:
            ResetNeeded: no episode is running.
            InputFormatError: the action is not in the action space (saying why).
        """
        if self._sample is None or self._ended:
            raise ResetNeeded("MocapReplayEnv.step: call reset() first (the episode has not started or has ended)")
        estimate = self._action(action)
        scored = self._sample
        error = float(joint_distances(estimate, scored.joint_set("tc17", root_relative=True)).mean())  # MPJPE, metres
        self._scored = (scored, estimate)
        self._ended = scored.index == self._synth.num_frames - 1
        if not self._ended:
            self._sample = self._synth.sample(scored.index + 1)
            self._obs = self._observation(self._sample)
        info = self._info(self._sample)
        info.update(scored_frame=scored.index, mpjpe=error)
        return _copy(self._obs), -error, self._ended, False, info

    def _action(self, action: np.ndarray) -> np.ndarray:
        """The action as float64 ``(17, 3)`` once it is known to lie in the action space."""
        return _checked_action(action, self.action_space)

    # ------------------------------------------------------------------ observation and info
    def _observation(self, s: Sample) -> dict[str, np.ndarray]:
        b = self._imu_bounds
        obs = {"mattes": np.clip(s.mattes, 0.0, 1.0).astype(np.float32)}
        if self.semantic_channels:
            obs["semantic"] = np.clip(s.semantic, 0.0, 1.0).astype(np.float32)
        obs["imu_orientation"] = _reading(s.imu_orientation, 1.0)
        obs["imu_acceleration"] = _reading(s.imu_acceleration, b.acceleration)
        obs["imu_gyro"] = _reading(s.imu_gyro, b.gyro)
        if self.include_magnetometer:
            obs["imu_magnetometer"] = _reading(s.imu_magnetometer, b.magnetometer)
        obs["imu_valid"] = np.asarray(s.imu_valid, dtype=bool).astype(np.int8)
        if self.include_rgb:
            obs["rgb"] = np.array(s.rgb, dtype=np.uint8)
        if self.include_pvh:
            occupancy, centre = self._synth.pvh(s)
            obs["pvh"] = np.clip(occupancy, 0.0, 1.0).astype(np.float32)
            obs["pvh_centre"] = np.asarray(centre, np.float32)
        return {k: obs[k] for k in self.observation_space.spaces}

    def _info(self, s: Sample) -> dict[str, Any]:
        calib = s.take.imu_calibration
        world = np.array(s.joints, dtype=np.float64)
        return {
            "frame": int(s.index),
            "joints_world": world,
            "joints_world_tc17": s.joint_set("tc17"),
            "joints_tc17": s.joint_set("tc17", root_relative=True),
            "root": world[_ROOT].copy(),
            "cameras": tuple(s.take.cameras),
            "imu_calibration": None if calib is None else {"ref": calib.ref.copy(), "bone": calib.bone.copy()},
            "take": self._synth.spec.to_dict(),
            **_observed_joints(s),
        }

    # ------------------------------------------------------------------ render and close
    def render(self) -> np.ndarray | None:
        """``(H, W, 3)`` uint8 RGB of view ``render_view`` of the last scored frame, truth in green
        and the last action (placed at the true root) in red; None without ``render_mode``.

        Raises:
            ResetNeeded: no episode has started.
        """
        if self.render_mode is None:
            gymnasium.logger.warn("MocapReplayEnv.render: no render_mode was given at construction")
            return None
        if self._sample is None:
            raise ResetNeeded("MocapReplayEnv.render: call reset() first")
        sample, estimate = self._scored if self._scored is not None else (self._sample, None)
        camera = sample.take.cameras[self.render_view]
        image = np.array(sample.rgb[self.render_view], dtype=np.uint8)
        skeletons = [(sample.joint_set("tc17"), GT_COLOUR)]
        if estimate is not None:
            skeletons.append((estimate + sample.joints[_ROOT], ESTIMATE_COLOUR))
        radius = max(1, round(min(image.shape[:2]) / 90))
        for joints, colour in skeletons:
            pixels, drawn = project_skeleton(camera, joints)
            draw_skeleton(image, pixels, _TC17_BONES, colour, drawn, thickness=1, radius=radius)
        return image

    def close(self) -> None:
        """Release the take's renderer; a later :meth:`reset` starts a new one."""
        self._close_take()
        self._sample = self._obs = self._scored = None


def _checked_action(action: Any, space: spaces.Box) -> np.ndarray:
    """``action`` as float64 if it is a real floating array of the space's shape within its bounds."""
    expected = f"a real floating-point array of shape {space.shape} (tc17 joints minus the Hips, metres)"
    try:
        array = np.asarray(action)
    except (ValueError, TypeError) as exc:  # ragged nested lists and the like
        raise InputFormatError(f"MocapReplayEnv.step: action must be {expected}; {exc}") from None
    if array.dtype.kind != "f":
        raise InputFormatError(f"MocapReplayEnv.step: action must be {expected}, got dtype {array.dtype} "
                               f"({type(action).__name__})")
    if array.shape != space.shape:
        raise InputFormatError(f"MocapReplayEnv.step: action must be {expected}, got shape {array.shape}")
    estimate = array.astype(np.float64)
    if not np.isfinite(estimate).all():
        raise InputFormatError(f"MocapReplayEnv.step: action must be finite, got {int((~np.isfinite(estimate)).sum())} "
                               "NaN / inf values")
    low, high = space.low.astype(np.float64), space.high.astype(np.float64)
    outside = (estimate < low) | (estimate > high)
    if outside.any():
        j, k = np.argwhere(outside)[0]
        raise InputFormatError(f"MocapReplayEnv.step: action must lie in the action space [{low.min():g}, "
                               f"{high.max():g}] m; joint {TC17[j]} axis {'xyz'[k]} is {estimate[j, k]:g}")
    return estimate


def _observed_joints(s: Sample) -> dict[str, np.ndarray]:
    """Which ``tc17`` joints this frame's observations support (``info``, module docstring)."""
    calib = s.take.imu_calibration
    calibrated = np.ones(len(IMU_NAMES), bool) if calib is None else calibrated_sensors(calib)
    usable = usable_samples(np.asarray(s.imu_orientation)[None], np.asarray(s.imu_valid)[None], calibrated)
    in_hull, _ = point_hull(s.mattes, s.take.cameras, s.joint_set("tc17"))
    return {"imu_joints_valid": sensors_trust(usable).valid[0, _TC17],
            "vision_joints_valid": in_hull,
            "views_valid": views_with_foreground(s.mattes)}


def _check_preset(option: str, name: object) -> None:
    """Load the preset ``name`` of reset option / choice set ``option`` (ConfigError if it is bad)."""
    if not (isinstance(name, str) and name):
        raise ConfigError(f"MocapReplayEnv: {option} must be a preset name or .toml path, got {name!r}")
    if option == "rig":
        _rig_views(name)
    else:
        {"body": load_body_shape, "imu_preset": load_preset, "faults": load_fault_config}[option](name)


def _check_options(options: dict[str, Any]) -> None:
    """Reset options: known keys with values of the right kind (module docstring)."""
    unknown = sorted(map(repr, set(options) - set(RESET_OPTIONS)))
    if unknown:
        raise ConfigError(f"MocapReplayEnv.reset: unknown options {', '.join(unknown)}; allowed: {', '.join(RESET_OPTIONS)}")
    for key, value in options.items():
        if key == "motion":
            _check_motion("MocapReplayEnv.reset: option motion", value)
        elif key == "take_seed":
            _take_seed(value)
        else:
            _check_preset(key, value)


def _copy(obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    return {k: v.copy() for k, v in obs.items()}


__all__ = ["DEFAULT_MOTIONS", "DEFAULT_BODIES", "MocapReplayEnv"]
