"""PCA pose prior (Malleson et al. 2017): fit on training motions, save / load as ``.npz``.

The pose vector is the rotation vectors (axis-angle, radians) of the canonical local rotations
of the 20 non-root TC21 joints, ``(60,)``, joint-major in TC21 order (the root's world
orientation is not part of the pose): each rotation relative to the rig's own upright T-pose,
in the canonical frames of :mod:`synthcap.motion.rest_frames` (x left, y back, z up in the
T-pose), so the zero vector is the T-pose on every rig and a prior fitted on one rig (BVH,
procedural, synthetic takes) holds for another (TotalCapture's Vicon skeleton, whose own
frames are x right, y back, z down) and back. The spine's four joints hold an even share
each of the spine's whole bend (:func:`~synthcap.solve.solved_imu.spread_chains`): rigs
have two to four spine joints (the Bandai rig bends at two, the Vicon skeleton at four). The prior keeps the mean, the leading principal directions, their
standard deviations and the largest coefficient magnitude seen in training (the "observed
variation" the deviation prior guards).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numpy as np

from synthcap import rotations
from synthcap.errors import InputFormatError
from synthcap.motion.joint_sets import TC21
from synthcap.npz_input import read_npz
from synthcap.motion.rest_frames import RestFrames, rest_frames
from synthcap.motion.skeleton import Motion
from synthcap.solve.kinematics_torch import Tc21Body
from synthcap.solve.solved_imu import spread_chains

POSE_JOINTS: tuple[str, ...] = TC21[1:]
POSE_DIM = 3 * len(POSE_JOINTS)
FORMAT = "synthcap.pose_prior/2"
# Format 1 held rotations relative to each rig's own identity pose, which differs between rigs.
OLD_FORMATS = ("synthcap.pose_prior/1",)


class PriorFormatError(InputFormatError):
    """A pose-prior file that is not one :func:`save_prior` wrote."""


@dataclass(frozen=True)
class PosePrior:
    """PCA of pose vectors.

    Attributes:
        mean: ``(60,)`` mean pose vector, radians.
        components: ``(K, 60)`` orthonormal principal directions (rows).
        std: ``(K,)`` standard deviation of each coefficient, radians.
        bound: ``(K,)`` largest |coefficient| seen in training, radians.
        sources: names of the motions the prior was fitted on.
    """

    mean: np.ndarray
    components: np.ndarray
    std: np.ndarray
    bound: np.ndarray
    sources: tuple[str, ...] = ()

    @property
    def num_components(self) -> int:
        """The number ``k`` of principal directions kept."""
        return int(self.components.shape[0])


def pose_vectors(motion: Motion, rest: RestFrames | None = None) -> np.ndarray:
    """The pose vectors (module docstring) of a motion of any rig with a name table.

    Args:
        motion: ``T`` frames of a rig that :func:`~synthcap.motion.joint_sets.find_name_table` knows.
        rest: the rig's rest frames; None: :func:`~synthcap.motion.rest_frames.rest_frames` of the motion.

    Returns:
        ``(T, 60)`` float64 rotation vectors, radians, of the 20 non-root TC21 joints'
        canonical local rotations, joint-major in TC21 order.

    Raises:
        NameTableError: the rig has no name table, or its table lacks the root.
    """
    canonical = (rest or rest_frames(motion.skeleton, motion)).canonical_motion(motion)
    local = spread_chains(Tc21Body.from_skeleton(canonical.skeleton).motion_local_rotations(canonical))
    return rotations.to_axis_angle(local[:, 1:]).reshape(len(local), POSE_DIM)


def fit_prior(motions: Iterable[Motion], variance: float = 0.95, stride: int = 2) -> PosePrior:
    """Fit the PCA pose prior on every ``stride``-th frame of ``motions``, keeping the fewest
    components that explain ``variance`` of the total variance.

    Args:
        motions: motions of rigs with a name table (any rigs: the pose vectors are canonical).
        variance: the share of the total variance kept, in (0, 1].
        stride: use every ``stride``-th frame.

    Returns:
        The :class:`PosePrior` (radians; ``sources`` the motions' names).

    Raises:
        ValueError: no motions, or ``variance`` outside (0, 1].
        NameTableError: a rig has no name table.
    """
    motions = list(motions)
    if not motions or not 0.0 < variance <= 1.0:
        raise ValueError(f"fit_prior needs motions and 0 < variance <= 1 (got {len(motions)} motions, {variance})")
    x = np.concatenate([pose_vectors(m)[::stride] for m in motions])
    mean = x.mean(axis=0)
    _, s, vt = np.linalg.svd(x - mean, full_matrices=False)
    var = s**2 / max(len(x) - 1, 1)
    k = int(np.searchsorted(np.cumsum(var) / var.sum(), variance - 1e-12) + 1)
    comps = vt[:k]
    coeff = (x - mean) @ comps.T
    return PosePrior(mean, comps, np.sqrt(var[:k]), np.abs(coeff).max(axis=0), tuple(m.name for m in motions))


def save_prior(prior: PosePrior, path: str | Path) -> None:
    """Write ``prior`` as ``.npz`` with its format tag and joint names (not atomic: see
    :func:`synthcap.solve.solved_files.write_prior`).

    Args:
        prior: the fitted prior.
        path: the file (numpy adds ``.npz`` when the name lacks it).
    """
    np.savez(
        Path(path), format=np.array(FORMAT), joints=np.array(POSE_JOINTS), mean=prior.mean,
        components=prior.components, std=prior.std, bound=prior.bound, sources=np.array(prior.sources, dtype=str),
    )


def load_prior(path: str | Path) -> PosePrior:
    """Read a prior written by :func:`save_prior`.

    Args:
        path: the ``.npz`` file.

    Returns:
        The :class:`PosePrior`, arrays float64 (``mean`` ``(60,)``, ``components`` ``(k, 60)``,
        ``std`` and ``bound`` ``(k,)``, radians).

    Raises:
        PriorFormatError: the file is unreadable, lacks an array, is of an older format (refit
            it) or another format, or an array has the wrong shape, dtype or non-finite values;
            the message names the file.
    """
    path = Path(path)
    data = read_npz(path, "pose prior", PriorFormatError)
    missing = {"format", "joints", "mean", "components", "std", "bound", "sources"} - set(data)
    if missing:
        raise PriorFormatError(f"pose prior lacks the arrays {sorted(missing)}", path=str(path))
    if str(data["format"]) in OLD_FORMATS:
        raise PriorFormatError(f"a prior of format {str(data['format'])!r}, whose pose vectors are relative to each "
                               "rig's own rest pose: refit it (synthcap fit-prior), this synthcap reads "
                               f"{FORMAT!r} (relative to each rig's upright T-pose)", path=str(path))
    if str(data["format"]) != FORMAT or data["joints"].ndim != 1 or tuple(data["joints"]) != POSE_JOINTS:
        raise PriorFormatError(f"expected format {FORMAT!r} over joints {POSE_JOINTS[:3]}..., got {str(data['format'])!r}", path=str(path))
    k = data["components"].shape[0] if data["components"].ndim == 2 else -1
    shapes = {"mean": (POSE_DIM,), "components": (k, POSE_DIM), "std": (k,), "bound": (k,)}
    for key, shape in shapes.items():
        if data[key].shape != shape or data[key].dtype.kind not in "fiu" or not np.all(np.isfinite(data[key])):
            raise PriorFormatError(f"array {key!r} must be finite numbers with shape {shape}, got {data[key].shape} "
                                   f"{data[key].dtype}", path=str(path))
    sources = data["sources"].reshape(-1)
    return PosePrior(*(data[k].astype(np.float64) for k in ("mean", "components", "std", "bound")),
                     tuple(str(s) for s in sources))
