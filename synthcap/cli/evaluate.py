"""``synthcap evaluate``: MPJPE tables, plots and overlays (a folder of takes, or TotalCapture).

The parser only: the job is :func:`synthcap.eval.cli_evaluate.run_evaluate`, imported when the command runs."""

from __future__ import annotations

import argparse
from pathlib import Path


def _prediction_arg(text: str) -> tuple[str, Path]:
    name, sep, path = text.partition("=")
    if not sep or not name or not path:
        raise argparse.ArgumentTypeError(f"expected NAME=PATH.npz, got {text!r}")
    return name, Path(path)


def _int_list(text: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated frame numbers, got {text!r}") from None


def add_evaluate_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``evaluate`` subcommand (sets ``func``) to ``subparsers``; returns its parser."""
    p = subparsers.add_parser(
        "evaluate",
        help="evaluate Tri-CPM and stored predictions on a folder of takes, or a checkpoint on TotalCapture: "
        "MPJPE tables, plots, overlays",
        description="Root-relative MPJPE (mm) per take, joint, motion type and seen/unseen subjects in the "
        "layout of the paper's Tables 5/6 (Markdown and CSV), PA-MPJPE, a per-frame error plot per take "
        "(Fig. 10) and skeleton overlays (Fig. 11). Folder mode: Tri-CPM triangulates 2D detections "
        "re-simulated from the ground truth with the take's detector preset and seed (or --detector / --seed). "
        "--dataset totalcapture: imports the test split (walking2, freestyle3, acting3 of S1-S5; S4-S5 unseen) "
        "found under --root into --cache, predicts it with every row of --checkpoint and evaluates it (sequences "
        "without video, IMU and Vicon only: the IMU rows); "
        "Tri-CPM only when the takes were imported with 2D detections (--detections).",
    )
    p.add_argument("takes", type=Path, nargs="?", default=None, help="folder of take files (*.h5; folder mode)")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--dataset", default="folder", choices=["folder", "totalcapture"],
                   help="folder: the take files of TAKES; totalcapture: the real dataset under --root")
    p.add_argument("--joint-set", default="tc17", choices=["tc17", "tc16"], help="evaluation joints")
    p.add_argument("--predictions", nargs="*", type=_prediction_arg, default=[], metavar="NAME=PATH.npz",
                   help="a method's predictions: one (T, J, 3) array (world m) per take name")
    p.add_argument("--no-tri-cpm", action="store_true", help="do not evaluate the Tri-CPM baseline")
    p.add_argument("--detector", default=None, help="Tri-CPM detector preset (default: each take's own)")
    p.add_argument("--seed", type=int, default=None, help="Tri-CPM detector seed (default: each take's seed)")
    p.add_argument("--threshold", type=float, default=None,
                   help="Tri-CPM inlier re-projection threshold, fraction of the image height (default 0.03)")
    p.add_argument("--unseen-subjects", default="", help="comma-separated subjects forming the unseen split")
    p.add_argument("--overlay-frames", type=_int_list, default=(0,), help="comma-separated frames to overlay")
    p.add_argument("--overlay-view", type=int, default=0, help="camera index of the overlays")
    tc = p.add_argument_group("--dataset totalcapture")
    tc.add_argument("--root", type=Path, default=None, help="TotalCapture dataset folder (either layout)")
    tc.add_argument("--checkpoint", type=Path, default=None, help="a stage checkpoint of the model (e.g. fusion)")
    tc.add_argument("--cache", type=Path, default=None, help="import cache folder (default OUT/cache)")
    tc.add_argument("--cameras", default="all", help="'all', 'odd' (1,3,5,7) or comma-separated camera numbers")
    tc.add_argument("--frame-step", type=int, default=1, help="use every N-th frame")
    tc.add_argument("--subjects", default="", help="comma-separated subjects of the test split (default S1-S5)")
    tc.add_argument("--rows", default="", help="comma-separated pipeline rows to evaluate (default all)")
    tc.add_argument("--matte", default="provided", choices=["provided", "subtract"],
                    help="the dataset's matte videos, or background subtraction of the RGB video")
    tc.add_argument("--detections", default="", help="2D detections per sequence (a folder of OpenPose JSON "
                    "folders per camera, or an .npz; {take}, {subject}, {sequence} name the sequence, e.g. "
                    "'openpose/{take}'): the semantic PVH channels and Tri-CPM")
    tc.add_argument("--no-pvh", action="store_true", help="import without the PVH volumes (enough for IMU-only "
                    "checkpoints; a cached take imported with other options is rewritten)")
    tc.add_argument("--imu-calibration", default="files", choices=["files", "estimate"],
                    help="the dataset's calib_imu files, or estimate one reference rotation for all sensors and an "
                    "offset per sensor from a window of motion (--calibration-start, --calibration-frames)")
    tc.add_argument("--calibration-start", type=int, default=0, help="first frame of the estimate's window")
    tc.add_argument("--calibration-frames", type=int, default=600, help="frames of the estimate's window (600: 10 s)")
    tc.add_argument("--pvh-resolution", type=int, default=None, help="voxels per axis of the imported PVH (default: "
                    "the checkpoint's convnet's training grid; as import-totalcapture --pvh-resolution)")
    tc.add_argument("--pvh-size", type=float, default=None, help="edge of the imported PVH's cube in metres (default: "
                    "the convnet's; as import-totalcapture --pvh-size)")
    tc.add_argument("--device", default="cpu", help="torch device of the model")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap evaluate`` with the parsed ``args`` (:func:`synthcap.eval.cli_evaluate.run_evaluate`); returns its exit status."""
    from synthcap.eval.cli_evaluate import run_evaluate  # deferred: the evaluation loads h5py, cv2, mujoco and torch

    return run_evaluate(args)
