"""The ``synthcap`` command line: one subcommand per job, each job imported only when it runs.

Layout (as pip's ``commands/`` and git's ``builtin/``): one module here per command holds its
parser, built from argparse, the standard library and the option constants of
:mod:`synthcap.cli.options` alone, and a ``run`` whose function-local import loads the job
(generator, reader, trainer...). So ``synthcap --help``, ``synthcap CMD --help`` and a bad
command line answer without torch, numpy, cv2, h5py, MuJoCo, SciPy, Gymnasium or Ray
(``tests/test_cli_light.py``). The parsers live here, not beside their jobs, because the
``predict``, ``training``, ``solve`` and ``eval`` packages import torch / numpy on import.

A bad input (any :class:`~synthcap.errors.SynthcapError`) ends the command with exit status 2
and one line on stderr, ``synthcap <cmd>: error: <file>:<line>: ...``. Numeric options are
checked against their ranges before any work starts (:data:`synthcap.cli.options.OPTION_RANGES`).
"""

from __future__ import annotations

import argparse
import os
import sys

from synthcap.cli.demo import add_demo_parser
from synthcap.cli.evaluate import add_evaluate_parser
from synthcap.cli.export_totalcapture import add_export_parser
from synthcap.cli.finetune import add_finetune_parser
from synthcap.cli.fit_prior import add_fit_prior_parser
from synthcap.cli.generate import add_generate_parser
from synthcap.cli.import_totalcapture import add_import_parser
from synthcap.cli.imu import add_imu_parser
from synthcap.cli.infer import add_infer_parser
from synthcap.cli.inspect import add_inspect_parser
from synthcap.cli.predict_rows import add_predict_rows_parser
from synthcap.cli.replay import add_replay_parser
from synthcap.cli.solve_imu import add_solve_imu_parser
from synthcap.cli.sweep import add_sweep_parser
from synthcap.cli.train import add_train_parser
from synthcap.errors import SynthcapError

# The subcommands, in the order ``synthcap --help`` lists them.
COMMANDS = (
    add_replay_parser, add_imu_parser, add_demo_parser, add_generate_parser, add_inspect_parser, add_export_parser,
    add_import_parser, add_evaluate_parser, add_infer_parser, add_predict_rows_parser, add_fit_prior_parser,
    add_solve_imu_parser, add_train_parser, add_finetune_parser, add_sweep_parser,
)  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The ``synthcap`` argument parser with every subcommand (each sets ``func``, its job).

    Returns:
        The parser; building it imports no job (:mod:`synthcap.cli`).
    """
    parser = argparse.ArgumentParser(
        prog="synthcap",
        description="Simulated multi-view video + IMU capture of a MuJoCo humanoid, and the "
        "visual-inertial fusion model of Gilbert et al. (IJCV 2019).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the ``synthcap`` command.

    Sets ``MUJOCO_GL=egl`` unless the environment names another backend, parses ``argv`` and
    runs the subcommand's job.

    Args:
        argv: the arguments after the program name; None takes ``sys.argv[1:]``.

    Returns:
        The exit status: the job's (0 on success), 2 when it raised a
        :class:`~synthcap.errors.SynthcapError` (printed as one line on stderr,
        ``synthcap <cmd>: error: ...``). argparse exits with 2 itself on a bad command line.
    """
    # Offscreen EGL unless the user chose another backend; must precede any mujoco import.
    os.environ.setdefault("MUJOCO_GL", "egl")
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except SynthcapError as exc:
        message = " ".join(str(exc).splitlines())  # one line, whatever the message holds
        print(f"synthcap {args.command}: error: {message}", file=sys.stderr)
        return 2

