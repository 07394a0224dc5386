"""Averaged fusion (paper Table 6): the per-joint mean of several streams' estimates; the
trust of a fused joint (:func:`fused_trust`, for this and the Dense fusion)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from synthcap.errors import InputFormatError
from synthcap.validity import JointTrust


def average_fusion(estimates: Sequence[np.ndarray], weights: Sequence[float] | None = None) -> np.ndarray:
    """Weighted mean of joint estimates ``(..., J, 3)`` (metres, all in the same frame).

    A stream that is NaN at a joint (e.g. Tri-CPM without enough views) is left out of
    that joint's mean; the result is NaN only where every stream is.

    Args:
        estimates: S arrays of one shape ``(..., J, 3)``, metres, all in one coordinate frame.
        weights: S non-negative weights, not all 0 (default: equal).

    Returns:
        ``(..., J, 3)`` float64 weighted mean over the streams present at each joint.

    Raises:
        InputFormatError: no estimate, a last axis other than 3, or bad weights.
    """
    if not estimates:
        raise InputFormatError("average_fusion needs at least one estimate")
    stack = np.stack([np.asarray(e, dtype=np.float64) for e in estimates])
    if stack.shape[-1] != 3:
        raise InputFormatError(f"average_fusion: estimates must end in 3 coordinates, got shape {stack.shape[1:]}")
    w = np.ones(len(estimates)) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (len(estimates),) or (w < 0).any() or not w.sum() > 0:
        raise InputFormatError(f"average_fusion: need one non-negative weight per estimate, got {weights}")
    present = np.isfinite(stack).all(axis=-1, keepdims=True)
    wk = w.reshape((-1,) + (1,) * (stack.ndim - 1)) * present
    total = wk.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, (np.where(present, stack, 0.0) * wk).sum(axis=0) / total, np.nan)


FUSION_TOLERANCE_M = 0.05


def _segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance ``(...)`` from ``point`` to the segment ``a``-``b`` (all ``(..., 3)``)."""
    ab = b - a
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.clip(np.where((ab * ab).sum(-1) > 0, ((point - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0), 0.0, 1.0)
    return np.linalg.norm(point - (a + s[..., None] * ab), axis=-1)


def fused_trust(fused: np.ndarray, estimates: Sequence[np.ndarray], trusts: Sequence[JointTrust],
                tolerance: float = FUSION_TOLERANCE_M) -> JointTrust:
    """The trust of a fusion of two streams (Averaged or Dense fusion).

    A fused joint is **valid** where it lies within ``tolerance`` metres (default 5 cm) of
    what the trusted streams say about it: of the segment between the two estimates where
    both streams are trusted (a fusion between them is not extrapolating), of the trusted
    stream's estimate where only one is (the untrusted one has not pulled it away); never
    where neither is. Its **confidence** is then the larger confidence of the trusted
    streams, else 0.

    Args:
        fused: ``(T, J, 3)`` fused joints, metres.
        estimates: the two streams' ``(T, J, 3)`` joints (same frame as ``fused``).
        trusts: their ``(T, J)`` trust.
    """
    if len(estimates) != 2 or len(trusts) != 2:
        raise InputFormatError(f"fused_trust: a fusion of two streams, got {len(estimates)} estimates and {len(trusts)} trusts")
    f, (a, b) = np.asarray(fused, np.float64), (np.asarray(e, np.float64) for e in estimates)
    (va, vb), (ca, cb) = (t.valid for t in trusts), (t.confidence for t in trusts)
    near = np.where(va & vb, _segment_distance(f, a, b),
                    np.where(va, np.linalg.norm(f - a, axis=-1), np.linalg.norm(f - b, axis=-1)))
    valid = (va | vb) & (near <= tolerance)
    confidence = np.where(valid, np.maximum(np.where(va, ca, 0.0), np.where(vb, cb, 0.0)), 0.0)
    return JointTrust(valid, confidence)
