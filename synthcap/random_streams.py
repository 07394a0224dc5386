"""The independent random streams of a take, one per thing the simulator randomises.

A take's ``seed`` spawns one :class:`numpy.random.Generator` per stream
(:data:`TAKE_STREAMS`, through :class:`numpy.random.SeedSequence`); per-frame draws use
:func:`frame_rng`, which depends only on ``(seed, stream, frame)`` so frames can be made in any
order. The simulator (:mod:`synthcap.synth.synthesis`) and everything that re-simulates a
take's draws from its stored seed (the Tri-CPM baseline's 2D detections,
:mod:`synthcap.baselines.tri_cpm`) use these functions, so both get the same numbers.
"""

from __future__ import annotations

import numpy as np

# Index into SeedSequence(seed).spawn: new streams go at the end, which leaves the earlier
# ones' draws as they were.
TAKE_STREAMS = ("body", "rig", "occluders", "imu", "detector", "faults", "detector_track", "performer")


def take_rngs(seed: int) -> dict[str, np.random.Generator]:
    """Every stream's Generator of the take with ``seed`` (fresh: nothing drawn yet).

    Args:
        seed: the take's seed (``>= 0``).

    Returns:
        ``{stream: Generator}`` for each of :data:`TAKE_STREAMS`, spawned from
        ``SeedSequence(seed)`` in that order.
    """
    return {k: np.random.default_rng(s) for k, s in zip(TAKE_STREAMS, np.random.SeedSequence(seed).spawn(len(TAKE_STREAMS)))}


def take_rng(seed: int, stream: str) -> np.random.Generator:
    """The whole take's Generator of one stream.

    Args:
        seed: the take's seed (``>= 0``).
        stream: one of :data:`TAKE_STREAMS` (e.g. ``"detector_track"``: the detector's persistent
            errors, :func:`~synthcap.vision.detector_track.simulate_track`).

    Returns:
        A fresh Generator, the same as ``take_rngs(seed)[stream]``.

    Raises:
        KeyError: ``stream`` is not one of :data:`TAKE_STREAMS`.
    """
    return take_rngs(seed)[stream]


def frame_rng(seed: int, stream: str, t: int) -> np.random.Generator:
    """The Generator of one frame of one stream: independent of the order frames are made in.

    Args:
        seed: the take's seed (``>= 0``).
        stream: one of :data:`TAKE_STREAMS`.
        t: the 0-based frame index.

    Returns:
        A fresh Generator seeded by ``(seed, stream index, t)``.

    Raises:
        ValueError: ``stream`` is not one of :data:`TAKE_STREAMS`.
    """
    return np.random.default_rng([int(seed), TAKE_STREAMS.index(stream), int(t)])
