"""Evaluate a trained model on real TotalCapture with the paper's protocol (Tables 5 / 6).

1. :func:`~synthcap.datasets.totalcapture.layout.discover` the dataset under ``root`` and pick the
   test split's sequences it has (:mod:`synthcap.datasets.totalcapture.protocol`: walking2,
   freestyle3, acting3 on S1-S5; S1-S3 seen, S4-S5 unseen), restricted to ``subjects``;
2. import them into the cache (:func:`~synthcap.datasets.totalcapture.cache.import_totalcapture`:
   decoded mattes, IMU, ground truth and PVHs in take files, reused on a rerun) with the
   protocol's cameras and frame step;
3. predict every row the checkpoint gives (:class:`synthcap.predict.pipeline.PosePipeline`,
   ``predict_take_trusted``) and store them as predictions files (``predictions/<row>.npz``, one
   ``(T, J, 3)`` world-metre array per take and its trust), the format ``synthcap evaluate
   --predictions`` reads;
4. evaluate them with :mod:`synthcap.eval.evaluate` (root-relative MPJPE per take, joint,
   sequence column ``W2`` / ``FS3`` / ``A3`` and seen / unseen split, PA-MPJPE, per-frame
   plots, overlays) and write the tables.

Tri-CPM needs 2D joint detections, which real takes cannot re-simulate: it is evaluated
only when the takes were imported with 2D detections (the ``detections`` import option,
:func:`imported_detections`), and otherwise left out of the table with a line saying so in
``notes.txt`` and the command's output.

IMU-only sequences (Vicon and IMU files, no video: takes without cameras) give the rows the
IMUs alone make (Solved IMU, IMU-LSTM); when the split has any, the vision rows are left out
of the whole table, with one line in ``notes.txt`` saying which sequences lack video.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from synthcap.baselines.triangulation import TriangulationConfig, Triangulator, strongest_peaks
from synthcap.cameras import read_calibration
from synthcap.data.hdf5_take import open_take
from synthcap.data.sample import joint_indices
from synthcap.datasets.totalcapture.options import TotalCaptureOptions
from synthcap.datasets.totalcapture.protocol import UNSEEN_SUBJECTS, Protocol, import_split
from synthcap.errors import ConfigError
from synthcap.eval.evaluate import TRI_CPM, EvalConfig, Evaluation, evaluate_take, write_tables
from synthcap.motion.joint_sets import JOINT_SETS
from synthcap.validity import JointTrust

# The rows a take without cameras can give (the pipeline's IMU branch).
IMU_ROWS = ("Solved IMU", "IMU-LSTM")

NOTES = "notes.txt"


@dataclass(frozen=True)
class TotalCaptureEvalConfig:
    """What :func:`evaluate_totalcapture` does.

    root: the TotalCapture dataset folder (either layout). checkpoint: any stage checkpoint
    of the model (the pipeline finds the upstream ones). cache: the import cache folder
    ("" = ``<out>/cache``). protocol: split (``test``), subjects, joint set, cameras, frame
    step. options: the reader's other options (matte source, detections, ...; its cameras and
    frame step are the protocol's). grid_from_checkpoint: import the PVH on the grid the
    checkpoint's convnet was trained on (e.g. 16^3 for a net of 16^3 synthetic takes) instead
    of ``options.pvh_resolution / pvh_size``, which the convnet then checks (a cached take of
    another grid is rewritten, as for any other option). rows: pipeline rows to evaluate (() = all it gives).
    tri_cpm: evaluate Tri-CPM when the takes carry 2D detections (triangulation: its
    parameters). device: torch device.
    overlay_frames / overlay_view: as :class:`~synthcap.eval.evaluate.EvalConfig`.
    """

    root: str
    checkpoint: str
    cache: str = ""
    protocol: Protocol = Protocol()
    options: TotalCaptureOptions = field(default_factory=TotalCaptureOptions)
    grid_from_checkpoint: bool = True
    rows: tuple[str, ...] = ()
    tri_cpm: bool = True
    triangulation: TriangulationConfig = TriangulationConfig()
    device: str = "cpu"
    overlay_frames: tuple[int, ...] = (0,)
    overlay_view: int = 0

    def __post_init__(self) -> None:
        if not self.root or not self.checkpoint:
            raise ConfigError("evaluate --dataset totalcapture: --root and --checkpoint are required")
        if self.protocol.split != "test":
            raise ConfigError(f"evaluate: the TotalCapture protocol evaluates the test split, "
                              f"not {self.protocol.split!r}")


def load_pipeline(checkpoint: str | Path, joint_set: str, rows: tuple[str, ...] = (), device: str = "cpu"):
    """The checkpoint's :class:`~synthcap.predict.pipeline.PosePipeline` and the rows to evaluate.

    Args:
        checkpoint: a stage checkpoint (its ``[inputs]`` give the upstream ones).
        joint_set: the evaluated joint set (the pipeline's own or ``tc21`` is accepted).
        rows: the rows to evaluate (default: all it gives).
        device: where the nets run.

    Returns:
        ``(pipeline, rows)``.

    Raises:
        ConfigError: (before any import) a row it does not give, or another joint set.
    """
    from synthcap.predict.pipeline import PosePipeline  # deferred: torch is heavy

    pipeline = PosePipeline.load(checkpoint, device=device)
    chosen = tuple(rows) or tuple(pipeline.rows)
    unknown = [r for r in chosen if r not in pipeline.rows]
    if unknown:
        raise ConfigError(f"rows {unknown} are not produced by {checkpoint} (it gives {list(pipeline.rows)})")
    if pipeline.joint_set not in (joint_set, "tc21"):
        raise ConfigError(f"{checkpoint} predicts {pipeline.joint_set} joints, not {joint_set}: evaluate with "
                          f"--joint-set {pipeline.joint_set} or a model trained with data.joint_set = {joint_set!r}")
    return pipeline, chosen


def predict_takes(pipeline, rows: tuple[str, ...], takes: list[Path], joint_set: str, out: Path,
                  log: Callable[[str], None] = print) -> dict[str, Path]:
    """Predict every take with ``pipeline`` and write one predictions file per row.

    Args:
        pipeline: the loaded :class:`~synthcap.predict.pipeline.PosePipeline`.
        rows: the rows to write.
        takes: the take files.
        joint_set: the joints written (cut from the pipeline's when they differ).
        out: the folder of the ``<row>.npz`` files (take name -> ``(T, J, 3)`` world metres, with trust).
        log: called with a line per take.

    Returns:
        Row -> predictions file.
    """
    from synthcap.predict.pipeline import row_file_name, write_predictions  # deferred: torch is heavy

    select = joint_indices(joint_set) if pipeline.joint_set != joint_set else slice(None)
    per_row: dict[str, dict[str, np.ndarray]] = {r: {} for r in rows}
    trust: dict[str, dict[str, JointTrust]] = {r: {} for r in rows}
    for path in takes:
        with open_take(path) as take:
            log(f"predicting {take.info.name} ({take.num_frames} frames)")
            predicted, flags = pipeline.predict_take_trusted(take)
            for row in rows:
                per_row[row][take.info.name] = predicted[row][:, select]
                trust[row][take.info.name] = flags[row].joints(select)
    return {row: write_predictions(out / f"{row_file_name(row)}.npz", per_row[row], trust[row]) for row in rows}


def imported_detections(take) -> list | None:
    """The 2D detections an imported TotalCapture take was given, read again from the take's
    recorded source (``attrs["options"]["detections"]``) at the video frames of its alignment,
    scaled to its cameras as the reader did for the semantic channel.

    Args:
        take: an open take (:class:`~synthcap.data.sample.Take`).

    Returns:
        One :class:`~synthcap.vision.detector2d.Detections2D` per frame (the take's pixels), or
        None for a take that is not an imported TotalCapture one with detections.

    Raises:
        InputFormatError: the recorded detections or calibration file is missing or malformed.
    """
    # deferred: torch is heavy (the detections module loads vision.centring)
    from synthcap.datasets.totalcapture.detections import load_detections

    attrs = take.info.attrs
    source = (attrs.get("options") or {}).get("detections")
    if take.info.source != "totalcapture" or not source:
        return None
    numbers = [int(k) for k in attrs["camera_numbers"]]
    table = load_detections(source, numbers)
    every = read_calibration(attrs["files"]["calibration"])
    native = [(every[k - 1].width, every[k - 1].height) for k in numbers]
    start, step = int(attrs["alignment"]["starts"]["video"]), int(attrs["alignment"]["step"])
    return [table.at(start + t * step, take.info.cameras, native) for t in range(take.num_frames)]


def tri_cpm_real(take, joint_set: str, triangulation=None) -> np.ndarray | None:
    """Tri-CPM of a real take from its :func:`imported_detections`.

    Args:
        take: an open imported TotalCapture take.
        joint_set: the joints returned.
        triangulation: the triangulation settings (None: the defaults).

    Returns:
        ``(T, J, 3)`` world metres, NaN where not triangulated or not detected (e.g. tc16's
        Spine from OpenPose); None when the take has no detections.
    """
    detections = imported_detections(take)
    if detections is None:
        return None
    peaks = [strongest_peaks(d) for d in detections]
    pixels, conf = np.stack([p for p, _ in peaks], 1), np.stack([c for _, c in peaks], 1)  # (V, T, J, .)
    points = Triangulator(take.info.cameras, triangulation or TriangulationConfig())(pixels, conf).points
    names = detections[0].joint_names
    out = np.full((take.num_frames, len(JOINT_SETS[joint_set]), 3), np.nan)
    for j, name in enumerate(JOINT_SETS[joint_set]):
        if name in names:
            out[:, j] = points[:, names.index(name)]
    return out


def tri_cpm_file(takes: list[Path], joint_set: str, out: Path, triangulation=None) -> Path | None:
    """Tri-CPM of every take from its 2D detections, as one predictions file.

    Args:
        takes: the imported take files.
        joint_set: the joints written.
        out: the folder of ``Tri-CPM.npz`` (take name -> ``(T, J, 3)`` world metres).
        triangulation: the triangulation settings (None: the defaults).

    Returns:
        The file written; None when a take has no detections (then Tri-CPM is left out of the table).
    """
    from synthcap.predict.pipeline import row_file_name, write_predictions  # deferred: torch is heavy

    per_take = {}
    for path in takes:
        with open_take(path) as take:
            points = tri_cpm_real(take, joint_set, triangulation)
            if points is None:
                return None
            per_take[take.info.name] = points
    return write_predictions(out / f"{row_file_name(TRI_CPM)}.npz", per_take)


def evaluate_totalcapture(config: TotalCaptureEvalConfig, out: str | Path,
                          log: Callable[[str], None] = print) -> Evaluation:
    """Import, predict, evaluate and write the tables under ``out`` (see the module docstring):
    everything :func:`~synthcap.eval.evaluate.evaluate_folder` writes, plus ``notes.txt``.

    Args:
        config: dataset root, checkpoint, protocol, import options, rows, Tri-CPM settings.
        out: the output folder (made; the import cache defaults to ``out/cache``).
        log: called with each progress line and note.

    Returns:
        The :class:`~synthcap.eval.evaluate.Evaluation`.

    Raises:
        ConfigError: rows the checkpoint or the data cannot give.
        InputFormatError: a bad dataset file or checkpoint.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    protocol = config.protocol
    notes: list[str] = []  # what the table leaves out and why: notes.txt and the output
    pipeline, rows = load_pipeline(config.checkpoint, protocol.joint_set, config.rows, config.device)
    options = on_the_convnet_grid(config.options, pipeline) if config.grid_from_checkpoint else config.options
    takes = import_split(config.root, config.cache or out / "cache", protocol, options, notes.append)
    imu_only = imu_only_takes(takes)
    pipeline, rows = _rows_the_data_allow(pipeline, rows, imu_only, config, notes)
    predictions = predict_takes(pipeline, rows, takes, protocol.joint_set, out / "predictions", log)
    notes.insert(0, f"TotalCapture {protocol.split} split: {len(takes)} sequence(s); joints {protocol.joint_set}; "
                    f"cameras {', '.join(map(str, protocol.cameras)) or 'all'}; frame step {protocol.frame_step}")
    if pipeline.needs_volume and not config.options.detections:
        notes.append("PVH: matte channel only (no 2D detections for the semantic channels)")
    if config.tri_cpm:
        tri = tri_cpm_file(takes, protocol.joint_set, out / "predictions", config.triangulation)
        if tri is None:
            notes.append(f"{TRI_CPM}: left out: the takes carry no 2D detections (import with --detections)")
        else:
            predictions = {TRI_CPM: tri, **predictions}
    eval_config = EvalConfig(joint_set=protocol.joint_set, tri_cpm=False, unseen_subjects=UNSEEN_SUBJECTS,
                             overlay_frames=config.overlay_frames, overlay_view=config.overlay_view,
                             predictions=predictions)
    evaluation = Evaluation(protocol.joint_set)
    for path in takes:
        with open_take(path) as take:
            log(f"evaluating {take.info.name}")
            no_views = dataclasses.replace(eval_config, overlay_frames=()) if take.info.name in imu_only else eval_config
            evaluate_take(take, no_views, evaluation, out)
    write_tables(evaluation, out)
    (out / NOTES).write_text("\n".join(notes) + "\n")
    for line in notes:
        log(line)
    return evaluation


def on_the_convnet_grid(options: TotalCaptureOptions, pipeline) -> TotalCaptureOptions:
    """``options`` with the PVH grid the convnet of ``pipeline`` was trained on.

    Args:
        options: the import options.
        pipeline: a :class:`~synthcap.predict.pipeline.PosePipeline`.

    Returns:
        ``options`` on the convnet's cubic grid; unchanged when the pipeline runs no convnet or
        its grid is not a cube (which no config makes; the convnet's check then names both grids).
    """
    return options.on_grid(pipeline.grid) if pipeline.needs_volume else options


def imu_only_takes(takes: list[Path]) -> list[str]:
    """Names of the take files of ``takes`` without cameras (IMU-only sequences)."""
    names = []
    for path in takes:
        with open_take(path) as take:
            if take.info.num_views == 0:
                names.append(take.info.name)
    return names


def _rows_the_data_allow(pipeline, rows: tuple[str, ...], imu_only: list[str], config: TotalCaptureEvalConfig,
                         notes: list[str]):
    """The pipeline and rows to evaluate: the IMU rows alone when a take has no cameras (the
    takes ``imu_only``; one note says so); ConfigError when the checkpoint then gives no row."""
    if not imu_only:
        return pipeline, rows
    kept = tuple(r for r in rows if r in IMU_ROWS)
    dropped = [r for r in rows if r not in IMU_ROWS]
    if not kept:
        raise ConfigError(f"evaluate: {', '.join(imu_only)} have no video (IMU and Vicon files only) and "
                          f"{config.checkpoint} gives no IMU row (it gives {', '.join(rows)})")
    if dropped:
        notes.append(f"{', '.join(dropped)}: left out: {', '.join(imu_only)} have no video (IMU and Vicon files "
                     "only), so only the IMU rows are evaluated")
        from synthcap.predict.pipeline import PosePipeline  # deferred: torch is heavy

        pipeline = PosePipeline.load(config.checkpoint, device=config.device, rows=kept)
    return pipeline, kept


__all__ = ["IMU_ROWS", "TotalCaptureEvalConfig", "evaluate_totalcapture", "imu_only_takes", "imported_detections", "load_pipeline", "predict_takes",
           "tri_cpm_file", "tri_cpm_real"]
