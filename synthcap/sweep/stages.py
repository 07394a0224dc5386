"""Which stages a cell trains again, and training them (through the checkpoint provenance).

The recipe (``base.recipe``: stage configs whose relative paths start at ``base.root``, as
``synthcap train --root`` reads them) made the base checkpoints. For a cell, each stage in
recipe order gets its cell config: the axis values that change stage keys (``lookback``,
``data_fraction``), the cell's training and validation takes when the cell regenerated the
data of a stream the stage reads (pvh_net and lstm_vision read ``vision``, lstm_imu ``imu``,
fusion and finetune both), the cell's IMU solves when it changed the IMU data of a stage
with ``imu_input = "solved"``, the replica seed on the stages so changed, and as ``[inputs]``
the checkpoints this cell resolved for the stages upstream.

That config, with the base ``out_dir``, is compared with the base checkpoint by
:func:`synthcap.training.provenance.changes_since` (the same test ``synthcap train
--skip-done --fresh-if-changed`` makes): nothing changed and the base at its final step ->
the cell uses the base checkpoint; else the stage is trained in ``<cell>/train/<stage>``
(resumed there after a kill, started over if its own config changed). So a voxel-grid cell
retrains the convnet, the vision LSTM and the fusion, and reuses the IMU LSTM; a look-back
cell reuses the convnet.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from synthcap.errors import ConfigError
from synthcap.sweep.axes import IMU, VISION

READS = {"pvh_net": {VISION}, "lstm_vision": {VISION}, "lstm_imu": {IMU}, "fusion": {VISION, IMU},
         "finetune": {VISION, IMU}}


@dataclass(frozen=True)
class CellTraining:
    """What a cell changes in the training.

    stage_edits: ``(stage kinds, edit(table) -> table)`` of the axes that change stage keys.
    streams: the streams whose training data the cell regenerated; train / val: those takes.
    solved: the folder of their IMU solves ("" when the IMU data is the base's).
    seed: the replica seed added to the seed of every stage the cell changes.
    folder: the cell's folder (``train/<stage>`` under it).
    """

    stage_edits: tuple[tuple[tuple[str, ...], Callable[[dict], dict]], ...] = ()
    streams: frozenset[str] = frozenset()
    train: str = ""
    val: str = ""
    solved: str = ""
    seed: int = 0
    folder: str = ""


def stage_name(table: dict) -> str:
    """The name of the recipe stage ``table``: its ``out_dir``'s last folder (``train/pvh_net_all`` -> ``pvh_net_all``)."""
    return Path(str(table.get("out_dir", table.get("stage", "stage")))).name


def under_root(path: str, root: str) -> str:
    """``path`` made absolute from ``root`` (as ``synthcap train --root`` reads it); "" stays ""."""
    return "" if not path else str(Path(path) if Path(path).is_absolute() else Path(root) / path)


def _cell_table(table: dict, training: CellTraining, inputs: dict[str, str], root: str) -> tuple[dict, bool]:
    """The stage's table for the cell (absolute paths) and whether the cell changed it."""
    base = copy.deepcopy(table)
    data = base.setdefault("data", {})
    for key in ("train", "val", "solved_dir"):
        data[key] = under_root(data.get(key, ""), root)
    base["out_dir"] = under_root(base["out_dir"], root)
    base["inputs"] = {k: under_root(v, root) for k, v in base.get("inputs", {}).items()}
    cell = copy.deepcopy(base)
    for stages, edit in training.stage_edits:
        if cell["stage"] in stages:
            cell = edit(cell)
    if READS[cell["stage"]] & training.streams:
        cell["data"]["train"], cell["data"]["val"] = training.train, training.val
        if IMU in training.streams and cell["data"].get("imu_input") == "solved":
            cell["data"]["solved_dir"] = training.solved
    changed = cell != base
    if changed and training.seed:
        cell["seed"] = int(cell.get("seed", 0)) + training.seed
    cell["inputs"] = {k: inputs.get(v, v) for k, v in cell["inputs"].items()}
    return cell, changed


def _config(table: dict, out_dir: str):
    from synthcap.models.config import stage_config_from_dict  # deferred: torch is heavy (the models package)

    return stage_config_from_dict({**table, "out_dir": out_dir, "log": {**table.get("log", {}), "progress": False}},
                                  f"stage {stage_name(table)}")


def _reusable(config, base_checkpoint: Path) -> bool:
    """The base checkpoint is at its final step and was trained from exactly ``config``."""
    from synthcap.training.cli_train import stage_done  # deferred: torch is heavy

    return base_checkpoint.is_file() and stage_done(config)


def train_stages(tables: list[dict], root: str, training: CellTraining, device: str = "cpu",
                 log: Callable[[str], None] = print) -> dict[str, str]:
    """Resolve (reuse or train) every recipe stage for a cell.

    Args:
        tables: the recipe's stage tables, in training order.
        root: the folder the recipe's relative paths start from.
        training: what the cell changes (stage edits, regenerated data, seed, its folder).
        device: ``"cpu"``, ``"cuda"`` or ``"auto"`` for the stages trained.
        log: called with a line per stage.

    Returns:
        Stage name -> the checkpoint the cell uses (the base's when unchanged).

    Raises:
        ConfigError: a base checkpoint missing or not at its final step.
    """
    # deferred: torch is heavy (the sweep parser imports this module)
    from synthcap.training.cli_train import stage_done
    from synthcap.training.stages import run_stage
    from synthcap.training.trainer import checkpoint_path

    resolved: dict[str, str] = {}   # stage name -> the checkpoint the cell uses
    inputs: dict[str, str] = {}     # base checkpoint path -> the cell's
    for table in tables:
        name = stage_name(table)
        cell, _ = _cell_table(table, training, inputs, root)
        base_ckpt = checkpoint_path(cell["out_dir"])
        if _reusable(_config(cell, cell["out_dir"]), base_ckpt):
            resolved[name] = str(base_ckpt)
            log(f"{name}: the base checkpoint (unchanged)")
            continue
        if not training.folder:
            raise ConfigError(f"stage {name}: the base checkpoint {base_ckpt} is missing or not at its final step "
                              "(train the recipe first)")
        out_dir = str(Path(training.folder) / "train" / name)
        config = _config(cell, out_dir)
        if stage_done(config):
            log(f"{name}: already trained in this cell")
        else:
            log(f"{name}: training ({config.optim.steps} steps)")
            run_stage(config, resume=True, device=device, restart_stale=True)
        resolved[name] = str(checkpoint_path(out_dir))
        inputs[str(base_ckpt)] = resolved[name]
    return resolved


def train_base(tables: list[dict], root: str, device: str = "cpu", log: Callable[[str], None] = print) -> dict[str, str]:
    """Train the recipe stages of ``tables`` not yet at their final step in ``root`` (as
    ``synthcap train --root ROOT --skip-done --fresh-if-changed`` would, on ``device``; ``log``:
    a line per stage trained); returns stage name -> checkpoint."""
    # deferred: torch is heavy (the sweep parser imports this module)
    from synthcap.training.cli_train import stage_done
    from synthcap.training.stages import run_stage
    from synthcap.training.trainer import checkpoint_path

    out = {}
    for table in tables:
        cell, _ = _cell_table(table, CellTraining(), {}, root)
        config = _config(cell, cell["out_dir"])
        if not stage_done(config):
            log(f"{stage_name(table)}: training the base stage ({config.optim.steps} steps)")
            run_stage(config, resume=True, device=device, restart_stale=True)
        out[stage_name(table)] = str(checkpoint_path(cell["out_dir"]))
    return out


def stage_edits(axes_values) -> tuple[tuple[tuple[str, ...], Callable[[dict], dict]], ...]:
    """``(stage kinds, edit)`` of the axes in ``axes_values`` (``(AxisSpec, value)`` pairs) that change stage keys."""
    out = []
    for axis_spec, value in axes_values:
        a = axis_spec.axis
        if a.stage is not None:
            out.append((a.stages, lambda table, a=a, value=value: a.stage(copy.deepcopy(table), value)))
    return tuple(out)


def data_folders(tables: list[dict], root: str) -> dict[str, set[str]]:
    """The ``data.train`` / ``data.val`` folders (absolute, from ``root``) the recipe stages
    ``tables`` read, by role."""
    out: dict[str, set[str]] = {"train": set(), "val": set()}
    for table in tables:
        for role in out:
            path = under_root(table.get("data", {}).get(role, ""), root)
            if path:
                out[role].add(path)
    return out


__all__ = ["CellTraining", "READS", "data_folders", "stage_edits", "stage_name", "train_base", "train_stages",
           "under_root"]
