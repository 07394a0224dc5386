"""CPU speed options for the pipeline's networks that keep their outputs (float tolerance).

Each option turns a :class:`~synthcap.predict.pipeline.PipelineNets` into one whose nets
compute the same function faster on some CPUs (``scripts/bench_infer.py`` measures each one
against the plain eager nets in the same run):

- ``channels_last_3d``: the convnet's weights and input in the NDHWC memory format (oneDNN's
  preferred 3D convolution layout);
- ``mkldnn``: the convnet's convolutions as oneDNN (mkldnn) modules on mkldnn tensors;
- ``jit_freeze``: the convnet and the fusion layer traced and frozen (weights as constants, no
  Python dispatch; the LSTMs stay eager: streaming runs their cells directly,
  :class:`~synthcap.predict.pipeline.LookbackStream`);
- ``optimize_for_inference``: frozen, then ``torch.jit.optimize_for_inference`` (conv +
  ReLU fusion, oneDNN layouts for the convolutions).

:data:`LOSSY_OPTIONS` change the outputs and are only ever opt-in:

- ``lstm_int8``: the streamed LSTM cells' matrix products in int8 (dynamic quantisation:
  weights per output row, each product's input per call; a quarter of the weight bytes, which
  bound the streamed LSTMs, and small enough for the CPU cache). Streaming (:meth:`step`) only:
  :meth:`~synthcap.predict.pipeline.PosePipeline.predict_take` keeps the float LSTMs;
- ``convnet_bf16``: the convnet's weights and activations in bfloat16 (NDHWC), its output back
  in float32: half the bytes and oneDNN's bf16 kernels on CPUs with AVX512-BF16 or AMX.
  Combines with the trace options (they then trace the bf16 net), not with
  ``channels_last_3d`` / ``mkldnn``.

**What the hardware can do** (:func:`check_speed_options`, called by :func:`speed_up` and
before a :class:`~synthcap.predict.vision_process.VisionProcess` starts): an option that
would be slower than the plain nets on this machine is **refused** (a ConfigError with a
one-line reason), decided from the CPU's features (:func:`synthcap.host.cpu_features`, or
an injected set) and the nets' sizes, not by timing a few frames: the decision is the same
on every run of a machine shared with other jobs (timings there swing 2-3x with the load),
costs nothing (timing ``convnet_bf16`` where it is emulated takes ~19 s a frame), and the
rules below are the measurements themselves:

- ``convnet_bf16`` on a CPU needs native bfloat16 units (``avx512_bf16`` or ``amx_bf16``):
  elsewhere oneDNN emulates bf16 and the paper convnet took 19 s a frame instead of 0.1 s
  (issue 18, AVX2 EPYC); on CUDA it needs a device with bf16 (``torch.cuda.is_bf16_supported``);
- ``lstm_int8`` needs an int8 GEMM backend torch dispatches to on this CPU (fbgemm / x86:
  ``avx2``; qnnpack on ARM), and LSTMs whose float cell weights do not fit the CPU's
  caches (at least :data:`INT8_MIN_WEIGHT_BYTES`): the streamed cells are bound by reading
  their weights, which int8 quarters (the paper LSTMs, 67 MB, 5-26x faster with it on the
  AVX2 EPYC, with no VNNI), while for small ones (the ``small`` preset's 0.7 MB) the
  per-call quantisation of the input costs more than it saves (0.4-1.0x there).
"""

from __future__ import annotations

import copy
import dataclasses
import platform
import warnings
from typing import Collection, Sequence

import torch
from torch import nn
from torch.ao.quantization import per_channel_dynamic_qconfig, quantize_dynamic

from synthcap.errors import ConfigError
from synthcap.host import cpu_features
from synthcap.predict.pipeline import float_cells

SPEED_OPTIONS = ("channels_last_3d", "mkldnn", "jit_freeze", "optimize_for_inference")
LOSSY_OPTIONS = ("lstm_int8", "convnet_bf16")
# CPU features that run bfloat16 natively (oneDNN's bf16 kernels; elsewhere emulated).
BF16_FEATURES = frozenset({"avx512_bf16", "amx_bf16"})
# Below this many bytes of float32 cell weights an LSTM stays in the caches and int8 loses.
INT8_MIN_WEIGHT_BYTES = 4 * 2**20


class _ChannelsLast(nn.Module):
    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = copy.deepcopy(net).to(memory_format=torch.channels_last_3d)

    def forward(self, volume: torch.Tensor) -> torch.Tensor:
        return self.net(volume.contiguous(memory_format=torch.channels_last_3d))


class _Bfloat16(nn.Module):
    """A convnet run in bfloat16 on ``(B, C, G, G, G)`` float32 volumes; float32 joints out."""

    def __init__(self, net: nn.Module):
        super().__init__()
        self.net = copy.deepcopy(net).to(torch.bfloat16).to(memory_format=torch.channels_last_3d)

    def forward(self, volume: torch.Tensor) -> torch.Tensor:
        return self.net(volume.to(torch.bfloat16).contiguous(memory_format=torch.channels_last_3d)).float()


class _Mkldnn(nn.Module):
    """The PVHNet with its conv/ReLU/pool stack on mkldnn tensors (the dense head as is)."""

    def __init__(self, net: nn.Module):
        super().__init__()
        from torch.utils import mkldnn  # deferred: not loaded by import torch; only for the mkldnn option

        self.features = mkldnn.to_mkldnn(copy.deepcopy(net.features))
        self.head, self.joints = net.head, net.config.joints

    def forward(self, volume: torch.Tensor) -> torch.Tensor:
        x = self.features(volume.to_mkldnn()).to_dense()
        return self.head(x).view(volume.shape[0], self.joints, 3)


class _Int8Cells(nn.Module):
    """A :class:`~synthcap.models.temporal.JointLSTM` whose streamed cells
    (:class:`~synthcap.predict.pipeline.LookbackStream`) multiply in int8; its ``forward`` is
    the float net's."""

    def __init__(self, lstm: nn.Module):
        super().__init__()
        self.net, self.config = lstm, lstm.config
        self.cells = []
        for (input_term, hidden_term, bias) in float_cells(lstm.lstm):
            w_ih, w_hh = input_term.keywords["weight"], hidden_term.keywords["weight"]
            pair = nn.Sequential(nn.Linear(w_ih.shape[1], w_ih.shape[0], bias=False), nn.Linear(w_hh.shape[1], w_hh.shape[0]))
            with torch.no_grad():
                pair[0].weight.copy_(w_ih)
                pair[1].weight.copy_(w_hh)
                pair[1].bias.copy_(bias)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # torch.ao.quantization is deprecated in favour of torchao
                q = quantize_dynamic(pair, {nn.Linear: per_channel_dynamic_qconfig}, dtype=torch.qint8)
            self.cells.append((q[0], q[1], bias))

    def stream_cells(self):
        return self.cells

    def output(self, top: torch.Tensor, last: torch.Tensor) -> torch.Tensor:
        return self.net.output(top, last)

    def forward(self, window: torch.Tensor) -> torch.Tensor:
        return self.net(window)


def _traced(net: nn.Module, example: tuple[torch.Tensor, ...], optimize: bool) -> torch.jit.ScriptModule:
    # The nets' shape checks are Python branches: traced for the example's shapes, which are
    # the only shapes streaming feeds them (one frame).
    with torch.inference_mode(False), torch.no_grad(), warnings.catch_warnings():
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.simplefilter("ignore", DeprecationWarning)  # torch.jit is deprecated in favour of torch.compile
        frozen = torch.jit.freeze(torch.jit.trace(net.eval(), example, check_trace=False))
        return torch.jit.optimize_for_inference(frozen) if optimize else frozen


NET_PARTS = ("pvh_net", "lstm_vision", "lstm_imu", "fusion")


def _device(net: nn.Module | None) -> torch.device | None:
    return None if net is None else next(net.parameters()).device


def cell_weight_bytes(lstm: nn.Module) -> int:
    """Bytes of the float32 weight matrices a streamed step of a JointLSTM reads.

    Args:
        lstm: a :class:`~synthcap.models.temporal.JointLSTM` (its ``lstm`` submodule is read).

    Returns:
        4 x the number of weight-matrix entries, bytes (biases left out).
    """
    return sum(p.numel() * 4 for name, p in lstm.lstm.named_parameters() if name.startswith("weight"))


def check_speed_options(nets, options: Sequence[str], parts: Collection[str] = NET_PARTS,
                        features: Collection[str] | None = None, refuse_slow: bool = True) -> None:
    """Check speed options against the nets and this machine before anything runs.

    Args:
        nets: the :class:`~synthcap.predict.pipeline.PipelineNets`.
        options: speed option names (:data:`SPEED_OPTIONS`, :data:`LOSSY_OPTIONS`).
        parts: the nets the options are for (:data:`NET_PARTS` names).
        features: the CPU's features (:data:`synthcap.host.FEATURES` names; None:
            :func:`synthcap.host.cpu_features`).
        refuse_slow: also refuse an option slower than the plain nets here (module docstring).

    Raises:
        ConfigError: (one line: the option and why) an unknown option, a combination that does
            not go together, an option for another device, or (``refuse_slow``) a slower one.
    """
    unknown = [o for o in options if o not in SPEED_OPTIONS + LOSSY_OPTIONS]
    if unknown:
        raise ConfigError(f"unknown speed options {unknown}; choose from {', '.join(SPEED_OPTIONS + LOSSY_OPTIONS)}")
    if "convnet_bf16" in options and ("channels_last_3d" in options or "mkldnn" in options):
        raise ConfigError("convnet_bf16 replaces the convnet's layout: not with channels_last_3d or mkldnn")
    lstms = [getattr(nets, k) for k in ("lstm_vision", "lstm_imu") if k in parts and getattr(nets, k) is not None]
    if "lstm_int8" in options and any(_device(m).type != "cpu" for m in lstms):
        raise ConfigError("the lstm_int8 speed option is for CPU networks")
    if not refuse_slow:
        return
    if features is None:
        features = cpu_features()
    features = frozenset(features)
    convnet = _device(nets.pvh_net) if "pvh_net" in parts else None
    if "convnet_bf16" in options and convnet is not None:
        if convnet.type == "cuda" and not torch.cuda.is_bf16_supported():
            raise ConfigError(f"speed option convnet_bf16 refused: the CUDA device {convnet} has no bfloat16 support")
        if convnet.type == "cpu" and not features & BF16_FEATURES:
            raise ConfigError("speed option convnet_bf16 refused: this CPU has no bfloat16 units (avx512_bf16 or "
                              "amx_bf16), oneDNN would emulate bf16 (the paper convnet: 19 s a frame instead of 0.1 s)")
    if "lstm_int8" in options and lstms:
        if "avx2" not in features and platform.machine().lower() not in ("arm64", "aarch64"):
            raise ConfigError("speed option lstm_int8 refused: this CPU has no avx2, which torch's x86 int8 GEMM "
                              "(fbgemm) needs")
        small = min(cell_weight_bytes(m) for m in lstms)
        if small < INT8_MIN_WEIGHT_BYTES:
            raise ConfigError(f"speed option lstm_int8 refused: an LSTM's cell weights ({small / 2**20:.1f} MiB) fit "
                              f"the CPU caches (< {INT8_MIN_WEIGHT_BYTES / 2**20:.0f} MiB), where quantising each step "
                              "costs more than int8 saves")


def speed_up(nets, options: Sequence[str], parts: Collection[str] = NET_PARTS, features: Collection[str] | None = None,
             refuse_slow: bool = True):
    """The nets with speed options applied (new modules; the originals, and the nets not
    named, are left as they are: e.g. the convnet a
    :class:`~synthcap.predict.vision_process.VisionProcess` runs).

    Args:
        nets: the :class:`~synthcap.predict.pipeline.PipelineNets`.
        options: speed option names, checked first by :func:`check_speed_options`.
        parts: the nets to convert (:data:`NET_PARTS` names).
        features: the CPU's features for the check (None: this machine's).
        refuse_slow: False applies an option this machine would run slower anyway (only the
            unknown and the incompatible are refused: to time it, as ``scripts/bench_infer.py``
            does, or test its numbers).

    Returns:
        A copy of ``nets`` with the converted modules.

    Raises:
        ConfigError: an option :func:`check_speed_options` refuses.
    """
    check_speed_options(nets, options, parts, features, refuse_slow)
    out = dataclasses.replace(nets)
    trace = "jit_freeze" in options or "optimize_for_inference" in options
    optimize = "optimize_for_inference" in options
    if nets.pvh_net is not None and "pvh_net" in parts:
        out.pvh_net = _convnet(nets.pvh_net, options, trace, optimize)
    if nets.fusion is not None and "fusion" in parts and trace:
        device = next(nets.fusion.parameters()).device
        joints = torch.zeros((1, nets.fusion.config.joints, 3), device=device)
        out.fusion = _traced(nets.fusion, (joints, joints), optimize)
    if "lstm_int8" in options:
        lstms = [k for k in ("lstm_vision", "lstm_imu") if k in parts and getattr(nets, k) is not None]
        for k in lstms:
            setattr(out, k, _Int8Cells(getattr(nets, k)))
    return out


def _convnet(net: nn.Module, options: Sequence[str], trace: bool, optimize: bool) -> nn.Module:
    """The PVH convnet with the convnet options of ``options``."""
    cfg = net.config
    volume = torch.rand((1, cfg.in_channels) + (cfg.grid,) * 3, generator=torch.Generator().manual_seed(0))
    volume = volume.to(next(net.parameters()).device)
    if "mkldnn" in options and volume.device.type != "cpu":
        raise ConfigError("the mkldnn speed option is for CPU networks")
    if "convnet_bf16" in options:
        net = _Bfloat16(net)
    if "channels_last_3d" in options:
        net = _ChannelsLast(net)
    if "mkldnn" in options:
        net = _Mkldnn(net)
    return _traced(net, (volume,), optimize) if trace else net
