"""Fine-tune a synthetic-pretrained stage on real TotalCapture takes, or train it from scratch.

Whichever stage a checkpoint of ``synthcap train`` holds (``pvh_net``, ``lstm_vision``,
``lstm_imu``, ``fusion`` or the end-to-end ``finetune``), :func:`run_finetune` trains the same
stage again with the checkpoint's stored config, except:

- ``data.train``: the TotalCapture takes (the protocol's train split imported into the
  cache, :mod:`synthcap.datasets.totalcapture.protocol`), ``data.val`` as given ("" = none),
  ``data.solved_dir`` (with ``imu_input = "solved"``) a folder of the real takes' IMU solves:
  given, or written to ``<out_dir>/solved`` (:func:`synthcap.solve.solved_files.write_solved_dir`)
  with the solve settings the pretrained stage's solved files record (a solve with a pose
  prior must be given: the prior file is not recorded);
- ``out_dir``, and optionally ``optim.steps`` / ``optim.lr`` / ``optim.batch_size`` / ``seed``.

The upstream checkpoints a stage reads (``[inputs]``, frozen) stay the pretrained ones.
From the pretrained weights (default) the stage's network is loaded with the checkpoint's
parameters before training; ``from_scratch`` re-initialises every parameter of the trained
network instead (seeded), the baseline a fine-tuning gain is measured against. For the
``finetune`` stage that is the whole fused model; for the other stages only that stage
(a from-scratch chain is ``synthcap train`` of every stage on the TotalCapture takes).

``fraction < 1`` trains on a deterministic random subset of the stage's training items
(frames, or look-back windows ending at a frame; :func:`~synthcap.datasets.totalcapture.protocol.select_fraction`),
like the paper's Table 8 ("an increasing percentage of total available training data ...
randomly sampled" from S1-S3's frames); one seed gives nested subsets.

``<out_dir>/finetune.json`` records the pretrained checkpoint, the mode, the training takes
and the selection; checkpoints go to ``<out_dir>/checkpoints`` as for ``synthcap train``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
from torch import nn

from synthcap.data.hdf5_take import INDEX_FILE, open_take, take_paths
from synthcap.datasets.totalcapture.protocol import TEST
from synthcap.errors import ConfigError, InputFormatError
from synthcap.models.config import StageConfig, stage_config_from_dict, stored_table, to_table
from synthcap.models.pvh_net import GRID_KINDS, check_grid, trained_grid
from synthcap.solve.solved_files import write_solved_dir
from synthcap.solve.take_solve import TakeSolveConfig
from synthcap.training.provenance import state_digest
from synthcap.training.stages import build_task, fraction_task
from synthcap.training.trainer import Task, Trainer, fit_and_finish, placement
from synthcap.text_output import write_text_atomic

RECORD = "finetune.json"
SPLIT_FOLDER = "train_takes"


@dataclass(frozen=True)
class FinetuneConfig:
    """What :func:`run_finetune` does.

    pretrained: a stage checkpoint of ``synthcap train`` (``.../checkpoints/last.pt``).
    train: take files (a folder, or a list) of the TotalCapture train split.
    out_dir: where checkpoints, TensorBoard logs and ``finetune.json`` go.
    fraction: share of the stage's training items used (0 < fraction <= 1).
    fraction_seed: seed of that selection. from_scratch: re-initialise instead of loading.
    steps / lr / batch_size / seed: overrides of the pretrained config (None = keep).
    val: validation takes ("" = none). solved_dir: IMU solves of the takes (stages with
    ``imu_input = "solved"``; "" = solve them into ``<out_dir>/solved``).
    """

    pretrained: str
    train: tuple[str, ...]
    out_dir: str
    fraction: float = 1.0
    fraction_seed: int = 0
    from_scratch: bool = False
    steps: int | None = None
    lr: float | None = None
    batch_size: int | None = None
    seed: int | None = None
    val: str = ""
    solved_dir: str = ""
    progress: bool = True

    def __post_init__(self) -> None:
        if not 0.0 < self.fraction <= 1.0:
            raise ConfigError(f"fraction: expected 0 < fraction <= 1, got {self.fraction!r}")
        if not self.train:
            raise ConfigError("finetune: no training takes")
        for name in ("steps", "batch_size"):
            value = getattr(self, name)
            if value is not None and value < 1:
                raise ConfigError(f"finetune: {name} must be >= 1, got {value}")
        if self.lr is not None and not self.lr > 0:
            raise ConfigError(f"finetune: lr must be > 0, got {self.lr}")


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """A stage checkpoint of ``synthcap train`` (stage, config, model_meta, model) at ``path``,
    loaded on the CPU; InputFormatError (naming the file) when missing, unreadable or not one."""
    path = Path(path)
    if not path.is_file():
        raise InputFormatError("no such checkpoint", path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises many kinds for a file that is not a checkpoint
        raise InputFormatError(f"not a readable torch checkpoint ({exc})", path) from None
    missing = [k for k in ("stage", "config", "model_meta", "model") if not isinstance(state, dict) or k not in state]
    if missing:
        raise InputFormatError(f"not a synthcap stage checkpoint (lacks {missing})", path)
    return state


def finetune_stage_config(state: dict[str, Any], config: FinetuneConfig, train_source: str, solved_dir: str = "",
                          where: str = "pretrained checkpoint") -> StageConfig:
    """The pretrained stage's config with the TotalCapture data, ``out_dir`` and overrides.

    Args:
        state: the pretrained checkpoint (:func:`load_checkpoint`).
        config: the fine-tune (its ``out_dir``, ``val`` and the steps / lr / batch / seed overrides).
        train_source: the training takes' source (:func:`split_source`).
        solved_dir: the takes' IMU solves (needed by a stage with ``imu_input = "solved"``).
        where: what names the config in error messages.

    Returns:
        The fine-tune's :class:`~synthcap.models.config.StageConfig`.

    Raises:
        ConfigError: a solved-IMU stage without ``solved_dir``, or an invalid result.
    """
    table = stored_table(state["config"])
    data = table["data"]
    data.update(train=train_source, val=config.val, fraction=1.0, fraction_seed=0)  # FinetuneConfig.fraction applies
    if data.get("imu_input") == "solved":
        if not solved_dir:
            raise ConfigError(f"{where}: stage {table['stage']!r} reads solved IMU joints: no solve folder given")
        data["solved_dir"] = solved_dir
    table["out_dir"] = config.out_dir
    optim = table["optim"]
    for key in ("steps", "lr", "batch_size"):
        if getattr(config, key) is not None:
            optim[key] = getattr(config, key)
    if config.seed is not None:
        table["seed"] = config.seed
    table["log"] = {**table.get("log", {}), "progress": config.progress}
    return stage_config_from_dict(table, where)


def split_source(takes: Sequence[str | Path], folder: Path) -> str:
    """A take source for ``data.train`` holding exactly ``takes``.

    Args:
        takes: take files or folders (:func:`~synthcap.data.hdf5_take.take_paths`).
        folder: where the index goes (made).

    Returns:
        ``str(folder)``, holding ``index.json`` (the index ``synthcap generate`` writes) with
        the takes' absolute paths, written atomically.

    Raises:
        ConfigError: a take of the TotalCapture test split (:func:`check_not_test`).
    """

    paths = [p.resolve() for source in takes for p in take_paths(source)]
    check_not_test(paths)
    folder.mkdir(parents=True, exist_ok=True)
    index = folder / INDEX_FILE
    write_text_atomic(index, json.dumps({"takes": [{"file": str(p)} for p in paths]}, indent=1) + "\n")
    return str(folder)


def finetune_provenance(config: FinetuneConfig, state: dict[str, Any], source: str) -> dict[str, str]:
    """What a fine-tune starts from beyond its stage config, for its checkpoints' ``upstream``
    (a rerun into the same folder resumes only if these are the same): the pretrained weights
    (or none), the train takes (resolved paths and sizes: a re-import with other options
    changes them) and the share of their frames.

    Args:
        config: the fine-tune.
        state: the pretrained checkpoint.
        source: the training takes' source.

    Returns:
        Name -> digest or description, merged into the task's ``upstream``.
    """
    takes = hashlib.sha256()
    for path in sorted(take_paths(source)):
        takes.update(f"{path.resolve()}:{path.stat().st_size};".encode())
    share = repr(config.fraction) + ("" if config.fraction >= 1.0 else f" (seed {config.fraction_seed})")
    return {"finetune.pretrained": "none (--from-scratch)" if config.from_scratch else state_digest(state),
            "finetune.train_takes": takes.hexdigest()[:16], "finetune.fraction": share}


def check_not_test(paths: Sequence[Path]) -> None:
    """ConfigError when a TotalCapture take of the test split (walking2, freestyle3, acting3 of any
    subject) is among the training take files ``paths``: the protocol never trains on them."""
    for path in paths:
        with open_take(path) as take:
            info = take.info
        if info.source == "totalcapture" and (info.subject, info.motion_type) in TEST:
            raise ConfigError(f"{path}: take {info.name!r} is in the TotalCapture test split; fine-tune on the "
                              "train split only (synthcap finetune --root imports it)")


def pretrained_solve_config(state: dict[str, Any], where: str):
    """The :class:`~synthcap.solve.take_solve.TakeSolveConfig` the pretrained stage's solved
    files were written with (their stored ``config``); the default one when none is readable.

    Args:
        state: the pretrained checkpoint (its ``data.solved_dir``).
        where: what names the checkpoint in error messages.

    Returns:
        The solve config.

    Raises:
        ConfigError: the solves used a pose prior (the fine-tune needs it given).
    """
    folder = Path(state["config"]["data"].get("solved_dir", ""))
    for path in sorted(folder.glob("*.npz")) if folder.is_dir() else []:
        try:
            with np.load(path) as z:
                table = json.loads(str(z["config"]))
        except (OSError, ValueError, KeyError):
            continue
        if table.pop("prior", ""):
            raise ConfigError(f"{where}: its IMU solves used a pose prior ({path}); solve the TotalCapture takes "
                              "with that prior (synthcap solve-imu --prior) and give the folder (--solved-dir)")
        table.pop("prior_sha1", None)
        known = {f.name for f in dataclasses.fields(TakeSolveConfig)}
        return TakeSolveConfig(**{k: v for k, v in table.items() if k in known})
    return TakeSolveConfig()


def solved_folder(state: dict[str, Any], config: FinetuneConfig, source: str) -> str:
    """The folder of the training takes' IMU solves.

    Args:
        state: the pretrained checkpoint (its ``data.imu_input`` and solve config).
        config: the fine-tune (its ``solved_dir`` and ``out_dir``).
        source: the training takes' source.

    Returns:
        "" for a stage without ``imu_input = "solved"``; else ``config.solved_dir``, or
        ``<out_dir>/solved`` written now with the pretrained stage's solve config.
    """
    if state["config"]["data"].get("imu_input") != "solved" or config.solved_dir:
        return config.solved_dir
    out = Path(config.out_dir) / "solved"
    write_solved_dir(source, out, pretrained_solve_config(state, str(config.pretrained)),
                     progress=lambda name: print(f"solving the IMUs of {name}", flush=True))
    return str(out)


def reinitialise(model: nn.Module, seed: int) -> None:
    """Fresh initial values for every parameter of ``model`` (each layer's own init), drawn
    with torch's global generator seeded with ``seed``; ConfigError for a parameter no layer initialises."""
    torch.manual_seed(seed)
    covered = set()
    for module in model.modules():
        if hasattr(module, "reset_parameters"):
            module.reset_parameters()
            covered.update(id(p) for p in module.parameters(recurse=False))
    left = [n for n, p in model.named_parameters() if id(p) not in covered]
    if left:
        raise ConfigError(f"from scratch: no initialiser for the parameters {left[:5]}")


def load_pretrained(task: Task, state: dict[str, Any], path: str) -> None:
    """Load the pretrained checkpoint's weights into the task's network.

    Args:
        task: the fine-tune's task (its ``model`` is loaded in place).
        state: the pretrained checkpoint.
        path: the checkpoint's file, named in errors.

    Raises:
        InputFormatError: another PVH grid, or a network of another architecture (e.g. other
            PVH channels).
    """
    if {task.model_meta["kind"], state["model_meta"].get("kind")} <= GRID_KINDS:  # first: the data's grid
        check_grid(trained_grid(state["model_meta"]), trained_grid(task.model_meta), path, "the fine-tuning takes")

    def without_grid(meta: dict) -> dict:  # checked above; checkpoints before it was recorded lack it
        return {k: without_grid(v) if isinstance(v, dict) else v for k, v in meta.items() if k != "grid"}

    if without_grid(task.model_meta) != without_grid(state["model_meta"]):
        raise InputFormatError(
            "the network built for the TotalCapture takes differs from the pretrained one "
            f"(pretrained {state['model_meta']}, here {task.model_meta}); e.g. other PVH channels: import the takes "
            "with 2D detections for the semantic channels, or pretrain with pvh_channels = 'matte'", path)
    task.model.load_state_dict(state["model"])


def run_finetune(config: FinetuneConfig, device: str = "auto", resume: bool = True) -> dict[str, float]:
    """Train the pretrained checkpoint's stage on the TotalCapture takes (see the module
    docstring). Under torchrun, DDP (as :func:`~synthcap.training.stages.run_stage`:
    ``python -m synthcap finetune ...``).

    Args:
        config: the fine-tune.
        device: ``"auto"``, ``"cpu"`` or ``"cuda"``.
        resume: continue ``<out_dir>/checkpoints/last.pt`` when there is one.

    Returns:
        The final metrics (``train/mpjpe_mm``, ``val/mpjpe_mm`` mm, ...).

    Raises:
        InputFormatError: a bad pretrained checkpoint or takes.
        ConfigError: test-split takes, a missing solve, a stale checkpoint.
    """
    state = load_checkpoint(config.pretrained)
    out = Path(config.out_dir)
    source = split_source(list(config.train), out / SPLIT_FOLDER)
    solved = solved_folder(state, config, source)
    stage_config = finetune_stage_config(state, config, source, solved, str(config.pretrained))
    where = placement(device)
    task = build_task(stage_config, where)
    if config.from_scratch:
        reinitialise(task.model, stage_config.seed)
    else:
        load_pretrained(task, state, str(config.pretrained))
    total = len(task.train)
    task, keep = fraction_task(task, config.fraction, config.fraction_seed)
    task = dataclasses.replace(task, upstream={**task.upstream, **finetune_provenance(config, state, source)})
    trainer = Trainer(stage_config, task, where)
    if resume:
        trainer.resume()
    if where.main:
        write_record(out, config, stage_config, keep, total)
    return fit_and_finish(trainer)


def write_record(out: Path, config: FinetuneConfig, stage_config: StageConfig, keep: np.ndarray, total: int) -> Path:
    """Write ``finetune.json`` (pretrained checkpoint, mode, training takes, item selection).

    Args:
        out: the fine-tune's folder.
        config: the fine-tune.
        stage_config: its stage config.
        keep: the indices of the training items kept.
        total: the number of training items before the selection.

    Returns:
        The file written.
    """
    record = {"pretrained": str(Path(config.pretrained).resolve()), "stage": stage_config.stage,
              "mode": "from_scratch" if config.from_scratch else "pretrained",
              "train_takes": [str(p) for p in take_paths(stage_config.data.train)],
              "fraction": config.fraction, "fraction_seed": config.fraction_seed,
              "items_total": int(total), "items_used": int(len(keep)), "config": to_table(stage_config)}
    out.mkdir(parents=True, exist_ok=True)
    path = out / RECORD
    return write_text_atomic(path, json.dumps(record, indent=1) + "\n")


__all__ = ["FinetuneConfig", "check_not_test", "finetune_stage_config", "fraction_task", "load_checkpoint", "load_pretrained",
           "pretrained_solve_config", "reinitialise", "run_finetune", "solved_folder", "split_source", "write_record"]
