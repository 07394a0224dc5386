"""``synthcap demo``: a few seconds of procedural walking rendered through the 8-camera rig."""

from __future__ import annotations

import argparse
from pathlib import Path

from synthcap.cli.options import check_options


def add_demo_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``demo`` to the ``synthcap`` subcommands ``sub`` (``func``: :func:`run`); returns its parser."""
    p = sub.add_parser(
        "demo",
        help="render a few seconds of procedural walking through the 8-camera rig: mattes, labels, RGB, contact sheet",
    )
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.add_argument("--seconds", type=float, default=3.0, help="seconds of motion")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap demo`` with the parsed ``args``: render and list the files written; returns 0.

    Raises:
        ConfigError: ``--seconds`` or ``--seed`` out of range (checked before anything is imported).
    """
    check_options(args, "seconds", "seed")
    from synthcap.render.demo import render_demo  # deferred: mujoco, dm_control and cv2 are heavy

    written = render_demo(args.out, seconds=args.seconds, seed=args.seed)
    for path in written:
        print(f"wrote {path}")
    return 0
