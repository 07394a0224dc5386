"""A whole simulated IMU take on disk: motion source in, TotalCapture files and a PNG out.

This is the function a command line wires in (``synthcap imu``): load a motion source,
prepend the calibration T-pose, simulate the 13 sensors, write ``<stem>_Xsens.sensors``,
``<stem>_Xsens_AuxFields.sensors``, the two calibration files and the orientation-error
figure.
"""

from __future__ import annotations

from pathlib import Path

from synthcap.errors import ConfigError
from synthcap.imu.config import ImuConfig
from synthcap.imu.formats import write_take
from synthcap.imu.plots import plot_orientation_errors
from synthcap.imu.readings import ImuReadings
from synthcap.imu.simulate import simulate_take_imus
from synthcap.motion.sources import load_motion


def simulate_take(
    source: str | Path,
    out_dir: str | Path,
    stem: str,
    config: ImuConfig | str | Path = "xsens",
    seed: int = 0,
    tpose_seconds: float = 1.5,
    skip_frames: int = 0,
) -> tuple[ImuReadings, dict[str, Path]]:
    """Simulate the take of a motion file and write its TotalCapture IMU files and error plot.

    ``skip_frames`` drops leading frames first (1 for the synthetic T-pose frame of CMU BVH
    files); ``tpose_seconds`` of rest pose (plus a 0.5 s blend) are then prepended.

    Args:
        source: a motion file (any registered format).
        out_dir: the output folder (created).
        stem: the file-name stem, e.g. ``"s1_synthetic1"``.
        config: an :class:`ImuConfig`, a preset name or a TOML path.
        seed: the take's seed.
        tpose_seconds: seconds of calibration T-pose prepended.
        skip_frames: leading frames dropped, in [0, T - 1].

    Returns:
        ``(readings, paths)``: the readings and the files written (:func:`write_take`'s keys
        plus ``"plot"``, ``<stem>_orientation_error.png``).

    Raises:
        ConfigError: ``skip_frames`` out of range, or a bad config.
        MotionFormatError: the motion file cannot be read.
    """
    motion = load_motion(source)
    if not 0 <= skip_frames < motion.num_frames:
        raise ConfigError(f"skip_frames must lie in [0, {motion.num_frames - 1}] (the motion has {motion.num_frames} "
                          f"frames), got {skip_frames}")
    readings, motion = simulate_take_imus(motion.frames(skip_frames), config, seed, tpose_seconds, 0.5)
    paths = write_take(readings, out_dir, stem)
    paths["plot"] = plot_orientation_errors(readings, Path(out_dir) / f"{stem}_orientation_error.png", f"{stem}: {motion.name}")
    return readings, paths
