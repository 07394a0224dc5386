"""Result tables in the paper's layout, as Markdown and CSV.

:func:`results_table` is Table 5 / Table 6 of the paper: one row per method, one column
per test sequence (TotalCapture ``W2``, ``FS3``, ``A3``; the motion type for synthetic
takes) for seen subjects, then the same for unseen subjects, then the mean. Every cell
is the pooled MPJPE in mm of its joint-frames; the mean pools all of a method's
joint-frames (frame-weighted, so it is not the plain mean of the cells). Empty cells
are ``-`` in Markdown and empty in CSV.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from synthcap.errors import InputFormatError
from synthcap.eval.metrics import TakeResult, group_means, per_joint_means, pooled_mean, trusted_share

SPLITS = ("seen", "unseen")
SPLIT_LABELS = {"seen": "Seen", "unseen": "Unseen"}
# TotalCapture test sequences (paper 4.2) and their column labels.
TOTALCAPTURE_SEQUENCES = {"walking2": "W2", "freestyle3": "FS3", "acting3": "A3"}


@dataclass(frozen=True)
class Table:
    """A numeric table: ``values (len(rows), len(columns))``, NaN for an empty cell."""

    row_label: str
    rows: tuple[str, ...]
    columns: tuple[str, ...]
    values: np.ndarray

    def __post_init__(self) -> None:
        if np.shape(self.values) != (len(self.rows), len(self.columns)):
            raise InputFormatError(f"Table: values have shape {np.shape(self.values)}, expected {(len(self.rows), len(self.columns))}")

    def to_markdown(self, decimals: int = 1) -> str:
        """GitHub Markdown: header, alignment row (numbers right-aligned), one line per row,
        ``decimals`` digits after the point, ``-`` for an empty cell."""
        lines = ["| " + " | ".join((self.row_label,) + self.columns) + " |",
                 "|" + "---|" + "---:|" * len(self.columns)]
        for name, vals in zip(self.rows, self.values):
            cells = [_fmt(v, decimals, "-") for v in vals]
            lines.append("| " + " | ".join([name] + cells) + " |")
        return "\n".join(lines) + "\n"

    def to_csv(self, decimals: int = 1) -> str:
        """CSV with a header row, ``decimals`` digits after the point; empty cells empty."""
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow((self.row_label,) + self.columns)
        for name, vals in zip(self.rows, self.values):
            writer.writerow([name] + [_fmt(v, decimals, "") for v in vals])
        return buf.getvalue()


def _fmt(value: float, decimals: int, empty: str) -> str:
    return f"{value:.{decimals}f}" if np.isfinite(value) else empty


def sequence_label(name: str) -> str:
    """Column label of a take's sequence ``name``: ``walking2`` -> ``W2`` (TotalCapture), else as is."""
    return TOTALCAPTURE_SEQUENCES.get(name.lower(), name)


def _ordered(values: Sequence[str], preferred: Sequence[str] | None) -> list[str]:
    seen = list(dict.fromkeys(values))
    if preferred is None:
        return seen
    return [v for v in preferred if v in seen] + [v for v in seen if v not in preferred]


def results_table(results: Sequence[TakeResult], sequences: Sequence[str] | None = None,
                  methods: Sequence[str] | None = None, splits: Sequence[str] = SPLITS) -> Table:
    """Pooled MPJPE in the Table 5 / 6 layout (see the module docstring).

    Args:
        results: per-take results (errors in mm).
        sequences: column order of the sequences (others follow in first-seen order).
        methods: row order of the methods (others follow in first-seen order).
        splits: the subject splits, in column order (a split with no result is left out).

    Returns:
        The :class:`Table`: a row per method, a column per (split, sequence) and ``Mean``, mm.

    Raises:
        InputFormatError: no results, or a split not in ``splits``.
    """
    if not results:
        raise InputFormatError("results_table: no results to tabulate")
    bad = {r.split for r in results} - set(splits)
    if bad:
        raise InputFormatError(f"results_table: unknown subject split(s) {sorted(bad)}; expected {list(splits)}")
    rows = _ordered([r.method for r in results], methods)
    seqs = _ordered([r.sequence for r in results], sequences)
    present = [s for s in splits if any(r.split == s for r in results)]
    cells = group_means(results, "method", "split", "sequence")
    columns = [(s, q) for s in present for q in seqs]
    values = np.array([[cells.get((m, s, q), np.nan) for s, q in columns]
                       + [pooled_mean(r for r in results if r.method == m)] for m in rows])
    names = tuple(f"{SPLIT_LABELS.get(s, s)} {q}" for s, q in columns) + ("Mean",)
    return Table("Approach", tuple(rows), names, values)


def per_joint_table(results: Sequence[TakeResult], joint_names: Sequence[str], methods: Sequence[str] | None = None) -> Table:
    """Pooled MPJPE (mm) per joint: a row per method of ``results`` (in ``methods`` order first,
    then first-seen), a column per name of ``joint_names`` (the results' J joints) and ``Mean``."""
    rows = _ordered([r.method for r in results], methods)
    values = []
    for m in rows:
        mine = [r for r in results if r.method == m]
        values.append(list(per_joint_means(mine)) + [pooled_mean(mine)])
    return Table("Approach", tuple(rows), tuple(joint_names) + ("Mean",), np.array(values))


def per_take_csv(results: Sequence[TakeResult], decimals: int = 1, trusted: Sequence[TakeResult] | None = None,
                 flagged: Sequence[TakeResult] | None = None) -> str:
    """Long-form CSV: one line per (method, take) with MPJPE, frame counts and coverage.

    Args:
        results: per-take results.
        decimals: digits after the point of the MPJPE columns (mm).
        trusted: the same results, in order, masked to the trusted joint-frames; given, the
            CSV also has the trusted share and the trusted MPJPE.
        flagged: the same results masked to the untrusted joint-frames (their MPJPE).

    Returns:
        The CSV text (coverage: the share 0-1 of joint-frames estimated).
    """
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    head = ["method", "take", "subject", "split", "sequence", "mpjpe_mm", "frames", "excluded_frames", "coverage"]
    writer.writerow(head + (["trusted_share", "mpjpe_trusted_mm", "mpjpe_flagged_mm"] if trusted is not None else []))
    for k, r in enumerate(results):
        e = r.errors
        row = [r.method, r.take, r.subject, r.split, r.sequence, _fmt(e.mean(), decimals, ""),
               len(e.frame_included), e.excluded_frames, _fmt(e.coverage, 3, "")]
        if trusted is not None:
            t, f = trusted[k].errors, flagged[k].errors if flagged is not None else None
            row += [_fmt(trusted_share(e, t), 3, ""), _fmt(t.mean(), decimals, ""),
                    _fmt(f.mean() if f is not None else np.nan, decimals, "")]
        writer.writerow(row)
    return buf.getvalue()


__all__ = ["SPLITS", "TOTALCAPTURE_SEQUENCES", "Table", "per_joint_table", "per_take_csv", "results_table", "sequence_label"]
