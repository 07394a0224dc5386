"""``synthcap train <config.toml>``: run one training stage (:func:`run_train`; its parser
is :mod:`synthcap.cli.train`). Multi-GPU / multi-process:
``torchrun --nproc_per_node N -m synthcap train <config.toml>``."""

from __future__ import annotations

import argparse
import dataclasses

import torch

from synthcap.models.config import load_stage_config
from synthcap.training.provenance import changes_since, stored_config, upstream_digests
from synthcap.training.stages import run_stage, stage_inputs
from synthcap.training.trainer import checkpoint_path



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
