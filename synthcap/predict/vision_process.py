"""The vision networks (PVH convnet + vision LSTM) in a second process: two-process streaming.

:meth:`~synthcap.predict.pipeline.PosePipeline.stream` with a :class:`VisionProcess` splits
each frame's work in two halves that overlap across frames: the worker runs the convnet and
the vision LSTM of frame t while this process computes frame t's IMU branch (solve + IMU LSTM)
and frame t + 1's PVH; the fusion of a frame runs here once both halves are in. A frame then costs
the slower half instead of the sum (measured by ``scripts/bench_infer.py``: on a 2-core CPU
the two halves of the ``paper`` config are about 37-40 ms each and do not slow each other
down), at the price of one frame of latency. The worker runs the same modules on the same
volumes in the same order, so the numbers are :meth:`~synthcap.predict.pipeline.PosePipeline.step`'s
(float tolerance); threads could not give this, as the PVH and the solve hold Python's lock for
much of their time.

The worker is a spawned process (not forked: OpenMP thread pools do not survive a fork) that
rebuilds the two networks from their configs and weights, applies the speed options itself
(traced or quantised modules cannot be pickled) and answers one message per frame through a
pipe. Volumes travel as float32 arrays (C x 30^3: 0.6 MB per frame). A worker that fails
sends its traceback and exits; the next :meth:`receive` or :meth:`send` raises it. One that
dies otherwise is detected (its exit code in the error).
"""

from __future__ import annotations

import multiprocessing
import traceback
from typing import Sequence

import numpy as np
import torch

from synthcap.errors import ConfigError, InputFormatError
from synthcap.models import JointLSTM, PVHNet
from synthcap.predict.pipeline import PVH, PVH_LSTM, ImuBranch, LookbackStream, PipelineNets
from synthcap.predict.speed import NET_PARTS, check_speed_options, speed_up

# Seconds between liveness checks while waiting for the worker.
POLL_S = 1.0


def worker_parts(imu: bool) -> tuple[str, ...]:
    """The pipeline nets a :class:`VisionProcess` runs (``imu``: the IMU LSTM too)."""
    return ("pvh_net", "lstm_vision") + (("lstm_imu",) if imu else ())


def parts_left_here(imu: bool) -> tuple[str, ...]:
    """The pipeline nets the main process still runs beside a :class:`VisionProcess`: the ones
    to give :func:`~synthcap.predict.speed.speed_up` there (the worker applies its own).

    Args:
        imu: the worker runs the IMU LSTM too (``--imu-in-worker``).

    Returns:
        :data:`~synthcap.predict.speed.NET_PARTS` names not run by the worker.
    """
    return tuple(k for k in NET_PARTS if k not in worker_parts(imu))


def _rebuild(net: torch.nn.Module | None):
    """What rebuilds ``net`` in another process: its class, config and weights (not the
    checkpoint dict a loaded net carries)."""
    if net is None:
        return None
    if type(net) not in (PVHNet, JointLSTM):
        raise ConfigError(f"the vision process rebuilds plain synthcap networks, got a {type(net).__name__}: apply "
                          "speed options through VisionProcess(speed=...), not before")
    return type(net), net.config, {k: v.detach().cpu() for k, v in net.state_dict().items()}


def _built(recipe):
    if recipe is None:
        return None
    cls, config, weights = recipe
    net = cls(config)
    net.load_state_dict(weights)
    return net.eval()


def _serve(conn, recipes: dict, meta: dict, speed: tuple[str, ...], threads: int) -> None:
    """The worker's loop: ``("frame", volume, imu)`` -> ``("rows", {row: joints})``;
    ``("reset", solve_args)`` starts a new take; ``("stop",)`` ends."""
    try:
        torch.set_num_threads(threads)
        nets = PipelineNets(**{k: _built(r) for k, r in recipes.items()}, **meta)
        nets = speed_up(nets, speed) if speed else nets

        def new_take(solve_args):
            vision = None if nets.lstm_vision is None else LookbackStream(nets.lstm_vision, nets.lookback)
            return vision, ImuBranch.for_take(solve_args, nets)

        vision, imu = new_take(None)
        conn.send(("ready",))
        with torch.inference_mode():
            while True:
                message = conn.recv()
                if message[0] == "stop":
                    return
                if message[0] == "reset":
                    vision, imu = new_take(message[1])
                    continue
                _, volume, readings = message
                joints = nets.pvh_net(torch.from_numpy(volume)[None])
                rows = {PVH: joints[0]}
                if vision is not None:
                    rows[PVH_LSTM] = vision.push(joints.flatten())
                if readings is not None:
                    rows.update(imu.push(*readings))
                conn.send(("rows", {k: v.numpy() for k, v in rows.items()}))
    except Exception:  # everything goes back to the main process, which raises it
        conn.send(("error", traceback.format_exc()))
    finally:
        conn.close()


class VisionProcess:
    """A worker process running a pipeline's convnet and vision LSTM and, with ``imu``, its
    IMU branch too (the solve and the IMU LSTM: the faster split when the networks are made
    cheap by the lossy speed options, so that the PVH is most of this process's half).

    ``nets``: the pipeline's plain nets, as loaded; ``speed``: :mod:`synthcap.predict.speed`
    options the worker applies; ``threads``: its torch intra-op threads. Use as a context
    manager, or :meth:`close` it."""

    def __init__(self, nets, speed: Sequence[str] = (), threads: int = 1, imu: bool = False):
        if nets.pvh_net is None:
            raise ConfigError("the vision process runs the PVH convnet: these nets have none")
        recipes = {k: _rebuild(getattr(nets, k)) for k in worker_parts(imu)}
        device = next(nets.pvh_net.parameters()).device
        if device.type != "cpu":
            raise ConfigError(f"the vision process is for CPU inference (the networks are on {device})")
        check_speed_options(nets, speed, worker_parts(imu))  # here, before a worker starts to fail
        meta = {k: getattr(nets, k) for k in ("joint_set", "channels", "imu_input", "lookback")}
        self.runs_imu = imu
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=_serve, name="synthcap-vision", daemon=True,
                                    args=(child, recipes, meta, tuple(speed), threads))
        self._process.start()
        child.close()
        self.pending = 0  # frames sent and not yet received
        cfg = nets.pvh_net.config
        self.volume_shape = (cfg.in_channels,) + (cfg.grid,) * 3
        self._expect("ready")

    def reset(self, solve_args: tuple | None = None) -> None:
        """Start a new take: the LSTMs' windows restart and, with ``imu``, the take's solve is
        built from ``solve_args`` (:class:`~synthcap.solve.take_solve.TakeSolveStream`'s
        arguments; None: no solve). Answers to frames still in flight, from a stream left
        unfinished, are dropped."""
        while self.pending:
            self.receive()
        self._conn.send(("reset", solve_args if self.runs_imu else None))

    def send(self, volume: torch.Tensor, readings: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        """Queue one frame for the worker.

        Args:
            volume: ``(C, G, G, G)`` PVH occupancy in [0, 1] (the convnet's channels).
            readings: with ``imu``, the frame's ``(orientation (13, 4) wxyz, acceleration
                (13, 3) m/s^2 sensor frame, valid (13,) bool)``; None otherwise.

        Raises:
            InputFormatError: a volume of another shape.
            ConfigError: no ``readings`` when the worker runs the IMU branch.
        """
        if tuple(volume.shape) != self.volume_shape:
            raise InputFormatError(f"vision process: expected a {self.volume_shape} volume (the convnet's channels and "
                                   f"grid), got {tuple(volume.shape)}")
        if self.runs_imu and readings is None:
            raise ConfigError("vision process: it runs the IMU branch, send() needs the frame's IMU readings")
        try:
            self._conn.send(("frame", np.ascontiguousarray(volume.detach().cpu().numpy(), np.float32),
                             readings if self.runs_imu else None))
        except (BrokenPipeError, ConnectionResetError):
            raise self._gone("sending it a frame") from None
        self.pending += 1

    def receive(self) -> dict[str, torch.Tensor]:
        """The oldest frame in flight's rows -> joints ``(J, 3)``: ``PVH``, ``PVH-LSTM`` (with a
        vision LSTM) and, with ``imu``, ``Solved IMU`` / ``IMU-LSTM`` as far as the take has them."""
        _, rows = self._expect("rows")
        self.pending -= 1
        return {k: torch.from_numpy(v) for k, v in rows.items()}

    def _expect(self, kind: str) -> tuple:
        while not self._conn.poll(POLL_S):
            if not self._process.is_alive():
                raise self._gone(f"waiting for {kind!r}")
        try:
            message = self._conn.recv()
        except EOFError:
            raise self._gone(f"waiting for {kind!r}") from None
        if message[0] == "error":
            self.close()
            raise RuntimeError(f"the vision worker process failed:\n{message[1]}")
        return message

    def _gone(self, doing: str) -> RuntimeError:
        """The error for a worker found gone while ``doing``: its own traceback when it sent
        one before exiting (a failure on a frame still in flight), else how it ended."""
        try:
            message = self._conn.recv() if self._conn.poll() else None
        except (EOFError, OSError):
            message = None
        if message is not None and message[0] == "error":
            self.close()
            return RuntimeError(f"the vision worker process failed:\n{message[1]}")
        self._process.join(1)
        code = self._process.exitcode
        how = ("closed its pipe" if code is None else "was killed" if code < 0 else f"exited (code {code})")
        return RuntimeError(f"the vision worker process {how} while this process was {doing}")

    def close(self) -> None:
        """Stop the worker (idempotent)."""
        if self._process.is_alive():
            try:
                self._conn.send(("stop",))
            except (BrokenPipeError, OSError):
                pass
            self._process.join(5)
            if self._process.is_alive():
                self._process.terminate()
                self._process.join()
        self._conn.close()

    def __enter__(self) -> "VisionProcess":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
