"""Option checks and choices the command parsers share; stdlib only, so building the parser stays light.

:data:`OPTION_RANGES` / :func:`check_options`: numeric options are checked against their ranges
before a job imports anything heavy. :data:`SOLVE_METHODS`: the IMU solve methods of ``infer
--solve`` and ``solve-imu --method``.
"""

from __future__ import annotations

import argparse

from synthcap.errors import ConfigError

# Inclusive ranges of numeric options: the procedural motions' 10 minutes bound the demo; a
# T-pose prefix of a minute is far more than calibration needs; seeds are 32-bit.
OPTION_RANGES: dict[str, tuple[float, float]] = {
    "seconds": (1.0 / 60.0, 600.0),
    "tpose_seconds": (0.0, 60.0),
    "skip_frames": (0, 1_000_000),
    "seed": (0, 2**32 - 1),
}
# synthcap.solve.take_solve.METHODS, spelled out: the solve package imports torch
# (tests/test_predict.py checks the two agree).
SOLVE_METHODS = ("full", "orientation")


def check_options(args: argparse.Namespace, *names: str) -> None:
    """Check numeric command-line options against :data:`OPTION_RANGES`.

    Args:
        args: the parsed command line.
        *names: the option attributes to check (``"seconds"``, ``"seed"``, ...), each a key of
            :data:`OPTION_RANGES`.

    Raises:
        ConfigError: a value lies outside its inclusive range or is NaN; the message names
            ``--option`` and the range.
    """
    for name in names:
        lo, hi = OPTION_RANGES[name]
        value = getattr(args, name)
        if not lo <= value <= hi:  # NaN too
            raise ConfigError(f"--{name.replace('_', '-')} must lie in [{lo:g}, {hi:g}], got {value!r}")
