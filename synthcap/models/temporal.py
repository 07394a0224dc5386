"""Per-stream temporal model (Sec. 3.5, Eq. 12-15): two LSTM layers over the look-back.

The input is a window of ``f`` per-frame feature vectors ``J_i(t-f+1..t)`` (a stream's
joint estimates, 3 * 17 values in metres, or raw IMU quaternions); the last step's hidden
state of the top layer goes through a linear read-out to the current frame's joints
``(B, J, 3)`` (the paper's LSTM emits the joint vector directly; with 1024 cells a linear
read-out is needed to get 3J values); with ``residual`` the read-out is added to the
window's last frame (a correction of the stream's current joints). :meth:`JointLSTM.step` runs the same cells one frame
at a time with carried state, for streaming inference.
"""

from __future__ import annotations

import torch
from torch import nn

from synthcap.errors import ConfigError, InputFormatError
from synthcap.models.config import TemporalConfig
from synthcap.motion.joint_sets import JOINT_SETS

State = tuple[torch.Tensor, torch.Tensor]


def residual_index(input_dim: int, joints: int) -> list[int]:
    """Positions of the output joints in a joint-vector input (joint sets told apart by their
    sizes: 21, 17, 16).

    Args:
        input_dim: the LSTM's input size D (3 x the input joints for a joint vector).
        joints: the number of output joints J.

    Returns:
        J indices into the ``D // 3`` input joints, in the output joint order.

    Raises:
        ConfigError: the input is not a joint vector holding the output joints.
    """
    by_size = {len(names): names for names in JOINT_SETS.values()}
    inp, out = by_size.get(input_dim // 3) if input_dim % 3 == 0 else None, by_size.get(joints)
    if inp is None or out is None or not set(out) <= set(inp):
        raise ConfigError(f"TemporalConfig.residual needs a joint-vector input holding the {joints} output joints "
                          f"(3 x 21, 17 or 16 values), got input_dim {input_dim} (raw IMU features have no joints)")
    return [inp.index(name) for name in out]


class JointLSTM(nn.Module):
    """``layers`` stacked LSTMs of ``hidden`` cells and a linear read-out to 3J."""

    def __init__(self, config: TemporalConfig):
        super().__init__()
        if config.input_dim < 1:
            raise ConfigError("JointLSTM: input_dim must be resolved from the data (> 0) before building")
        self.config = config
        self.lstm = nn.LSTM(config.input_dim, config.hidden, num_layers=config.layers, batch_first=True)
        self.readout = nn.Linear(config.hidden, 3 * config.joints)
        if config.residual:
            index = torch.tensor(residual_index(config.input_dim, config.joints))
            self.register_buffer("residual_at", (3 * index[:, None] + torch.arange(3)).flatten(), persistent=False)

    def _check(self, x: torch.Tensor) -> None:
        if x.dim() != 3 or x.shape[-1] != self.config.input_dim:
            raise InputFormatError(f"JointLSTM: expected (B, f, {self.config.input_dim}), got {tuple(x.shape)}")

    def forward(self, window: torch.Tensor) -> torch.Tensor:
        """Joints of the last frame of a look-back window.

        Args:
            window: ``(B, f, D)`` the f input frames ending at frame t (D: ``config.input_dim``).

        Returns:
            ``(B, J, 3)`` joints of frame t (root-relative metres, as the training targets).

        Raises:
            InputFormatError: ``window`` is not ``(B, f, D)``.
        """
        self._check(window)
        out, _ = self.lstm(window)
        return self.output(out[:, -1], window[:, -1])

    def output(self, top: torch.Tensor, last: torch.Tensor) -> torch.Tensor:
        """The read-out (plus the residual input joints when ``config.residual``).

        Args:
            top: ``(B, hidden)`` the top layer's last hidden state.
            last: ``(B, D)`` the window's last input frame.

        Returns:
            ``(B, J, 3)`` joints, root-relative metres.
        """
        joints = self.readout(top)
        if self.config.residual:
            joints = joints + last[:, self.residual_at]
        return joints.view(top.shape[0], self.config.joints, 3)

    def step(self, frame: torch.Tensor, state: State | None = None) -> tuple[torch.Tensor, State]:
        """One streamed frame through the LSTM with its carried state.

        Args:
            frame: ``(B, D)`` the current input frame.
            state: ``(h, c)``, each ``(layers, B, hidden)``, from the previous step (None: zeros).

        Returns:
            ``(joints, state)``: ``(B, J, 3)`` root-relative metres and the new ``(h, c)``.

        Raises:
            InputFormatError: ``frame`` is not ``(B, D)``.
        """
        self._check(frame[:, None])
        out, state = self.lstm(frame[:, None], state)
        return self.output(out[:, -1], frame), state
