"""A take made from a *donor*: an existing take of the same spec but for its IMU settings.

Every random choice of a take comes from a named stream of its seed
(:mod:`synthcap.random_streams`): the IMUs draw from ``imu`` only, and nothing else a take
holds (renders, mattes, matte faults, the 2D detector's channels, the PVH, the joints, the
performer) reads the IMU preset. So a take whose spec and resolved inputs differ from a
donor's only in the IMU preset (:data:`IMU_SPEC_KEYS`, :data:`IMU_TABLES`) is the donor's
non-IMU data with its IMUs simulated anew (:func:`~synthcap.synth.synthesis.simulate_imus`)
and the attributes they and the spec decide (IMU calibration, skeleton estimate, spec, input
tables and digest) replaced: :func:`make_take_from_donor` writes exactly the file a full
``synthcap generate`` writes (every dataset and attribute equal), in seconds instead of
minutes. ``synthcap generate CONFIG --imu-from DONOR_DIR`` uses it; so do a sweep's IMU cells.

Whether a donor fits is decided from what it records (:func:`donor_problem`: its spec and
input record, :func:`~synthcap.data.hdf5_take.take_inputs_of`), never from its file name.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Callable

import numpy as np

from synthcap.data.hdf5_take import TakeFileError, take_info_of, take_inputs_of, write_take_copy
from synthcap.data.provenance import changed_inputs
from synthcap.motion.skeleton import Motion
from synthcap.synth.synthesis import (
    IMU_ATTRS, PROVENANCE_ATTRS, TakeSpec, load_take_motion, provenance_attrs, simulate_imus,
)
from synthcap.synth.take_inputs import resolve_take_inputs

IMU_SPEC_KEYS = ("imu_preset",)  # the TakeSpec fields of the IMU settings
IMU_TABLES = ("imu",)  # the input tables (TakeInputs.tables) of the IMU settings


def _without_imu(record: dict[str, Any]) -> dict[str, Any]:
    """An input record (:func:`~synthcap.synth.synthesis.input_record` layout) with its IMU parts left out."""
    return {"synthesis_version": record.get("synthesis_version"),
            "spec": {k: v for k, v in (record.get("spec") or {}).items() if k not in IMU_SPEC_KEYS},
            "inputs": {k: v for k, v in (record.get("inputs") or {}).items() if k not in IMU_TABLES}}


def donor_problem(donor: Path, now: dict[str, Any]) -> str | None:
    """Why the take file ``donor`` cannot give its non-IMU data to the take of input record ``now``.

    Args:
        donor: a take file (it may be missing or damaged).
        now: the :func:`~synthcap.synth.synthesis.input_record` of the take to make.

    Returns:
        None when the donor is a complete take whose recorded spec and inputs equal ``now``'s
        but for the IMU settings (and the same synthesis version); else the reason, naming the
        file (``differs in more than its IMU settings: spec: seed``; the take file error).
    """
    if not donor.exists():
        return f"{donor}: no take file of that name"
    try:
        stored = take_inputs_of(donor)
    except TakeFileError as exc:
        return str(exc)
    if stored is None:
        return f"{donor}: records no inputs (made by an older synthcap)"
    changes = changed_inputs(_without_imu(stored), _without_imu(now))
    return f"{donor}: differs in more than its IMU settings: {'; '.join(changes)}" if changes else None


def same_motion(a: Motion, b: Motion) -> bool:
    """True when motions ``a`` and ``b`` are bit-identical (skeleton, root path, rotations, rate, name)."""
    sa, sb = a.skeleton, b.skeleton
    arrays = [(sa.parents, sb.parents), (sa.offsets, sb.offsets), (sa.is_end_site, sb.is_end_site),
              (a.root_positions, b.root_positions), (a.rotations, b.rotations)]
    return (tuple(sa.names) == tuple(sb.names) and a.fps == b.fps and a.name == b.name
            and all(np.asarray(x).shape == np.asarray(y).shape and np.array_equal(x, y) for x, y in arrays))


def make_take_from_donor(spec: TakeSpec, donor: str | Path, path: str | Path,
                         progress: Callable[[int], None] | None = None) -> Path:
    """Write take ``spec`` to ``path`` (atomically) from the ``donor`` take file: its non-IMU
    data copied, its IMUs simulated as :class:`~synthcap.synth.synthesis.TakeSynthesizer` does.

    The caller has checked the donor's record (:func:`donor_problem` is None); here the donor's
    stored performer's motion must also equal the one ``spec`` makes now (the motion the
    donor's body was posed by and the new IMUs are simulated on).

    Args:
        spec: the take to make.
        donor: a take file of the same spec but for the IMU settings.
        path: the take file to write.
        progress: called with the number of frames written (once, all of them).

    Returns:
        The final path.

    Raises:
        TakeFileError: the donor is damaged, laid out otherwise, or its performer is not
            ``spec``'s (nothing is left at ``path``).
        MotionFormatError, ConfigError: ``spec``'s motion or an asset does not load.
    """
    inputs = resolve_take_inputs(spec)
    motion = load_take_motion(spec)
    donor_info = take_info_of(donor)
    if donor_info.performer is None or not same_motion(donor_info.performer, motion):
        raise TakeFileError(f"its performer's motion is not the one take {spec.name}'s spec makes", donor)
    imus = simulate_imus(spec, motion, inputs)
    kept = {k: v for k, v in donor_info.attrs.items() if k not in IMU_ATTRS + PROVENANCE_ATTRS}
    info = dataclasses.replace(donor_info, attrs={**kept, **provenance_attrs(spec, inputs), **imus.attrs()},
                               performer=motion, **imus.info_fields())
    out = write_take_copy(donor, path, info, imus.arrays())
    if progress is not None:
        progress(motion.num_frames)
    return out


__all__ = ["IMU_SPEC_KEYS", "IMU_TABLES", "donor_problem", "make_take_from_donor", "same_motion"]
