"""``synthcap replay SOURCE``: import a motion, replay it on the MuJoCo humanoid, print a summary."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from synthcap.errors import ConfigError


def add_replay_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add ``replay`` to the ``synthcap`` subcommands ``sub`` (``func``: :func:`run`); returns its parser."""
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
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``synthcap replay`` with the parsed ``args``: print the summary, write ``--out``; returns 0.

    Raises:
        SynthcapError: an unreadable motion source or body preset, an unwritable ``--out``.
    """
    # deferred: the humanoid and the replay load mujoco and dm_control, the motion readers scipy
    import numpy as np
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
    # deferred: numpy and the joint tables only when the job runs (this module builds the parser)
    import numpy as np
    from synthcap.atomic_write import write_atomic
    from synthcap.motion.joint_sets import find_name_table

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
    try:
        write_atomic(path, lambda tmp: np.savez_compressed(tmp, **arrays), ".npz")
    except OSError as exc:
        raise ConfigError(f"--out {path}: cannot write there ({exc.strerror or exc})") from None
