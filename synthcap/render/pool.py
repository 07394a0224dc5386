"""Render many frames on several CPU cores: worker processes, each with its own
:class:`~synthcap.render.renderer.MultiViewRenderer` (own GL context), fed joint states.

Workers are started with the ``spawn`` method (a GL context must never be inherited
through ``fork``) and live until :meth:`RenderPool.close`. Images come back through
shared memory (a ring of frame slots), not pickled, so the transfer costs one memcpy per
frame. Frames are yielded in order.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import shared_memory
from typing import Iterator, Sequence

import mujoco
import numpy as np

from synthcap.cameras.model import Camera
from synthcap.errors import ConfigError
from synthcap.render.renderer import DEFAULT_CHANNELS, MultiViewRenderer, RenderConfig, check_channels

DEFAULT_WORKERS = 2
SLOTS_PER_WORKER = 3
# llvmpipe (Mesa's CPU rasteriser) threads per worker: the workers already fill the cores.
LLVMPIPE_THREADS_PER_WORKER = "1"


@dataclass(frozen=True)
class RenderJob:
    """Everything a worker needs to build its renderer (all picklable)."""

    model: mujoco.MjModel
    cameras: tuple[Camera, ...]
    geom_labels: np.ndarray
    config: RenderConfig
    shm_name: str
    slots: int


def _layout(views: int, config: RenderConfig) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Shape and dtype of every channel of one frame slot."""
    H, W = config.height, config.width
    return {
        "matte": ((views, H, W), np.dtype(np.float32)),
        "labels": ((views, H, W), np.dtype(np.uint8)),
        "rgb": ((views, H, W, 3), np.dtype(np.uint8)),
        "depth": ((views, H, W), np.dtype(np.float32)),
        "foreground_pixels": ((views,), np.dtype(np.int64)),
        "visible": ((views,), np.dtype(np.bool_)),
    }


def _slot_views(buf: memoryview, views: int, config: RenderConfig, slots: int) -> list[dict[str, np.ndarray]]:
    """Numpy views of every slot's channels inside the shared buffer."""
    layout = _layout(views, config)
    slot_bytes = sum(int(np.prod(shape)) * dt.itemsize for shape, dt in layout.values())
    out = []
    for k in range(slots):
        offset, arrays = k * slot_bytes, {}
        for name, (shape, dt) in layout.items():
            arrays[name] = np.ndarray(shape, dt, buffer=buf, offset=offset)
            offset += int(np.prod(shape)) * dt.itemsize
        out.append(arrays)
    return out


def slot_bytes(views: int, config: RenderConfig) -> int:
    """Bytes of shared memory one frame slot takes.

    Args:
        views: number of cameras ``V``.
        config: the output size.

    Returns:
        The size of every channel of one ``V``-view frame (matte, labels, RGB, depth,
        foreground pixels, visible), in bytes.
    """
    return sum(int(np.prod(shape)) * dt.itemsize for shape, dt in _layout(views, config).values())


class _Worker:
    def __init__(self, job: RenderJob):
        self.renderer = MultiViewRenderer(job.model, job.cameras, job.geom_labels, job.config)
        self.data = mujoco.MjData(job.model)
        self.shm = shared_memory.SharedMemory(name=job.shm_name)
        self.slots = _slot_views(self.shm.buf, len(job.cameras), job.config, job.slots)


_worker: _Worker | None = None
_start_error = ""


def _init_worker(job: RenderJob) -> None:
    # An exception escaping a Pool initializer makes the pool respawn workers forever;
    # keep it and report it from the first task instead.
    global _worker, _start_error
    try:
        _worker = _Worker(job)
    except Exception as exc:  # noqa: BLE001
        _start_error = f"{type(exc).__name__}: {exc}"


def _render_task(task: tuple[np.ndarray, int, tuple[str, ...]]) -> int:
    qpos, slot, channels = task
    w = _worker
    if w is None:
        raise RuntimeError(f"render worker could not start: {_start_error}")
    w.data.qpos[:] = qpos
    mujoco.mj_kinematics(w.renderer.model, w.data)
    for name, image in w.renderer.render(w.data, channels).items():
        w.slots[slot][name][...] = image
    return slot


def _plates_task(_: object) -> np.ndarray:
    w = _worker
    if w is None:
        raise RuntimeError(f"render worker could not start: {_start_error}")
    mujoco.mj_kinematics(w.renderer.model, w.data)
    return w.renderer.clean_plates(w.data)


@contextmanager
def _environment(**values: str) -> Iterator[None]:
    old = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class RenderPool:
    """``workers`` processes rendering frames given as ``qpos`` rows (``(T, nq)``).

    Use as a context manager or call :meth:`close`.

    Args:
        model: the compiled scene (:func:`~synthcap.render.scene.build_scene`).
        cameras: its calibrated cameras (rescaled to ``config``'s size by each worker).
        geom_labels: ``(ngeom,)`` part label per geom (0 = not the humanoid).
        config: output size, supersampling, distortion.
        workers: processes (``>= 1``), each with its own GL context.

    Raises:
        ConfigError: ``workers < 1``.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        cameras: Sequence[Camera],
        geom_labels: np.ndarray,
        config: RenderConfig = RenderConfig(),
        workers: int = DEFAULT_WORKERS,
    ):
        if workers < 1:
            raise ConfigError(f"workers must be >= 1, got {workers}")
        self.nq = model.nq
        self.num_slots = SLOTS_PER_WORKER * workers
        views = len(cameras)
        self._shm = shared_memory.SharedMemory(create=True, size=slot_bytes(views, config) * self.num_slots)
        self._slots = _slot_views(self._shm.buf, views, config, self.num_slots)
        job = RenderJob(model, tuple(cameras), np.asarray(geom_labels), config, self._shm.name, self.num_slots)
        with _environment(LP_NUM_THREADS=LLVMPIPE_THREADS_PER_WORKER, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl")):
            self._pool = mp.get_context("spawn").Pool(workers, initializer=_init_worker, initargs=(job,))

    def render(
        self, qpos: np.ndarray, channels: Sequence[str] = DEFAULT_CHANNELS, copy: bool = True
    ) -> Iterator[dict[str, np.ndarray]]:
        """Render the frames of ``qpos``, in order.

        Args:
            qpos: ``(T, nq)`` joint states of the pool's model (root position in m, wxyz
                quaternions, as MuJoCo's qpos).
            channels: the channels to render (:data:`~synthcap.render.renderer.CHANNELS`).
            copy: yield copies; with False the yielded arrays are views into shared memory that
                stay valid only until the next frame is requested.

        Yields:
            Per frame, the :meth:`MultiViewRenderer.render` dict: the channels asked for plus
            ``foreground_pixels (V,)`` and ``visible (V,)``.

        Raises:
            ConfigError: ``qpos`` is not ``(T, nq)`` or a channel is unknown.
            RuntimeError: a worker could not start (the message says why).
        """
        qpos = np.asarray(qpos, dtype=np.float64)
        if qpos.ndim != 2 or qpos.shape[1] != self.nq:
            raise ConfigError(f"qpos must have shape (T, {self.nq}), got {qpos.shape}")
        check_channels(channels)
        names = [c for c in channels] + ["foreground_pixels", "visible"]
        pending: deque = deque()
        free = deque(range(self.num_slots))
        next_frame = 0
        while next_frame < len(qpos) or pending:
            # Keep one slot back for the frame the caller holds.
            while next_frame < len(qpos) and len(free) > 1:
                slot = free.popleft()
                pending.append(self._pool.apply_async(_render_task, ((qpos[next_frame], slot, tuple(channels)),)))
                next_frame += 1
            slot = pending.popleft().get()
            frame = {n: self._slots[slot][n] for n in names}
            yield {n: a.copy() for n, a in frame.items()} if copy else frame
            free.append(slot)

    def clean_plates(self) -> np.ndarray:
        """``(V, H, W, 3)`` uint8 RGB clean plates (see :meth:`MultiViewRenderer.clean_plates`)."""
        return self._pool.apply(_plates_task, (None,))

    def close(self) -> None:
        """Stop the workers and free the shared memory (idempotent)."""
        if getattr(self, "_pool", None) is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None
        if getattr(self, "_shm", None) is not None:
            self._slots = []
            self._shm.close()
            self._shm.unlink()
            self._shm = None

    def __enter__(self) -> "RenderPool":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
