"""The synthetic benchmark's manifest (``training/benchmark/rows.toml``): one entry per row.

Each ``[[rows]]`` entry names the row's evaluate method, the stage whose checkpoint predicts it
and which of that checkpoint's rows it is, the stage whose validation MPJPE is reported beside it,
and its README label, column block and emphasis; ``[evaluate] options`` are the evaluate
command's other options. Everything the benchmark runs follows from it:

- :func:`train_waves`: the stages to train (the rows' ``stage`` and ``val`` and, through each
  stage config's ``[inputs]``, their upstream stages), in waves whose inputs an earlier wave trains;
- :func:`predict_steps`: one ``synthcap predict-rows`` per stage, asking for the rows the
  manifest takes from its checkpoint;
- :func:`evaluate_args`: ``synthcap evaluate``'s options and ``--predictions METHOD=FILE``, in
  the manifest's order (the order of the evaluate tables and the README's).

Stage configs are ``<stage>.toml`` beside the manifest, with ``out_dir = "train/<stage>"``.
Loading checks every key and name and raises :class:`~synthcap.errors.ConfigError` naming the
file and the dotted key (``rows.toml: rows[3].stage: no stage config pvh_net_x.toml ...``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from synthcap.assets import read_config_file
from synthcap.errors import ConfigError
from synthcap.models.config import StageConfig, load_stage_config
from synthcap.predict.cli_infer import output_paths
from synthcap.predict.rows import ROWS
from synthcap.training.trainer import checkpoint_path
from synthcap.typed_config import from_table

EVALUATE_OWN = "Tri-CPM"  # synthcap.eval.evaluate.TRI_CPM: the one row evaluate computes itself
TRI_CPM_LSTM = "Tri-CPM-LSTM"  # synthcap.eval.tri_cpm_lstm.TRI_CPM_LSTM (not imported: cv2, matplotlib)
OUTPUTS = ROWS + (TRI_CPM_LSTM,)


@dataclass(frozen=True)
class BenchmarkRow:
    """One ``[[rows]]`` entry (see ``training/benchmark/rows.toml`` for the keys)."""

    method: str
    stage: str = ""
    output: str = ""
    val: str = ""
    label: str = ""
    group: str = ""
    bold: bool = False

    @property
    def readme_label(self) -> str:
        """The README's name of the row (``label``, else ``method``)."""
        return self.label or self.method


@dataclass(frozen=True)
class EvaluateTable:
    """``[evaluate]``: ``options``, passed to ``synthcap evaluate`` as given."""

    options: tuple[str, ...] = ()


@dataclass(frozen=True)
class ManifestFile:
    """The file's tables as written (before the cross-checks)."""

    rows: tuple[BenchmarkRow, ...]
    evaluate: EvaluateTable = EvaluateTable()


@dataclass(frozen=True)
class Manifest:
    """The checked manifest: its rows and evaluate options, and the folder of the stage configs."""

    path: Path
    rows: tuple[BenchmarkRow, ...]
    evaluate_options: tuple[str, ...]

    @property
    def recipe(self) -> Path:
        """The folder of the stage and data configs (the manifest's own)."""
        return self.path.parent


@dataclass(frozen=True)
class PredictStep:
    """One ``synthcap predict-rows`` run: ``stage``'s checkpoint, the ``outputs`` it is asked for."""

    stage: str
    outputs: tuple[str, ...]


def load_manifest(path: str | Path) -> Manifest:
    """Read and check a benchmark manifest.

    Args:
        path: the ``rows.toml``; its folder holds the stage configs ``<stage>.toml``.

    Returns:
        The :class:`Manifest`, its rows in the file's order.

    Raises:
        ConfigError: a missing file, an unknown or mistyped key, a repeated method, an empty
            ``method`` or ``group``, a stage without its config (or whose ``out_dir`` is not
            ``train/<stage>``), a row ``output`` that is no predict-rows row, an ``output`` without
            a ``stage`` or the reverse (only evaluate's own ``Tri-CPM`` has no stage), or a
            stage whose ``[inputs]`` name a checkpoint no stage config of the folder writes.
    """
    path = Path(path)
    where = str(path)
    raw = from_table(ManifestFile, read_config_file(path, "benchmark manifest"), where)
    if not raw.rows:
        raise ConfigError(f"{where}: no [[rows]]")
    manifest = Manifest(path, raw.rows, raw.evaluate.options)
    seen: set[str] = set()
    for i, row in enumerate(raw.rows):
        _check_row(row, f"{where}: rows[{i}]", manifest.recipe, seen)
    train_waves(manifest)  # every stage's inputs are trained stages
    return manifest


def _check_row(row: BenchmarkRow, where: str, recipe: Path, seen: set[str]) -> None:
    if not row.method:
        raise ConfigError(f"{where}.method: empty")
    if row.method in seen:
        raise ConfigError(f"{where}.method: {row.method!r} is already a row")
    seen.add(row.method)
    if not row.group:
        raise ConfigError(f"{where}.group: empty (the README table's block of columns)")
    if not row.stage:
        if row.output or row.method != EVALUATE_OWN:
            raise ConfigError(f"{where}.stage: needed (only evaluate's own {EVALUATE_OWN!r} has no stage)")
    elif row.output not in OUTPUTS:
        raise ConfigError(f"{where}.output: expected one of {', '.join(OUTPUTS)}, got {row.output!r}")
    for key in ("stage", "val"):
        if getattr(row, key):
            recipe_stage(recipe, getattr(row, key), f"{where}.{key}")


def recipe_stage(recipe: Path, stage: str, where: str = "", root: str | Path | None = None) -> StageConfig:
    """The stage config ``recipe/<stage>.toml``.

    Args:
        recipe: the folder of the stage configs.
        stage: the stage's name (the file's stem).
        where: the place for the message of a missing file (default: the stage's name).
        root: the folder the config's relative paths are relative to (None: left relative).

    Returns:
        The loaded :class:`~synthcap.models.config.StageConfig`.

    Raises:
        ConfigError: no such file, an invalid config, or an ``out_dir`` other than ``train/<stage>``.
    """
    path = recipe / f"{stage}.toml"
    if not path.is_file():
        raise ConfigError(f"{where or stage}: no stage config {path}")
    config = load_stage_config(str(path))
    if Path(config.out_dir) != Path("train") / stage:
        raise ConfigError(f"{path}: out_dir must be 'train/{stage}' (the benchmark's stage folders), "
                          f"got {config.out_dir!r}")
    return config if root is None else load_stage_config(str(path), str(root))


def trained_stages(manifest: Manifest) -> tuple[str, ...]:
    """The stages the rows name.

    Args:
        manifest: the benchmark manifest.

    Returns:
        The rows' ``stage`` and ``val`` names, each once, in first-seen order (not their upstream).
    """
    names = [n for row in manifest.rows for n in (row.stage, row.val) if n]
    return tuple(dict.fromkeys(names))


def train_waves(manifest: Manifest) -> list[tuple[str, ...]]:
    """The stages to train, in waves: each stage after the stages its ``[inputs]`` checkpoints come from.

    Args:
        manifest: the benchmark manifest (its folder holds the stage configs).

    Returns:
        Stage names per wave (a stage's upstream in earlier waves; within a wave, the rows' order
        and upstream stages after the stage that needs them first).

    Raises:
        ConfigError: an ``[inputs]`` checkpoint that is not ``train/<stage>/checkpoints/last.pt`` of a
            stage config in the recipe folder, or a cycle of inputs.
    """
    upstream: dict[str, tuple[str, ...]] = {}
    todo = list(trained_stages(manifest))
    while todo:
        stage = todo.pop(0)
        if stage not in upstream:
            upstream[stage] = _inputs(manifest.recipe, stage)
            todo += upstream[stage]
    depth: dict[str, int] = {}

    def level(stage: str, chain: tuple[str, ...]) -> int:
        if stage in chain:
            raise ConfigError(f"{manifest.path}: the stages' [inputs] form a cycle: {' -> '.join(chain + (stage,))}")
        if stage not in depth:
            depth[stage] = 1 + max((level(s, chain + (stage,)) for s in upstream[stage]), default=-1)
        return depth[stage]

    for stage in upstream:
        level(stage, ())
    return [tuple(s for s in upstream if depth[s] == d) for d in range(max(depth.values()) + 1)]


def _inputs(recipe: Path, stage: str) -> tuple[str, ...]:
    """The stages whose checkpoints ``stage``'s ``[inputs]`` read."""
    config = recipe_stage(recipe, stage)
    names = []
    for key, ckpt in dataclasses.asdict(config.inputs).items():
        if not ckpt:
            continue
        name = Path(ckpt).parent.parent.name
        if Path(ckpt) != checkpoint_path(Path("train") / name) or not (recipe / f"{name}.toml").is_file():
            raise ConfigError(f"{recipe / (stage + '.toml')}: inputs.{key} = {ckpt!r} is not "
                              f"train/<stage>/checkpoints/last.pt of a stage config in {recipe}")
        names.append(name)
    return tuple(names)


def predict_steps(manifest: Manifest) -> list[PredictStep]:
    """The predict-rows runs of the rows.

    Args:
        manifest: the benchmark manifest.

    Returns:
        One step per row stage (first-seen order) with its rows' outputs in the pipeline's order
        (the order predict-rows writes them in: the last is the run's last file).
    """
    outputs: dict[str, set[str]] = {}
    for row in manifest.rows:
        if row.stage:
            outputs.setdefault(row.stage, set()).add(row.output)
    return [PredictStep(stage, tuple(r for r in OUTPUTS if r in rows)) for stage, rows in outputs.items()]


def prediction_files(step: PredictStep, predictions: Path) -> dict[str, Path]:
    """The files of one predict-rows run.

    Args:
        step: the run.
        predictions: the predictions folder (``OUT/seedK/predictions``).

    Returns:
        ``output -> file`` that ``predict-rows --rows <outputs> --out predictions/<stage>.npz``
        writes (one output: that file; several: ``<stage>_<row slug>.npz``).
    """
    return output_paths(predictions / f"{step.stage}.npz", step.outputs)


def evaluate_args(manifest: Manifest, predictions: Path) -> list[str]:
    """``synthcap evaluate``'s arguments after TAKES and ``--out``.

    Args:
        manifest: the benchmark manifest.
        predictions: the predictions folder the predict steps wrote to.

    Returns:
        The manifest's ``[evaluate] options``, then ``--predictions`` and ``METHOD=FILE`` for every
        row with a stage, in the rows' order (evaluate's own Tri-CPM comes first in its tables).
    """
    files = {s.stage: prediction_files(s, predictions) for s in predict_steps(manifest)}
    pairs = [f"{row.method}={files[row.stage][row.output]}" for row in manifest.rows if row.stage]
    return [*manifest.evaluate_options, "--predictions", *pairs]


__all__ = ["BenchmarkRow", "Manifest", "PredictStep", "evaluate_args", "load_manifest", "predict_steps",
           "prediction_files", "recipe_stage", "train_waves", "trained_stages"]
