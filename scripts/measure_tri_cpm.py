"""Tri-CPM figures: MPJPE (mm, tc17) of the triangulation baseline per detector preset,
beside plain confidence-weighted DLT (no rejection) and the triangulation speed of both,
measured in the same run; with the published accuracy of real multi-view detectors.

    MUJOCO_GL=egl .venv/bin/python scripts/measure_tri_cpm.py [TAKES] [--presets realistic openpose_like ...]

TAKES: a folder of generated takes with stored part labels (e.g. the benchmark's test set,
``synthcap generate training/benchmark/dataset_test.toml``): the detections of every take are
re-simulated with each preset (:mod:`synthcap.baselines.tri_cpm`, the take's detector track
and props for presets with persistent errors). Without TAKES: a procedural walk through the
TotalCapture rig at 480x270 (``--seconds``). Per preset it prints the root-relative MPJPE
(absent joints filled as the OpenPose import does, and left out), the coverage, the mean
absolute joint-centre error of hips, knees and ankles (Needham et al. 2021: systematic
30-50 mm at hip and knee, 1-15 mm at the ankle) and the distribution of per-joint mean
absolute errors (Nakano et al. 2020: 47 % < 20 mm, 80 % < 30 mm, 10 % > 40 mm).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from synthcap.baselines.tri_cpm import TriCpmConfig, take_detections, tri_cpm_predictions
from synthcap.baselines.triangulation import PLAIN_DLT, TriangulationConfig, Triangulator, strongest_peaks
from synthcap.data.sample import joint_indices
from synthcap.eval.metrics import joint_errors
from synthcap.host import describe, load_line
from synthcap.motion.joint_sets import TC17

PRESETS = ("perfect", "openpose_like", "noisy", "realistic")
LEGS = {"hip": ("RightUpLeg", "LeftUpLeg"), "knee": ("RightLeg", "LeftLeg"), "ankle": ("RightFoot", "LeftFoot")}


def _takes(folder: Path | None, seconds: float, tmp: Path) -> list[Path]:
    from synthcap.data.hdf5_take import take_paths, write_take
    from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer

    if folder is not None:
        return list(take_paths(folder))
    path = tmp / "walk.h5"
    if not path.exists():
        spec = TakeSpec("walk", f"procedural:walk?seconds={seconds}&seed=1", seed=3, rig="totalcapture", width=480,
                        height_px=270, occlusion="labels", store_labels=True, detector="realistic", occluders=1)
        with TakeSynthesizer(spec) as synth:
            write_take(path, synth)
    return [path]


def _preset_row(paths: list[Path], preset: str) -> dict[str, object]:
    """Tri-CPM of ``preset`` on every take: errors pooled over takes."""
    from synthcap.data.hdf5_take import open_take

    rel, rel_held, absolute, gt_all, pred_all, timing = [], [], [], [], [], [0.0, 0.0, 0]
    plain = []
    for path in paths:
        with open_take(path) as take:
            gt = np.asarray(take.joints)[:, joint_indices("tc17")]
            config = TriCpmConfig(detector=preset)
            pred = tri_cpm_predictions(take, config)
            held = tri_cpm_predictions(take, TriCpmConfig(detector=preset, fill_absent=False))
            peaks = [strongest_peaks(d) for d in take_detections(take, config)]
            px, cf = np.stack([p for p, _ in peaks], 1), np.stack([c for _, c in peaks], 1)
            for k, tri in enumerate((TriangulationConfig(), PLAIN_DLT)):
                start = time.perf_counter()
                points = Triangulator(take.info.cameras, tri)(px, cf).points
                timing[k] += time.perf_counter() - start
                if k == 1:
                    plain.append(joint_errors(_full(points, pred, config, take), gt).errors)
            timing[2] += px.shape[1] * px.shape[2]
        rel.append(joint_errors(pred, gt).errors)
        rel_held.append(joint_errors(held, gt))
        absolute.append(joint_errors(pred, gt, False).errors)
        gt_all.append(gt)
        pred_all.append(pred)
    absolute_all = np.concatenate(absolute)
    per_joint_mae = np.array([np.nanmean(a, axis=0) for a in absolute]).ravel()  # per take and joint, mm
    per_joint_mae = per_joint_mae[np.isfinite(per_joint_mae)]
    coverage = np.mean([h.coverage for h in rel_held])
    return {
        "preset": preset, "mpjpe": np.nanmean(np.concatenate(rel)), "held": np.nanmean(np.concatenate([h.errors for h in rel_held])),
        "coverage": coverage, "plain": np.nanmean(np.concatenate(plain)),
        **{leg: np.nanmean(absolute_all[:, [TC17.index(n) for n in names]]) for leg, names in LEGS.items()},
        "lt20": np.mean(per_joint_mae < 20), "lt30": np.mean(per_joint_mae < 30), "gt40": np.mean(per_joint_mae > 40),
        "rate": timing[2] / max(timing[0], 1e-9), "rate_plain": timing[2] / max(timing[1], 1e-9),
    }


def _full(points: np.ndarray, pred: np.ndarray, config: TriCpmConfig, take) -> np.ndarray:
    """Plain-DLT points of the detector's joints put into the joint set (the rest as Tri-CPM's)."""
    from synthcap.vision.detector2d import detector_joints, detector_preset

    kept = [TC17.index(n) for n in detector_joints(detector_preset(config.detector), TC17)]
    out = pred.copy()
    out[:, kept] = points
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("takes", nargs="?", type=Path, help="folder of takes with stored labels (default: a procedural walk)")
    ap.add_argument("--presets", nargs="+", default=list(PRESETS))
    ap.add_argument("--seconds", type=float, default=4.0, help="length of the procedural walk without TAKES")
    ap.add_argument("--tmp", type=Path, default=Path("out/measure_tri_cpm"), help="where the procedural walk take is kept")
    args = ap.parse_args()
    args.tmp.mkdir(parents=True, exist_ok=True)
    paths = _takes(args.takes, args.seconds, args.tmp)
    frames = 0
    from synthcap.data.hdf5_take import open_take

    for p in paths:
        with open_take(p) as take:
            frames += take.num_frames
    print(describe())
    print(f"{len(paths)} takes, {frames} frames ({args.takes or 'procedural walk'})")
    print(f"{'detector':14s} {'MPJPE':>6s} {'held':>6s} {'cover':>6s} {'plain':>6s} | {'hip':>5s} {'knee':>5s} {'ankle':>5s} | "
          f"{'<20':>4s} {'<30':>4s} {'>40':>4s} | {'joints/s':>9s} {'plain/s':>9s}")
    for preset in args.presets:
        r = _preset_row(paths, preset)
        print(f"{preset:14s} {r['mpjpe']:6.1f} {r['held']:6.1f} {r['coverage']:6.3f} {r['plain']:6.1f} | {r['hip']:5.1f} "
              f"{r['knee']:5.1f} {r['ankle']:5.1f} | {100 * r['lt20']:3.0f}% {100 * r['lt30']:3.0f}% {100 * r['gt40']:3.0f}% | "
              f"{r['rate']:9.0f} {r['rate_plain']:9.0f}")
    print("MPJPE: root-relative, absent joints filled (Tri-CPM's default); held: absent joints left out, cover: the "
          "share estimated; plain: confidence-weighted DLT without rejection. hip/knee/ankle: mean absolute joint-centre "
          "error (mm; Needham 2021: 30-50 / 30-50 / 1-15 systematic). <20/<30/>40: per take and joint mean absolute "
          "errors (Nakano 2020: 47 % / 80 % / 10 %). Real TotalCapture (the paper's Table 5): Tri-CPM 99.8 mm, "
          "Tri-CPM-LSTM 80.1 mm.")
    print(load_line())


if __name__ == "__main__":
    main()
