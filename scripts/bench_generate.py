"""Benchmark: end-to-end dataset generation vs rendering alone (and vs an earlier synthcap), in one run.

End to end: ``synthcap.synth.generate.generate`` with ``--workers`` processes making takes of
the ``--settings``:

- ``benchmark`` (default): the synthetic benchmark's training set
  (``training/benchmark/dataset_train.toml``: 8 views of the TotalCapture-like rig at 480x270,
  ``studio`` matte faults, ``openpose_like`` detector with ``groups`` semantic channels,
  abstaining views and wide beliefs, the labels occlusion test, occluders, labels stored,
  the PVH of every frame stored, xsens IMUs, two bodies), on its first ``--takes`` motions
  (Bandai-Namco clips in ``../shared/mocap``), frames ``0..--frames``;
- ``plain``: procedural walks, clean mattes, no PVH (the earlier benchmark's settings).

Render only (the baseline): the same takes minus the writer, the IMUs, the vision and the
PVH, in the same kind of pool (``spawn`` workers with the generator's initializer, one task
per take): per take the worker imports the motion, builds the same scene
(:func:`~synthcap.synth.synthesis.build_take_scene`) and its own renderer, and renders
``matte`` + ``labels`` of every frame, which it then drops.

Reference (``--reference DIR``, a checkout of an earlier synthcap, e.g.
``git worktree add /tmp/synthcap-base 8e215c9``): the same end-to-end run with that library
(a child process with ``PYTHONPATH=DIR``) on the reference's own benchmark config (both sides make
the same takes, whatever keys were added since), and whether its take files hold the same data
(datasets compared element by element).

Reported per repeat (``--repeats`` alternate the runs): frames/s (wall clock of the whole
run: pool start, per-take start-up, frames, pool shutdown), the workers' steady-state CPU
per frame (the per-frame loops; all threads, Mesa's rasteriser included) and all worker CPU
per frame (start-up included), as ratios to the render-only run and to the reference.
``--profile`` prints the top functions (cProfile, by own time) of one take made in this
process (and in the reference's).

    MUJOCO_GL=egl .venv/bin/python scripts/bench_generate.py [--takes 2] [--frames 120] [--reference DIR] [--profile]
"""

from __future__ import annotations

import argparse
import importlib
import json
import multiprocessing as mp
import os
import resource
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

os.environ.setdefault("MUJOCO_GL", "egl")

RENDER_CHANNELS = ("matte", "labels")
BENCHMARK_CONFIG = Path("training/benchmark/dataset_train.toml")


def config_dict(settings: str, takes: int, frames: int, root: Path = Path(".")) -> dict[str, Any]:
    """The generator config of ``settings`` for ``takes`` takes of ``frames`` frames (the
    benchmark's as checkout ``root`` has it)."""
    if settings == "benchmark":
        with open(root / BENCHMARK_CONFIG, "rb") as f:
            data = tomllib.load(f)
        data["motions"] = data["motions"][:takes]
        data["takes"] = {"per_motion": 1, "frames": [0, frames]}
        data["output"] = {k: v for k, v in data["output"].items() if k not in ("dir", "prefix")}
        return data
    seconds = max(3.0, frames / 60 + 0.1)
    return {"seed": 0, "output": {"width": 480, "height": 270}, "takes": {"per_motion": takes, "frames": [0, frames]},
            "motions": [{"source": f"procedural:walk?seconds={seconds:g}"}], "body": {"shapes": ["male"]},
            "cameras": {"rigs": ["totalcapture"]}, "imu": {"presets": ["xsens"]},
            "vision": {"faults": ["clean"], "detector": "openpose_like", "semantic_mode": "groups", "occlusion": "depth"}}


def render_take(spec_dict: dict[str, Any]) -> dict[str, float]:
    """Worker task of the baseline: build the take's scene and render its frames (dropped)."""
    import mujoco

    from synthcap.synth.synthesis import TakeSpec, build_take_scene
    from synthcap.render.renderer import MultiViewRenderer, RenderConfig

    spec = TakeSpec.from_dict(spec_dict)
    cpu0 = time.process_time()
    scene, qpos = build_take_scene(spec)
    data = mujoco.MjData(scene.model)
    with MultiViewRenderer(scene.model, scene.cameras, scene.geom_labels, RenderConfig(spec.width, spec.height_px)) as r:
        cpu1 = time.process_time()
        for q in qpos:
            data.qpos[:] = q
            mujoco.mj_kinematics(scene.model, data)
            r.render(data, RENDER_CHANNELS)
        cpu2 = time.process_time()
    return {"frames": len(qpos), "setup_cpu": cpu1 - cpu0, "frames_cpu": cpu2 - cpu1}


def run_render_only(specs: list, workers: int) -> dict[str, float]:
    from synthcap.synth.generate import _init_worker

    start, cpu0 = time.perf_counter(), _children_cpu()
    with ProcessPoolExecutor(min(workers, len(specs)), mp_context=mp.get_context("spawn"), initializer=_init_worker,
                             initargs=(None,)) as pool:
        results = list(pool.map(render_take, [s.to_dict() for s in specs]))
    return {"wall": time.perf_counter() - start, "cpu": _children_cpu() - cpu0,
            "frames": sum(r["frames"] for r in results), "frames_cpu": sum(r["frames_cpu"] for r in results),
            "setup_cpu": sum(r["setup_cpu"] for r in results)}


GENERATOR_MODULES = ("generate", "generate_config", "synthesis")


def generator_module(name: str):
    """The imported synthcap's generator module ``name`` (one of GENERATOR_MODULES): in
    ``synthcap.synth`` since the data-flow layout of issue 16, in ``synthcap.data`` before (e.g.
    8e215c9, the reference of issue 18). Found from the package's files: with an editable
    install of another checkout, importing a module the reference lacks would load that
    checkout's instead."""
    import synthcap

    root = Path(synthcap.__file__).parent
    for package in ("synth", "data"):
        if all((root / package / f"{m}.py").exists() for m in GENERATOR_MODULES):
            return importlib.import_module(f"synthcap.{package}.{name}")
    raise SystemExit(f"bench_generate: no {', '.join(GENERATOR_MODULES)} under {root}/synth or {root}/data")


def run_end_to_end(data: dict[str, Any], workers: int, out: Path) -> dict[str, float]:
    """The generator over config ``data`` into ``out`` (works with every synthcap version)."""
    generate = generator_module("generate").generate
    config_from_dict = generator_module("generate_config").config_from_dict

    cpu0 = _children_cpu()
    start = time.perf_counter()
    summary = generate(config_from_dict(data, "<bench>"), out, workers=workers, progress=False)
    wall = time.perf_counter() - start
    assert not summary.failed, summary.failed
    return {"wall": wall, "cpu": _children_cpu() - cpu0, "frames": summary.frames, "frames_cpu": summary.frames_cpu,
            "setup_cpu": summary.setup_cpu, "bytes": summary.bytes}


def run_reference(reference: Path, data: dict[str, Any], workers: int, out: Path) -> dict[str, float]:
    """:func:`run_end_to_end` with the reference library, in a child process."""
    job = out.with_suffix(".json")
    job.write_text(json.dumps({"config": data, "workers": workers, "out": str(out)}))
    env = dict(os.environ, PYTHONPATH=str(reference.resolve()))
    subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", str(job)], check=True, env=env)
    return json.loads(job.read_text())["result"]


def profile_take(data: dict[str, Any], top: int) -> None:
    """cProfile of the first take of ``data`` made in this process: the ``top`` functions by own time."""
    import cProfile
    import pstats

    from synthcap.data.hdf5_take import write_take

    settings, TakeSynthesizer = generator_module("generate_config"), generator_module("synthesis").TakeSynthesizer
    spec = settings.plan_takes(settings.config_from_dict(data, "<bench>"))[0]
    with tempfile.TemporaryDirectory() as tmp:
        profiler = cProfile.Profile()
        profiler.enable()
        with TakeSynthesizer(spec) as synth:
            write_take(Path(tmp) / "take.h5", synth)
        profiler.disable()
    print(f"  profile of take {spec.name} ({synth.num_frames} frames), top {top} functions by own time:")
    pstats.Stats(profiler, stream=sys.stdout).sort_stats("tottime").print_stats(top)


def compare_takes(ours: Path, reference: Path) -> list[str]:
    """Per dataset of every take file: identical, or how many elements differ and by how much."""
    import h5py
    import numpy as np

    def datasets(f: h5py.File) -> list[str]:
        names: list[str] = []
        f.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset) else None)
        return names

    lines = []
    for path in sorted(ours.glob("*.h5")):
        with h5py.File(path, "r") as a, h5py.File(reference / path.name, "r") as b:
            names, theirs = datasets(a), set(datasets(b))
            for side, missing in (("ours", [n for n in names if n not in theirs]),
                                  ("the reference", sorted(theirs - set(names)))):
                if missing:  # the schema grew or shrank between the versions
                    lines.append(f"  {path.name}: only in {side}: {', '.join(missing)}")
            for name in (n for n in names if n in theirs):
                x, y = np.asarray(a[name][()]), np.asarray(b[name][()])  # scalars and strings as arrays
                if x.shape == y.shape and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
                    continue
                if x.shape != y.shape:
                    lines.append(f"  {path.name} {name}: shapes {x.shape} vs {y.shape}")
                    continue
                if x.dtype.kind not in "biuf" or y.dtype.kind not in "biuf":
                    lines.append(f"  {path.name} {name}: differs ({x.dtype} vs {y.dtype})")
                    continue
                diff = np.abs(x.astype(np.float64) - y.astype(np.float64))
                lines.append(f"  {path.name} {name}: {int((diff > 0).sum())} of {diff.size} elements differ, "
                             f"max |diff| {float(np.nanmax(diff)):.3g}")
    return lines or ["  every dataset of every take identical"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--settings", default="benchmark", choices=["benchmark", "plain"])
    p.add_argument("--takes", type=int, default=2)
    p.add_argument("--frames", type=int, default=120, help="frames per take")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--repeats", type=int, default=1, help="alternate the runs this many times")
    p.add_argument("--reference", type=Path, default=None, help="checkout of an earlier synthcap to run beside")
    p.add_argument("--profile", type=int, nargs="?", const=25, default=0, help="cProfile one take: top N functions")
    p.add_argument("--worker", type=Path, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:  # the reference's end-to-end run (or profile), in the reference's library
        job = json.loads(args.worker.read_text())
        if job.get("profile"):
            profile_take(job["config"], job["profile"])
            return
        job["result"] = run_end_to_end(job["config"], job["workers"], Path(job["out"]))
        args.worker.write_text(json.dumps(job))
        return

    from synthcap.synth.generate_config import config_from_dict, plan_takes
    from synthcap.host import describe, load_line

    # Beside a reference, both make the reference's benchmark takes: the same work, whatever keys were added since.
    root = args.reference if args.reference and (args.reference / BENCHMARK_CONFIG).exists() else Path(".")
    data = config_dict(args.settings, args.takes, args.frames, root)
    specs = plan_takes(config_from_dict(data, "<bench>"))
    print(describe())
    print(f"settings {args.settings} ({root / BENCHMARK_CONFIG if args.settings == 'benchmark' else 'procedural'}): {len(specs)} takes x {args.frames} frames, 8 views 480x270, {args.workers} workers; "
          f"PVH stored: {specs[0].pvh}, faults {specs[0].faults}, semantic {specs[0].semantic_mode}/"
          f"{specs[0].semantic_missing} sigma x{specs[0].semantic_sigma}, occlusion test {specs[0].occlusion}")
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            load0 = os.getloadavg()[0]
            base = run_render_only(specs, args.workers)
            ours = run_end_to_end(data, args.workers, Path(tmp) / f"ours{k}")
            ref = run_reference(args.reference, data, args.workers, Path(tmp) / f"ref{k}") if args.reference else None
            _report(k, base, ours, ref, load0)
        if args.repeats > 1:
            print("ours, first vs last repeat (determinism):")
            print("\n".join(compare_takes(Path(tmp) / "ours0", Path(tmp) / f"ours{args.repeats - 1}")))
        if args.reference:
            print("output vs reference (take files of the last repeat):")
            print("\n".join(compare_takes(Path(tmp) / f"ours{args.repeats - 1}", Path(tmp) / f"ref{args.repeats - 1}")))
    if args.profile:
        print("\nours:")
        profile_take(data, args.profile)
        if args.reference:
            print("\nreference:")
            with tempfile.TemporaryDirectory() as tmp:
                job = Path(tmp) / "profile.json"
                job.write_text(json.dumps({"config": data, "profile": args.profile}))
                env = dict(os.environ, PYTHONPATH=str(args.reference.resolve()))
                subprocess.run([sys.executable, str(Path(__file__).resolve()), "--worker", str(job)], check=True, env=env)
    print(load_line())


def _report(k: int, base: dict[str, float], e2e: dict[str, float], ref: dict[str, float] | None, load0: float) -> None:
    fps = lambda r: r["frames"] / r["wall"]  # noqa: E731
    ms = lambda r, key: 1000 * r[key] / r["frames"]  # noqa: E731
    print(f"[run {k + 1}] load average {load0:.1f} -> {os.getloadavg()[0]:.1f}")
    print(f"  end to end, ours: {fps(e2e):6.2f} frames/s ({e2e['wall']:.1f} s, {e2e['bytes'] / 2**20:.1f} MiB); "
          f"CPU per frame {ms(e2e, 'frames_cpu'):.0f} ms steady, {ms(e2e, 'cpu'):.0f} ms all")
    if ref is not None:
        print(f"  end to end, reference: {fps(ref):6.2f} frames/s ({ref['wall']:.1f} s); CPU per frame "
              f"{ms(ref, 'frames_cpu'):.0f} ms steady, {ms(ref, 'cpu'):.0f} ms all")
        print(f"  ours vs reference: x{fps(e2e) / fps(ref):.2f} frames/s, x{ref['frames_cpu'] / e2e['frames_cpu']:.2f} "
              f"less steady CPU per frame, x{ref['cpu'] / e2e['cpu']:.2f} less worker CPU")
    print(f"  render only ({' + '.join(RENDER_CHANNELS)}, same pool and start-up): {fps(base):6.2f} frames/s "
          f"({base['wall']:.1f} s); CPU per frame {ms(base, 'frames_cpu'):.0f} ms steady, {ms(base, 'cpu'):.0f} ms all")
    print(f"  ours / render only: wall x{e2e['wall'] / base['wall']:.2f}, steady CPU per frame "
          f"x{e2e['frames_cpu'] / base['frames_cpu']:.2f}, all worker CPU x{e2e['cpu'] / base['cpu']:.2f}")


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


if __name__ == "__main__":
    main()
