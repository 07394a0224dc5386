"""What a checkpoint was trained from, and whether a run may continue it.

Every checkpoint records the digest of its own weights (``weights_digest``) and of the
upstream checkpoints its stage read (``upstream``: ``[inputs]`` name -> digest; a fine-tune
adds its pretrained checkpoint and its share of the training frames). A run
continues a checkpoint only when nothing that shaped it has changed: the stage config apart
from :data:`CONTINUABLE` fields, and the upstream checkpoints' weights (a retrained convnet
at the same path makes the vision LSTM trained on it stale). Not tracked: the contents of the
data folders and of the solved-IMU folder (same paths are taken as the same data; the
generator and the solve are deterministic).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
from pathlib import Path
from typing import Any, Collection, Iterable

import torch

from synthcap.errors import ConfigError
from synthcap.models.config import InputsConfig, StageConfig, stage_config_from_dict, stored_table

# Config fields a run may change and still continue a checkpoint: the length of the run
# (a longer schedule; optim.decay_from then follows the new length), logging, data loading
# and where the run writes.
CONTINUABLE = ("optim.steps", "data.num_workers", "out_dir")
CONTINUABLE_TABLES = ("log.",)
# Data folders, compared relative to out_dir (a moved or respelt OUT holding its data is the same run).
DATA_PATHS = ("data.train", "data.val", "data.solved_dir")
INPUT_NAMES = tuple(f.name for f in dataclasses.fields(InputsConfig))


def weights_digest(state_dict: dict[str, torch.Tensor]) -> str:
    """A digest (16 hex digits of SHA-256) of ``state_dict``'s names, dtypes, shapes and values:
    equal for bit-identical weights, independent of how the checkpoint file was pickled."""
    h = hashlib.sha256()
    for name in sorted(state_dict):
        t = state_dict[name].detach().cpu().contiguous()
        h.update(f"{name}:{t.dtype}:{tuple(t.shape)};".encode())
        h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
    return h.hexdigest()[:16]


def state_digest(state: dict[str, Any]) -> str:
    """The weights digest of a loaded checkpoint dict ``state`` (recorded, or computed for
    checkpoints written before digests were recorded)."""
    return state.get("weights_digest") or weights_digest(state["model"])


def checkpoint_digest(path: str | Path) -> str:
    """The weights digest of the checkpoint at ``path`` (memory-mapped: tensors are read only
    when the digest was not recorded)."""
    return state_digest(torch.load(path, map_location="cpu", weights_only=False, mmap=True))


def upstream_digests(inputs: Iterable[tuple[str, str]]) -> dict[str, str]:
    """``[inputs]`` name -> weights digest of each ``(name, checkpoint path)`` of ``inputs``
    whose file exists (the others are left out)."""
    return {name: checkpoint_digest(path) for name, path in inputs if path and Path(path).is_file()}


def _flat(table: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _relative(path: str, out_dir: str) -> str:
    return os.path.relpath(os.path.realpath(path), os.path.realpath(out_dir)) if path else ""


def _continuable(key: str, compared_inputs: Collection[str]) -> bool:
    if key.startswith("inputs."):
        return key[len("inputs."):] not in compared_inputs
    return key in CONTINUABLE or key.startswith(CONTINUABLE_TABLES)


def stored_config(state: dict[str, Any]) -> StageConfig:
    """The stage config of a loaded checkpoint dict ``state``, read back through the current
    config classes (fields added since take their defaults, which keep the old behaviour);
    ConfigError if unreadable."""
    try:
        return stage_config_from_dict(stored_table(state.get("config", {})), "checkpoint config")
    except (KeyError, TypeError) as exc:
        raise ConfigError(f"checkpoint config unreadable ({exc})") from None


def changes_since(state: dict[str, Any], config: StageConfig, upstream: dict[str, str]) -> list[str]:
    """What differs between checkpoint ``state`` and a run of ``config`` on ``upstream``
    (:func:`upstream_digests`), as readable lines; empty when the run may continue it.
    Checkpoints from before upstream digests were recorded compare the paths of the ``[inputs]``
    this run reads (the keys of ``upstream``) instead."""
    try:
        old = _flat(stored_config(state).to_dict())
    except ConfigError as exc:
        return [str(exc)]
    new = _flat(config.to_dict())
    for flat, out_dir in ((old, old["out_dir"]), (new, new["out_dir"])):
        for key in DATA_PATHS:
            flat[key] = _relative(flat[key], out_dir)
    recorded = state.get("upstream")
    # [inputs] paths: the digests say whether they changed; without them, the paths of the inputs read
    compared_inputs = () if recorded is not None else tuple(upstream)
    changes = [f"{key} {old.get(key)!r} -> {new.get(key)!r}" for key in sorted(old.keys() | new.keys())
               if old.get(key) != new.get(key) and not _continuable(key, compared_inputs)]
    for name in sorted(recorded.keys() | upstream.keys()) if recorded is not None else ():
        then, now = recorded.get(name), upstream.get(name)
        if then != now:
            changes.append(f"upstream inputs.{name} is not the checkpoint it was trained on (weights {then} then, {now} now)"
                           if name in INPUT_NAMES else f"{name}: {then} then, {now} now")
    if state.get("step", 0) > config.optim.steps:
        changes.append(f"it is at step {state['step']}, past optim.steps = {config.optim.steps}")
    return changes


class StaleCheckpointError(ConfigError):
    """A checkpoint that a run of a changed config or on retrained upstream checkpoints cannot continue."""

    def __init__(self, path: str | Path, changes: list[str]):
        self.path, self.changes = Path(path), changes
        super().__init__(f"{path}: cannot resume this checkpoint: {'; '.join(changes)}. Start it over with --fresh "
                         "(synthcap train --fresh-if-changed starts over only when needed), or undo the change")
