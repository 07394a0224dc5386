"""The Tri-CPM-LSTM baseline's predictions: the vision LSTM trained on Tri-CPM joints
(stage ``lstm_vision`` with ``[data] vision_input = "tri_cpm"``) run over a take.

Per frame t the LSTM sees the look-back window of the root-relative Tri-CPM stream
(:func:`synthcap.baselines.tri_cpm.tri_cpm_stream`) ending at t, from a zero state as in
training; the first ``f - 1`` frames use the shorter window of the frames so far (the
convention of :class:`synthcap.predict.pipeline.PosePipeline`, so every row covers the same frames). The output is
root-relative; the Tri-CPM root of the frame (:func:`~synthcap.baselines.tri_cpm.stream_root`)
is added back, so the predictions are world metres like every other row (the evaluation is
root-relative: the root estimate does not change the MPJPE).

``synthcap predict-rows TAKES --checkpoint TRI_CPM_LSTM.pt --out PRED.npz``
(:mod:`synthcap.eval.predict_rows`) writes its ``--predictions`` file for ``synthcap evaluate``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from synthcap.errors import InputFormatError
from synthcap.validity import JointTrust, over_lookback


def lookback_outputs(model, features, batch: int = 256):
    """An LSTM over the look-back window ending at every frame (shorter windows at the start).

    Args:
        model: a :class:`~synthcap.models.temporal.JointLSTM` (its ``config.lookback`` f frames).
        features: ``(T, D)`` float tensor, the per-frame inputs.
        batch: windows per forward call.

    Returns:
        ``(T, J, 3)`` tensor, the model's joints (root-relative metres) of each frame.
    """
    import torch  # deferred: torch is heavy (predict-rows' parser imports this module)

    f, t_all = model.config.lookback, len(features)
    with torch.no_grad():
        heads = [model(features[None, : t + 1]) for t in range(min(f - 1, t_all))]
        windows = features.unfold(0, f, 1).permute(0, 2, 1) if t_all >= f else features[:0, None]
        full = [model(windows[s : s + batch]) for s in range(0, len(windows), batch)]
    return torch.cat(heads + full) if heads or full else features.new_zeros((0, model.config.joints, 3))


TRI_CPM_LSTM = "Tri-CPM-LSTM"


def _meta(checkpoint: str | Path) -> dict:
    import torch  # deferred: torch is heavy (predict-rows' parser imports this module)

    if not Path(checkpoint).is_file():
        raise InputFormatError("no checkpoint here", checkpoint)
    return torch.load(checkpoint, map_location="cpu", weights_only=False).get("model_meta", {})


def is_tri_cpm_lstm(checkpoint: str | Path) -> bool:
    """Whether ``checkpoint`` is an LSTM trained on the Tri-CPM stream."""
    meta = _meta(checkpoint)
    return meta.get("kind") == "lstm" and meta.get("vision_input") == "tri_cpm"


def load_tri_cpm_lstm(checkpoint: str | Path):
    """The Tri-CPM-LSTM network of ``checkpoint``; InputFormatError for any other checkpoint."""
    from synthcap.models.checkpoint import load_model  # deferred: torch is heavy

    if not is_tri_cpm_lstm(checkpoint):
        meta = _meta(checkpoint)
        raise InputFormatError(f"not a Tri-CPM-LSTM checkpoint (kind {meta.get('kind')!r}, vision input "
                               f"{meta.get('vision_input')!r}; expected an lstm_vision stage with vision_input = 'tri_cpm')",
                               checkpoint)
    return load_model(checkpoint)


def tri_cpm_lstm_predictions(take, model) -> np.ndarray:
    """``(T, J, 3)`` world metres: ``model`` (a Tri-CPM-LSTM, :func:`load_tri_cpm_lstm`) on ``take``."""
    return tri_cpm_lstm_trusted(take, model)[0]


def tri_cpm_lstm_trusted(take, model) -> tuple[np.ndarray, JointTrust]:
    """:func:`tri_cpm_lstm_predictions` and their trust: a joint is valid where Tri-CPM
    triangulated it and the root in every frame of the look-back window. The Tri-CPM input is
    re-simulated with the detector the model was trained on (``[data] tri_cpm_detector``; the
    take's own when that was empty).

    Args:
        take: a take with cameras (its detections are re-simulated).
        model: a Tri-CPM-LSTM (:func:`load_tri_cpm_lstm`).

    Returns:
        ``(joints, trust)``: ``(T, J, 3)`` world metres and the ``(T, J)``
        :class:`~synthcap.validity.JointTrust`.
    """
    import torch  # deferred: torch is heavy (predict-rows' parser imports this module)

    # deferred: mujoco and cv2 are heavy (the baselines load them)
    from synthcap.baselines.tri_cpm import TriCpmConfig, tri_cpm_predictions, tri_cpm_stream

    data = model.checkpoint["config"]["data"]
    joint_set, detector = data["joint_set"], data.get("tri_cpm_detector") or None
    tri = tri_cpm_predictions(take, TriCpmConfig(joint_set, detector))
    features, root = tri_cpm_stream(tri, joint_set)
    x = torch.from_numpy(features.reshape(len(features), -1).astype(np.float32))
    found = np.all(np.isfinite(tri), axis=-1)
    found &= found[:, :1]
    trust = over_lookback(JointTrust(found, found.astype(np.float32)), model.config.lookback)
    return lookback_outputs(model, x).numpy().astype(np.float64) + root[:, None], trust


__all__ = ["TRI_CPM_LSTM", "is_tri_cpm_lstm", "load_tri_cpm_lstm", "lookback_outputs", "tri_cpm_lstm_predictions",
           "tri_cpm_lstm_trusted"]
