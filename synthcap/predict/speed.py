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
  in float32: half the bytes and oneDNN's bf16 kernels on CPUs with AVX512-BF16 or AMX (on
  others bf16 is emulated and slower: measure with ``scripts/bench_infer.py``). Combines with
  the trace options (they then trace the bf16 net), not with ``channels_last_3d`` / ``mkldnn``.
"""

from __future__ import annotations

import copy
import dataclasses
import warnings
from typing import Collection, Sequence

import torch
from torch import nn

from synthcap.errors import ConfigError

SPEED_OPTIONS = ("channels_last_3d", "mkldnn", "jit_freeze", "optimize_for_inference")
LOSSY_OPTIONS = ("lstm_int8", "convnet_bf16")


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
        from torch.utils import mkldnn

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
        from torch.ao.quantization import per_channel_dynamic_qconfig, quantize_dynamic

        from synthcap.predict.pipeline import float_cells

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


def speed_up(nets, options: Sequence[str], parts: Collection[str] = NET_PARTS):
    """``nets`` (:class:`~synthcap.predict.pipeline.PipelineNets`) with ``options`` applied to
    the nets named in ``parts`` (new modules; the originals, and the nets not named, are left
    as they are: e.g. the convnet a :class:`~synthcap.predict.vision_process.VisionProcess` runs)."""
    unknown = [o for o in options if o not in SPEED_OPTIONS + LOSSY_OPTIONS]
    if unknown:
        raise ConfigError(f"unknown speed options {unknown}; choose from {', '.join(SPEED_OPTIONS + LOSSY_OPTIONS)}")
    if "convnet_bf16" in options and ("channels_last_3d" in options or "mkldnn" in options):
        raise ConfigError("convnet_bf16 replaces the convnet's layout: not with channels_last_3d or mkldnn")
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
        if any(next(getattr(nets, k).parameters()).device.type != "cpu" for k in lstms):
            raise ConfigError("the lstm_int8 speed option is for CPU networks")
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
