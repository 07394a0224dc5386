"""``synthcap predict-rows TAKES --checkpoint CKPT --out PRED.npz [--rows ROW ...]``: the
evaluation rows a checkpoint gives, over a folder of stored takes, as the ``--predictions``
files of ``synthcap evaluate``.

Each take is predicted whole (:meth:`synthcap.predict.pipeline.PosePipeline.predict_take`:
batched, the numbers of ``synthcap infer``'s frame-by-frame streaming; about 30x less CPU on
the benchmark's takes), so a benchmark over many takes stays short. A Tri-CPM-LSTM
checkpoint (stage ``lstm_vision`` trained with ``vision_input = "tri_cpm"``) gives the row
``Tri-CPM-LSTM`` (:mod:`synthcap.eval.tri_cpm_lstm`). Output files as ``synthcap infer``
names them: ``--out`` for one row, else ``<out stem>_<row slug>.npz`` beside it.
Takes without cameras (IMU-only TotalCapture sequences) give the IMU rows alone: by default
the other rows are left out with a line saying so; asked for by name, they are refused.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable, Sequence

from synthcap.errors import ConfigError
from synthcap.eval.tri_cpm_lstm import TRI_CPM_LSTM, is_tri_cpm_lstm, load_tri_cpm_lstm, tri_cpm_lstm_trusted


def predict_rows(takes, checkpoint: str | Path, rows: Sequence[str] | None = None,
                 progress: Callable[[str], None] | None = None, log: Callable[[str], None] = print) -> dict[str, dict]:
    """``row -> take name -> (T, J, 3)`` world metres for every take of ``takes``: the joints of
    :func:`predict_trusted_rows` (``checkpoint``, ``rows``, ``progress``, ``log`` as there)."""
    return predict_trusted_rows(takes, checkpoint, rows, progress, log)[0]


def predict_trusted_rows(takes, checkpoint: str | Path, rows: Sequence[str] | None = None,
                         progress: Callable[[str], None] | None = None,
                         log: Callable[[str], None] = print) -> tuple[dict[str, dict], dict[str, dict]]:
    """A checkpoint's rows over takes, each take predicted whole, and their trust.

    Args:
        takes: a folder of take files, one take or a list (:func:`~synthcap.data.hdf5_take.take_paths`).
        checkpoint: a stage checkpoint, or a Tri-CPM-LSTM one (row ``Tri-CPM-LSTM``).
        rows: the rows (None: all it gives; takes without cameras keep the IMU rows).
        progress: called with each take's name.
        log: called with the line on rows left out.

    Returns:
        ``(joints, trust)``: row -> take name -> ``(T, J, 3)`` world metres, and row -> take
        name -> ``(T, J)`` :class:`~synthcap.validity.JointTrust` (:mod:`synthcap.predict.trust`;
        Tri-CPM-LSTM: :func:`~synthcap.eval.tri_cpm_lstm.tri_cpm_lstm_trusted`).

    Raises:
        ConfigError: rows the checkpoint or the takes (no video) cannot give.
        InputFormatError: a bad checkpoint or take file.
    """
    # deferred: h5py and torch (the predict package) are heavy
    from synthcap.data.hdf5_take import open_take, take_paths
    from synthcap.eval.totalcapture_eval import imu_only_takes
    from synthcap.predict.cli_infer import select_rows

    paths = take_paths(takes)
    blind = imu_only_takes(paths)
    if is_tri_cpm_lstm(checkpoint) and blind:
        raise ConfigError(f"--checkpoint {checkpoint}: Tri-CPM-LSTM needs video, which {', '.join(blind)} lack")
    if is_tri_cpm_lstm(checkpoint):
        if rows and list(rows) != [TRI_CPM_LSTM]:
            raise ConfigError(f"--rows: a Tri-CPM-LSTM checkpoint gives only the row {TRI_CPM_LSTM!r}, asked {list(rows)}")
        model, chosen = load_tri_cpm_lstm(checkpoint), (TRI_CPM_LSTM,)
        predict = lambda take: tuple({TRI_CPM_LSTM: x} for x in tri_cpm_lstm_trusted(take, model))  # noqa: E731
    else:
        from synthcap.predict.pipeline import PipelineCheckpoints, PosePipeline  # deferred: torch is heavy

        found = PipelineCheckpoints.from_checkpoint(checkpoint)
        pipeline = PosePipeline.load(found)
        chosen = select_rows(pipeline.rows, list(rows) if rows else None)
        if blind:
            chosen = _imu_rows(chosen, bool(rows), blind, log)
        if chosen != pipeline.rows:  # run only the parts the rows need
            pipeline = PosePipeline.load(found, rows=chosen)
        predict = lambda take: pipeline.predict_take_trusted(take, progress=False)  # noqa: E731
    out: dict[str, dict] = {row: {} for row in chosen}
    trust: dict[str, dict] = {row: {} for row in chosen}
    for path in paths:
        with open_take(path) as take:
            if progress is not None:
                progress(take.info.name)
            joints, flags = predict(take)
            for row in joints:
                if row in out:
                    out[row][take.info.name], trust[row][take.info.name] = joints[row], flags[row]
    return out, trust


def _imu_rows(chosen: tuple[str, ...], asked: bool, blind: list[str], log: Callable[[str], None]) -> tuple[str, ...]:
    """The rows of ``chosen`` that takes without cameras allow (the IMU rows)."""
    from synthcap.eval.totalcapture_eval import IMU_ROWS  # deferred: h5py, cv2, mujoco are heavy

    vision = [r for r in chosen if r not in IMU_ROWS]
    kept = tuple(r for r in chosen if r in IMU_ROWS)
    if vision and (asked or not kept):
        raise ConfigError(f"rows {vision} need video, which {', '.join(blind)} lack (IMU and Vicon only): "
                          f"ask for {', '.join(IMU_ROWS)}")
    if vision:
        log(f"{', '.join(vision)}: left out ({', '.join(blind)} have no video)")
    return kept


def run_predict_rows(args: argparse.Namespace) -> int:
    """``synthcap predict-rows`` with the parsed ``args``: write the rows' predictions files; returns 0."""
    # deferred: torch is heavy
    from synthcap.predict.cli_infer import output_paths
    from synthcap.predict.pipeline import write_predictions

    per_row, trust = predict_trusted_rows(args.takes, args.checkpoint, args.rows,
                                          progress=lambda n: print(f"predicting {n}", flush=True))
    for row, path in output_paths(args.out, tuple(per_row)).items():
        write_predictions(path, per_row[row], trust[row])
        print(f"{row:16s} {len(per_row[row])} take(s) -> {path}")
    return 0


__all__ = ["predict_rows", "predict_trusted_rows", "run_predict_rows"]
