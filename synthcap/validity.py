"""Where an estimated pose is not to be trusted: per-frame, per-joint flags of every stream.

Every pose stream (the IMU solves, the LSTMs, the PVH convnet, the fusions) gives beside its
joints ``(T, J, 3)`` a :class:`JointTrust`: ``valid (T, J)`` bool (True: the estimate of that
joint in that frame rests on the inputs it needs) and ``confidence (T, J)`` float32 in
[0, 1] (the stream's own grade; 1 = all its inputs were there). What each stream checks is
defined where the stream is computed:

- IMU solves (:mod:`synthcap.solve.validity`): a joint is invalid in a frame where a sensor
  that drives it along the kinematic chain has no usable sample (dropout, NaN, not
  calibrated);
- vision (:mod:`synthcap.vision.hull_support`): a frame whose visual hull is empty (a view
  missing or blank empties the product over the views) invalidates every joint; a joint the
  hull does not contain (a matte hole or crop removed its limb) is invalid;
- LSTMs (:func:`over_lookback`): valid where their stream's input was valid in every frame
  of the look-back window;
- fusions (:func:`synthcap.baselines.fusion.fused_trust`): valid where the fused joint lies
  within a tolerance of the trusted streams' estimates.

Files: a predictions ``.npz`` holds ``<take>`` (joints) and, when known, ``<take>/valid`` and
``<take>/confidence`` (:func:`trust_keys`); a solved-IMU file ``joints``, ``valid``,
``confidence``. A file without them is trusted wherever it has an estimate.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synthcap.errors import InputFormatError


@dataclass(frozen=True)
class JointTrust:
    """Per-frame, per-joint trust of one estimate.

    Attributes:
        valid: ``(T, J)`` bool, True where the estimate is to be trusted.
        confidence: ``(T, J)`` float32 in [0, 1], the stream's grade (see the defining module).
    """

    valid: np.ndarray
    confidence: np.ndarray

    def __post_init__(self) -> None:
        valid = np.asarray(self.valid, dtype=bool)
        confidence = np.asarray(self.confidence, dtype=np.float32)
        if valid.ndim != 2 or confidence.shape != valid.shape:
            raise InputFormatError(f"JointTrust: valid and confidence must be (T, J) alike, got {valid.shape}, "
                                   f"{confidence.shape}")
        object.__setattr__(self, "valid", valid)
        object.__setattr__(self, "confidence", confidence)

    @classmethod
    def full(cls, frames: int, joints: int) -> "JointTrust":
        """Everything trusted (a stream with no failure mode of its own).

        Args:
            frames: ``T``.
            joints: ``J``.

        Returns:
            A trust with ``valid`` all True and ``confidence`` all 1, both ``(T, J)``.
        """
        return cls(np.ones((frames, joints), bool), np.ones((frames, joints), np.float32))

    @property
    def shape(self) -> tuple[int, int]:
        """``(T, J)``: frames and joints."""
        return self.valid.shape  # type: ignore[return-value]

    def joints(self, index: np.ndarray) -> "JointTrust":
        """The trust of some joints (e.g. TC21 -> tc17 by :func:`~synthcap.data.sample.joint_indices`).

        Args:
            index: ``(K,)`` joint indices (or a bool mask over ``J``).

        Returns:
            A ``(T, K)`` trust.
        """
        return JointTrust(self.valid[:, index], self.confidence[:, index])

    def frames(self, index) -> "JointTrust":
        """The trust of some frames.

        Args:
            index: a slice or ``(N,)`` frame indices.

        Returns:
            A ``(N, J)`` trust.
        """
        return JointTrust(self.valid[index], self.confidence[index])

    def share(self) -> float:
        """Share of trusted joint-frames (NaN when empty)."""
        return float(self.valid.mean()) if self.valid.size else float("nan")


def concatenate(parts: list[JointTrust]) -> JointTrust:
    """The trust of several chunks of frames, in order.

    Args:
        parts: trusts with the same ``J``.

    Returns:
        One trust of all their frames.
    """
    return JointTrust(np.concatenate([p.valid for p in parts]), np.concatenate([p.confidence for p in parts]))


def over_lookback(trust: JointTrust, lookback: int, before: JointTrust | None = None) -> JointTrust:
    """The trust of an LSTM over the window of ``lookback`` frames ending at each frame.

    Each output frame is the frame-wise minimum over its window (valid: all valid); the window
    is shorter at the start.

    Args:
        trust: the input stream's ``(T, J)`` trust.
        lookback: window length (frames, ``>= 1``).
        before: the up to ``lookback - 1`` frames preceding ``trust`` (streaming in chunks);
            None at the start of a take.

    Returns:
        A ``(T, J)`` trust.

    Raises:
        ValueError: ``lookback < 1``.
    """
    if lookback < 1:
        raise ValueError(f"lookback must be >= 1, got {lookback}")
    head = 0 if before is None else len(before.valid)
    valid = trust.valid if before is None else np.concatenate([before.valid, trust.valid])
    conf = trust.confidence if before is None else np.concatenate([before.confidence, trust.confidence])
    out_valid, out_conf = valid.copy(), conf.copy()
    for lag in range(1, lookback):  # a loop over the look-back, not over frames or joints
        if lag >= len(valid):
            break
        out_valid[lag:] &= valid[:-lag]
        np.minimum(out_conf[lag:], conf[:-lag], out=out_conf[lag:])
    return JointTrust(out_valid[head:], out_conf[head:])


class LookbackTrust:
    """:func:`over_lookback` pushed frame by frame (or in chunks): the same flags.

    Args:
        lookback: window length (frames, ``>= 1``).
    """

    def __init__(self, lookback: int):
        self.lookback = lookback
        self._last: JointTrust | None = None

    def push(self, trust: JointTrust) -> JointTrust:
        """The :func:`over_lookback` trust of the next frames.

        Args:
            trust: the next ``(N, J)`` frames of the input stream's trust.

        Returns:
            Their ``(N, J)`` trust, windows reaching back into earlier pushes.
        """
        out = over_lookback(trust, self.lookback, self._last)
        tail = trust if self._last is None else concatenate([self._last, trust])
        self._last = tail.frames(slice(max(0, len(tail.valid) - (self.lookback - 1)), None))
        return out


def trust_keys(take: str) -> tuple[str, str]:
    """The keys of a take's trust arrays in a predictions ``.npz``.

    Args:
        take: the take's key (its joints' array name).

    Returns:
        ``("<take>/valid", "<take>/confidence")``.
    """
    return f"{take}/valid", f"{take}/confidence"


def is_trust_key(key: str) -> bool:
    """Whether the predictions-file key ``key`` names a trust array (``.../valid``,
    ``.../confidence``), not a take's joints."""
    return key.endswith("/valid") or key.endswith("/confidence")


__all__ = ["JointTrust", "LookbackTrust", "concatenate", "is_trust_key", "over_lookback", "trust_keys"]
