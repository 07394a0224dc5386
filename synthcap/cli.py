"""The ``synthcap`` command line: one subcommand per job, heavy imports deferred to the job.

A bad input (any :class:`~synthcap.errors.SynthcapError`) ends the command with exit status 2
and one line on stderr, ``synthcap <cmd>: error: <file>:<line>: ...``. Numeric options are
checked against their ranges before any work starts (:data:`OPTION_RANGES`).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from synthcap.errors import ConfigError, SynthcapError
from synthcap.motion.joint_sets import find_name_table

# Inclusive ranges of numeric options: the procedural motions' 10 minutes bound the demo; a
# T-pose prefix of a minute is far more than calibration needs; seeds are 32-bit.
OPTION_RANGES: dict[str, tuple[float, float]] = {
    "seconds": (1.0 / 60.0, 600.0),
    "tpose_seconds": (0.0, 60.0),
    "skip_frames": (0, 1_000_000),
    "seed": (0, 2**32 - 1),
}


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


def _add_replay(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay",
        help="import a motion file, replay it on the MuJoCo humanoid and print a summary",
        description="Import any supported motion source (BVH, ASF:AMC, dm_control CMU .h5[#clip], "
        "a TotalCapture take folder, procedural:<walk|rom|random|tpose>), resample it, replay it "
        "kinematically on a humanoid built from its skeleton and print joints, frames, duration, "
        "height and the MuJoCo-vs-numpy forward-kinematics agreement.",
    )
    p.add_argument("source", help="motion file, folder or procedural:<kind>")
    p.add_argument("--fps", type=float, default=60.0, help="resample to this rate (0 keeps the file's rate)")
    p.add_argument("--units", default=None, help="BVH length unit override: m, cm, mm, inch, cmu or a factor")
    p.add_argument("--up", default=None, choices=["y", "z"], help="BVH up-axis override")
    p.add_argument("--body", default="male", help="body-shape preset or TOML file")
    p.add_argument("--out", type=Path, default=None, help="write ground-truth joints (npz) here")
    p.set_defaults(func=_run_replay)


def _run_replay(args: argparse.Namespace) -> int:
    # deferred: the humanoid and the replay load mujoco and dm_control, the motion readers scipy
    from synthcap.body.humanoid import build_humanoid_for_motion, standing_frame
    from synthcap.motion.sources import load_motion
    from synthcap.replay import KinematicReplay

    options = {k: v for k, v in (("units", args.units), ("up", args.up)) if v is not None}
    motion = load_motion(args.source, fps=args.fps or None, **options)
    sk = motion.skeleton
    print(f"motion      {motion.name or args.source}")
    print(f"joints      {sk.num_joints} ({int(sk.is_end_site.sum())} end sites)")
    print(f"frames      {motion.num_frames} at {motion.fps:g} Hz ({motion.duration:.2f} s)")
    fk = motion.joint_positions()
    upright = standing_frame(motion)
    print(f"joint span  {np.ptp(fk[upright, :, 2]):.3f} m vertical (frame {upright}, the most upright)")
    humanoid = build_humanoid_for_motion(motion, args.body)
    model = humanoid.to_model()
    start = time.perf_counter()
    result = KinematicReplay(model, humanoid).run(motion)
    elapsed = time.perf_counter() - start
    err = float(np.abs(result.joint_positions - fk).max())
    print(f"replay      {motion.num_frames / elapsed:,.0f} frames/s, max |MuJoCo - numpy FK| = {err:.2e} m")
    if args.out is not None:
        _write_joints(args.out, motion, result)
        print(f"wrote       {args.out}")
    return 0


def _write_joints(path: Path, motion, result) -> None:
    arrays = {
        "joint_names": np.array(motion.skeleton.names),
        "joint_positions": result.joint_positions,
        "joint_orientations": result.joint_orientations,
        "fps": np.float64(motion.fps),
    }
    table = find_name_table(motion.skeleton.names)
    for joint_set in ("tc17", "tc16"):
        idx = table.indices(motion.skeleton.names, joint_set)
        arrays[f"{joint_set}_positions"] = result.joint_positions[:, idx]
    tmp = path.with_name(path.name + ".partial.npz")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(tmp, **arrays)
        tmp.replace(path)
    except OSError as exc:
        raise ConfigError(f"--out {path}: cannot write there ({exc.strerror or exc})") from None


def _add_demo(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo",
        help="render a few seconds of procedural walking through the 8-camera rig: mattes, labels, RGB, contact sheet",
    )
    p.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder")
    p.add_argument("--seconds", type=float, default=3.0, help="seconds of motion")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_run_demo)


def _run_demo(args: argparse.Namespace) -> int:
    from synthcap.render.demo import render_demo  # deferred: mujoco, dm_control and cv2 are heavy

    check_options(args, "seconds", "seed")
    written = render_demo(args.out, seconds=args.seconds, seed=args.seed)
    for path in written:
        print(f"wrote {path}")
    return 0


def _add_imu(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "imu",
        help="simulate the 13 Xsens-like IMUs of a motion and write TotalCapture-format IMU files",
        description="Replay a motion source (T-pose prepended for calibration), simulate the 13 IMUs "
        "with a noise preset (ideal, xsens, harsh or a TOML file), and write <stem>_Xsens.sensors, "
        "<stem>_Xsens_AuxFields.sensors, <stem>_calib_imu_ref.txt, <stem>_calib_imu_bone.txt and "
        "a PNG of the heading / tilt error per sensor.",
    )
    p.add_argument("source", help="motion file, folder or procedural:<kind>")
    p.add_argument("--out", type=Path, default=Path("out/imu"), help="output folder")
    p.add_argument("--stem", default="s1_synthetic1", help="file-name stem, TotalCapture style")
    p.add_argument("--preset", default="xsens", help="IMU error preset name or TOML file")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tpose-seconds", type=float, default=1.5, help="T-pose prepended for calibration")
    p.add_argument("--skip-frames", type=int, default=0, help="leading frames to drop after import (the CMU cgspeed BVH T-pose frame is already dropped by the reader)")
    p.set_defaults(func=_run_imu)


def _run_imu(args: argparse.Namespace) -> int:
    from synthcap.imu.take import simulate_take  # deferred: matplotlib and scipy are heavy

    check_options(args, "tpose_seconds", "skip_frames", "seed")
    readings, paths = simulate_take(
        args.source, args.out, args.stem, args.preset, args.seed, args.tpose_seconds, args.skip_frames
    )
    valid = readings.valid.mean() * 100
    print(f"simulated   {len(readings.names)} IMUs x {readings.orientation.shape[0]} frames at {readings.fps:g} Hz ({valid:.1f}% valid)")
    for path in paths.values():
        print(f"wrote       {path}")
    return 0


def _add_dataset_commands(sub: argparse._SubParsersAction) -> None:
    # deferred: these modules load torch, cv2, h5py and mujoco; ``import synthcap.cli`` stays light
    from synthcap.datasets.totalcapture.export import add_export_parser
    from synthcap.synth.generate_cli import add_generate_parser
    from synthcap.data.inspect_take import add_inspect_parser
    from synthcap.datasets.totalcapture.cli import add_import_parser
    from synthcap.eval.cli_evaluate import add_evaluate_parser
    from synthcap.eval.predict_rows import add_predict_rows_parser
    from synthcap.predict.cli_infer import add_infer_parser
    from synthcap.solve.solved_files import add_fit_prior_parser, add_solve_imu_parser
    from synthcap.sweep.cli import add_sweep_parser
    from synthcap.training.cli_finetune import add_finetune_parser
    from synthcap.training.cli_train import add_train_parser

    add_generate_parser(sub)
    add_inspect_parser(sub)
    add_export_parser(sub)
    add_import_parser(sub)
    add_evaluate_parser(sub)
    add_infer_parser(sub)
    add_predict_rows_parser(sub)
    add_fit_prior_parser(sub)
    add_solve_imu_parser(sub)
    add_train_parser(sub)
    add_finetune_parser(sub)
    add_sweep_parser(sub)


COMMANDS = (_add_replay, _add_imu, _add_demo, _add_dataset_commands)


def build_parser() -> argparse.ArgumentParser:
    """The ``synthcap`` argument parser with every subcommand (each sets ``func``, its job).

    Returns:
        The parser; building it imports the dataset, training and evaluation commands' modules.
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


if __name__ == "__main__":
    sys.exit(main())
