"""A cell's results (``cells/<cell>/result.json``) and the sweep's CSV of every cell.

A cell's result holds, per reported row: MPJPE and PA-MPJPE (mm, root-relative, pooled over
every evaluated joint-frame of the test takes: the ``Mean`` column of ``synthcap evaluate``'s
``table.csv`` / ``pa_table.csv``), coverage (the share of evaluated joint-frames the row
estimated), the frames and takes evaluated, the Table 5/6 columns (``Seen <sequence>`` /
``Unseen <sequence>``, mm) and the per-frame MPJPE averaged over the takes (mm, frame 0 is
the first frame after the IMUs' calibration T-pose: the error against time since
calibration). ``definition`` is the cell's (see :mod:`synthcap.sweep.cells`): a stored result
of another definition is stale.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from synthcap.eval.tables import results_table
from synthcap.text_output import write_text_atomic

RESULT_FILE = "result.json"
CSV_FILE = "results.csv"
CSV_FIELDS = ("seed", "row", "mpjpe_mm", "pa_mpjpe_mm", "coverage", "frames", "takes", "cell")


def _number(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def _pooled_coverage(results) -> float:
    estimated = [r.errors.estimated[r.errors.frame_included] for r in results]
    n = sum(e.size for e in estimated)
    return float(sum(e.sum() for e in estimated) / n) if n else math.nan


def _per_frame(results) -> list[float | None]:
    """Per-frame MPJPE (mm) averaged over the takes at each frame index (takes of other
    lengths: the mean of those long enough)."""
    curves = [r.errors.per_frame() for r in results]
    length = max((len(c) for c in curves), default=0)
    stack = np.full((len(curves), length), np.nan)
    for i, c in enumerate(curves):
        stack[i, : len(c)] = c
    ok = np.isfinite(stack)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(ok.any(0), np.where(ok, stack, 0).sum(0) / ok.sum(0), np.nan)
    return [_number(v) for v in mean]


def summarise(evaluation, rows: Sequence[str], fps: float) -> dict[str, Any]:
    """The per-row results of an evaluation (see the module doc).

    Args:
        evaluation: the cell's :class:`~synthcap.eval.evaluate.Evaluation`.
        rows: the rows, in table order.
        fps: the takes' frame rate, Hz (for the per-frame curves' time axis).

    Returns:
        ``{"columns", "fps", "rows": {row: {"mpjpe_mm", "pa_mpjpe_mm", "coverage" (0-1),
        "frames", "takes", "columns_mm", "pa_columns_mm", "per_frame_mm"}}}`` (NaN -> None).
    """
    table = results_table(evaluation.results, methods=rows)
    pa = results_table(evaluation.pa_results, methods=rows)
    out: dict[str, Any] = {"columns": list(table.columns), "fps": fps, "rows": {}}
    for i, row in enumerate(table.rows):
        mine = [r for r in evaluation.results if r.method == row]
        out["rows"][row] = {
            "mpjpe_mm": _number(table.values[i, -1]), "pa_mpjpe_mm": _number(pa.values[i, -1]),
            "coverage": _number(_pooled_coverage(mine)),
            "frames": int(sum(int(r.errors.frame_included.sum()) for r in mine)), "takes": len(mine),
            "columns_mm": [_number(v) for v in table.values[i]],
            "pa_columns_mm": [_number(v) for v in pa.values[i]],
            "per_frame_mm": _per_frame(mine),
        }
    return out


def write_result(folder: str | Path, definition: dict, result: dict[str, Any]) -> Path:
    """Write ``result`` and its cell ``definition`` as ``result.json`` in ``folder`` (atomic:
    temporary file + rename); returns the path."""
    return write_text_atomic(Path(folder) / RESULT_FILE, json.dumps({"definition": definition, **result}, indent=1))


def read_result(folder: str | Path, definition: dict) -> dict[str, Any] | None:
    """The stored result in the cell ``folder``, or None when missing, unreadable or of another
    ``definition`` (then the cell is recomputed)."""
    try:
        data = json.loads((Path(folder) / RESULT_FILE).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("definition") != json.loads(json.dumps(definition)):
        return None
    return data


def _cell_value(value: Any) -> str:
    if isinstance(value, (list, tuple)):
        return " ".join(map(str, value))
    return f"{value:g}" if isinstance(value, float) else str(value)


def results_csv(axes: Sequence[str], cells: Sequence[tuple[Any, dict]], decimals: int = 2) -> str:
    """One line per cell and row: the axis values, seed, row, MPJPE, PA-MPJPE (mm, ``decimals``
    digits), coverage, frames, takes and the cell's folder name. ``axes``: the axis names (the
    first columns); ``cells``: ``(Cell, result)`` in grid order."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(list(axes) + list(CSV_FIELDS))
    for cell, result in cells:
        for row, r in result["rows"].items():
            fmt = lambda x, d=decimals: "" if x is None else f"{x:.{d}f}"  # noqa: E731
            writer.writerow([_cell_value(v) for v in cell.values] + [
                cell.seed, row, fmt(r["mpjpe_mm"]), fmt(r["pa_mpjpe_mm"]), fmt(r["coverage"], 4), r["frames"], r["takes"],
                cell.id])
    return buf.getvalue()


__all__ = ["CSV_FILE", "RESULT_FILE", "read_result", "results_csv", "summarise", "write_result"]
