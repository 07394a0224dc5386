"""The sweep's Markdown tables, in the layout of the paper's Tables 7, 8 and 9.

Those tables have one line per setting (``Num Cams`` 4 / 6 / 8; ``% Train Data`` 20 ... 100;
``Voxels`` 16 x 16 x 16 ...) and one column per test sequence, seen subjects then unseen
(``W2``, ``FS3``, ``A3``; here the test takes' columns of ``synthcap evaluate``, plus the
pooled ``Mean``), and give each cell relative to the base setting, in percent. Here every
reported row (method) gets two such tables per value of the second axis:

- absolute: MPJPE in mm, the mean over the seeds;
- relative: the accuracy relative to the base value, ``100 x MPJPE(base) / MPJPE(cell)``
  (the paper's reading: 93.8 % with 4 cameras is less accurate than the base 100 %), the
  base and the cell of the same seed, then the mean over the seeds.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from synthcap.eval.tables import Table
from synthcap.sweep.spec import SweepSpec


def _mean(values: list[float]) -> float:
    finite = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.mean(finite)) if finite else float("nan")


def _column_values(result: dict, row: str) -> list[float]:
    return [np.nan if v is None else v for v in result["rows"][row]["columns_mm"]]


def sweep_tables(spec: SweepSpec, cells: Sequence[tuple[Any, dict]], base_value: Any) -> list[tuple[str, Table, Table | None]]:
    """``(title, absolute table, relative table or None)`` per reported row and value of the
    second axis of ``spec`` (MPJPE mm, seeds averaged). ``cells``: ``(Cell, result)``;
    ``base_value``: the first axis's base (None: no relative tables)."""
    first = spec.axes[0]
    second = spec.axes[1] if len(spec.axes) > 1 else None
    columns = tuple(cells[0][1]["columns"])
    out = []
    for other in (second.values if second else (None,)):
        mine = [(c, r) for c, r in cells if second is None or c.values[1] == other]
        for row in spec.rows:
            by = {(c.values[0], c.seed): _column_values(r, row) for c, r in mine if row in r["rows"]}
            absolute = np.array([[_mean([by[(v, s)][k] for s in spec.seeds if (v, s) in by]) for k in range(len(columns))]
                                 for v in first.values])
            relative = None
            if base_value is not None:
                rel = np.array([[_mean([100.0 * by[(base_value, s)][k] / by[(v, s)][k] for s in spec.seeds
                                        if (v, s) in by and (base_value, s) in by and by[(v, s)][k] > 0])
                                 for k in range(len(columns))] for v in first.values])
                relative = Table(first.axis.label, tuple(first.axis.show(v) for v in first.values),
                                 tuple(f"{c} (%)" for c in columns), rel)
            labels = tuple(first.axis.show(v) for v in first.values)
            title = row + ("" if second is None else f", {second.axis.label} = {second.axis.show(other)}")
            out.append((title, Table(first.axis.label, labels, tuple(f"{c} (mm)" for c in columns), absolute), relative))
    return out


def tables_markdown(spec: SweepSpec, cells: Sequence[tuple[Any, dict]], base_value: Any) -> str:
    """The whole ``tables.md`` of ``spec``: per row (and second-axis value) the absolute and relative
    table of :func:`sweep_tables` (``cells``, ``base_value`` as there)."""
    seeds = len(spec.seeds)
    lines = [f"# Sweep {spec.name}: MPJPE (mm, root-relative) against {spec.axes[0].axis.label}", "",
             f"Mean over {seeds} seed{'s' if seeds > 1 else ''} ({', '.join(map(str, spec.seeds))}); relative: "
             f"100 x MPJPE(base) / MPJPE(cell) per seed, then the mean (below 100: less accurate than the base"
             + (f", {spec.axes[0].axis.label} = {spec.axes[0].axis.show(base_value)}" if base_value is not None else "")
             + "). The paper's Tables 7 / 8 / 9 layout.", ""]
    for title, absolute, relative in sweep_tables(spec, cells, base_value):
        lines += [f"## {title}", "", absolute.to_markdown()]
        if relative is not None:
            lines += ["Relative to the base (%):", "", relative.to_markdown()]
    return "\n".join(lines)


__all__ = ["sweep_tables", "tables_markdown"]
