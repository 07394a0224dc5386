"""One entry point for the built-in procedural motions."""

from __future__ import annotations

from synthcap.errors import ConfigError
from synthcap.motion.procedural.pose import tpose
from synthcap.motion.procedural.random_motion import random_motion
from synthcap.motion.procedural.rom import range_of_motion
from synthcap.motion.procedural.walk import walking
from synthcap.motion.skeleton import Motion, Skeleton

KINDS = ("tpose", "rom", "walk", "random")
DEFAULT_SECONDS = {"tpose": 2.0, "rom": 120.0, "walk": 10.0, "random": 10.0}


def default_motion(
    kind: str = "walk", seconds: float | None = None, seed: int = 0, skeleton: Skeleton | None = None
) -> Motion:
    """The procedural motion ``kind`` (one of :data:`KINDS`) at 60 Hz on the default skeleton.

    ``seconds`` defaults per kind (:data:`DEFAULT_SECONDS`); the ROM take needs about 100 s
    to fit all its moves and says so (ConfigError) if given less.

    Args:
        kind: ``"tpose"``, ``"rom"``, ``"walk"`` or ``"random"``.
        seconds: duration (s); None for the kind's default. The walk needs >= 3 s.
        seed: the kind's random seed (ignored by the T-pose); same seed, same arrays.
        skeleton: a TC21 skeleton with a T-pose rest pose; the default skeleton if None.

    Returns:
        The Motion (Z-up world, metres, 60 Hz), named ``procedural:<kind>...``.

    Raises:
        ConfigError: unknown ``kind``, ``seconds`` too short for the kind, a skeleton that
            does not start with the TC21 joints, or a walk whose foot plan the legs cannot reach.
        SynthcapError: the random motion could not keep its legs apart (``kind="random"``).
    """
    if kind not in KINDS:
        raise ConfigError(f"default_motion: unknown kind {kind!r}; expected one of {', '.join(KINDS)}")
    seconds = DEFAULT_SECONDS[kind] if seconds is None else seconds
    if kind == "tpose":
        return tpose(seconds, skeleton)
    if kind == "rom":
        return range_of_motion(seconds, seed, skeleton)
    if kind == "walk":
        return walking(seconds, seed=seed, skeleton=skeleton)
    return random_motion(seconds, seed, skeleton)
