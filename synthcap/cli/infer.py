"""``synthcap infer TAKES --checkpoint CKPT --out PRED.npz``: the pipeline streamed frame by frame.

The parser only: the job is :func:`synthcap.predict.cli_infer.run_infer`, imported when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path

from synthcap.cli.options import SOLVE_METHODS


def add_infer_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``infer`` subcommand (sets ``func``) to ``subparsers``; returns its parser."""
    p = subparsers.add_parser(
        "infer", help="run the fusion pipeline frame by frame over takes and write the estimated joints",
        description="Streams every frame of every take through the pipeline of the checkpoints: the PVH from "
        "the take's mattes and semantic channels (or its stored PVH), the IMU solve, the convnet and the LSTMs "
        "with their look-back, the fusion. Any stage checkpoint works: the upstream checkpoints come from the "
        "[inputs] its config recorded (a fusion or finetune checkpoint gives every row).")
    p.add_argument("takes", type=Path, help="a take file (.h5) or a folder of takes")
    p.add_argument("--checkpoint", type=Path, required=True, help="a stage checkpoint (.pt), e.g. fusion/checkpoints/last.pt")
    p.add_argument("--out", type=Path, required=True, help="predictions .npz (several rows: <stem>_<row>.npz beside it)")
    p.add_argument("--rows", nargs="+", default=None, metavar="ROW",
                   help="rows to write, by name or file slug (PVH, PVH-LSTM, 'Solved IMU', IMU-LSTM, "
                   "'Averaged fusion', 'Dense fusion'); default: every row the checkpoints give")
    p.add_argument("--prior", default=None, help="PCA pose prior .npz for the IMU solve (default: the one the IMU "
                   "LSTM's solved training files were made with, else none)")
    p.add_argument("--solve", default=None, choices=SOLVE_METHODS, help="IMU solve method (default: as trained, else full)")
    p.add_argument("--device", default="cpu", help="torch device for the networks (cpu, cuda, cuda:1)")
    p.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0: torch's default; on a "
                   "loaded CPU 1 is often fastest, see scripts/bench_infer.py)")
    p.add_argument("--speed", nargs="*", default=[], metavar="OPTION",
                   help="CPU speed options for the networks (synthcap.predict.speed): channels_last_3d, mkldnn, "
                   "jit_freeze, optimize_for_inference keep the outputs; lstm_int8 (int8 LSTM cells) and "
                   "convnet_bf16 (bfloat16 convnet) change them slightly")
    branch = p.add_mutually_exclusive_group()
    branch.add_argument("--parallel", action="store_true", help="run the IMU branch (solve + IMU LSTM) and the vision "
                        "LSTM's hidden-state terms in a worker thread beside the PVH and the convnet (same numbers)")
    branch.add_argument("--vision-process", action="store_true", help="run the convnet and the vision LSTM in a second "
                        "process, a frame behind the PVH, beside the IMU branch (same numbers; CPU; the fastest on 2+ "
                        "cores, with --threads 1 in each process by default)")
    p.add_argument("--imu-in-worker", action="store_true", help="with --vision-process: the IMU solve and the IMU "
                   "LSTM run in the second process too (the faster split with the lossy --speed options, which make "
                   "the networks cheap)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap infer`` with the parsed ``args`` (:func:`synthcap.predict.cli_infer.run_infer`); returns its exit status."""
    from synthcap.predict.cli_infer import run_infer  # deferred: the pipeline loads torch, h5py and cv2

    return run_infer(args)
