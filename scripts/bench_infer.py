"""End-to-end streaming inference speed of the whole pipeline (``synthcap infer``), frame by frame.

    MUJOCO_GL=egl .venv/bin/python scripts/bench_infer.py [--frames 30] [--take T.h5]

Per frame, as :meth:`synthcap.predict.PosePipeline.step` runs it: the 6-channel PVH (matte +
5 semantic groups, 30^3 of 2 m) from the 8 views' mattes and semantic channels of a take
rendered here (TotalCapture rig, 480 x 270, openpose-like detector, xsens IMUs), the full-energy
IMU solve of the frame, the ``paper`` convnet, both paper LSTMs (1024 cells, 2 layers) over the
last f = 5 frames from a zero state as in training (the IMU LSTM on the solved joints), dense
fusion. The nets have seeded random weights (speed does not depend on training).

Printed, all in one run: the networks alone on the frames' precomputed inputs (``paper`` and
``small``; torch's default threads and 1 thread; every LSTM window recomputed from its f
frames vs :class:`~synthcap.predict.pipeline.LookbackStream`, which advances the f windows in
flight together with its own cells, vs the same windows advanced by torch's ``nn.LSTM``: the
"nn.LSTM step" baseline), each CPU speed option of :mod:`synthcap.predict.speed` against the plain
eager nets, and the whole streaming pipeline with a per-part split, plain (default threads,
eager), with 1 thread, with the fastest setting found, and with that setting plus the IMU
branch (solve + IMU LSTM, and the vision LSTM's hidden-state terms) in a worker thread beside
the PVH and the convnet (at the best thread
count and at 1 intra-op thread per branch), and that plus the opt-in (output-changing)
:data:`~synthcap.predict.speed.LOSSY_OPTIONS` (int8 LSTM cells, bf16 convnet); then
:meth:`~synthcap.predict.pipeline.PosePipeline.stream` with the convnet and the vision LSTM in a
second process (:class:`~synthcap.predict.vision_process.VisionProcess`), with the fastest
same-outputs option and with the lossy ones, with the IMU branch in this process or in the worker; frames/s against the paper's 25 fps, and the
largest output difference of each variant from the plain nets.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from synthcap.data.hdf5_take import read_take, write_take
from synthcap.data.synthesis import TakeSpec, TakeSynthesizer
from synthcap.models import DenseFusion, JointLSTM, PVHNet, model_preset
from synthcap.solve.take_solve import solve_take
from synthcap.predict.pipeline import LookbackStream, PipelineCheckpoints, PipelineNets, PosePipeline
from synthcap.predict.speed import LOSSY_OPTIONS, SPEED_OPTIONS, speed_up
from synthcap.predict.vision_process import VisionProcess, parts_left_here

WARMUP = 3


def bench_take(folder: Path, frames: int, name: str = "bench.h5") -> Path:
    """A short take rendered for the benchmark (the default dataset's image size and rig)."""
    spec = TakeSpec("bench", "procedural:walk?seconds=4&seed=1", seed=1, rig="totalcapture", width=480, height_px=270,
                    frames=(0, frames), imu_preset="xsens", detector="openpose_like", semantic_mode="groups",
                    occlusion="labels")
    path = folder / name
    with TakeSynthesizer(spec) as synth:
        write_take(path, synth)
    return path


def paper_nets(size: str, channels: int, imu_dim: int) -> PipelineNets:
    torch.manual_seed(0)
    pvh = PVHNet(dataclasses.replace(model_preset(size, "pvh_net"), in_channels=channels))
    vision = JointLSTM(dataclasses.replace(model_preset(size, "temporal"), input_dim=51))
    imu = JointLSTM(dataclasses.replace(model_preset(size, "temporal"), input_dim=imu_dim))
    fusion = DenseFusion(model_preset(size, "fusion"))
    return PipelineNets(*(m.eval() for m in (pvh, vision, imu, fusion)), joint_set="tc17", channels="all",
                        imu_input="solved", lookback=5)


def stream(pipeline: PosePipeline, take) -> tuple[dict[str, float], float, list[dict]]:
    """Seconds per frame of each part and in total (after the warm-up frames), and the outputs."""
    pipeline.reset()
    pipeline.start(take)
    outputs = []
    for t in range(take.num_frames):
        if t == WARMUP:
            pipeline.timings = {}
            start = time.perf_counter()
        outputs.append(pipeline.step(take.sample(t)))
    total = time.perf_counter() - start
    n = take.num_frames - WARMUP
    per = {k: v / n for k, v in pipeline.timings.items()}
    pipeline.timings = None
    return per, total / n, outputs


class TorchLstmStream(LookbackStream):
    """The baseline of :class:`LookbackStream`'s own cells: the same f windows in flight
    advanced by one call of torch's ``nn.LSTM`` per frame (oneDNN on the CPU)."""

    def push(self, x: torch.Tensor) -> torch.Tensor:
        cfg = self.lstm.config
        zero = x.new_zeros(cfg.layers, 1, cfg.hidden)
        h, c = (zero, zero) if self.state is None else (torch.cat([self.state[0], zero], 1), torch.cat([self.state[1], zero], 1))
        n = h.shape[1]
        out, (h, c) = self.lstm.lstm(x.reshape(1, 1, -1).expand(n, 1, -1).contiguous(), (h, c))
        self.state = (h[:, 1:], c[:, 1:]) if n == self.f else (h, c)
        return self.lstm.readout(out[0, -1]).view(cfg.joints, 3)


def networks_only(nets: PipelineNets, volumes: torch.Tensor, imu: torch.Tensor, incremental: bool = True,
                  stream_type: type = LookbackStream) -> tuple[float, torch.Tensor]:
    """Seconds per frame of convnet + both LSTMs over their look-back windows + dense fusion
    on precomputed inputs, and the fused outputs. ``incremental``: the windows in flight
    advanced together (``stream_type``: the pipeline's :class:`LookbackStream` or the
    :class:`TorchLstmStream` baseline); otherwise every window recomputed from its f frames."""
    f, outs, vision_frames = nets.lookback, [], []
    streams = (stream_type(nets.lstm_vision, f), stream_type(nets.lstm_imu, f))
    with torch.inference_mode():
        for t in range(len(volumes)):
            if t == WARMUP:
                start = time.perf_counter()
            joints = nets.pvh_net(volumes[t : t + 1])
            if incremental:
                v, i = streams[0].push(joints.flatten())[None], streams[1].push(imu[t])[None]
            else:
                vision_frames = (vision_frames + [joints.flatten(1)])[-f:]
                v = nets.lstm_vision(torch.stack(vision_frames, 1))
                i = nets.lstm_imu(imu[None, max(0, t - f + 1) : t + 1])
            outs.append(nets.fusion(v, i))
    return (time.perf_counter() - start) / (len(volumes) - WARMUP), torch.cat(outs)


def _fps(seconds: float) -> str:
    return f"{1.0 / seconds:7.1f} frames/s ({1000 * seconds:6.1f} ms; {25 * seconds:5.2f}x the 25 fps budget)"


def _threads(n: int) -> int:
    torch.set_num_threads(n)
    return n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--take", type=Path, default=None, help="the take file to stream; rendered there first if missing "
                    "(default: rendered into a temporary folder)")
    args = ap.parse_args()
    default_threads = torch.get_num_threads()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.take if args.take is not None and args.take.is_file() else bench_take(
            args.take.parent if args.take is not None else Path(tmp), args.frames, args.take.name if args.take else "bench.h5")
        take = read_take(path)
    channels = 1 + len(take.info.semantic_channels)
    print(f"CPU: {default_threads} threads by default; take {take.info.name}: {take.num_frames} frames, {take.info.num_views} "
          f"views {take.info.cameras[0].width}x{take.info.cameras[0].height}, {channels} PVH channels; "
          f"{WARMUP} warm-up frames not timed")
    nets = paper_nets("paper", channels, 63)
    pipeline = PosePipeline(PipelineCheckpoints(), nets)
    hull = pipeline.hull_for(take.info)
    with torch.inference_mode():
        volumes = torch.stack([hull(take.mattes[t], take.semantic[t])[0] for t in range(take.num_frames)])
    imu = torch.from_numpy(solve_take(take).reshape(take.num_frames, -1).astype(np.float32))

    print("\nnetworks only (convnet + 2 LSTM windows + fusion, precomputed inputs):")
    results = {}
    for threads in sorted({default_threads, 1}, reverse=True):
        _threads(threads)
        for size in ("paper", "small"):
            results[(size, threads, "recomputed")] = networks_only(paper_nets(size, channels, 63), volumes, imu, False)
            results[(size, threads, "nn.LSTM step")] = networks_only(paper_nets(size, channels, 63), volumes, imu,
                                                                     stream_type=TorchLstmStream)
            results[(size, threads, "incremental")] = networks_only(paper_nets(size, channels, 63), volumes, imu)
    base_s, base_out = results[("paper", default_threads, "recomputed")]
    for (size, threads, lstm), (s, out) in results.items():
        diff = f"  max |diff| {float((out - base_out).abs().max()):.1e} m" if size == "paper" else ""
        step = results[(size, threads, "nn.LSTM step")][0]
        cells = f" (x{step / s:4.2f} vs nn.LSTM step)" if lstm == "incremental" else ""
        print(f"  {size:5s} {threads} thread(s), LSTM windows {lstm:12s} {_fps(s)}  x{base_s / s:4.2f}{diff}{cells}")
    best_threads = min((k for k in results if k[0] == "paper" and k[2] == "incremental"), key=lambda k: results[k][0])[1]
    _threads(best_threads)
    print(f"\nCPU speed options on the paper networks ({best_threads} thread(s), incremental LSTMs; "
          "vs the plain eager nets in the same setting):")
    ref_s, ref_out = networks_only(nets, volumes, imu)
    print(f"  {'(plain eager nets)':22s} {_fps(ref_s)}")
    timed = {}
    for name in SPEED_OPTIONS:
        s, out = networks_only(speed_up(nets, (name,)), volumes, imu)
        timed[name] = s
        print(f"  {name:22s} {_fps(s)}  x{ref_s / s:4.2f}  max |diff| {float((out - ref_out).abs().max()):.1e} m")
    best = min(timed, key=timed.get) if min(timed.values()) < ref_s else None
    for name in LOSSY_OPTIONS:
        s, out = networks_only(speed_up(nets, (name,)), volumes, imu)
        print(f"  {name:22s} {_fps(s)}  x{ref_s / s:4.2f}  max |diff| {float((out - ref_out).abs().max()):.1e} m "
              "(opt-in: changes the outputs)")

    print("\nend to end, streaming step() (PVH from mattes + semantic, full IMU solve, networks):")
    fastest = (best,) if best else ()
    # convnet_bf16 brings its own convnet layout: with it, only the trace options combine
    lossy = tuple(o for o in fastest if o in ("jit_freeze", "optimize_for_inference")) + LOSSY_OPTIONS
    reference = None
    for label, threads, options, parallel in (("plain", default_threads, (), False), ("1 thread", 1, (), False),
                                              ("fastest", best_threads, fastest, False),
                                              ("+parallel", best_threads, fastest, True),
                                              ("+parallel", 1, fastest, True),
                                              ("+lossy", best_threads, lossy, True)):
        _threads(threads)
        fast = PosePipeline(PipelineCheckpoints(), speed_up(nets, options) if options else nets)
        fast.parallel = parallel
        per, total, outputs = stream(fast, take)
        reference = reference or outputs
        branches = "IMU branch in a worker thread" if parallel else "sequential"
        print(f"  {label:9s} ({threads} thread(s), {', '.join(options) or 'eager nets'}, {branches}) {_fps(total)}"
              f"  max |diff| {_max_diff(outputs, reference):.1e} m")
        print("      per part: " + ", ".join(f"{k} {1000 * v:.1f} ms" for k, v in per.items()))
    print("\nend to end, stream() with the convnet and the vision LSTM in a second process (1 thread in each; a "
          "warm-up pass, then the take timed whole):")
    for label, options, imu in (("2 processes", fastest, False), ("+lossy", lossy, False),
                                ("+IMU there", fastest, True), ("+lossy", lossy, True)):
        total, outputs = two_processes(nets, options, take, imu)
        where = "IMU branch in the worker" if imu else "IMU branch here"
        print(f"  {label:11s} ({', '.join(options) or 'eager nets'}; {where}) {_fps(total)}  max |diff| "
              f"{_max_diff(outputs, reference):.1e} m")
    _threads(default_threads)


def two_processes(nets: PipelineNets, options: tuple[str, ...], take, imu: bool) -> tuple[float, list[dict]]:
    """Seconds per frame of :meth:`PosePipeline.stream` with a :class:`VisionProcess`
    (1 torch thread per process; ``imu``: the IMU branch runs in it too), and the outputs."""
    _threads(1)
    pipeline = PosePipeline(PipelineCheckpoints(), speed_up(nets, options, parts_left_here(imu)))
    with VisionProcess(nets, options, threads=1, imu=imu) as worker:
        pipeline.vision_process = worker
        list(pipeline.stream(take))
        start = time.perf_counter()
        outputs = list(pipeline.stream(take))
        return (time.perf_counter() - start) / take.num_frames, outputs


def _max_diff(outputs: list[dict], reference: list[dict]) -> float:
    """Largest difference of any row's joints from the reference stream's."""
    return max(float(np.abs(o[r] - ref[r]).max()) for o, ref in zip(outputs, reference) for r in o)


if __name__ == "__main__":
    main()
