"""Training throughput of the PVH convnet: fed by the real dataset vs random tensors.

    MUJOCO_GL=egl .venv/bin/python scripts/bench_train.py [--data DIR_OR_TAKE] [--size small|paper]
        [--batch 8] [--steps 20] [--workers 0] [--threads N]

Same net, same batch size, same run: (a) random tensors already in memory (the compute
baseline), (b) batches from :class:`synthcap.training.data.PVHDataset` through the
trainer's DataLoader, (c) as (b) plus the random vertical rotation. Prints samples/s and the
input pipeline's share of the time (goal < 20 %). Without ``--data`` a small take with stored
PVH is generated first (rendered, simulated detector, PVH; not timed).
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import torch
from torch.utils.data import DataLoader, RandomSampler, BatchSampler

from synthcap.models import PVHNet, model_preset
from synthcap.models.augment import random_vertical_rotation
from synthcap.training.data import PVHDataset
from synthcap.training.trainer import joint_l2
from synthcap.host import describe, load_line


def _generate(folder: Path, frames: int) -> Path:
    from synthcap.data.hdf5_take import write_take
    from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer

    path = folder / "bench.h5"
    spec = TakeSpec("bench", "procedural:walk?seconds=4", seed=1, rig="totalcapture", width=192, height_px=108,
                    frames=(0, frames), pvh=True, occlusion="labels")
    with TakeSynthesizer(spec) as synth:
        write_take(path, synth)
    return path


def _step(net, opt, volume, joints, valid) -> None:
    loss = joint_l2(net(volume), joints, valid)
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()


def _run(net, opt, batches, steps: int, augment: bool, generator) -> float:
    """samples/s over ``steps`` steps after one warm-up step."""
    it = iter(batches)
    count, start = 0, None
    for i in range(steps + 1):
        batch = next(it)
        volume, joints = batch["pvh"], batch["joints"]
        if augment:
            volume, joints = random_vertical_rotation(volume, joints, generator)
        _step(net, opt, volume, joints, batch["joints_valid"].float())
        if i == 0:
            start = time.perf_counter()
        else:
            count += len(volume)
    return count / (time.perf_counter() - start)


def _fetch_seconds(batches, n: int) -> float:
    """Seconds per batch of the loader alone (no training step)."""
    next(batches)
    start = time.perf_counter()
    for _ in range(n):
        next(batches)
    return (time.perf_counter() - start) / n


def _rotation_seconds(batch: dict, generator, n: int) -> float:
    """Seconds per batch of the random vertical rotation alone."""
    start = time.perf_counter()
    for _ in range(n):
        random_vertical_rotation(batch["pvh"], batch["joints"], generator)
    return (time.perf_counter() - start) / n


def _forever(loader):
    while True:
        yield from loader


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=None, help="generated folder or take file with stored PVH")
    ap.add_argument("--size", default="small", choices=["small", "paper"])
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--workers", type=int, default=0)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds; the best of each feed is reported")
    ap.add_argument("--frames", type=int, default=48, help="frames of the generated take (without --data)")
    ap.add_argument("--threads", type=int, default=0, help="torch intra-op threads (0: torch's default)")
    args = ap.parse_args()
    print(describe())
    if args.threads:
        torch.set_num_threads(args.threads)
    # Real PVHs are sparse products of probabilities: subnormal activations slow CPU kernels.
    torch.set_flush_denormal(True)
    with tempfile.TemporaryDirectory() as tmp:
        source = args.data or _generate(Path(tmp), args.frames)
        data = PVHDataset(source)
        cfg = dataclasses.replace(model_preset(args.size, "pvh_net"), in_channels=data.volume_shape[0])
        torch.manual_seed(0)
        net = PVHNet(cfg)
        opt = torch.optim.RMSprop(net.parameters(), lr=1e-4)
        generator = torch.Generator().manual_seed(0)
        b = args.batch
        random = {"pvh": torch.rand(b, *data.volume_shape), "joints": torch.randn(b, 17, 3) * 0.3,
                  "joints_valid": torch.ones(b, 17, dtype=torch.bool)}
        sampler = BatchSampler(RandomSampler(data, replacement=True, num_samples=10**9, generator=generator), b, True)
        loader = DataLoader(data, sampler=sampler, batch_size=None, num_workers=args.workers)
        feeds = {"base": (_forever([random]), False), "real": (_forever(loader), False), "aug": (_forever(loader), True)}
        best = dict.fromkeys(feeds, 0.0)
        for _ in range(args.rounds):  # interleaved, best of rounds: robust to other load on the machine
            for key, (batches, augment) in feeds.items():
                best[key] = max(best[key], _run(net, opt, batches, args.steps, augment, generator))
        base, real, aug = best["base"], best["real"], best["aug"]
        fetch = _fetch_seconds(_forever(loader), args.steps * args.rounds)
        rotate = _rotation_seconds(random, generator, args.steps * args.rounds)
        print(f"PVH net '{args.size}' ({sum(p.numel() for p in net.parameters()):,} parameters), batch {b}, "
              f"{torch.get_num_threads()} threads, {args.workers} workers, data {source} ({len(data)} frames)")
        print(f"random tensors        {base:8.2f} samples/s   (baseline)")
        print(f"PVHDataset            {real:8.2f} samples/s   input pipeline {100 * (1 - real / base):5.1f} % of time")
        print(f"PVHDataset + rotation {aug:8.2f} samples/s   input pipeline {100 * (1 - aug / base):5.1f} % of time")
        print(f"loader alone          {1000 * fetch:8.2f} ms per batch = {100 * fetch * base / b:5.1f} % of a baseline step")
        print(f"rotation alone        {1000 * rotate:8.2f} ms per batch = {100 * rotate * base / b:5.1f} % of a baseline step")
        data.close()
    print(load_line())


if __name__ == "__main__":
    main()
