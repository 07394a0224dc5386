"""Which solved joints a lost IMU sample leaves untrusted: the sensors that drive each joint.

A sensor *drives* a TC21 joint when the joint's position (root-relative, world axes) depends
on the sensor's orientation along the kinematic chain: a joint's position sums the offsets of
its proper ancestors turned by their global orientations, and the Solved IMU (Eq. 10-11) sets
the global orientation of a joint from its nearest measured joint at or above it, the spine
(Spine, Spine1, Spine2) and the neck also from the sternum and the head at the ends of their
evenly bent chains (:data:`~synthcap.solve.solved_imu.SOLVED_CHAINS`). So a sensor drives the
far end of its bone and everything below it: the pelvis every joint but the Hips (at 0 in
root-relative joints), the right lower arm the right hand; not the joint at the near end of
its bone (the right forearm for the right lower arm: its position comes from the bones above),
and the foot sensors no TC21 joint (the feet are leaves). The full energy solve
(:mod:`synthcap.solve.imu_solver`) uses the same chain (its orientation term weighs each
sensor's bone; a lost sample has weight 0 there). With a pose prior the prior shares a lost
bone's rotation with the joints above it that have no sensor (clavicles, spine, neck), which
moves the near end of the bone too (about 10 mm for an upper arm lost for 1 s): there
(:data:`PRIOR_DRIVERS`) a sensor also drives the joint of its own bone. Elsewhere the prior
moves the other joints by a few millimetres, which is not flagged.

The full energy solve's acceleration term at frame t holds the two frames before at their
solution, so a lost sample keeps misplacing joints after the sensor is back, and not only the
ones it drives: its error reaches the bones above it through the accelerations of the sites
below them (a right upper arm lost for half a second: 220 mm at the right hand and 73 mm at
the right shoulder in the two frames after, on a generated random motion without prior). Each
acceleration sweep carries it two frames further, one more pair where a solver window starts
(:class:`SolveTrust`, :func:`acceleration_tail`): in those frames after a sensor is back
every joint but the root is invalid, confidence :data:`RECOVERING`. While a sensor stays lost
its held orientation moves nothing else (under 0.5 mm there), and a sensor lost for the whole
take never comes back: neither flags more than the joints it drives.

Per frame, a sample is usable where :func:`~synthcap.solve.solved_imu.valid_orientations`
says so (valid flag, finite orientation, sensor calibrated). A joint is **valid** where every
sensor driving it has a usable sample; its **confidence** is 1 there, else
:data:`PRIOR_FILLED` when the solve has a pose prior (the lost bones are then set by the
prior from the rest of the pose) and :data:`HELD` without one (the sensor's last usable
sample, or the rest pose before its first, stands in).
"""

from __future__ import annotations

import numpy as np

from synthcap.motion.joint_sets import IMU_NAMES, TC21, TC21_PARENTS
from synthcap.solve.solved_imu import SENSOR_JOINTS, SOLVED_CHAINS
from synthcap.validity import JointTrust

PRIOR_FILLED = 0.5  # confidence of a joint whose lost bones the pose prior fills in
HELD = 0.0  # confidence of a joint whose lost bones hold a stale sample (no prior)
RECOVERING = 0.5  # confidence of a joint in the frames after a loss that the acceleration term carries


def _orientation_sources() -> list[set[int]]:
    """Per TC21 joint, the sensors (IMU_NAMES indices) its solved global orientation comes from."""
    sensor_of = {int(j): s for s, j in enumerate(SENSOR_JOINTS)}
    chain_end = {TC21.index(name): sensor_of[TC21.index(chain[-1])] for chain in SOLVED_CHAINS for name in chain[:-1]}
    sources = []
    for joint in range(len(TC21)):
        k = joint
        while k not in sensor_of:  # the root (Hips) carries the pelvis sensor
            k = TC21_PARENTS[k]
        sources.append({sensor_of[k]} | ({chain_end[joint]} if joint in chain_end else set()))
    return sources


def sensor_drivers() -> np.ndarray:
    """``(21, 13)`` bool: ``[j, s]`` where sensor ``IMU_NAMES[s]`` drives TC21 joint ``j``
    (the module docstring)."""
    sources = _orientation_sources()
    drivers = np.zeros((len(TC21), len(IMU_NAMES)), bool)
    for joint in range(len(TC21)):
        a = TC21_PARENTS[joint]
        while a >= 0:
            drivers[joint, sorted(sources[a])] = True
            a = TC21_PARENTS[a]
    return drivers


SENSOR_DRIVERS = sensor_drivers()
PRIOR_DRIVERS = SENSOR_DRIVERS.copy()
PRIOR_DRIVERS[SENSOR_JOINTS, np.arange(len(IMU_NAMES))] = True


def solve_trust(usable: np.ndarray, prior: bool) -> JointTrust:
    """The trust of solved TC21 joints from which IMU samples were usable (module docstring).

    Args:
        usable: ``(K, 13)`` bool usable samples, sensors in ``IMU_NAMES`` order.
        prior: whether the solve fills lost bones from a pose prior (:data:`PRIOR_DRIVERS`
            instead of :data:`SENSOR_DRIVERS`; confidence :data:`PRIOR_FILLED` instead of :data:`HELD`).

    Returns:
        The :class:`JointTrust`: ``valid`` ``(K, 21)`` bool and ``confidence`` ``(K, 21)`` float32.
    """
    usable = np.asarray(usable, bool)
    drivers = PRIOR_DRIVERS if prior else SENSOR_DRIVERS
    lost = (~usable).astype(np.float32) @ drivers.T.astype(np.float32)  # (K, 21) driving sensors lost
    valid = lost == 0
    confidence = np.where(valid, np.float32(1.0), np.float32(PRIOR_FILLED if prior else HELD))
    return JointTrust(valid, confidence)


def acceleration_tail(sweeps: int) -> int:
    """Frames after a sensor is back that a full solve with ``sweeps`` acceleration sweeps
    (0: no acceleration term) still misplaces: two per sweep, two more at a window start."""
    return 2 * (sweeps + 1) if sweeps > 0 else 0


class SolveTrust:
    """:func:`solve_trust` of a solve's frames pushed in order, each once, with the
    :func:`acceleration_tail` of ``tail`` frames after a sensor is back (module docstring).

    Args:
        prior: whether the solve fills lost bones from a pose prior.
        tail: frames after a sensor's lost samples that are not trusted (0: frame-wise flags only).
    """

    def __init__(self, prior: bool, tail: int = 0):
        self.prior, self.tail = prior, tail
        self._usable = np.ones((0, len(IMU_NAMES)), bool)  # the last ``tail`` frames pushed

    def push(self, usable: np.ndarray) -> JointTrust:
        """The trust of the next ``K`` frames, with the acceleration tail after a sensor is back.

        Args:
            usable: ``(K, 13)`` bool usable samples of the next ``K`` frames.

        Returns:
            The :class:`JointTrust` of those frames, ``(K, 21)``.
        """
        usable = np.asarray(usable, bool)
        trust = solve_trust(usable, self.prior)
        if self.tail == 0:
            return trust
        history = np.concatenate([self._usable, usable])
        head = len(self._usable)
        lost_before = np.zeros(usable.shape, bool)
        for lag in range(1, self.tail + 1):  # a loop over the tail, not over frames
            before = np.arange(head - lag, head - lag + len(usable))
            lost_before |= (before >= 0)[:, None] & ~history[np.maximum(before, 0)]
        self._usable = history[max(0, len(history) - self.tail):]
        back = (usable & lost_before).any(axis=1)  # a sensor came back within the tail
        body = back[:, None] & (np.arange(len(TC21)) != 0)[None, :]  # every joint but the root
        return JointTrust(trust.valid & ~body, np.where(body, np.minimum(trust.confidence, RECOVERING),
                                                        trust.confidence))


def sensors_trust(valid: np.ndarray) -> JointTrust:
    """The trust of joints estimated from raw sensor readings alone (an LSTM on the 13
    orientations): a joint is valid where its driving sensors' samples arrived.

    Args:
        valid: ``(K, 13)`` bool, the sample arrived and is finite.

    Returns:
        The :class:`JointTrust`, ``(K, 21)`` (confidence :data:`HELD` where not valid).
    """
    return solve_trust(valid, prior=False)


__all__ = ["HELD", "PRIOR_DRIVERS", "PRIOR_FILLED", "RECOVERING", "SENSOR_DRIVERS", "SolveTrust", "acceleration_tail",
           "sensor_drivers", "sensors_trust", "solve_trust"]
