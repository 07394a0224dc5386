"""Write the synthetic benchmark's configs for one seed, and its plan (scripts/synthetic_benchmark.sh).

    .venv/bin/python scripts/benchmark_configs.py --seed K --out DIR [--tiny] [--plan OUT]

Copies training/benchmark/*.toml (all but the manifest rows.toml) to DIR with, for seed K: every data config's top-level
``seed`` shifted by ``1000 K`` (seed 0: the files' own seeds; other seeds: other takes,
performers, sensors and detector errors) and every stage config's ``seed`` (weights, batches,
augmentation) set to K. ``--tiny`` makes the smoke-test variant: 2 motions per set, 10
frames at 160x90, 2 optimiser steps per stage, no intermediate checkpoints or evaluations.
Every written file is read back with the project's loaders, so a broken edit stops here.

``--plan OUT`` prints, instead of the written paths, what the benchmark of the folder OUT runs, from
the manifest training/benchmark/rows.toml (:mod:`synthcap.eval.benchmark_rows`), as tab-separated
lines the script reads:

    train     STAGE...                                 one line per wave (DIR/<stage>.toml)
    predict   STAGE  CHECKPOINT  OUT.npz  LAST.npz  ROW...   one predict-rows run (LAST: its last file)
    evaluate  ARG...                                   evaluate's options and --predictions
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from synthcap.eval.benchmark_rows import (
    Manifest, evaluate_args, load_manifest, predict_steps, prediction_files, recipe_stage, train_waves,
)
from synthcap.models.config import load_stage_config
from synthcap.synth.generate_config import load_config
from synthcap.training.trainer import checkpoint_path

RECIPE = Path(__file__).resolve().parents[1] / "training" / "benchmark"
MANIFEST = RECIPE / "rows.toml"
SEED_STRIDE = 1000
TINY_MOTIONS, TINY_FRAMES, TINY_SIZE, TINY_STEPS = 2, 10, (160, 90), 2


def _set(text: str, key: str, value: str, path: Path, first_only: bool = False) -> str:
    """``key = <anything>`` lines (at the start of a line) set to ``key = value``."""
    pattern = re.compile(rf"^{re.escape(key)} = [^\n#]*?(\s*#.*)?$", re.M)
    if not pattern.search(text):
        raise SystemExit(f"{path}: no '{key} = ...' line to set")
    return pattern.sub(lambda m: f"{key} = {value}{m.group(1) or ''}", text, count=1 if first_only else 0)


def _top_seed(text: str, path: Path) -> int:
    match = re.search(r"^seed = (\d+)", text.split("\n[", 1)[0], re.M)
    if match is None:
        raise SystemExit(f"{path}: no top-level 'seed = N' line")
    return int(match.group(1))


def _first_motions(text: str, n: int) -> str:
    """The config with only its first ``n`` ``[[motions]]`` tables."""
    blocks = re.split(r"(?m)^(?=\[)", text)  # the preamble, then one block per table header
    kept, motions = [], 0
    for block in blocks:
        if block.startswith("[[motions]]"):
            motions += 1
            if motions > n:
                continue
        kept.append(block)
    return "".join(kept)


def data_config(path: Path, seed: int, tiny: bool) -> str:
    """The text of data config ``path`` for benchmark seed ``seed`` (top-level seed + 1000 seed; ``tiny``: the smoke variant)."""
    text = path.read_text()
    text = _set(text, "seed", str(_top_seed(text, path) + SEED_STRIDE * seed), path, first_only=True)
    if tiny:
        text = _first_motions(text, TINY_MOTIONS)
        text = _set(text, "frames", f"[0, {TINY_FRAMES}]", path)
        text = _set(text, "width", str(TINY_SIZE[0]), path)
        text = _set(text, "height", str(TINY_SIZE[1]), path)
    return text


def stage_config(path: Path, seed: int, tiny: bool) -> str:
    """The text of stage config ``path`` for benchmark seed ``seed`` (training seed = seed; ``tiny``: 2 steps)."""
    text = _set(path.read_text(), "seed", str(seed), path, first_only=True)
    if tiny:
        text = _set(text, "steps", str(TINY_STEPS), path)
        for key in ("checkpoint_every", "eval_every"):
            if re.search(rf"^{key} = ", text, re.M):
                text = _set(text, key, "0", path)
    return text


def write_configs(out: Path, seed: int, tiny: bool = False) -> list[Path]:
    """Write every benchmark config for ``seed`` into ``out`` (checked by the loaders).

    Args:
        out: the folder of the configs (made if missing); files are replaced atomically.
        seed: the benchmark seed K >= 0 (data seeds + 1000 K, training seed K).
        tiny: the smoke-test variant (2 motions per set, 10 frames at 160x90, 2 steps per stage).

    Returns:
        The written files, in name order.

    Raises:
        SystemExit: a negative seed, or a config without a line the seed or ``tiny`` sets.
        ConfigError: a written config the project's loaders reject.
    """
    if seed < 0:
        raise SystemExit(f"--seed must be >= 0, got {seed}")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for path in sorted(p for p in RECIPE.glob("*.toml") if p != MANIFEST):
        is_data = path.stem.startswith("dataset_")
        text = data_config(path, seed, tiny) if is_data else stage_config(path, seed, tiny)
        target = out / path.name
        tmp = target.with_suffix(".toml.tmp")
        tmp.write_text(text)
        tmp.replace(target)
        load_config(target) if is_data else load_stage_config(str(target))
        written.append(target)
    return written


def plan_lines(manifest: Manifest, configs: Path, root: Path) -> list[str]:
    """The plan of the benchmark in ``root`` with the stage configs in ``configs`` (see the module docstring).

    Args:
        manifest: the benchmark manifest.
        configs: the folder :func:`write_configs` wrote (the stage configs the stages train with).
        root: the benchmark's output folder (``OUT/seedK``): checkpoints under ``root/train``,
            predictions under ``root/predictions``.

    Returns:
        Tab-separated lines, ``train`` waves first, then ``predict`` runs, then the ``evaluate`` line.
    """
    predictions = root / "predictions"
    lines = ["\t".join(("train", *wave)) for wave in train_waves(manifest)]
    for step in predict_steps(manifest):
        ckpt = checkpoint_path(recipe_stage(configs, step.stage, root=root).out_dir)
        files = list(prediction_files(step, predictions).values())
        lines.append("\t".join(("predict", step.stage, str(ckpt), str(predictions / f"{step.stage}.npz"),
                                str(files[-1]), *step.outputs)))
    lines.append("\t".join(("evaluate", *evaluate_args(manifest, predictions))))
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, required=True, help="benchmark seed K (data seeds + 1000 K, training seed K)")
    ap.add_argument("--out", type=Path, required=True, help="folder for the configs")
    ap.add_argument("--tiny", action="store_true", help="the smoke-test variant (few frames, motions and steps)")
    ap.add_argument("--plan", type=Path, default=None, metavar="OUT",
                    help="print the plan of the benchmark in OUT (tab-separated) instead of the written paths")
    args = ap.parse_args()
    written = write_configs(args.out, args.seed, args.tiny)
    lines = plan_lines(load_manifest(MANIFEST), args.out, args.plan) if args.plan else map(str, written)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
