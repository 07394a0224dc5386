"""The trust of every pipeline row (:mod:`synthcap.validity`), frame by frame or per take.

Per row, for the frames pushed:

- ``Solved IMU``: :func:`~synthcap.solve.validity.solve_trust` of the frame's IMU samples;
- ``IMU-LSTM``: its input's trust over the look-back window (:func:`~synthcap.validity.over_lookback`):
  the solved joints' trust (``imu_input = "solved"``) or that of the raw sensors
  (:func:`~synthcap.solve.validity.sensors_trust`; an LSTM on raw orientations also takes
  the sensors the kinematic chain gives each joint as the ones that drive it);
- ``PVH``: :func:`~synthcap.vision.hull_support.vision_trust` of the convnet's joints in
  the frame's volume; ``PVH-LSTM``: that over the look-back;
- ``Averaged fusion``, ``Dense fusion``: :func:`~synthcap.baselines.fusion.fused_trust` of
  the fused joints against the two LSTMs' joints and trust.

:class:`RowTrust` keeps the look-back windows of one take, so pushing a take frame by frame
or whole gives the same flags. Everything is array code over frames and joints.
"""

from __future__ import annotations

import numpy as np
import torch

from synthcap.baselines.fusion import fused_trust
from synthcap.data.sample import joint_indices
from synthcap.predict.rows import AVERAGED, DENSE, IMU_LSTM, PVH, PVH_LSTM, SOLVED_IMU
from synthcap.solve.take_solve import TakeSolveStream
from synthcap.solve.validity import sensors_trust
from synthcap.validity import JointTrust, LookbackTrust
from synthcap.vision.hull_support import vision_trust

FUSED = (AVERAGED, DENSE)


def _numpy(x) -> np.ndarray:
    return x.detach().cpu().numpy() if torch.is_tensor(x) else np.asarray(x)


class RowTrust:
    """The trust of one take's rows.

    Args:
        joint_set: the rows' joints (a TC21 subset by name).
        lookback: the LSTMs' look-back (frames).
        imu_input: ``"raw"`` or ``"solved"``, the IMU LSTM's input.
        solve: the take's IMU solve (for its calibration and prior), None without one.
    """

    def __init__(self, joint_set: str, lookback: int, imu_input: str, solve: TakeSolveStream | None):
        self.index, self.imu_input, self.solve = joint_indices(joint_set), imu_input, solve
        self.vision_window, self.imu_window = LookbackTrust(lookback), LookbackTrust(lookback)

    def imu(self, orientation: np.ndarray, valid: np.ndarray, lstm: bool) -> dict[str, JointTrust]:
        """The IMU rows' trust of K frames.

        Args:
            orientation: ``(K, 13, 4)`` wxyz IMU orientations (NaN where a sensor gave none).
            valid: ``(K, 13)`` bool, the sensors that gave a reading.
            lstm: also the IMU LSTM's trust (over its look-back).

        Returns:
            ``Solved IMU`` (with a solve) and ``IMU-LSTM`` (with ``lstm``) -> ``(K, J)`` :class:`JointTrust`.
        """
        out: dict[str, JointTrust] = {}
        if self.solve is not None:
            out[SOLVED_IMU] = self.solve.trust(orientation, valid).joints(self.index)
        if lstm:
            usable = np.asarray(valid, bool) & np.all(np.isfinite(orientation), axis=-1)
            source = out[SOLVED_IMU] if self.imu_input == "solved" else sensors_trust(usable).joints(self.index)
            out[IMU_LSTM] = self.imu_window.push(source)
        return out

    def vision(self, support: np.ndarray, lstm: bool) -> dict[str, JointTrust]:
        """The vision rows' trust of K frames.

        Args:
            support: ``(K, J)`` hull support of the convnet's joints
                (:func:`~synthcap.vision.hull_support.hull_support`).
            lstm: also the vision LSTM's trust (over its look-back).

        Returns:
            ``PVH`` and (with ``lstm``) ``PVH-LSTM`` -> ``(K, J)`` :class:`JointTrust`.
        """
        out = {PVH: vision_trust(support)}
        if lstm:
            out[PVH_LSTM] = self.vision_window.push(out[PVH])
        return out

    @staticmethod
    def fused(rows: dict[str, object], trust: dict[str, JointTrust]) -> dict[str, JointTrust]:
        """The fusions' trust.

        Args:
            rows: row -> ``(K, J, 3)`` joints (metres; numpy or torch).
            trust: row -> ``(K, J)`` trust, the two LSTMs' at least.

        Returns:
            Each fusion row present in ``rows`` -> ``(K, J)`` trust; empty without both LSTMs.
        """
        if PVH_LSTM not in trust or IMU_LSTM not in trust:
            return {}
        streams = [_numpy(rows[PVH_LSTM]), _numpy(rows[IMU_LSTM])]
        return {row: fused_trust(_numpy(rows[row]), streams, [trust[PVH_LSTM], trust[IMU_LSTM]])
                for row in FUSED if row in rows}


__all__ = ["RowTrust"]
