"""A motion's TotalCapture 21 joints (TC21, ``joint_sets.TC21`` order) through its rig's name table.

:func:`tc21_positions` gives the world positions the takes store as ground truth,
:func:`tc21_orientations` the world frames of the same joints (the frame each joint's
children are expressed in), which the TotalCapture export writes.
"""

from __future__ import annotations

import numpy as np

from synthcap.motion.joint_sets import TC17, TC21, NameTableError, find_name_table, gather_tc21
from synthcap.motion.skeleton import Motion


def tc21_positions(motion: Motion) -> np.ndarray:
    """The TC21 world joints of ``motion``.

    Args:
        motion: any rig with a TotalCapture name table (:func:`~synthcap.motion.joint_sets.find_name_table`).

    Returns:
        ``(T, 21, 3)`` float64 world positions, metres; NaN for TC21 joints the rig has no
        counterpart for.

    Raises:
        NameTableError: the rig has no name table, or lacks one of the ``tc17`` joints.
    """
    names = tuple(motion.skeleton.names)
    table = find_name_table(names)
    out = gather_tc21(motion.joint_positions(), names)
    if np.isnan(out[:, [TC21.index(n) for n in TC17]]).any():
        missing = [n for n in TC17 if np.isnan(out[0, TC21.index(n), 0])]
        raise NameTableError(f"motion {motion.name!r} (rig {table.rig!r}) lacks the tc17 joints {missing}")
    return out


def tc21_orientations(motion: Motion) -> np.ndarray:
    """``(T, 21, 4)`` wxyz world orientations of the TC21 joints of ``motion`` (its name table;
    NaN for joints the rig lacks)."""
    return gather_tc21(motion.global_transforms()[1], tuple(motion.skeleton.names))


__all__ = ["tc21_orientations", "tc21_positions"]
