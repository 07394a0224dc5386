"""Mean and spread over seeds of the synthetic benchmark's tables (scripts/synthetic_benchmark.sh).

    .venv/bin/python scripts/benchmark_summary.py OUT/seed*/eval/table.csv --out OUT/summary.md

Reads each seed's ``table.csv`` (rows = methods, MPJPE mm per column) and writes, per row and
column, the mean over the seeds, the sample standard deviation and the range, as Markdown
(``--out``) and CSV beside it. A row missing from some seed's table is averaged over the
seeds that have it, and the seed count says so. :func:`read_summary` reads such a CSV back
(scripts/benchmark_table.py: the README table from a summary or a recorded run).
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path


def read_table(path: Path) -> tuple[list[str], dict[str, dict[str, float]]]:
    """``(columns, {row: {column: value}})`` of one ``table.csv`` (empty cells left out)."""
    try:
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        raise SystemExit(f"{path}: cannot read ({exc})") from None
    if not rows or len(rows[0]) < 2:
        raise SystemExit(f"{path}: not a table (a header with a row label and columns expected)")
    columns = rows[0][1:]
    out: dict[str, dict[str, float]] = {}
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(rows[0]):
            raise SystemExit(f"{path}:{line}: {len(row)} cells, the header has {len(rows[0])}")
        try:
            out[row[0]] = {c: float(v) for c, v in zip(columns, row[1:]) if v != ""}
        except ValueError as exc:
            raise SystemExit(f"{path}:{line}: {exc}") from None
    return columns, out


def read_summary(path: Path) -> list[dict[str, object]]:
    """The :func:`summarise` entries of a CSV :func:`to_csv` wrote (rows and columns in its order).

    Raises:
        SystemExit: a file that cannot be read, a header other than ``to_csv``'s, or a bad line
            (naming the file and the line).
    """
    try:
        with path.open(newline="") as f:
            lines = list(csv.reader(f))
    except OSError as exc:
        raise SystemExit(f"{path}: cannot read ({exc})") from None
    if not lines or lines[0] != CSV_HEADER:
        raise SystemExit(f"{path}: not a benchmark summary (header {','.join(CSV_HEADER)} expected)")
    entries: dict[str, dict[str, dict[str, float]]] = {}
    for number, line in enumerate(lines[1:], start=2):
        try:
            row, col, n, *stats = line
            cell = {"n": int(n), **{k: float(v) for k, v in zip(("mean", "sd", "min", "max"), stats, strict=True)}}
        except ValueError as exc:
            raise SystemExit(f"{path}:{number}: {exc}") from None
        entries.setdefault(row, {})[col] = cell
    return [{"row": row, "cells": cells} for row, cells in entries.items()]


def summarise(tables: list[dict[str, dict[str, float]]], columns: list[str]) -> list[dict[str, object]]:
    """Per row (in first-seen order) and column: n, mean, sd (n - 1; 0 for one seed), min, max."""
    order: list[str] = []
    for table in tables:
        order += [r for r in table if r not in order]
    result = []
    for row in order:
        cells = {}
        for col in columns:
            values = [t[row][col] for t in tables if row in t and col in t[row]]
            if not values:
                continue
            mean = sum(values) / len(values)
            sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (len(values) - 1)) if len(values) > 1 else 0.0
            cells[col] = {"n": len(values), "mean": mean, "sd": sd, "min": min(values), "max": max(values)}
        result.append({"row": row, "cells": cells})
    return result


def to_markdown(summary: list[dict[str, object]], columns: list[str], seeds: int) -> str:
    """The summary as Markdown: ``mean +- sd [min-max]`` per cell, ``(n=K)`` where fewer than ``seeds`` had it."""
    lines = [f"MPJPE (mm) over {seeds} seeds: mean +- sd [min-max]", "",
             "| method | " + " | ".join(columns) + " |", "|---|" + "---:|" * len(columns)]
    for entry in summary:
        cells = []
        for col in columns:
            c = entry["cells"].get(col)
            if c is None:
                cells.append("-")
                continue
            n = "" if c["n"] == seeds else f" (n={c['n']})"
            cells.append(f"{c['mean']:.1f} +- {c['sd']:.1f} [{c['min']:.1f}-{c['max']:.1f}]{n}")
        lines.append(f"| {entry['row']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


CSV_HEADER = ["method", "column", "n", "mean", "sd", "min", "max"]


def to_csv(summary: list[dict[str, object]], columns: list[str]) -> str:
    """The summary as CSV (:data:`CSV_HEADER`; one line per row and column, mm to 2 decimals)."""
    lines = [",".join(CSV_HEADER)]
    for entry in summary:
        for col in columns:
            c = entry["cells"].get(col)
            if c is not None:
                lines.append(f"\"{entry['row']}\",\"{col}\",{c['n']},{c['mean']:.2f},{c['sd']:.2f},{c['min']:.2f},{c['max']:.2f}")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("tables", nargs="+", type=Path, help="each seed's eval/table.csv")
    ap.add_argument("--out", type=Path, required=True, help="Markdown summary (a .csv is written beside it)")
    args = ap.parse_args()
    read = [read_table(p) for p in args.tables]
    columns = read[0][0]
    for path, (cols, _) in zip(args.tables, read):
        if cols != columns:
            raise SystemExit(f"{path}: columns {cols} differ from {args.tables[0]}'s {columns}")
    summary = summarise([t for _, t in read], columns)
    markdown = to_markdown(summary, columns, len(read))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(markdown)
    args.out.with_suffix(".csv").write_text(to_csv(summary, columns))
    print(markdown, end="")


if __name__ == "__main__":
    main()
