"""The PVH 3D convnet of Table 1: multi-channel PVH volume -> root-relative joints.

Conv1 5^3 x c1 stride 2, Conv2 3^3 x c2, Conv3 3^3 x c3, MP1 2, Conv4 3^3 x c4, MP2 2,
FC1, FC2 (ReLU after every conv and FC but the last), FC3 = 3J; optionally a BatchNorm3d
after every conv (``batch_norm``, not in Table 1). Input ``(B, C, X, Y, Z)``
(world x, y, z axes, :mod:`synthcap.vision.pvh`), output ``(B, J, 3)`` metres relative to
the Hips (Eq. 1 is the L2 loss on it, :func:`synthcap.training.objectives.joint_l2`).
"""

from __future__ import annotations

import torch
from torch import nn

from synthcap.errors import ConfigError, InputFormatError
from synthcap.models.config import PVHNetConfig
from synthcap.vision.voxel_grid import DEFAULT_SIZE, describe_grid, same_grid


def _conv_out(size: int, kernel: int, stride: int, padding: int) -> int:
    return (size + 2 * padding - kernel) // stride + 1


def _conv_block(c_in: int, c_out: int, kernel: int, stride: int, padding: int, batch_norm: bool) -> list[nn.Module]:
    """Conv3d (+ BatchNorm3d, whose shift replaces the conv's bias) + ReLU."""
    conv = nn.Conv3d(c_in, c_out, kernel, stride=stride, padding=padding, bias=not batch_norm)
    return [conv, nn.BatchNorm3d(c_out), nn.ReLU(inplace=True)] if batch_norm else [conv, nn.ReLU(inplace=True)]


class PVHNet(nn.Module):
    """Table 1 network for a config with ``in_channels`` resolved (> 0)."""

    def __init__(self, config: PVHNetConfig):
        super().__init__()
        if config.in_channels < 1:
            raise ConfigError("PVHNet: in_channels must be resolved from the data (> 0) before building")
        self.config = config
        c1, c2, c3, c4 = config.conv
        same = config.padding == "same"
        pad = (lambda k: k // 2) if same else (lambda k: 0)  # noqa: E731
        size = config.grid
        layers: list[nn.Module] = []
        for c_in, c_out, k, s in ((config.in_channels, c1, 5, 2), (c1, c2, 3, 1), (c2, c3, 3, 1)):
            layers += _conv_block(c_in, c_out, k, s, pad(k), config.batch_norm)
            size = _conv_out(size, k, s, pad(k))
        layers.append(nn.MaxPool3d(2))
        size //= 2
        layers += [*_conv_block(c3, c4, 3, 1, pad(3), config.batch_norm), nn.MaxPool3d(2)]
        size = _conv_out(size, 3, 1, pad(3)) // 2
        if size < 1:
            raise ConfigError(f"PVHNet: a {config.grid}^3 grid is too small for padding {config.padding!r}")
        self.features = nn.Sequential(*layers)
        f1, f2 = config.fc
        self.head = nn.Sequential(
            nn.Flatten(), nn.Linear(c4 * size**3, f1), nn.ReLU(inplace=True),
            nn.Linear(f1, f2), nn.ReLU(inplace=True), nn.Linear(f2, 3 * config.joints),
        )

    def forward(self, volume: torch.Tensor) -> torch.Tensor:
        """Joints of one frame from its PVH volume.

        Args:
            volume: ``(B, C, G, G, G)`` occupancy in [0, 1] along world x, y, z
                (C: ``config.in_channels``, G: ``config.grid``).

        Returns:
            ``(B, J, 3)`` root-relative joints, metres, world axes.

        Raises:
            InputFormatError: ``volume`` is not ``(B, C, G, G, G)``.
        """
        c, g = self.config.in_channels, self.config.grid
        if volume.dim() != 5 or volume.shape[1:] != (c, g, g, g):
            raise InputFormatError(f"PVHNet: expected a (B, {c}, {g}, {g}, {g}) volume, got {tuple(volume.shape)}")
        return self.head(self.features(volume)).view(volume.shape[0], self.config.joints, 3)


GRID_KINDS = frozenset({"pvh_net", "fused"})  # the checkpoint kinds whose model_meta records a PVH grid


def trained_grid(model_meta: dict) -> dict[str, list]:
    """The PVH grid record (:func:`~synthcap.vision.voxel_grid.grid_record`) a convnet checkpoint's
    ``model_meta`` (kind ``pvh_net`` or ``fused``) says it was trained on (``"grid"``; checkpoints
    from before it was recorded: the net's ``grid`` voxels over the 2 m cube, the only volume then)."""
    if model_meta.get("kind") == "fused":
        model_meta = model_meta["pvh_net_meta"]
    if "grid" in model_meta:
        return model_meta["grid"]
    g = int(model_meta["pvh_net"]["grid"])
    return {"resolution": [g] * 3, "size": [DEFAULT_SIZE] * 3}


def check_grid(trained: dict[str, list], data: dict[str, list] | None, path, what: str = "the data") -> None:
    """Refuse volumes of another grid than the convnet's: its weights are of that voxel size.

    Args:
        trained: the grid record the convnet was trained on (:func:`trained_grid`).
        data: the grid record of ``what`` (a take's stored PVH, a config's grid; None: no PVH, nothing to check).
        path: the file named in the error. what: the data's name in the error.

    Raises:
        InputFormatError: one line, ``trained on X, <what> has Y``.
    """
    if data is not None and not same_grid(trained, data):
        raise InputFormatError(f"the convnet was trained on PVH volumes of {describe_grid(trained)}, {what} has "
                               f"{describe_grid(data)}: train one on this grid, or make the data on the convnet's ([output] "
                               "pvh_resolution / pvh_size of generate, --pvh-resolution / --pvh-size of "
                               "import-totalcapture)", path)
