"""``synthcap predict-rows TAKES --checkpoint CKPT --out PRED.npz``: a checkpoint's rows, take by take.

The parser only: the job is :func:`synthcap.eval.predict_rows.run_predict_rows`, imported when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_predict_rows_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``predict-rows`` subcommand (sets ``func``) to ``subparsers``; returns its parser."""
    p = subparsers.add_parser(
        "predict-rows", help="predict a checkpoint's evaluation rows over a folder of takes, a take at a time",
        description="The rows a stage checkpoint gives (PVH, PVH-LSTM, Solved IMU, IMU-LSTM, Averaged fusion, "
        "Dense fusion through its recorded [inputs]; Tri-CPM-LSTM for a Tri-CPM LSTM), each take predicted "
        "whole (the numbers of synthcap infer's streaming), written as synthcap evaluate --predictions files "
        "with each take's trust ('<take>/valid', '<take>/confidence': where a sensor or view was out).")
    p.add_argument("takes", type=Path, help="folder of take files (*.h5) or one take")
    p.add_argument("--checkpoint", type=Path, required=True, help="a stage checkpoint (.pt)")
    p.add_argument("--out", type=Path, required=True, help="predictions .npz (several rows: <stem>_<row>.npz beside it)")
    p.add_argument("--rows", nargs="+", default=None, metavar="ROW", help="rows to write (default: all it gives)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap predict-rows`` with the parsed ``args`` (:func:`synthcap.eval.predict_rows.run_predict_rows`); returns its exit status."""
    from synthcap.eval.predict_rows import run_predict_rows  # deferred: the pipeline loads torch and h5py

    return run_predict_rows(args)
