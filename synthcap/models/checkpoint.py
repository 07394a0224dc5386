"""Checkpoints -> networks: every stage's network rebuilt from the metadata its checkpoint
stores (``model_meta``: kind and resolved config), with its trained weights.

A checkpoint is the ``torch.save`` dict the trainer writes (:mod:`synthcap.training.trainer`):
``stage``, ``config``, ``model_meta``, ``model`` (state dict), ``metrics``, ``code_version``.
Inference (:mod:`synthcap.predict`) and evaluation load networks here, not through training.
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import nn

from synthcap.errors import ConfigError, InputFormatError
from synthcap.models.config import FusionConfig, PVHNetConfig, TemporalConfig
from synthcap.models.fusion import DenseFusion, FusedPoseModel
from synthcap.models.pvh_net import PVHNet
from synthcap.models.temporal import JointLSTM


def build_model(meta: dict) -> nn.Module:
    """The untrained network a checkpoint's ``model_meta`` describes.

    Args:
        meta: ``{"kind": "pvh_net" | "lstm" | "fusion" | "fused", <kind's config table>}``.

    Raises:
        ConfigError: an unknown kind.
    """
    kind = meta["kind"]
    if kind == "pvh_net":
        return PVHNet(_config(PVHNetConfig, meta["pvh_net"]))
    if kind == "lstm":
        return JointLSTM(_config(TemporalConfig, meta["temporal"]))
    if kind == "fusion":
        return DenseFusion(FusionConfig(**meta["fusion"]))
    if kind == "fused":
        return FusedPoseModel(*(build_model(meta[k]) for k in ("pvh_net_meta", "vision_meta", "imu_meta", "fusion_meta")))
    raise ConfigError(f"unknown model kind {kind!r} in a checkpoint")


def _config(cls, table: dict):
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in table.items()})


def stage_checkpoint(path: str, expected: str) -> dict:
    """The checkpoint dict at ``path``, which must be of stage ``expected`` (or ``"finetune"``,
    which holds every stage).

    Raises:
        ConfigError: ``path`` is empty (the ``[inputs]`` entry was not given).
        InputFormatError: no file there, or a checkpoint of another stage.
    """
    if not path:
        raise ConfigError(f"[inputs] {expected}: the checkpoint of the {expected!r} stage is required")
    if not Path(path).is_file():
        raise InputFormatError(f"no checkpoint here (train the {expected!r} stage first)", path)
    state = torch.load(path, map_location="cpu", weights_only=False)
    if state.get("stage") not in (expected, "finetune") or "model_meta" not in state:
        raise InputFormatError(f"not a checkpoint of stage {expected!r} (got {state.get('stage')!r})", path)
    return state


def load_model(path: str | Path, device: str | torch.device = "cpu") -> nn.Module:
    """The network of checkpoint ``path`` (any stage) with its trained weights, in eval mode;
    its ``checkpoint`` attribute holds the stage config, metrics and model metadata.

    Args:
        path: a stage checkpoint (``.pt``) written by :class:`~synthcap.training.trainer.Trainer`.
        device: where the returned module lives.

    Returns:
        The built :class:`torch.nn.Module` (PVHNet, JointLSTM, a fusion or FusedPoseModel).
    """
    state = torch.load(path, map_location="cpu", weights_only=False)
    model = build_model(state["model_meta"])
    model.load_state_dict(state["model"])
    model.checkpoint = {k: state[k] for k in ("stage", "config", "model_meta", "metrics", "code_version")}
    return model.to(device).eval()


def frozen_model(path: str, stage: str, device: torch.device) -> tuple[nn.Module, dict]:
    """The trained network of stage ``stage`` at ``path`` on ``device``, eval mode, no gradients
    (an upstream stage a later stage trains on), and its checkpoint dict."""
    state = stage_checkpoint(path, stage)
    model = build_model(state["model_meta"])
    model.load_state_dict(state["model"])
    for p in model.parameters():
        p.requires_grad_(False)
    return model.to(device).eval(), state
