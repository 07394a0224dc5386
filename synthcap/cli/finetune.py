"""``synthcap finetune CKPT --out DIR``: a synthetic-pretrained stage trained on TotalCapture.

The parser only: the job is :func:`synthcap.training.cli_finetune.run_finetune_command`, imported when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_finetune_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``finetune`` subcommand (sets ``func``) to ``subparsers``; returns its parser."""
    p = subparsers.add_parser(
        "finetune",
        help="fine-tune a synthetic-pretrained stage on the TotalCapture train split (or train it from scratch)",
        description="Train the stage of CKPT (a `synthcap train` checkpoint) again with its stored config on "
        "real TotalCapture takes: the train split (S1-S3: rom1-3, walking1,3, freestyle1,2, acting1,2) found "
        "under --root, imported into --cache, or take files already imported (--takes). Starts from CKPT's "
        "weights, or from fresh ones (--from-scratch) for comparison; --fraction trains on a deterministic "
        "random share of the training frames (Table 8). Resumes OUT/checkpoints/last.pt unless --fresh.",
    )
    p.add_argument("checkpoint", type=Path, help="pretrained stage checkpoint (.../checkpoints/last.pt)")
    p.add_argument("--out", type=Path, required=True, help="output folder (checkpoints, tb, finetune.json)")
    p.add_argument("--root", type=Path, default=None, help="TotalCapture dataset folder (imports the train split; a convnet's PVH on the grid it was trained on)")
    p.add_argument("--cache", type=Path, default=None, help="import cache folder (default OUT/cache)")
    p.add_argument("--takes", type=Path, nargs="*", default=[], help="already imported take files or folders")
    p.add_argument("--subjects", default="", help="comma-separated subjects of the train split (default S1-S3)")
    p.add_argument("--cameras", default="all", help="'all', 'odd' (1,3,5,7) or comma-separated camera numbers")
    p.add_argument("--frame-step", type=int, default=1, help="import every N-th frame")
    p.add_argument("--matte", default="provided", choices=["provided", "subtract"], help="matte source of the import")
    p.add_argument("--detections", default="", help="2D detections per sequence for the semantic channels ('openpose/{take}'; see evaluate)")
    p.add_argument("--no-pvh", action="store_true", help="import without the PVH volumes (enough for IMU-only "
                   "stages; a cached take imported with other options is rewritten)")
    p.add_argument("--fraction", type=float, default=1.0, help="share of the training frames used (0 < F <= 1)")
    p.add_argument("--fraction-seed", type=int, default=0, help="seed of the --fraction selection")
    p.add_argument("--from-scratch", action="store_true", help="re-initialise the stage instead of loading CKPT")
    p.add_argument("--steps", type=int, default=None, help="optimiser steps (default: CKPT's optim.steps)")
    p.add_argument("--lr", type=float, default=None, help="learning rate (default: CKPT's)")
    p.add_argument("--batch-size", type=int, default=None, help="batch size (default: CKPT's)")
    p.add_argument("--seed", type=int, default=None, help="training seed (default: CKPT's)")
    p.add_argument("--val", default="", help="validation take files or folder (default: none)")
    p.add_argument("--solved-dir", default="", help="IMU solves of the takes, for stages with imu_input = solved "
                   "(default: solved now into OUT/solved)")
    p.add_argument("--fresh", action="store_true", help="ignore an existing OUT checkpoint and start over")
    p.add_argument("--device", default="auto", choices=["auto", "cpu", "cuda"], help="auto: CUDA when present")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap finetune`` with the parsed ``args`` (:func:`synthcap.training.cli_finetune.run_finetune_command`); returns its exit status."""
    from synthcap.training.cli_finetune import run_finetune_command  # deferred: training loads torch

    return run_finetune_command(args)
