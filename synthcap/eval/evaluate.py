"""Evaluate methods on a folder of take files: Tri-CPM and stored per-frame predictions.

Methods:
- ``Tri-CPM`` (:mod:`synthcap.baselines.tri_cpm`: triangulation of 2D detections
  *re-simulated* from each take's ground truth with the take's detector preset and seed,
  since take files do not store detections; see that module).
- predictions files (``name=path.npz``): one array per take, keyed by the take name,
  ``(T, J, 3)`` world metres of the evaluation set (or ``(T, 21, 3)`` TC21, selected
  here); NaN marks a joint the method did not estimate. ``<take>/valid`` ``(T, J)`` bool
  (optional, :mod:`synthcap.validity`) marks where the method trusts its estimate; without
  it every estimated joint-frame is trusted (Tri-CPM: every triangulated one).

Beside the plain MPJPE (every estimated joint-frame), the tables give the MPJPE over the
*trusted* joint-frames and the *coverage*: the share of the evaluated joint-frames that are
trusted. Errors are root-relative, so a joint-frame counts as trusted when the joint and
the root (Hips) are both trusted in that frame.

Each take's table column is its sequence (``sequence_label(info.motion_type)``: the motion
type of a synthetic take, ``W2`` / ``FS3`` / ``A3`` for TotalCapture) and its split is
``unseen`` when its subject is in ``unseen_subjects``, else ``seen``.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterator, Mapping

import numpy as np

from synthcap.baselines import tri_cpm
from synthcap.baselines.tri_cpm import TriCpmConfig
from synthcap.baselines.triangulation import TriangulationConfig
from synthcap.data.hdf5_take import open_take, take_paths
from synthcap.data.sample import Take, joint_indices
from synthcap.errors import InputFormatError
from synthcap.eval.metrics import (
    ROOT_INDEX, JointErrors, TakeResult, coverage_results, joint_errors, pa_joint_errors, trusted_share,
)
from synthcap.eval.plots import overlay_skeletons, plot_per_frame_errors, save_rgb_png
from synthcap.eval.tables import per_joint_table, per_take_csv, results_table, sequence_label
from synthcap.motion.joint_sets import JOINT_SETS, TC21
from synthcap.npz_input import NpzArrays
from synthcap.validity import JointTrust, is_trust_key, trust_keys
from synthcap.vision.detector2d import Detections2D

TRI_CPM = "Tri-CPM"


@dataclass(frozen=True)
class EvalConfig:
    """What :func:`evaluate_folder` computes and writes.

    joint_set: evaluation joints (``tc17`` as in the paper, or ``tc16``).
    tri_cpm: evaluate the Tri-CPM baseline. detector: preset of its re-simulated
    detections (None: the take's own). seed: detector seed (None: the take's).
    unseen_subjects: subjects whose takes are the ``unseen`` split.
    overlay_frames: frames drawn as skeleton overlays (skipped past a take's end);
    overlay_view: the camera they are drawn in; overlay_crop: zoom onto the person with this
    margin (fraction of the skeleton's height; None: the whole view), 360 rows high.
    """

    joint_set: str = "tc17"
    tri_cpm: bool = True
    detector: str | None = None
    seed: int | None = None
    triangulation: TriangulationConfig = TriangulationConfig()
    unseen_subjects: tuple[str, ...] = ()
    overlay_frames: tuple[int, ...] = (0,)
    overlay_view: int = 0
    overlay_crop: float | None = 0.25
    predictions: Mapping[str, Path] = field(default_factory=dict)


def tri_cpm_config(config: EvalConfig) -> TriCpmConfig:
    """The Tri-CPM settings (joint set, detector, seed, triangulation) of the evaluation ``config``."""
    return TriCpmConfig(config.joint_set, config.detector, config.seed, config.triangulation)


def take_detections(take: Take, config: EvalConfig | TriCpmConfig) -> Iterator[Detections2D]:
    """:func:`synthcap.baselines.tri_cpm.take_detections` of ``take`` with ``config`` (an
    evaluation config is turned into its :func:`tri_cpm_config`): one
    :class:`~synthcap.vision.detector2d.Detections2D` per frame, in the take's pixels."""
    return tri_cpm.take_detections(take, config if isinstance(config, TriCpmConfig) else tri_cpm_config(config))


def tri_cpm_predictions(take: Take, config: EvalConfig | TriCpmConfig) -> np.ndarray:
    """:func:`synthcap.baselines.tri_cpm.tri_cpm_predictions` of ``take`` with ``config`` (an
    evaluation config is turned into its :func:`tri_cpm_config`): ``(T, J, 3)`` world metres,
    NaN where a joint was not triangulated."""
    return tri_cpm.tri_cpm_predictions(take, config if isinstance(config, TriCpmConfig) else tri_cpm_config(config))


def load_predictions(path: Path, take: Take, joint_set: str) -> np.ndarray:
    """The ``(T, J, 3)`` predictions (world metres, ``joint_set``) of ``take`` in the predictions
    ``.npz`` file ``path`` (:func:`load_trusted_predictions` without the trust)."""
    return load_trusted_predictions(path, take, joint_set)[0]


def load_trusted_predictions(path: Path, take: Take, joint_set: str) -> tuple[np.ndarray, JointTrust]:
    """The predictions of one take in a predictions ``.npz`` file, and their trust.

    Args:
        path: the ``.npz`` (take name -> ``(T, J, 3)`` or ``(T, 21, 3)`` metres; optional
            ``<take>/valid`` bool and ``<take>/confidence`` in [0, 1], ``(T, J)``).
        take: the take (its name and frame count T).
        joint_set: the evaluated joints (a TC21 array is cut down to them).

    Returns:
        ``(pred, trust)``: ``(T, J, 3)`` float64 world metres and the ``(T, J)``
        :class:`~synthcap.validity.JointTrust` (without trust arrays: trusted wherever estimated).

    Raises:
        InputFormatError: (naming the file) no array for the take, a wrong shape or dtype, bad trust arrays.
    """
    name, J = take.info.name, len(JOINT_SETS[joint_set])
    with NpzArrays(path, "predictions file") as data:
        if name not in data:
            takes = sorted(k for k in data.files if not is_trust_key(k))
            raise InputFormatError(f"no array for take {name!r} (has {takes[:8]})", path)
        pred, valid_key, conf_key = data[name], *trust_keys(name)
        valid, conf = data.get(valid_key), data.get(conf_key)
    if pred.dtype.kind not in "fiu":
        raise InputFormatError(f"take {name!r}: predictions must be numbers, got dtype {pred.dtype}", path)
    pred = pred.astype(np.float64)
    expected = f"({take.num_frames}, {J}, 3) ({joint_set}) or ({take.num_frames}, 21, 3)"
    if pred.shape not in ((take.num_frames, J, 3), (take.num_frames, len(TC21), 3)):
        raise InputFormatError(f"take {name!r}: predictions have shape {pred.shape}, expected {expected}", path)
    estimated = np.all(np.isfinite(pred), axis=-1)
    valid = estimated if valid is None else _flags(valid, pred.shape[:2], valid_key, path) & estimated
    conf = valid.astype(np.float32) if conf is None else _confidence(conf, pred.shape[:2], conf_key, path)
    trust = JointTrust(valid, conf)
    if pred.shape[1] != J:
        pred, trust = pred[:, joint_indices(joint_set)], trust.joints(joint_indices(joint_set))
    return pred, trust


def _flags(valid: np.ndarray, shape: tuple[int, int], key: str, path: Path) -> np.ndarray:
    if valid.shape != shape or valid.dtype.kind not in "biu" or not np.isin(valid, (0, 1)).all():
        raise InputFormatError(f"{key!r} must be {shape} booleans (or 0 / 1), got {valid.shape} {valid.dtype}", path)
    return valid.astype(bool)


def _confidence(conf: np.ndarray, shape: tuple[int, int], key: str, path: Path) -> np.ndarray:
    if conf.shape != shape or conf.dtype.kind not in "fiu" or not ((conf >= 0) & (conf <= 1)).all():
        raise InputFormatError(f"{key!r} must be {shape} numbers in [0, 1], got {conf.shape} {conf.dtype}", path)
    return conf.astype(np.float32)


@dataclass
class Evaluation:
    """Everything :func:`evaluate_takes` computed: MPJPE and PA-MPJPE results per method and
    take, the same over the trusted joint-frames (``trusted_results``; the others NaN) and
    over the untrusted ones (``flagged_results``), and the trust of each method's estimates."""

    joint_set: str
    results: list[TakeResult] = field(default_factory=list)
    pa_results: list[TakeResult] = field(default_factory=list)
    trusted_results: list[TakeResult] = field(default_factory=list)
    flagged_results: list[TakeResult] = field(default_factory=list)
    predictions: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)  # method -> take -> (T, J, 3)
    trust: dict[str, dict[str, JointTrust]] = field(default_factory=dict)  # method -> take -> (T, J)


Method = Callable[[Take], tuple[np.ndarray, JointTrust]]


def _estimated(pred: np.ndarray) -> tuple[np.ndarray, JointTrust]:
    """A method without flags of its own: trusted wherever it estimated a joint."""
    valid = np.all(np.isfinite(pred), axis=-1)
    return pred, JointTrust(valid, valid.astype(np.float32))


def _methods(config: EvalConfig) -> dict[str, Method]:
    methods: dict[str, Method] = {}
    if config.tri_cpm:
        methods[TRI_CPM] = lambda take: _estimated(tri_cpm_predictions(take, config))
    for name, path in config.predictions.items():
        methods[name] = lambda take, path=Path(path): load_trusted_predictions(path, take, config.joint_set)
    if not methods:
        raise InputFormatError("nothing to evaluate: enable Tri-CPM or give --predictions")
    return methods


def trusted_frames(trust: JointTrust, root: int = ROOT_INDEX) -> np.ndarray:
    """Joint-frames whose root-relative error rests on trusted estimates.

    Args:
        trust: the ``(T, J)`` trust of one method's estimates.
        root: index of the root joint along J.

    Returns:
        ``(T, J)`` bool: the joint and the root both trusted.
    """
    return trust.valid & trust.valid[:, root : root + 1]


def _masked(errors: JointErrors, keep: np.ndarray) -> JointErrors:
    return dataclasses.replace(errors, errors=np.where(keep, errors.errors, np.nan))


def evaluate_take(take: Take, config: EvalConfig, evaluation: Evaluation, figures: Path | None = None) -> None:
    """Evaluate every method on one take, appending to ``evaluation``.

    Args:
        take: the take (ground truth ``joints`` in world metres).
        config: the methods (Tri-CPM, predictions files), joint set and unseen subjects.
        evaluation: what the results are appended to.
        figures: folder for the per-frame plot and overlays (None: none written).

    Raises:
        InputFormatError: nothing to evaluate, or a bad predictions file.
    """
    info = take.info
    gt = np.asarray(take.joints)[:, joint_indices(config.joint_set)]
    names = JOINT_SETS[config.joint_set]
    split = "unseen" if info.subject in config.unseen_subjects else "seen"
    labels = dict(take=info.name, subject=info.subject, split=split, sequence=sequence_label(info.motion_type or info.name))
    for method, predict in _methods(config).items():
        pred, trust = predict(take)
        evaluation.predictions.setdefault(method, {})[info.name] = pred
        evaluation.trust.setdefault(method, {})[info.name] = trust
        errors, trusted = joint_errors(pred, gt, joint_names=names), trusted_frames(trust)
        evaluation.results.append(TakeResult(method, errors=errors, **labels))
        evaluation.pa_results.append(TakeResult(method, errors=pa_joint_errors(pred, gt, names), **labels))
        evaluation.trusted_results.append(TakeResult(method, errors=_masked(errors, trusted), **labels))
        evaluation.flagged_results.append(TakeResult(method, errors=_masked(errors, ~trusted), **labels))
    if figures is not None:
        write_take_figures(take, evaluation, config, figures)


def write_take_figures(take: Take, evaluation: Evaluation, config: EvalConfig, folder: Path) -> list[Path]:
    """The take's per-frame error plot and its overlays in view ``config.overlay_view``.

    Args:
        take: the evaluated take.
        evaluation: holds the take's results and predictions.
        config: overlay frames, view and crop.
        folder: written under ``folder/plots`` and ``folder/overlays``.

    Returns:
        The PNG files written.

    Raises:
        InputFormatError: the overlay view is not one of the take's views.
    """
    name = take.info.name
    mine = [r for r in evaluation.results if r.take == name]
    written = [plot_per_frame_errors({r.method: r.errors.per_frame() for r in mine}, folder / "plots" / f"{name}.png",
                                     f"{name}: root-relative MPJPE per frame", take.info.fps)]
    view = config.overlay_view
    if not config.overlay_frames:  # (a take without cameras, e.g. an IMU-only TotalCapture sequence)
        return written
    if not 0 <= view < take.info.num_views:
        raise InputFormatError(f"take {name!r} has {take.info.num_views} views, overlay view {view} asked")
    gt = np.asarray(take.joints)[:, joint_indices(config.joint_set)]
    for t in (f for f in config.overlay_frames if 0 <= f < take.num_frames):
        image = np.asarray(take.rgb[t, view]) if take.rgb is not None else np.asarray(take.mattes[t, view])
        skeletons = {"GT": gt[t]} | {m: evaluation.predictions[m][name][t] for m in evaluation.predictions}
        out = overlay_skeletons(image, take.info.cameras[view], skeletons, config.joint_set,
                                crop_margin=config.overlay_crop)
        written.append(save_rgb_png(folder / "overlays" / f"{name}_f{t:05d}_v{view}.png", out))
    return written


def evaluate_folder(folder: str | Path, out: str | Path, config: EvalConfig = EvalConfig(),
                    progress: Callable[[str], None] | None = None) -> Evaluation:
    """Evaluate the takes of ``folder``; write tables, plots and overlays under ``out``:

    ``table.md`` (MPJPE Table 5/6 layout, per-joint table, PA-MPJPE table), ``table.csv``,
    ``pa_table.csv``, ``per_joint.csv``, ``per_take.csv``, ``plots/<take>.png``,
    ``overlays/<take>_f<frame>_v<view>.png`` and ``predictions/<method>.npz`` (with the
    trust arrays); ``table.md`` also holds the MPJPE on trusted joint-frames and the coverage
    (``trusted_table.csv``, ``coverage.csv``).

    Args:
        folder: a generated folder of take files, one ``.h5`` take or a list of them
            (:func:`~synthcap.data.hdf5_take.take_paths`).
        out: the output folder (made).
        config: what to evaluate and how.
        progress: called with each take's name before it is evaluated.

    Returns:
        The :class:`Evaluation`.

    Raises:
        InputFormatError: no takes, a bad take or predictions file, nothing to evaluate.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    evaluation = Evaluation(config.joint_set)
    for path in take_paths(folder):
        with open_take(path) as take:
            if progress is not None:
                progress(take.info.name)
            evaluate_take(take, config, evaluation, out)
    write_tables(evaluation, out)
    for method, takes in evaluation.predictions.items():
        (out / "predictions").mkdir(exist_ok=True)
        flags = {}
        for take, trust in evaluation.trust[method].items():
            valid_key, conf_key = trust_keys(take)
            flags[valid_key], flags[conf_key] = trust.valid, trust.confidence
        np.savez_compressed(out / "predictions" / f"{_file_stem(method)}.npz", **takes, **flags)
    return evaluation


def _file_stem(method: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in method)


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def write_tables(evaluation: Evaluation, out: Path) -> dict[str, Path]:
    """Write the tables, CSVs and ``summary.json`` of :func:`evaluate_folder`.

    Args:
        evaluation: the results.
        out: the output folder.

    Returns:
        File name -> path written.
    """
    names = JOINT_SETS[evaluation.joint_set]
    table = results_table(evaluation.results)
    trusted = results_table(evaluation.trusted_results)
    coverage = results_table(coverage_results(evaluation.results, evaluation.trusted_results))
    pa = results_table(evaluation.pa_results)
    joints = per_joint_table(evaluation.results, names)
    files = {"table.md": (f"## MPJPE (mm, root-relative, {evaluation.joint_set})\n\n{table.to_markdown()}\n"
                          f"## MPJPE on trusted joint-frames (mm)\n\n{trusted.to_markdown()}\n"
                          f"## Coverage (% of joint-frames trusted)\n\n{coverage.to_markdown()}\n"
                          f"## MPJPE per joint (mm)\n\n{joints.to_markdown()}\n"
                          f"## PA-MPJPE (mm, Procrustes-aligned per frame)\n\n{pa.to_markdown()}"),
             "table.csv": table.to_csv(), "trusted_table.csv": trusted.to_csv(), "coverage.csv": coverage.to_csv(),
             "pa_table.csv": pa.to_csv(), "per_joint.csv": joints.to_csv(),
             "per_take.csv": per_take_csv(evaluation.results, trusted=evaluation.trusted_results,
                                          flagged=evaluation.flagged_results)}
    paths = {}
    for name, text in files.items():
        paths[name] = out / name
        paths[name].write_text(text)
    summary = {}
    for r, t, f in zip(evaluation.results, evaluation.trusted_results, evaluation.flagged_results):
        summary[r.method + "/" + r.take] = {
            "mpjpe_mm": _finite(r.errors.mean()), "coverage": _finite(r.errors.coverage),
            "trusted_share": _finite(trusted_share(r.errors, t.errors)), "mpjpe_trusted_mm": _finite(t.errors.mean()),
            "mpjpe_flagged_mm": _finite(f.errors.mean()), "excluded_frames": r.errors.excluded_frames}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return paths


__all__ = ["EvalConfig", "Evaluation", "TRI_CPM", "evaluate_folder", "evaluate_take", "load_predictions",
           "load_trusted_predictions", "take_detections", "take_paths", "tri_cpm_config", "tri_cpm_predictions",
           "trusted_frames", "write_tables", "write_take_figures"]
