"""Benchmark: the per-frame PVH (8 views x 6 channels at 480x270, 30^3 of 2 m), as every stage computes it.

Frames: a take rendered here (TotalCapture-like rig, 8 views 480x270; matte + the 5 ``groups``
semantic channels of the ``openpose_like`` detector), read back from its HDF5 file, in two
vision settings:

- ``benchmark``: the synthetic benchmark's / ``small`` recipe's (``training/benchmark/dataset_*.toml``:
  ``studio`` matte faults, ``semantic_missing = "abstain"``, ``semantic_sigma = 3``, an occluder,
  the labels occlusion test): wide beliefs and abstaining views;
- ``infer``: ``scripts/bench_infer.py``'s take (missing joints zero their channel, the preset's
  belief width): sparse semantic channels.

Rows per frame (time per frame, the best of ``--repeats`` passes over the frames; wall and
this process' CPU time, since the host is shared):

- ``FrameHull`` (:class:`~synthcap.vision.frame_hull.FrameHull`: the matte centring + the
  6-channel hull; what the generator, the TotalCapture import and ``synthcap infer`` run), fed
  as ``synthcap infer`` feeds it: the take file's uint8 bytes (``Take.sample(t, stored=True)``);
- ``FrameHull, float32 input``: the same frames as float32 values (the generator's and the
  TotalCapture import's input; the same volumes, the max |diff| printed);
- ``read + FrameHull``: the same from the take file, each frame read as ``synthcap infer``
  reads it (``Take.sample``; the reference's read converts the bytes to float32, ours not);
- ``hull alone``: the 6-channel :class:`~synthcap.vision.pvh.ProbabilisticVisualHull` at the
  centres FrameHull found (the images' cell summary included), on the bytes;
- ``bare gather``: only the bilinear taps (4 per sample) of the samples the hull takes, by one
  ``gather`` of the bytes per sampling call, indices precomputed: the floor of any gather-based hull;
- ``direct engine``: the library's other engine (projection per frame, block culling) at the
  hull's snapped centres (the same numbers: max |diff| printed);
- ``reference`` (``--reference DIR``: a checkout of an earlier synthcap, e.g.
  ``git worktree add /tmp/synthcap-base 8e215c9``): its FrameHull on the same frames, timed in a
  child process (``PYTHONPATH=DIR``) between this process' passes, and the largest difference
  of its volumes and centres from ours. It is fed float32 values read before the timing, as
  its ``synthcap infer`` fed them (its read converted the bytes: that conversion is not
  charged to it).

Usage: ``MUJOCO_GL=egl .venv/bin/python scripts/bench_pvh.py [--frames 32] [--threads 1] [--reference DIR]``
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

os.environ.setdefault("MUJOCO_GL", "egl")

SETTINGS = {
    "benchmark": {"faults": "studio", "semantic_missing": "abstain", "semantic_sigma": 3.0, "occluders": 1,
                  "motion": "../shared/mocap/bandai1/dataset-1_walk_normal_001.bvh"},
    "infer": {"faults": "clean", "semantic_missing": "zero", "semantic_sigma": 1.0, "occluders": 0,
              "motion": "procedural:walk?seconds=4&seed=1"},
}


def render_take(folder: Path, setting: str, frames: int) -> Path:
    """A take of ``frames`` frames in one of the SETTINGS, written to ``folder``."""
    from synthcap.data.hdf5_take import write_take
    from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer

    keys = dict(SETTINGS[setting])
    spec = TakeSpec(setting, keys.pop("motion"), seed=5, rig="totalcapture", width=480, height_px=270, frames=(0, frames),
                    detector="openpose_like", semantic_mode="groups", occlusion="labels", **keys)
    path = folder / f"{setting}.h5"
    with TakeSynthesizer(spec) as synth:
        write_take(path, synth)
    return path


def load_frames(path: Path, stored: bool = False) -> tuple[object, list[tuple[np.ndarray, np.ndarray]]]:
    """The take's cameras and its frames' ``(mattes, semantic)``: float32 values (what every
    synthcap version reads), or with ``stored`` the file's uint8 bytes as ``synthcap infer``
    streams them to the PVH (``Take.sample(t, stored=True)`` of the lazily opened take)."""
    from synthcap.data.hdf5_take import open_take

    with open_take(path) as take:
        if stored:
            frames = [(s.mattes, s.semantic) for s in (take.sample(t, stored=True) for t in range(take.num_frames))]
        else:
            frames = [(np.asarray(take.mattes[t], np.float32), np.asarray(take.semantic[t], np.float32))
                      for t in range(take.num_frames)]
        return take.info.cameras, frames


def per_frame(fn, count: int, repeats: int) -> tuple[float, float]:
    """Best wall and CPU seconds per item over ``repeats`` calls of ``fn`` (``count`` items each)."""
    fn()
    wall, cpu = np.inf, np.inf
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        fn()
        wall, cpu = min(wall, time.perf_counter() - w), min(cpu, time.process_time() - c)
    return wall / count, cpu / count


def read_and_hull(path: Path, hull, stored: bool) -> None:
    """``synthcap infer``'s PVH of every frame of the take file: the frame read (``Take.sample``;
    ``stored``: its images as the file's bytes, as ours streams them) and its FrameHull."""
    from synthcap.data.hdf5_take import open_take

    with open_take(path) as take:
        for t in range(take.num_frames):
            sample = take.sample(t, stored=True) if stored else take.sample(t)
            hull(sample.mattes, sample.semantic)


def hull_volumes(path: Path, repeats: int, threads: int) -> dict[str, np.ndarray]:
    """FrameHull over the take's frames: volumes, centres and its timing, and that of the frames
    read from the file too (:func:`read_and_hull`, float32 values); also the child process of
    ``--reference``: uses only what every synthcap version has."""
    from synthcap.vision.frame_hull import FrameHull

    torch.set_num_threads(threads)
    cameras, frames = load_frames(path)
    hull = FrameHull(cameras)
    with torch.inference_mode():
        out = [hull(m, s) for m, s in frames]  # the first pass builds the tables
        wall, cpu = per_frame(lambda: [hull(m, s) for m, s in frames], len(frames), repeats)
        read_wall, read_cpu = per_frame(lambda: read_and_hull(path, hull, False), len(frames), repeats)
    return {"volumes": np.stack([o[0].numpy() for o in out]), "centres": np.stack([o[1] for o in out]),
            "wall": np.array(wall), "cpu": np.array(cpu), "read_wall": np.array(read_wall), "read_cpu": np.array(read_cpu)}


def reference_run(reference: Path, path: Path, repeats: int, threads: int, out: Path) -> dict[str, np.ndarray]:
    """:func:`hull_volumes` of the reference checkout, in a child process."""
    env = dict(os.environ, PYTHONPATH=str(reference))
    subprocess.run([sys.executable, __file__, "--worker", str(path), str(out), "--repeats", str(repeats),
                    "--threads", str(threads)], check=True, env=env, cwd=reference)
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def bare_gather(hull, images, centre) -> tuple[callable, int]:
    """The gather of the 4 bilinear taps of every sample ``hull`` takes of ``images`` at
    ``centre`` (indices as ``grid_sample`` computes them, precomputed), and the sample count."""
    plan: list = []
    hull._lattice.frame(images, torch.as_tensor(centre, dtype=images.dtype), plan)
    W, H = images.size
    jobs = []
    for channel, first, coords in plan:
        x = ((coords[..., 0] + 1) * W - 1) / 2  # align_corners=False
        y = ((coords[..., 1] + 1) * H - 1) / 2
        x0 = x.clamp(0, W - 1).floor().long().clamp(max=W - 2)
        y0 = y.clamp(0, H - 1).floor().long().clamp(max=H - 2)
        base = y0 * W + x0
        taps = torch.cat([base, base + 1, base + W, base + W + 1], dim=1)  # (views, 4 P)
        plane = images.plane(channel)[first : first + len(coords)].reshape(len(coords), -1)
        jobs.append((plane, taps))
    samples = sum(t.numel() // 4 for _, t in jobs)
    return (lambda: [p.gather(1, t) for p, t in jobs]), samples


def bench_setting(setting: str, path: Path, args) -> None:
    from synthcap.vision.frame_hull import FrameHull
    from synthcap.vision.pvh import ProbabilisticVisualHull

    cameras, frames = load_frames(path, stored=True)  # ours as synthcap infer feeds it: the file's bytes
    floats = load_frames(path)[1]  # the reference's input (and ours from float32 values)
    n = len(frames)
    print(f"\n[{setting}] {n} frames of {path.name}: {len(cameras)} views {cameras[0].width}x{cameras[0].height}, "
          f"{1 + frames[0][1].shape[1]} channels, 30^3 of 2 m, s = 2; ours fed the take file's uint8 bytes "
          f"(as synthcap infer streams them), the reference float32 values read beforehand (its read's conversion untimed)")
    frame_hull = FrameHull(cameras)
    with torch.inference_mode():
        ours = [frame_hull(m, s) for m, s in frames]
        from_floats = [frame_hull(m, s) for m, s in floats]
        centres = [o[1] for o in ours]
        images = [frame_hull.images(m, s) for m, s in frames]
        hull = frame_hull.hull
        direct = ProbabilisticVisualHull(cameras, frame_hull.grid, engine="direct")
        gathers = [bare_gather(hull, im, c) for im, c in zip(images, centres)]
        samples = sum(g[1] for g in gathers) / n
        rows = {"FrameHull (centring + hull)": lambda: [frame_hull(m, s) for m, s in frames],
                "FrameHull, float32 input": lambda: [frame_hull(m, s) for m, s in floats],
                "read + FrameHull (as synthcap infer)": lambda: read_and_hull(path, frame_hull, True),
                "hull alone": lambda: [hull(frame_hull.images(m, s), c) for (m, s), c in zip(frames, centres)],
                f"bare gather ({samples / 1e3:.0f}k samples x 4 taps)": lambda: [g[0]() for g in gathers],
                "direct engine (same centres)": lambda: [direct(np.concatenate([m[:, None], s], 1), c)
                                                         for (m, s), c in zip(frames, centres)]}
        diff_direct = max(float((direct(np.concatenate([m[:, None], s], 1), c).occupancy[0] - o[0]).abs().max())
                          for (m, s), c, o in zip(frames, centres, ours))
        reference = []
        with tempfile.TemporaryDirectory() as tmp:
            for k in range(args.rounds):
                if args.reference:
                    reference.append(reference_run(args.reference, path, args.repeats, args.threads, Path(tmp) / "ref.npz"))
                timed = {label: per_frame(fn, n, args.repeats) for label, fn in rows.items()}
                if k == 0 or timed[next(iter(rows))][1] < best[next(iter(rows))][1]:
                    best = timed
    base = best[next(iter(rows))]
    for label, (wall, cpu) in best.items():
        print(f"  {label:44s} {1000 * wall:7.2f} ms wall {1000 * cpu:7.2f} ms CPU  (x{cpu / base[1]:.2f} of FrameHull's CPU)")
    print(f"  direct engine vs hull: max |diff| {diff_direct:.1e}")
    print(f"  bytes vs float32 input: volumes max |diff| {max(float((a[0] - b[0]).abs().max()) for a, b in zip(ours, from_floats)):.1e}, "
          f"centres equal: {all(np.array_equal(a[1], b[1]) for a, b in zip(ours, from_floats))}")
    if reference:
        ref = min(reference, key=lambda r: float(r["cpu"]))
        volumes = np.stack([o[0].numpy() for o in ours])
        print(f"  {'reference FrameHull (' + str(args.reference) + ')':44s} {1000 * float(ref['wall']):7.2f} ms wall "
              f"{1000 * float(ref['cpu']):7.2f} ms CPU")
        print(f"  FrameHull speed-up over the reference: x{float(ref['wall']) / base[0]:.2f} wall, "
              f"x{float(ref['cpu']) / base[1]:.2f} CPU (best of {args.rounds} interleaved rounds each)")
        read = min(reference, key=lambda r: float(r["read_cpu"]))
        ours_read = best["read + FrameHull (as synthcap infer)"]
        print(f"  {'reference read + FrameHull (float32 read)':44s} {1000 * float(read['read_wall']):7.2f} ms wall "
              f"{1000 * float(read['read_cpu']):7.2f} ms CPU: ours x{float(read['read_wall']) / ours_read[0]:.2f} wall, "
              f"x{float(read['read_cpu']) / ours_read[1]:.2f} CPU")
        print(f"  output vs reference: volumes max |diff| {float(np.abs(volumes - ref['volumes']).max()):.1e}, "
              f"centres max |diff| {float(np.abs(np.stack(centres) - ref['centres']).max()):.1e} m")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=32, help="frames per setting")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3, help="passes over the frames per round (the best counts)")
    parser.add_argument("--rounds", type=int, default=2, help="rounds (reference, then ours) per setting")
    parser.add_argument("--settings", nargs="+", default=list(SETTINGS), choices=list(SETTINGS))
    parser.add_argument("--reference", type=Path, default=None, help="checkout of an earlier synthcap to time beside")
    parser.add_argument("--takes", type=Path, default=None, help="folder for the rendered takes (kept; reused if there)")
    parser.add_argument("--worker", nargs=2, type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        np.savez(args.worker[1], **hull_volumes(args.worker[0], args.repeats, args.threads))
        return
    from synthcap.host import describe, load_line

    torch.set_num_threads(args.threads)
    print(describe())
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.takes or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        for setting in args.settings:
            path = folder / f"{setting}.h5"
            if not path.is_file():
                path = render_take(folder, setting, args.frames)
            bench_setting(setting, path, args)
    print(load_line())


if __name__ == "__main__":
    main()
