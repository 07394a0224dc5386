"""Modality fusion (Sec. 3.6) and the end-to-end model of Fig. 3.

:class:`DenseFusion`: concatenated vision and IMU joint vectors -> 64 units (ReLU) -> joint
vector (with ``residual``, added to the streams' average or to a learnt per-coordinate mix). :class:`AveragedFusion`: the
naive average baseline. :class:`FusedPoseModel`: PVH convnet per frame -> vision LSTM, IMU
input -> IMU LSTM, then fusion; the end-to-end fine-tuning stage trains it whole.
All joints ``(B, J, 3)`` root-relative metres.
"""

from __future__ import annotations

import torch
from torch import nn

from synthcap.errors import InputFormatError
from synthcap.models.config import FusionConfig
from synthcap.models.pvh_net import PVHNet
from synthcap.models.temporal import JointLSTM


def _check_pair(vision: torch.Tensor, imu: torch.Tensor, joints: int) -> None:
    if vision.shape != imu.shape or vision.dim() != 3 or vision.shape[1:] != (joints, 3):
        raise InputFormatError(
            f"fusion: expected two (B, {joints}, 3) joint tensors, got {tuple(vision.shape)} and {tuple(imu.shape)}"
        )


class DenseFusion(nn.Module):
    """The learnt fusion layer."""

    def __init__(self, config: FusionConfig):
        super().__init__()
        self.config = config
        n = 3 * config.joints
        self.net = nn.Sequential(nn.Linear(2 * n, config.hidden), nn.ReLU(inplace=True), nn.Linear(config.hidden, n))
        if config.residual and config.mix == "learned":
            self.vision_weight = nn.Parameter(torch.full((config.joints, 3), 0.5))

    def forward(self, vision: torch.Tensor, imu: torch.Tensor) -> torch.Tensor:
        """Fused joints of the two streams.

        Args:
            vision: ``(B, J, 3)`` the vision LSTM's root-relative joints, metres.
            imu: ``(B, J, 3)`` the IMU LSTM's root-relative joints, metres.

        Returns:
            ``(B, J, 3)`` fused root-relative joints, metres.

        Raises:
            InputFormatError: the shapes differ or are not ``(B, J, 3)``.
        """
        _check_pair(vision, imu, self.config.joints)
        b = vision.shape[0]
        out = self.net(torch.cat([vision.reshape(b, -1), imu.reshape(b, -1)], dim=1)).view_as(vision)
        if not self.config.residual:
            return out
        if self.config.mix == "learned":
            return out + imu + self.vision_weight * (vision - imu)
        return out + 0.5 * (vision + imu)


class AveragedFusion(nn.Module):
    """The mean of the two streams' joints (no parameters)."""

    def __init__(self, joints: int = 17):
        super().__init__()
        self.joints = joints

    def forward(self, vision: torch.Tensor, imu: torch.Tensor) -> torch.Tensor:
        """``(B, J, 3)`` mean of the two streams' joints ``vision`` and ``imu`` (each ``(B, J, 3)``
        metres); InputFormatError when the shapes differ or are not ``(B, J, 3)``."""
        _check_pair(vision, imu, self.joints)
        return 0.5 * (vision + imu)


class FusedPoseModel(nn.Module):
    """Fig. 3 end to end: windows of PVH volumes and of IMU features -> current joints."""

    def __init__(self, pvh_net: PVHNet, vision_lstm: JointLSTM, imu_lstm: JointLSTM, fusion: nn.Module):
        super().__init__()
        self.pvh_net, self.vision_lstm, self.imu_lstm, self.fusion = pvh_net, vision_lstm, imu_lstm, fusion

    def forward(self, pvh_window: torch.Tensor, imu_window: torch.Tensor) -> torch.Tensor:
        """Joints of the last frame of two look-back windows.

        Args:
            pvh_window: ``(B, f, C, G, G, G)`` PVH volumes (occupancy in [0, 1]) of the f frames.
            imu_window: ``(B, f, D)`` IMU features of the same frames.

        Returns:
            ``(B, J, 3)`` fused root-relative joints of the last frame, metres.

        Raises:
            InputFormatError: the windows are not of those shapes, or differ in B or f.
        """
        if pvh_window.dim() != 6 or imu_window.dim() != 3 or pvh_window.shape[:2] != imu_window.shape[:2]:
            raise InputFormatError(
                f"FusedPoseModel: expected (B, f, C, G, G, G) and (B, f, D), got {tuple(pvh_window.shape)}, "
                f"{tuple(imu_window.shape)}"
            )
        b, f = pvh_window.shape[:2]
        per_frame = self.pvh_net(pvh_window.flatten(0, 1)).reshape(b, f, -1)
        return self.fusion(self.vision_lstm(per_frame), self.imu_lstm(imu_window))
