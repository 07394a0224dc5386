"""Throughput of the PyTorch datasets over generated takes, beside raw h5py reads of the same chunks.

Makes a small generated folder (default: 2 takes x 60 frames, 8 views 480x270, mattes +
5 semantic channels + 13 IMUs, the generator's defaults), or uses ``--folder``; then, for the
same shuffled frame order:

- raw: h5py reads of exactly the chunks an item needs (uint8 images, IMU and joint rows),
  no conversion: the floor set by decompression and I/O;
- FrameDataset through a DataLoader (batch 32) with 0 and 2 workers, for several field sets,
  with the default per-item collate and with whole-batch reads (``batch_loader``);
- WindowDataset(f=5) (IMU + joints, the LSTM input);
- the consumer: the library PVH of one batch (volumes/s), the first thing a training step
  does with the images on this machine.

Prints samples/s and the ratio to the raw rate. Run::

    MUJOCO_GL=egl .venv/bin/python scripts/bench_dataset.py [--folder DIR] [--items 256]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import BatchSampler, DataLoader

from synthcap.data.torch_dataset import FrameDataset, WindowDataset, take_paths
from synthcap.host import describe, load_line

BATCH = 32
PVH_FRAMES = 8


def make_folder(root: Path, takes: int, frames: int) -> None:
    from synthcap.data.hdf5_take import write_take
    from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer

    for k in range(takes):
        spec = TakeSpec(name=f"bench_{k:02d}", motion=f"procedural:walk?seconds=4&seed={k}", seed=k, frames=(0, frames))
        start = time.perf_counter()
        with TakeSynthesizer(spec) as synth:
            write_take(root / f"{spec.name}.h5", synth)
        print(f"generated   {spec.name}: {frames} frames in {time.perf_counter() - start:.1f} s")


def raw_rate(paths: list[Path], order: np.ndarray, image_fields: tuple[str, ...]) -> float:
    """Items/s reading the same chunks with h5py directly (files opened beforehand)."""
    files = [h5py.File(p, "r") for p in paths]
    small = ("imu/orientation", "imu/acceleration", "imu/gyro", "imu/magnetometer", "imu/valid", "joints")
    try:
        start = time.perf_counter()
        for k, t in order:
            f = files[k]
            for name in image_fields:
                f[name][t]
            for name in small:
                f[name][t]
        return len(order) / (time.perf_counter() - start)
    finally:
        for f in files:
            f.close()


def loader_rate(ds, order: np.ndarray, workers: int, batched: bool) -> float:
    """Items/s through a DataLoader (batch 32) over the dataset items in ``order``: the default
    per-item collate, or (``batched``) whole batches read in place as :func:`batch_loader` does.
    Steady state: the clock starts at the first batch (worker start-up and file opening excluded)."""
    if batched:
        loader = DataLoader(ds, sampler=BatchSampler(order.tolist(), BATCH, False), batch_size=None, num_workers=workers)
    else:
        loader = DataLoader(torch.utils.data.Subset(ds, order.tolist()), batch_size=BATCH, num_workers=workers)
    batches = iter(loader)
    next(batches)
    start = time.perf_counter()
    count = sum(int(batch["frame"].shape[0]) for batch in batches)
    return count / (time.perf_counter() - start)


def pvh_rate(folder: Path) -> float:
    """Volumes/s of the library PVH (default grid, culled) on one dataset batch: what a CPU
    training step must do with these images before the network sees them."""
    from synthcap.data.hdf5_take import open_take
    from synthcap.vision.centring import MatteCentring
    from synthcap.vision.pvh import OutsideRule, ProbabilisticVisualHull
    from synthcap.vision.voxel_grid import VoxelGrid

    ds = FrameDataset(folder, fields=("mattes", "semantic"))
    batch = ds[list(range(min(PVH_FRAMES, len(ds))))]
    with open_take(ds.paths[0]) as take:
        cameras = list(take.info.cameras)
    images = torch.cat([batch["mattes"][:, :, None], batch["semantic"]], dim=2)  # (B, V, 1 + C, H, W)
    centres = torch.from_numpy(MatteCentring(cameras)(batch["mattes"].numpy()).centres).float()
    hull = ProbabilisticVisualHull(cameras, VoxelGrid(), OutsideRule())
    hull(images[:2], centres[:2])
    start = time.perf_counter()
    hull(images, centres)
    return len(images) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--folder", type=Path, default=None, help="a generated folder (default: make one)")
    parser.add_argument("--keep", type=Path, default=None, help="make the folder here and keep it")
    parser.add_argument("--takes", type=int, default=2)
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--items", type=int, default=320, help="items per measurement (frames repeat if fewer)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(describe())
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.folder
        if folder is None:
            folder = args.keep or Path(tmp)
            folder.mkdir(parents=True, exist_ok=True)
            make_folder(folder, args.takes, args.frames)
        run(folder, args.items, args.seed)
    print(load_line())


def run(folder: Path, items: int, seed: int) -> None:
    rng = np.random.default_rng(seed)
    paths = take_paths(folder)
    frame_ds = FrameDataset(folder)
    views = frame_ds[0]["mattes"].shape
    print(f"folder      {folder}: {len(paths)} takes, {len(frame_ds)} frames, mattes {tuple(views)}, "
          f"semantic {tuple(frame_ds[0]['semantic'].shape)}")  # fmt: skip
    order = rng.permutation(np.resize(np.arange(len(frame_ds)), items))  # every frame, repeated to `items`
    locations = np.array([frame_ds.item_location(i) for i in order])
    full = ("mattes", "semantic", "imu", "joints")
    configs = [  # label, fields, image datasets the raw read touches, uint8_images
        ("mattes+semantic+imu+joints", full, ("mattes", "semantic"), False),
        ("  the same, uint8 images", full, ("mattes", "semantic"), True),
        ("mattes+imu+joints", ("mattes", "imu", "joints"), ("mattes",), False),
        ("  the same, uint8 images", ("mattes", "imu", "joints"), ("mattes",), True),
        ("imu+joints", ("imu", "joints"), (), False),
    ]
    print("samples/s (ratio to the raw h5py read of the same chunks); batch 32, w = DataLoader workers")
    head = "".join(f"{h:>16s}" for h in ("collate w=0", "collate w=2", "batched w=0", "batched w=2"))
    print(f"{'fields':28s} {'raw h5py':>9s}{head}")
    for label, fields, images, uint8 in configs:
        raw = raw_rate(paths, locations, images)
        ds = FrameDataset(folder, fields=fields, uint8_images=uint8)
        rates = [loader_rate(ds, order, w, batched) for batched in (False, True) for w in (0, 2)]
        cells = "".join(f"{r:9.0f} ({r / raw:4.2f}x)" for r in rates)
        print(f"{label:28s} {raw:9.0f}{cells}")
    print(f"{'consumer: PVH of 8 frames':28s} {pvh_rate(folder):9.1f}   (volumes/s; 8 views x (matte + semantic) -> 30^3)")
    window = WindowDataset(folder, fields=("imu", "joints"), f=5)
    w_order = rng.permutation(np.resize(np.arange(len(window)), items))
    rates = [loader_rate(window, w_order, w, batched) for batched in (False, True) for w in (0, 2)]
    print(f"{'WindowDataset f=5 imu+joints':28s} {'':9s}" + "".join(f"{r:9.0f}{'':7s}" for r in rates))


if __name__ == "__main__":
    main()
