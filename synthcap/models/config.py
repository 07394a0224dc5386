"""Typed configuration of the networks and of the training stages (read by :mod:`synthcap.typed_config`).

Two presets, ``paper`` (Table 1 and Sec. 3.5-3.6 sizes) and ``small`` (narrow enough to
train on a 2-core CPU); a TOML ``[model]`` table overrides single fields of a preset.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from synthcap.assets import read_config_file
from synthcap.errors import ConfigError
from synthcap.typed_config import from_table, to_table

__all__ = ["PVHNetConfig", "TemporalConfig", "FusionConfig", "model_preset", "StageConfig", "DataConfig",
           "OptimConfig", "LogConfig", "InputsConfig", "stage_config_from_dict", "load_stage_config", "stored_table", "to_table"]


def _positive(obj: object, name: str, values: tuple, n: int) -> None:
    if len(values) != n or any(int(v) < 1 for v in values):
        raise ConfigError(f"{type(obj).__name__}.{name}: expected {n} positive integers, got {values!r}")


@dataclass(frozen=True)
class PVHNetConfig:
    """The 3D convnet of Table 1.

    in_channels: PVH channels (1 matte + semantic channels); 0 = take it from the data.
    conv: output channels of Conv1 (5^3, stride 2), Conv2, Conv3 (3^3), Conv4 (3^3, after MP1).
    fc: widths of FC1, FC2 (FC3 is 3 * joints). grid: input voxels per axis (30 in the paper).
    padding: ``"same"`` (k // 2 zero padding, 30 -> 15 -> 7 -> 3 voxels before FC1) or
        ``"valid"`` (no padding, 30 -> 13 -> 11 -> 9 -> 4 -> 2 -> 1); Table 1 does not say.
    batch_norm: a BatchNorm3d after every conv (before its ReLU). Not in Table 1; with it
        the small net learns the body's heading under the rotation augmentation in a CPU
        budget, which it does not without (README, synthetic benchmark). In eval mode the
        norms use their running statistics, so inference is per-frame and deterministic.
    """

    in_channels: int = 0
    conv: tuple[int, int, int, int] = (64, 96, 96, 96)
    fc: tuple[int, int] = (1024, 1024)
    joints: int = 17
    grid: int = 30
    padding: str = "same"
    batch_norm: bool = False

    def __post_init__(self) -> None:
        _positive(self, "conv", self.conv, 4)
        _positive(self, "fc", self.fc, 2)
        if self.joints < 1 or self.grid < 8 or self.in_channels < 0:
            raise ConfigError(f"PVHNetConfig: joints >= 1, grid >= 8, in_channels >= 0 expected, got {self}")
        if self.padding not in ("same", "valid"):
            raise ConfigError(f"PVHNetConfig.padding: expected 'same' or 'valid', got {self.padding!r}")


@dataclass(frozen=True)
class TemporalConfig:
    """Per-stream LSTM (Sec. 3.5): ``layers`` LSTM layers of ``hidden`` cells over a look-back
    of ``lookback`` frames, then a linear read-out of the current frame's 3 * joints.

    input_dim: features per frame (3 * 17 joints, or 13 * 4 raw IMU quaternions); 0 = from the data.
    residual: the output is the window's last frame's output joints (a joint-vector input of
        the output's joint set or a larger one, e.g. the IMU solve's TC21 for TC17) plus the
        read-out, so the LSTM learns a correction of the stream's current estimate and starts
        from it (not in Sec. 3.5, whose LSTM emits the joints directly).
    """

    input_dim: int = 0
    hidden: int = 1024
    layers: int = 2
    lookback: int = 5
    joints: int = 17
    residual: bool = False

    def __post_init__(self) -> None:
        if self.hidden < 1 or self.layers < 1 or self.lookback < 1 or self.joints < 1 or self.input_dim < 0:
            raise ConfigError(f"TemporalConfig: positive sizes expected, got {self}")



@dataclass(frozen=True)
class FusionConfig:
    """Dense fusion (Sec. 3.6): both streams' joint vectors -> ``hidden`` units (ReLU) -> joint vector.

    residual: add the read-out to a mix of the two streams (a correction of that mix;
        ``false`` is the plain dense layer of the paper).
    mix: the mix ``residual`` corrects: ``"average"`` (the averaged fusion) or ``"learned"``
        (``imu + w * (vision - imu)`` with one learnt weight ``w`` per joint coordinate,
        starting at 0.5: how far to trust the vision stream, learnt with the layer).
    """

    hidden: int = 64
    joints: int = 17
    residual: bool = True
    mix: str = "average"

    def __post_init__(self) -> None:
        if self.hidden < 1 or self.joints < 1:
            raise ConfigError(f"FusionConfig: positive sizes expected, got {self}")
        if self.mix not in ("average", "learned"):
            raise ConfigError(f"FusionConfig.mix: expected 'average' or 'learned', got {self.mix!r}")
        if self.mix == "learned" and not self.residual:
            raise ConfigError("FusionConfig.mix = 'learned' is the base of the residual correction: it needs residual = true")


PRESETS: dict[str, dict[str, Any]] = {
    "paper": {"pvh_net": PVHNetConfig(), "temporal": TemporalConfig(), "fusion": FusionConfig()},
    "small": {
        "pvh_net": PVHNetConfig(conv=(16, 24, 24, 32), fc=(256, 256)),
        "temporal": TemporalConfig(hidden=128),
        "fusion": FusionConfig(),
    },
}


def model_preset(size: str, part: str) -> Any:
    """The preset config of one model part.

    Args:
        size: ``"paper"`` or ``"small"``.
        part: ``"pvh_net"``, ``"temporal"`` or ``"fusion"``.

    Returns:
        The :class:`PVHNetConfig`, :class:`TemporalConfig` or :class:`FusionConfig` preset.

    Raises:
        ConfigError: an unknown ``size``.
    """
    if size not in PRESETS:
        raise ConfigError(f"unknown model size {size!r}; choose from {', '.join(PRESETS)}")
    return PRESETS[size][part]


# ---------------------------------------------------------------------------- stage configs
STAGES = ("pvh_net", "lstm_vision", "lstm_imu", "fusion", "finetune")
PVH_CHANNELS = ("all", "matte", "semantic")
IMU_INPUTS = ("raw", "solved")
VISION_INPUTS = ("pvh_net", "tri_cpm")
OPTIMIZERS = ("rmsprop", "adam")


@dataclass(frozen=True)
class DataConfig:
    """Training data. train / val: a generated folder or one take file (val "" = none).
    joint_set: target joints (tc17). pvh_channels: all, matte (channel 0) or semantic (1:).
    imu_input: raw (13 x wxyz global IMU orientations) or solved (the IMU solve's joints,
    read from ``solved_dir/<take name>.npz`` key ``joints`` (T, J, 3) root-relative metres).
    vision_input (stage ``lstm_vision``): pvh_net (the frozen convnet of ``[inputs] pvh_net``,
    per frame) or tri_cpm (Tri-CPM's triangulated joints made root-relative,
    :func:`synthcap.baselines.tri_cpm.tri_cpm_stream`: the Tri-CPM-LSTM baseline).
    tri_cpm_detector: the detector preset (or TOML path) Tri-CPM's detections are re-simulated
    with ("": each take's own). fraction: share of the training items the stage trains on
    (0 < fraction <= 1; a seeded random subset, nested for one ``fraction_seed``: a Table 8
    style study; the validation set stays whole). num_workers: DataLoader worker processes."""

    train: str = ""
    val: str = ""
    joint_set: str = "tc17"
    pvh_channels: str = "all"
    imu_input: str = "raw"
    solved_dir: str = ""
    vision_input: str = "pvh_net"
    tri_cpm_detector: str = ""
    fraction: float = 1.0
    fraction_seed: int = 0
    num_workers: int = 0

    def __post_init__(self) -> None:
        if not self.train:
            raise ConfigError("data.train: a dataset folder or take file is required")
        if self.pvh_channels not in PVH_CHANNELS:
            raise ConfigError(f"data.pvh_channels: expected one of {PVH_CHANNELS}, got {self.pvh_channels!r}")
        if self.imu_input not in IMU_INPUTS:
            raise ConfigError(f"data.imu_input: expected one of {IMU_INPUTS}, got {self.imu_input!r}")
        if self.vision_input not in VISION_INPUTS:
            raise ConfigError(f"data.vision_input: expected one of {VISION_INPUTS}, got {self.vision_input!r}")
        if self.tri_cpm_detector and self.vision_input != "tri_cpm":
            raise ConfigError("data.tri_cpm_detector: only with vision_input = 'tri_cpm'")
        if self.imu_input == "solved" and not self.solved_dir:
            raise ConfigError("data.solved_dir: required with imu_input = 'solved'")
        if self.num_workers < 0:
            raise ConfigError(f"data.num_workers: expected >= 0, got {self.num_workers}")
        if not 0.0 < self.fraction <= 1.0:
            raise ConfigError(f"data.fraction: expected 0 < fraction <= 1, got {self.fraction!r}")


@dataclass(frozen=True)
class OptimConfig:
    """The optimiser: ``rmsprop`` (the paper's for every stage; alpha, eps, momentum) or
    ``adam`` (betas (0.9, 0.999), eps). batch_size is per process (DDP).

    decay_from: the fraction of ``steps`` after which the learning rate falls linearly to
    zero at the last step (1.0, the default: constant, as in the paper). A function of the
    step and ``steps`` only, so a resumed run with the same ``steps`` follows the same schedule
    (``synthcap train --steps N`` sets ``steps``).
    """

    optimizer: str = "rmsprop"
    lr: float = 1e-3
    alpha: float = 0.99
    eps: float = 1e-8
    momentum: float = 0.0
    weight_decay: float = 0.0
    grad_clip: float = 0.0
    batch_size: int = 32
    steps: int = 1000
    decay_from: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.decay_from <= 1.0:
            raise ConfigError(f"optim.decay_from: expected a fraction of the steps in [0, 1], got {self.decay_from!r}")
        if self.optimizer not in OPTIMIZERS:
            raise ConfigError(f"optim.optimizer: expected one of {OPTIMIZERS}, got {self.optimizer!r}")
        if not (self.lr > 0 and self.batch_size >= 1 and self.steps >= 1 and self.grad_clip >= 0):
            raise ConfigError(f"optim: lr > 0, batch_size >= 1, steps >= 1, grad_clip >= 0 expected, got {self}")


@dataclass(frozen=True)
class LogConfig:
    """every: TensorBoard scalars every N steps; checkpoint_every / eval_every: steps (0 = only at the end)."""

    every: int = 10
    checkpoint_every: int = 500
    eval_every: int = 0
    progress: bool = True


@dataclass(frozen=True)
class InputsConfig:
    """Checkpoints of earlier stages (paths relative to the config file's folder)."""

    pvh_net: str = ""
    lstm_vision: str = ""
    lstm_imu: str = ""
    fusion: str = ""


@dataclass(frozen=True)
class StageConfig:
    """One training stage. ``size`` picks the model preset; ``[model]`` overrides its fields."""

    stage: str
    size: str
    out_dir: str
    data: DataConfig
    optim: OptimConfig
    seed: int = 0
    augment: bool = True
    pvh_net: PVHNetConfig = PVHNetConfig()
    temporal: TemporalConfig = TemporalConfig()
    fusion: FusionConfig = FusionConfig()
    inputs: InputsConfig = InputsConfig()
    log: LogConfig = LogConfig()

    def to_dict(self) -> dict[str, Any]:
        """The config as nested plain dicts (what checkpoints store)."""
        return dataclasses.asdict(self)


def stage_config_from_dict(table: dict[str, Any], where: str = "config", root: str = ".") -> StageConfig:
    """A StageConfig from a parsed TOML table; relative paths are taken relative to ``root``.

    Args:
        table: the parsed stage table (``stage``, ``size``, ``out_dir``, ``[data]``, ``[optim]``,
            ``[model]``, ``[inputs]``, ``[log]``).
        where: the file or place named in error messages.
        root: the folder relative paths in the table are resolved against.

    Returns:
        The validated :class:`StageConfig`.

    Raises:
        ConfigError: an unknown key, a missing or mistyped value (naming ``where``).
    """
    top = {"stage", "size", "out_dir", "seed", "augment"}
    known = top | {"data", "optim", "model", "inputs", "log"}
    unknown = sorted(set(table) - known)
    if unknown:
        raise ConfigError(f"{where}: unknown keys {unknown}; known: {sorted(known)}")
    for key in ("stage", "size", "out_dir"):
        if not isinstance(table.get(key), str):
            raise ConfigError(f"{where}: '{key}' (a string) is required")
    stage, size = table["stage"], table["size"]
    if stage not in STAGES:
        raise ConfigError(f"{where}: stage must be one of {STAGES}, got {stage!r}")
    model = dict(table.get("model", {}))
    parts = {}
    for part, cls in (("pvh_net", PVHNetConfig), ("temporal", TemporalConfig), ("fusion", FusionConfig)):
        parts[part] = from_table(cls, model.pop(part, {}), f"{where}: [model.{part}]", model_preset(size, part))
    if model:
        raise ConfigError(f"{where}: [model] takes only the tables pvh_net, temporal, fusion, got {sorted(model)}")
    rel = lambda p: str(Path(root) / p) if p and not Path(p).is_absolute() else p  # noqa: E731
    data = from_table(DataConfig, table.get("data", {}), f"{where}: [data]")
    data = dataclasses.replace(data, train=rel(data.train), val=rel(data.val), solved_dir=rel(data.solved_dir))
    inputs = from_table(InputsConfig, table.get("inputs", {}), f"{where}: [inputs]")
    inputs = InputsConfig(**{k: rel(v) for k, v in dataclasses.asdict(inputs).items()})
    if data.vision_input != "pvh_net" and stage not in ("lstm_vision", "fusion"):
        raise ConfigError(f"{where}: [data] vision_input = {data.vision_input!r} is for the stages lstm_vision and "
                          f"fusion (stage {stage!r} reads the PVH)")
    simple = {k: table[k] for k in ("seed", "augment") if k in table}
    for key, kind in (("seed", int), ("augment", bool)):
        if key in simple and type(simple[key]) is not kind:
            raise ConfigError(f"{where}: '{key}' must be a {kind.__name__}, got {simple[key]!r}")
    return StageConfig(
        stage=stage, size=size, out_dir=rel(table["out_dir"]), data=data,
        optim=from_table(OptimConfig, table.get("optim", {}), f"{where}: [optim]"),
        inputs=inputs, log=from_table(LogConfig, table.get("log", {}), f"{where}: [log]"), **parts, **simple,
    )


MODEL_PARTS = ("pvh_net", "temporal", "fusion")
TOP_KEYS = ("stage", "size", "out_dir", "seed", "augment", "data", "optim", "inputs", "log")


def stored_table(config: dict[str, Any]) -> dict[str, Any]:
    """A checkpoint's stored config as the TOML table :func:`stage_config_from_dict` reads.

    Args:
        config: a checkpoint's ``StageConfig.to_dict()``.

    Returns:
        The table, plain JSON values (tuples become lists, as in a TOML file).
    """
    table = {k: config[k] for k in TOP_KEYS if k in config}
    table["model"] = {k: config[k] for k in MODEL_PARTS if k in config}
    return json.loads(json.dumps(table))


def load_stage_config(path: str, root: str | None = None) -> StageConfig:
    """Read a stage config file (TOML or YAML).

    Args:
        path: the stage config file.
        root: the folder relative paths inside it are relative to (default: the current
            working directory, as for ``synthcap generate``).

    Returns:
        The validated :class:`StageConfig`.

    Raises:
        ConfigError: the file is missing, unreadable or invalid (naming the file).
    """
    return stage_config_from_dict(read_config_file(path, "training stage config"), str(path), root or ".")
