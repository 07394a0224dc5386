"""Do the trust flags catch the frames a lost IMU leaves wrong? (issue 17, item 3)

    .venv/bin/python scripts/measure_validity.py [--out out/validity] [--steps 2000]

On the synthetic benchmark's motions (training/benchmark: 24 train clips, 6 test clips on the
unseen child body, 4 s each, xsens IMUs; images shrunk to 64 x 48 on the 4-camera rig, no
vision: only the IMUs are measured here), it fits the pose prior, solves the train takes, trains
the raw and the solved IMU-LSTM (the benchmark's stage settings), then loses IMU samples on the
test takes with the dropout mechanism (:func:`synthcap.imu.dropouts.apply_mask`):

- ``one sensor, 1 s``: each of the 13 sensors in turn (sensor s on test take s mod 6), frames
  120-179;
- ``all sensors, 1 s``: every sensor of every test take, frames 120-179;
- ``bursts``: :func:`~synthcap.imu.dropouts.validity_mask` with bursts of mean 1 s at 6 per
  minute and sensor (seed 0).

Per solve (orientation-only, full energy without and with the prior) and IMU-LSTM (raw, solved
input) it prints the root-relative tc17 MPJPE (mm) over the trusted and the flagged
joint-frames (:mod:`synthcap.validity`; evaluate's rule: joint and root trusted), the flagged
share, the largest error of a flagged and of a trusted joint in the lost frames, and the same
takes without the loss. Writes ``OUT/validity.json`` and ``OUT/validity.md``. Resumable: takes,
the prior, the solves and the checkpoints are kept.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from synthcap.synth.generate_config import load_config, plan_takes  # noqa: E402
from synthcap.data.hdf5_take import read_take, take_paths, write_take  # noqa: E402
from synthcap.data.sample import joint_indices, select_joints  # noqa: E402
from synthcap.synth.synthesis import TakeSynthesizer  # noqa: E402
from synthcap.eval.evaluate import trusted_frames  # noqa: E402
from synthcap.eval.metrics import joint_errors  # noqa: E402
from synthcap.imu.config import DropoutConfig  # noqa: E402
from synthcap.imu.dropouts import apply_mask, validity_mask  # noqa: E402
from synthcap.models.config import stage_config_from_dict  # noqa: E402
from synthcap.predict.pipeline import IMU_LSTM, PosePipeline  # noqa: E402
from synthcap.solve.solved_files import write_prior, write_solved_dir  # noqa: E402
from synthcap.solve.take_solve import TakeSolveConfig, solve_take_trusted  # noqa: E402
from synthcap.training import checkpoint_path, run_stage  # noqa: E402

SMALL = dict(rig="human36m", width=64, height_px=48, detector="none", pvh=False, store_labels=False,
             occlusion="labels", faults="clean")
LOST = slice(120, 180)  # 1 s at 60 Hz
SENSORS = 13


def host() -> str:
    cpu = next((ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                if ln.startswith("model name")), platform.processor())
    return f"{cpu}, {os.cpu_count()} cores, load average {', '.join(f'{x:.2f}' for x in os.getloadavg())}"


def make_takes(config: str, folder: Path) -> list[Path]:
    """The config's takes, shrunk (module docstring), written once."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for spec in plan_takes(load_config(REPO / config)):
        path = folder / f"{spec.name}.h5"
        if not path.exists():
            with TakeSynthesizer(dataclasses.replace(spec, **SMALL)) as synth:
                write_take(path, synth)
            print(f"  wrote {path.name}", flush=True)
        paths.append(path)
    return paths


def train_lstm(root: Path, name: str, data: dict, steps: int, residual: bool) -> Path:
    table = {"stage": "lstm_imu", "size": "small", "out_dir": str(root / name), "seed": 0, "augment": True,
             "data": {"train": str(root / "train"), "joint_set": "tc17", **data},
             "model": {"temporal": {"residual": residual}}, "optim": {"lr": 1e-3, "batch_size": 64, "steps": steps},
             "log": {"progress": False, "checkpoint_every": 0}}
    path = checkpoint_path(root / name)
    if not path.exists():
        t0 = time.time()
        run_stage(stage_config_from_dict(table), resume=False, device="cpu")
        print(f"  trained {name} in {time.time() - t0:.0f} s", flush=True)
    return path


def scenarios(takes: list, rng_seed: int = 0) -> dict[str, list[tuple[int, np.ndarray]]]:
    """Scenario -> [(test take index, lost samples (T, 13) bool)]."""
    out: dict[str, list] = {"none": [], "one sensor, 1 s": [], "all sensors, 1 s": [], "bursts": []}
    for k, take in enumerate(takes):
        lost = np.zeros((take.num_frames, SENSORS), bool)
        out["none"].append((k, lost))
        everything = lost.copy()
        everything[LOST] = True
        out["all sensors, 1 s"].append((k, everything))
        bursts = ~validity_mask(take.num_frames, SENSORS, take.info.fps,
                                DropoutConfig(burst_rate_per_min=6.0, burst_mean_s=1.0), np.random.default_rng(rng_seed + k))
        out["bursts"].append((k, bursts))
    for s in range(SENSORS):
        k = s % len(takes)
        lost = np.zeros((takes[k].num_frames, SENSORS), bool)
        lost[LOST, s] = True
        out["one sensor, 1 s"].append((k, lost))
    return out


def with_loss(take, lost: np.ndarray):
    """The take with the samples ``lost`` dropped by the dropout mechanism (NaN, not valid)."""
    valid = np.asarray(take.imu_valid, bool) & ~lost
    readings = {f: apply_mask(getattr(take, f), valid) for f in ("imu_orientation", "imu_acceleration", "imu_gyro")}
    return dataclasses.replace(take, imu_valid=valid, **readings)


def measure(methods: dict, takes: list, cases: dict) -> dict:
    """Method -> scenario -> figures (module docstring)."""
    results: dict = {}
    truth = [select_joints(np.asarray(take.joints), "tc17") for take in takes]
    for name, predict in methods.items():
        clean = [joint_errors(predict(take)[0], gt).errors for take, gt in zip(takes, truth)]
        for scenario, runs in cases.items():
            errors, trusted, lost_frames, clean_errors = [], [], [], []
            for k, lost in runs:
                joints, trust = predict(with_loss(takes[k], lost))
                e = joint_errors(joints, truth[k]).errors
                errors.append(e)
                trusted.append(trusted_frames(trust))
                lost_frames.append(np.broadcast_to(lost.any(1)[:, None], e.shape))
                clean_errors.append(clean[k])
            e, t, d, c = (np.concatenate(a) for a in (errors, trusted, lost_frames, clean_errors))
            ok = np.isfinite(e)
            results.setdefault(name, {})[scenario] = {
                "mpjpe_mm": float(e[ok].mean()), "mpjpe_trusted_mm": _mean(e[ok & t]),
                "mpjpe_flagged_mm": _mean(e[ok & ~t]), "flagged_share": float((~t[ok]).mean()),
                "max_flagged_mm": _max(e[ok & ~t]), "max_trusted_in_lost_frames_mm": _max(e[ok & t & d]),
                "mpjpe_lost_frames_mm": _mean(e[ok & d]), "mpjpe_lost_frames_without_loss_mm": _mean(c[ok & d]),
                "trusted_increase_in_lost_frames_mm": _max(np.abs(e - c)[ok & t & d]),
            }
            r = results[name][scenario]
            print(f"  {name:28s} {scenario:18s} trusted {r['mpjpe_trusted_mm']:7.1f}  flagged {r['mpjpe_flagged_mm']:7.1f}"
                  f"  share {100 * r['flagged_share']:5.1f} %  max flagged {r['max_flagged_mm']:6.0f}  max trusted in "
                  f"lost {r['max_trusted_in_lost_frames_mm']:6.0f}  lost frames {r['mpjpe_lost_frames_mm']:6.1f} "
                  f"(without loss {r['mpjpe_lost_frames_without_loss_mm']:6.1f})", flush=True)
    return results


def _mean(x: np.ndarray) -> float:
    return float(x.mean()) if x.size else float("nan")


def _max(x: np.ndarray) -> float:
    return float(x.max()) if x.size else float("nan")


def markdown(results: dict) -> str:
    lines = ["| method | loss | MPJPE trusted | MPJPE flagged | flagged share | max flagged | max trusted (lost frames) "
             "| lost frames: MPJPE (without the loss) |", "|---|---|---:|---:|---:|---:|---:|---:|"]
    for name, per in results.items():
        for scenario, r in per.items():
            lines.append(f"| {name} | {scenario} | {r['mpjpe_trusted_mm']:.1f} | {r['mpjpe_flagged_mm']:.1f} | "
                         f"{100 * r['flagged_share']:.1f} % | {r['max_flagged_mm']:.0f} | "
                         f"{r['max_trusted_in_lost_frames_mm']:.0f} | {r['mpjpe_lost_frames_mm']:.1f} "
                         f"({r['mpjpe_lost_frames_without_loss_mm']:.1f}) |")
    return "\n".join(lines).replace("nan", "-") + "\n"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("out/validity"))
    p.add_argument("--steps", type=int, default=2000, help="training steps of each IMU-LSTM")
    args = p.parse_args()
    torch.set_num_threads(1)
    root = args.out.resolve()
    os.chdir(REPO)  # the benchmark configs name the clips relative to the repository
    print(f"host: {host()}", flush=True)
    t0 = time.time()
    make_takes("training/benchmark/dataset_train.toml", root / "train")
    test_paths = make_takes("training/benchmark/dataset_test.toml", root / "test")
    prior = root / "prior.npz"
    if not prior.exists():
        write_prior(root / "train", prior)
    solve = TakeSolveConfig(prior=str(prior))
    write_solved_dir(root / "train", root / "solved", solve)
    raw = train_lstm(root, "lstm_imu_raw", {"imu_input": "raw"}, args.steps, residual=False)
    solved = train_lstm(root, "lstm_imu_solved", {"imu_input": "solved", "solved_dir": str(root / "solved")},
                        args.steps, residual=True)
    print(f"data and training: {time.time() - t0:.0f} s", flush=True)
    tc17 = joint_indices("tc17")

    def solver(config: TakeSolveConfig):
        def predict(take):
            joints, trust = solve_take_trusted(take, config)
            return joints[:, tc17], trust.joints(tc17)
        return predict

    def row(checkpoint: Path, name: str):
        pipeline = PosePipeline.load(checkpoint)

        def predict(take):
            joints, trust = pipeline.predict_take_trusted(take)
            return joints[name], trust[name]
        return predict

    methods = {"Solved IMU (orientation)": solver(TakeSolveConfig(method="orientation")),
               "Solved IMU (full, no prior)": solver(TakeSolveConfig()),
               "Solved IMU (full, prior)": solver(solve),
               "IMU-LSTM (raw)": row(raw, IMU_LSTM), "IMU-LSTM (solved)": row(solved, IMU_LSTM)}
    takes = [read_take(p) for p in take_paths(root / "test")]
    t1 = time.time()
    results = measure(methods, takes, scenarios(takes))
    print(f"measured in {time.time() - t1:.0f} s; host after: {host()}", flush=True)
    (root / "validity.json").write_text(json.dumps({"host": host(), "results": results}, indent=1))
    (root / "validity.md").write_text(markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
