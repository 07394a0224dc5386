"""The README's synthetic-benchmark table from the benchmark's result files (scripts/synthetic_benchmark.sh).

    .venv/bin/python scripts/benchmark_table.py RUN... [--earlier RUN...] [--out TABLE.md]

A RUN is a seed's output folder (``OUT/seedK``), a benchmark folder (all its ``seed*`` folders),
or a summary CSV (``OUT/summary.csv`` of scripts/benchmark_summary.py, or a recorded run such
as ``training/benchmark/results/*.csv``). Per row of the manifest (training/benchmark/rows.toml:
the rows, their README labels, order, column blocks and emphasis): ``test`` = the ``Mean`` column
of each seed's ``eval/table.csv`` (MPJPE mm over the test takes), ``val`` = the validation MPJPE
logged in the checkpoint of the row's ``val`` stage (``train/<stage>/checkpoints/last.pt``,
``val/mpjpe_mm``). Several seeds: ``mean +- sd`` (scripts/benchmark_summary.py's numbers);
``--earlier``: another run's test figure in brackets. Prints the Markdown table (and writes it
to ``--out``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from benchmark_summary import read_summary, read_table, summarise

from synthcap.eval.benchmark_rows import BenchmarkRow, Manifest, load_manifest, recipe_stage
from synthcap.models.checkpoint import stage_checkpoint
from synthcap.training.trainer import checkpoint_path

MANIFEST = Path(__file__).resolve().parents[1] / "training" / "benchmark" / "rows.toml"
TEST, VAL = "Mean", "val"  # the table.csv column of the test figure; the column of the stages' val MPJPE
Summary = dict[str, dict[str, dict[str, float]]]  # row -> column -> {n, mean, sd, min, max}


def seed_folders(run: Path) -> list[Path]:
    """The seed folders of ``run``: itself when it holds ``eval/table.csv``, else its ``seed*`` folders.

    Raises:
        SystemExit: neither (naming the folder).
    """
    if (run / "eval" / "table.csv").is_file():
        return [run]
    seeds = sorted(p for p in run.glob("seed*") if (p / "eval" / "table.csv").is_file())
    if not seeds:
        raise SystemExit(f"{run}: no eval/table.csv here nor in seed*/ (run scripts/synthetic_benchmark.sh)")
    return seeds


def val_mpjpe(manifest: Manifest, seed: Path, stage: str) -> float | None:
    """The validation MPJPE of one stage of one seed.

    Args:
        manifest: the benchmark manifest (the stage configs beside it).
        seed: the seed's output folder (``OUT/seedK``).
        stage: the stage's name.

    Returns:
        ``val/mpjpe_mm`` of ``seed/train/<stage>/checkpoints/last.pt`` (mm), None if it logged none.

    Raises:
        InputFormatError: no checkpoint there, or one of another stage.
    """
    config = recipe_stage(manifest.recipe, stage, root=seed)
    state = stage_checkpoint(str(checkpoint_path(config.out_dir)), config.stage)
    return state["metrics"].get("val/mpjpe_mm")


def seed_results(manifest: Manifest, seed: Path) -> dict[str, dict[str, float]]:
    """The numbers of one seed folder.

    Args:
        manifest: the benchmark manifest.
        seed: the seed's output folder (``eval/table.csv``, ``train/<stage>/checkpoints``).

    Returns:
        ``method -> {"Mean": test MPJPE mm, "val": val MPJPE mm}`` per manifest row (cells the
        seed lacks left out).
    """
    _, table = read_table(seed / "eval" / "table.csv")
    out = {}
    for row in manifest.rows:
        cells = {TEST: table[row.method][TEST]} if TEST in table.get(row.method, {}) else {}
        val = val_mpjpe(manifest, seed, row.val) if row.val else None
        if val is not None:
            cells[VAL] = val
        out[row.method] = cells
    return out


def run_summary(manifest: Manifest, runs: list[Path]) -> Summary:
    """The numbers of one run.

    Args:
        manifest: the benchmark manifest.
        runs: one summary CSV, or seed / benchmark folders (all their seeds pooled).

    Returns:
        ``method -> column -> {n, mean, sd, min, max}`` (columns ``Mean`` and ``val``, mm).
    """
    if len(runs) == 1 and runs[0].suffix == ".csv":
        entries = read_summary(runs[0])
    else:
        tables = [seed_results(manifest, seed) for run in runs for seed in seed_folders(run)]
        entries = summarise(tables, [TEST, VAL])
    return {e["row"]: e["cells"] for e in entries}


def cell(row: BenchmarkRow, summary: Summary, column: str, earlier: Summary | None = None) -> str:
    """One README cell: the mean (``mean +- sd`` over several seeds; bold for a ``bold`` row),
    the earlier run's mean in brackets."""
    c = summary.get(row.method, {}).get(column)
    if c is None:
        return ""
    text = f"{c['mean']:.1f}" + (f" +- {c['sd']:.1f}" if c["n"] > 1 else "")
    text = f"**{text}**" if row.bold else text
    before = (earlier or {}).get(row.method, {}).get(column)
    return text + (f" ({before['mean']:.1f})" if before is not None else "")


def readme_table(manifest: Manifest, summary: Summary, earlier: Summary | None = None) -> str:
    """The README table: the manifest's column blocks side by side, rows in its order.

    Args:
        manifest: the rows, labels, blocks (``group``) and emphasis.
        summary: this run's numbers (:func:`run_summary`).
        earlier: an earlier run's numbers: its test figures in brackets.

    Returns:
        Markdown: ``| row | test | val |`` per block, blocks separated by an empty column.
    """
    groups: dict[str, list[BenchmarkRow]] = {}
    for row in manifest.rows:
        groups.setdefault(row.group, []).append(row)
    blocks = list(groups.values())
    lines = [_line(("row", "test", "val", "") * len(blocks)), _line(("---", "---:", "---:", "---") * len(blocks), pad="")]
    for i in range(max(len(b) for b in blocks)):
        cells: list[str] = []
        for block in blocks:
            row = block[i] if i < len(block) else None
            cells += [row.readme_label, cell(row, summary, TEST, earlier), cell(row, summary, VAL)] if row else ["", "", ""]
            cells.append("")  # the empty column between blocks
        lines.append(_line(cells))
    return "\n".join(lines) + "\n"


def _line(cells, pad: str = " ") -> str:
    """A Markdown table line of ``cells`` less the last (the empty column after the last block)."""
    return "|" + "|".join(f"{pad}{c}{pad}" if c else " " for c in list(cells)[:-1]) + "|"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="seed folders, benchmark folders, or one summary CSV")
    ap.add_argument("--earlier", nargs="+", type=Path, default=None, metavar="RUN",
                    help="an earlier run (same forms): its test figures in brackets")
    ap.add_argument("--manifest", type=Path, default=MANIFEST, help="the benchmark manifest (rows.toml)")
    ap.add_argument("--out", type=Path, default=None, help="also write the table here")
    args = ap.parse_args()
    manifest = load_manifest(args.manifest)
    earlier = run_summary(manifest, args.earlier) if args.earlier else None
    table = readme_table(manifest, run_summary(manifest, args.runs), earlier)
    if args.out is not None:
        args.out.write_text(table)
    sys.stdout.write(table)


if __name__ == "__main__":
    main()
