"""The simulated detector's errors that persist over frames: one :class:`DetectorTrack` per take.

A real 2D detector is not white noise around the true projection. Its errors come from
what it was trained on and from the image content, and the image content changes slowly,
so its errors persist. Each mechanism, with the physical reason and the parameters
(:mod:`synthcap.vision.detector_config`):

- **Systematic keypoint offsets** (``[offsets]``). A detector's keypoint is where its
  training labels put the joint: annotators mark visible landmarks on the body surface
  (the side of the hip, the front of the knee, the top of the shoulder), not the
  biomechanical joint centres a mocap skeleton has. Multi-view OpenPose / AlphaPose /
  DeepLabCut triangulated against marker-based joint centres differ systematically by
  30-50 mm at hip and knee and 1-15 mm at the ankle (Needham et al., Sci. Rep. 11, 2021).
  Modelled as a 3D offset per keypoint kind in the joint's body frame (:func:`body_frames`),
  the same in every view (so it triangulates to a biased point), plus a per-performer
  spread ``performer_sd`` drawn once per take. Joints the detector has no keypoint for
  (``absent``: OpenPose has no spine joints) are not reported at all.
- **Drift** (``[drift]``): the localisation error of a frame is the error of an image that
  differs little from the previous one (same clothing folds, same background, nearly the
  same pose), so it repeats: an Ornstein-Uhlenbeck process per view, joint and image axis,
  stationary sd ``sd`` (joint sizes, see ``JOINT_SIZE_M``) and correlation time
  ``correlation_time`` seconds. A look-back of a few frames cannot average it away.
- **Persistent left/right swaps** (``[swaps]``): left and right limbs look alike, above all
  from behind and side-on, and the ambiguity lasts as long as the view does. A two-state
  Markov chain per view and limb pair: onset probability per frame ``onset`` (x
  ``back_factor`` when the view sees the performer's back, blended by the cosine of the
  facing angle), mean run ``mean_frames``.
- **Missed bursts** (``[bursts]``): a detector that fails on an image (motion blur, an
  unusual pose, the person at the image border) fails on the next ones too. Two-state
  chains in which a whole view loses the person or a single joint is lost; and the draw
  that decides whether an occluded joint is missed is an OU process turned uniform, so a
  joint hidden behind the body or a prop stays missed (or stays guessed) for a while.
- **Lures** (``[lures]``): an object that looks like a limb (a pole, a table leg, a
  strap, clutter on the floor) is taken for one: the keypoint of a hand or foot sits on a
  fixed scene point (the nearest prop within ``prop_reach``, else a clutter point near the
  joint) for an event of ``mean_frames`` on average, with a confident score ("an object
  taken for a body segment", Nakano et al., Front. Sports Act. Living 2, 2020).

Everything is drawn once per take from one Generator, in a fixed order, from the true
joints of all frames, so a frame's detections do not depend on the order frames are asked
in (:meth:`DetectorTrack.frame`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.signal import lfilter
from scipy.special import ndtr

from synthcap.cameras.model import Camera
from synthcap.errors import ConfigError, InputFormatError
from synthcap.vision.detector_config import ALONG_BONE_ONLY, JOINT_KIND, DetectorConfig

LIMB_PAIRS: dict[str, tuple[str, ...]] = {"arms": ("Shoulder", "Arm", "ForeArm", "Hand"), "legs": ("UpLeg", "Leg", "Foot")}
# The distal joint whose direction to its proximal one is the "up" axis of a limb keypoint.
_LIMB_AXIS = {"elbow": ("Arm", "ForeArm"), "wrist": ("ForeArm", "Hand"), "knee": ("UpLeg", "Leg"), "ankle": ("Leg", "Foot")}


def limb_pairs(joint_names: Sequence[str]) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per limb pair of :data:`LIMB_PAIRS` present in ``joint_names``: the indices of its right
    and its left joints (joints present on both sides only)."""
    pairs = []
    for parts in LIMB_PAIRS.values():
        both = [p for p in parts if "Right" + p in joint_names and "Left" + p in joint_names]
        if both:
            pairs.append((np.array([joint_names.index("Right" + p) for p in both]),
                          np.array([joint_names.index("Left" + p) for p in both])))
    return pairs


# ----------------------------------------------------------------------- body frames
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-9)


def _perp(v: np.ndarray, axis: np.ndarray) -> np.ndarray:
    return v - (v * axis).sum(-1, keepdims=True) * axis


def _lateral(up: np.ndarray, lateral: np.ndarray, forward: np.ndarray) -> np.ndarray:
    """A unit lateral axis perpendicular to ``up``: ``lateral`` made perpendicular, blended
    into ``up x forward`` where the two nearly coincide (a thigh along the hip line)."""
    l1 = _perp(lateral, up)
    n = np.linalg.norm(l1, axis=-1, keepdims=True)
    alt = _unit(np.cross(up, _perp(forward, up)))
    w = np.clip((n - 0.2) / 0.2, 0.0, 1.0)
    return _unit(w * l1 / np.maximum(n, 1e-9) + (1 - w) * alt)


def body_frames(joints: np.ndarray, joint_names: Sequence[str]) -> np.ndarray:
    """``(T, J, 3, 3)`` body frame of each joint: columns ``(out, forward, up)`` in world axes.

    up: trunk joints (pelvis, spine, neck, shoulders, hips) Hips -> Neck; head Neck -> Head;
    limb joints from the joint towards its proximal neighbour (knee -> hip, ankle -> knee,
    elbow -> shoulder, wrist -> elbow). Lateral (towards the performer's left): the line
    between the hip joints (trunk below the shoulders, legs) or the shoulder joints (neck,
    head, arms), made perpendicular to up. forward = lateral x up (the way the trunk
    faces; x = y x z). out = lateral for left and central joints, -lateral for right ones.
    The frames come from joint centres only: a limb's twist about its bone is not known,
    which is why elbow and wrist offsets are along the bone only.

    Args:
        joints: ``(T, J, 3)`` world positions (m).
        joint_names: the ``J`` TC21 names; must include Hips, Neck, Head and both hips and
            shoulders, and for every limb joint its proximal neighbour.

    Returns:
        ``(T, J, 3, 3)`` float64 rotation matrices, body -> world.

    Raises:
        ConfigError: a joint the frames need is not among ``joint_names``.
    """
    names = tuple(joint_names)
    joints = np.nan_to_num(np.asarray(joints, dtype=np.float64))

    def at(name: str) -> np.ndarray:
        if name not in names:
            raise ConfigError(f"keypoint offsets need joint {name!r} for the body frames; the joints are {names}")
        return joints[:, names.index(name)]

    up_trunk = _unit(at("Neck") - at("Hips"))
    pelvis = _unit(_perp(at("LeftUpLeg") - at("RightUpLeg"), up_trunk))
    shoulders = _unit(_perp(at("LeftArm") - at("RightArm"), up_trunk))
    forward_trunk = np.cross(pelvis, up_trunk)
    frames = np.zeros(joints.shape[:2] + (3, 3))
    for j, name in enumerate(names):
        kind = JOINT_KIND.get(name)
        if kind is None:
            raise ConfigError(f"keypoint offsets: {name!r} is not a TC21 joint")
        side = "Left" if name.startswith("Left") else "Right" if name.startswith("Right") else ""
        lateral = shoulders if kind in ("neck", "head", "clavicle", "shoulder", "elbow", "wrist") else pelvis
        if kind in _LIMB_AXIS:
            proximal, joint = _LIMB_AXIS[kind]
            up = _unit(at(side + proximal) - at(side + joint))
        else:
            up = _unit(at("Head") - at("Neck")) if kind == "head" else up_trunk
        lat = _lateral(up, lateral, forward_trunk)
        frames[:, j] = np.stack([-lat if side == "Right" else lat, np.cross(lat, up), up], axis=-1)
    return frames


def performer_offsets(config: DetectorConfig, joint_names: Sequence[str], rng: np.random.Generator) -> np.ndarray:
    """This performer's keypoint offsets: the preset's mean per kind plus one ``performer_sd``
    draw per kind and component (both sides alike); elbow and wrist keep their along-bone
    component only.

    Args:
        config: the detector preset (``offsets`` per joint kind and ``performer_sd``, mm).
        joint_names: the ``J`` TC21 joints.
        rng: the draws (``(kinds, 3)`` normals when ``performer_sd`` > 0).

    Returns:
        ``(J, 3)`` metres, body frame ``(out, forward, up)`` (:func:`body_frames`).
    """
    o = config.offsets
    kinds = o.kinds()
    spread = rng.normal(0.0, o.performer_sd, (len(kinds), 3)) if o.performer_sd > 0 else np.zeros((len(kinds), 3))
    out = np.zeros((len(joint_names), 3))
    for j, name in enumerate(joint_names):
        k = kinds.index(JOINT_KIND[name])
        out[j] = np.asarray(getattr(o, kinds[k])) + spread[k]
        if kinds[k] in ALONG_BONE_ONLY:
            out[j, :2] = 0.0
    return out / 1000.0


# ----------------------------------------------------------------------- random processes
def markov_runs(onset: np.ndarray | float, mean_frames: float, shape: tuple[int, ...], num_frames: int,
                rng: np.random.Generator) -> np.ndarray:
    """Independent two-state Markov chains: off -> on with probability ``onset`` per frame,
    on -> off with ``1 / mean_frames`` (runs are geometric with mean ``mean_frames``); frame 0
    drawn from the stationary distribution of frame 0's onset.

    Args:
        onset: per-frame probability, a scalar or ``(T, *shape)``.
        mean_frames: the mean run length, frames (>= 1).
        shape: the shape of each frame's states.
        num_frames: ``T``.
        rng: the draws.

    Returns:
        ``(T, *shape)`` bool.
    """
    onset = np.broadcast_to(np.asarray(onset, dtype=np.float64), (num_frames,) + shape)
    p_off = 1.0 / mean_frames
    u = rng.random((num_frames,) + shape)
    start = rng.random(shape)
    out = np.zeros((num_frames,) + shape, bool)
    if num_frames == 0:
        return out
    state = start < onset[0] / (onset[0] + p_off)
    out[0] = state
    for t in range(1, num_frames):
        state = np.where(state, u[t] >= p_off, u[t] < onset[t])
        out[t] = state
    return out


def ou_process(num_frames: int, shape: tuple[int, ...], sd: float, correlation_frames: float,
               rng: np.random.Generator) -> np.ndarray:
    """Stationary Ornstein-Uhlenbeck samples: lag-k autocorrelation
    ``exp(-k / correlation_frames)``, standard deviation ``sd``.

    Args:
        num_frames: ``T``.
        shape: the shape of each frame's sample.
        sd: the stationary standard deviation.
        correlation_frames: the correlation time, frames.
        rng: the draws.

    Returns:
        ``(T, *shape)`` float64.
    """
    a = float(np.exp(-1.0 / correlation_frames))
    eps = rng.standard_normal((num_frames,) + shape)
    before = rng.standard_normal((1,) + shape) * sd  # the state before frame 0, stationary
    if num_frames == 0:
        return eps
    out, _ = lfilter([sd * np.sqrt(1.0 - a * a)], [1.0, -a], eps, axis=0, zi=a * before)
    return out


def run_lengths(states: np.ndarray) -> np.ndarray:
    """The lengths, frames, of the runs of True along axis 0 of ``states`` ``(T, ...)``, runs cut
    by the ends of the take included; ``(R,)`` int.
    """
    s = np.asarray(states, bool).reshape(len(states), -1)
    padded = np.concatenate([np.zeros((1, s.shape[1]), bool), s, np.zeros((1, s.shape[1]), bool)])
    d = np.diff(padded.astype(np.int8), axis=0)
    starts, stops = np.nonzero(d.T == 1), np.nonzero(d.T == -1)
    return stops[1] - starts[1]


# ----------------------------------------------------------------------- the track
@dataclass(frozen=True)
class TrackFrame:
    """The persistent detector state of one frame (:meth:`DetectorTrack.frame`).

    offsets: ``(J, 3)`` world m from joint centre to keypoint (None: none). drift:
    ``(V, J, 2)`` sizes (None). swapped: ``(V, P)`` bool (None). lost: ``(V, J)`` bool
    (None). occlusion_draw: ``(V, J)`` uniform draws deciding the misses of occluded joints
    (None: drawn per frame). lures: ``(view, joint, point (3,) world m, confidence)`` per
    active event.
    """

    offsets: np.ndarray | None = None
    drift: np.ndarray | None = None
    swapped: np.ndarray | None = None
    lost: np.ndarray | None = None
    occlusion_draw: np.ndarray | None = None
    lures: tuple[tuple[int, int, np.ndarray, float], ...] = ()


@dataclass(frozen=True)
class LureEvents:
    """Lure events: ``view``, ``joint``, ``start``, ``stop`` (frames, stop exclusive) ``(E,)``
    int64, ``point (E, 3)`` world m, ``confidence (E,)``."""

    view: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    joint: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    start: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    stop: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    point: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    confidence: np.ndarray = field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class DetectorTrack:
    """The persistent states of a take's detector (module docstring), over its ``T`` frames.

    joint_names: the ``J`` joints (all, absent ones included). offsets: ``(T, J, 3)`` world m
    (None when the preset has none); body_offsets: ``(J, 3)`` m, this performer's offsets in
    the body frame. drift ``(T, V, J, 2)`` float32 sizes; swapped ``(T, V, P)``; lost
    ``(T, V, J)``; occlusion_draw ``(T, V, J)`` float32 uniform; each None when off.
    """

    joint_names: tuple[str, ...]
    num_frames: int
    body_offsets: np.ndarray
    offsets: np.ndarray | None
    drift: np.ndarray | None
    swapped: np.ndarray | None
    lost: np.ndarray | None
    occlusion_draw: np.ndarray | None
    lures: LureEvents

    def frame(self, t: int) -> TrackFrame:
        """The persistent detector state of frame ``t`` (0 <= t < T), lures active there included.

        Raises:
            IndexError: ``t`` is outside the track.
        """
        if not 0 <= t < self.num_frames:
            raise IndexError(f"detector track has {self.num_frames} frames, asked for frame {t}")
        pick = lambda a: None if a is None else a[t]  # noqa: E731
        e = self.lures
        active = np.flatnonzero((e.start <= t) & (t < e.stop))
        lures = tuple((int(e.view[i]), int(e.joint[i]), e.point[i], float(e.confidence[i])) for i in active)
        return TrackFrame(pick(self.offsets), pick(self.drift), pick(self.swapped), pick(self.lost),
                          pick(self.occlusion_draw), lures)


def facing_cosine(joints: np.ndarray, joint_names: Sequence[str], cameras: Sequence[Camera]) -> np.ndarray:
    """The cosine between the trunk's forward direction and the horizontal direction from each
    camera to the Hips: +1 when the camera sees the performer's back, -1 the front.

    Args:
        joints: ``(T, J, 3)`` world positions, metres.
        joint_names: the ``J`` TC21 names (those :func:`body_frames` needs).
        cameras: the ``V`` cameras.

    Returns:
        ``(T, V)`` float64.

    Raises:
        ConfigError: a joint the body frames need is missing.
    """
    frames = body_frames(joints, joint_names)
    forward = frames[:, list(joint_names).index("Hips"), :, 1]  # (T, 3)
    hips = np.nan_to_num(np.asarray(joints, float)[:, list(joint_names).index("Hips")])
    centres = np.stack([c.centre for c in cameras])  # (V, 3)
    look = hips[:, None, :2] - centres[None, :, :2]
    look = look / np.maximum(np.linalg.norm(look, axis=-1, keepdims=True), 1e-9)
    f = forward[:, None, :2] / np.maximum(np.linalg.norm(forward[:, None, :2], axis=-1, keepdims=True), 1e-9)
    return (look * f).sum(-1)


def simulate_track(config: DetectorConfig, joints: np.ndarray, joint_names: Sequence[str],
                   cameras: Sequence[Camera], rng: np.random.Generator, fps: float = 60.0,
                   props: np.ndarray | None = None) -> DetectorTrack:
    """Draw a take's :class:`DetectorTrack`.

    Args:
        config: the detector preset.
        joints: ``(T, J, 3)`` true world joints (m) of every frame of the take.
        joint_names: the ``J`` TC21 names (e.g. TC17).
        cameras: the ``V`` cameras.
        rng: the take's detector-track Generator (draws in a fixed order: offsets, drift,
            swaps, bursts, occlusion, lures).
        fps: frame rate (correlation times are seconds).
        props: ``(K, 3)`` world anchor points of the scene's props (lures take the nearest).

    Returns:
        The :class:`DetectorTrack` of the ``T`` frames.

    Raises:
        InputFormatError: ``joints`` is not ``(T, J, 3)``.
        ConfigError: ``fps`` is not positive, or a joint the body frames need is missing.
    """
    names = tuple(joint_names)
    joints = np.asarray(joints, dtype=np.float64)
    if joints.ndim != 3 or joints.shape[1:] != (len(names), 3):
        raise InputFormatError(f"detector track: joints must be (T, {len(names)}, 3), got {joints.shape}")
    if not fps > 0:
        raise ConfigError(f"detector track: fps must be > 0, got {fps!r}")
    T, J, V = len(joints), len(names), len(cameras)
    body = performer_offsets(config, names, rng)
    offsets = None
    if config.offsets.active:
        offsets = np.einsum("tjab,jb->tja", body_frames(joints, names), body)
    d = config.drift
    drift = ou_process(T, (V, J, 2), d.sd, d.correlation_time * fps, rng).astype(np.float32) if d.sd > 0 else None
    s = config.swaps
    pairs = limb_pairs(names)
    swapped = None
    if s.onset > 0 and pairs:
        back = np.clip(facing_cosine(joints, names, cameras), 0.0, 1.0)  # (T, V)
        onset = np.clip(s.onset * (1.0 + (s.back_factor - 1.0) * back), 0.0, 1.0)[..., None]
        swapped = markov_runs(np.broadcast_to(onset, (T, V, len(pairs))), s.mean_frames, (V, len(pairs)), T, rng)
    b = config.bursts
    lost = None
    if b.view_onset > 0 or b.joint_onset > 0:
        lost = np.zeros((T, V, J), bool)
        if b.view_onset > 0:
            lost |= markov_runs(b.view_onset, b.view_mean_frames, (V,), T, rng)[..., None]
        if b.joint_onset > 0:
            lost |= markov_runs(b.joint_onset, b.joint_mean_frames, (V, J), T, rng)
    occlusion_draw = None
    if b.occlusion_correlation_time > 0:
        occlusion_draw = ndtr(ou_process(T, (V, J), 1.0, b.occlusion_correlation_time * fps, rng)).astype(np.float32)
    lures = _lure_events(config, joints, names, V, rng, props)
    return DetectorTrack(names, T, body, offsets, drift, swapped, lost, occlusion_draw, lures)


def _lure_events(config: DetectorConfig, joints: np.ndarray, names: tuple[str, ...], V: int,
                 rng: np.random.Generator, props: np.ndarray | None) -> LureEvents:
    c = config.lures
    targets = [names.index(n) for n in c.joints if n in names and n not in config.absent]
    if c.onset <= 0 or not targets:
        return LureEvents()
    T = len(joints)
    states = markov_runs(c.onset, c.mean_frames, (V, len(targets)), T, rng)
    padded = np.concatenate([np.zeros((1, V, len(targets)), bool), states, np.zeros((1, V, len(targets)), bool)])
    step = np.diff(padded.astype(np.int8), axis=0)
    t0, v, k = np.nonzero(step == 1)
    order = np.lexsort((k, v, t0))
    t0, v, k = t0[order], v[order], k[order]
    stops = np.array([np.flatnonzero(step[t0[i] + 1 :, v[i], k[i]] == -1)[0] + t0[i] + 1 for i in range(len(t0))], np.int64)
    joint = np.array(targets, np.int64)[k] if len(k) else np.zeros(0, np.int64)
    radius = rng.uniform(*c.distance, size=len(t0))
    angle = rng.uniform(0.0, 2 * np.pi, size=len(t0))
    confidence = rng.uniform(*c.confidence, size=len(t0))
    at = np.nan_to_num(joints[t0, joint]) if len(t0) else np.zeros((0, 3))
    point = at + np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros_like(radius)], axis=-1)
    if props is not None and len(props) and len(t0):
        props = np.asarray(props, dtype=np.float64).reshape(-1, 3)
        dist = np.linalg.norm(at[:, None] - props[None], axis=-1)
        near = dist.min(axis=1) <= c.prop_reach
        point[near] = props[dist.argmin(axis=1)[near]]
    return LureEvents(v.astype(np.int64), joint, t0.astype(np.int64), stops, point, confidence)


__all__ = ["DetectorTrack", "LIMB_PAIRS", "LureEvents", "TrackFrame", "body_frames", "facing_cosine", "limb_pairs",
           "markov_runs", "ou_process", "performer_offsets", "run_lengths", "simulate_track"]
