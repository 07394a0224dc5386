"""The training stages of the paper, in order (each a TOML config, see ``training/``):

1. ``pvh_net``: the Table 1 convnet on single PVH volumes (random vertical rotation).
2. ``lstm_vision``: the vision LSTM on windows of the frozen convnet's per-frame joints
   (``[data] vision_input = "tri_cpm"``: of Tri-CPM's root-relative joints instead, the
   Tri-CPM-LSTM baseline).
   ``lstm_imu``: the IMU LSTM on windows of solved IMU joints or raw IMU orientations.
   (Joint-vector inputs are augmented by the same vertical rotation as their target.)
3. ``fusion``: the dense fusion layer on the two frozen LSTMs' outputs.
4. ``finetune`` (optional): the whole :class:`~synthcap.models.fusion.FusedPoseModel`
   end to end on windows of PVH volumes and IMU inputs.

Later stages name the earlier checkpoints in ``[inputs]``; :func:`~synthcap.models.checkpoint.load_model` rebuilds a
network from any checkpoint.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np
import torch
from torch.utils.data import Subset

from synthcap.data.hdf5_take import open_take, take_paths
from synthcap.datasets.totalcapture.protocol import select_fraction
from synthcap.errors import ConfigError, InputFormatError
from synthcap.models.checkpoint import build_model, frozen_model, stage_checkpoint
from synthcap.models.augment import random_vertical_rotation, rotate_joints, vertical_rotations
from synthcap.models.config import StageConfig, to_table
from synthcap.models.fusion import DenseFusion, FusedPoseModel
from synthcap.models.pvh_net import PVHNet, check_grid, trained_grid
from synthcap.models.temporal import JointLSTM
from synthcap.motion.joint_sets import JOINT_SETS
from synthcap.training.data import PVHDataset, StreamWindows, solved_imu_joints, take_arrays
from synthcap.training.provenance import StaleCheckpointError, upstream_digests
from synthcap.training.trainer import Placement, Task, Trainer, fit_and_finish, placement


# ---------------------------------------------------------------------------- forwards
def _joints(batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
    return batch["joints"], batch["joints_valid"].float()


def _augmented_forward(key: str, rotate: Callable, augment: bool) -> Callable:
    """The forward of a stage whose input ``batch[key]`` and target are turned together by
    ``rotate(x, target, generator)`` when augmenting (training steps only)."""
    def forward(model, batch, generator):
        x, target = batch[key], batch["joints"]
        if augment and generator is not None:
            x, target = rotate(x, target, generator)
        return model(x), target, batch["joints_valid"].float()

    return forward


def _pvh_forward(augment: bool) -> Callable:
    return _augmented_forward("pvh", random_vertical_rotation, augment)


def _rotated_stream(x: torch.Tensor, target: torch.Tensor, generator) -> tuple[torch.Tensor, torch.Tensor]:
    """A window of joint vectors ``(B, f, 3J)`` and its target turned by one random vertical rotation each."""
    angles = torch.rand(x.shape[0], generator=generator, dtype=torch.float64) * (2 * np.pi)
    r = vertical_rotations(angles).to(x.device, x.dtype)
    b, f = x.shape[:2]
    x = rotate_joints(x.reshape(b, -1, 3), r).reshape(b, f, -1)
    return x, rotate_joints(target, r)


def _stream_forward(augment: bool) -> Callable:
    return _augmented_forward("inputs", _rotated_stream, augment)


def _fusion_forward(model, batch, generator):
    return model(batch["vision"].view_as(batch["joints"]), batch["imu"].view_as(batch["joints"])), *_joints(batch)


# ---------------------------------------------------------------------------- stream inputs
@torch.no_grad()
def _per_frame_pvh_joints(config: StageConfig, source: str, device: torch.device) -> tuple[list[np.ndarray], dict]:
    """The frozen convnet's joints ``(T_k, 3J)`` for every frame of every take of ``source``."""
    net, state = frozen_model(config.inputs.pvh_net, "pvh_net", device)
    channels = state["config"]["data"]["pvh_channels"]
    data = PVHDataset(source, 1, config.data.joint_set, channels)
    check_grid(trained_grid(state["model_meta"]), data.grid, source, "this data")
    preds, takes = [], []
    for start in range(0, len(data), 64):
        batch = data[list(range(start, min(start + 64, len(data))))]
        preds.append(net(batch["pvh"].to(device)).flatten(1).cpu().numpy())
        takes.append(batch["take_index"].numpy())
    data.close()
    preds, takes = np.concatenate(preds), np.concatenate(takes)
    return [preds[takes == k] for k in range(len(data.base.take_names))], state


def tri_cpm_features(source, joint_set: str, detector: str = "") -> list[np.ndarray]:
    """The Tri-CPM-LSTM input of every take, in the Dataset's take order.

    Args:
        source: take files (:func:`~synthcap.data.hdf5_take.take_paths`).
        joint_set: the triangulated joints (J).
        detector: the detector preset the 2D detections are re-simulated with ("": each take's own).

    Returns:
        One ``(T_k, 3J)`` float32 array per take: root-relative Tri-CPM joints, metres
        (:func:`synthcap.baselines.tri_cpm.tri_cpm_stream`).
    """
    # deferred: mujoco is heavy (the baselines load it; training does not otherwise)
    from synthcap.baselines.tri_cpm import TriCpmConfig, tri_cpm_predictions, tri_cpm_stream

    out = []
    for path in take_paths(source):
        with open_take(path) as take:
            features, _ = tri_cpm_stream(tri_cpm_predictions(take, TriCpmConfig(joint_set, detector or None)), joint_set)
        out.append(features.reshape(len(features), -1).astype(np.float32))
    return out


def _stream_features(config: StageConfig, stream: str, source: str, device: torch.device):
    """Per-take inputs ``(T_k, D)``, joints and validity of ``stream`` (vision / imu)."""
    fields = ("joints", "imu") if stream == "imu" and config.data.imu_input == "raw" else ("joints",)
    names, arrays = take_arrays(source, fields, config.data.joint_set)
    if stream == "vision" and config.data.vision_input == "tri_cpm":
        features = tri_cpm_features(source, config.data.joint_set, config.data.tri_cpm_detector)
    elif stream == "vision":
        features, _ = _per_frame_pvh_joints(config, source, device)
    elif config.data.imu_input == "raw":
        features = [q.reshape(len(q), -1) for q in arrays["imu_orientation"]]
    else:
        solved = solved_imu_joints(config.data.solved_dir, names, [len(j) for j in arrays["joints"]])
        features = [s.reshape(len(s), -1) for s in solved]
    return features, arrays["joints"], arrays["joints_valid"]


def _stream_windows(config: StageConfig, stream: str, source: str, device: torch.device) -> StreamWindows:
    features, joints, valid = _stream_features(config, stream, source, device)
    return StreamWindows({"inputs": features}, joints, valid, config.temporal.lookback)


def _joint_count(config: StageConfig) -> int:
    if config.data.joint_set not in JOINT_SETS:
        raise ConfigError(f"data.joint_set: unknown joint set {config.data.joint_set!r}")
    return len(JOINT_SETS[config.data.joint_set])


# ---------------------------------------------------------------------------- stages
def _pvh_net_task(config: StageConfig, where: Placement) -> Task:
    train = PVHDataset(config.data.train, 1, config.data.joint_set, config.data.pvh_channels)
    val = PVHDataset(config.data.val, 1, config.data.joint_set, config.data.pvh_channels) if config.data.val else None
    c, *grid = train.volume_shape
    if len(set(grid)) != 1:
        raise InputFormatError(f"PVH volumes must be cubic for the convnet, got {train.volume_shape}", train.base.paths[0])
    net = dataclasses.replace(config.pvh_net, in_channels=c, grid=grid[0], joints=_joint_count(config))
    if val is not None:
        check_grid(train.grid, val.grid, config.data.val, "the validation data")
    torch.manual_seed(config.seed)
    meta = {"kind": "pvh_net", "pvh_net": to_table(net), "grid": train.grid}  # the convnet follows the data's grid
    return Task(PVHNet(net), train, _pvh_forward(config.augment), meta, val)


def _lstm_task(stream: str) -> Callable[[StageConfig, Placement], Task]:
    def build(config: StageConfig, where: Placement) -> Task:
        train = _stream_windows(config, stream, config.data.train, where.device)
        val = _stream_windows(config, stream, config.data.val, where.device) if config.data.val else None
        temporal = dataclasses.replace(config.temporal, input_dim=train.feature_dim("inputs"), joints=_joint_count(config))
        torch.manual_seed(config.seed)
        joint_input = stream == "vision" or config.data.imu_input == "solved"
        meta = {"kind": "lstm", "temporal": to_table(temporal), "stream": stream, "imu_input": config.data.imu_input,
                "vision_input": config.data.vision_input}
        return Task(JointLSTM(temporal), train, _stream_forward(config.augment and joint_input), meta, val)

    return build


@torch.no_grad()
def _lstm_outputs(path: str, stage: str, windows: StreamWindows, device: torch.device) -> np.ndarray:
    net, _ = frozen_model(path, stage, device)
    out = [net(windows[list(range(s, min(s + 256, len(windows))))]["inputs"].to(device)).flatten(1).cpu().numpy()
           for s in range(0, len(windows), 256)]
    return np.concatenate(out)


def _fusion_data(config: StageConfig, source: str, device: torch.device) -> StreamWindows:
    vision_input = stage_checkpoint(config.inputs.lstm_vision, "lstm_vision")["model_meta"].get("vision_input", "pvh_net")
    if vision_input != config.data.vision_input:
        raise ConfigError(f"[data] vision_input = {config.data.vision_input!r}, but the lstm_vision checkpoint was "
                          f"trained on {vision_input!r}: {config.inputs.lstm_vision}")
    vision = _stream_windows(config, "vision", source, device)
    imu = _stream_windows(config, "imu", source, device)
    if not torch.equal(vision.ends, imu.ends):
        raise InputFormatError("vision and IMU windows differ (different look-backs?)", source)
    outputs = {"vision": [_lstm_outputs(config.inputs.lstm_vision, "lstm_vision", vision, device)],
               "imu": [_lstm_outputs(config.inputs.lstm_imu, "lstm_imu", imu, device)]}
    return StreamWindows(outputs, [vision.joints[vision.ends].numpy()], [vision.valid[vision.ends].numpy()], 1)


def _fusion_task(config: StageConfig, where: Placement) -> Task:
    train = _fusion_data(config, config.data.train, where.device)
    val = _fusion_data(config, config.data.val, where.device) if config.data.val else None
    fusion = dataclasses.replace(config.fusion, joints=_joint_count(config))
    torch.manual_seed(config.seed)
    return Task(DenseFusion(fusion), train, _fusion_forward, {"kind": "fusion", "fusion": to_table(fusion)}, val)


class _FinetuneData(torch.utils.data.Dataset):
    """PVH windows with the IMU stream's window of the same frames (raw orientations or solved joints)."""

    def __init__(self, config: StageConfig, source: str):
        self.pvh = PVHDataset(source, config.temporal.lookback, config.data.joint_set, config.data.pvh_channels,
                              imu=config.data.imu_input == "raw")
        self.solved = None
        if config.data.imu_input == "solved":
            names, arrays = take_arrays(source, ("joints",), config.data.joint_set)
            self.solved = [torch.from_numpy(s.reshape(len(s), -1)) for s in
                           solved_imu_joints(config.data.solved_dir, names, [len(j) for j in arrays["joints"]])]

    def __len__(self) -> int:
        return len(self.pvh)

    def __getitem__(self, index) -> dict:
        batch = self.pvh[index if not isinstance(index, (int, np.integer)) else [int(index)]]
        f = self.pvh.window
        if self.solved is None:
            imu = batch.pop("imu_orientation").flatten(2)
            for k in ("imu_acceleration", "imu_gyro", "imu_magnetometer", "imu_valid"):
                batch.pop(k)
        else:
            imu = torch.stack([self.solved[k][t - f + 1 : t + 1] for k, t in
                               zip(batch["take_index"].tolist(), batch["frame"].tolist())])
        batch["imu"] = imu.float()
        return {k: v[0] for k, v in batch.items()} if isinstance(index, (int, np.integer)) else batch


def _finetune_task(config: StageConfig, where: Placement) -> Task:
    metas, nets = {}, []
    for stage in ("pvh_net", "lstm_vision", "lstm_imu", "fusion"):
        state = stage_checkpoint(getattr(config.inputs, stage), stage)
        metas[stage] = state["model_meta"]
        nets.append(build_model(state["model_meta"]))
        nets[-1].load_state_dict(state["model"])
    model = FusedPoseModel(*nets)
    meta = {"kind": "fused", "pvh_net_meta": metas["pvh_net"], "vision_meta": metas["lstm_vision"],
            "imu_meta": metas["lstm_imu"], "fusion_meta": metas["fusion"]}
    val = _FinetuneData(config, config.data.val) if config.data.val else None
    train = _FinetuneData(config, config.data.train)
    for data, source in ((train, config.data.train), (val, config.data.val)):
        if data is not None:
            check_grid(trained_grid(metas["pvh_net"]), data.pvh.grid, source, "this data")

    def forward(model, batch, generator):
        return model(batch["pvh"], batch["imu"]), *_joints(batch)

    return Task(model, train, forward, meta, val)


STAGE_BUILDERS: dict[str, Callable[[StageConfig, Placement], Task]] = {
    "pvh_net": _pvh_net_task, "lstm_vision": _lstm_task("vision"), "lstm_imu": _lstm_task("imu"),
    "fusion": _fusion_task, "finetune": _finetune_task,
}


def stage_inputs(config: StageConfig) -> list[tuple[str, str]]:
    """The ``[inputs]`` checkpoints ``(name, path)`` that the stage of ``config`` reads (a
    Tri-CPM-input stage reads no convnet)."""
    reads = {"pvh_net": (), "lstm_imu": (), "finetune": ("pvh_net", "lstm_vision", "lstm_imu", "fusion"),
             "lstm_vision": ("pvh_net",), "fusion": ("pvh_net", "lstm_vision", "lstm_imu")}[config.stage]
    if config.data.vision_input == "tri_cpm":
        reads = tuple(r for r in reads if r != "pvh_net")
    return [(name, getattr(config.inputs, name)) for name in reads]


def fraction_task(task: Task, fraction: float, seed: int) -> tuple[Task, np.ndarray]:
    """The task trained on a fraction of its items.

    Args:
        task: the stage's task.
        fraction: the share of training items kept, in (0, 1] (1: all).
        seed: the seed of :func:`~synthcap.datasets.totalcapture.protocol.select_fraction`.

    Returns:
        ``(task, kept item indices)``.
    """
    keep = select_fraction(len(task.train), fraction, seed)
    if fraction >= 1.0:
        return task, keep
    return dataclasses.replace(task, train=Subset(task.train, keep.tolist())), keep


def build_task(config: StageConfig, where: Placement | None = None) -> Task:
    """The :class:`Task` of the stage ``config`` (loads and freezes the upstream checkpoints), on
    its ``data.fraction`` of the training items, placed as ``where`` says (None: rank 0 on CPU)."""
    task = STAGE_BUILDERS[config.stage](config, where or Placement())
    task, _ = fraction_task(task, config.data.fraction, config.data.fraction_seed)
    return dataclasses.replace(task, upstream=upstream_digests(stage_inputs(config)))


def run_stage(config: StageConfig, resume: bool = True, steps: int | None = None, device: str = "auto",
              restart_stale: bool = False) -> dict[str, float]:
    """Build, (resume,) train and checkpoint one stage. Under torchrun, DDP.

    Args:
        config: the stage config.
        resume: continue ``out_dir``'s ``last.pt`` when there is one.
        steps: stop after that many steps in total (the learning-rate schedule still spans
            ``config.optim.steps``; ``synthcap train --steps`` changes the config instead).
        device: ``"auto"``, ``"cpu"`` or ``"cuda"`` (:func:`~synthcap.training.trainer.placement`).
        restart_stale: start over, instead of refusing, when the checkpoint was trained with
            another config or on other upstream checkpoints.

    Returns:
        The final metrics (``train/loss`` m^2, ``train/mpjpe_mm``, ``val/mpjpe_mm`` mm, ...).

    Raises:
        StaleCheckpointError: the checkpoint is stale and not ``restart_stale``.
        ConfigError: bad data, inputs or device.
    """
    where = placement(device)
    trainer = Trainer(config, build_task(config, where), where)
    if resume:
        try:
            trainer.resume()
        except StaleCheckpointError as exc:
            if not restart_stale:
                raise
            if where.main:
                print(f"{config.stage}: starting over: {'; '.join(exc.changes)}", flush=True)
    return fit_and_finish(trainer, steps)
