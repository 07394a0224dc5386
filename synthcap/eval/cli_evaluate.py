"""``synthcap evaluate``: MPJPE tables, per-frame plots and overlays for a folder of takes
(``--dataset folder``, the default) or for a checkpoint on real TotalCapture with the
paper's protocol (``--dataset totalcapture``, :mod:`synthcap.eval.totalcapture_eval`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.datasets.totalcapture.protocol import Protocol, parse_cameras
from synthcap.errors import ConfigError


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
    tc.add_argument("--device", default="cpu", help="torch device of the model")
    p.set_defaults(func=run_evaluate)
    return p


def _csv(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def run_totalcapture(args: argparse.Namespace) -> int:
    """``synthcap evaluate --dataset totalcapture`` with the parsed ``args``; returns 0 (ConfigError
    for folder-mode options or a missing ``--root`` / ``--checkpoint``)."""
    # deferred: h5py, cv2 and mujoco are heavy (keeps the CLI parser light)
    from synthcap.eval.totalcapture_eval import TotalCaptureEvalConfig, evaluate_totalcapture

    if args.takes is not None or args.predictions or args.unseen_subjects:
        raise ConfigError("evaluate --dataset totalcapture: TAKES, --predictions and --unseen-subjects belong to "
                          "folder mode (the protocol fixes the takes and the unseen subjects S4, S5)")
    if args.root is None or args.checkpoint is None:
        raise ConfigError("evaluate --dataset totalcapture: --root and --checkpoint are required")
    protocol = Protocol(split="test", subjects=_csv(args.subjects), joint_set=args.joint_set,
                        cameras=parse_cameras(args.cameras), frame_step=args.frame_step)
    config = TotalCaptureEvalConfig(
        root=str(args.root), checkpoint=str(args.checkpoint), cache=str(args.cache or ""), protocol=protocol,
        options=TotalCaptureOptions(matte=args.matte, detections=args.detections, pvh=not args.no_pvh,
                                    imu_calibration=args.imu_calibration, calibration_start=args.calibration_start,
                                    calibration_frames=args.calibration_frames),
        rows=_csv(args.rows), tri_cpm=not args.no_tri_cpm, triangulation=_triangulation(args), device=args.device,
        overlay_frames=args.overlay_frames, overlay_view=args.overlay_view)
    evaluate_totalcapture(config, args.out, log=lambda line: print(line, flush=True))
    print((args.out / "table.md").read_text())
    print(f"wrote {args.out}")
    return 0


def _triangulation(args: argparse.Namespace):
    from synthcap.baselines.triangulation import TriangulationConfig  # deferred: cv2, mujoco are heavy

    return TriangulationConfig() if args.threshold is None else TriangulationConfig(threshold_fraction=args.threshold)


def run_evaluate(args: argparse.Namespace) -> int:
    """``synthcap evaluate`` with the parsed ``args`` (folder mode, or :func:`run_totalcapture`);
    returns 0 (ConfigError for options of the other mode, duplicate method names or no takes)."""
    from synthcap.eval.evaluate import TRI_CPM, EvalConfig, evaluate_folder  # deferred: h5py, cv2, mujoco are heavy

    if args.dataset == "totalcapture":
        return run_totalcapture(args)
    if args.takes is None:
        raise ConfigError("evaluate: give the folder of take files (TAKES), or --dataset totalcapture --root ...")
    tc_only = [f"--{k.replace('_', '-')}" for k in ("root", "checkpoint", "cache") if getattr(args, k) is not None]
    if tc_only:
        raise ConfigError(f"evaluate: {', '.join(tc_only)} need --dataset totalcapture")
    names = [n for n, _ in args.predictions]
    if len(set(names)) != len(names) or (not args.no_tri_cpm and TRI_CPM in names):
        raise ConfigError(f"evaluate: method names must be unique (and not {TRI_CPM!r} unless --no-tri-cpm): {names}")
    tri = _triangulation(args)
    config = EvalConfig(
        joint_set=args.joint_set, tri_cpm=not args.no_tri_cpm, detector=args.detector, seed=args.seed, triangulation=tri,
        unseen_subjects=_csv(args.unseen_subjects),
        overlay_frames=args.overlay_frames, overlay_view=args.overlay_view, predictions=dict(args.predictions),
    )
    evaluate_folder(args.takes, args.out, config, progress=lambda name: print(f"evaluating {name}", flush=True))
    print((args.out / "table.md").read_text())
    print(f"wrote {args.out}")
    return 0
