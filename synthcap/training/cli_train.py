"""``synthcap train <config.toml>``: run one training stage (:func:`add_train_parser` is wired
into :mod:`synthcap.cli`). Multi-GPU / multi-process:
``torchrun --nproc_per_node N -m synthcap train <config.toml>``."""

from __future__ import annotations

import argparse
import dataclasses

import torch

from synthcap.models.config import load_stage_config
from synthcap.training.provenance import changes_since, stored_config, upstream_digests
from synthcap.training.stages import run_stage, stage_inputs
from synthcap.training.trainer import checkpoint_path



def add_train_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``train`` subcommand (sets ``func``) to ``subparsers``; returns its parser."""
    p = subparsers.add_parser(
        "train",
        help="train one stage of the fusion model from a stage config (TOML)",
        description="Train one stage (pvh_net, lstm_vision, lstm_imu, fusion, finetune) as its TOML config "
        "says (see training/small and training/paper). Resumes from <out_dir>/checkpoints/last.pt unless "
        "--fresh; logs to <out_dir>/tb (TensorBoard); CUDA when present; DDP under torchrun.",
    )
    p.add_argument("config", help="stage config, TOML or YAML (relative paths inside are relative to the working directory, "
                   "or to --root)")
    p.add_argument("--root", default=None, help="folder the config's relative paths (data, out_dir, inputs) start from "
                   "(default: the working directory)")
    p.add_argument("--steps", type=int, default=None, help="override optim.steps (total optimiser steps)")
    p.add_argument("--fresh", action="store_true", help="ignore an existing checkpoint and start over")
    p.add_argument("--skip-done", action="store_true",
                   help="do nothing when <out_dir>/checkpoints/last.pt already has this config, was trained on the "
                   "same upstream checkpoints and is at its final step")
    p.add_argument("--fresh-if-changed", action="store_true",
                   help="start over when the checkpoint was trained with another config or on other upstream "
                   "checkpoints (default: refuse to resume it)")
    p.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"], help="auto: CUDA when present")
    p.set_defaults(func=run_train)
    return p


def run_train(args: argparse.Namespace) -> int:
    """``synthcap train`` with the parsed ``args``: train one stage (or skip it, ``--skip-done``)
    and print its metrics; returns 0."""
    # Sparse PVH products give subnormal activations, which slow CPU kernels (~15 % here).
    torch.set_flush_denormal(True)
    config = load_stage_config(args.config, args.root)
    if args.steps is not None:  # the schedule (optim.decay_from) and the recorded config follow the override
        config = dataclasses.replace(config, optim=dataclasses.replace(config.optim, steps=args.steps))
    if args.skip_done and not args.fresh and stage_done(config):
        print(f"{config.stage}: {config.out_dir} is already trained to its final step (--skip-done)")
        return 0
    metrics = run_stage(config, resume=not args.fresh, device=args.device, restart_stale=args.fresh_if_changed)
    print(" ".join(f"{k}={v:.4g}" for k, v in sorted(metrics.items())))
    return 0


def stage_done(config) -> bool:
    """True when the ``last.pt`` of the stage ``config`` (a :class:`~synthcap.models.config.StageConfig`)
    is of the same config (``optim.steps`` included), was trained on the upstream checkpoints
    ``[inputs]`` holds now, and is at its final step (:func:`synthcap.training.provenance.changes_since`)."""
    path = checkpoint_path(config.out_dir)
    if not path.is_file():
        return False
    state = torch.load(path, map_location="cpu", weights_only=False)
    if changes_since(state, config, upstream_digests(stage_inputs(config))):
        return False
    return stored_config(state).optim.steps == config.optim.steps and state.get("step", 0) >= config.optim.steps
