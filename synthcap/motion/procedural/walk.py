"""Procedural walking with a turn: footstep plan, swing trajectories, two-bone leg IK.

Construction (all lengths scale with the skeleton's stature H):

1. Speed ramps up from standing over ``ramp_seconds`` and back down to a stop (C2
   smoothstep), so the take starts and ends standing in double support.
2. The path is straight, turns by ``turn_degrees`` halfway along (heading follows a
   smoothstep in arc length, radius ~1.6 m), then goes straight again. The subject faces
   -Y at heading 0 (the T-pose frame of :mod:`.anthropometry`).
3. Gait phase ``phi`` is tied to distance: ``dphi/ds = 1 / step_length(s)``, the step
   length growing with the current speed during the ramps (the cadence stays), so the
   first and last steps are short. The right foot's mid-stances are at even phases, the
   left's at odd ones; each stance spans ``+-duty`` step units around
   them, so both feet are down for ``2 * duty - 1`` step units at every step. A plant lies
   on the path, offset sideways by the step width, a little behind the pelvis's
   mid-stance arc length (``plant_lag``: the leading leg reaches less far at heel strike,
   the trailing one gains reach from the heel rise). The take starts with both feet beside
   the pelvis and ends with both feet side by side between the last two natural plants.
4. A planted foot does not move: flat on the floor (ankle at rest ankle height), yawed to
   the path heading plus toe-out. In late stance the heel rises, the foot pivoting about
   its fixed toe tip. The swing toe tip follows the path's offset curve to the next plant
   (still for the first 8% and last 5% of the swing so the foot lifts before moving and stops
   before touching down; in between its speed rises smoothly over a quarter of the travel,
   holds and falls again: a peak 4/3 of the mean, 5-5.6 m/s for the toe at 1.3 m/s, near
   the Bandai walks' 4.3-5.4 m/s at 1.2-1.5 m/s; a quintic smoothstep gave 7.5-7.9 m/s),
   lifted by a C2 bump; the foot levels out by mid-swing and lands flat.
5. The pelvis follows the path with lateral sway towards the stance foot, rotation
   (the swing-side hip forward) and list; its height is the highest at which every foot
   on the floor is reached with the knee still flexed by ``stance_knee``, smoothed from
   below (the end of each swing counts too, so the foot lands where planned). The IK never
   lets a knee straighten past ``min_knee`` (no hyperextension); a swing foot beyond reach
   is drawn in smoothly (it touches nothing).
6. Legs: analytic two-bone IK with the knee in the plane of the foot's heading; the
   ankle rotation then sets the planned foot orientation. Torso counter-rotates, head
   faces the path, arms swing opposite the legs.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import gaussian_filter1d, minimum_filter1d

from synthcap import rotations
from synthcap.errors import ConfigError
from synthcap.motion.joint_sets import TC21
from synthcap.motion.procedural.leg_ik import LegGeometry, solve_leg
from synthcap.motion.procedural.limits import JOINT_LIMITS, anatomical_to_local, joint_angles, joint_rotation
from synthcap.motion.procedural.pose import FPS, floor_offset, frame_times, full_rotations, resolve_skeleton
from synthcap.motion.procedural.profiles import bump, eased_travel, keyframes, ramp, saturate, smoothstep
from synthcap.motion.skeleton import Motion, Skeleton

SIDES = (("Right", -1.0, 0), ("Left", 1.0, 1))  # name, lateral sign (+X is left), phase offset
REACH_MARGIN = 0.003  # metres kept between a planted foot and the bent leg's reach
REACHED_SWING = 0.8  # from this fraction of the swing on, the foot must be within reach


@dataclass(frozen=True)
class GaitStyle:
    """Gait parameters; lengths are fractions of stature, angles in degrees."""

    step_length: float = 0.36  # at 1.3 m/s, scaled by (speed / 1.3) ** 0.25 (cadence takes the rest)
    first_step: float = 0.3  # shortest step (start and end), relative to the cruise one
    duty: float = 0.58  # half stance, in step units: stance = 58% of the stride
    step_width: float = 0.04  # ankle's offset from the path
    toe_clearance: float = 0.03  # peak toe-tip lift in mid-swing
    lift_delay: float = 0.08  # fraction of the swing the foot rises before moving forward
    land_delay: float = 0.05  # fraction of the swing the foot descends after stopping
    swing_rise: float = 0.25  # fraction of the forward travel over which the foot speeds up (and slows down)
    plant_lag: float = 0.1  # step units: plants lie this far behind the mid-stance pelvis
    heel_off: float = 0.05  # step units after mid-stance at which the heel starts to rise
    toe_off_pitch: float = 35.0  # foot pitch (heel up, about the toe tip) at toe-off
    toe_out: float = 5.0
    pelvis_rotation: float = 5.0
    pelvis_list: float = 3.0
    pelvis_sway: float = 0.012
    trunk_lean: float = 1.5  # per spine joint
    arm_hang: float = -78.0  # shoulder elevation (anatomical Y)
    arm_forward: float = 4.0
    arm_swing: float = 18.0
    elbow: float = 15.0
    elbow_swing: float = 12.0
    min_knee: float = 6.0  # the knee never straightens further (IK saturation)
    stance_knee: float = 12.0  # planted legs keep at least this flexion (sets the pelvis height)
    ramp_seconds: float = 1.0
    turn_radius: float = 1.6  # metres


def gait_style(seed: int) -> GaitStyle:
    """The default :class:`GaitStyle` with a few parameters each scaled by a uniform factor in
    [0.92, 1.08] drawn from a generator seeded by ``seed``."""
    rng = np.random.default_rng(seed)
    base = GaitStyle()
    keys = ("step_length", "toe_clearance", "pelvis_rotation", "pelvis_sway", "arm_swing", "elbow", "toe_out")
    return replace(base, **{k: getattr(base, k) * rng.uniform(0.92, 1.08) for k in keys})


@dataclass(frozen=True)
class Path:
    """Horizontal path sampled by arc length: positions ``xy (N, 2)`` and heading ``psi (N,)``."""

    s: np.ndarray
    xy: np.ndarray
    psi: np.ndarray

    @classmethod
    def with_turn(cls, length: float, turn: float, radius: float) -> "Path":
        """A path from the origin, heading 0 (facing -Y), turning halfway along.

        Args:
            length: total arc length (metres).
            turn: heading change (radians, positive counter-clockwise seen from above),
                made by a smoothstep in arc length over ``abs(turn) * radius`` metres,
                clipped to [0.5, 0.4 * length], centred on the path's middle.
            radius: the nominal turn radius (metres).

        Returns:
            The Path, sampled every 2 mm of arc length (at least 2000 samples).
        """
        s = np.linspace(0.0, length, max(2000, int(length / 0.002)))
        arc = float(np.clip(abs(turn) * radius, 0.5, 0.4 * length))
        psi = turn * smoothstep((s - (length - arc) / 2.0) / arc)
        d = np.column_stack([np.sin(psi), -np.cos(psi)])
        xy = np.concatenate([[[0.0, 0.0]], np.cumsum((d[1:] + d[:-1]) / 2.0 * np.diff(s)[:, None], axis=0)])
        return cls(s, xy, psi)

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``(..., 2)`` and headings ``(...)`` at arc lengths ``s``."""
        xy = np.stack([np.interp(s, self.s, self.xy[:, k]) for k in range(2)], axis=-1)
        return xy, np.interp(s, self.s, self.psi)


def left_of(psi: np.ndarray) -> np.ndarray:
    """``(..., 2)`` the subject's left (horizontal unit vector) at heading ``psi``."""
    return np.stack([np.cos(psi), np.sin(psi)], axis=-1)


@dataclass(frozen=True)
class StepPlan:
    """Gait phase as a function of arc length and the plant arc length of every stance."""

    s: np.ndarray
    phi: np.ndarray
    length: float
    steps: int
    duty: float
    lag: float

    @classmethod
    def build(cls, s_t: np.ndarray, active: np.ndarray, step: float, style: GaitStyle) -> "StepPlan":
        """Steps of length ``step * v / v_cruise`` (no shorter than ``first_step``: the
        cadence stays that of the cruise while speeding up and slowing down) along the arc
        lengths ``s_t`` reached at speed fractions ``active``.

        Args:
            s_t: ``(T,)`` arc length (metres) reached at each frame, increasing.
            active: ``(T,)`` speed as a fraction of the cruise speed at each frame.
            step: the cruise step length (metres).
            style: supplies ``first_step``, ``duty`` and ``plant_lag``.

        Returns:
            The plan: phase 0.5 at the start, ``steps + 0.5`` at the end (at least 2 steps).
        """
        length = float(s_t[-1])
        s = np.linspace(0.0, length, max(2000, int(length / 0.002)))
        frac = np.interp(s, s_t, active)
        inv = 1.0 / (step * np.clip(frac, style.first_step, 1.0))
        total = np.concatenate([[0.0], np.cumsum((inv[1:] + inv[:-1]) / 2.0 * np.diff(s))])
        steps = max(2, int(round(total[-1])))
        return cls(s, 0.5 + total * steps / total[-1], length, steps, style.duty, style.plant_lag)

    def phase(self, s: np.ndarray) -> np.ndarray:
        """Gait phase (step units; right mid-stances at even phases) at arc lengths ``s`` (metres)."""
        return np.interp(s, self.s, self.phi)

    def plant(self, centre: np.ndarray) -> np.ndarray:
        """Arc length of the plant of the stance centred at phase ``centre``."""
        natural = np.interp(centre - self.lag, self.phi, self.s)
        s = np.where(centre - self.duty <= 0.5, 0.0, natural)
        # the two stances the take ends in: side by side, between their natural plants
        last = np.interp(self.steps + np.array([0.0, 1.0]) - self.lag, self.phi, self.s).mean()
        return np.where(centre + self.duty >= self.steps + 0.5, last, s)


def _distance(t: np.ndarray, speed: float, rise: float) -> tuple[np.ndarray, np.ndarray]:
    """Arc length ``s(t)`` and activity ``v(t)/speed`` of the speed ramp (10x oversampled)."""
    fine = np.linspace(0.0, t[-1], 10 * (len(t) - 1) + 1)
    v = speed * ramp(fine, t[-1], rise)
    s = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) / 2.0 * np.diff(fine))])
    return s[::10], ramp(t, t[-1], rise)


def _check_args(speed: float, turn_degrees: float) -> None:
    if not (np.isfinite(speed) and 0.3 <= speed <= 1.4):
        raise ConfigError(f"walking: speed must be in [0.3, 1.4] m/s (the gait is tuned for walking), got {speed!r}")
    if not (np.isfinite(turn_degrees) and abs(turn_degrees) <= 180.0):
        raise ConfigError(f"walking: turn_degrees must be in [-180, 180], got {turn_degrees!r}")


@dataclass(frozen=True)
class FootTrack:
    """Planned ankle positions ``(T, 3)``, foot world rotations ``(T, 4)`` and ``reached (T,)``.

    ``reached`` marks the frames in which the leg must reach the planned ankle: stance, and
    the end of the swing, so the foot lands where planned without the leg snapping straight.
    """

    ankle: np.ndarray
    rotation: np.ndarray
    reached: np.ndarray

    @property
    def forward(self) -> np.ndarray:
        """``(T, 3)`` the foot's forward direction in the world: its local -Y axis rotated."""
        return rotations.rotate(self.rotation, np.array([0.0, -1.0, 0.0]))


def _foot_rotation(yaw: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """World foot rotations: heading ``yaw`` then ``pitch`` about the foot's X (> 0 heel up)."""
    return rotations.from_euler(np.column_stack([yaw, pitch, np.zeros_like(yaw)]), "ZXY")


def _foot_track(
    path: Path,
    plan: StepPlan,
    phi: np.ndarray,
    side: tuple[str, float, int],
    style: GaitStyle,
    stature: float,
    ankle_height: float,
    toe: np.ndarray,
) -> FootTrack:
    """One foot's plan, driven by its toe tip: flat stance, heel rise, swing, flat landing.

    ``u`` is the phase since the foot's last mid-stance: flat until ``heel_off``; the heel
    then rises (pitch about the fixed toe tip) through toe-off (``u = duty``) to
    ``toe_off_pitch`` early in the swing and levels out by mid-swing; the toe tip travels
    along the path's offset curve to the next plant, lifted by a C2 bump, and the foot lands
    flat at heel strike (``u = 2 - duty``). ``toe`` is the toe tip's offset in the foot frame.
    """
    _, lateral, offset = side
    duty = plan.duty
    prev = 2.0 * np.floor((phi - offset) / 2.0) + offset
    u = phi - prev
    s_a, s_b = plan.plant(prev), plan.plant(prev + 2.0)
    tau = np.clip((u - duty) / (2.0 - 2.0 * duty), 0.0, 1.0)
    h = eased_travel((tau - style.lift_delay) / (1.0 - style.lift_delay - style.land_delay), style.swing_rise)
    xy, psi = path.at(s_a + (s_b - s_a) * h)
    xy = xy + lateral * style.step_width * stature * left_of(psi)
    yaw = psi + lateral * np.radians(style.toe_out)
    flat = _foot_rotation(yaw, np.zeros_like(yaw))
    toe_tip = np.column_stack([xy, np.full(len(u), ankle_height)]) + rotations.rotate(flat, toe)
    toe_tip[:, 2] += style.toe_clearance * stature * bump(tau)
    keys = np.array([0.0, style.heel_off, duty + 0.1, 1.0, 2.0])
    # no heel rise while the take starts or ends standing (the feet stay flat there)
    gate = smoothstep((phi - 0.5) / 0.6) * smoothstep((plan.steps + 0.5 - phi) / 0.6)
    pitch = gate * keyframes(keys, np.radians([0.0, 0.0, style.toe_off_pitch, 0.0, 0.0]), u)
    rot = _foot_rotation(yaw, pitch)
    return FootTrack(toe_tip - rotations.rotate(rot, toe), rot, (u <= duty) | (tau >= REACHED_SWING))


def _toe_offset(skel: Skeleton, foot: int, stature: float, ankle_height: float) -> np.ndarray:
    """The toe tip in the foot frame: the foot's end-site child, else a Winter-proportioned one."""
    for c in skel.children(foot):
        if skel.is_end_site[c]:
            return skel.offsets[c]
    return np.array([0.0, -0.114 * stature, -ankle_height])


def _root_heights(cap: np.ndarray) -> np.ndarray:
    """A smooth curve lying below ``cap`` everywhere: a min filter, then a Gaussian within its window."""
    radius, sigma = 9, 3.0
    low = minimum_filter1d(cap, 2 * radius + 1, mode="nearest")
    return gaussian_filter1d(low, sigma, truncate=radius / sigma, mode="nearest")


def walking(
    seconds: float = 10.0,
    speed: float = 1.3,
    turn_degrees: float = 90.0,
    seed: int = 0,
    skeleton: Skeleton | None = None,
) -> Motion:
    """A walk at 60 Hz from standing to standing, turning by ``turn_degrees`` halfway.

    Args:
        seconds: duration (>= 3 s), including the speed ramps at both ends.
        speed: cruise speed along the path (m/s); the take's mean speed is lower by the ramps.
        turn_degrees: heading change, positive = counter-clockwise seen from above (a left turn).
        seed: jitters the gait style (:func:`gait_style`); same seed, same arrays.
        skeleton: a TC21 skeleton with a T-pose rest pose (default skeleton if None).
    """
    skel = resolve_skeleton(skeleton)
    t = frame_times(seconds, "walking", minimum=3.0)
    _check_args(speed, turn_degrees)
    style = gait_style(seed)
    stature = skel.height()
    s_t, active = _distance(t, speed, style.ramp_seconds)
    path = Path.with_turn(float(s_t[-1]), np.radians(turn_degrees), style.turn_radius)
    plan = StepPlan.build(s_t, active, style.step_length * stature * (speed / 1.3) ** 0.25, style)
    phi = plan.phase(s_t)
    rest = skel.rest_positions()
    feet = {}
    for side in SIDES:
        foot = skel.index(f"{side[0]}Foot")
        height = rest[foot, 2] - rest[:, 2].min()
        toe = _toe_offset(skel, foot, stature, height)
        feet[side[0]] = _foot_track(path, plan, phi, side, style, stature, height, toe)
    angles = _upper_body(phi, active, style)
    centre, psi = path.at(s_t)
    angles[:, 0, 0] = psi - np.radians(style.pelvis_rotation) * active * np.sin(np.pi * phi)
    root_xy = centre - style.pelvis_sway * stature * (active * np.cos(np.pi * phi))[:, None] * left_of(psi)
    local = anatomical_to_local(angles)
    knees = np.radians([style.min_knee, style.stance_knee])
    root = _place_root_and_legs(skel, root_xy, local[:, 0], feet, knees, local)
    return Motion(skel, root, full_rotations(skel, local), FPS,
                  f"procedural:walk(speed={speed:g}, turn={turn_degrees:g}, seed={seed})")  # fmt: skip


def _upper_body(phi: np.ndarray, active: np.ndarray, style: GaitStyle) -> np.ndarray:
    """Anatomical angles ``(T, 21, 3)`` of pelvis list, torso, head and arms (legs left at 0)."""
    ang = np.zeros((len(phi), len(TC21), 3))
    sw, cw = active * np.sin(np.pi * phi), active * np.cos(np.pi * phi)
    rot = np.radians(style.pelvis_rotation) * sw  # pelvis yaw oscillation is -rot
    lst = np.radians(style.pelvis_list) * cw
    ang[:, 0, 2] = lst
    for name in ("Spine", "Spine1", "Spine2", "Spine3"):
        j = TC21.index(name)
        ang[:, j] = np.column_stack([np.radians(style.trunk_lean) * active, -lst / 4.0, 1.5 * rot / 4.0])
    for name in ("Neck", "Head"):
        ang[:, TC21.index(name), 0] = -2.0 * np.radians(style.trunk_lean) * active
        ang[:, TC21.index(name), 2] = -rot / 4.0
    for side, sign in (("Right", 1.0), ("Left", -1.0)):
        swing = np.radians(style.arm_forward) + sign * np.radians(style.arm_swing) * sw
        ang[:, TC21.index(f"{side}Arm"), :2] = np.column_stack([np.full_like(sw, np.radians(style.arm_hang)), swing])
        elbow = np.radians(style.elbow) + np.radians(style.elbow_swing) * (active + sign * sw) / 2.0
        ang[:, TC21.index(f"{side}ForeArm"), 0] = elbow
    return ang


def _ankle_within_limits(name: str, local: np.ndarray) -> np.ndarray:
    """Ankle rotations with their angles softly kept inside the limits.

    Meant for the swing (a stretched swing leg would otherwise over-flex the ankle); planted
    feet normally stay inside the untouched band, where their planned pose is exact.
    """
    lim = JOINT_LIMITS[name]
    ang = joint_angles(name, local)
    for k in range(3):
        ang[:, k] = saturate(ang[:, k], lim.lo[k], lim.hi[k], np.radians(5.0))
    return joint_rotation(name, ang)


def _place_root_and_legs(
    skel: Skeleton,
    root_xy: np.ndarray,
    root_q: np.ndarray,
    feet: dict[str, FootTrack],
    knees: np.ndarray,
    local: np.ndarray,
) -> np.ndarray:
    """Root positions ``(T, 3)``; writes the hip, knee and ankle rotations into ``local``.

    ``knees``: (least knee flexion of any leg, least knee flexion of a planted leg), radians.
    """
    min_knee, stance_knee = knees
    legs = {}
    caps = []
    for side, track in feet.items():
        hip_j, knee_j, ankle_j = (skel.index(f"{side}{n}") for n in ("UpLeg", "Leg", "Foot"))
        geom = LegGeometry(skel.offsets[knee_j], skel.offsets[ankle_j])
        hip_rel = rotations.rotate(root_q, skel.offsets[hip_j])
        reach = geom.reach(stance_knee) - REACH_MARGIN
        dh = np.linalg.norm(root_xy + hip_rel[:, :2] - track.ankle[:, :2], axis=1)
        if np.any(dh[track.reached] >= reach):
            raise ConfigError(f"walking: the {side.lower()} foot plan is out of the leg's reach; lower the speed")
        cap = track.ankle[:, 2] + np.sqrt(np.maximum(reach**2 - dh**2, 0.0)) - hip_rel[:, 2]
        caps.append(np.where(track.reached, cap, np.inf))
        legs[side] = (hip_j, knee_j, ankle_j, geom, hip_rel)
    cap = np.minimum(np.min(caps, axis=0), floor_offset(skel))
    root = np.column_stack([root_xy, _root_heights(cap)])
    root_m = rotations.to_matrix(root_q)
    for side, (hip_j, knee_j, ankle_j, geom, hip_rel) in legs.items():
        track = feet[side]
        thigh, knee = solve_leg(geom, root + hip_rel, track.ankle, track.forward, min_knee)
        shin = thigh @ rotations.to_matrix(knee)
        local[:, hip_j] = rotations.from_matrix(np.swapaxes(root_m, 1, 2) @ thigh)
        local[:, knee_j] = knee
        ankle = rotations.from_matrix(np.swapaxes(shin, 1, 2) @ rotations.to_matrix(track.rotation))
        local[:, ankle_j] = _ankle_within_limits(skel.names[ankle_j], ankle)
    return root
