"""One entry point for every motion source: :func:`load_motion` reads it through the format registry.

A *motion source* is a string (or path); :mod:`synthcap.motion.formats` recognises it and
names the reader:

- ``clip.bvh``: a BVH file (a CMU cgspeed file's synthetic T-pose first frame is dropped,
  :func:`synthcap.motion.bvh.load_bvh`);
- ``walk.amc``: a CMU AMC file; its skeleton is ``<same stem>.asf`` beside it, or the only
  ``.asf`` in the folder, or given explicitly as ``skeleton.asf:walk.amc``;
- ``trajectories.h5`` or ``trajectories.h5#CMU_016_22``: a dm_control CMU trajectory file
  (first clip when no id is given);
- a TotalCapture take folder holding ``gt_skel_gbl_pos.txt`` and ``gt_skel_gbl_ori.txt``,
  or the path of either file;
- ``procedural:walk`` / ``procedural:rom`` / ``procedural:random`` / ``procedural:tpose``,
  optionally ``procedural:walk?seconds=8&seed=3``: the built-in default motions
  (:mod:`synthcap.motion.procedural.query` checks the query);
- anything a format registered with :func:`synthcap.motion.formats.register_format` reads.

Importer options (``units=``, ``up=``, ...) are checked against the importer the source
picks: one that does not apply (``units`` for an AMC file) raises ConfigError.
"""

from __future__ import annotations

from pathlib import Path

from synthcap.errors import ConfigError
from synthcap.motion.formats import recognise
from synthcap.motion.resample import DEFAULT_FPS, resample
from synthcap.motion.skeleton import Motion

MAX_FPS = 10_000.0
MAX_FRAMES = 1_000_000  # 4.6 hours at 60 Hz: a motion beyond it does not fit in memory with its takes


def load_motion(source: str | Path, fps: float | None = DEFAULT_FPS, **options) -> Motion:
    """Import ``source`` (see the module docstring) and resample it to ``fps``.

    Args:
        source: a motion source string or path.
        fps: target frame rate (Hz); ``None`` keeps the source's rate.
        options: passed to the importer (e.g. ``units="cm"``, ``up="y"`` for BVH); the
            accepted ones are :attr:`MotionFormat.options <synthcap.motion.formats.MotionFormat.options>`.

    Returns:
        The Motion (metres, Z up, wxyz) at ``fps``, at most :data:`MAX_FRAMES` frames.

    Raises:
        MotionFormatError: the source does not exist, has an unknown kind or is malformed.
        ConfigError: a bad procedural query, ``fps`` or importer option.
    """
    if fps is not None and (isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps <= MAX_FPS):
        raise ConfigError(f"load_motion: fps must be a number in (0, {MAX_FPS:g}] or None, got {fps!r}")
    fmt, ref = recognise(source)
    motion = fmt.read(ref, options)
    frames = motion.num_frames if fps is None else int((motion.num_frames - 1) / motion.fps * fps) + 1
    if frames > MAX_FRAMES:
        raise ConfigError(f"{source}: {motion.num_frames} frames at {motion.fps:g} Hz resampled to {fps:g} Hz give "
                          f"{frames} frames; at most {MAX_FRAMES} frames")
    return motion if fps is None else resample(motion, fps)
