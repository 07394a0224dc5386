"""Steps/s of synthcap/MocapReplay-v0 beside the bare TakeSynthesizer.sample rate (same take settings, same run).

Measures, on one take of the default procedural walk at the env's default size (160 x 90,
8 views, ``groups`` semantic channels, 13 IMUs with the ``xsens`` preset):

1. ``TakeSynthesizer.sample(t)`` alone (the baseline: rendering + vision + IMU lookup);
2. one env made with ``gymnasium.make``, ``step()`` with a zero action;
3. ``AsyncVectorEnv`` with 2 workers (env steps/s summed over workers; the workers share
   the machine's cores with each other).

Take builds (``reset``, about 1-4 s each) are excluded. The three are timed in interleaved
rounds and the median round is reported, so load from other processes hits them alike.

    MUJOCO_GL=egl .venv/bin/python scripts/bench_env.py [--rounds 5 --steps 40] [--width 160 --height 90]
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Callable

os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium  # noqa: E402
import numpy as np  # noqa: E402

from synthcap.synth.synthesis import TakeSpec, TakeSynthesizer  # noqa: E402
from synthcap.envs import ENV_ID, register_envs  # noqa: E402
from synthcap.host import describe, load_line  # noqa: E402

MOTION = "procedural:walk?seconds=10&seed=0"  # 600 frames: rounds x steps must stay below


def timed(fn: Callable[[], None], steps: int) -> float:
    start = time.perf_counter()
    for _ in range(steps):
        fn()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=40, help="steps per round and contender (default 40)")
    parser.add_argument("--width", type=int, default=160)
    parser.add_argument("--height", type=int, default=90)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    print(describe())
    if (args.rounds * args.steps + 2) >= 600:
        parser.error("rounds x steps must stay below the 600 frames of the benchmark motion")
    register_envs()
    kwargs = dict(motions=(MOTION,), width=args.width, height=args.height)

    env = gymnasium.make(ENV_ID, **kwargs)
    _, info = env.reset(seed=0)
    spec = TakeSpec.from_dict(info["take"])
    synth = TakeSynthesizer(spec)  # the env's take, built afresh: the bare code path
    # "spawn": this process has rendered already; forked workers cannot reuse its EGL state.
    venv = gymnasium.make_vec(ENV_ID, num_envs=args.workers, vectorization_mode="async",
                              vector_kwargs={"context": "spawn"}, **kwargs)
    venv.reset(seed=0)
    action = np.zeros(env.action_space.shape, np.float32)
    actions = np.zeros(venv.action_space.shape, np.float32)
    frame = iter(range(1, 600))
    for warm in (lambda: synth.sample(0), lambda: env.step(action), lambda: venv.step(actions)):
        warm()

    rates: dict[str, list[float]] = {"sample": [], "env": [], "vector": []}
    for _ in range(args.rounds):
        rates["sample"].append(timed(lambda: synth.sample(next(frame)), args.steps))
        rates["env"].append(timed(lambda: env.step(action), args.steps))
        rates["vector"].append(args.workers * timed(lambda: venv.step(actions), args.steps))
    synth.close()
    env.close()
    venv.close()

    median = {k: float(np.median(v)) for k, v in rates.items()}
    base = median["sample"]
    print(f"take: {spec.motion}, {args.width}x{args.height}, rig {spec.rig}, imu {spec.imu_preset}, "
          f"semantic {spec.semantic_mode}; median of {args.rounds} interleaved rounds of {args.steps} steps, "
          f"{os.cpu_count()} CPUs")
    print(f"TakeSynthesizer.sample (baseline): {base:7.1f} frames/s")
    print(f"env.step, 1 env                  : {median['env']:7.1f} steps/s  ({median['env'] / base:.2f}x baseline)")
    print(f"AsyncVectorEnv, {args.workers} workers        : {median['vector']:7.1f} steps/s  "
          f"({median['vector'] / base:.2f}x baseline)")
    print(load_line())


if __name__ == "__main__":
    main()
