"""Solved-IMU files: the IMU solve of every take of a folder, for the trainer's ``imu_input = "solved"``.

:func:`write_solved_dir` writes ``<take name>.npz`` per take with ``joints`` ``(T, 21, 3)`` TC21,
root-relative metres (:func:`synthcap.solve.take_solve.solve_take`), ``valid`` ``(T, 21)`` bool
and ``confidence`` ``(T, 21)`` float32 (where the joints are to be trusted:
:mod:`synthcap.solve.validity`), ``method`` and ``config``
(the :class:`~synthcap.solve.take_solve.TakeSolveConfig` as JSON, the prior file's content
hash included), the file read by :func:`synthcap.training.data.solved_imu_joints`. A file
whose stored config matches is kept (reruns are resumable); writes are atomic.

:func:`write_prior` fits the PCA pose prior on training takes
(:func:`~synthcap.solve.take_solve.fit_take_prior`) and saves it atomically.

Commands: ``synthcap fit-prior TAKES --out PRIOR.npz`` and
``synthcap solve-imu TAKES --out DIR [--prior PRIOR.npz] [--method full|orientation]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from synthcap.atomic_write import write_atomic
from synthcap.data.hdf5_take import open_take, take_paths
from synthcap.errors import ConfigError, InputFormatError
from synthcap.solve.pose_prior import load_prior, save_prior
from synthcap.solve.take_solve import TakeSolveConfig, fit_take_prior, solve_take_trusted


def _config_json(config: TakeSolveConfig) -> str:
    """The settings stamp of a solved file: the config, with the prior by its content (a
    refitted identical prior keeps the files; a different one redoes them)."""
    table = dataclasses.asdict(config)
    if config.prior:
        prior = load_prior(config.prior)
        digest = hashlib.sha1()
        for array in (prior.mean, prior.components, prior.std, prior.bound):
            digest.update(np.ascontiguousarray(array, np.float64).tobytes())
        table["prior"], table["prior_sha1"] = Path(config.prior).name, digest.hexdigest()
    return json.dumps(table, sort_keys=True)


def _atomic_npz(path: Path, **arrays: np.ndarray) -> Path:
    """``np.savez`` of ``arrays`` to ``path``, atomically."""
    return write_atomic(path, lambda tmp: np.savez(tmp, **arrays), ".npz")


def _up_to_date(path: Path, config_json: str) -> bool:
    try:
        with np.load(path) as z:
            return {"joints", "valid", "config"} <= set(z.files) and str(z["config"]) == config_json
    except (OSError, ValueError):
        return False


def write_solved_dir(takes: str | Path | Sequence[str | Path], out_dir: str | Path,
                     config: TakeSolveConfig | None = None,
                     progress: Callable[[str], None] | None = None) -> list[Path]:
    """Solve the IMUs of every take of ``takes`` into ``out_dir/<take name>.npz`` (module
    docstring); a file already there with the same config is not recomputed.

    Args:
        takes: a folder of takes (its ``index.json`` or ``*.h5``), one take file, or a list of them.
        out_dir: the output folder (created).
        config: the solve; None: the default :class:`TakeSolveConfig` (full energy, no prior).
        progress: called with each take's name before it is solved (not for kept files).

    Returns:
        The ``.npz`` paths, in take order.

    Raises:
        InputFormatError: no takes found, a take file unreadable, or the prior file not a prior.
    """
    config = config if config is not None else TakeSolveConfig()

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stamp = _config_json(config)
    written = []
    for source in take_paths(takes):
        with open_take(source) as take:
            path = out / f"{take.info.name}.npz"
            if not _up_to_date(path, stamp):
                if progress is not None:
                    progress(take.info.name)
                joints, trust = solve_take_trusted(take, config)
                _atomic_npz(path, joints=joints.astype(np.float32), valid=trust.valid, confidence=trust.confidence,
                            method=np.array(config.method), config=np.array(stamp))
        written.append(path)
    return written


def write_prior(takes: str | Path | Sequence[str | Path], path: str | Path, variance: float = 0.95) -> Path:
    """Fit the PCA pose prior on the motions of ``takes`` and save it (``.npz``, atomic).

    Args:
        takes: a folder of training takes, one take file, or a list of them.
        path: the prior file; must end in ``.npz`` (its folder is created).
        variance: the fraction of the pose variance kept, in (0, 1].

    Returns:
        ``path``.

    Raises:
        ConfigError: ``variance`` outside (0, 1].
        InputFormatError: ``path`` does not end in ``.npz``, or no takes are found.
    """
    path = Path(path)
    if not 0.0 < variance <= 1.0:
        raise ConfigError(f"fit-prior: the kept variance must lie in (0, 1], got {variance}")
    if path.suffix != ".npz":
        raise InputFormatError("the pose prior file must end in .npz", path)
    path.parent.mkdir(parents=True, exist_ok=True)  # fails before the fit, not after it
    prior = fit_take_prior(take_paths(takes), variance=variance)
    return write_atomic(path, lambda tmp: save_prior(prior, tmp), ".npz")


def run_solve_imu(args: argparse.Namespace) -> int:
    """Run ``synthcap solve-imu`` with the parsed ``args``; returns the exit status 0."""
    config = TakeSolveConfig(method=args.method, prior=str(args.prior))
    paths = write_solved_dir(args.takes, args.out, config, progress=lambda n: print(f"solving {n}", flush=True))
    print(f"wrote {len(paths)} solved takes to {args.out}")
    return 0


def run_fit_prior(args: argparse.Namespace) -> int:
    """Run ``synthcap fit-prior`` with the parsed ``args``; returns the exit status 0."""
    path = write_prior(args.takes, args.out, args.variance)
    print(f"wrote {path}")
    return 0


__all__ = ["run_fit_prior", "run_solve_imu", "write_prior", "write_solved_dir"]
