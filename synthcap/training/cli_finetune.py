"""``synthcap finetune CKPT --out DIR (--root TC --cache CACHE | --takes TAKES)``: train a
synthetic-pretrained stage on the TotalCapture train split (:mod:`synthcap.training.finetune`)."""

from __future__ import annotations

import argparse
from pathlib import Path

import torch

from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.datasets.totalcapture.protocol import Protocol, import_split, parse_cameras
from synthcap.errors import ConfigError
from synthcap.training.finetune import FinetuneConfig, run_finetune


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
    p.add_argument("--root", type=Path, default=None, help="TotalCapture dataset folder (imports the train split)")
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
    p.set_defaults(func=run_finetune_command)
    return p


def _csv(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def training_takes(args: argparse.Namespace) -> list[str]:
    """The take files to train on, from the parsed ``args``: ``--takes``, or the train split of
    ``--root`` imported (into ``--cache``, default ``--out``/cache); ConfigError unless exactly one is given."""
    if bool(args.takes) == (args.root is not None):
        raise ConfigError("finetune: give either --root (the TotalCapture dataset) or --takes (imported take files)")
    if args.takes:
        return [str(t) for t in args.takes]
    protocol = Protocol(split="train", subjects=_csv(args.subjects), cameras=parse_cameras(args.cameras),
                        frame_step=args.frame_step)
    options = TotalCaptureOptions(matte=args.matte, detections=args.detections, pvh=not args.no_pvh)
    paths = import_split(args.root, args.cache or args.out / "cache", protocol, options, log=print)
    return [str(p) for p in paths]


def run_finetune_command(args: argparse.Namespace) -> int:
    """``synthcap finetune`` with the parsed ``args``: fine-tune and print the final metrics; returns 0."""
    torch.set_flush_denormal(True)  # as synthcap train: sparse PVH products give subnormals
    config = FinetuneConfig(
        pretrained=str(args.checkpoint), train=tuple(training_takes(args)), out_dir=str(args.out),
        fraction=args.fraction, fraction_seed=args.fraction_seed, from_scratch=args.from_scratch, steps=args.steps,
        lr=args.lr, batch_size=args.batch_size, seed=args.seed, val=args.val, solved_dir=args.solved_dir)
    metrics = run_finetune(config, device=args.device, resume=not args.fresh)
    print(" ".join(f"{k}={v:.4g}" for k, v in sorted(metrics.items())))
    print(f"wrote {args.out}")
    return 0
