"""``synthcap train STAGE.toml``: one training stage (``torchrun ... -m synthcap train`` for DDP).

The parser only: the job is :func:`synthcap.training.cli_train.run_train`, imported when the command runs."""

from __future__ import annotations

import argparse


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
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap train`` with the parsed ``args`` (:func:`synthcap.training.cli_train.run_train`); returns its exit status."""
    from synthcap.training.cli_train import run_train  # deferred: training loads torch

    return run_train(args)
