"""``synthcap finetune CKPT --out DIR (--root TC --cache CACHE | --takes TAKES)``: train a
synthetic-pretrained stage on the TotalCapture train split (:mod:`synthcap.training.finetune`).

The job (:func:`run_finetune_command`); its parser is :mod:`synthcap.cli.finetune`.
"""

from __future__ import annotations

import argparse

import torch

from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.datasets.totalcapture.protocol import Protocol, import_split, parse_cameras
from synthcap.errors import ConfigError
from synthcap.models.pvh_net import GRID_KINDS, trained_grid
from synthcap.training.finetune import FinetuneConfig, load_checkpoint, run_finetune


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
    meta = load_checkpoint(args.checkpoint)["model_meta"]
    if meta.get("kind") in GRID_KINDS:  # the PVH on the grid the pretrained convnet was trained on
        options = options.on_grid(trained_grid(meta))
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
