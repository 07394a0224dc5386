"""``synthcap evaluate``: MPJPE tables, per-frame plots and overlays for a folder of takes
(``--dataset folder``, the default) or for a checkpoint on real TotalCapture with the
paper's protocol (``--dataset totalcapture``, :mod:`synthcap.eval.totalcapture_eval`).

The job (:func:`run_evaluate`); its parser is :mod:`synthcap.cli.evaluate`.
"""

from __future__ import annotations

import argparse

from synthcap.baselines.triangulation import TriangulationConfig
from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.datasets.totalcapture.protocol import Protocol, parse_cameras
from synthcap.errors import ConfigError
from synthcap.eval.evaluate import TRI_CPM, EvalConfig, evaluate_folder
from synthcap.eval.totalcapture_eval import TotalCaptureEvalConfig, evaluate_totalcapture


def _csv(text: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in text.split(",") if v.strip())


def run_totalcapture(args: argparse.Namespace) -> int:
    """``synthcap evaluate --dataset totalcapture`` with the parsed ``args``; returns 0 (ConfigError
    for folder-mode options or a missing ``--root`` / ``--checkpoint``)."""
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
                                    calibration_frames=args.calibration_frames, **_grid_options(args)),
        grid_from_checkpoint=args.pvh_resolution is None and args.pvh_size is None,
        rows=_csv(args.rows), tri_cpm=not args.no_tri_cpm, triangulation=_triangulation(args), device=args.device,
        overlay_frames=args.overlay_frames, overlay_view=args.overlay_view)
    evaluate_totalcapture(config, args.out, log=lambda line: print(line, flush=True))
    print((args.out / "table.md").read_text())
    print(f"wrote {args.out}")
    return 0


def _grid_options(args: argparse.Namespace) -> dict:
    """The PVH grid keys given on the command line (``--pvh-resolution``, ``--pvh-size``)."""
    given = {"pvh_resolution": args.pvh_resolution, "pvh_size": args.pvh_size}
    return {k: v for k, v in given.items() if v is not None}


def _triangulation(args: argparse.Namespace):
    return TriangulationConfig() if args.threshold is None else TriangulationConfig(threshold_fraction=args.threshold)


def run_evaluate(args: argparse.Namespace) -> int:
    """``synthcap evaluate`` with the parsed ``args`` (folder mode, or :func:`run_totalcapture`);
    returns 0 (ConfigError for options of the other mode, duplicate method names or no takes)."""
    if args.dataset == "totalcapture":
        return run_totalcapture(args)
    if args.takes is None:
        raise ConfigError("evaluate: give the folder of take files (TAKES), or --dataset totalcapture --root ...")
    tc_only = [f"--{k.replace('_', '-')}" for k in ("root", "checkpoint", "cache", "pvh_resolution", "pvh_size")
               if getattr(args, k) is not None]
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
