"""Our orientation filter and IMU simulator against real recordings (BROAD, ../shared/broad).

Per trial: (a) our filter (synthcap/imu/ahrs.py, the xsens preset's gains), ``vqf`` and
``imufusion`` on the REAL raw gyro / accelerometer / magnetometer, scored with the
publication's metric against the optical truth; (b) the sensor model driven by the trial's
own optical motion, with the preset measured on that trial (noise and bias instability from
the Allan deviation of its rest samples, biases, latencies, the magnetometer's rate, the
room's field gradient, magnets, taps: synthcap/imu/sensor_fit.py), the same filters on the
simulated readings, the same metric. With several ``--seeds`` a trial's simulated error is
the mean over the seeds' runs (the ratio of one seed moves by 0.2-0.3 between seeds) and the
table gives its spread. Prints the per-trial table, the filter speeds on this CPU, writes a
PNG and a JSON, and ends with the summary line (of the seed means).

    .venv/bin/python scripts/imu_vs_broad.py [--root ../shared/broad] [--out out/imu_vs_broad] [--seeds 0 1 2] [--trials 02 30]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from synthcap.imu.broad import load_trial, trial_paths  # noqa: E402
from synthcap.imu.broad_check import FILTER_NAMES, real_runs, simulated_runs  # noqa: E402
from synthcap.imu.presets import load_preset  # noqa: E402
from synthcap.imu.sensor_fit import fitted_preset  # noqa: E402

MADGWICK_PUBLISHED = 4.96  # total RMSE, deg, all 39 trials, beta 0.12 (results_madgwick_average_rmse.json)


def cpu_line() -> str:
    """CPU model, core count and load average of this machine."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
    return f"CPU: {model}, {os.cpu_count()} cores, load average {load}"


def plot(results: dict, path: Path) -> Path:
    """Per-trial total RMSE, real (solid) vs simulated (hatched), per filter."""
    names = list(results)
    x = np.arange(len(names))
    width = 0.13
    fig, ax = plt.subplots(figsize=(12, 5))
    colors = {"ours": "tab:blue", "vqf": "tab:green", "imufusion": "tab:orange"}
    for j, f in enumerate(FILTER_NAMES):
        real = [results[n]["real"][f]["total"] for n in names]
        sim = [results[n]["sim"][f]["total"] for n in names]
        ax.bar(x + (2 * j - 2.5) * width, real, width, color=colors[f], label=f"{f} real")
        ax.bar(x + (2 * j - 1.5) * width, sim, width, color=colors[f], alpha=0.45, hatch="//", label=f"{f} sim")
    ax.set_xticks(x, [n.split("_", 1)[0] + " " + n.split("_", 1)[1].replace("_", " ")[:22] for n in names], rotation=20, fontsize=8)
    ax.set_ylabel("total RMSE (deg), BROAD metric")
    ax.set_yscale("log")
    ax.axhline(MADGWICK_PUBLISHED, color="grey", ls=":", lw=1, label="Madgwick published (all trials)")
    ax.legend(ncol=4, fontsize=8)
    ax.grid(axis="y", alpha=0.3, which="both")
    ax.set_title("Real BROAD trials vs the simulator driven by their optical motion")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def seed_mean(runs: list[dict[str, float]]) -> dict[str, float]:
    """The mean of each error (total / heading / inclination, degrees) over the seeds' runs."""
    return {k: float(np.mean([r[k] for r in runs])) for k in runs[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1].parent / "shared" / "broad")
    ap.add_argument("--out", type=Path, default=Path("out") / "imu_vs_broad")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0], metavar="K",
                    help="the simulation's noise seeds; a trial's simulated error is their runs' mean (default: 0)")
    ap.add_argument("--trials", nargs="+", default=None, metavar="NN",
                    help="only these trials (their two-digit numbers, e.g. 02 30); default: all")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    ahrs_cfg = load_preset("xsens").orientation.ahrs
    results, speeds = {}, {f: [] for f in FILTER_NAMES}
    paths = [p for p in trial_paths(args.root) if args.trials is None or p.name[:2] in args.trials]
    if not paths:
        ap.error(f"no trial numbered {' or '.join(args.trials)} in {args.root}")
    for path in tqdm(paths, desc="BROAD trials"):
        trial = load_trial(path)
        preset = fitted_preset(trial)
        real = real_runs(trial, ahrs_cfg)
        sims = {seed: simulated_runs(trial, ahrs_cfg, seed, preset=preset) for seed in args.seeds}
        for f in FILTER_NAMES:
            speeds[f].append(real[f].samples_per_s)
        results[trial.name] = {"real": {f: r.errors for f, r in real.items()},
                               "sim": {f: seed_mean([s[f].errors for s in sims.values()]) for f in FILTER_NAMES},
                               "sim_seeds": {seed: {f: r.errors for f, r in s.items()} for seed, s in sims.items()},
                               "preset": dataclasses.asdict(preset)}
    header = f"{'trial':38s} " + " ".join(f"{'real ' + f:>14s}" for f in FILTER_NAMES) + " " + \
        " ".join(f"{'sim ' + f:>14s}" for f in FILTER_NAMES) + f" {'sim/real ours':>14s} {'seeds min-max':>14s} {'sim/real vqf':>13s}"
    print(f"total RMSE (deg), BROAD metric (heading / inclination in the JSON); sim: mean over seeds {args.seeds}")
    print(header)
    ratios = []
    for name, r in results.items():
        real = [r["real"][f]["total"] for f in FILTER_NAMES]
        sim = [r["sim"][f]["total"] for f in FILTER_NAMES]
        per_seed = [s["ours"]["total"] / real[0] for s in r["sim_seeds"].values()]
        ratios.append(sim[0] / real[0])
        print(f"{name:38s} " + " ".join(f"{v:14.2f}" for v in real + sim) +
              f" {sim[0] / real[0]:14.2f} {f'{min(per_seed):.2f}-{max(per_seed):.2f}':>14s} {sim[1] / real[1]:13.2f}")
    means = {f: float(np.mean([r["real"][f]["total"] for r in results.values()])) for f in FILTER_NAMES}
    sim_means = {f: float(np.mean([r["sim"][f]["total"] for r in results.values()])) for f in FILTER_NAMES}
    print(f"{'mean':38s} " + " ".join(f"{means[f]:14.2f}" for f in FILTER_NAMES) + " " +
          " ".join(f"{sim_means[f]:14.2f}" for f in FILTER_NAMES))
    print(cpu_line())
    print("filter speed on the real trials (one sensor, samples/s): " +
          ", ".join(f"{f} {np.mean(speeds[f]):,.0f}" for f in FILTER_NAMES) +
          f" (vqf / ours {np.mean(speeds['vqf']) / np.mean(speeds['ours']):.0f}x)")
    (args.out / "results.json").write_text(json.dumps({"results": results, "speeds_samples_per_s": speeds}, indent=1, default=float))
    print(f"wrote {plot(results, args.out / 'broad_errors.png')} and {args.out / 'results.json'}")
    print(f"broad: real total RMSE {means['ours']:.2f} deg (Madgwick published {MADGWICK_PUBLISHED}); "
          f"sim/real error ratio min {min(ratios):.2f} max {max(ratios):.2f}")


if __name__ == "__main__":
    main()
