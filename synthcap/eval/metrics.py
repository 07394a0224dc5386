"""Pose-error metrics: MPJPE (mm), root-relative by default, and Procrustes-aligned PA-MPJPE.

Inputs are joints ``(T, J, 3)`` in metres of one evaluation set (``tc17`` / ``tc16``; the
root, Hips, is joint 0 of both), estimate and ground truth in the same world frame.
Root-relative errors subtract each skeleton's own root before comparing (DESIGN.md: the
paper's metric); the root itself then has error 0 and still counts as one of the J joints,
as in the paper's 17-joint average.

Missing data:
- a frame whose ground truth lacks any joint (NaN) is *excluded* from every mean and
  counted in :attr:`JointErrors.excluded_frames`;
- a missing estimate (NaN, e.g. a joint Tri-CPM could not triangulate; for root-relative
  errors a missing root removes the whole frame) is left out of the means and counted in
  :attr:`JointErrors.missing`; :attr:`JointErrors.coverage` is the fraction of evaluated
  joint-frames that had an estimate.
Means over takes, joints or motion types pool every joint-frame (frame-weighted), not
means of means. The trusted MPJPE and the coverage (:func:`trusted_share`,
:func:`coverage_results`) are the same pooled means over the joint-frames a method trusts
(:mod:`synthcap.validity`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from synthcap.errors import InputFormatError

ROOT_INDEX = 0  # Hips is the first joint of tc17, tc16 and tc21
MM = 1000.0


def _check(pred: np.ndarray, gt: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pred = np.asarray(pred, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    if gt.ndim != 3 or gt.shape[-1] != 3 or pred.shape != gt.shape:
        raise InputFormatError(f"MPJPE needs estimate and ground truth of equal shape (T, J, 3), got {pred.shape} and {gt.shape}")
    return pred, gt


def root_relative(joints: np.ndarray, root: int = ROOT_INDEX) -> np.ndarray:
    """Joints relative to their root joint.

    Args:
        joints: ``(..., J, 3)`` positions (any unit and frame; metres, world Z-up here).
        root: index of the root joint along J (0: Hips in tc17, tc16, tc21).

    Returns:
        ``(..., J, 3)`` ``joints`` minus ``joints[..., root, :]``; the root row is zero.
    """
    return joints - joints[..., root : root + 1, :]


@dataclass(frozen=True)
class JointErrors:
    """Per-frame, per-joint errors of one estimate against ground truth.

    errors: ``(T, J)`` mm, NaN where not evaluated (excluded frame or missing estimate).
    frame_included: ``(T,)`` bool, False for frames whose ground truth is incomplete.
    estimated: ``(T, J)`` bool, the estimate had the joint (only meaningful in included frames).
    """

    errors: np.ndarray
    frame_included: np.ndarray
    estimated: np.ndarray
    joint_names: tuple[str, ...] = ()

    @property
    def excluded_frames(self) -> int:
        """Number of frames left out because their ground truth has a NaN joint."""
        return int((~self.frame_included).sum())

    @property
    def missing(self) -> int:
        """Number of joint-frames of the included frames without an estimate."""
        return int((~self.estimated[self.frame_included]).sum())

    @property
    def coverage(self) -> float:
        """Fraction (0-1) of the included joint-frames that have an estimate; NaN when none."""
        n = self.estimated[self.frame_included].size
        return float(self.estimated[self.frame_included].mean()) if n else float("nan")

    def per_frame(self) -> np.ndarray:
        """``(T,)`` mean over joints (mm); NaN for frames with nothing evaluated."""
        return _nanmean(self.errors, axis=1)

    def per_joint(self) -> np.ndarray:
        """``(J,)`` mean over frames (mm)."""
        return _nanmean(self.errors, axis=0)

    def mean(self) -> float:
        """MPJPE over every evaluated joint-frame (mm)."""
        return float(_nanmean(self.errors.ravel(), axis=0))

    def total(self) -> tuple[float, int]:
        """(sum of errors mm, number of evaluated joint-frames), for pooling."""
        ok = np.isfinite(self.errors)
        return float(self.errors[ok].sum()), int(ok.sum())


def _nanmean(a: np.ndarray, axis: int) -> np.ndarray:
    ok = np.isfinite(a)
    n = ok.sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.where(ok, a, 0.0).sum(axis=axis) / n, np.nan)


def joint_distances(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Euclidean distance ``(..., J)`` between joints ``(..., J, 3)`` of ``pred`` and ``gt``,
    in their unit (metres), as given (no root alignment, NaN stays NaN)."""
    return np.linalg.norm(np.asarray(pred, dtype=np.float64) - np.asarray(gt, dtype=np.float64), axis=-1)


def joint_errors(pred: np.ndarray, gt: np.ndarray, root_relative_errors: bool = True, root: int = ROOT_INDEX,
                 joint_names: Sequence[str] = ()) -> JointErrors:
    """Euclidean joint errors in mm of ``pred`` against ``gt``.

    Args:
        pred: ``(T, J, 3)`` estimated joints, metres, world frame; NaN where not estimated.
        gt: ``(T, J, 3)`` ground-truth joints, metres, same frame; a NaN removes the frame.
        root_relative_errors: subtract each skeleton's own ``root`` joint first (the paper's metric).
        root: index of the root joint along J.
        joint_names: the J names, kept in the result for the per-joint tables.

    Returns:
        The :class:`JointErrors` (``(T, J)`` mm, NaN where not evaluated).

    Raises:
        InputFormatError: ``pred`` and ``gt`` are not of one shape ``(T, J, 3)``.
    """
    pred, gt = _check(pred, gt)
    included = np.isfinite(gt).all(axis=(1, 2))
    if root_relative_errors:
        pred, gt = root_relative(pred, root), root_relative(gt, root)
    err = joint_distances(pred, gt) * MM
    estimated = np.isfinite(err)
    err = np.where(included[:, None] & estimated, err, np.nan)
    return JointErrors(err, included, estimated, tuple(joint_names))


def mpjpe(pred: np.ndarray, gt: np.ndarray, root_relative_errors: bool = True, root: int = ROOT_INDEX) -> float:
    """Mean per-joint position error in mm (see :func:`joint_errors` for missing data).

    Args:
        pred: ``(T, J, 3)`` estimated joints, metres, world frame.
        gt: ``(T, J, 3)`` ground-truth joints, metres, same frame.
        root_relative_errors: compare root-relative joints (default, the paper's MPJPE).
        root: index of the root joint along J.

    Returns:
        MPJPE in mm over every evaluated joint-frame (NaN when none).

    Raises:
        InputFormatError: the shapes differ or are not ``(T, J, 3)``.
    """
    return joint_errors(pred, gt, root_relative_errors, root).mean()


def procrustes_align(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """``pred (T, J, 3)`` aligned to ``gt`` per frame by the similarity (rotation,
    translation, scale) minimising the squared error (Umeyama); NaN joints of ``pred``
    or ``gt`` are left out of the fit, frames with fewer than 3 common joints give NaN."""
    pred, gt = _check(pred, gt)
    ok = (np.isfinite(pred).all(-1) & np.isfinite(gt).all(-1)).astype(np.float64)[..., None]  # (T, J, 1)
    n = ok.sum(axis=1, keepdims=True)
    p0, g0 = np.where(ok > 0, pred, 0.0), np.where(ok > 0, gt, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mp, mg = (p0 * ok).sum(1, keepdims=True) / n, (g0 * ok).sum(1, keepdims=True) / n
    pc, gc = (p0 - mp) * ok, (g0 - mg) * ok
    H = np.einsum("tji,tjk->tik", pc, gc)
    H = np.where(np.isfinite(H), H, 0.0)
    U, S, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("tij,tjk->tik", U, Vt)))
    D = np.ones_like(S)
    D[:, -1] = d
    R = np.einsum("tij,tj,tjk->tki", U, D, Vt)  # rotation applied as R @ p
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = (S * D).sum(-1) / (pc ** 2).sum(axis=(1, 2))
    aligned = scale[:, None, None] * np.einsum("tij,tkj->tki", R, pred - mp) + mg
    return np.where((n[:, 0, 0] >= 3)[:, None, None], aligned, np.nan)


def pa_joint_errors(pred: np.ndarray, gt: np.ndarray, joint_names: Sequence[str] = ()) -> JointErrors:
    """Joint errors (mm) after per-frame Procrustes alignment (PA-MPJPE).

    Args:
        pred: ``(T, J, 3)`` estimated joints, metres; aligned to ``gt`` per frame by
            :func:`procrustes_align` (rotation, translation, scale).
        gt: ``(T, J, 3)`` ground-truth joints, metres.
        joint_names: the J names, kept in the result.

    Returns:
        The :class:`JointErrors` (``(T, J)`` mm) of the aligned estimate (not root-relative).

    Raises:
        InputFormatError: the shapes differ or are not ``(T, J, 3)``.
    """
    pred, gt = _check(pred, gt)
    return joint_errors(procrustes_align(pred, gt), gt, root_relative_errors=False, joint_names=joint_names)


@dataclass(frozen=True)
class TakeResult:
    """One method on one take: its errors and the labels the tables group by.

    sequence: the column label of the take (e.g. ``"W2"`` or the motion type ``"walk"``);
    split: ``"seen"`` or ``"unseen"`` (subjects).
    """

    method: str
    take: str
    subject: str
    split: str
    sequence: str
    errors: JointErrors


def pooled_mean(results: Iterable[TakeResult]) -> float:
    """MPJPE (mm) over every evaluated joint-frame of ``results`` (NaN when none)."""
    s, n = 0.0, 0
    for r in results:
        ds, dn = r.errors.total()
        s, n = s + ds, n + dn
    return s / n if n else float("nan")


def group_means(results: Sequence[TakeResult], *keys: str) -> dict[tuple[str, ...], float]:
    """Pooled MPJPE (mm) per distinct value of the TakeResult attributes ``keys``.

    Args:
        results: the per-take results to group.
        *keys: :class:`TakeResult` attribute names, e.g. ``"method", "split", "sequence"``.

    Returns:
        ``{(value of each key, ...): pooled MPJPE mm}`` in first-seen order.
    """
    groups: dict[tuple[str, ...], list[TakeResult]] = {}
    for r in results:
        groups.setdefault(tuple(getattr(r, k) for k in keys), []).append(r)
    return {k: pooled_mean(v) for k, v in groups.items()}


def trusted_share(errors: JointErrors, trusted: JointErrors) -> float:
    """Share of the evaluated joint-frames of ``errors`` that ``trusted`` (the same errors
    masked to the trusted joint-frames) keeps (NaN when nothing was evaluated)."""
    n = errors.total()[1]
    return trusted.total()[1] / n if n else float("nan")


def coverage_results(results: Sequence[TakeResult], trusted: Sequence[TakeResult]) -> list[TakeResult]:
    """Results whose "errors" are 100 where a joint-frame is trusted and 0 where it is only
    evaluated: their pooled means (tables, group means) are the coverage in percent.

    Args:
        results: the per-take results of every evaluated joint-frame.
        trusted: the same results, in the same order, masked to the trusted joint-frames.

    Returns:
        One :class:`TakeResult` per pair, its ``errors.errors`` ``(T, J)`` holding 100 / 0 / NaN.
    """
    out = []
    for r, t in zip(results, trusted):
        indicator = np.where(np.isfinite(t.errors.errors), 100.0, np.where(np.isfinite(r.errors.errors), 0.0, np.nan))
        out.append(dataclasses.replace(r, errors=dataclasses.replace(r.errors, errors=indicator)))
    return out


def per_joint_means(results: Sequence[TakeResult]) -> np.ndarray:
    """``(J,)`` pooled per-joint MPJPE (mm) over ``results`` (all of one joint set)."""
    if not results:
        raise InputFormatError("per_joint_means: no results")
    err = np.concatenate([r.errors.errors for r in results], axis=0)
    return _nanmean(err, axis=0)


__all__ = ["JointErrors", "TakeResult", "coverage_results", "group_means", "joint_errors", "mpjpe", "pa_joint_errors", "per_joint_means",
           "pooled_mean", "procrustes_align", "root_relative", "trusted_share"]
