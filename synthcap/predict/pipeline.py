"""The whole inference pipeline of Fig. 3, streaming frame by frame or over a take.

Per frame t of a take:

- **vision**: the multi-channel PVH of the frame (the take's stored PVH when its file has one,
  otherwise computed from the frame's mattes and semantic channels with the take's cameras,
  exactly as the generator stores it: centred by :class:`~synthcap.vision.centring.MatteCentring`,
  on the grid the convnet was trained on, :attr:`PosePipeline.grid`: the default 30^3 over 2 m or the
  ``[output] pvh_resolution / pvh_size`` of its training takes; :class:`~synthcap.vision.frame_hull.FrameHull`;
  a stored PVH of another grid is refused), the channels the convnet was trained on, then the convnet
  -> ``PVH`` joints;
- **IMU**: the kinematic solve of the frame (:class:`~synthcap.solve.take_solve.TakeSolveStream`,
  causal) -> ``Solved IMU`` joints;
- **temporal**: each stream's LSTM over the last ``f`` (look-back) frames' features, run from a
  zero state as in training (the trainer sees windows of ``f`` frames ending at frame t); the
  first ``f - 1`` frames of a take use the shorter window of the frames so far. The IMU LSTM's
  input is the raw global IMU orientations (13 x wxyz, NaN -> 0) or the solved TC21 joints
  (root-relative, 21 x 3), as its checkpoint's ``imu_input`` says -> ``PVH-LSTM``, ``IMU-LSTM``.
  Streaming keeps the ``f`` windows in flight and advances them together
  (:class:`LookbackStream`: one batched step per frame, the same numbers);
- **fusion**: the mean of the two LSTMs (``Averaged fusion``) and the trained dense layer
  (``Dense fusion``); a fine-tuned end-to-end checkpoint gives every row from its own nets.

Output: per row, joints ``(J, 3)`` of the checkpoints' joint set in world metres: the
root-relative estimate plus a ground-truth-free root, the PVH volume's centre (from the mattes:
the frame the convnet predicts in) when the pipeline runs the convnet, else the origin (the IMUs
do not observe the root position). Evaluation is root-relative, so the root does not change MPJPE.
Beside the joints, each row's trust (:mod:`synthcap.predict.trust`: a sensor out, an empty or
holed hull, an LSTM window over such frames, a fusion far from its trusted streams):
:meth:`PosePipeline.predict_take_trusted` per take, :attr:`PosePipeline.last_trust` per frame.

:meth:`PosePipeline.predict_take` computes a whole take batched and gives the numbers of
:meth:`PosePipeline.step` called frame by frame (float tolerance). Speed: ``parallel`` runs the
IMU branch and the vision LSTM's hidden-state terms (:meth:`LookbackStream.prepare`) in a worker
thread beside the PVH and the convnet; :meth:`PosePipeline.stream` with a ``vision_process``
runs the convnet and the vision LSTM in a second process, a frame behind
(:mod:`synthcap.predict.vision_process`); :mod:`synthcap.predict.speed` has the CPU options
for the nets; ``scripts/bench_infer.py`` measures them.
"""

from __future__ import annotations

import dataclasses
import json
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Callable, Iterator

import numpy as np
import torch
from tqdm import tqdm

from synthcap.atomic_write import write_atomic
from synthcap.data.hdf5_take import camera_to_dict, stored_grid
from synthcap.data.sample import Sample, Take, TakeInfo, select_joints
from synthcap.errors import ConfigError, InputFormatError
from synthcap.models.pvh_net import check_grid, trained_grid
from synthcap.predict.rows import AVERAGED, DENSE, IMU_LSTM, PVH, PVH_LSTM, ROWS, SOLVED_IMU
from synthcap.predict.trust import RowTrust
from synthcap.solve.take_solve import TakeSolveConfig, TakeSolveStream, performer
from synthcap.training.data import CHANNELS
from synthcap.models.checkpoint import load_model
from synthcap.validity import JointTrust, trust_keys
from synthcap.vision.frame_hull import FrameHull
from synthcap.vision.hull_support import hull_support, views_with_foreground
from synthcap.vision.voxel_grid import DEFAULT_RESOLUTION, VoxelGrid, grid_of_record, grid_record

STAGES = ("pvh_net", "lstm_vision", "lstm_imu", "fusion", "finetune")
# The upstream checkpoints a stage's [inputs] names (and that inference needs).
UPSTREAM = {"pvh_net": (), "lstm_vision": ("pvh_net",), "lstm_imu": (), "fusion": ("lstm_vision", "lstm_imu"), "finetune": ()}
CHUNK = 64


def _state(path: str | Path, stage: str | None = None) -> dict:
    """A checkpoint's dict (InputFormatError naming the file if it is not one)."""
    path = Path(path)
    if not path.is_file():
        raise InputFormatError(f"no checkpoint here{f' (the {stage!r} stage)' if stage else ''}", path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises many types for a file that is not a checkpoint
        raise InputFormatError(f"not a readable checkpoint ({type(exc).__name__}: {exc})", path) from None
    if not isinstance(state, dict) or state.get("stage") not in STAGES or "model_meta" not in state:
        raise InputFormatError(f"not a synthcap stage checkpoint (expected one of the stages {STAGES})", path)
    if stage is not None and state["stage"] != stage:
        raise InputFormatError(f"expected a checkpoint of stage {stage!r}, got {state['stage']!r}", path)
    return state


@dataclass(frozen=True)
class PipelineCheckpoints:
    """The stage checkpoints of a pipeline (``""``: not used) and the IMU solve."""

    pvh_net: str = ""
    lstm_vision: str = ""
    lstm_imu: str = ""
    fusion: str = ""
    finetune: str = ""
    solve: TakeSolveConfig = field(default_factory=TakeSolveConfig)

    @classmethod
    def from_checkpoint(cls, path: str | Path, solve: TakeSolveConfig | None = None) -> "PipelineCheckpoints":
        """The checkpoints reachable from one stage checkpoint through the ``[inputs]`` its
        config recorded (a fusion checkpoint gives all four).

        Args:
            path: a stage checkpoint (``.pt``).
            solve: the IMU solve; None: the solve that wrote the IMU LSTM's training files
                (their stored config) when it was trained on solved joints, else the default.

        Returns:
            The :class:`PipelineCheckpoints` (``""`` for a stage the chain does not reach).

        Raises:
            InputFormatError: a checkpoint records no upstream it needs, or names a missing file.
        """
        found: dict[str, str] = {}
        _collect(Path(path), found)
        if solve is None:
            solve = _training_solve(found.get("lstm_imu") or found.get("finetune", ""))
        return cls(**found, solve=solve)


def _collect(path: Path, found: dict[str, str]) -> None:
    state = _state(path)
    stage = state["stage"]
    found.setdefault(stage, str(path))
    inputs = state.get("config", {}).get("inputs", {})
    for upstream in UPSTREAM[stage]:
        if upstream in found:
            continue
        if not inputs.get(upstream):
            raise InputFormatError(f"the {stage!r} checkpoint records no [inputs] {upstream} checkpoint", path)
        if not Path(inputs[upstream]).is_file():
            raise InputFormatError(f"the {stage!r} checkpoint names [inputs] {upstream} = {inputs[upstream]!r}, which is "
                                   "not there (relative paths start from the folder training ran in)", path)
        _collect(Path(inputs[upstream]), found)


def _training_solve(path: str) -> TakeSolveConfig:
    """The TakeSolveConfig stored in the solved-IMU files an IMU LSTM was trained on (the
    default when it was trained on raw orientations or the files say nothing)."""
    if not path:
        return TakeSolveConfig()
    data = _state(path)["config"].get("data", {})
    if data.get("imu_input") != "solved" or not data.get("solved_dir"):
        return TakeSolveConfig()
    folder = Path(data["solved_dir"])
    for file in sorted(folder.glob("*.npz"))[:1]:
        with np.load(file) as z:
            if "config" not in z.files:
                break
            table = json.loads(str(z["config"]))
        known = {f.name for f in dataclasses.fields(TakeSolveConfig)}
        values = {k: v for k, v in table.items() if k in known}
        if values.get("prior"):
            prior = next((p for p in (folder / values["prior"], folder.parent / values["prior"]) if p.is_file()), None)
            if prior is None:
                raise ConfigError(f"the IMU LSTM was trained on joints solved with the prior {values['prior']!r}, "
                                  f"not found beside {folder}: pass the prior (--prior)")
            values["prior"] = str(prior)
        return TakeSolveConfig(**values)
    return TakeSolveConfig()


# ---------------------------------------------------------------------------- the networks
@dataclass
class PipelineNets:
    """The networks of a pipeline (None: not used) and what their training fixed: the joint
    set, the convnet's PVH channels (``all``/``matte``/``semantic``), the IMU LSTM's input
    (``raw``/``solved``) and the LSTMs' look-back."""

    pvh_net: torch.nn.Module | None = None
    lstm_vision: torch.nn.Module | None = None
    lstm_imu: torch.nn.Module | None = None
    fusion: torch.nn.Module | None = None
    joint_set: str = "tc17"
    channels: str = "all"
    imu_input: str = "raw"
    lookback: int = 5
    pvh_meta: dict = field(default_factory=dict)  # the convnet checkpoint's model_meta (its grid; {}: none)

    def __post_init__(self) -> None:
        # Nets built without a checkpoint: the convnet's input size over the default cube, taken
        # here because the speed options' traced / scripted copies have no ``config``.
        if not self.pvh_meta and self.pvh_net is not None and hasattr(self.pvh_net, "config"):
            self.pvh_meta = {"pvh_net": {"grid": int(self.pvh_net.config.grid)}}


def _config_of(model: torch.nn.Module) -> dict:
    return model.checkpoint["config"]


def _load_nets(checkpoints: PipelineCheckpoints, device: torch.device) -> PipelineNets:
    nets = PipelineNets()
    configs = []
    if checkpoints.finetune:
        _state(checkpoints.finetune, "finetune")
        fused = load_model(checkpoints.finetune, device)
        nets.pvh_net, nets.lstm_vision, nets.lstm_imu, nets.fusion = fused.pvh_net, fused.vision_lstm, fused.imu_lstm, fused.fusion
        meta = fused.checkpoint["model_meta"]
        nets.pvh_meta = meta["pvh_net_meta"]
        configs.append(_config_of(fused))
        nets.imu_input = meta["imu_meta"].get("imu_input", "raw")
        nets.channels = configs[0]["data"]["pvh_channels"]
        vision_meta = meta["vision_meta"]
    else:
        for stage in ("pvh_net", "lstm_vision", "lstm_imu", "fusion"):
            path = getattr(checkpoints, stage)
            if path:
                _state(path, stage)
                setattr(nets, stage, load_model(path, device))
                configs.append(_config_of(getattr(nets, stage)))
        if nets.lstm_vision is not None and nets.pvh_net is None:
            raise ConfigError("the vision LSTM needs the PVH convnet checkpoint (pvh_net)")
        if nets.fusion is not None and (nets.lstm_vision is None or nets.lstm_imu is None):
            raise ConfigError("dense fusion needs both LSTM checkpoints (lstm_vision, lstm_imu)")
        if nets.pvh_net is not None:
            nets.channels = _config_of(nets.pvh_net)["data"]["pvh_channels"]
            nets.pvh_meta = nets.pvh_net.checkpoint["model_meta"]
        if nets.lstm_imu is not None:
            nets.imu_input = nets.lstm_imu.checkpoint["model_meta"].get("imu_input", "raw")
        vision_meta = nets.lstm_vision.checkpoint["model_meta"] if nets.lstm_vision is not None else {}
    if vision_meta.get("vision_input", "pvh_net") != "pvh_net":
        raise ConfigError(f"the vision LSTM was trained on {vision_meta['vision_input']!r} joints: the pipeline "
                          "streams the PVH convnet's (Tri-CPM-LSTM rows: synthcap predict-rows)")
    sets = {c["data"]["joint_set"] for c in configs}
    if len(sets) > 1:
        raise ConfigError(f"the checkpoints were trained on different joint sets {sorted(sets)}")
    nets.joint_set = sets.pop() if sets else "tc17"
    lookbacks = {m.config.lookback for m in (nets.lstm_vision, nets.lstm_imu) if m is not None}
    if len(lookbacks) > 1:
        raise ConfigError(f"the two LSTMs have different look-backs {sorted(lookbacks)}")
    nets.lookback = lookbacks.pop() if lookbacks else 5
    return nets


def _pruned(nets: PipelineNets, rows: set[str]) -> PipelineNets:
    """``nets`` without the networks none of ``rows`` needs."""
    fused = {AVERAGED, DENSE}
    return dataclasses.replace(
        nets, pvh_net=nets.pvh_net if rows & {PVH, PVH_LSTM} | (rows & fused) else None,
        lstm_vision=nets.lstm_vision if rows & {PVH_LSTM} | (rows & fused) else None,
        lstm_imu=nets.lstm_imu if rows & {IMU_LSTM} | (rows & fused) else None,
        fusion=nets.fusion if DENSE in rows else None)


Cells = list[tuple[Callable[[torch.Tensor], torch.Tensor], Callable[[torch.Tensor], torch.Tensor], torch.Tensor]]


def float_cells(lstm: torch.nn.LSTM) -> Cells:
    """The cells of a plain ``nn.LSTM``, one ``(input term, hidden term, bias)`` per layer.

    Args:
        lstm: a unidirectional ``nn.LSTM`` with biases and no projection.

    Returns:
        Per layer: ``x -> W_ih x``, ``h -> W_hh h + b_ih + b_hh`` and the summed biases
        ``(4 hidden,)`` (the term of a zero state), gate order i, f, g, o.

    Raises:
        ConfigError: the LSTM has projections, no biases or two directions.
    """
    if lstm.proj_size or not lstm.bias or lstm.bidirectional:
        raise ConfigError("LookbackStream runs plain unidirectional LSTM cells with biases")
    cells = []
    for k in range(lstm.num_layers):
        w_ih, w_hh = getattr(lstm, f"weight_ih_l{k}").detach(), getattr(lstm, f"weight_hh_l{k}").detach()
        bias = (getattr(lstm, f"bias_ih_l{k}") + getattr(lstm, f"bias_hh_l{k}")).detach()
        cells.append((partial(torch.nn.functional.linear, weight=w_ih),
                      partial(torch.nn.functional.linear, weight=w_hh, bias=bias), bias))
    return cells


class LookbackStream:
    """A :class:`~synthcap.models.temporal.JointLSTM` over the look-back window of ``f``
    frames ending at each pushed frame, from a zero state (as trained; the first frames: the
    window of the frames so far), computed incrementally: the windows in flight (one starting
    at each of the last ``f`` frames) advance one step per frame together, as one batch of
    the same cells, so each frame reads the LSTM's weights once instead of ``f`` times (the
    same numbers as running each window, float tolerance).

    The cells are run here (torch's gate order i, f, g, o), not by torch's CPU ``nn.LSTM``
    (oneDNN, which re-lays the weights out on every call: about twice the cost of one step of a
    few windows on one thread). Each layer's gates are its hidden-state term, which does not
    depend on the new frame (:meth:`prepare`: two thirds of the weights, computable while the
    frame's features are being made), plus its input term: the first layer's is one row, the
    same for every window."""

    def __init__(self, lstm: torch.nn.Module, lookback: int):
        self.lstm, self.f = lstm, lookback
        # A net of synthcap.predict.speed may bring its own (int8) products.
        self.cells = lstm.stream_cells() if hasattr(lstm, "stream_cells") else float_cells(lstm.lstm)
        self.state: tuple[torch.Tensor, torch.Tensor] | None = None  # (layers, windows, hidden), oldest first
        self._hidden: list[torch.Tensor] | None = None  # per layer (windows, 4 hidden): the next frame's hidden terms

    def prepare(self) -> None:
        """Compute the next frame's hidden-state terms (biases included; the new window's are
        the biases alone); :meth:`push` does it itself when not done."""
        if self._hidden is None:
            self._hidden = [bias[None] if self.state is None else torch.cat([hidden(self.state[0][k]), bias[None]])
                            for k, (_, hidden, bias) in enumerate(self.cells)]

    def push(self, x: torch.Tensor) -> torch.Tensor:
        """Advance the windows in flight by one frame.

        Args:
            x: ``(D,)`` the frame's features (the LSTM's input row).

        Returns:
            ``(J, 3)`` joints (root-relative metres) of the window ending at this frame.
        """
        self.prepare()
        hidden, self._hidden = self._hidden, None
        cfg = self.lstm.config
        zero = x.new_zeros(cfg.layers, 1, cfg.hidden)
        c_prev = zero if self.state is None else torch.cat([self.state[1], zero], 1)
        n, inp, hs, cs = c_prev.shape[1], x.reshape(1, -1), [], []
        for k, (input_term, _, _) in enumerate(self.cells):
            i, f, g, o = (input_term(inp) + hidden[k]).chunk(4, 1)
            cs.append(torch.sigmoid(f) * c_prev[k] + torch.sigmoid(i) * torch.tanh(g))
            hs.append(inp := torch.sigmoid(o) * torch.tanh(cs[-1]))
        h, c = torch.stack(hs), torch.stack(cs)
        self.state = (h[:, 1:], c[:, 1:]) if n == self.f else (h, c)
        return self.lstm.output(inp[:1], x.reshape(1, -1))[0]  # window 0: the one ending here


class _Clock:
    """Adds the seconds since the last call to ``timings[part]`` (no-op without timings)."""

    def __init__(self, timings: dict[str, float] | None):
        self.timings = timings
        self.last = time.perf_counter() if timings is not None else 0.0

    def __call__(self, part: str) -> None:
        if self.timings is not None:
            now = time.perf_counter()
            self.timings[part] = self.timings.get(part, 0.0) + now - self.last
            self.last = now

    def merge(self, other: dict[str, float] | None) -> None:
        """Add a worker's part times (they overlapped this thread's)."""
        if self.timings is not None and other:
            for part, seconds in other.items():
                self.timings[part] = self.timings.get(part, 0.0) + seconds
            self.last = time.perf_counter()


# ---------------------------------------------------------------------------- per-take state
def imu_feature(orientation: np.ndarray, solved: np.ndarray | None, imu_input: str,
                device: torch.device | str = "cpu") -> torch.Tensor:
    """The IMU LSTM's per-frame input as the trainer built it (NaN -> 0).

    Args:
        orientation: ``(K, 13, 4)`` wxyz IMU orientations (sensor to IMU world), used when
            ``imu_input`` is ``"raw"``.
        solved: ``(K, 21, 3)`` solved TC21 joints, root-relative metres, used when ``"solved"``.
        imu_input: ``"raw"`` or ``"solved"`` (the IMU LSTM checkpoint's ``data.imu_input``).
        device: where the tensor lives.

    Returns:
        ``(K, D)`` float32, D = 52 (raw) or 63 (solved).
    """
    x = orientation if imu_input == "raw" else solved
    x = np.asarray(x, np.float32).reshape(len(x), -1)
    return torch.from_numpy(np.where(np.isfinite(x), x, np.float32(0.0))).to(device)


class ImuBranch:
    """The IMU half of each frame of one take: the causal solve (``solve``: None when no row
    needs it) and the IMU LSTM over its look-back (``lstm``: None when not used)."""

    def __init__(self, solve: TakeSolveStream | None, lstm: torch.nn.Module | None, imu_input: str,
                 joint_set: str, lookback: int, device: torch.device | str = "cpu"):
        self.solve, self.imu_input, self.joint_set, self.device = solve, imu_input, joint_set, device
        self.stream = None if lstm is None else LookbackStream(lstm, lookback)

    @classmethod
    def for_take(cls, solve_args: tuple | None, nets: PipelineNets, device: torch.device | str = "cpu") -> "ImuBranch":
        """The branch of one take.

        Args:
            solve_args: :class:`~synthcap.solve.take_solve.TakeSolveStream`'s arguments (None: no solve).
            nets: the pipeline's nets (its IMU LSTM, ``imu_input``, joint set and look-back).
            device: where the IMU LSTM runs.

        Returns:
            The :class:`ImuBranch`.
        """
        solve = None if solve_args is None else TakeSolveStream(*solve_args)
        return cls(solve, nets.lstm_imu, nets.imu_input, nets.joint_set, nets.lookback, device)

    def push(self, orientation: np.ndarray, acceleration: np.ndarray, valid: np.ndarray,
             clock: "_Clock | None" = None) -> dict[str, torch.Tensor]:
        """One frame of IMU readings through the solve and the IMU LSTM.

        Args:
            orientation: ``(13, 4)`` wxyz, sensor to IMU world frame.
            acceleration: ``(13, 3)`` m/s^2, sensor frame, gravity included.
            valid: ``(13,)`` bool, the sensors that gave a reading.
            clock: times the parts (None: not timed).

        Returns:
            ``{"Solved IMU": (J, 3), "IMU-LSTM": (J, 3)}`` root-relative metres, the rows it computes.
        """
        out: dict[str, torch.Tensor] = {}
        solved = None
        if self.solve is not None:
            solved = self.solve.push(orientation[None], acceleration[None], valid[None])[0]
            out[SOLVED_IMU] = torch.from_numpy(select_joints(solved, self.joint_set))
            if clock is not None:
                clock("imu_solve")
        if self.stream is not None:
            x = imu_feature(orientation[None], None if solved is None else solved[None], self.imu_input, self.device)
            out[IMU_LSTM] = self.stream.push(x[0])
            if clock is not None:
                clock("lstm_imu")
        return out


class _TakeState:
    """What streaming carries within one take."""

    def __init__(self, info: TakeInfo, take: Take | None, pipeline: "PosePipeline"):
        self.info, self.take, self.next = info, take, 0
        file = getattr(take, "file", None)
        self.stored = file if file is not None and "pvh" in file and "pvh_centres" in file else None
        self.hull: FrameHull | None = None
        if pipeline.needs_volume and self.stored is not None:  # a checkpoint refuses a grid it was not trained on
            check_grid(pipeline.grid, stored_grid(file), file.filename, f"take {info.name!r}")
        if pipeline.needs_volume and self.stored is None:
            self.hull = pipeline.hull_for(info)
        # What builds the take's IMU solve (also in a vision process that runs the IMU branch).
        self.solve_args = None
        if pipeline.solves:
            self.solve_args = (info, performer(take if take is not None else info), pipeline.checkpoints.solve,
                               pipeline.prior)
        n = pipeline.nets
        self.vision = None if n.lstm_vision is None else LookbackStream(n.lstm_vision, n.lookback)
        self.imu = ImuBranch.for_take(self.solve_args, n, pipeline.device)
        self.trust = RowTrust(n.joint_set, n.lookback, n.imu_input, self.imu.solve)


# ---------------------------------------------------------------------------- the pipeline
class PosePipeline:
    """The networks of a set of checkpoints and the IMU solve, run per frame or per take."""

    def __init__(self, checkpoints: PipelineCheckpoints, nets: PipelineNets, device: torch.device | str = "cpu",
                 rows: tuple[str, ...] | None = None):
        self.checkpoints, self.nets, self.device = checkpoints, nets, torch.device(device)
        self.timings: dict[str, float] | None = None  # set to {} to accumulate seconds per part in step()
        self.last_trust: dict[str, JointTrust] = {}  # the trust (1, J) of the rows of the frame last given
        available = tuple(r for r in ROWS if self._available(r))
        if rows is not None:
            missing = [r for r in rows if r not in available]
            if missing:
                raise ConfigError(f"rows {missing} need checkpoints not given; available: {', '.join(available)}")
            self.nets = nets = _pruned(nets, set(rows))
        self.rows = available if rows is None else tuple(r for r in available if r in rows)
        self.solves = SOLVED_IMU in self.rows or (nets.lstm_imu is not None and nets.imu_input == "solved")
        self.prior = checkpoints.solve.load_prior() if self.solves else None
        self._hulls: dict[str, FrameHull] = {}
        self._take: _TakeState | None = None
        # Run the IMU branch (solve + IMU LSTM) and the vision LSTM's hidden-state terms in a
        # worker thread beside the PVH and the convnet (same numbers; faster when a core is free).
        self.parallel = False
        self._pool = None
        # A synthcap.predict.vision_process.VisionProcess running the convnet and the vision
        # LSTM (and maybe the IMU branch) for stream() (the caller starts and closes it).
        self.vision_process = None

    @classmethod
    def load(cls, checkpoints: PipelineCheckpoints | str | Path, device: str | torch.device = "cpu",
             rows: tuple[str, ...] | None = None, grid: VoxelGrid | None = None) -> "PosePipeline":
        """A pipeline from checkpoints.

        Args:
            checkpoints: a :class:`PipelineCheckpoints` or one stage checkpoint, whose recorded
                ``[inputs]`` give the upstream ones.
            device: where the nets run.
            rows: the rows to compute (None: every row they give; the parts no asked row needs
                are not run).
            grid: the PVH grid the caller's config names (None: the convnet's own).

        Returns:
            The :class:`PosePipeline`.

        Raises:
            InputFormatError: a broken checkpoint chain, or ``grid`` is not the convnet's (:meth:`check_grid`).
            ConfigError: a row the checkpoints cannot give.
        """
        if not isinstance(checkpoints, PipelineCheckpoints):
            checkpoints = PipelineCheckpoints.from_checkpoint(checkpoints)
        device = torch.device(device)
        pipeline = cls(checkpoints, _load_nets(checkpoints, device), device, rows)
        pipeline.check_grid(grid)
        return pipeline

    def _available(self, row: str) -> bool:
        n = self.nets
        return {PVH: n.pvh_net is not None, PVH_LSTM: n.lstm_vision is not None, SOLVED_IMU: True,
                IMU_LSTM: n.lstm_imu is not None, AVERAGED: n.lstm_vision is not None and n.lstm_imu is not None,
                DENSE: n.fusion is not None}[row]

    @property
    def needs_volume(self) -> bool:
        """True when the pipeline runs the convnet (and so needs a PVH per frame)."""
        return self.nets.pvh_net is not None

    @property
    def joint_set(self) -> str:
        """The joint set the checkpoints predict (``tc17``, ``tc16`` or ``tc21``)."""
        return self.nets.joint_set

    @property
    def grid(self) -> dict[str, list]:
        """The PVH grid record (:func:`~synthcap.vision.voxel_grid.grid_record`) the convnet was
        trained on: stored volumes must be of it, and the pipeline's own PVH is computed on it
        (nets built without a checkpoint: the convnet's input size over the default 2 m)."""
        return trained_grid(self.nets.pvh_meta or {"pvh_net": {"grid": DEFAULT_RESOLUTION}})

    def check_grid(self, grid: VoxelGrid | None, where: str = "the pipeline config") -> None:
        """Refuse a PVH grid the convnet was not trained on.

        Args:
            grid: a config's grid (None: as trained, nothing to check).
            where: what names the grid in the message.

        Raises:
            InputFormatError: (one line, naming the convnet's checkpoint) another grid.
        """
        if grid is not None and self.needs_volume:
            check_grid(self.grid, grid_record(grid), self.checkpoints.finetune or self.checkpoints.pvh_net, where)

    def hull_for(self, info: TakeInfo) -> FrameHull:
        """The (cached) hull of a take's camera set, on the convnet's :attr:`grid`.

        Args:
            info: the take's constant parts (its calibrated cameras).

        Returns:
            The :class:`~synthcap.vision.frame_hull.FrameHull`, shared by takes of the same cameras.
        """
        key = json.dumps([camera_to_dict(c) for c in info.cameras], default=lambda o: np.asarray(o).tolist())
        if key not in self._hulls:
            self._hulls[key] = FrameHull(info.cameras, grid_of_record(self.grid), self.device)
        return self._hulls[key]

    # ------------------------------------------------------------------ streaming
    def reset(self) -> None:
        """Forget the current take (the next :meth:`step` starts a new one)."""
        self._take = None

    def start(self, take: Take) -> None:
        """Begin streaming ``take`` (gives the stored PVH and, for real takes, the performer's
        skeleton from its ground-truth joints); :meth:`step` also starts a synthetic take itself."""
        self._take = _TakeState(take.info, take, self)

    def step(self, sample: Sample) -> dict[str, np.ndarray]:
        """One streamed frame through every row.

        Frames of a take must come in order from frame 0 (a frame 0 or a new take restarts
        the state); :attr:`last_trust` then holds the frame's trust.

        Args:
            sample: the frame (its mattes, semantic channels and IMU readings).

        Returns:
            Row name -> ``(J, 3)`` joints, world metres (the root: see the module docstring).

        Raises:
            ConfigError: a frame out of order.
        """
        st = self._take
        if st is None or st.info.name != sample.take.name:
            st = self._take = _TakeState(sample.take, None, self)
        elif sample.index == 0 and st.next != 0:
            st = self._take = _TakeState(st.info, st.take, self)
        if sample.index != st.next:
            raise ConfigError(f"take {sample.take.name!r}: frames must be streamed in order, expected frame {st.next}, "
                              f"got {sample.index} (reset() to start again)")
        st.next += 1
        with torch.inference_mode():
            return self._step(st, sample)

    def _volume(self, st: _TakeState, sample: Sample) -> tuple[torch.Tensor | None, np.ndarray]:
        if not self.needs_volume:
            return None, np.zeros(3)
        if st.stored is not None:
            t = sample.index
            return torch.from_numpy(st.stored["pvh"][t].astype(np.float32)), np.asarray(st.stored["pvh_centres"][t])
        if st.hull is not None:
            return st.hull(sample.mattes, sample.semantic)
        return None, np.zeros(3)

    def _step(self, st: _TakeState, sample: Sample) -> dict[str, np.ndarray]:
        clock = _Clock(self.timings)
        if self.parallel and st.imu.solve is not None and self.needs_volume:
            imu = self._executor().submit(self._imu_branch, st, sample, {} if self.timings is not None else None)
            out, root, volume = self._vision_branch(st, sample, clock, imu)
            imu_out, imu_times = imu.result()
            clock.merge(imu_times)
        else:
            out, root, volume = self._vision_branch(st, sample, clock)
            imu_out, _ = self._imu_branch(st, sample, clock.timings, clock)
        out.update(imu_out)
        result = self._result(out, root, st, sample, volume)
        clock("fusion")
        return result

    def _result(self, streams: dict[str, torch.Tensor], root: np.ndarray, st: _TakeState, sample: Sample,
                volume: torch.Tensor | None) -> dict[str, np.ndarray]:
        """One frame's stream outputs + the fusion -> row -> ``(J, 3)`` world metres; sets
        :attr:`last_trust` to the frame's trust."""
        streams.update(self._fused(streams, single=True))
        support = (hull_support(volume[None, 0], streams[PVH][None], grid_of_record(self.grid),
                                views=views_with_foreground(sample.mattes)[None]) if PVH in streams else None)
        self.last_trust = self._trust(st, {k: v[None] for k, v in streams.items()}, sample.imu_orientation[None],
                                      sample.imu_valid[None], support)
        return {r: streams[r].detach().cpu().numpy().astype(np.float64) + root for r in self.rows}

    def _trust(self, st: _TakeState, streams: dict[str, torch.Tensor], orientation: np.ndarray, valid: np.ndarray,
               support: np.ndarray | None) -> dict[str, JointTrust]:
        """The trust of the rows (:mod:`synthcap.predict.trust`) of ``K`` frames in order:
        their ``(K, J, 3)`` stream outputs, IMU samples and the PVH joints' ``(K, J)`` hull support."""
        trust = st.trust.imu(np.asarray(orientation), np.asarray(valid), IMU_LSTM in streams)
        if PVH in streams:
            trust.update(st.trust.vision(support, PVH_LSTM in streams))
        trust.update(RowTrust.fused(streams, trust))
        return {r: trust[r] for r in self.rows}

    def stream(self, take: Take) -> Iterator[dict[str, np.ndarray]]:
        """Every frame of ``take`` in order, as :meth:`step` gives them. With a
        :attr:`vision_process`, frame t's convnet and vision LSTM (and, if it runs them, its IMU
        solve and IMU LSTM) run in it while this process computes frame t's IMU branch (if not)
        and frame t + 1's PVH (:mod:`synthcap.predict.vision_process`): the same numbers, each
        frame yielded once the next frame's PVH is done. Do not mix
        :meth:`step` calls into a stream left suspended (the vision LSTM's state is the worker's)."""
        self.start(take)
        if self.vision_process is None or not self.needs_volume:
            for t in range(take.num_frames):
                yield self.step(take.sample(t, stored=True))
            return
        if self.parallel:
            raise ConfigError("stream(): a vision process and the parallel IMU thread are alternatives; choose one")
        st, worker, in_flight = self._take, self.vision_process, []
        worker.reset(st.solve_args)
        try:
            for t in range(take.num_frames + 1):
                with torch.inference_mode():  # not around the yield: the caller's code is not ours
                    if t < take.num_frames:
                        sample = take.sample(t, stored=True)
                        st.next += 1
                        volume, root = self._volume(st, sample)
                        if worker.runs_imu:
                            worker.send(self._channels(volume), (sample.imu_orientation, sample.imu_acceleration,
                                                                 sample.imu_valid))
                            in_flight.append(({}, root, sample, volume))
                        else:
                            worker.send(self._channels(volume))
                            in_flight.append((self._imu_branch(st, sample, None)[0], root, sample, volume))
                    if t == 0:
                        continue
                    out, root, done, volume = in_flight.pop(0)
                    out.update(worker.receive())
                    result = self._result(out, root, st, done, volume)
                yield result
        finally:
            self._take = None  # the vision LSTM's state is the worker's: step() must start afresh

    def _vision_branch(self, st: _TakeState, sample: Sample, clock: "_Clock",
                       worker=None) -> tuple[dict[str, torch.Tensor], np.ndarray, torch.Tensor | None]:
        """PVH, convnet and vision LSTM of one frame, the frame's root and its volume (``worker``:
        the IMU branch's future, which prepares the vision LSTM's hidden terms)."""
        out: dict[str, torch.Tensor] = {}
        volume, root = self._volume(st, sample)
        clock("pvh")
        if self.nets.pvh_net is not None:
            pvh = self.nets.pvh_net(self._channels(volume)[None].to(self.device))
            out[PVH] = pvh[0]
            clock("convnet")
            if st.vision is not None:
                if worker is not None:
                    worker.result()
                    clock("wait_imu")
                out[PVH_LSTM] = st.vision.push(pvh.flatten())
                clock("lstm_vision")
        return out, root, volume

    def _imu_branch(self, st: _TakeState, sample: Sample, timings: dict | None,
                    clock: "_Clock | None" = None) -> tuple[dict[str, torch.Tensor], dict | None]:
        """IMU solve and IMU LSTM of one frame (in a worker thread when ``parallel``)."""
        clock = clock or _Clock(timings)
        with torch.inference_mode():  # thread-local: also in the worker
            out = st.imu.push(sample.imu_orientation, sample.imu_acceleration, sample.imu_valid, clock)
            if self.parallel and st.vision is not None:
                st.vision.prepare()  # while the main thread runs the PVH and the convnet
                clock("lstm_vision")
        return out, timings

    def _executor(self):
        if self._pool is None:
            self._pool = ThreadPoolExecutor(1, thread_name_prefix="synthcap-imu")
        return self._pool

    def _channels(self, volume: torch.Tensor) -> torch.Tensor:
        return volume[..., CHANNELS[self.nets.channels], :, :, :]

    def _fused(self, streams: dict[str, torch.Tensor], single: bool = False) -> dict[str, torch.Tensor]:
        if PVH_LSTM not in streams or IMU_LSTM not in streams:
            return {}
        v, i = streams[PVH_LSTM], streams[IMU_LSTM]
        if single:
            v, i = v[None], i[None]
        out = {AVERAGED: 0.5 * (v + i)}
        if self.nets.fusion is not None:
            out[DENSE] = self.nets.fusion(v, i)
        return {k: x[0] for k, x in out.items()} if single else out

    # ------------------------------------------------------------------ whole takes
    def predict_take(self, take: Take, progress: bool | None = None) -> dict[str, np.ndarray]:
        """Every frame of ``take``, batched, equal to :meth:`step` over the frames in order.

        Args:
            take: the take (stored PVH when its file has one, else mattes and cameras).
            progress: show a bar over the PVH chunks.

        Returns:
            Row name -> ``(T, J, 3)`` joints, world metres.
        """
        return self.predict_take_trusted(take, progress)[0]

    def predict_take_trusted(self, take: Take, progress: bool | None = None
                             ) -> tuple[dict[str, np.ndarray], dict[str, JointTrust]]:
        """:meth:`predict_take` and the rows' trust (:meth:`step` gives the same frame by
        frame in :attr:`last_trust`).

        Args:
            take: the take.
            progress: show a bar over the PVH chunks.

        Returns:
            ``(joints, trust)``: row -> ``(T, J, 3)`` world metres, and row -> ``(T, J)``
            :class:`~synthcap.validity.JointTrust` (:mod:`synthcap.predict.trust`).
        """
        st = _TakeState(take.info, take, self)
        t_all = take.num_frames
        with torch.inference_mode():
            volumes_j, roots, support = self._take_vision(st, take, progress)
            out: dict[str, torch.Tensor] = {}
            solved = None
            if st.imu.solve is not None:
                solved = st.imu.solve.push(take.imu_orientation, take.imu_acceleration, take.imu_valid)
                out[SOLVED_IMU] = torch.from_numpy(select_joints(solved, self.nets.joint_set))
            if volumes_j is not None:
                out[PVH] = volumes_j
            streams = {}
            if self.nets.lstm_vision is not None:
                streams[PVH_LSTM] = self._windows(self.nets.lstm_vision, volumes_j.flatten(1))
            if self.nets.lstm_imu is not None:
                streams[IMU_LSTM] = self._windows(self.nets.lstm_imu, imu_feature(np.asarray(take.imu_orientation), solved,
                                                                                self.nets.imu_input, self.device))
            out.update(streams)
            out.update(self._fused(streams))
            trust = self._trust(st, {k: v.reshape(t_all, -1, 3) for k, v in out.items()}, take.imu_orientation,
                                take.imu_valid, support)
        joints = {r: out[r].detach().cpu().numpy().astype(np.float64).reshape(t_all, -1, 3) + roots[:, None]
                  for r in self.rows}
        return joints, trust

    def _take_vision(self, st: _TakeState, take: Take, progress) -> tuple[torch.Tensor | None, np.ndarray, np.ndarray | None]:
        """PVH-net joints ``(T, J, 3)`` (None without a convnet), the roots ``(T, 3)`` and the
        joints' hull support ``(T, J)`` (:func:`~synthcap.vision.hull_support.hull_support`)."""
        t_all = take.num_frames
        if not self.needs_volume:
            return None, np.zeros((t_all, 3)), None
        frames = range(0, t_all, CHUNK)
        if progress:
            frames = tqdm(frames, desc=f"{take.info.name}: PVH", unit="chunk")
        joints, roots, support = [], [], []
        for start in frames:
            stop = min(t_all, start + CHUNK)
            if st.stored is not None:
                vol = torch.from_numpy(st.stored["pvh"][start:stop].astype(np.float32))
                roots.append(np.asarray(st.stored["pvh_centres"][start:stop]))
                mattes = take.mattes[start:stop]
            else:
                chunk = [take.sample(t, stored=True) for t in range(start, stop)]  # the file's bytes: read fastest
                pairs = [st.hull(f.mattes, f.semantic) for f in chunk]
                vol = torch.stack([p[0] for p in pairs])
                roots.append(np.stack([p[1] for p in pairs]))
                mattes = np.stack([f.mattes for f in chunk])
            joints.append(self.nets.pvh_net(self._channels(vol).to(self.device)))
            support.append(hull_support(vol[:, 0], joints[-1].reshape(len(vol), -1, 3), grid_of_record(self.grid),
                                        views=views_with_foreground(mattes)))
        return torch.cat(joints), np.concatenate(roots), np.concatenate(support)

    def _windows(self, lstm: torch.nn.Module, features: torch.Tensor) -> torch.Tensor:
        """The LSTM over the look-back window ending at every frame (shorter at the start)."""
        f, t_all = self.nets.lookback, len(features)
        heads = [lstm(features[None, : t + 1]) for t in range(min(f - 1, t_all))]
        full = []
        if t_all >= f:
            windows = features.unfold(0, f, 1).permute(0, 2, 1)  # (T - f + 1, f, D)
            full = [lstm(windows[s : s + 256]) for s in range(0, len(windows), 256)]
        return torch.cat(heads + full)


def write_predictions(path: str | Path, per_take: dict[str, np.ndarray],
                      trust: dict[str, JointTrust] | None = None) -> Path:
    """Write predictions as one ``.npz`` atomically (temp + rename): the file
    ``synthcap evaluate --predictions NAME=PATH.npz`` reads.

    Args:
        path: the ``.npz`` to write (its folder is made).
        per_take: take name -> ``(T, J, 3)`` joints, world metres.
        trust: take name -> ``(T, J)`` :class:`~synthcap.validity.JointTrust`, written as
            ``<take>/valid`` and ``<take>/confidence`` (None: no trust arrays).

    Returns:
        ``path``.

    Raises:
        InputFormatError: joints not ``(T, J, 3)`` or a trust of another ``(T, J)``.
    """
    path = Path(path)
    arrays = {}
    for name, joints in per_take.items():
        a = np.asarray(joints)
        if a.ndim != 3 or a.shape[2] != 3:
            raise InputFormatError(f"predictions of take {name!r} must be (T, J, 3), got {a.shape}", path)
        arrays[name] = np.asarray(joints, np.float64)
        if trust is not None and name in trust:
            if trust[name].shape != a.shape[:2]:
                raise InputFormatError(f"trust of take {name!r} must be {a.shape[:2]}, got {trust[name].shape}", path)
            valid_key, conf_key = trust_keys(name)
            arrays[valid_key], arrays[conf_key] = trust[name].valid, trust[name].confidence
    return write_atomic(path, lambda tmp: np.savez(tmp, **arrays), ".npz")


def row_file_name(row: str) -> str:
    """A file-name slug of the ``row`` name (``"Dense fusion"`` -> ``"dense_fusion"``)."""
    return "".join(c if c.isalnum() else "_" for c in row.lower()).strip("_")
