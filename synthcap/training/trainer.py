"""The generic training loop of every stage: RMSprop (or Adam), seeded, resumable, TensorBoard, DDP.

Batches: a :class:`~torch.utils.data.DistributedSampler` (one replica without DDP) gives each
epoch's seeded order; it is cut into per-process batches read whole (``dataset[list]``), so
``world`` processes with batch ``b`` see exactly the samples one process sees with batch
``world * b``. Resuming (only a checkpoint of the same config and upstream checkpoints,
:mod:`synthcap.training.provenance`) restores parameters, optimiser, step, epoch and position in the
epoch, and every RNG (torch CPU / CUDA and the augmentation generator): a resumed run gives
the same parameters as an uninterrupted one.

Checkpoints (``<out_dir>/checkpoints/step_<n>.pt`` and ``last.pt``, written atomically by
rank 0) hold the stage config, the resolved model config (:func:`synthcap.models.checkpoint.load_model`
rebuilds the net from it), the code version (``git describe``, else the package version)
and the metrics. DDP: run under ``torchrun``; ``nccl`` on CUDA, ``gloo`` on CPU.
"""

from __future__ import annotations

import gc
import importlib.metadata
import os
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data import DataLoader, Dataset, DistributedSampler
from tqdm import tqdm

from synthcap.atomic_write import write_atomic
from synthcap.errors import ConfigError
from synthcap.models.config import OptimConfig, StageConfig
from synthcap.training.provenance import StaleCheckpointError, changes_since, weights_digest
from synthcap.vision.voxel_grid import describe_grid, same_grid

# forward(model, batch on device, augmentation generator or None) -> (prediction, target, valid)
Forward = Callable[[nn.Module, dict, "torch.Generator | None"], tuple[torch.Tensor, torch.Tensor, torch.Tensor]]


@dataclass
class Task:
    """What a stage trains: the module, its data and how a batch becomes (prediction, target, valid).
    ``model_meta`` (kind + resolved config) goes into checkpoints to rebuild the module;
    ``upstream`` (``[inputs]`` name -> weights digest of the checkpoints the task read) too."""

    model: nn.Module
    train: Dataset
    forward: Forward
    model_meta: dict[str, Any]
    val: Dataset | None = None
    upstream: dict[str, str] = field(default_factory=dict)


@dataclass
class Placement:
    """Process placement: rank, world size, device."""

    rank: int = 0
    world: int = 1
    device: torch.device = field(default_factory=lambda: torch.device("cpu"))

    @property
    def main(self) -> bool:
        """True on rank 0 (the process that saves, logs and shows progress)."""
        return self.rank == 0


def placement(device: str = "auto") -> Placement:
    """This process's placement, from the torchrun environment (``RANK``, ``WORLD_SIZE``,
    ``LOCAL_RANK``); starts the process group (nccl on CUDA, else gloo) when there are several.

    Args:
        device: ``"auto"`` (CUDA when present), ``"cpu"`` or ``"cuda"``.

    Returns:
        The :class:`Placement` (CUDA device ``cuda:LOCAL_RANK``).

    Raises:
        ConfigError: ``"cuda"`` asked for without CUDA.
    """
    cuda = torch.cuda.is_available() if device == "auto" else device.startswith("cuda")
    if cuda and not torch.cuda.is_available():
        raise ConfigError("device 'cuda' asked for but CUDA is not available")
    world, rank = int(os.environ.get("WORLD_SIZE", 1)), int(os.environ.get("RANK", 0))
    local = int(os.environ.get("LOCAL_RANK", 0))
    dev = torch.device(f"cuda:{local}") if cuda else torch.device("cpu")
    if cuda:
        torch.cuda.set_device(dev)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if cuda else "gloo", rank=rank, world_size=world)
    return Placement(rank, world, dev)


def fit_and_finish(trainer: "Trainer", steps: int | None = None) -> dict[str, float]:
    """``trainer.fit(steps)``; under DDP then the teardown in the order gloo needs: a barrier
    (rank 0 may still be saving), the DDP wrapper (which holds the process group) freed, then
    the process group destroyed. A process group left to interpreter shutdown, or destroyed
    under a peer mid-write, aborted a rank now and then ("terminate called without an active
    exception").

    Args:
        trainer: the stage's trainer.
        steps: train until this many optimiser steps in total (None: ``optim.steps``).

    Returns:
        The final metrics (:meth:`Trainer.fit`).
    """
    where = trainer.where
    try:
        metrics = trainer.fit(steps)
        if where.world > 1:
            dist.barrier()
        return metrics
    finally:
        if where.world > 1 and dist.is_initialized():
            trainer.model = trainer.module
            gc.collect()
            dist.destroy_process_group()


def lr_factor(step: int, decay_from: float, total: int) -> float:
    """The learning-rate multiplier of one optimiser step.

    Args:
        step: the optimiser step, 0-based.
        decay_from: the fraction of ``total`` where the linear decay starts (>= 1: never).
        total: the steps of the run.

    Returns:
        1 before ``decay_from * total``, then ``(total - step) / (total - decay_from * total)``
        (falling linearly towards 0 at ``total``; 0 past it); always 1 for ``decay_from >= 1``.
    """
    start = decay_from * total
    if decay_from >= 1.0 or step < start:
        return 1.0
    return max(0.0, (total - step) / (total - start))


def make_optimizer(params: list[nn.Parameter], o: OptimConfig) -> torch.optim.Optimizer:
    """The ``[optim]`` optimiser (``o``: Adam or RMSprop, lr, eps, weight decay, ...) over ``params``."""
    if o.optimizer == "adam":
        return torch.optim.Adam(params, lr=o.lr, eps=o.eps, weight_decay=o.weight_decay)
    return torch.optim.RMSprop(params, lr=o.lr, alpha=o.alpha, eps=o.eps, momentum=o.momentum,
                               weight_decay=o.weight_decay)


def code_version() -> str:
    """``git describe --always --dirty`` of the source tree, else the installed package version."""
    try:
        out = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=5)
        if out.returncode == 0 and out.stdout.strip():
            return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        return importlib.metadata.version("synthcap")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def joint_l2(pred: torch.Tensor, target: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Eq. 1, the training loss.

    Args:
        pred: ``(B, J, 3)`` predicted joints, metres.
        target: ``(B, J, 3)`` target joints, metres.
        valid: ``(B, J)`` 1 / 0 (float), the joints the target has.

    Returns:
        Scalar tensor: the sum over valid joints of the squared distance (m^2), averaged over the batch.
    """
    return ((pred - target).square().sum(-1) * valid).sum(-1).mean()


def mpjpe_mm(pred: torch.Tensor, target: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Mean per-joint position error (mm, scalar tensor) of ``pred`` against ``target`` (both
    ``(B, J, 3)`` metres) over the joints ``valid`` ``(B, J)`` marks."""
    err = (pred - target).norm(dim=-1) * valid
    return 1000.0 * err.sum() / valid.sum().clamp(min=1)


def checkpoint_path(out_dir: str | Path, name: str = "last") -> Path:
    """The checkpoint file ``name`` (``"last"``, ``"step_0001000"``) of the stage folder ``out_dir``:
    ``<out_dir>/checkpoints/<name>.pt``."""
    return Path(out_dir) / "checkpoints" / f"{name}.pt"


def _to(batch: dict, device: torch.device) -> dict:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


def _save(state: dict, path: Path) -> None:
    write_atomic(path, lambda tmp: torch.save(state, tmp))


class Trainer:
    """Runs one stage's :class:`Task` for ``config.optim.steps`` optimiser steps."""

    def __init__(self, config: StageConfig, task: Task, where: Placement | None = None):
        self.config, self.task = config, task
        self.where = where or Placement()
        self.out_dir = Path(config.out_dir)
        o = config.optim
        self.module = task.model.to(self.where.device)
        self.model: nn.Module = self.module
        if self.where.world > 1:
            ids = [self.where.device.index] if self.where.device.type == "cuda" else None
            self.model = nn.parallel.DistributedDataParallel(self.module, device_ids=ids)
        params = [p for p in self.module.parameters() if p.requires_grad]
        self.optimizer = make_optimizer(params, o) if params else None
        self.generator = torch.Generator().manual_seed(config.seed * 1009 + self.where.rank)
        self.sampler = DistributedSampler(task.train, num_replicas=self.where.world, rank=self.where.rank,
                                          shuffle=True, seed=config.seed)
        self.step, self.epoch, self.position = 0, 0, 0
        self.metrics: dict[str, float] = {}

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> dict:
        """The checkpoint dict: stage, config, model metadata, weights and their digest, the
        upstream digests, optimiser, step / epoch / position and the random states."""
        weights = self.module.state_dict()
        return {
            "stage": self.config.stage, "config": self.config.to_dict(), "model_meta": self.task.model_meta,
            "code_version": code_version(), "metrics": dict(self.metrics),
            "model": weights, "weights_digest": weights_digest(weights), "upstream": dict(self.task.upstream),
            "optimizer": None if self.optimizer is None else self.optimizer.state_dict(),
            "step": self.step, "epoch": self.epoch, "position": self.position,
            "rng": {"torch": torch.get_rng_state(), "generator": self.generator.get_state(),
                    "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None},
        }

    def save(self) -> Path | None:
        """Write ``step_<n>.pt`` and ``last.pt`` (rank 0 only); returns the path written."""
        if not self.where.main:
            return None
        state = self.state()
        path = checkpoint_path(self.out_dir, f"step_{self.step:07d}")
        _save(state, path)
        _save(state, checkpoint_path(self.out_dir))
        return path

    def resume(self, path: str | Path | None = None) -> bool:
        """Load ``path`` (default ``last.pt`` in ``out_dir``) if it exists; True if loaded.
        :class:`~synthcap.training.provenance.StaleCheckpointError` (nothing loaded) when the
        checkpoint was trained with another config or on other upstream checkpoints
        (:func:`~synthcap.training.provenance.changes_since`)."""
        path = Path(path) if path else checkpoint_path(self.out_dir)
        if not path.is_file():
            return False
        state = torch.load(path, map_location="cpu", weights_only=False)
        if state.get("stage") != self.config.stage:
            raise ConfigError(f"{path}: checkpoint of stage {state.get('stage')!r}, not {self.config.stage!r}")
        changes = changes_since(state, self.config, self.task.upstream)
        then, now = state["model_meta"].get("grid"), self.task.model_meta.get("grid")
        if then is not None and now is not None and not same_grid(then, now):  # its data regenerated on another grid
            changes = [*changes, f"the data's PVH grid: {describe_grid(then)} then, {describe_grid(now)} now"]
        if changes:
            raise StaleCheckpointError(path, changes)
        self.module.load_state_dict(state["model"])
        if self.optimizer is not None:
            self.optimizer.load_state_dict(state["optimizer"])
        self.step, self.epoch, self.position = state["step"], state["epoch"], state["position"]
        self.metrics = dict(state["metrics"])
        torch.set_rng_state(state["rng"]["torch"])
        self.generator.set_state(state["rng"]["generator"])
        if state["rng"]["cuda"] is not None and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["rng"]["cuda"])
        return True

    # ------------------------------------------------------------------ loop
    def _epoch_batches(self) -> list[list[int]]:
        self.sampler.set_epoch(self.epoch)
        order, b = list(self.sampler), self.config.optim.batch_size
        return [order[i : i + b] for i in range(0, len(order) - b + 1, b)] or [order]

    def _batches(self):
        """Yields batches from the current (epoch, position) on, forever."""
        workers = self.config.data.num_workers
        while True:
            batches = self._epoch_batches()[self.position :]
            loader = DataLoader(self.task.train, sampler=batches, batch_size=None, num_workers=workers,
                                pin_memory=self.where.device.type == "cuda", persistent_workers=False)
            for batch in loader:
                self.position += 1
                yield batch
            self.epoch, self.position = self.epoch + 1, 0

    def train_step(self, batch: dict) -> dict[str, float]:
        """One optimiser step on ``batch`` (the task's tensors, moved to the device).

        Returns:
            ``{"loss": m^2 (Eq. 1), "mpjpe_mm": mm}`` of the batch before the step.
        """
        self.model.train()
        pred, target, valid = self.task.forward(self.model, _to(batch, self.where.device), self.generator)
        loss = joint_l2(pred, target, valid)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if self.config.optim.grad_clip > 0:
            nn.utils.clip_grad_norm_(self.module.parameters(), self.config.optim.grad_clip)
        factor = lr_factor(self.step, self.config.optim.decay_from, self.config.optim.steps)
        for group in self.optimizer.param_groups:
            group["lr"] = group.setdefault("initial_lr", group["lr"]) * factor
        self.optimizer.step()
        self.step += 1
        return {"loss": float(loss.detach()), "mpjpe_mm": float(mpjpe_mm(pred.detach(), target, valid))}

    @torch.no_grad()
    def evaluate(self, dataset: Dataset, batch_size: int = 64) -> float:
        """MPJPE (mm) of the unwrapped module over ``dataset`` (no augmentation), ``batch_size`` items a pass."""
        self.module.eval()
        total, count = 0.0, 0.0
        for start in range(0, len(dataset), batch_size):
            batch = _to(dataset[list(range(start, min(start + batch_size, len(dataset))))], self.where.device)
            pred, target, valid = self.task.forward(self.module, batch, None)
            total += float(((pred - target).norm(dim=-1) * valid).sum())
            count += float(valid.sum())
        return 1000.0 * total / max(count, 1.0)

    def fit(self, steps: int | None = None) -> dict[str, float]:
        """Train until ``steps`` (default ``optim.steps``) optimiser steps in total; returns the metrics."""
        if self.optimizer is None:
            raise ConfigError(f"stage {self.config.stage!r}: the model has no trainable parameters")
        total, log = steps or self.config.optim.steps, self.config.log
        writer = self._writer()
        bar = self._bar(total)
        started, first = time.perf_counter(), self.step
        try:
            batches = self._batches()
            while self.step < total:
                batch = next(batches)
                metrics = self.train_step(batch)
                self.metrics.update({f"train/{k}": v for k, v in metrics.items()})
                if writer is not None and (self.step % max(log.every, 1) == 0 or self.step == total):
                    for k, v in metrics.items():
                        writer.add_scalar(f"train/{k}", v, self.step)
                    writer.add_scalar("train/lr", self.optimizer.param_groups[0]["lr"], self.step)
                if self.task.val is not None and log.eval_every and self.step % log.eval_every == 0:
                    self._validate(writer)
                if log.checkpoint_every and self.step % log.checkpoint_every == 0 and self.step < total:
                    self.save()
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(loss=f"{metrics['loss']:.4f}", mpjpe=f"{metrics['mpjpe_mm']:.1f}mm")
            self.metrics["train/samples_per_s"] = (self.step - first) * self.config.optim.batch_size * self.where.world / max(
                time.perf_counter() - started, 1e-9)
            if self.where.world > 1:
                self.metrics["ddp/replica_max_abs_diff"] = self.replica_difference()
            if self.task.val is not None:
                self._validate(writer)
            self.save()
        finally:
            if bar is not None:
                bar.close()
            if writer is not None:
                writer.close()
        return dict(self.metrics)

    @torch.no_grad()
    def replica_difference(self) -> float:
        """Largest difference of any parameter between the DDP processes (0 when in sync)."""
        flat = torch.cat([p.detach().flatten() for p in self.module.parameters()])
        high, low = flat.clone(), flat.clone()
        dist.all_reduce(high, op=dist.ReduceOp.MAX)
        dist.all_reduce(low, op=dist.ReduceOp.MIN)
        return float((high - low).abs().max())

    def _validate(self, writer) -> None:
        if self.where.main:
            self.metrics["val/mpjpe_mm"] = self.evaluate(self.task.val)
            if writer is not None:
                writer.add_scalar("val/mpjpe_mm", self.metrics["val/mpjpe_mm"], self.step)

    def _writer(self):
        if not self.where.main:
            return None
        from torch.utils.tensorboard import SummaryWriter  # deferred: tensorboard takes 1.5 s to import

        return SummaryWriter(log_dir=str(self.out_dir / "tb"))

    def _bar(self, total: int):
        if not (self.where.main and self.config.log.progress):
            return None
        return tqdm(total=total, initial=self.step, desc=self.config.stage, unit="step")
